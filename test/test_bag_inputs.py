"""convert_bag's inputs: bags without definitions, drivers' own types, ROS 1, split, compressed.

Each bag here is written as the tool that records it lays it out (rosbag2 Humble's SQLite
schema, rosbag2's split files and metadata, rosbags' ROS 1 writer); the conversion of its
Odometry and Imu must equal that of the same messages in a plain Jazzy bag.
"""

from __future__ import annotations

from pathlib import Path
import shutil
import sqlite3

from mcap.reader import make_reader
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu
import yaml

from frame_converter import bag
from messages import make_imu, make_odom
from test_bag import assert_refused, EPOCH, LOG_START, read_bag, ros_records, string_msg, \
    TYPESTORE, write_bag

NOETIC = get_typestore(Stores.ROS1_NOETIC)
R = [4.0e6, 2.9e6, 4.0e6]    # m, r_eb^e near the surface
# A driver's own type, as a Humble bag names it and holds it without a definition.
CUSTOM = 'novatel_oem7_msgs/msg/BESTPOS'


def sequence() -> list[tuple[str, str, bytes]]:
    """Odometry and Imu (with a rate and a specific force) and a chatter, 1 ms apart.

    Serialized by rosbags, whose padding is zero (rclpy's holds what memory held), so that
    two calls give the same bytes.
    """
    msgs = []
    for k in range(6):
        msgs.append(('/ecef/odom', make_odom(R, v=[1.0, 0.0, 0.0], t=(EPOCH, 10_000_000 * k),
                                             pose_cov=np.eye(6))))
        msgs.append(('/ecef/imu', make_imu(w=[0.0, 0.0, 0.1], a=[0.1, 0.0, 9.8],
                                           t=(EPOCH, 10_000_000 * k + 5_000_000))))
    return [(t, m, bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(d, m), m)))
            for t, m, d in [*ros_records(msgs), string_msg('hello')]]


def converted(path: Path) -> list[tuple[str, int, bytes]]:
    """Return the node's outputs in a converted bag (every */odom and */imu but ecef's)."""
    return [r for r in read_bag(path)[1] if r[0].split('/')[1] in ('eci', 'ned', 'enu')]


def make_humble(path: Path, custom: bytes | None = None) -> Path:
    """Make a Jazzy SQLite bag a Humble one: schema 3, no definitions, no type hashes.

    With `custom`, a topic of a driver's own type holding that message is added first.
    """
    (db,) = path.glob('*.db3')
    with sqlite3.connect(db) as conn:
        conn.execute('DROP TABLE message_definitions')
        conn.execute('ALTER TABLE topics DROP COLUMN type_description_hash')
        conn.execute("UPDATE schema SET schema_version = 3, ros_distro = 'humble'")
        if custom is not None:
            conn.execute("INSERT INTO topics (name, type, serialization_format, "
                         "offered_qos_profiles) VALUES ('/novatel/oem7/bestpos', ?, 'cdr', '')",
                         (CUSTOM,))
            topic_id = conn.execute('SELECT max(id) FROM topics').fetchone()[0]
            conn.execute('INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)',
                         (topic_id, LOG_START - 1, custom))
    meta_path = path / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    info = meta['rosbag2_bagfile_information']
    info['version'] = 5
    info.pop('ros_distro', None)
    for topic in info['topics_with_message_count']:
        topic['topic_metadata'].pop('type_description_hash', None)
    if custom is not None:
        info['topics_with_message_count'].append({'message_count': 1, 'topic_metadata': {
            'name': '/novatel/oem7/bestpos', 'type': CUSTOM, 'serialization_format': 'cdr',
            'offered_qos_profiles': ''}})
        info['message_count'] += 1
    meta_path.write_text(yaml.safe_dump(meta))
    return path


def test_a_humble_bag_without_definitions_converts(tmp_path, capsys):
    plain = write_bag(tmp_path / 'plain', 'sqlite3', sequence())
    assert bag.main([str(plain), str(tmp_path / 'plain_out')]) == 0
    humble = make_humble(write_bag(tmp_path / 'humble', 'sqlite3', sequence()))
    with Reader(humble) as reader:
        assert not any(c.msgdef.data or c.digest for c in reader.connections)
    capsys.readouterr()
    assert bag.main([str(humble), str(tmp_path / 'humble_out')]) == 0
    assert capsys.readouterr().err == ''    # every type is Jazzy's: nothing to warn about
    assert converted(tmp_path / 'humble_out') == converted(tmp_path / 'plain_out')
    # The copies carry Jazzy's definitions now.
    with Reader(tmp_path / 'humble_out') as reader:
        imu = next(c for c in reader.connections if c.topic == '/ecef/imu')
        assert imu.msgdef.data == TYPESTORE.generate_msgdef('sensor_msgs/msg/Imu',
                                                           ros_version=2)[0]
        assert imu.digest == TYPESTORE.hash_rihs01('sensor_msgs/msg/Imu')


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_a_drivers_own_type_is_copied_byte_for_byte_with_one_warning(tmp_path, capsys,
                                                                     storage):
    custom = bytes(range(256)) * 3     # opaque: nobody here can decode it
    humble = make_humble(write_bag(tmp_path / 'humble', 'sqlite3', sequence()), custom)
    out = tmp_path / 'out'
    assert bag.main([str(humble), str(out), '--storage', storage]) == 0
    captured = capsys.readouterr()
    assert captured.err == (f'convert_bag: warning: topic /novatel/oem7/bestpos: no definition '
                            f'of {CUSTOM} in the bag or in Jazzy; copied byte for byte without '
                            'one\n')
    types, records = read_bag(out)
    assert types['/novatel/oem7/bestpos'] == CUSTOM
    assert records[0] == ('/novatel/oem7/bestpos', LOG_START - 1, custom)
    assert len(converted(out)) == 24
    # Written as rosbag2 writes a type it has no definition of: no definition, no hash.
    with Reader(out) as reader:
        conn = next(c for c in reader.connections if c.msgtype == CUSTOM)
        assert (conn.msgdef.data, conn.digest) == ('', '')
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    (meta,) = [t['topic_metadata'] for t in info['topics_with_message_count']
               if t['topic_metadata']['type'] == CUSTOM]
    assert meta['type_description_hash'] == ''
    if storage == 'mcap':
        # An independent reader: the schema an empty text of no encoding.
        with (out / 'out.mcap').open('rb') as f:
            summary = make_reader(f).get_summary()
        (schema,) = [s for s in summary.schemas.values() if s.name == CUSTOM]
        assert (schema.encoding, schema.data) == ('', b'')
    else:
        with sqlite3.connect(out / 'out.db3') as conn_db:
            rows = conn_db.execute('SELECT topic_type FROM message_definitions').fetchall()
        assert (CUSTOM,) not in rows and ('sensor_msgs/msg/Imu',) in rows
    # A converted bag converts again, its copy copied again.
    assert bag.main([str(out), str(tmp_path / 'again'), '-p', 'outputs:=[enu]']) == 0
    assert read_bag(tmp_path / 'again')[1][0] == records[0]


def ros1_bag(path: Path, imu_frame_id: str = 'earth') -> Path:
    """Write the sequence's Odometry and Imu (this frame id) as a ROS 1 driver records."""
    Imu1 = NOETIC.types['sensor_msgs/msg/Imu']
    Odometry1 = NOETIC.types['nav_msgs/msg/Odometry']
    Header = NOETIC.types['std_msgs/msg/Header']
    Time = NOETIC.types['builtin_interfaces/msg/Time']
    records = []
    for topic, msgtype, data in sequence():
        if msgtype == 'std_msgs/msg/String':
            continue
        msg = TYPESTORE.deserialize_cdr(data, msgtype)
        header = Header(seq=len(records), stamp=Time(msg.header.stamp.sec,
                                                     msg.header.stamp.nanosec),
                        frame_id=imu_frame_id if msgtype.endswith('Imu')
                        else msg.header.frame_id)
        fields = {k: getattr(msg, k) for k in msg.__dataclass_fields__ if k != 'header'}
        one = (Imu1 if msgtype.endswith('Imu') else Odometry1)(header=header, **fields)
        records.append((topic, msgtype, NOETIC.serialize_ros1(one, msgtype)))
    with Writer1(path) as writer:
        conns = {}
        for k, (topic, msgtype, raw) in enumerate(records):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=NOETIC)
            writer.write(conns[topic], LOG_START + k * 1_000_000, raw)
    return path


def test_a_ros1_bag_converts_as_its_rosbag2(tmp_path, capsys):
    source = ros1_bag(tmp_path / 'drive.bag')
    out = tmp_path / 'out'
    assert bag.main([str(source), str(out)]) == 0
    assert (out / 'out.mcap').is_file()     # MCAP unless --storage says otherwise
    types, records = read_bag(out)
    assert types['/ecef/imu'] == 'sensor_msgs/msg/Imu'
    # The copies: the ROS 2 messages of the recorded ones (no seq), at their log times.
    plain = [r for r in sequence() if r[0] != '/chatter']
    copies = [r for r in records if r[0].startswith('/ecef/')]
    assert [(t, d) for t, _, d in plain] == [(r[0], r[2]) for r in copies]
    assert [r[1] for r in copies] == [LOG_START + k * 1_000_000 for k in range(len(plain))]
    # The conversion: every Odometry and Imu converted, as from the same rosbag2.
    rosbag2 = write_bag(tmp_path / 'same', 'mcap', plain)
    assert bag.main([str(rosbag2), str(tmp_path / 'same_out')]) == 0
    assert [(t, d) for t, _, d in converted(out)] == \
        [(t, d) for t, _, d in converted(tmp_path / 'same_out')]


def test_a_ros1_frame_id_is_kept_as_recorded(tmp_path):
    # ROS 1 drivers write '/gps': kept, in the copy and as the Imu's sensor frame.
    source = ros1_bag(tmp_path / 'drive.bag', imu_frame_id='/gps')
    summary = bag.run([str(source), str(tmp_path / 'out')])
    assert summary.converted == {'/ecef/odom': 6, '/ecef/imu': 6} and not summary.dropped
    records = read_bag(tmp_path / 'out')[1]
    frames = {(t, deserialize_message(d, Imu).header.frame_id) for t, _, d in records
              if t in ('/ecef/imu', '/ned/imu')}
    assert frames == {('/ecef/imu', '/gps'), ('/ned/imu', '/gps')}   # REP 145: the sensor's


def split_bag(path: Path, storage: str, cut: int | list[int],
              records: list[tuple[str, str, bytes]], cls: type[Writer] = Writer) -> Path:
    """Write a split rosbag2 as `ros2 bag record --max-bag-size` does: files cut at `cut`.

    Each file written by `cls` (rosbags' Writer, or convert_bag's own).
    """
    cuts = [0, *([cut] if isinstance(cut, int) else cut), len(records)]
    parts = []
    for k, (a, b) in enumerate(zip(cuts, cuts[1:])):
        part = path.with_name(f'{path.name}.part{k}')
        with cls(part, version=8, storage_plugin={'sqlite3': StoragePlugin.SQLITE3,
                                                  'mcap': StoragePlugin.MCAP}[storage]) as w:
            conns = {}
            for j, (topic, msgtype, data) in enumerate(records[a:b], start=a):
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, msgtype, typestore=TYPESTORE)
                w.write(conns[topic], LOG_START + j * 1_000_000, data)
        parts.append(part)
    path.mkdir()
    suffix = '.db3' if storage == 'sqlite3' else '.mcap'
    files = []
    for k, part in enumerate(parts):
        name = f'{path.name}_{k}{suffix}'
        (part / f'{part.name}{suffix}').rename(path / name)
        files.append((name, yaml.safe_load((part / 'metadata.yaml').read_text())))
    meta = files[0][1]
    info = meta['rosbag2_bagfile_information']
    info['relative_file_paths'] = [name for name, _ in files]
    info['files'] = [{'path': name, **{k: m['rosbag2_bagfile_information'][k]
                                       for k in ('starting_time', 'duration', 'message_count')}}
                     for name, m in files]
    counts = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    for _, later in files[1:]:
        later_info = later['rosbag2_bagfile_information']
        info['message_count'] += later_info['message_count']
        for t in later_info['topics_with_message_count']:
            name = t['topic_metadata']['name']
            if name in counts:
                counts[name]['message_count'] += t['message_count']
            else:
                info['topics_with_message_count'].append(t)
                counts[name] = t
    (path / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    for part in parts:
        shutil.rmtree(part)
    return path


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_a_split_bag_converts_as_one_bag(tmp_path, storage):
    records = sequence()
    # Cut between an Odometry and the Imu that uses it.
    source = split_bag(tmp_path / 'split', storage, 7, records)
    with Reader(source) as reader:
        assert len(reader.storage.storages) == 2
    summary = bag.run([str(source), str(tmp_path / 'out')])
    whole = write_bag(tmp_path / 'whole', storage, records)
    bag.run([str(whole), str(tmp_path / 'whole_out')])
    assert read_bag(tmp_path / 'out') == read_bag(tmp_path / 'whole_out')
    assert summary.converted == {'/ecef/odom': 6, '/ecef/imu': 6}
    # One output file.
    assert len([p for p in (tmp_path / 'out').iterdir() if p.name != 'metadata.yaml']) == 1


def test_a_split_bag_with_a_missing_file_is_refused(tmp_path, capsys):
    source = split_bag(tmp_path / 'split', 'mcap', 7, sequence())
    (source / 'split_1.mcap').unlink()
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')],
                   f'input {source} is not a readable rosbag2: Some database files are missing')


COMPRESSIONS = [('sqlite3', CompressionMode.FILE), ('sqlite3', CompressionMode.MESSAGE),
                ('mcap', CompressionMode.FILE), ('mcap', CompressionMode.MESSAGE),
                ('mcap', CompressionMode.STORAGE)]


def compressed_bag(path: Path, storage: str, mode: CompressionMode) -> Path:
    plugin = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}[storage]
    writer = Writer(path, version=8, storage_plugin=plugin)
    writer.set_compression(mode, CompressionFormat.ZSTD)
    with writer:
        conns = {}
        for k, (topic, msgtype, data) in enumerate(sequence()):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            writer.write(conns[topic], LOG_START + k * 1_000_000, data)
    return path


@pytest.mark.parametrize('storage, mode', COMPRESSIONS)
def test_a_compressed_bag_converts_as_the_uncompressed_one(tmp_path, storage, mode):
    source = compressed_bag(tmp_path / 'zstd', storage, mode)
    summary = bag.run([str(source), str(tmp_path / 'out')])
    assert summary.storage == storage
    plain = write_bag(tmp_path / 'plain', storage, sequence())
    bag.run([str(plain), str(tmp_path / 'plain_out')])
    assert read_bag(tmp_path / 'out') == read_bag(tmp_path / 'plain_out')


def test_a_compressed_chunk_that_does_not_decompress_is_said_lost(tmp_path, capsys):
    source = compressed_bag(tmp_path / 'zstd', 'mcap', CompressionMode.STORAGE)
    data = source / 'zstd.mcap'
    raw = bytearray(data.read_bytes())
    start = raw.index(b'\x28\xb5\x2f\xfd')     # the zstd frame's magic, in the first chunk
    raw[start + 8:start + 40] = b'\xa5' * 32
    data.write_bytes(bytes(raw))
    assert bag.main([str(source), str(tmp_path / 'out')]) == bag.DAMAGED
    out, err = capsys.readouterr()
    assert err == '', err
    # Where: the chunk's record, which begins before its zstd frame.
    said = f'  input {data} is corrupt at byte '
    assert said in out, out
    at, words = out.split(said, 1)[1].split(' ', 1)
    assert int(at) < start
    assert words.startswith("(a chunk that does not decompress): 13 of 13 messages (the "
                            "bag's summary) not read\n"), out


def test_a_truncated_ros1_bag_is_refused(tmp_path, capsys):
    source = ros1_bag(tmp_path / 'drive.bag')
    raw = source.read_bytes()
    source.write_bytes(raw[:len(raw) // 2])
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')],
                   f'input {source} is not a readable ROS 1 bag')


def test_a_ros1_bag_whose_index_is_broken_is_refused(tmp_path, capsys):
    source = ros1_bag(tmp_path / 'drive.bag')
    raw = bytearray(source.read_bytes())
    # The bag header's index_pos (the file's first record): past the end of the file.
    at = raw.index(b'index_pos=') + len(b'index_pos=')
    raw[at:at + 8] = (len(raw) * 2).to_bytes(8, 'little')
    source.write_bytes(bytes(raw))
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')],
                   f'input {source} is not a readable ROS 1 bag: Bag index looks damaged')


def test_a_ros1_definition_that_does_not_parse_is_refused(tmp_path, capsys):
    source = ros1_bag(tmp_path / 'drive.bag')
    raw = source.read_bytes()
    # The connection records' definition of Imu, a field's type made no type at all (of the
    # same length: the records stay whole).
    broken = raw.replace(b'float64[9] orientation_covariance',
                         b'flo@t64[9] orientation_covariance')
    assert broken != raw
    source.write_bytes(broken)
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')],
                   f'input {source} is not a readable ROS 1 bag: Could not parse')
