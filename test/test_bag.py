"""convert_bag: the same outputs as the running node, every topic copied, bad input refused."""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path
import signal
import sqlite3
import subprocess
import sys
import time

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
import yaml

import frame_converter as fc
from frame_converter import bag, bag_input, bag_reader, bag_storage
from frame_converter.processes import run_installed
from messages import make_imu, make_odom, wxyz_to_xyzw
from node_harness import Harness, RELIABLE

STORAGES = ['sqlite3', 'mcap']
PLUGINS = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
TYPES = {Odometry: 'nav_msgs/msg/Odometry', Imu: 'sensor_msgs/msg/Imu'}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
EPOCH = 1_765_000_000          # s, a Unix-epoch stamp (2025-12-06)
LOG_START = EPOCH * 10 ** 9    # ns
OUTPUT_TOPICS = ['/eci/odom', '/ned/odom', '/enu/odom', '/eci/imu', '/ned/imu', '/enu/imu']
FEED_TIMEOUT = 5.0             # s for the in-process node to take one message


# --- bags ------------------------------------------------------------------------------------

def write_bag(path: Path, storage: str, records: list[tuple[str, str, bytes]],
              cls: type[Writer] = Writer) -> Path:
    """Write (topic, type, CDR bytes) records at log times 1 ms apart; return `path`."""
    with cls(path, version=8, storage_plugin=PLUGINS[storage]) as writer:
        conns = {}
        for k, (topic, msgtype, data) in enumerate(records):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            writer.write(conns[topic], LOG_START + k * 1_000_000, data)
    return path


def ros_records(msgs: list[tuple[str, object]]) -> list[tuple[str, str, bytes]]:
    return [(topic, TYPES[type(m)], serialize_message(m)) for topic, m in msgs]


def read_bag(path: Path) -> tuple[dict[str, str], list[tuple[str, int, bytes]]]:
    """Return {topic: type} and every (topic, log time, bytes), in bag order."""
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        return types, [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


def string_msg(text: str) -> tuple[str, str, bytes]:
    msg = TYPESTORE.types['std_msgs/msg/String'](data=text)
    return ('/chatter', 'std_msgs/msg/String',
            bytes(TYPESTORE.serialize_cdr(msg, 'std_msgs/msg/String')))


# --- the sequence ------------------------------------------------------------------------------

def covariance(n: int, scale: float, seed: int) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(n, n))
    return scale * (a @ a.T + n * np.eye(n))


def not_provided(n: int) -> np.ndarray:
    cov = np.zeros(n * n)
    cov[0] = -1.0
    return cov


def sequence() -> list[tuple[str, object]]:
    """Odometry and Imu interleaved, 10 Hz, Unix-epoch stamps; valid and malformed ones."""
    lat, lon, h = math.radians(45.2), math.radians(44.9), 350.0
    r0 = fc.geodetic2ecef(lat, lon, h)
    q = wxyz_to_xyzw(fc.dcm2quat(fc.ned_dcm(lat, lon).T @ fc.euler2dcm(0.1, -0.05, 1.2)))
    msgs: list[tuple[str, object]] = []
    for k in range(12):
        t = (EPOCH + k // 10, (k % 10) * 100_000_000 + 123)
        r = r0 + [3.0 * k, -2.0 * k, 0.5 * k]
        marked = k % 3 == 0
        msgs.append(('ecef/odom', make_odom(
            r, v=[12.0, 0.4, -0.1], w=[0.01, -0.02, 0.05], q_xyzw=q, t=t,
            pose_cov=not_provided(6) if marked else covariance(6, 0.1, k),
            twist_cov=covariance(6, 0.01, 100 + k))))
        msgs.append(('ecef/imu', make_imu(
            q_xyzw=q, w=[0.001 * k, 0.02, -0.03], a=[0.2, -0.1, 0.05], t=t,
            q_cov=covariance(3, 1e-4, 200 + k), w_cov=not_provided(3) if k % 4 == 1
            else covariance(3, 1e-6, 300 + k), a_cov=covariance(3, 1e-3, 400 + k))))
    late = (EPOCH + 5, 0)   # beyond max_odom_age of the last Odometry: no ECI Imu
    nan_r = r0.copy()
    nan_r[1] = np.nan
    msgs += [
        ('ecef/imu', make_imu(q_xyzw=q, w=[0.0, 0.0, 0.1], t=late)),
        ('ecef/imu', make_imu(q_xyzw=q, w=[0.0, 0.0, 0.1], t=late, frame_id='imu_link',
                              q_cov=covariance(3, 1e-4, 7))),
        ('ecef/odom', make_odom(nan_r, q_xyzw=q, t=late)),
        ('ecef/odom', make_odom(r0, q_xyzw=(0.0, 0.0, 0.0, 0.0), t=late)),
        ('ecef/odom', make_odom(r0, q_xyzw=q, t=late, frame_id='map')),
        ('ecef/odom', make_odom(r0, q_xyzw=q, t=(EPOCH, 1_500_000_000))),
        ('ecef/imu', make_imu(q_xyzw=(0.5, 0.0, 0.0, 0.5), t=late)),
        ('ecef/imu', make_imu(q_xyzw=q, t=late, w_cov=np.full(9, np.inf))),
        ('ecef/odom', make_odom(r0 + 1.0, q_xyzw=q, t=(EPOCH + 6, 0))),
        ('ecef/imu', make_imu(q_xyzw=q, a=[1.0, 0.0, 0.0], t=(EPOCH + 6, 1000))),
    ]
    return msgs


MODES = list(itertools.product(['fixed', 'local_level'], ['child', 'parent'],
                               ['groves', 'gcrs']))


def params_file(path: Path, ned_mode: str, twist_frame: str, eci_model: str) -> Path:
    params = {'latitude': 45.0, 'longitude': 45.0, 'altitude': 120.0, 't0': float(EPOCH),
              'outputs': ['eci', 'ned', 'enu'], 'ned_mode': ned_mode,
              'twist_frame': twist_frame, 'eci_model': eci_model, 'dut1': -0.03,
              'polar_motion_x': 0.1, 'polar_motion_y': 0.3,
              # For the live node only: the burst of Imu must not be lost on the way.
              'qos_overrides': {'/ecef/imu': {'subscription': {'reliability': 'reliable',
                                                               'depth': 100}}}}
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}))
    return path


def through_the_node(params: Path, msgs: list[tuple[str, object]]):
    """Feed msgs one by one to the in-process node; return its outputs and counters."""
    h = Harness(cli_args=['--ros-args', '--params-file', str(params)])
    try:
        for topic in OUTPUT_TOPICS:
            h.listen(topic, Odometry if topic.endswith('odom') else Imu)
        h.wait_connected()
        node = h.node
        for k, (topic, msg) in enumerate(msgs):
            (h.odom_pub if topic == 'ecef/odom' else h.imu_pub).publish(msg)
            # One at a time: the Imu's ECI output depends on the Odometry before it.
            assert h.spin_until(lambda n=k + 1: sum(node.pipeline.received.values()) == n,
                                FEED_TIMEOUT)
        published = {f'/{k}': v for k, v in node.pipeline.published.items()}
        assert h.spin_until(lambda: all(len(h.inbox[t]) == published.get(t, 0)
                                        for t in OUTPUT_TOPICS), FEED_TIMEOUT)
        return dict(h.inbox), dict(node.pipeline.dropped), dict(node.pipeline.skipped)
    finally:
        h.close()


def assert_same_odometry(a: Odometry, b: Odometry) -> None:
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id,
            a.child_frame_id) == (b.header.stamp.sec, b.header.stamp.nanosec,
                                  b.header.frame_id, b.child_frame_id)
    pa, pb, ta, tb = a.pose.pose, b.pose.pose, a.twist.twist, b.twist.twist
    close = np.testing.assert_allclose
    close([pa.position.x, pa.position.y, pa.position.z],
          [pb.position.x, pb.position.y, pb.position.z], rtol=0, atol=1e-9)   # m
    close([ta.linear.x, ta.linear.y, ta.linear.z], [tb.linear.x, tb.linear.y, tb.linear.z],
          rtol=0, atol=1e-9)   # m/s
    o, p = pa.orientation, pb.orientation
    close([o.x, o.y, o.z, o.w], [p.x, p.y, p.z, p.w], rtol=0, atol=1e-12)
    close([ta.angular.x, ta.angular.y, ta.angular.z],
          [tb.angular.x, tb.angular.y, tb.angular.z], rtol=0, atol=1e-12)   # rad/s
    close(a.pose.covariance, b.pose.covariance, rtol=1e-12, atol=1e-18)
    close(a.twist.covariance, b.twist.covariance, rtol=1e-12, atol=1e-18)


def assert_same_imu(a: Imu, b: Imu) -> None:
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id) == \
        (b.header.stamp.sec, b.header.stamp.nanosec, b.header.frame_id)
    close = np.testing.assert_allclose
    o, p = a.orientation, b.orientation
    close([o.x, o.y, o.z, o.w], [p.x, p.y, p.z, p.w], rtol=0, atol=1e-12)
    w, x = a.angular_velocity, b.angular_velocity
    close([w.x, w.y, w.z], [x.x, x.y, x.z], rtol=0, atol=1e-12)   # rad/s
    f, g = a.linear_acceleration, b.linear_acceleration
    close([f.x, f.y, f.z], [g.x, g.y, g.z], rtol=0, atol=1e-9)   # m/s^2
    for name in ('orientation_covariance', 'angular_velocity_covariance',
                 'linear_acceleration_covariance'):
        close(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-18)


class RecordingMessages(bag_reader.BagMessages):
    """BagMessages that keeps every instance, to see which way the input was read."""

    made: list[bag_reader.BagMessages] = []

    def __init__(self, reader: Reader, parts=None) -> None:
        super().__init__(reader, parts)
        self.made.append(self)


@pytest.mark.parametrize('ned_mode, twist_frame, eci_model', MODES)
def test_the_bag_converts_as_the_node_publishes(tmp_path, monkeypatch, ned_mode, twist_frame,
                                                eci_model):
    # Inputs of rosbags' Writer (SQLite; MCAP in one chunk, which rosbags' chunk reader
    # reads) and of BagWriter (MCAP in many small chunks, which bag_reader reads itself).
    monkeypatch.setattr(bag_storage, 'CHUNK_SIZE', 2048)
    monkeypatch.setattr(bag_input, 'BagMessages', RecordingMessages)
    RecordingMessages.made.clear()
    msgs = sequence()
    params = params_file(tmp_path / 'params.yaml', ned_mode, twist_frame, eci_model)
    live, dropped, skipped = through_the_node(params, msgs)
    # The sequence exercises what it claims to: drops, skips and every output topic.
    assert sum(dropped.values()) == 6 and skipped['eci'] >= 1
    assert all(live[t] for t in OUTPUT_TOPICS)
    for storage, writer in [*((s, Writer) for s in STORAGES), ('mcap', bag_storage.BagWriter)]:
        name = f'{storage}_{writer.__name__}'
        source = write_bag(tmp_path / f'in_{name}', storage,
                           ros_records([(f'/{t}', m) for t, m in msgs]), writer)
        out = tmp_path / f'out_{name}'
        summary = bag.run([str(source), str(out), '--params-file', str(params)])
        types, records = read_bag(out)
        for topic in OUTPUT_TOPICS:
            cls = Odometry if topic.endswith('odom') else Imu
            assert types[topic] == TYPES[cls]
            got = [deserialize_message(d, cls) for t, _, d in records if t == topic]
            assert len(got) == len(live[topic]), topic
            for a, b in zip(got, live[topic]):
                (assert_same_odometry if cls is Odometry else assert_same_imu)(a, b)
        assert {k: v for k, v in summary.dropped.items() if v} == dropped
        assert {k: v for k, v in summary.skipped.items() if v} == skipped
        assert summary.storage == storage
        read = RecordingMessages.made[-1]
        if writer is bag_storage.BagWriter:
            assert read.fast_chunks > 5 and read.rosbags_chunks == read.rosbags_storages == 0
        elif storage == 'mcap':
            assert (read.fast_chunks, read.rosbags_chunks, read.rosbags_storages) == (0, 1, 0)
        else:
            assert read.rosbags_storages == 1


# --- what the output holds -------------------------------------------------------------------

def small_bag(path: Path, storage: str) -> Path:
    records = ros_records([('/ecef/odom', make_odom([4.0e6, 2.9e6, 4.0e6], t=(EPOCH, 0))),
                           ('/ecef/imu', make_imu(w=[0.0, 0.0, 0.1], t=(EPOCH, 1000)))])
    return write_bag(path, storage, [string_msg('first'), *records, string_msg('last')])


@pytest.mark.parametrize('storage', STORAGES)
def test_every_input_topic_is_copied_untouched_at_its_log_time(tmp_path, storage):
    source = small_bag(tmp_path / 'in', storage)
    out = tmp_path / 'out'
    assert bag.main([str(source), str(out)]) == 0
    in_types, inputs = read_bag(source)
    out_types, outputs = read_bag(out)
    assert [r for r in outputs if r[0] in in_types] == inputs
    assert set(out_types) == set(in_types) | {'/eci/odom', '/ned/odom', '/eci/imu',
                                              '/ned/imu'}
    # Each converted message at its input's log time, after it.
    for topic, source_topic in (('/eci/odom', '/ecef/odom'), ('/ned/imu', '/ecef/imu')):
        (t_in,) = [t for s, t, _ in inputs if s == source_topic]
        assert [t for s, t, _ in outputs if s == topic] == [t_in]
    # Storage: the input's unless asked.
    other = 'mcap' if storage == 'sqlite3' else 'sqlite3'
    assert bag.run([str(source), str(tmp_path / 'other'), '--storage', other]).storage == other
    suffix = {'mcap': '.mcap', 'sqlite3': '.db3'}
    assert (out / f'out{suffix[storage]}').is_file()
    assert (tmp_path / 'other' / f'other{suffix[other]}').is_file()


@pytest.mark.parametrize('storage', STORAGES)
def test_a_bag_without_messages_gives_one_without_messages(tmp_path, storage):
    source = tmp_path / 'in'
    with Writer(source, version=8, storage_plugin=PLUGINS[storage]) as writer:
        writer.add_connection('/ecef/odom', TYPES[Odometry], typestore=TYPESTORE)
    out = tmp_path / 'out'
    summary = bag.run([str(source), str(out)])
    types, records = read_bag(out)
    assert records == []
    assert set(types) == {'/ecef/odom', '/eci/odom', '/ned/odom', '/eci/imu', '/ned/imu'}
    assert summary.read == {'/ecef/odom': 0} and sum(summary.written.values()) == 0
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 0 and info['version'] == 8


@pytest.mark.parametrize('storage', STORAGES)
def test_a_long_bag_converts_across_chunks_and_batches(tmp_path, storage):
    # Many chunks (MCAP) and batches (SQLite): the order, the log times and the bytes of
    # every message as in the input, each output after its input at the same log time.
    odom = make_odom([4.0e6, 2.9e6, 4.0e6], t=(EPOCH, 0), pose_cov=np.eye(6))
    imu = make_imu(w=[0.0, 0.0, 0.1], t=(EPOCH, 1000))
    records = ros_records([('/ecef/odom', odom), ('/ecef/imu', imu)] * 2500
                          + [('/ecef/odom', odom)])
    big = string_msg('x' * (3 << 20))   # a message larger than a chunk
    source = write_bag(tmp_path / 'in', storage, [*records[:2000], big, *records[2000:]])
    out = tmp_path / 'out'
    summary = bag.run([str(source), str(out)])
    _, inputs = read_bag(source)
    _, outputs = read_bag(out)
    assert [r for r in outputs if r[0] in ('/ecef/odom', '/ecef/imu', '/chatter')] == inputs
    assert len(outputs) == len(inputs) + 2 * (len(inputs) - 1)
    last_input = None
    for topic, t, _ in outputs:
        if topic.startswith(('/eci/', '/ned/')):
            assert t == last_input
        else:
            last_input = t
    assert summary.converted == {'/ecef/odom': 2501, '/ecef/imu': 2500}
    assert summary.written['/ned/imu'] == 2500 and summary.read['/chatter'] == 1


def test_the_summary_counts_per_topic_and_drops_by_reason(tmp_path, capsys):
    records = ros_records([('/ecef/odom', make_odom([4.0e6, 2.9e6, 4.0e6], t=(EPOCH, 0))),
                           ('/ecef/odom', make_odom([np.nan, 2.9e6, 4.0e6], t=(EPOCH, 1))),
                           ('/ecef/imu', make_imu(t=(EPOCH + 10, 0)))])   # too late for eci
    source = write_bag(tmp_path / 'in', 'mcap', [*records, string_msg('x')])
    assert bag.main([str(source), str(tmp_path / 'out')]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f'convert_bag: {source} -> {tmp_path / "out"} (mcap)'
    assert lines[1].startswith('  4 messages read in ')
    rows = {line.split()[0]: line.split()[1:] for line in lines[3:-3]}
    assert rows['/ecef/odom'] == ['nav_msgs/msg/Odometry', '2', '1', '2']
    assert rows['/ecef/imu'] == ['sensor_msgs/msg/Imu', '1', '1', '1']
    assert rows['/ned/odom'] == ['nav_msgs/msg/Odometry', '-', '-', '1']
    assert rows['/eci/imu'] == ['sensor_msgs/msg/Imu', '-', '-', '0']
    assert rows['/chatter'] == ['std_msgs/msg/String', '1', '-', '1']
    assert lines[-3] == '  dropped: non_finite 1'
    assert lines[-2] == '  Imu without Odometry within max_odom_age: eci/imu 1'
    assert lines[-1] == '  noted: none'


@pytest.mark.parametrize('key, outputs', [
    ('/**', ['ned']),
    ('/vehicle/frame_converter', ['eci', 'enu']),
    ('/other/frame_converter', ['eci', 'ned']),   # not this node's: the defaults apply
])
def test_remaps_namespace_and_parameter_file_apply_as_in_the_node(tmp_path, key, outputs):
    records = ros_records([('/gnss/odom_ecef', make_odom([4.0e6, 2.9e6, 4.0e6], t=1.0)),
                           ('/vehicle/ecef/imu', make_imu(t=1.0))])
    source = write_bag(tmp_path / 'in', 'sqlite3', records)
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({key: {'ros__parameters': {'outputs': outputs}}}))
    out = tmp_path / 'out'
    summary = bag.run([str(source), str(out), '-r', 'ecef/odom:=/gnss/odom_ecef',
                       '--namespace', '/vehicle', '--params-file', str(params)])
    assert summary.converted == {'/gnss/odom_ecef': 1, '/vehicle/ecef/imu': 1}
    types, _ = read_bag(out)
    want = key != '/other/frame_converter'
    assert set(types) == {'/gnss/odom_ecef', '/vehicle/ecef/imu'} | {
        f'/vehicle/{o}/{kind}' for o in (outputs if want else ['eci', 'ned'])
        for kind in ('odom', 'imu')}


def test_a_malformed_message_is_dropped_and_counted(tmp_path):
    good = ros_records([('/ecef/odom', make_odom([4.0e6, 2.9e6, 4.0e6], t=(EPOCH, k)))
                        for k in range(2)])
    broken = ('/ecef/odom', TYPES[Odometry], good[0][2][:40])
    source = write_bag(tmp_path / 'in', 'mcap', [good[0], broken, good[1]])
    summary = bag.run([str(source), str(tmp_path / 'out')])
    assert summary.dropped['malformed'] == 1
    assert summary.converted['/ecef/odom'] == 2 and summary.written['/eci/odom'] == 2


def test_python_dash_m_runs_it(tmp_path):
    source = small_bag(tmp_path / 'in', 'mcap')
    result = subprocess.run([sys.executable, '-m', 'frame_converter.bag', str(source),
                             str(tmp_path / 'out')], capture_output=True, text=True,
                            timeout=120, cwd=Path(__file__).resolve().parents[1])
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('convert_bag: ')
    assert (tmp_path / 'out' / 'metadata.yaml').is_file()


def test_colcon_installs_convert_bag(install, tmp_path):
    exe = install / 'frame_converter' / 'lib' / 'frame_converter' / 'convert_bag'
    assert exe.is_file() and os.access(exe, os.X_OK)
    source = small_bag(tmp_path / 'in', 'sqlite3')
    result = run_installed(install, 'convert_bag', str(source), str(tmp_path / 'out'))
    assert result.returncode == 0, result.stderr
    assert read_bag(tmp_path / 'out')[0]['/eci/odom'] == TYPES[Odometry]


# --- bad input ----------------------------------------------------------------------------------

def damage(path: Path, how: str) -> None:
    """Truncate or scribble over the storage file of the bag at `path`."""
    (data_file,) = [p for p in path.iterdir() if p.suffix in ('.mcap', '.db3')]
    raw = data_file.read_bytes()
    if how == 'truncated':
        data_file.write_bytes(raw[:len(raw) // 2])
    else:
        middle = len(raw) // 4
        data_file.write_bytes(raw[:middle] + b'\xa5' * (len(raw) // 2) + raw[3 * middle:])


def many_bag(path: Path, storage: str) -> Path:
    msg = make_odom([4.0e6, 2.9e6, 4.0e6], t=(EPOCH, 0), pose_cov=np.eye(6))
    return write_bag(path, storage, ros_records([('/ecef/odom', msg)] * 3000))


def assert_refused(tmp_path: Path, capsys, argv: list[str], words: str) -> None:
    before = sorted(p.name for p in tmp_path.iterdir())
    assert bag.main(argv) == 1
    out, err = capsys.readouterr()
    assert err.count('\n') == 1 and err.startswith('convert_bag: ') and words in err, err
    assert 'Traceback' not in err and out == ''
    # Nothing new under the output name, nor a partial directory beside it.
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_missing_input_is_refused(tmp_path, capsys):
    assert_refused(tmp_path, capsys, [str(tmp_path / 'nothing'), str(tmp_path / 'out')],
                   'does not exist')


def test_a_directory_that_is_no_bag_is_refused(tmp_path, capsys):
    (tmp_path / 'notes').mkdir()
    (tmp_path / 'notes' / 'a.txt').write_text('hello')
    assert_refused(tmp_path, capsys, [str(tmp_path / 'notes'), str(tmp_path / 'out')],
                   'no rosbag2')


def test_a_wrong_message_type_on_an_input_topic_is_refused(tmp_path, capsys):
    (_, msgtype, data) = string_msg('not odometry')
    source = write_bag(tmp_path / 'in', 'mcap', [('/ecef/odom', msgtype, data)])
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')],
                   '/ecef/odom holds std_msgs/msg/String, not nav_msgs/msg/Odometry')


def test_an_output_topic_already_in_the_input_is_refused(tmp_path, capsys):
    source = write_bag(tmp_path / 'in', 'mcap', ros_records([
        ('/ecef/odom', make_odom([4.0e6, 2.9e6, 4.0e6], t=1.0)),
        ('/ned/odom', make_odom([1.0, 2.0, 3.0], t=1.0, frame_id='ned'))]))
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')],
                   'output topic /ned/odom is already in the input')


def test_an_existing_output_needs_overwrite(tmp_path, capsys):
    source = small_bag(tmp_path / 'in', 'mcap')
    out = tmp_path / 'out'
    assert bag.main([str(source), str(out)]) == 0
    capsys.readouterr()
    first = sorted(p.name for p in out.iterdir())
    assert_refused(tmp_path, capsys, [str(source), str(out)], '--overwrite')
    assert sorted(p.name for p in out.iterdir()) == first
    assert bag.main([str(source), str(out), '--overwrite', '--storage', 'sqlite3']) == 0
    assert sorted(p.name for p in out.iterdir()) == ['metadata.yaml', 'out.db3']


@pytest.mark.parametrize('make', [
    lambda path: path.write_text('my notes'),
    lambda path: (path.mkdir(), (path / 'notes.txt').write_text('my notes')),
])
def test_overwrite_replaces_only_a_bag(tmp_path, capsys, make):
    source = small_bag(tmp_path / 'in', 'mcap')
    make(tmp_path / 'out')
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out'), '--overwrite'],
                   'is no rosbag2; not replacing it')


def test_an_unwritable_output_is_refused(tmp_path, capsys):
    source = small_bag(tmp_path / 'in', 'mcap')
    (tmp_path / 'file').write_text('')
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'file' / 'out')],
                   'does not exist')


@pytest.mark.parametrize('storage', STORAGES)
def test_a_failure_while_writing_leaves_no_output(tmp_path, capsys, monkeypatch, storage):
    source = many_bag(tmp_path / 'in', storage)
    # Where each storage's messages reach the file: MCAP per chunk, SQLite per batch.
    storage_class = bag_storage.McapStorage if storage == 'mcap' else bag_storage.Sqlite3Storage
    flush = storage_class.flush
    calls = []

    def full(self):
        # Fails once the writing is under way, as a disk that fills up does.
        calls.append(self)
        if len(calls) > 2:
            if storage == 'sqlite3':
                raise sqlite3.OperationalError('database or disk is full')
            raise OSError(28, 'No space left on device')
        flush(self)

    monkeypatch.setattr(bag_storage, 'CHUNK_SIZE', 4096)
    monkeypatch.setattr(bag_storage, 'SQLITE_BATCH', 10)
    monkeypatch.setattr(storage_class, 'flush', full)
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')],
                   'No space left on device' if storage == 'mcap' else 'disk is full')
    assert len(calls) == 3


@pytest.mark.parametrize('param, words', [
    ('outputs:=[eci, ecef]', 'outputs'),
    ('latitude:=95.0', 'latitude:=95.0; latitude takes a floating-point number from -90.0 '
     'to 90.0'),
    ('latitude:=52', 'latitude:=52 is an integer; latitude takes a floating-point number '
     'from -90.0 to 90.0: write 52.0'),
    ('altitude:=1e9', 'altitude:=1000000000.0; altitude takes a floating-point number from '
     '-10000.0 to 100000000.0'),
    ('ecef_frame_id:=5', 'ecef_frame_id:=5 is an integer; ecef_frame_id takes a string'),
    ('ned_mode:=tilted', 'ned_mode'),
])
def test_invalid_parameters_are_refused(tmp_path, capsys, param, words):
    source = small_bag(tmp_path / 'in', 'mcap')
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out'), '-p', param],
                   words)


def test_a_parameter_file_out_of_range_is_refused(tmp_path, capsys):
    source = small_bag(tmp_path / 'in', 'mcap')
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'latitude': 100.0}}}))
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out'), '--params-file',
                                      str(params)],
                   'invalid parameters: latitude:=100.0; latitude takes a floating-point '
                   'number from -90.0 to 90.0')


def test_an_unknown_parameter_is_warned_about_and_the_bag_converted(tmp_path, capfd):
    source = small_bag(tmp_path / 'in', 'mcap')
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'longtitude': 10.0}}}))
    assert bag.main([str(source), str(tmp_path / 'out'), '-p', 'lattitude:=45.0',
                     '--params-file', str(params)]) == 0
    err = capfd.readouterr().err
    warnings = sorted(line.split(']: ', 1)[1] for line in err.splitlines() if 'ignoring' in line)
    assert [w.split(':', 1)[0] for w in warnings] == ['ignoring lattitude',
                                                     'ignoring longtitude'], err
    assert [w.rsplit(' ', 1)[1] for w in warnings] == ['latitude?', 'longitude?'], err


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_it_and_leaves_no_output(tmp_path, sig):
    msg = make_odom([4.0e6, 2.9e6, 4.0e6], t=(EPOCH, 0), pose_cov=np.eye(6))
    source = write_bag(tmp_path / 'in', 'mcap', ros_records([('/ecef/odom', msg)] * 30_000))
    proc = subprocess.Popen([sys.executable, '-m', 'frame_converter.bag', str(source),
                             str(tmp_path / 'out')], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parents[1])
    try:
        deadline = time.monotonic() + 60.0
        while not list(tmp_path.glob('.out.*.partial')) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        assert list(tmp_path.glob('.out.*.partial')), 'the conversion did not start'
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 128 + sig, err
    assert err == f'convert_bag: stopped by {signal.Signals(sig).name}; no output written\n'
    assert out == '' and sorted(p.name for p in tmp_path.iterdir()) == ['in']


# --- GNSS: gnss/fix in, */gnss and fix out ----------------------------------------------------

GNSS_TOPICS = ['/eci/gnss', '/ned/gnss', '/enu/gnss', '/fix']


def gnss_sequence() -> list[tuple[str, object]]:
    """NavSatFix (valid, NO_FIX, out of range) and Odometry, 10 Hz, Unix-epoch stamps."""
    msgs: list[tuple[str, object]] = []
    for k in range(6):
        t = (EPOCH, k * 100_000_000)
        fix = NavSatFix()
        fix.header.stamp.sec, fix.header.stamp.nanosec = t
        fix.header.frame_id = 'gps'
        fix.status.status = NavSatStatus.STATUS_NO_FIX if k == 2 else NavSatStatus.STATUS_FIX
        fix.latitude, fix.longitude, fix.altitude = 45.2 + 1e-5 * k, 44.9, 350.0 + k
        if k == 4:
            fix.latitude = 91.0
        fix.position_covariance = covariance(3, 0.5, 500 + k).ravel()
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
        msgs.append(('gnss/fix', fix))
        r = fc.geodetic2ecef(math.radians(45.2), math.radians(44.9), 350.0 + k)
        msgs.append(('ecef/odom', make_odom(r, t=t, pose_cov=not_provided(6) if k == 3
                                            else covariance(6, 0.1, 600 + k))))
    return msgs


def test_the_bag_converts_gnss_as_the_node_publishes(tmp_path):
    msgs = gnss_sequence()
    params = params_file(tmp_path / 'params.yaml', 'local_level', 'child', 'groves')
    loaded = yaml.safe_load(params.read_text())
    loaded['/**']['ros__parameters']['fix_output'] = True
    params.write_text(yaml.safe_dump(loaded))
    h = Harness(cli_args=['--ros-args', '--params-file', str(params)])
    try:
        for topic in GNSS_TOPICS:
            h.listen(topic, NavSatFix if topic == '/fix' else Odometry)
        gnss_pub = h.probe.create_publisher(NavSatFix, 'gnss/fix', RELIABLE)
        h.wait_connected()
        assert h.spin_until(lambda: gnss_pub.get_subscription_count() > 0, FEED_TIMEOUT)
        node = h.node
        for k, (topic, msg) in enumerate(msgs):
            (gnss_pub if topic == 'gnss/fix' else h.odom_pub).publish(msg)
            assert h.spin_until(lambda n=k + 1: sum(node.pipeline.received.values()) == n,
                                FEED_TIMEOUT)
        assert h.spin_until(lambda: all(len(h.inbox[t]) == (
            4 if t != '/fix' else 6) for t in GNSS_TOPICS), FEED_TIMEOUT)
        live, dropped = dict(h.inbox), dict(node.pipeline.dropped)
    finally:
        h.close()
    assert dropped == {'no_fix': 1, 'out_of_range': 1}
    records = [(f'/{t}', 'sensor_msgs/msg/NavSatFix' if isinstance(m, NavSatFix)
                else TYPES[type(m)], serialize_message(m)) for t, m in msgs]
    source = write_bag(tmp_path / 'in', 'mcap', records)
    summary = bag.run([str(source), str(tmp_path / 'out'), '--params-file', str(params)])
    types, out = read_bag(tmp_path / 'out')
    for topic in GNSS_TOPICS:
        cls = NavSatFix if topic == '/fix' else Odometry
        assert types[topic] == ('sensor_msgs/msg/NavSatFix' if cls is NavSatFix
                                else TYPES[Odometry])
        got = [deserialize_message(d, cls) for t, _, d in out if t == topic]
        assert len(got) == len(live[topic]), topic
        for a, b in zip(got, live[topic]):
            if cls is Odometry:
                assert_same_odometry(a, b)
            else:   # one codec writes both: the same bytes
                assert serialize_message(a) == serialize_message(b)
    assert {k: v for k, v in summary.dropped.items() if v} == dropped
