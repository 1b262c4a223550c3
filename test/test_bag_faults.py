"""convert_bag under faults: it talks to nobody, says every damage of its input, names inputs.

A live robot beside a conversion (the environment asking for discovery) never hears from
it and is never heard; a bag damaged in any of the ways a disk or a killed recorder damages
one converts what can be read and says, per file, what is wrong, where and how many messages
are lost, with its own exit status; a bag without the node's inputs is refused naming all
three and the bag's topics, with the remap that would convert it.
"""

from __future__ import annotations

from pathlib import Path
import random
import re
import shutil
import struct
import os
import threading
import time

from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapReader
from sensor_msgs.msg import NavSatFix

from frame_converter import bag, bag_conversion
from messages import make_imu, make_odom
from node_harness import RELIABLE
from test_bag import assert_refused, EPOCH, LOG_START, read_bag, ros_records, string_msg, \
    write_bag

PLANE_THREAD = 'frame_converter data plane'
ROBOT_WAIT = 4.0    # s the first batch waits for the robot to be heard (discovery: < 1 s)


def drive(n: int) -> list[tuple[str, str, bytes]]:
    """Return n Odometry and n Imu of a vehicle moving east, 10 ms apart, as CDR records."""
    msgs: list[tuple[str, object]] = []
    for k in range(n):
        t = (EPOCH + k // 100, (k % 100) * 10_000_000)
        r = [4.0e6 + 0.1 * k, 2.9e6 - 0.2 * k, 4.0e6]
        msgs += [('/ecef/odom', make_odom(r, v=[10.0, -20.0, 0.0], t=t, pose_cov=np.eye(6))),
                 ('/ecef/imu', make_imu(w=[0.0, 0.0, 0.1], t=t))]
    return ros_records(msgs)


class Robot:
    """A live robot on its own Context: ECEF Odometry on /ecef/odom, listening on /ned/odom."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('robot', context=self.context)
        self.heard: list[Odometry] = []
        self.node.create_subscription(Odometry, '/ned/odom', self.heard.append, RELIABLE)
        self.pub = self.node.create_publisher(Odometry, '/ecef/odom', RELIABLE)
        self.msg = make_odom([4.1e6, 2.8e6, 4.0e6], v=[1.0, 2.0, 3.0], t=(EPOCH + 7, 0))
        self.node.create_timer(0.005, lambda: self.pub.publish(self.msg))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(10.0)


@pytest.mark.parametrize('env', [
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
    # Deprecated, and honoured by rcl over ROS_AUTOMATIC_DISCOVERY_RANGE when set.
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF', 'ROS_LOCALHOST_ONLY': '1'},
], ids=['localhost', 'localhost_only'])
def test_a_conversion_beside_a_live_robot_talks_to_nobody(tmp_path, monkeypatch, env):
    source = write_bag(tmp_path / 'in', 'mcap', drive(3000))
    alone = tmp_path / 'alone'
    bag.run([str(source), str(alone)])
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    robot = Robot()
    nodes: list = []
    threads: set[str] = set()
    make_node, batches = bag_conversion._make_node, bag_conversion._batches

    def recording_node(*args, **kwargs):
        nodes.append(make_node(*args, **kwargs))
        return nodes[-1]

    def waiting_batches(*args, **kwargs):
        # The first batch waits until the robot hears the conversion, a while at most.
        first = True
        for batch in batches(*args, **kwargs):
            deadline = time.monotonic() + (ROBOT_WAIT if first else 0.0)
            while True:
                threads.update(t.name for t in threading.enumerate())
                if robot.heard or time.monotonic() > deadline:
                    break
                time.sleep(0.05)
            first = False
            yield batch

    monkeypatch.setattr(bag_conversion, '_make_node', recording_node)
    monkeypatch.setattr(bag_conversion, '_batches', waiting_batches)
    try:
        bag.run([str(source), str(tmp_path / 'beside'), '-p', 'data_plane:=true'])
        time.sleep(0.5)    # what the conversion published, were it so, has arrived
    finally:
        robot.close()
    assert robot.heard == []
    assert PLANE_THREAD not in threads
    assert [n.data_plane for n in nodes] == [None]
    assert read_bag(tmp_path / 'beside') == read_bag(alone)
    # The process's environment is the caller's again.
    for name, value in env.items():
        assert os.environ[name] == value


# --- a bag without the inputs ------------------------------------------------------------------

def navsatfix_record(topic: str) -> tuple[str, str, bytes]:
    fix = NavSatFix(latitude=45.0, longitude=9.0, altitude=120.0)
    fix.header.frame_id = 'gnss'
    return topic, 'sensor_msgs/msg/NavSatFix', serialize_message(fix)


@pytest.mark.parametrize('namespace', ['', '/vehicle'])
def test_a_bag_without_the_inputs_is_refused_naming_them_and_the_remaps(tmp_path, capsys,
                                                                         namespace):
    records = [*ros_records([('/odometry/gps', make_odom([4.0e6, 2.9e6, 4.0e6])),
                             ('/imu/data', make_imu()), ('/odometry/filtered', make_odom(
                                 [4.0e6, 2.9e6, 4.0e6]))]),
               navsatfix_record('/fix'), string_msg('hello')]
    source = write_bag(tmp_path / 'in', 'mcap', records)
    argv = [str(source), str(tmp_path / 'out')] + (['--namespace', namespace] if namespace
                                                   else [])
    odom, imu, fix = (f'{namespace}/{name}' for name in ('ecef/odom', 'ecef/imu', 'gnss/fix'))
    assert_refused(tmp_path, capsys, argv, (
        f'input {source} has none of the inputs {odom} (Odometry), {imu} (Imu), {fix} '
        '(NavSatFix); its topics: /chatter (std_msgs/msg/String), /fix '
        '(sensor_msgs/msg/NavSatFix), /imu/data (sensor_msgs/msg/Imu), /odometry/filtered '
        '(nav_msgs/msg/Odometry), /odometry/gps (nav_msgs/msg/Odometry); remap with '
        f'-r {odom}:=/odometry/filtered -r {imu}:=/imu/data -r {fix}:=/fix\n'))


def test_a_bag_of_a_drivers_own_types_only_is_refused_saying_so(tmp_path, capsys):
    source = write_bag(tmp_path / 'in', 'sqlite3', [string_msg('hello')])
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')], (
        f'input {source} has none of the inputs /ecef/odom (Odometry), /ecef/imu (Imu), '
        '/gnss/fix (NavSatFix); its topics: /chatter (std_msgs/msg/String); none of them is '
        'an Odometry, Imu or NavSatFix to remap\n'))


# --- a damaged bag -----------------------------------------------------------------------------

# Each damage a disk or a killed recorder does to a bag, in MCAP and SQLite. SQLite has no
# chunks: its `no_decompress` is the equivalent damage, a page whose header is overwritten.
DAMAGES = ['truncated', 'zeroed', 'random', 'bad_length', 'no_decompress']
MESSAGES = 4000             # drive(2000): 2.3 MB, three chunks of 1 MiB in MCAP
MCAP_HEAD = 31              # an MCAP message record's bytes before its data
SQLITE_HEAD = 24            # at most, an SQLite messages cell's bytes before its data
LINE = re.compile(r'  input (?P<file>\S+) is (?P<kind>truncated|corrupt) at byte (?P<at>\d+) '
                  r'\((?P<what>[^;)]+)(?:; \d+ more damaged places?)?\): (?P<lost>[\d,]+) of '
                  r'(?P<total>[\d,]+) messages \((?P<source>[^)]+)\) not read')


class ZstdWriter(Writer):
    """rosbags' Writer, its MCAP chunks compressed with zstd."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)


@pytest.fixture(scope='module')
def damage_bags(tmp_path_factory):
    """Return the bags to damage (by storage; 'zstd': MCAP in zstd chunks), their records."""
    root = tmp_path_factory.mktemp('bags')
    records = drive(MESSAGES // 2)
    bags = {storage: write_bag(root / storage, storage, records)
            for storage in ('mcap', 'sqlite3')}
    bags['zstd'] = write_bag(root / 'zstd', 'mcap', records, ZstdWriter)
    return bags, records


def data_offsets(raw: bytes, records) -> list[int]:
    """Return where each record's data starts in a storage file.

    In order, SQLite's within each page from the page's end back.
    """
    found = []
    pos = 0
    for _, _, data in records:
        pos = raw.index(data, max(pos - 65536, 0))
        found.append(pos)
    return found


def varint(raw: bytes, pos: int) -> tuple[int, int]:
    value = 0
    for k in range(8):
        value = value << 7 | raw[pos + k] & 0x7F
        if raw[pos + k] < 0x80:
            return value, pos + k + 1
    return value << 8 | raw[pos + 8], pos + 9


SERIAL_SIZES = {0: 0, 1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8, 8: 0, 9: 0}


def blob_serial(raw: bytes, at: int) -> tuple[int, int]:
    """Return where the serial type giving the length of the SQLite row's data at `at` is.

    The varint's offsets, in the row's record header (header size, NULL for the id, the
    topic_id's, the timestamp's and the data's serial types).
    """
    for start in range(at - 40, at):
        size, pos = varint(raw, start)
        serials, starts = [], []
        while pos < start + size:
            starts.append(pos)
            serial, pos = varint(raw, pos)
            serials.append(serial)
        if pos == start + size and len(serials) == 4 and serials[0] == 0 \
                and serials[1] in SERIAL_SIZES and serials[2] in SERIAL_SIZES \
                and start + size + SERIAL_SIZES[serials[1]] + SERIAL_SIZES[serials[2]] == at:
            return starts[3], pos
    raise AssertionError(f'no record header before byte {at}')


def damage_file(path: Path, how: str, records) -> tuple[int, int, set[int], str, range]:
    """Damage the storage file as `how` says, in its middle; return what a reader must say.

    The damaged bytes [start, end), the records that must be read whole (untouched), the
    words for the place, and the bytes the place may be said at.
    """
    raw = bytearray(path.read_bytes())
    mcap = path.suffix == '.mcap'
    head = MCAP_HEAD if mcap else SQLITE_HEAD
    middle = len(raw) // 2
    if how == 'no_decompress' and mcap:
        # The middle chunk's zstd data scribbled over: none of its messages can be read.
        storage = McapReader(path)
        storage.open()
        chunk = storage.chunks[1]
        storage.close()
        data = chunk.chunk_start_offset + 9 + 40 + len('zstd')
        raw[data + 8:data + 40] = b'\xa5' * 32
        path.write_bytes(bytes(raw))
        kept = {k for k in range(len(records)) if not chunk.message_start_time
                <= LOG_START + k * 1_000_000 <= chunk.message_end_time}
        at = chunk.chunk_start_offset
        return data, data + 40, kept, 'a chunk that does not decompress', range(at, at + 1)
    offsets = data_offsets(bytes(raw), records)
    spans = [(at - head, at + len(r[2])) for at, r in zip(offsets, records)]
    k = next(k for k, at in enumerate(offsets) if at > middle)
    if how == 'truncated':
        start, end = int(len(raw) * 0.6), len(raw)
        del raw[start:]
        words = 'it ends inside a chunk' if mcap else f'its header gives {end} bytes'
        place = range(start, start + 1)
    elif how in ('zeroed', 'random'):
        size = 8192 if how == 'zeroed' else 4096
        start, end = middle, middle + size
        raw[start:end] = bytes(size) if how == 'zeroed' else random.Random(5).randbytes(size)
        words, place = '', range(start, end)
    elif how == 'bad_length':
        if mcap:    # the message record's length: past the file
            start, end = offsets[k] - 30, offsets[k] - 22
            raw[start:end] = struct.pack('<Q', (1 << 64) - 7)
            place = range(offsets[k] - MCAP_HEAD, offsets[k] - MCAP_HEAD + 1)
        else:       # the length of the row's data: past its record; said at its cell
            start, end = blob_serial(bytes(raw), offsets[k])
            assert end - start == 2
            raw[start:end] = b'\xff\x7e'
            place = range(offsets[k] - SQLITE_HEAD, start)
        words = 'a record with a bad length'
    else:           # SQLite: the b-tree page header of the page holding the middle row
        start = offsets[k] // 4096 * 4096
        end = start + 8
        raw[start:end] = b'\xff' * 8
        words, place = 'a page that is no database page', range(start, start + 1)
    path.write_bytes(bytes(raw))
    kept = {k for k, (s, e) in enumerate(spans) if e <= start or s >= end}
    return start, end, kept, words, place


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('how', DAMAGES)
def test_a_damaged_bag_converts_what_it_holds_and_says_what_is_lost(
        tmp_path, capsys, damage_bags, storage, how):
    bags, records = damage_bags
    source = tmp_path / 'in'
    shutil.copytree(bags['zstd' if how == 'no_decompress' and storage == 'mcap'
                         else storage], source)
    (path,) = source.glob('*.mcap' if storage == 'mcap' else '*.db3')
    start, end, kept, words, place = damage_file(path, how, records)
    out = tmp_path / 'out'
    assert bag.main([str(source), str(out)]) == 3     # bag.DAMAGED, docs/bad-input.md
    printed, err = capsys.readouterr()
    assert 'Traceback' not in err
    said = [line for line in printed.splitlines() if line.startswith('  input ')]
    assert len(said) == 1, printed
    line = LINE.fullmatch(said[0])
    assert line is not None, said[0]
    # Which file, that it is truncated or corrupt, where, in words.
    assert line['file'] == str(path)
    assert line['kind'] == ('truncated' if how == 'truncated' else 'corrupt')
    assert words in line['what'], said[0]
    assert int(line['at']) in place, (said[0], place)
    # How many messages are lost, against the count of the bag's summary or metadata.yaml.
    assert line['total'] == f'{MESSAGES:,}'
    assert line['source'] == ("the bag's summary" if storage == 'mcap' and how != 'truncated'
                              else 'metadata.yaml')
    lost = int(line['lost'].replace(',', ''))
    # What the bag still holds is converted: every message untouched by the damage is
    # copied (those it touched in their data alone may be too: no reader can tell them),
    # each Odometry with its outputs at its log time.
    _, outputs = read_bag(out)
    copied = [(t, data) for topic, t, data in outputs if topic in ('/ecef/odom', '/ecef/imu')]
    assert len(copied) == MESSAGES - lost
    wanted = [(LOG_START + k * 1_000_000, records[k][2]) for k in sorted(kept)]
    untouched = set(wanted)
    assert [c for c in copied if c in untouched] == wanted
    assert lost <= MESSAGES - len(kept)
    if how not in ('zeroed', 'random'):
        assert copied == wanted     # exactly what is untouched
    # Every damage loses messages, but a page whose header alone is overwritten: its rows
    # are found by their shape.
    assert lost >= (0 if how == 'no_decompress' and storage == 'sqlite3' else 1)
    odometry = {LOG_START + k * 1_000_000 for k in kept if records[k][0] == '/ecef/odom'}
    assert odometry <= {t for topic, t, _ in outputs if topic == '/eci/odom'}
    assert f'  {MESSAGES - lost} messages read in ' in printed


def test_a_truncated_mcap_file_without_metadata_says_the_loss_is_unknown(tmp_path, capsys,
                                                                          damage_bags):
    bags, records = damage_bags
    path = tmp_path / 'drive.mcap'
    shutil.copy(next(bags['mcap'].glob('*.mcap')), path)
    raw = path.read_bytes()
    path.write_bytes(raw[:len(raw) * 3 // 5])
    assert bag.main([str(path), str(tmp_path / 'out')]) == 3
    printed = capsys.readouterr().out
    _, outputs = read_bag(tmp_path / 'out')
    read = len([r for r in outputs if r[0] in ('/ecef/odom', '/ecef/imu')])
    assert f'  input {path} is truncated at byte {len(raw) * 3 // 5} (it ends inside a chunk): ' \
        f'{read:,} messages read; how many are lost is unknown (no summary, no metadata.yaml)' \
        in printed.splitlines()
