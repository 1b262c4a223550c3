"""convert_bag's input: BagMessages yields exactly what rosbags' Reader yields, or falls back.

Against `Reader.messages()` itself: the same connection, log time, bytes and order (ties of
log time across topics and chunks included), on bags of rosbags' Writer and of BagWriter,
with chunks of several sizes, chunks that touch or overlap in time, messages out of order
within a chunk, no messages, compressed chunks and bags, an MCAP of the `mcap` package's
writer (CRCs, lz4), channel ids that are not the bag's connection ids, and damaged chunks.
"""

from __future__ import annotations

from pathlib import Path
import random

from mcap.writer import CompressionType, Writer as McapWriter
import pytest
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapReader, msgsrc
from rosbags.typesys import get_typestore, Stores
import yaml

from frame_converter import bag_reader, bag_storage
from frame_converter.bag_reader import BagMessages
from frame_converter.bag_storage import BagWriter

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_765_000_000 * 10 ** 9
TOPICS = [('/ecef/odom', 'nav_msgs/msg/Odometry'), ('/ecef/imu', 'sensor_msgs/msg/Imu'),
          ('/chatter', 'std_msgs/msg/String'), ('/eci/odom', 'nav_msgs/msg/Odometry')]


def records(n: int, seed: int = 0, spread: int = 3) -> list[tuple[int, int, bytes]]:
    """(topic index, log time, data) in log-time order, `spread` messages per log time."""
    rng = random.Random(seed)
    return [(rng.randrange(len(TOPICS)), T0 + (k // spread) * 1000,
             rng.randbytes(rng.randrange(0, 900))) for k in range(n)]


def write(cls: type[Writer], path: Path, recs: list[tuple[int, int, bytes]],
          every: int = 0, compression: CompressionMode | None = None) -> Path:
    """Write recs; with `every`, close a chunk after every that many messages."""
    writer = cls(path, version=8, storage_plugin=StoragePlugin.MCAP)
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    with writer:
        conns = [writer.add_connection(topic, msgtype, typestore=TYPESTORE)
                 for topic, msgtype in TOPICS]
        for n, (k, t, data) in enumerate(recs, 1):
            writer.write(conns[k], t, data)
            if every and n % every == 0:
                close_chunk(writer)
    return path


def close_chunk(writer: Writer) -> None:
    storage = writer.storage
    if isinstance(storage, bag_storage.McapStorage):
        storage.flush()
    else:
        assert storage is not None
        storage.close_chunk()   # type: ignore[attr-defined]


def theirs(reader: Reader) -> list[tuple[Connection, int, bytes]]:
    return [(c, t, bytes(d)) for c, t, d in reader.messages()]


def ours(reader: Reader) -> tuple[list[tuple[Connection, int, bytes]], BagMessages]:
    conns = {c.id: c for c in reader.connections}
    source = BagMessages(reader)
    got = []
    for ids, times, datas in source:
        assert len(ids) == len(times) == len(datas) > 0
        assert all(type(d) is bytes for d in datas)
        got += [(conns[c], t, d) for c, t, d in zip(ids, times, datas)]
    return got, source


def assert_same(path: Path) -> BagMessages:
    """Check BagMessages against reader.messages(), on one reader, each twice over."""
    with Reader(path) as reader:
        want = theirs(reader)
        got, source = ours(reader)
        assert got == want
        assert ours(reader)[0] == theirs(reader) == want
    return source


@pytest.mark.parametrize('cls', [Writer, BagWriter], ids=['rosbags', 'ours'])
@pytest.mark.parametrize('n, every', [(0, 0), (1, 0), (5000, 0), (5000, 1), (5000, 7),
                                      (5000, 300), (20000, 0)])
def test_it_yields_what_rosbags_yields(tmp_path, cls, n, every):
    recs = records(n)
    source = assert_same(write(cls, tmp_path / 'bag', recs, every))
    # An empty bag of BagWriter has no chunk (no index): rosbags scans it.
    assert source.rosbags_storages == (1 if cls is BagWriter and not n else 0)
    # rosbags' Writer puts the schemas and channels into its first chunk: rosbags reads it.
    assert source.rosbags_chunks == (1 if cls is Writer and n else 0)
    if n >= 5000:
        assert source.fast_chunks > 1


@pytest.mark.parametrize('chunk_size', [512, 4096, 1 << 16])
def test_chunk_sizes_of_our_writer(tmp_path, monkeypatch, chunk_size):
    monkeypatch.setattr(bag_storage, 'CHUNK_SIZE', chunk_size)
    source = assert_same(write(BagWriter, tmp_path / 'bag', records(3000, seed=1, spread=5)))
    assert source.rosbags_chunks == source.rosbags_storages == 0 and source.fast_chunks > 10


@pytest.mark.parametrize('cls', [Writer, BagWriter], ids=['rosbags', 'ours'])
def test_equal_log_times_across_chunks_keep_rosbags_order(tmp_path, cls):
    # Every chunk boundary falls among messages of equal log time: chunks that touch.
    recs = records(4000, seed=2, spread=10)
    source = assert_same(write(cls, tmp_path / 'bag', recs, every=5))
    assert source.rosbags_storages == 0 and source.fast_chunks > 700
    # All at one log time, on every topic.
    recs = [(k % len(TOPICS), T0, bytes([k % 256]) * k) for k in range(500)]
    source = assert_same(write(cls, tmp_path / 'same', recs, every=13))
    assert source.rosbags_storages == 0


@pytest.mark.parametrize('cls', [Writer, BagWriter], ids=['rosbags', 'ours'])
def test_out_of_order_within_chunks_is_sorted_stably(tmp_path, cls):
    recs = records(3000, seed=3, spread=2)
    rng = random.Random(3)
    # Shuffled within blocks of 50, each block its own chunk: chunks do not overlap.
    blocks = [recs[k:k + 50] for k in range(0, len(recs), 50)]
    for block in blocks:
        rng.shuffle(block)
    source = assert_same(write(cls, tmp_path / 'bag', [r for b in blocks for r in b],
                               every=50))
    assert source.rosbags_storages == 0 and source.fast_chunks >= 59


@pytest.mark.parametrize('cls', [Writer, BagWriter], ids=['rosbags', 'ours'])
def test_overlapping_chunks_fall_back_to_rosbags(tmp_path, cls):
    recs = records(3000, seed=4)
    rng = random.Random(4)
    rng.shuffle(recs)   # every chunk spans nearly the whole bag
    source = assert_same(write(cls, tmp_path / 'bag', recs, every=100))
    assert source.rosbags_storages == 1 and source.fast_chunks == 0
    # One late message in an early chunk is enough.
    recs = records(3000, seed=5)
    recs[10] = (recs[10][0], recs[-1][1] + 1, recs[10][2])
    source = assert_same(write(cls, tmp_path / 'late', recs, every=100))
    assert source.rosbags_storages == 1


@pytest.mark.parametrize('mode', [CompressionMode.STORAGE, CompressionMode.FILE,
                                  CompressionMode.MESSAGE], ids=['storage', 'file', 'message'])
def test_compressed_bags_fall_back_to_rosbags(tmp_path, mode):
    recs = records(3000, seed=6)
    path = write(Writer, tmp_path / 'bag', recs, every=200, compression=mode)
    source = assert_same(path)
    if mode == CompressionMode.STORAGE:
        # zstd chunks (the bag's metadata says no compression): rosbags reads each chunk.
        assert source.fast_chunks == 0 and source.rosbags_chunks > 10
        source = assert_same(path / 'bag.mcap')   # the .mcap file alone, the same
        assert source.fast_chunks == 0 and source.rosbags_chunks > 10
    else:
        assert source.rosbags_storages == 1 and source.fast_chunks == 0


def mcap_package_bag(path: Path, recs: list[tuple[int, int, bytes]],
                     compression: CompressionType) -> Path:
    with path.open('wb') as f:
        writer = McapWriter(f, chunk_size=4096, compression=compression)
        writer.start(profile='ros2', library='test')
        schemas = {msgtype: writer.register_schema(msgtype, 'ros2msg', b'')
                   for _, msgtype in TOPICS}
        channels = [writer.register_channel(topic, 'cdr', schemas[msgtype])
                    for topic, msgtype in TOPICS]
        for k, t, data in recs:
            writer.add_message(channels[k], log_time=t, data=data, publish_time=t)
        writer.finish()
    return path


@pytest.mark.parametrize('compression', [CompressionType.NONE, CompressionType.LZ4,
                                         CompressionType.ZSTD])
def test_an_mcap_of_the_mcap_package(tmp_path, compression):
    # Its chunks carry CRCs, and hold the schemas and channels where first used.
    recs = records(3000, seed=7)
    path = mcap_package_bag(tmp_path / 'bag.mcap', recs, compression)
    source = assert_same(path)
    assert source.rosbags_storages == 0
    if compression == CompressionType.NONE:
        assert source.fast_chunks > 10
    else:
        assert source.fast_chunks == 0 and source.rosbags_chunks > 10


def test_a_chunk_crc_mismatch_is_rosbags_error(tmp_path):
    path = mcap_package_bag(tmp_path / 'bag.mcap', records(3000, seed=8), CompressionType.NONE)
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF   # a message's data, inside a chunk
    path.write_bytes(bytes(raw))
    with Reader(path) as reader:
        with pytest.raises(ReaderError, match='checksum'):
            theirs(reader)
        with pytest.raises(ReaderError, match='checksum'):
            ours(reader)


def test_channel_ids_other_than_the_bags_connection_ids(tmp_path):
    path = write(BagWriter, tmp_path / 'bag', records(3000, seed=9), every=100)
    meta = path / 'metadata.yaml'
    info = yaml.safe_load(meta.read_text())
    # The bag's connections are numbered in metadata order: reversed, no id is its channel's.
    info['rosbag2_bagfile_information']['topics_with_message_count'].reverse()
    meta.write_text(yaml.safe_dump(info))
    with Reader(path) as reader:
        assert [c.topic for c in reader.connections] == [t for t, _ in reversed(TOPICS)]
    source = assert_same(path)
    assert source.fast_chunks > 10 and source.rosbags_storages == 0


@pytest.mark.parametrize('cls', [Writer, BagWriter], ids=['rosbags', 'ours'])
def test_each_chunk_reads_as_rosbags_chunk_reader_reads_it(tmp_path, cls):
    # Chunk indexes whose time range leaves messages out, and channels left out.
    path = write(cls, tmp_path / 'bag', records(2000, seed=10, spread=7), every=40)
    storage = McapReader(path / 'bag.mcap')
    storage.open()
    try:
        assert storage.bio is not None
        conns = {c.id: c for c in storage.connections}
        for chunk in storage.chunks:
            for start, end in ((0, 0), (0, 3000), (3000, 0), (1500, 1500)):
                narrowed = chunk._replace(message_start_time=chunk.message_start_time + start,
                                          message_end_time=chunk.message_end_time - end)
                for kept in ({1, 2, 3, 4}, {2, 4}, {3}):
                    want = [(m.connection.id, m.timestamp, m.data) for m in msgsrc(
                        narrowed, {c: conns[c] for c in kept}, narrowed.message_start_time,
                        narrowed.message_end_time + 1, storage.bio) if m.connection]
                    got = bag_reader.read_chunk(storage.bio, narrowed,
                                                 {c: c for c in kept})
                    if got is not None:
                        assert list(zip(*got)) == want
                    else:
                        assert cls is Writer and chunk is storage.chunks[0]
    finally:
        storage.close()
