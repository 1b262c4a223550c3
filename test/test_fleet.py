"""convert_bag over many bags on Dask: parallel output equal to serial, failures contained.

Against a real engine: a LocalCluster that convert_bag starts itself (--jobs 2), and a
scheduler with 2 worker processes (`dask scheduler`, `dask worker`) started here, on
loopback, without dashboards; for the shared-filesystem check, one with a worker that sees
this machine's files and one that does not (in a mount namespace of its own). Faults come
as they do in use: signals (Ctrl-C, SIGKILL of a worker), runs killed before (their staging
directories left behind), Dask's own configuration (allowed-failures).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import contextlib
import functools
from importlib.util import find_spec
import math
import os
from pathlib import Path
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from typing import Any
import urllib.error
import urllib.request
import uuid

from distributed import Client, WorkerPlugin
from mcap.reader import make_reader
import numpy as np
import psutil
import pytest

import frame_converter as fc
from frame_converter import bag, bag_conversion, bag_storage, fleet
from frame_converter.processes import DaskScheduler, die_with_parent
from messages import make_imu, make_odom
from test_bag import assert_refused, damage, EPOCH, read_bag, ros_records, string_msg, \
    write_bag
from test_bag_inputs import split_bag

ROOT = Path(__file__).resolve().parents[1]
R = np.asarray(fc.geodetic2ecef(math.radians(45.2), math.radians(44.9), 350.0))   # m, r_eb^e
# The origin from the first fix whose horizontal std is within 1 m, with TF: the state a
# split file's task rebuilds (the origin, the latest fix, /tf_static written).
STATE_ARGS = ['-p', 'origin:=first_fix', '-p', 'origin_max_std:=1.0', '-p', 'publish_tf:=true']
BIG = 20_000   # messages of the bags a run is stopped in


def state_records() -> list[tuple[str, str, bytes]]:
    """Odometry and Imu whose conversion needs the state of earlier files, cut at 4 and 6.

    The first Odometry is refused as the origin (3 m), the second becomes it; the third,
    alone in the second file, is dropped, so the Imus of the second and third files borrow
    the second Odometry's fix, from two files back.
    """
    def odom(k: int, std: float, r: np.ndarray = R) -> tuple[str, object]:
        return ('/ecef/odom', make_odom(r + [k, 0.0, 0.0], v=[1.0, 0.0, 0.0],
                                        t=(EPOCH, 10_000_000 * k), pose_cov=std ** 2 * np.eye(6)))

    def imu(k: int) -> tuple[str, object]:
        return ('/ecef/imu', make_imu(w=[0.0, 0.0, 0.1], a=[0.1, 0.0, 9.8],
                                      t=(EPOCH, 10_000_000 * k + 5_000_000)))

    nan = R.copy()
    nan[1] = np.nan
    return [*ros_records([odom(0, 3.0), imu(0), odom(1, 0.1), imu(1),
                          odom(2, 0.1, nan), imu(2),
                          imu(3), odom(4, 0.1), imu(4)]), string_msg('last')]


def serial(source: Path, out: Path, *args: str) -> Path:
    bag.run([str(source), str(out), *args])
    return out


@functools.cache
def big_records() -> tuple[tuple[str, str, bytes], tuple[str, str, bytes]]:
    """Return big_bag's Odometry and Imu records, serialised once.

    Their CDR padding bytes are whatever the serialiser's memory held: each serialisation
    may give other bytes, and so other bags, whose outputs differ.
    """
    (odom, imu) = ros_records([('/ecef/odom', make_odom(R, t=(EPOCH, 0), pose_cov=np.eye(6))),
                               ('/ecef/imu', make_imu(w=[0.0, 0.0, 0.1], t=(EPOCH, 1000)))])
    return odom, imu


def big_bag(path: Path) -> Path:
    """Write a bag of BIG messages, Odometry and Imu, fast (convert_bag's own writer).

    Every one holds the same bytes, so their outputs are equal.
    """
    (odom, imu) = big_records()
    writer = bag_storage.BagWriter(path, version=8, storage_plugin=bag.STORAGES['mcap'])
    writer.open()
    ids = [writer.add_connection(topic, msgtype, typestore=bag_conversion.JAZZY).id
           for topic, msgtype, _ in (odom, imu)]
    for k in range(BIG):
        writer.fast.record(ids[k % 2], 10 ** 18 + k * 1_000_000, (odom, imu)[k % 2][2])
    writer.close()
    return path


def partials(directory: Path) -> list[Path]:
    """Return the staging directories in `directory` (.NAME.*.partial)."""
    return sorted(directory.glob('.*.partial'))


def attempts(directory: Path, name: str = '*') -> list[Path]:
    """Return the attempts' directories of tasks named `name` (a glob) in its staging ones.

    A task writes in one once a worker runs it (the staging directory also holds a lock).
    """
    return sorted(a for p in partials(directory) for a in p.glob(f'{name}.*') if a.is_dir())


def run_env(marker: str) -> dict[str, str]:
    """Return a convert_bag subprocess's environment, marked so its workers can be found."""
    return {**os.environ, 'FLEET_TEST_RUN': marker,
            'PYTHONPATH': os.pathsep.join([str(ROOT), str(ROOT / 'test')])}


def marked(marker: str) -> list[int]:
    """Return the live processes whose environment holds FLEET_TEST_RUN=marker."""
    found = []
    for proc in Path('/proc').iterdir():
        try:
            if proc.name.isdigit() and f'FLEET_TEST_RUN={marker}'.encode() in \
                    (proc / 'environ').read_bytes().split(b'\0') and \
                    (proc / 'stat').read_text().rsplit(')', 1)[1].split()[0] != 'Z':
                found.append(int(proc.name))
        except OSError:
            continue
    return found


@pytest.fixture(scope='module')
def scheduler(tmp_path_factory):
    """Start a Dask scheduler with 2 single-threaded worker processes, on loopback."""
    dask = DaskScheduler(tmp_path_factory.mktemp('dask'), run_env('scheduler'))
    try:
        yield dask.address
    finally:
        dask.close()


# --- parallel equals serial --------------------------------------------------------------------

def test_a_split_files_task_reads_the_earlier_files_back_from_their_end(tmp_path,
                                                                        monkeypatch):
    # A chunk a message: the fix each file's task rebuilds is the last converted Odometry
    # of the earlier files, read from their last chunks back (the third file's first Imu
    # takes the second file's last Odometry, not its first). The files' outputs, one after
    # the other, are the whole bag's (each task here, in this process).
    monkeypatch.setattr(bag_storage, 'CHUNK_SIZE', 1)
    odom = [('/ecef/odom', make_odom(R + [k, 0.0, 0.0], v=[1.0, 0.0, 0.0],
                                     t=(EPOCH, 10_000_000 * k), pose_cov=np.eye(6)))
            for k in range(4)]
    imu = [('/ecef/imu', make_imu(a=[0.1, 0.0, 9.8], t=(EPOCH, 10_000_000 * k + 5_000_000)))
           for k in range(5)]
    records = ros_records([odom[0], imu[0], odom[1], imu[1], odom[2], imu[2], imu[3],
                           odom[3], imu[4]])
    source = split_bag(tmp_path / 'split', 'mcap', [2, 6], records, bag_storage.BagWriter)
    args = ['-p', 'outputs:=[eci, ned]']
    whole = read_bag(serial(source, tmp_path / 'whole', *args))
    options = bag_conversion.Options.from_args(
        bag.parse_args([str(source), str(tmp_path / 'x'), *args]))
    got = []
    for part in range(3):
        opened = bag_conversion.open_source(source)
        try:
            assert len(list(opened.last_first(part) or [])) == [2, 4, 3][part]   # chunks
            bag_conversion.convert_source(opened, tmp_path / f'part{part}', options, part=part)
        finally:
            opened.close()
        got += read_bag(tmp_path / f'part{part}')[1]
    assert got == whole[1] and len([r for r in got if r[0] == '/eci/imu']) == 5


def test_bags_and_split_bags_convert_on_a_local_cluster_as_in_one_process(tmp_path):
    logs = tmp_path / 'logs'
    logs.mkdir()
    records = state_records()
    write_bag(logs / 'drive_a', 'mcap', records)
    write_bag(logs / 'drive_b', 'sqlite3', records[::-1])
    split_bag(logs / 'long_mcap', 'mcap', [4, 6], records)
    split_bag(logs / 'long_sqlite', 'sqlite3', [4, 6], records)
    out = tmp_path / 'out'
    # In a process of its own, as installed: the LocalCluster it starts is its children.
    result = subprocess.run([sys.executable, '-m', 'frame_converter.bag', str(logs),
                             '--output-dir', str(out), '--jobs', '2', *STATE_ARGS], cwd=ROOT,
                            env=run_env('local'), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    printed = result.stdout
    assert printed.count(' messages in ') == 4
    assert 'convert_bag: 4 inputs: 4 converted, 0 skipped (complete), 0 failed' in printed
    names = ['drive_a', 'drive_b', 'long_mcap', 'long_sqlite']
    assert sorted(p.name for p in out.iterdir()) == [f'{n}_converted' for n in names]
    for name in names:
        want = read_bag(serial(logs / name, tmp_path / f'serial_{name}', *STATE_ARGS))
        got = read_bag(out / f'{name}_converted')
        assert got == want, name
        assert {'/tf_static', '/ned/imu'} <= set(got[0])
    # A split input's output: one file per input file, each a whole MCAP to the mcap reader.
    files = sorted((out / 'long_mcap_converted').glob('*.mcap'))
    assert [f.name for f in files] == [f'long_mcap_converted_{k}.mcap' for k in range(3)]
    messages = []
    for f in files:
        with f.open('rb') as stream:
            reader = make_reader(stream)
            assert reader.get_summary() is not None
            messages += [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages()]
    assert messages == read_bag(out / 'long_mcap_converted')[1]
    assert len(list((out / 'long_sqlite_converted').glob('*.db3'))) == 3
    # The second file's Imu got the first file's fix: an ECI and a NED output.
    imus = [t for topic, t, _ in messages if topic == '/ned/imu']
    assert len(imus) == 4 and not partials(out)


def test_a_running_scheduler_converts_them_and_a_damaged_bag_says_what_it_lost(tmp_path,
                                                                             scheduler,
                                                                             capsys):
    records = state_records()
    good = [write_bag(tmp_path / f'good_{k}', 'mcap', records) for k in range(2)]
    split = split_bag(tmp_path / 'split', 'mcap', [4, 6], records)
    # Readable at the start (its summary is whole), damaged within: converted on a worker
    # as far as it reads, the loss said, status 3.
    bad = write_bag(tmp_path / 'bad', 'mcap', records * 300)
    damage(bad, 'corrupted')
    out = tmp_path / 'out'
    argv = [*map(str, [*good, bad, split]), '--output-dir', str(out), '--scheduler', scheduler,
            *STATE_ARGS]
    assert bag.main(argv) == bag.DAMAGED
    printed, err = capsys.readouterr()
    assert 'Traceback' not in err
    assert f'  damaged: input {bad}/bad.mcap is corrupt at byte ' in printed, printed
    assert "messages (the bag's summary) not read" in printed
    assert 'convert_bag: 4 inputs: 4 converted, 0 skipped (complete), 0 failed' in printed
    assert sorted(p.name for p in out.iterdir()) == ['bad_converted', 'good_0_converted',
                                                     'good_1_converted', 'split_converted']
    want = read_bag(serial(good[0], tmp_path / 'serial', *STATE_ARGS))
    for name in ('good_0', 'good_1', 'split'):
        assert read_bag(out / f'{name}_converted') == want, name
    # A rerun skips them all.
    assert bag.main(argv) == 0
    assert 'convert_bag: 4 inputs: 0 converted, 4 skipped (complete), 0 failed' in \
        capsys.readouterr().out


class StallFirstTask(WorkerPlugin):
    """The first task to start on any worker holds its worker until the test kills it.

    The worker that takes it writes its pid to `marker` and waits in the transition to
    'executing': whatever the task's thread does, the scheduler hears of no result before
    the kill, and sees the task's worker die with it.
    """

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def transition(self, key, start, finish, **kwargs):
        if finish != 'executing':
            return
        try:
            fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        time.sleep(300)
        raise AssertionError('not killed')


def test_a_worker_killed_during_a_task_is_replaced_and_the_task_rerun(tmp_path, scheduler):
    records = state_records()
    sources = [write_bag(tmp_path / f'drive_{k}', 'mcap', records) for k in range(3)]
    marker = tmp_path / 'stalled_pid'
    out = tmp_path / 'out'
    with Client(scheduler, timeout=30) as client:
        client.register_plugin(StallFirstTask(str(marker)), name='stall')
        try:
            proc = subprocess.Popen(
                [sys.executable, '-m', 'frame_converter.bag', *map(str, sources),
                 '--output-dir', str(out), '--scheduler', scheduler], cwd=ROOT,
                env=run_env('killed'), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                text=True)
            try:
                deadline = time.monotonic() + 60
                while not marker.exists() or not marker.read_text():
                    assert proc.poll() is None and time.monotonic() < deadline, \
                        proc.communicate()
                    time.sleep(0.02)
                os.kill(int(marker.read_text()), signal.SIGKILL)
                printed, err = proc.communicate(timeout=120)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
        finally:
            client.unregister_worker_plugin('stall')
        client.wait_for_workers(2, timeout=60)   # the nanny has started a new one
    assert proc.returncode == 0, err
    assert 'convert_bag: 3 inputs: 3 converted, 0 skipped (complete), 0 failed' in printed
    want = read_bag(serial(sources[0], tmp_path / 'serial'))
    for k in range(3):
        assert read_bag(out / f'drive_{k}_converted') == want
    assert not partials(out)


def start_on_a_local_cluster(tmp_path: Path, bags: int, *args: str,
                             env: dict[str, str] | None = None):
    """Start convert_bag on `bags` big bags with --jobs 2; return logs, out, marker, process.

    `env` is added to its environment.
    """
    logs = tmp_path / 'logs'
    logs.mkdir()
    for k in range(bags):
        big_bag(logs / f'drive_{k}')
    out = tmp_path / 'out'
    marker = uuid.uuid4().hex
    proc = subprocess.Popen([sys.executable, '-m', 'frame_converter.bag', str(logs),
                             '--output-dir', str(out), '--jobs', '2', *args], cwd=ROOT,
                            env={**run_env(marker), **(env or {})}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    return logs, out, marker, proc


def test_ctrl_c_stops_the_cluster_it_started_and_a_rerun_completes(tmp_path, scheduler):
    logs, out, marker, proc = start_on_a_local_cluster(tmp_path, 6)
    try:
        deadline = time.monotonic() + 120
        # A worker is writing (an attempt's directory in a staging directory).
        while not attempts(out):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.02)
        workers = marked(marker)
        assert len(workers) >= 3   # convert_bag and its 2 workers
        proc.send_signal(signal.SIGINT)
        printed, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 128 + signal.SIGINT, err
    assert err.splitlines()[-1] == ('convert_bag: stopped by SIGINT; no partial output written '
                                    '(outputs completed before are kept: a rerun skips them)')
    assert 'Traceback' not in err
    assert marked(marker) == []   # no worker left running
    assert not partials(out)
    done = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert len(done) < 6
    # The rerun: what was complete is skipped, the rest converted, all as one process does.
    assert bag.main([str(logs), '--output-dir', str(out), '--scheduler', scheduler]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name in done} == done
    want = read_bag(serial(logs / 'drive_0', tmp_path / 'serial'))
    for k in range(6):
        assert read_bag(out / f'drive_{k}_converted') == want


# --- bad input ---------------------------------------------------------------------------------

def closed_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.mark.parametrize('case, words', [
    ('missing', 'input {tmp}/nothing does not exist'),
    ('no bag', 'input {tmp}/notes.txt is no bag'),
    ('holds no bag', 'input {tmp}/empty holds no bag'),
    ('twice', 'input {tmp}/logs/a is given twice'),
    ('twice through its directory', 'input {tmp}/logs/a is given twice'),
    ('output a file', 'output directory {tmp}/notes.txt is a file'),
    ('scheduler', 'scheduler tcp://127.0.0.1:{port} does not answer'),
])
def test_bad_input_is_refused_in_one_line(tmp_path, capsys, case, words):
    (tmp_path / 'notes.txt').write_text('hello')
    (tmp_path / 'empty').mkdir()
    (tmp_path / 'empty' / 'readme.md').write_text('nothing here')
    logs = tmp_path / 'logs'
    logs.mkdir()
    write_bag(logs / 'a', 'mcap', state_records())
    port = closed_port()
    out = ['--output-dir', str(tmp_path / 'out')]
    argv = {
        'missing': [str(logs / 'a'), str(tmp_path / 'nothing'), *out],
        'no bag': [str(tmp_path / 'notes.txt'), *out],
        'holds no bag': [str(tmp_path / 'empty'), *out],
        'twice': [str(logs / 'a'), str(logs / 'a'), *out],
        'twice through its directory': [str(logs / 'a'), str(logs), *out],
        'output a file': [str(logs / 'a'), '--output-dir', str(tmp_path / 'notes.txt')],
        'scheduler': [str(logs / 'a'), *out, '--scheduler', f'tcp://127.0.0.1:{port}'],
    }[case]
    assert_refused(tmp_path, capsys, argv, words.format(tmp=tmp_path, port=port))


# --- the outputs of a run that stopped ---------------------------------------------------------

@pytest.mark.parametrize('fleet', [True, False], ids=['output_dir', 'input_output'])
def test_ctrl_c_between_overwrites_two_renames_leaves_a_whole_output(tmp_path, capsys,
                                                                      monkeypatch, fleet):
    # --overwrite moves the old output aside into the staging directory, then renames the
    # new one into place: a Ctrl-C in between (here raised right after the first rename,
    # through a wrapper of Path.rename, there being no other seam at that instant) waits
    # for the second, and the output is the new bag, whole; never neither.
    source = write_bag(tmp_path / 'drive', 'mcap', state_records())
    out = tmp_path / 'out'
    output = out / 'drive_converted'
    argv = [str(source), '--output-dir', str(out), '--jobs', '1'] if fleet else \
        [str(source), str(output)]
    out.mkdir()
    assert bag.main(argv) == 0
    old = read_bag(output)
    capsys.readouterr()
    rename = Path.rename
    moved = []

    def interrupted(self: Path, target: Path) -> Path:
        renamed = rename(self, target)
        if self == output and not moved:   # the old output, moved aside
            moved.append(target)
            signal.raise_signal(signal.SIGINT)
        return renamed

    monkeypatch.setattr(Path, 'rename', interrupted)
    assert bag.main([*argv, '--overwrite', '--storage', 'sqlite3']) == 128 + signal.SIGINT
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert moved and err.splitlines()[-1].startswith('convert_bag: stopped by SIGINT'), err
    assert sorted(p.name for p in output.iterdir()) == ['drive_converted.db3', 'metadata.yaml']
    assert read_bag(output) == old
    assert sorted(p.name for p in out.iterdir()) == ['drive_converted']   # no staging left


@pytest.mark.parametrize('fleet', [True, False], ids=['output_dir', 'input_output'])
def test_ctrl_c_as_the_staging_directory_appears_leaves_none(tmp_path, capsys, monkeypatch,
                                                             fleet):
    # A Ctrl-C the instant the staging directory exists (raised through a wrapper of
    # tempfile.mkdtemp, there being no other seam at that instant) finds its cleanup in
    # place: nothing is left beside the output.
    source = write_bag(tmp_path / 'drive', 'mcap', state_records())
    out = tmp_path / 'out'
    out.mkdir()
    argv = [str(source), '--output-dir', str(out), '--jobs', '1'] if fleet else \
        [str(source), str(out / 'drive_converted')]
    mkdtemp = tempfile.mkdtemp
    made = []

    def interrupted(*args: Any, **kwargs: Any) -> str:
        path = mkdtemp(*args, **kwargs)
        if path.endswith('.partial'):
            made.append(path)
            signal.raise_signal(signal.SIGINT)
        return path

    monkeypatch.setattr(tempfile, 'mkdtemp', interrupted)
    assert bag.main(argv) == 128 + signal.SIGINT
    monkeypatch.undo()
    assert made and capsys.readouterr().err.splitlines()[-1].startswith(
        'convert_bag: stopped by SIGINT')
    assert list(out.iterdir()) == []


def staging_of(output: Path, attempt_bytes: int = 0, lock: bool = True) -> Path:
    """Make a staging directory of `output` as a run leaves it: its lock file, an attempt."""
    staging = Path(tempfile.mkdtemp(prefix=f'.{output.name}.', suffix='.partial',
                                    dir=output.parent))
    if lock:
        (staging / 'lock').touch()
    attempt = Path(tempfile.mkdtemp(prefix=f'{output.name}.', dir=staging)) / output.name
    attempt.mkdir()
    (attempt / f'{output.name}.mcap').write_bytes(b'\0' * attempt_bytes)
    return staging


def hold_lock(path: Path) -> subprocess.Popen[str]:
    """Start a process that holds an flock on `path` (as a live run holds its staging's)."""
    proc = subprocess.Popen(
        [sys.executable, '-c', 'import fcntl, sys, time\n'
         'f = open(sys.argv[1])\nfcntl.flock(f, fcntl.LOCK_EX)\nprint("held", flush=True)\n'
         'time.sleep(120)', str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline() == 'held\n'
    return proc


def test_a_rerun_removes_the_staging_a_killed_run_left_and_says_so(tmp_path, capsys):
    # A killed run (SIGKILL, a crash, a power cut) leaves its staging directory: the rerun
    # removes those of its outputs whose lock no process holds, and says what it removed.
    # A live run's (its lock held, by another process), one without a lock file (a run's
    # in its first microseconds, or convert_bag IN OUT's) and another output's are kept.
    source = write_bag(tmp_path / 'drive', 'mcap', state_records())
    out = tmp_path / 'out'
    out.mkdir()
    output = out / 'drive_converted'
    stale = staging_of(output, attempt_bytes=5000)
    live, unlocked = staging_of(output, 300), staging_of(output, 300, lock=False)
    other = staging_of(out / 'other_converted', 300)
    holder = hold_lock(live / 'lock')
    try:
        assert bag.main([str(source), '--output-dir', str(out), '--jobs', '1']) == 0
        assert holder.poll() is None
    finally:
        holder.kill()
        holder.communicate()
    err = capsys.readouterr().err
    assert err == (f'convert_bag: removed {stale} (5.0 kB), the staging of a run that '
                   'stopped\n')
    assert not stale.exists()
    assert partials(out) == sorted([live, unlocked, other])
    for kept in (live, unlocked, other):
        assert sum(1 for _ in kept.rglob('*.mcap')) == 1
    assert read_bag(output) == read_bag(serial(source, tmp_path / 'serial'))


def test_a_rerun_puts_back_the_output_a_killed_overwrite_had_moved_aside(tmp_path, capsys):
    # Killed between --overwrite's two renames: the old output is in the staging
    # directory, as `replaced`, and none under its name. The rerun puts it back.
    source = write_bag(tmp_path / 'drive', 'mcap', state_records())
    out = tmp_path / 'out'
    argv = [str(source), '--output-dir', str(out), '--jobs', '1']
    assert bag.main(argv) == 0
    output = out / 'drive_converted'
    old = read_bag(output)
    stale = staging_of(output, 100)
    output.rename(stale / 'replaced')
    capsys.readouterr()
    assert bag.main(argv) == 0
    printed, err = capsys.readouterr()
    removed, put_back = err.splitlines()
    assert removed.startswith(f'convert_bag: removed {stale} (')
    assert put_back == (f'convert_bag: put back {output}, which that run had moved aside to '
                        'replace it (--overwrite)')
    assert 'convert_bag: 1 input: 0 converted, 1 skipped (complete), 0 failed' in printed
    assert read_bag(output) == old and partials(out) == []


# --- a shared filesystem -----------------------------------------------------------------------

def can_unshare() -> bool:
    """Return if this process may start one in a mount namespace of its own (unshare -m)."""
    try:
        return subprocess.run(['unshare', '-m', 'sh', '-c', 'mount -t tmpfs tmpfs /mnt'],
                              capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.fixture(scope='module')
def one_worker(tmp_path_factory):
    """Start a Dask scheduler with one worker process that sees this machine's files."""
    dask = DaskScheduler(tmp_path_factory.mktemp('dask1'), run_env('one_worker'), workers=1)
    try:
        yield dask.address
    finally:
        dask.close()


WORKER = [sys.executable, '-m', 'distributed.cli.dask_worker', '--no-nanny', '--nthreads', '1',
          '--host', '127.0.0.1', '--no-dashboard', '--dashboard-address', '127.0.0.1:0']
SHARED = ('; with --scheduler, the inputs and the output directory must be on a filesystem '
          'the workers share, at the same paths')


@pytest.mark.parametrize('hidden', ['input', 'output directory', 'package'])
def test_a_worker_that_does_not_share_the_files_is_refused_before_any_task(tmp_path, capsys,
                                                                           one_worker,
                                                                           hidden):
    # A second worker joins, on this machine but in a mount namespace of its own where an
    # empty tmpfs covers the inputs' directory, or the output directory: as a worker of
    # another machine without the shared filesystem (or with it at another path) sees them.
    # Or one without frame_converter (not on its PYTHONPATH). The run is refused in one
    # line naming that worker and what it misses; nothing is converted, nothing left in the
    # output directory.
    if hidden != 'package' and not can_unshare():
        pytest.skip('needs mount namespaces (unshare -m, as root)')
    logs, out = tmp_path / 'logs', tmp_path / 'out'
    logs.mkdir()
    out.mkdir()
    sources = [write_bag(logs / f'drive_{k}', 'mcap', state_records()) for k in range(2)]
    env = run_env('unshared')
    if hidden == 'package':
        command = [*WORKER, one_worker]
        del env['PYTHONPATH']
    else:
        command = ['unshare', '-m', 'sh', '-c', 'mount -t tmpfs tmpfs "$0" && exec "$@"',
                   str(logs if hidden == 'input' else out), *WORKER, one_worker]
    worker = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, preexec_fn=die_with_parent)
    try:
        with Client(one_worker, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
            (address,) = [a for a, pid in client.run(os.getpid).items() if pid == worker.pid]
        argv = [*map(str, sources), '--output-dir', str(out), '--scheduler', one_worker]
        assert bag.main(argv) == 1
        printed, err = capsys.readouterr()
        assert err == {
            'input': f'convert_bag: worker {address} does not see input {sources[0]}{SHARED}\n',
            'output directory': f'convert_bag: worker {address} does not see output directory '
                                f'{out} as this machine does{SHARED}\n',
            'package': f'convert_bag: worker {address} cannot run convert_bag: '
                       'ModuleNotFoundError("No module named \'frame_converter\'"); with '
                       '--scheduler, every worker needs this package installed, and this '
                       "machine's Dask\n"}[hidden]
        assert printed == '' and list(out.iterdir()) == []
    finally:
        worker.terminate()
        worker.communicate(timeout=30)
        with Client(one_worker, timeout=30) as client:   # gone before the next test
            deadline = time.monotonic() + 30
            while len(client.scheduler_info()['workers']) > 1 and time.monotonic() < deadline:
                time.sleep(0.05)


def test_worker_view_says_what_a_worker_misses_of_the_runs_paths(tmp_path):
    # What each worker runs (client.run) before any task: the inputs as this machine sees
    # them (their files and sizes), and a staging directory made in each output directory.
    source = write_bag(tmp_path / 'drive', 'mcap', state_records())
    single = tmp_path / 'drive.mcap'
    single.write_bytes(next(source.glob('*.mcap')).read_bytes())
    staging = Path(tempfile.mkdtemp(suffix='.partial', dir=tmp_path))
    inputs = [(str(p), sorted((f.name, f.stat().st_size) for f in p.iterdir()) if p.is_dir()
               else [(p.name, p.stat().st_size)]) for p in (source, single)]
    assert fleet.worker_view(inputs, [str(staging)]) is None
    assert list(staging.iterdir()) == []   # its probe of the output directory, removed
    gone = tmp_path / 'gone'
    assert fleet.worker_view([*inputs, (str(gone), [])], [str(staging)]) == \
        f'does not see input {gone}'
    path, files = inputs[0]
    other = [(name, size + 1) for name, size in files]
    assert fleet.worker_view([(path, other)], [str(staging)]) == \
        f'sees input {path} with other files or sizes than this machine does'
    assert fleet.worker_view([(path, files[:1])], [str(staging)]) == \
        f'sees input {path} with other files or sizes than this machine does'
    elsewhere = tmp_path / 'converted' / '.x.partial'
    assert fleet.worker_view(inputs, [str(staging), str(elsewhere)]) == \
        f'does not see output directory {elsewhere.parent} as this machine does'


# --- a split bag's failing part ----------------------------------------------------------------

def writing_in(pids: list[int], directory: str) -> int | None:
    """Return the first of `pids` with a file open below `directory`, or None."""
    for pid in pids:
        try:
            fds = list(Path(f'/proc/{pid}/fd').iterdir())
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink(fd).startswith(directory):
                    return pid
            except OSError:
                continue
    return None


def test_a_split_bags_file_whose_worker_dies_is_named(tmp_path):
    # The worker converting the second file of a split bag dies (SIGKILL, as the OOM
    # killer's); with Dask's allowed-failures at 0 (its configuration, from the environment)
    # the task fails at once with KilledWorker. The bag's error names that file, not the
    # first (nor none): the other files convert, on the other worker.
    N = 100_000   # messages of the second file: its conversion outlasts the search
    (odom, imu) = big_records()
    records = state_records()
    records = [*records[:4], *[(odom, imu)[k % 2] for k in range(N)], *records[4:]]
    source = split_bag(tmp_path / 'split', 'mcap', [4, 4 + N], records, bag_storage.BagWriter)
    out = tmp_path / 'out'
    marker = uuid.uuid4().hex
    proc = subprocess.Popen([sys.executable, '-m', 'frame_converter.bag', str(source),
                             '--output-dir', str(out), '--jobs', '2'], cwd=ROOT,
                            env={**run_env(marker),
                                 'DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES': '0'},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while True:   # the worker writing the second file's bag
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            started = attempts(out, 'split_converted_1')
            pid = started and writing_in([p for p in marked(marker) if p != proc.pid],
                                         str(started[0]))
            if pid:
                break
            time.sleep(0.005)
        os.kill(pid, signal.SIGKILL)
        printed, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    reason = 'its worker died during the conversion as often as Dask allows (allowed-failures)'
    assert f'convert_bag: {source}: file split_1.mcap: {reason}\n' in err, err
    assert f'  failed: {source}: file split_1.mcap: {reason}' in printed
    assert 'Traceback' not in err and list(out.iterdir()) == []
    assert marked(marker) == []


# --- the dashboard -----------------------------------------------------------------------------

def http_get(url: str) -> tuple[int, str]:
    """Return the status and body of a GET of `url` (HTTP errors too)."""
    try:
        with urllib.request.urlopen(url, timeout=10) as answer:
            return answer.status, answer.read().decode(errors='replace')
    except urllib.error.HTTPError as exc:
        return exc.code, ''


def speaks_http(port: int) -> bool:
    """Return if the server on loopback `port` waits for the client to speak first.

    A Dask server speaks first (its handshake, at once): it is not probed with bytes it
    would take for a message, and log as an error. An HTTP server waits.
    """
    with socket.create_connection(('127.0.0.1', port), timeout=10) as s:
        s.settimeout(0.5)
        try:
            return s.recv(1) == b''   # b'': closed at once, no Dask server
        except TimeoutError:
            return True


def http_servers(pids: list[int]) -> dict[int, list[int]]:
    """Return the loopback TCP ports each of `pids` listens on with an HTTP server."""
    listening = {}
    for pid in pids:
        with contextlib.suppress(psutil.Error):
            listening[pid] = [c.laddr.port for c in psutil.Process(pid).net_connections('tcp')
                              if c.status == psutil.CONN_LISTEN]
    with ThreadPoolExecutor(max_workers=16) as pool:
        http = dict(zip([p for ports in listening.values() for p in ports],
                        pool.map(speaks_http, [p for ports in listening.values() for p in ports])))
    return {pid: sorted(p for p in ports if http[p]) for pid, ports in listening.items()}


# Every route of Dask's HTTP servers (a scheduler's and a worker's).
DASK_PAGES = ['/status', '/health', '/info/main/workers.html', '/json/counts.json',
              '/metrics', '/statics/']


@pytest.mark.parametrize('dashboard', [False, True])
def test_the_local_cluster_serves_a_dashboard_only_with_dashboard(tmp_path, dashboard):
    # Without --dashboard no process of the run answers HTTP (the scheduler's server and
    # the workers' listen, on loopback, with no pages); with it, the address printed
    # answers, while the run is on. The workers wait (held_tasks) until every
    # server has been probed: a loaded machine once ended the run during the probes.
    hold = tmp_path / 'hold'
    hold.touch()
    logs, out, marker, proc = start_on_a_local_cluster(
        tmp_path, 4, *(['--dashboard'] if dashboard else []),
        env={'FLEET_TEST_HOLD': str(hold), 'DASK_DISTRIBUTED__WORKER__PRELOAD': '["held_tasks"]'})
    try:
        deadline = time.monotonic() + 120
        while len(list(tmp_path.glob('hold.*'))) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.01)
        # Both workers are held: the cluster is up, its workers too.
        servers = http_servers(marked(marker))
        answers = {(pid, port, page): http_get(f'http://127.0.0.1:{port}{page}')
                   for pid, ports in servers.items() for port in ports for page in DASK_PAGES}
        alive = proc.poll() is None
        held = attempts(out) == []
        hold.unlink()
        printed, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert alive and held, 'the run ended, or converted, before its servers were probed'
    assert proc.returncode == 0 and 'Traceback' not in err, err
    # convert_bag's (the scheduler's) and its 2 workers' (not the resource tracker's).
    assert len([ports for ports in servers.values() if ports]) == 3 and servers[proc.pid]
    served = {key: answer for key, answer in answers.items() if answer[0] != 404}
    lines = [line for line in err.splitlines() if 'dashboard' in line]
    if not dashboard:
        assert served == {} and lines == [], (served, lines)
        return
    (line,) = lines
    link = line.split()[3]
    assert re.fullmatch(r'http://127\.0\.0\.1:\d+/status', link), line
    assert line.endswith('(its plots need Bokeh, which is not installed: pip install bokeh)') \
        == (find_spec('bokeh') is None)
    port = int(link.split(':')[2].split('/')[0])
    assert port in servers[proc.pid]   # convert_bag's: the scheduler's
    assert served[proc.pid, port, '/status'][0] == 200
    assert served[proc.pid, port, '/json/counts.json'][1].startswith('{')


# --- Ctrl-C while the cluster starts -----------------------------------------------------------

# convert_bag, then a second later the processes it left running (their pids on stdout's
# last line): Dask's worker processes, not multiprocessing's resource tracker.
RUN_THEN_LIST = """
import sys, time
import psutil
from frame_converter.bag import main
status = main(sys.argv[1:])
time.sleep(1.0)
left = [p.pid for p in psutil.Process().children(recursive=True)
        if p.status() != psutil.STATUS_ZOMBIE
        and not any('resource_tracker' in a for a in p.cmdline())]
print('left running:', *left, flush=True)
sys.exit(status)
"""


@pytest.mark.parametrize('group, delay', [(False, 0.0), (False, 0.3), (False, 0.8),
                                          (True, 0.3)])
def test_ctrl_c_while_the_cluster_starts_leaves_no_worker_running(tmp_path, group, delay):
    # SIGINT `delay` s after the first process of the LocalCluster starting (multiprocessing's
    # resource tracker or a worker): convert_bag stops with 130, its workers stopped before
    # it returns (not at its exit), and nothing is converted.
    logs = tmp_path / 'logs'
    logs.mkdir()
    for k in range(2):
        write_bag(logs / f'drive_{k}', 'mcap', state_records())
    out = tmp_path / 'out'
    marker = uuid.uuid4().hex
    proc = subprocess.Popen([sys.executable, '-c', RUN_THEN_LIST, str(logs), '--output-dir',
                             str(out), '--jobs', '2'], cwd=ROOT, env=run_env(marker),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=group)
    try:
        deadline = time.monotonic() + 120
        while not [p for p in marked(marker) if p != proc.pid]:
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.005)
        time.sleep(delay)
        started = attempts(out)   # a task ran: the cluster had started
        if group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        printed, err = proc.communicate(timeout=60)
        stopped = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert not started
    assert proc.returncode == 128 + signal.SIGINT, err
    assert err.splitlines()[-1] == ('convert_bag: stopped by SIGINT; no partial output written '
                                    '(outputs completed before are kept: a rerun skips them)')
    # On a terminal (`group`: Ctrl-C signals the process group, the workers starting
    # too) the workers that were starting die of it, saying so (KeyboardInterrupt).
    assert group or 'Traceback' not in err
    assert printed.splitlines()[-1] == 'left running:', (printed, err)
    assert stopped < 15, stopped
    assert marked(marker) == [] and list(out.iterdir()) == []
