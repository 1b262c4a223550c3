"""convert_bag's storages: what BagWriter writes reads back as what rosbags' Writer writes.

Read back by rosbags' Reader (both storages) and, for MCAP, by the `mcap` package's readers
(seeking, through the summary and its indexes, with CRC validation; and streaming, record by
record): the same connections, message definitions, QoS, messages, log times and metadata.
"""

from __future__ import annotations

import io
from pathlib import Path
import sqlite3
import struct

from mcap import reader as mcap_reader, records as records_module, stream_reader
import pytest
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, \
    QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import get_typestore, Stores
import yaml

from frame_converter import bag_storage
from frame_converter.bag_storage import BagWriter

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
PLUGINS = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
SUFFIX = {'sqlite3': '.db3', 'mcap': '.mcap'}
T0 = 1_765_000_000 * 10 ** 9
QOS = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
          QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)
# topic, type, QoS profiles
TOPICS = [('/ecef/odom', 'nav_msgs/msg/Odometry', []),
          ('/eci/odom', 'nav_msgs/msg/Odometry', [QOS]),
          ('/ecef/imu', 'sensor_msgs/msg/Imu', []),
          ('/chatter', 'std_msgs/msg/String', [QOS])]


def records(n: int, big: int = 0) -> list[tuple[int, int, bytes]]:
    """(topic index, log time, data): sizes 0 to 700 bytes, equal and repeated log times."""
    out = []
    for k in range(n):
        size = (k * 37) % 701
        out.append((k % len(TOPICS), T0 + (k // 3) * 1000, bytes([k % 251]) * size))
    if big:
        # Large messages, each bigger than a chunk, among the small ones.
        out.insert(n // 2, (3, T0 + (n // 6) * 1000, b'\x5a' * big))
        out.append((0, T0 + n * 1000, b'\xa5' * big))
    return out


def write(cls: type[Writer], path: Path, storage: str,
          recs: list[tuple[int, int, bytes]]) -> Path:
    with cls(path, version=8, storage_plugin=PLUGINS[storage]) as writer:
        conns = [writer.add_connection(topic, msgtype, typestore=TYPESTORE,
                                       offered_qos_profiles=qos)
                 for topic, msgtype, qos in TOPICS]
        for k, t, data in recs:
            if isinstance(writer, BagWriter) and k % 2:
                writer.fast.record(conns[k].id, t, data)   # the fast path and write alike
            else:
                writer.write(conns[k], t, data)
    return path


def read(path: Path):
    with Reader(path) as reader:
        conns = [(c.id, c.topic, c.msgtype, c.msgdef, c.digest, c.msgcount, c.ext)
                 for c in reader.connections]
        msgs = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
        return conns, msgs, (reader.message_count, reader.start_time, reader.end_time,
                             reader.duration)


def metadata(path: Path) -> dict:
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    # The storage file is named after the bag's directory.
    for entry in info['files']:
        entry['path'] = Path(entry['path']).suffix
    info['relative_file_paths'] = [Path(p).suffix for p in info['relative_file_paths']]
    return info


@pytest.fixture(params=[None, 4096], ids=['1MiB-chunks', '4KiB-chunks'])
def chunk_size(request, monkeypatch):
    if request.param is not None:
        monkeypatch.setattr(bag_storage, 'CHUNK_SIZE', request.param)
        monkeypatch.setattr(bag_storage, 'SQLITE_BATCH', 7)
    return request.param or bag_storage.CHUNK_SIZE


@pytest.mark.parametrize('storage', PLUGINS)
@pytest.mark.parametrize('n, big', [(0, 0), (1, 0), (3000, 0), (200, 3 << 20)])
def test_it_reads_back_as_rosbags_writer_writes_it(tmp_path, storage, n, big, chunk_size):
    recs = records(n, big)
    ours = write(BagWriter, tmp_path / 'ours', storage, recs)
    theirs = write(Writer, tmp_path / 'theirs', storage, recs)
    assert (ours / f'ours{SUFFIX[storage]}').is_file()
    got, want = read(ours), read(theirs)
    assert got == want
    assert got[1] == [(TOPICS[k][0], t, d) for k, t, d in sorted(recs, key=lambda r: r[1])]
    assert metadata(ours) == metadata(theirs)


def test_the_sqlite_database_has_rosbags_schema_and_its_index(tmp_path):
    recs = records(300)
    found = []
    for cls, name in ((BagWriter, 'ours'), (Writer, 'theirs')):
        path = write(cls, tmp_path / name, 'sqlite3', recs) / f'{name}.db3'
        with sqlite3.connect(path) as db:
            found.append((sorted(db.execute('SELECT type, name, tbl_name, sql '
                                            'FROM sqlite_master')),
                          db.execute('SELECT * FROM messages ORDER BY id').fetchall(),
                          db.execute('EXPLAIN QUERY PLAN SELECT * FROM messages '
                                     'ORDER BY timestamp').fetchall()[0][-1]))
        db.close()
    assert found[0] == found[1]
    assert ('index', 'timestamp_idx', 'messages',
            'CREATE INDEX timestamp_idx ON messages (timestamp ASC)') in found[0][0]
    assert 'timestamp_idx' in found[0][2]


@pytest.mark.parametrize('storage', PLUGINS)
def test_an_unknown_connection_or_compression_is_refused(tmp_path, storage):
    with BagWriter(tmp_path / 'a', version=8, storage_plugin=PLUGINS[storage]) as writer:
        with Writer(tmp_path / 'b', version=8, storage_plugin=PLUGINS[storage]) as other:
            stranger = other.add_connection('/x', 'std_msgs/msg/String', typestore=TYPESTORE)
        with pytest.raises(WriterError):
            writer.write(stranger, T0, b'')
    writer = BagWriter(tmp_path / 'c', version=8, storage_plugin=PLUGINS[storage])
    with pytest.raises(WriterError):
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.set_compression(CompressionMode.NONE, CompressionFormat.ZSTD)


def test_abort_leaves_the_storage_closed(tmp_path):
    writer = BagWriter(tmp_path / 'bag', version=8, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conn = writer.add_connection('/x', 'std_msgs/msg/String', typestore=TYPESTORE)
    writer.fast.record(conn.id, T0, b'abc')
    writer.abort()
    assert writer.storage is None and not (tmp_path / 'bag' / 'metadata.yaml').exists()


# --- MCAP, as other MCAP readers see it --------------------------------------------------------

def test_mcap_summary_indexes_and_records_are_valid(tmp_path, monkeypatch):
    monkeypatch.setattr(bag_storage, 'CHUNK_SIZE', 8192)
    recs = records(2000, big=100_000)
    path = write(BagWriter, tmp_path / 'bag', 'mcap', recs) / 'bag.mcap'
    raw = path.read_bytes()
    ids = {topic: k + 1 for k, (topic, _, _) in enumerate(TOPICS)}
    order = sorted(recs, key=lambda r: r[1])
    with path.open('rb') as f:
        reader = mcap_reader.make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        stats = summary.statistics
        assert stats.message_count == len(recs)
        assert stats.channel_message_counts == {
            ids[t]: sum(1 for k, _, _ in recs if TOPICS[k][0] == t) for t in ids}
        assert (stats.message_start_time, stats.message_end_time) == \
            (min(r[1] for r in recs), max(r[1] for r in recs))
        assert stats.chunk_count == len(summary.chunk_indexes) > 10
        assert {c.topic: c.message_encoding for c in summary.channels.values()} == \
            dict.fromkeys(ids, 'cdr')
        assert {s.name: s.encoding for s in summary.schemas.values()} == \
            dict.fromkeys((m for _, m, _ in TOPICS), 'ros2msg')
        got = [(ch.topic, m.log_time, m.publish_time, m.data)
               for _, ch, m in reader.iter_messages(log_time_order=True)]
        assert got == [(TOPICS[k][0], t, t, d) for k, t, d in order]
        assert [m.name for m in reader.iter_metadata()] == ['rosbag2']
        (meta,) = reader.iter_metadata()
        assert 'serialized_metadata' in meta.metadata
    # Each chunk index against its chunk and message indexes, byte by byte.
    seen = 0
    for index in summary.chunk_indexes:
        assert raw[index.chunk_start_offset] == 0x06
        (length,) = struct.unpack_from('<Q', raw, index.chunk_start_offset + 1)
        assert index.chunk_length == 9 + length
        chunk = next(stream_reader.StreamReader(io.BytesIO(raw[
            index.chunk_start_offset:index.chunk_start_offset + index.chunk_length]),
            skip_magic=True, emit_chunks=True).records)
        assert isinstance(chunk, records_module.Chunk)
        assert index.compression == '' and index.uncompressed_size == len(chunk.data)
        assert (chunk.message_start_time, chunk.message_end_time) == \
            (index.message_start_time, index.message_end_time)
        end = index.chunk_start_offset + index.chunk_length
        assert sorted(index.message_index_offsets.values())[0] == end
        for channel, offset in index.message_index_offsets.items():
            assert raw[offset] == 0x07
            (channel_id, size) = struct.unpack_from('<HI', raw, offset + 9)
            assert channel_id == channel
            for k in range(size // 16):
                t, at = struct.unpack_from('<QQ', raw, offset + 15 + 16 * k)
                assert chunk.data[at] == 0x05
                assert struct.unpack_from('<HIQ', chunk.data, at + 9) == (channel, 0, t)
                assert index.message_start_time <= t <= index.message_end_time
                seen += 1
            end = max(end, offset + 15 + size)
        assert end - index.chunk_start_offset - index.chunk_length == \
            index.message_index_length
    assert seen == len(recs)
    # Read as a stream (no summary): every record in file order, messages as written.
    with path.open('rb') as f:
        stream = list(stream_reader.StreamReader(f, skip_magic=False).records)
    assert [(m.channel_id, m.log_time, m.data) for m in stream
            if isinstance(m, records_module.Message)] == \
        [(k + 1, t, d) for k, t, d in recs]
    assert isinstance(stream[-1], records_module.Footer)


def test_an_empty_mcap_reads_as_empty(tmp_path):
    path = write(BagWriter, tmp_path / 'bag', 'mcap', []) / 'bag.mcap'
    with path.open('rb') as f:
        reader = mcap_reader.make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 0 and not summary.chunk_indexes
        assert len(summary.channels) == len(TOPICS)
        assert list(reader.iter_messages()) == []
