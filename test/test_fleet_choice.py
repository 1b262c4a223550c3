"""convert_bag --output-dir with --jobs left at its default: this process, or a LocalCluster.

fleet.choose weighs converting here, one task after the other, against a cluster's start
and its workers side by side; the summary's second line says which it chose and why.
Small inputs convert in this process (Dask not even imported), large ones on a cluster
(here: small inputs made to weigh as large ones, HERE_PER_S set low in the run's process),
and --jobs N is always a cluster of N; the outputs are the same whichever converted them.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import pytest

from frame_converter import fleet
from test_bag import read_bag, write_bag
from test_bag_inputs import split_bag
from test_fleet import partials, serial, state_records

ROOT = Path(__file__).resolve().parents[1]

# convert_bag's main in a process of its own, after `setup` (Python run first); then a
# line saying if Dask was imported and the processes it left running.
RUN = """
import sys
import psutil
from frame_converter import fleet
from frame_converter.bag import main
exec(sys.argv[1])
status = main(sys.argv[2:])
left = [p.pid for p in psutil.Process().children(recursive=True)
        if p.status() != psutil.STATUS_ZOMBIE
        and not any('resource_tracker' in a for a in p.cmdline())]
print('dask imported:', 'distributed' in sys.modules, 'left running:', *left, flush=True)
sys.exit(status)
"""


def run(logs: Path, out: Path, setup: str = '', *args: str) -> str:
    """Run convert_bag LOGS --output-dir OUT ARGS in a process of its own; its stdout."""
    result = subprocess.run([sys.executable, '-c', RUN, setup, str(logs), '--output-dir',
                             str(out), *args], cwd=ROOT, capture_output=True, text=True,
                            timeout=300, env={**os.environ, 'PYTHONPATH': os.pathsep.join(
                                [str(ROOT), str(ROOT / 'test')])})
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    return result.stdout


def fleet_logs(tmp_path: Path) -> Path:
    """Write two bags and a split bag of 3 files (the state's messages) into tmp_path/logs."""
    logs = tmp_path / 'logs'
    logs.mkdir()
    records = state_records()
    write_bag(logs / 'drive_a', 'mcap', records)
    write_bag(logs / 'drive_b', 'sqlite3', records[::-1])
    split_bag(logs / 'long', 'mcap', [4, 6], records)
    return logs


def assert_converted_as_one_process_does(tmp_path: Path, logs: Path, out: Path) -> None:
    for name in ('drive_a', 'drive_b', 'long'):
        want = read_bag(serial(logs / name, tmp_path / f'serial_{name}'))
        assert read_bag(out / f'{name}_converted') == want, name
    # A split input's output is split as its input is, wherever it was converted.
    assert sorted(p.name for p in (out / 'long_converted').glob('*.mcap')) == \
        [f'long_converted_{k}.mcap' for k in range(3)]
    assert not partials(out)


def test_small_inputs_convert_in_this_process_and_the_summary_says_so(tmp_path):
    logs = fleet_logs(tmp_path)
    out = tmp_path / 'out'
    printed = run(logs, out)
    lines = printed.splitlines()
    (header,) = [k for k, x in enumerate(lines) if x.startswith('convert_bag: 3 inputs: ')]
    assert lines[header].startswith('convert_bag: 3 inputs: 3 converted, 0 skipped (complete)'
                                    ', 0 failed, in '), printed
    assert lines[header + 1].startswith('  converted in this process (30 messages: about '), \
        printed
    assert lines[header + 1].endswith('; --jobs N for a cluster)'), printed
    # No cluster: Dask not imported, no process started.
    assert lines[-1] == 'dask imported: False left running:', printed
    assert_converted_as_one_process_does(tmp_path, logs, out)


@pytest.mark.parametrize('setup, args, line', [
    # Each of the 30 messages weighs as 66,667 do (2,000,000 in all): a cluster pays.
    ('fleet.HERE_PER_S = 1.65', [],
     '  converted on a LocalCluster of 2 workers (30 messages: about 18.2 s in this process, '),
    ('', ['--jobs', '2'], '  converted on a LocalCluster of 2 workers (--jobs 2)'),
], ids=['large', 'jobs_given'])
def test_large_inputs_or_jobs_given_convert_on_a_local_cluster(tmp_path, setup, args, line):
    logs = fleet_logs(tmp_path)
    out = tmp_path / 'out'
    # Two CPUs for this process, whatever the machine has: a 2-worker cluster by default.
    printed = run(logs, out, f'import os\nos.sched_getaffinity = lambda pid: {{0, 1}}\n{setup}',
                  *args)
    lines = printed.splitlines()
    assert [x for x in lines if x.startswith('  converted ')] == [
        x for x in lines if x.startswith(line)], printed
    assert lines[[k for k, x in enumerate(lines) if x.startswith(line)][0] - 1].startswith(
        'convert_bag: 3 inputs: 3 converted, 0 skipped (complete), 0 failed, in ')
    assert lines[-1] == 'dask imported: True left running:', printed
    assert_converted_as_one_process_does(tmp_path, logs, out)


@pytest.mark.parametrize('tasks, workers, here', [
    ([30_000] * 4, 2, True),             # bench's small bags: about 1 s of work in all
    ([200_000] * 8, 2, False),           # 8 bags of 200,000
    ([200_000] * 8, 1, True),            # one worker never pays for its start
    ([1_600_000, 1_000, 1_000], 2, True),   # the longest task bounds the cluster
    ([200_000] * 2, 2, True),            # 3.6 s of work: 1.5 s of start and halves lose
    ([250_000] * 2, 2, False),           # 4.5 s: the cluster wins
    ([2_000_000], 2, True),              # one task: nothing to spread
])
def test_choose_weighs_the_clusters_start_against_the_work_it_spreads(tasks, workers, here):
    chose, line = fleet.choose(tasks, workers)
    assert chose == here, line
    where = 'in this process' if here else f'on a LocalCluster of {workers} workers'
    assert line.startswith(f'converted {where} ({sum(tasks):,} messages: about '), line
