"""convert_bag over many bags on Dask: parallel output equal to serial, failures contained.

Against a real engine: a LocalCluster that convert_bag starts itself (--jobs 2), and a
scheduler with 2 worker processes (`dask scheduler`, `dask worker`) started here, on
loopback, without dashboards.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time
import uuid

from distributed import Client
from mcap.reader import make_reader
import numpy as np
import pytest

import frame_converter as fc
from frame_converter import bag, bag_storage
from frame_converter.processes import DaskScheduler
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


def big_bag(path: Path) -> Path:
    """Write a bag of BIG messages, Odometry and Imu, fast (convert_bag's own writer)."""
    (odom, imu) = ros_records([('/ecef/odom', make_odom(R, t=(EPOCH, 0), pose_cov=np.eye(6))),
                               ('/ecef/imu', make_imu(w=[0.0, 0.0, 0.1], t=(EPOCH, 1000)))])
    writer = bag_storage.BagWriter(path, version=8, storage_plugin=bag.STORAGES['mcap'])
    writer.open()
    ids = [writer.add_connection(topic, msgtype, typestore=bag.JAZZY).id
           for topic, msgtype, _ in (odom, imu)]
    for k in range(BIG):
        writer.fast.record(ids[k % 2], 10 ** 18 + k * 1_000_000, (odom, imu)[k % 2][2])
    writer.close()
    return path


def partials(directory: Path) -> list[Path]:
    """Return the staging directories in `directory` (.NAME.*.partial)."""
    return sorted(directory.glob('.*.partial'))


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
    options = bag.Options.from_args(bag.parse_args([str(source), str(tmp_path / 'x'), *args]))
    got = []
    for part in range(3):
        opened = bag.open_source(source)
        try:
            assert len(list(opened.last_first(part) or [])) == [2, 4, 3][part]   # chunks
            bag.convert_source(opened, tmp_path / f'part{part}', options, part=part)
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


def test_a_running_scheduler_converts_them_and_a_bad_bag_fails_alone(tmp_path, scheduler,
                                                                     capsys):
    records = state_records()
    good = [write_bag(tmp_path / f'good_{k}', 'mcap', records) for k in range(2)]
    split = split_bag(tmp_path / 'split', 'mcap', [4, 6], records)
    # Readable at the start (its summary is whole), damaged within: it fails on a worker.
    bad = write_bag(tmp_path / 'bad', 'mcap', records * 300)
    damage(bad, 'corrupted')
    out = tmp_path / 'out'
    argv = [*map(str, [*good, bad, split]), '--output-dir', str(out), '--scheduler', scheduler,
            *STATE_ARGS]
    assert bag.main(argv) == 1
    printed, err = capsys.readouterr()
    assert f'convert_bag: {bad}: input {bad} is damaged: ' in err and 'Traceback' not in err
    assert f'  failed: {bad}: input {bad} is damaged' in printed
    assert 'convert_bag: 4 inputs: 3 converted, 0 skipped (complete), 1 failed' in printed
    assert sorted(p.name for p in out.iterdir()) == ['good_0_converted', 'good_1_converted',
                                                     'split_converted']
    want = read_bag(serial(good[0], tmp_path / 'serial', *STATE_ARGS))
    for name in ('good_0', 'good_1', 'split'):
        assert read_bag(out / f'{name}_converted') == want, name
    # A rerun converts only what is missing: the bad bag again (and fails again).
    assert bag.main(argv) == 1
    assert 'convert_bag: 4 inputs: 0 converted, 3 skipped (complete), 1 failed' in \
        capsys.readouterr().out


def stall_first_conversion(marker: str) -> None:
    """Make this worker's conversion wait to be killed, if no worker's did before (client.run)."""
    def stalled(*args, **kwargs):
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return stalled.original(*args, **kwargs)
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        time.sleep(300)
        raise AssertionError('not killed')

    stalled.original = bag._convert
    bag._convert = stalled


def unstall() -> None:
    bag._convert = getattr(bag._convert, 'original', bag._convert)


def test_a_worker_killed_during_a_task_is_replaced_and_the_task_rerun(tmp_path, scheduler):
    records = state_records()
    sources = [write_bag(tmp_path / f'drive_{k}', 'mcap', records) for k in range(3)]
    marker = tmp_path / 'stalled_pid'
    out = tmp_path / 'out'
    with Client(scheduler, timeout=30) as client:
        client.run(stall_first_conversion, str(marker))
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
            client.run(unstall)
        client.wait_for_workers(2, timeout=60)   # the nanny has started a new one
    assert proc.returncode == 0, err
    assert 'convert_bag: 3 inputs: 3 converted, 0 skipped (complete), 0 failed' in printed
    want = read_bag(serial(sources[0], tmp_path / 'serial'))
    for k in range(3):
        assert read_bag(out / f'drive_{k}_converted') == want
    assert not partials(out)


def test_ctrl_c_stops_the_cluster_it_started_and_a_rerun_completes(tmp_path, scheduler):
    logs = tmp_path / 'logs'
    logs.mkdir()
    for k in range(6):
        big_bag(logs / f'drive_{k}')
    out = tmp_path / 'out'
    marker = uuid.uuid4().hex
    proc = subprocess.Popen([sys.executable, '-m', 'frame_converter.bag', str(logs),
                             '--output-dir', str(out), '--jobs', '2'], cwd=ROOT,
                            env=run_env(marker), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        # A worker is writing (an attempt's directory in a staging directory).
        while not (out.exists() and any(any(p.iterdir()) for p in partials(out))):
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
