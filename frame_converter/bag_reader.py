"""convert_bag's input: a rosbag2's messages, exactly as rosbags' Reader yields them, in batches.

`batches(reader)` yields the messages that `reader.messages()` yields, in the same order, as
lists of (connection id, log time, data), the connection being the one rosbags' reader
yields. For an indexed MCAP storage whose chunks do not overlap in log time (every bag
rosbags or convert_bag writes from a bag in log-time order), it reads the chunks itself,
through the summary's chunk indexes, each chunk with one read and one pass over its
records, instead of rosbags' per-record reads, per-message tuples and merge of all chunks:

- rosbags merges the chunks' messages by (log time, chunk offset), each chunk's sorted
  stably by log time and limited to its index's [start, end] time and to the bag's
  channels. Chunks sorted by time whose ranges meet at most at one end (the earlier in the
  file first) merge to their concatenation, which is what is read here.
- A chunk this parser does not take as it is (compressed, with a CRC that does not match,
  holding records other than messages, truncated or malformed) is read by rosbags' own
  chunk reader (`msgsrc`), with rosbags' result or error.
- Anything else goes rosbags' way entirely: an SQLite storage, a bag compressed per file or
  per message, an MCAP without chunk indexes, chunks that overlap in time.
"""

from __future__ import annotations

from binascii import crc32
import copy
from itertools import islice
import struct
from typing import BinaryIO, Final, Iterator, Sequence

from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import ChunkInfo, McapReader, msgsrc

__all__ = ['Batch', 'BagMessages', 'BATCH', 'batched', 'read_chunk']

# Connection ids, log times and data of a run of messages, of equal lengths.
Batch = tuple[Sequence[int], Sequence[int], Sequence[bytes]]

BATCH: Final = 4096     # messages per batch where rosbags' reader yields them one by one
OP_MESSAGE: Final = 0x05
# A message record's opcode, length, channel id, sequence, log time (publish time follows).
_MESSAGE: Final = struct.Struct('<BQHIQ')
_MESSAGE_FIXED: Final = 1 + 8 + 2 + 4 + 8 + 8
# A chunk record from its uncompressed CRC to its records: CRC, compression (empty), size.
_CHUNK_TAIL: Final = struct.Struct('<IIQ')
_CHUNK_TAIL_AT: Final = 9 + 8 + 8 + 8    # opcode, length, start and end time, size


class BagMessages:
    """A bag's messages as rosbags' `reader.messages()` yields them, batch by batch.

    Iterate for batches; afterwards `fast_chunks` counts the chunks read here,
    `rosbags_chunks` those read by rosbags' chunk reader, `rosbags_storages` the storage
    files read entirely by rosbags' reader. With `parts`, only those files of a split bag
    (indexes into its storage files, in the bag's order), each as rosbags' reader yields
    the file's messages within the bag: it reads a split bag file after file.
    """

    def __init__(self, reader: Reader, parts: Sequence[int] | None = None) -> None:
        self.reader = reader
        self.parts = parts
        self.fast_chunks = 0
        self.rosbags_chunks = 0
        self.rosbags_storages = 0

    def __iter__(self) -> Iterator[Batch]:
        """Yield the messages as (ids, log times, data) batches, in rosbags' order."""
        reader = self.reader
        storage = reader.storage
        connections = reader.connections
        if isinstance(storage, McapReader):
            if self.parts is None or list(self.parts) == [0]:
                yield from self._storage(storage, {c.id: c.id for c in connections})
            return
        fast = isinstance(storage, DirectoryReader) and not storage.metadata.compression_mode \
            and all(isinstance(s, McapReader) for s in storage.storages)
        if not isinstance(storage, DirectoryReader) or (self.parts is None and not fast):
            self.rosbags_storages += len(getattr(storage, 'storages', [storage]))
            yield from batched(reader.messages())
            return
        parts = range(len(storage.storages)) if self.parts is None else self.parts
        for k in parts:
            part = storage.storages[k]
            if not fast:
                # rosbags' reader on this one file: its DirectoryReader, limited to the file.
                self.rosbags_storages += 1
                one = copy.copy(storage)
                one.storages = [part]
                yield from batched(one.messages(connections))
                continue
            ids = _bag_ids(part, connections)
            if ids:
                assert isinstance(part, McapReader)
                yield from self._storage(part, ids)

    def last_first(self, part: int) -> Iterator[Batch] | None:
        """Yield file `part`'s chunks, each a batch in its own order, the last chunk first.

        For reading back from a file's end (its last Odometry); None where the file is not
        read chunk by chunk here (an SQLite file, a compressed bag, chunks that overlap).
        """
        storage = self.reader.storage
        if isinstance(storage, McapReader):
            files: Sequence[object] = [storage]
        elif isinstance(storage, DirectoryReader) and not storage.metadata.compression_mode:
            files = storage.storages
        else:
            return None
        file = files[part]
        if not isinstance(file, McapReader):
            return None
        ids = _bag_ids(file, self.reader.connections)
        chunks = _in_order(file, ids)
        if chunks is None:
            return None
        return self._chunks(file, ids, chunks[::-1])

    def _storage(self, storage: McapReader, ids: dict[int, int]) -> Iterator[Batch]:
        """Yield one MCAP file's messages, its channel ids mapped to the bag's by `ids`."""
        chunks = _in_order(storage, ids)
        if chunks is None:
            self.rosbags_storages += 1
            conns = [x for x in storage.connections if x.id in ids]
            for batch in batched(storage.messages(conns)):
                yield [ids[c] for c in batch[0]], batch[1], batch[2]
            return
        yield from self._chunks(storage, ids, chunks)

    def _chunks(self, storage: McapReader, ids: dict[int, int],
                chunks: Sequence[ChunkInfo]) -> Iterator[Batch]:
        # The chunks' messages, a batch a chunk, in the order given.
        identity = all(k == v for k, v in ids.items())
        bio = storage.bio
        assert bio is not None
        channel_map = {c.id: c for c in storage.connections if c.id in ids}
        batch: Batch
        for chunk in chunks:
            fast = read_chunk(bio, chunk, ids)
            if fast is None:
                self.rosbags_chunks += 1
                msgs = [(m.connection.id, m.timestamp, m.data)
                        for m in msgsrc(chunk, channel_map, chunk.message_start_time,
                                        chunk.message_end_time + 1, bio)
                        if m.connection is not None and m.data is not None]
                batch = [m[0] for m in msgs], [m[1] for m in msgs], [m[2] for m in msgs]
            else:
                batch = fast
                self.fast_chunks += 1
            if not identity:
                batch = [ids[c] for c in batch[0]], batch[1], batch[2]
            if batch[0]:
                yield batch


def _bag_ids(part: object, connections: Sequence[Connection]) -> dict[int, int]:
    # A file's channel ids mapped to the bag's connections, as rosbags maps them.
    ids = {}
    for x in getattr(part, 'connections', []):
        match = next((y for y in connections if y.topic == x.topic
                      and y.msgtype == x.msgtype and y.ext == x.ext
                      and (not x.digest or not y.digest or y.digest == x.digest)), None)
        if match is not None:
            ids[x.id] = match.id
    return ids


def batched(messages: Iterator[tuple[Connection, int, bytes]]) -> Iterator[Batch]:
    """Batch (connection, log time, data) messages as (ids, log times, data), BATCH each."""
    while run := list(islice(messages, BATCH)):
        conns, times, datas = zip(*run)
        yield [c.id for c in conns], times, datas


def _in_order(storage: McapReader, ids: dict[int, int]) -> list[ChunkInfo] | None:
    """Return the chunks rosbags reads, in its merge order, or None if they overlap."""
    if not storage.chunks:
        return None     # rosbags scans the file record by record
    chunks = sorted((x for x in storage.chunks if any(x.channel_count.get(c, 0) for c in ids)),
                    key=lambda x: (x.message_start_time, x.message_end_time,
                                   x.chunk_start_offset))
    for a, b in zip(chunks, chunks[1:]):
        if not (a.message_end_time < b.message_start_time or (
                a.message_end_time == b.message_start_time
                and a.chunk_start_offset < b.chunk_start_offset)):
            return None
    if any(x.message_start_time > x.message_end_time for x in chunks):
        return None
    return chunks


def read_chunk(bio: BinaryIO, chunk: ChunkInfo, ids: dict[int, int]) -> Batch | None:
    """Return an uncompressed chunk's messages as rosbags' `msgsrc` yields them, or None.

    None: the chunk is compressed, its CRC does not match, or its records are not exactly
    message records filling it (rosbags' reader then reads it, with its result or error).
    """
    size = chunk.uncompressed_size
    if chunk.compression or chunk.compressed_size != size:
        return None
    # As rosbags: the CRC at its place in the chunk record, the records after the empty
    # compression string, as long as the chunk index says.
    bio.seek(chunk.chunk_start_offset + _CHUNK_TAIL_AT)
    raw = bio.read(_CHUNK_TAIL.size + size)
    if len(raw) != _CHUNK_TAIL.size + size:
        return None
    crc = _CHUNK_TAIL.unpack_from(raw)[0]
    raw = raw[_CHUNK_TAIL.size:]
    if crc and crc32(raw) != crc:
        return None
    channels: list[int] = []
    times: list[int] = []
    datas: list[bytes] = []
    add_channel, add_time, add_data = channels.append, times.append, datas.append
    unpack = _MESSAGE.unpack_from
    pos = 0
    last = size - _MESSAGE_FIXED
    try:
        while pos <= last:
            op, length, channel, _, log_time = unpack(raw, pos)
            end = pos + 9 + length
            if op != OP_MESSAGE or length < _MESSAGE_FIXED - 9 or end > size:
                return None
            add_channel(channel)
            add_time(log_time)
            add_data(raw[pos + _MESSAGE_FIXED:end])
            pos = end
    except struct.error:
        return None
    if pos != size:
        return None
    # rosbags keeps the bag's channels within the index's time range, sorted stably by time.
    start, stop = chunk.message_start_time, chunk.message_end_time
    if not channels:
        return channels, times, datas
    keep: list[int] | None = None
    if min(times) < start or max(times) > stop or not set(channels) <= ids.keys():
        keep = [k for k, (c, t) in enumerate(zip(channels, times))
                if start <= t <= stop and c in ids]
    order = keep
    if times != sorted(times):
        order = sorted(keep if keep is not None else range(len(times)), key=times.__getitem__)
    if order is not None:
        channels = [channels[k] for k in order]
        times = [times[k] for k in order]
        datas = [datas[k] for k in order]
    return channels, times, datas
