"""bench/peak_rss.py: a timed program's own peak RSS, not its large parent's."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
WRAPPER = ROOT / 'bench' / 'peak_rss.py'
MB = 1024 * 1024


def test_the_peak_is_the_programs_own_and_its_exit_status_is_kept(tmp_path):
    script = tmp_path / 'grow.py'
    script.write_text('import sys\nblock = bytearray(120 * 1024 * 1024)\nsys.exit(3)\n')
    parent = bytearray(400 * MB)   # noqa: F841  what getrusage would have reported
    for n in range(0, len(parent), 4096):
        parent[n] = 1   # resident
    report = tmp_path / 'peak'
    proc = subprocess.run([sys.executable, str(WRAPPER), str(report), str(script)])
    assert proc.returncode == 3
    peak_mb = int(report.read_text()) / 1024
    assert 120 < peak_mb < 400, peak_mb


def test_a_module_runs_as_python_m_runs_it(tmp_path):
    report = tmp_path / 'peak'
    source = tmp_path / 'data.json'
    source.write_text('{"a": 1}')
    proc = subprocess.run([sys.executable, str(WRAPPER), str(report), '-m', 'json.tool',
                           str(source)], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0 and '"a": 1' in proc.stdout
    assert 5 < int(report.read_text()) / 1024 < 400
