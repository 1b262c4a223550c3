"""The benchmark's parts: a Dask scheduler that does not start says why; a failed part is kept.

`make bench` once lost 20 minutes of figures at its last part: the scheduler it starts
exited, its output went to /dev/null, and nothing was written. Here the scheduler's start
(frame_converter.processes.DaskScheduler) and bench/run.py's parts, each on its own.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

from frame_converter.processes import DaskScheduler

ROOT = Path(__file__).resolve().parents[1]


def dask_env(work: Path, config: str = '') -> dict[str, str]:
    """Return the environment of a scheduler and workers, with a Dask configuration."""
    directory = work / 'dask-config'
    directory.mkdir(parents=True, exist_ok=True)
    (directory / 'test.yaml').write_text(config)
    return {**os.environ, 'PYTHONPATH': str(ROOT), 'DASK_CONFIG': str(directory)}


def test_a_scheduler_that_exits_says_its_exit_status_and_output(tmp_path):
    # A preload that does not import: the scheduler prints the ImportError and exits.
    env = dask_env(tmp_path, 'distributed:\n  scheduler:\n    preload: [no_such_preload_32]\n')
    with pytest.raises(RuntimeError) as raised:
        DaskScheduler(tmp_path, env, timeout=60.0)
    message = str(raised.value)
    assert 'exited with status 1' in message, message
    assert 'no_such_preload_32' in message, message
    assert 'no_such_preload_32' in (tmp_path / 'scheduler.log').read_text()


def test_a_scheduler_that_does_not_start_in_time_says_so_and_is_stopped(tmp_path):
    logs = tmp_path / 'logs'
    with pytest.raises(RuntimeError) as raised:
        DaskScheduler(tmp_path, dask_env(tmp_path), timeout=0.01, logs=logs)
    message = str(raised.value)
    assert 'within 0.01 s (stopped)' in message and str(logs / 'scheduler.log') in message, message


def test_a_relative_work_directory_starts_and_keeps_the_output(tmp_path, monkeypatch):
    # make bench's --output bench_output is relative: the scheduler, started in `work`,
    # was told to write its address to work/work/scheduler.json, and exited.
    monkeypatch.chdir(tmp_path)
    Path('dask').mkdir()
    dask = DaskScheduler(Path('dask'), dask_env(tmp_path), workers=1, logs=Path('logs'))
    try:
        assert dask.address.startswith('tcp://127.0.0.1:') and len(dask.workers) == 1
    finally:
        dask.close()
    assert 'Scheduler at:' in (tmp_path / 'logs' / 'scheduler.log').read_text()
    assert 'Start worker at:' in (tmp_path / 'logs' / 'workers.log').read_text()


def test_a_failed_part_is_named_and_the_other_parts_are_kept(tmp_path):
    out = tmp_path / 'out'
    proc = subprocess.run(
        [sys.executable, str(ROOT / 'bench' / 'run.py'), '--quick', '--skip-node', '--skip-tf',
         '--skip-bag', '--skip-fleet', '--output', str(out)],
        capture_output=True, text=True, timeout=300,
        env={**os.environ, 'FRAME_CONVERTER_BENCH_FAIL': 'core'})
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'failed: core' in proc.stderr.splitlines()[-1], proc.stderr
    results = json.loads((out / 'results.json').read_text())
    assert 'core' not in results and results['gcrs']['states'] == 100_000
    assert 'FRAME_CONVERTER_BENCH_FAIL' in results['failed']['core']
    assert 'FAILED' in proc.stdout
