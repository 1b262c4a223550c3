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

A damaged storage file (`SalvageReader`, which convert_bag opens its rosbag2 inputs with)
gives every message it still holds, and says what is damaged (`Damage`: where, in words,
and how many messages the last pass over the file read), instead of rosbags' error or, for
bytes that still parse, its silent loss of the rest of a chunk:

- MCAP (`SalvageMcapReader`): each chunk's messages are checked against the count its index
  lists; a chunk that falls short, or that rosbags' chunk reader fails on, is read record by
  record, each message checked (its opcode, length, channel and log time, and against the
  message index), past damaged bytes to the next record that checks. A file whose summary
  cannot be read (truncated, or damaged at its end) is scanned from its header, record by
  record, past damaged bytes to the next chunk, in file order. A chunk that does not
  decompress is lost whole.
- SQLite (`SalvageSqlite3Reader`): after SQLite's error (at opening or mid-way, "database
  disk image is malformed"), the file's pages are read directly: every cell of every table
  leaf page that is a messages row, and such cells found in a page that is no database
  page; the rows in rosbags' order (log time, then row id), from where SQLite stopped.
"""

from __future__ import annotations

from array import array
from binascii import crc32
from collections import Counter
import copy
from dataclasses import dataclass, field
from functools import partial
import heapq
from io import BytesIO
from itertools import islice
import mmap
import os
from pathlib import Path
import re
import sqlite3
import struct
from typing import BinaryIO, Callable, Collection, Final, Generator, Iterable, Iterator, \
    Mapping, NamedTuple, Sequence, TYPE_CHECKING
from urllib.request import pathname2url

import apsw
import numpy as np
from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinition, \
    MessageDefinitionFormat
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.rosbag2.metadata import parse_qos, ReaderMetadata
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import Channel, ChunkInfo, DECOMPRESSORS, get_msgdef, \
    get_qos, MAXSIZE, McapReader, msgsrc, read_bytes, read_string, Schema, Statistics
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

if TYPE_CHECKING:
    from rosbags.interfaces.typing import RPath
    from rosbags.rosbag2.reader import ReaderProtocol

__all__ = ['Batch', 'BagMessages', 'BATCH', 'batched', 'read_chunk', 'Damage',
           'SalvageReader', 'SalvageMcapReader', 'SalvageSqlite3Reader', 'SqlitePages']

# Connection ids, log times and data of a run of messages, of equal lengths.
Batch = tuple[Sequence[int], Sequence[int], Sequence[bytes]]

BATCH: Final = 4096     # messages per batch where rosbags' reader yields them one by one
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x06, 0x07
OP_FOOTER, OP_DATA_END = 0x02, 0x0F
# A message record's opcode, length, channel id, sequence, log time (publish time follows).
_MESSAGE: Final = struct.Struct('<BQHIQ')
_MESSAGE_FIXED: Final = 1 + 8 + 2 + 4 + 8 + 8
# A chunk record from its uncompressed CRC to its records: CRC, compression (empty), size.
_CHUNK_TAIL: Final = struct.Struct('<IIQ')
_CHUNK_TAIL_AT: Final = 9 + 8 + 8 + 8    # opcode, length, start and end time, size


class BagMessages:
    """A bag's messages as rosbags' `reader.messages()` yields them, batch by batch.

    Iterate for batches; afterwards `fast_chunks` counts the chunks read here,
    `rosbags_chunks` those read by rosbags' chunk reader, `salvaged_chunks` the damaged ones
    a SalvageMcapReader read record by record, `rosbags_storages` the storage files read
    entirely by rosbags' reader (or a salvaging reader's own, for an SQLite file). With
    `parts`, only those files of a split bag (indexes into its storage files, in the bag's
    order), each as rosbags' reader yields the file's messages within the bag: it reads a
    split bag file after file.
    """

    def __init__(self, reader: Reader, parts: Sequence[int] | None = None) -> None:
        self.reader = reader
        self.parts = parts
        self.fast_chunks = 0
        self.rosbags_chunks = 0
        self.rosbags_storages = 0
        self.salvaged_chunks = 0

    def __iter__(self) -> Iterator[Batch]:
        """Yield the messages as (ids, log times, data) batches, in rosbags' order."""
        reader = self.reader
        storage = reader.storage
        connections = reader.connections
        if isinstance(storage, McapReader):
            if self.parts is None or list(self.parts) == [0]:
                ids = {c.id: c.id for c in connections}
                yield from _counted(storage, partial(self._storage, storage, ids))
            return
        if not isinstance(storage, DirectoryReader):
            self.rosbags_storages += 1
            yield from _counted(storage, partial(_reader_batches, reader))
            return
        fast = not storage.metadata.compression_mode \
            and all(isinstance(s, McapReader) for s in storage.storages)
        # A salvaging reader's files are read one by one, each pass counted (`Damage.read`).
        salvage = any(isinstance(s, (SalvageMcapReader, SalvageSqlite3Reader))
                      for s in storage.storages)
        if self.parts is None and not fast and not salvage:
            self.rosbags_storages += len(storage.storages)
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
                yield from _counted(part, partial(_reader_batches, one, connections))
                continue
            ids = _bag_ids(part, connections)
            if ids:
                assert isinstance(part, McapReader)
                yield from _counted(part, partial(self._storage, part, ids))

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
        checked = storage if isinstance(storage, SalvageMcapReader) else None
        for chunk in chunks:
            fast = read_chunk(bio, chunk, ids)
            if checked is not None and fast is not None \
                    and _listed(chunk, ids) not in (None, len(fast[0])):
                fast = None     # fewer messages than its index lists: damaged within
            if fast is None and checked is not None:
                batch, salvaged = checked.checked_chunk(chunk, ids)
                if salvaged:
                    self.salvaged_chunks += 1
                else:
                    self.rosbags_chunks += 1
            elif fast is None:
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


def _reader_batches(reader: Reader | DirectoryReader,
                    connections: Collection[Connection] = ()) -> Iterator[Batch]:
    # rosbags' reader's messages (of these connections; a Reader's: all by default).
    return batched(reader.messages(connections))


def _counted(storage: object, batches: Callable[[], Iterator[Batch]]) -> Iterator[Batch]:
    """Yield one storage file's whole pass, `batches()`, its messages counted in its Damage.

    An SQLite file whose reading SQLite stops with an error goes on from there with the
    messages its pages still hold (SalvageSqlite3Reader.salvage).
    """
    damage = getattr(storage, 'damage', None)
    if not isinstance(damage, Damage):
        yield from batches()
        return
    damage.read = 0
    if not isinstance(storage, SalvageSqlite3Reader) or storage.salvaging:
        for batch in batches():
            damage.read += len(batch[0])
            yield batch
        return
    last: int | None = None     # the last log time yielded, and how many messages had it
    same = 0
    try:
        for batch in batches():
            times = batch[1]
            if times:
                if times[-1] == last:
                    same += len(times)
                else:
                    last = times[-1]
                    same = times.count(last)
            damage.read += len(batch[0])
            yield batch
        return
    except apsw.Error as exc:
        storage.salvage(exc)
    # Read again, now from the pages, after what was read: in rosbags' order, by log time.
    for batch in _after(batches(), last, same):
        damage.read += len(batch[0])
        yield batch


def _after(batches: Iterator[Batch], last: int | None, same: int) -> Iterator[Batch]:
    # The messages after the first `same` of log time `last` (and all before it).
    for ids, times, datas in batches:
        if last is not None:
            k = 0
            while k < len(times) and (times[k] < last or (times[k] == last and same > 0)):
                same -= times[k] == last
                k += 1
            if k == len(times):
                continue
            ids, times, datas = ids[k:], times[k:], datas[k:]
            last = None
        yield ids, times, datas


def _listed(chunk: ChunkInfo, ids: Collection[int]) -> int | None:
    # The messages of these channels the chunk's message indexes list; None without them.
    if not chunk.channel_count:
        return None
    return sum(chunk.channel_count.get(c, 0) for c in ids)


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


# --- damaged storage files -------------------------------------------------------------------

JUNK: Final = 'bytes that are no MCAP record'
BAD_LENGTH: Final = 'a record with a bad length'
NO_DECOMPRESS: Final = 'a chunk that does not decompress'
BAD_CRC: Final = 'a chunk whose checksum does not match'
NO_PAGE: Final = 'a page that is no database page'
BAD_RECORD: Final = 'a damaged record'


@dataclass
class Damage:
    """What is wrong with one storage file, as found opening and reading it.

    places: the byte offset of each damaged place found, and what is there, in words;
    truncated: the file's size and the words saying so, where it ends before its end;
    read: the messages that the last whole pass over the file read.
    """

    places: dict[int, str] = field(default_factory=dict)
    truncated: tuple[int, str] | None = None
    read: int = 0

    def note(self, offset: int, what: str) -> None:
        """Add a damaged place (the first words said of a place stay)."""
        self.places.setdefault(offset, what)

    @property
    def found(self) -> bool:
        """Whether the file is damaged."""
        return bool(self.places) or self.truncated is not None


_RECORD: Final = struct.Struct('<BQ')
# A chunk record up to its compression string: opcode, length, start and end time,
# uncompressed size, CRC, the compression string's length.
_CHUNK_HEAD: Final = struct.Struct('<BQQQQII')
_INDEX_HEAD: Final = struct.Struct('<BQHI')     # a message index: opcode, length, channel, size
_U64: Final = struct.Struct('<Q')
_OPCODES: Final = frozenset(range(0x01, 0x11))
MAGIC: Final = b'\x89MCAP0\r\n'
_FOOTER_HEAD: Final = bytes([OP_FOOTER]) + _U64.pack(20)
_COMPRESSIONS: Final = (b'', b'lz4', b'zstd')
_ENCODINGS: Final = ('ros2msg', 'ros2idl', 'omgidl', '')


class _ChunkHead(NamedTuple):
    start: int          # log times
    end: int
    size: int           # uncompressed
    crc: int
    compression: str
    data: int           # where its records (compressed) start, and how long they are
    length: int
    stop: int           # the offset after the chunk record


def _chunk_head(buf: bytes | mmap.mmap, pos: int, size: int) -> _ChunkHead | None:
    # The chunk record at `pos`, if its header is one (it may run past `size`).
    if pos + _CHUNK_HEAD.size > size:
        return None
    op, length, start, end, usize, crc, clen = _CHUNK_HEAD.unpack_from(buf, pos)
    at = pos + _CHUNK_HEAD.size
    if op != OP_CHUNK or clen not in (0, 3, 4) or start > end or usize >= 1 << 40 \
            or at + clen + 8 > size:
        return None
    compression = bytes(buf[at:at + clen])
    (csize,) = _U64.unpack_from(buf, at + clen)
    if compression not in _COMPRESSIONS or length != 40 + clen + csize \
            or (not clen and csize != usize):
        return None
    return _ChunkHead(start, end, usize, crc, compression.decode(), at + clen + 8, csize,
                      pos + 9 + length)


def _message_at(raw: bytes, pos: int, channels: Collection[int], lo: int, hi: int
                ) -> tuple[int, int, int] | None:
    # (channel, log time, end) of the message record at `pos` if it is one: its length
    # within `raw`, its channel one of the file's, its log time within [lo, hi].
    if pos + 9 + 22 > len(raw):
        return None
    op, length, channel, _, log_time = _MESSAGE.unpack_from(raw, pos)
    end = pos + 9 + length
    if op != OP_MESSAGE or length < 22 or end > len(raw) or channel not in channels \
            or not lo <= log_time <= hi:
        return None
    return channel, log_time, end


def _resync(raw: bytes, pos: int, channels: Collection[int], lo: int, hi: int) -> int | None:
    # The next offset from `pos` where a message record starts that checks, followed by
    # the chunk's end or another such record.
    while (pos := raw.find(b'\x05', pos)) >= 0:
        found = _message_at(raw, pos, channels, lo, hi)
        if found is not None and (found[2] == len(raw)
                                  or _message_at(raw, found[2], channels, lo, hi)):
            return pos
        pos += 1
    return None


def _next_chunk(buf: mmap.mmap, pos: int, size: int) -> int | None:
    # The next offset from `pos` where a chunk record or the data end record starts.
    end = buf.find(bytes([OP_DATA_END]) + _U64.pack(4), pos)
    while True:
        chunk = buf.find(bytes([OP_CHUNK]), pos, size if end < 0 else end)
        if chunk < 0:
            return end if end >= 0 else None
        if _chunk_head(buf, chunk, size) is not None:
            return chunk
        pos = chunk + 1


class SalvageMcapReader(McapReader):
    """rosbags' MCAP reader that reads what a damaged file still holds, and notes the damage.

    Opening is rosbags' own; if the summary or the footer cannot be read (the file is
    truncated, or damaged at its end), it scans the file from its header on instead, record
    by record, past damaged bytes to the next chunk. Reading an indexed file, each chunk is
    rosbags' chunk reader's if it gives the count its message indexes list, or else read
    record by record (`checked_chunk`); a scanned file is read in file order.
    """

    def __init__(self, path: RPath) -> None:
        super().__init__(path)
        self.damage = Damage()
        self.summary_count: int | None = None   # the message count its summary gives
        self._indexed = False

    def read_index(self) -> None:
        """Read the summary (rosbags'); note that it was read."""
        super().read_index()
        self._indexed = True

    def _open(self) -> None:
        try:
            super()._open()
        except Exception as exc:  # noqa: B902 (rosbags, struct, decoding and zstd errors)
            if not self.data_start:
                raise   # no MCAP header: not an MCAP file, nothing in it to read
            self._rescan(exc)
            return
        if self._indexed and self.statistics is not None:
            self.summary_count = self.statistics.message_count

    def _rescan(self, exc: Exception) -> None:
        # Schemas, channels and counts from a scan of the whole file.
        self.schemas.clear()
        self.channels.clear()
        self.chunks.clear()
        self.connections.clear()
        self.statistics = None
        self.summary_count = None
        assert self.bio is not None
        size = os.fstat(self.bio.fileno()).st_size
        self.bio.seek(max(size - 37, 0))
        footer = self.bio.read(37)
        counts: Counter[int] = Counter()
        start, end = MAXSIZE, 0
        for channel, log_time, _ in self._scan():
            counts[channel] += 1
            start = min(start, log_time)
            end = max(end, log_time)
        if self.damage.truncated is None:
            # The data ends where it should: what rosbags could not read is the footer, the
            # summary, or (without a summary) a record the scan noted.
            if len(footer) != 37 or footer[:9] != _FOOTER_HEAD or footer[-8:] != MAGIC:
                self.damage.note(size - len(footer), 'a footer that cannot be read')
            elif summary := _U64.unpack_from(footer, 9)[0]:
                self.damage.note(summary, 'a summary that cannot be read')
            elif not self.damage.places:
                self.damage.note(self.data_start, f'a record rosbags cannot read: {exc}')
        total = sum(counts.values())
        self.statistics = Statistics(total, len(self.schemas), len(self.channels), 0, 0, 0,
                                     start, end, dict(counts))
        self.connections = [x._replace(msgcount=counts.get(x.id, 0)) for x in self.connections]
        self.metadata = self.metadata._replace(
            duration=end - start + 1 if total else 0, start_time=start if total else MAXSIZE,
            end_time=end + 1 if total else 0, message_count=total)

    def _register(self, op: int, body: bytes) -> bool:
        # Take a schema or channel record (as rosbags' read_index does); False if it is none.
        rec = BytesIO(body)
        try:
            (key,) = struct.unpack('<H', rec.read(2))
            if op == OP_SCHEMA:
                schema = Schema(key, read_string(rec), read_string(rec), read_string(rec))
                if rec.tell() != len(body) or schema.encoding not in _ENCODINGS:
                    return False
                self.schemas.setdefault(key, schema)
                return True
            (schema_id,) = struct.unpack('<H', rec.read(2))
            topic, encoding, metadata = read_string(rec), read_string(rec), read_bytes(rec)
            if rec.tell() != len(body):
                return False
            qos = get_qos(metadata)
        except (ReaderError, struct.error, ValueError):
            return False
        if key in self.channels:
            return True
        schema_name = self.schemas.get(schema_id, Schema(0, '__schemaless__', 'cdr', '')).name
        self.channels[key] = Channel(key, schema_name, topic, encoding, metadata)
        self.connections.append(Connection(
            key, topic, schema_name, get_msgdef(self.schemas.get(schema_id)), '', 0,
            ConnectionExtRosbag2(encoding, qos), self))
        return True

    def _records(self, raw: bytes, base: int | None, where: int, lo: int, hi: int,
                 register: bool, prefix: bool = False) -> list[tuple[int, int, int, bytes]]:
        """Return a chunk's messages that check, as (offset, channel, log time, data).

        The records in order, past a damaged one to the next message record that checks;
        a damaged place noted at its byte (`base` + its offset in the chunk) or, in a
        compressed chunk, at the chunk's (`where`). `prefix`: the file ends within `raw`.
        """
        out = []
        pos = 0
        size = len(raw)
        while pos < size:
            bad = None
            end = size
            if pos + 9 > size:
                if prefix:
                    break   # the record the file ends in
                bad = BAD_LENGTH
            else:
                op, length = _RECORD.unpack_from(raw, pos)
                end = pos + 9 + length
                if op not in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
                    bad = JUNK
                elif end > size:
                    bad = BAD_LENGTH
                elif op == OP_MESSAGE:
                    found = _message_at(raw, pos, self.channels, lo, hi)
                    if found is None:
                        bad = BAD_LENGTH if length < 22 else JUNK
                    else:
                        out.append((pos, found[0], found[1], raw[pos + 31:end]))
                elif register and not self._register(op, raw[pos + 9:end]):
                    bad = JUNK
            if bad is None:
                pos = end
                continue
            if prefix and end > size:
                break   # the record the file ends in
            self.damage.note(where if base is None else base + pos, bad)
            found_at = _resync(raw, pos + 1, self.channels, lo, hi)
            if found_at is None:
                break
            pos = found_at
        return out

    def _scan(self) -> Iterator[tuple[int, int, bytes]]:
        """Yield (channel, log time, data) of every message the file holds, in file order.

        From the header on, record by record to the data end record, schemas and channels
        taken as they come; past damaged bytes to the next chunk; into each chunk (each
        message checked, see _records).
        """
        assert self.bio is not None
        size = os.fstat(self.bio.fileno()).st_size
        with mmap.mmap(self.bio.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            pos = self.data_start
            while True:
                if pos + 9 > size:
                    self.damage.truncated = (size, 'the file ends before its summary'
                                             if pos >= size else 'it ends inside a record')
                    return
                op, length = _RECORD.unpack_from(buf, pos)
                end = pos + 9 + length
                if op in (OP_DATA_END, OP_FOOTER):
                    return
                if op == OP_CHUNK and (head := _chunk_head(buf, pos, size)) is not None:
                    yield from self._scanned_chunk(buf, pos, head, size)
                    if head.stop > size:
                        self.damage.truncated = (size, 'it ends inside a chunk')
                        return
                    pos = head.stop
                    continue
                if op in _OPCODES and op != OP_CHUNK and end <= size:
                    if op in (OP_SCHEMA, OP_CHANNEL):
                        ok = self._register(op, bytes(buf[pos + 9:end]))
                    elif op == OP_MESSAGE:
                        record = bytes(buf[pos:end])
                        found = _message_at(record, 0, self.channels, 0, MAXSIZE)
                        ok = found is not None
                        if found is not None:
                            yield found[0], found[1], record[31:]
                    else:
                        ok = True
                    if ok:
                        pos = end
                        continue
                nxt = _next_chunk(buf, pos + 1, size)
                if nxt is None and op in _OPCODES and end > size:
                    self.damage.truncated = (size, 'it ends inside a record')
                    return
                self.damage.note(pos, BAD_LENGTH if op in _OPCODES and end > size else JUNK)
                if nxt is None:
                    return
                pos = nxt

    def _scanned_chunk(self, buf: mmap.mmap, pos: int, head: _ChunkHead, size: int
                       ) -> Iterator[tuple[int, int, bytes]]:
        # The messages of the chunk record at `pos`, found scanning.
        data = bytes(buf[head.data:min(head.data + head.length, size)])
        cut = head.data + head.length > size
        if head.compression:
            if cut:
                return      # a compressed chunk cut off: lost whole
            raw = self._decompressed(data, head.compression, head.size, pos)
            if raw is None:
                return
        else:
            raw = data
        if head.crc and not cut and crc32(raw) != head.crc:
            self.damage.note(pos, BAD_CRC)
        base = None if head.compression else head.data
        for _, channel, log_time, message in self._records(
                raw, base, pos, head.start, head.end, register=True, prefix=cut):
            yield channel, log_time, message

    def _decompressed(self, data: bytes, compression: str, size: int, where: int
                      ) -> bytes | None:
        # The chunk's records; None (noted) if they do not decompress to their size.
        try:
            raw = DECOMPRESSORS[compression](data, size)
        except Exception:  # noqa: B902 (lz4's and zstd's errors)
            raw = None
        if raw is None or len(raw) != size:
            self.damage.note(where, NO_DECOMPRESS)
            return None
        return raw

    def checked_chunk(self, chunk: ChunkInfo, ids: Collection[int], lo: int | None = None,
                      hi: int | None = None) -> tuple[Batch, bool]:
        """Return an indexed chunk's messages as rosbags' `msgsrc` yields them, and if damaged.

        Those of channels `ids` with a log time in [lo, hi) (by default its index's
        range). rosbags' chunk reader's result if it gives the count the chunk's message
        indexes list (or, without them, if the chunk's records check); else each record
        that checks, in the chunk or at an offset its message indexes give, the damage noted.
        """
        assert self.bio is not None
        lo = chunk.message_start_time if lo is None else lo
        hi = chunk.message_end_time + 1 if hi is None else hi
        conns = {c.id: c for c in self.connections if c.id in ids}
        msgs: list[tuple[int, int, bytes]] | None
        try:
            msgs = [(m.connection.id, m.timestamp, m.data)
                    for m in msgsrc(chunk, conns, lo, hi, self.bio)
                    if m.connection is not None and m.data is not None]
        except Exception:  # noqa: B902 (rosbags', struct, lz4 and zstd errors)
            msgs = None
        whole = lo <= chunk.message_start_time and hi > chunk.message_end_time
        listed = _listed(chunk, ids) if whole else None
        if msgs is not None and listed is not None and len(msgs) == listed:
            return _batch(msgs), False
        before = dict(self.damage.places)
        raw, base = self._chunk_records(chunk)
        if raw is None:
            return _batch([]), True
        where = chunk.chunk_start_offset
        found = {at: (channel, log_time, data) for at, channel, log_time, data in self._records(
            raw, base, where, chunk.message_start_time, chunk.message_end_time, False)}
        if msgs is not None and listed is None and self.damage.places == before:
            return _batch(msgs), False      # no index to count against, and it checks
        for at, message in self._by_index(chunk, raw).items():
            found.setdefault(at, message)
        if self.damage.places == before:
            self.damage.note(where, 'a chunk holding fewer messages than its index lists')
        kept = sorted((log_time, at, channel, data) for at, (channel, log_time, data)
                      in found.items() if channel in conns and lo <= log_time < hi)
        return _batch([(channel, log_time, data) for log_time, _, channel, data in kept]), True

    def _chunk_records(self, chunk: ChunkInfo) -> tuple[bytes | None, int | None]:
        # The chunk's records (None, noted, if they cannot be read) and, uncompressed, the
        # file offset they start at; the CRC checked (a mismatch noted).
        assert self.bio is not None
        where = chunk.chunk_start_offset
        self.bio.seek(where)
        head = self.bio.read(_CHUNK_HEAD.size)
        crc = _CHUNK_HEAD.unpack_from(head)[5] if len(head) == _CHUNK_HEAD.size else 0
        at = where + 9 + 40 + len(chunk.compression)
        self.bio.seek(at)
        data = self.bio.read(chunk.compressed_size)
        if len(data) != chunk.compressed_size:
            self.damage.note(where, 'a chunk that runs past the end of the file')
            if chunk.compression:
                return None, None
        raw: bytes | None = data
        if chunk.compression:
            raw = self._decompressed(data, chunk.compression, chunk.uncompressed_size, where)
        if raw is not None and crc and crc32(raw) != crc:
            self.damage.note(where, BAD_CRC)
        return raw, None if chunk.compression else at

    def _by_index(self, chunk: ChunkInfo, raw: bytes) -> dict[int, tuple[int, int, bytes]]:
        # The messages at the offsets the chunk's message indexes give that check against
        # them (their channel and log time): {offset: (channel, log time, data)}.
        assert self.bio is not None
        found = {}
        for channel, at in chunk.message_index_offsets.items():
            self.bio.seek(at)
            head = self.bio.read(_INDEX_HEAD.size)
            if len(head) != _INDEX_HEAD.size:
                continue
            op, length, index_channel, entries = _INDEX_HEAD.unpack(head)
            if op != OP_MESSAGE_INDEX or index_channel != channel or length != 6 + entries \
                    or entries % 16:
                continue
            index = self.bio.read(entries)
            for log_time, offset in struct.iter_unpack('<QQ', index[:len(index) // 16 * 16]):
                message = _message_at(raw, offset, (channel,), log_time, log_time)
                if message is not None:
                    found[offset] = channel, log_time, raw[offset + 31:message[2]]
        return found

    def messages(self, connections: Collection[Connection], start: int | None = None,
                 stop: int | None = None) -> Generator[tuple[Connection, int, bytes], None, None]:
        """Yield the messages as rosbags' reader does, of what the file still holds.

        An indexed file: rosbags' merge of its chunks, each chunk checked (checked_chunk);
        a file without chunk indexes, or whose summary could not be read: scanned, in file
        order.
        """
        conns = {c.id: c for c in connections}
        if not self.chunks:
            lo, hi = 0 if start is None else start, MAXSIZE if stop is None else stop
            for channel, log_time, data in self._scan():
                if channel in conns and lo <= log_time < hi:
                    yield conns[channel], log_time, data
            return
        sources = [self._merged(x, conns, start, stop) for x in self.chunks
                   if (start is None or start < x.message_end_time + 1)
                   and (stop is None or x.message_start_time < stop)
                   and any(x.channel_count.get(c, 0) for c in conns)]
        for log_time, offset, _, channel, data in heapq.merge(*sources):
            if offset:
                yield conns[channel], log_time, data

    def _merged(self, chunk: ChunkInfo, conns: Mapping[int, Connection], start: int | None,
                stop: int | None) -> Iterator[tuple[int, int, int, int, bytes]]:
        # msgsrc's order for heapq.merge: first the chunk's start, then its messages.
        yield chunk.message_start_time, 0, 0, 0, b''
        lo = chunk.message_start_time if start is None else start
        hi = chunk.message_end_time + 1 if stop is None else stop
        (channels, times, datas), _ = self.checked_chunk(chunk, conns, lo, hi)
        for k, (channel, log_time, data) in enumerate(zip(channels, times, datas)):
            yield log_time, chunk.chunk_start_offset, k, channel, data


def _batch(msgs: Sequence[tuple[int, int, bytes]]) -> Batch:
    return [m[0] for m in msgs], [m[1] for m in msgs], [m[2] for m in msgs]


# --- SQLite -------------------------------------------------------------------------------------

_SQLITE_MAGIC: Final = b'SQLite format 3\x00'
_U16BE: Final = struct.Struct('>H')
_U32BE: Final = struct.Struct('>I')
_LEAF_HEAD: Final = struct.Struct('>BHHHB')     # type, first freeblock, cells, content, frag.
_INT_SIZES: Final = {1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8, 8: 0, 9: 0}
_SIZES: Final = {0: 0, 7: 8, **_INT_SIZES}
_HEADER: Final = re.compile(rb'[\x05-\x0d]\x00')    # a messages row's record header starts so
_FORMATS: Final = {'ros2msg': MessageDefinitionFormat.MSG, 'ros2idl': MessageDefinitionFormat.IDL}


def _varint(buf: bytes | mmap.mmap, pos: int, end: int) -> tuple[int, int] | None:
    # SQLite's varint at `pos` (within `end`): its value and the offset after it.
    value = 0
    for k in range(8):
        if pos + k >= end:
            return None
        byte = buf[pos + k]
        value = value << 7 | byte & 0x7F
        if byte < 0x80:
            return value, pos + k + 1
    if pos + 8 >= end:
        return None
    return value << 8 | buf[pos + 8], pos + 9


def _serial_size(serial: int) -> int | None:
    # The size of a record value of this serial type; None for the reserved types 10, 11.
    if serial >= 12:
        return (serial - 12) // 2
    return _SIZES.get(serial)


def _integer(buf: bytes | mmap.mmap, pos: int, serial: int) -> int:
    if serial in (8, 9):
        return serial - 8
    size = _INT_SIZES[serial]
    return int.from_bytes(buf[pos:pos + size], 'big', signed=True)


class _Row(NamedTuple):
    time: int
    rowid: int
    topic: int
    payload: int        # the file offset of its payload, its local part's length and the
    local: int          # first overflow page (0: none)
    overflow: int
    start: int          # where the data (the row's last value) starts in the payload
    length: int


class _Cell(NamedTuple):
    row: _Row | None    # the messages row, or None: a row of another table
    end: int            # the offset after the cell's local part
    pages: list[int]    # its overflow pages


class SqlitePages:
    """The messages rows an SQLite file's pages hold, read from the file, not through SQLite.

    Every cell of every table leaf page that is a messages row (id, topic_id, timestamp,
    data) of a known topic; in a page that is no database page (neither a b-tree page nor
    an overflow, freelist or pointer map page), such cells found by their shape. Damaged
    places are noted in `damage`: pages, cells whose lengths do not add up, and the file's
    end where it is shorter than its header says.
    """

    def __init__(self, path: Path, topics: Collection[int], damage: Damage) -> None:
        self.topics = set(topics)
        self.damage = damage
        self._file = path.open('rb')
        try:
            self.size = os.fstat(self._file.fileno()).st_size
            if self.size < 100:
                raise ReaderError('its database header is cut off')
            self.buf = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        except BaseException:
            self._file.close()
            raise
        # The rows' fields, a column each (8 bytes a field, not a Python object a row).
        self._columns = [array('q') for _ in _Row._fields]
        try:
            self._scan()
            self.times = np.array(self._columns[0], dtype=np.int64)
            self.topics_read = np.array(self._columns[2], dtype=np.int64)
            self._order = np.lexsort((np.array(self._columns[1], dtype=np.int64), self.times))
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Close the file."""
        self.buf.close()
        self._file.close()

    def _add(self, rows: Iterable[_Row]) -> None:
        for row in rows:
            for column, value in zip(self._columns, row):
                column.append(value)

    def _scan(self) -> None:
        buf, size = self.buf, self.size
        if buf[:16] != _SQLITE_MAGIC:
            raise ReaderError('its database header is damaged')
        page_size = _U16BE.unpack_from(buf, 16)[0]
        page_size = 65536 if page_size == 1 else page_size
        if page_size < 512 or page_size & (page_size - 1):
            raise ReaderError('its database header is damaged')
        self.page_size = page_size
        self.usable = page_size - buf[20]
        pages = -(-size // page_size)
        self.pages = pages
        (counter, header_pages, first_free, valid_for) = (
            _U32BE.unpack_from(buf, 24)[0], _U32BE.unpack_from(buf, 28)[0],
            _U32BE.unpack_from(buf, 32)[0], _U32BE.unpack_from(buf, 92)[0])
        if counter == valid_for and header_pages > pages:
            self.damage.truncated = (size, f'its header gives {header_pages * page_size} bytes')
        elif size % page_size:
            self.damage.truncated = (size, 'it ends inside a page')
        skip = self._freelist(first_free)
        if size > 1 << 30:
            skip.add((1 << 30) // page_size + 1)   # the lock-byte page
        if _U32BE.unpack_from(buf, 52)[0]:          # auto-vacuum: pointer map pages
            skip.update(range(2, pages + 1, self.usable // 5 + 1))
        self.overflow: set[int] = set()
        bad: list[int] = []
        for page in range(1, pages + 1):
            if page in skip:
                continue
            offset = (page - 1) * page_size
            head = offset + 100 if page == 1 else offset
            if head >= size:
                break
            kind = buf[head]
            if kind == 13:
                found = self._leaf(offset, head)
                if found is None:
                    bad.append(page)
                else:
                    self._add(found)
            elif kind not in (2, 5, 10) or not self._inner(offset, head, kind):
                bad.append(page)
        seen: set[int] | None = None
        for page in bad:
            if page in self.overflow:
                continue
            offset = (page - 1) * page_size
            self.damage.note(offset, NO_PAGE)
            found = self._lost_and_found(offset, offset + 100 if page == 1 else offset)
            if found:
                seen = set(self._columns[1]) if seen is None else seen
                for row in found:
                    if row.rowid not in seen:   # (a row whose page is whole is kept)
                        seen.add(row.rowid)
                        self._add([row])

    def _freelist(self, trunk: int) -> set[int]:
        # The freelist's pages, from its first trunk page.
        found: set[int] = set()
        while 0 < trunk <= self.pages and trunk not in found:
            found.add(trunk)
            offset = (trunk - 1) * self.page_size
            if offset + 8 > self.size:
                break
            following, leaves = _U32BE.unpack_from(self.buf, offset)[0], \
                _U32BE.unpack_from(self.buf, offset + 4)[0]
            leaves = min(leaves, (self.usable - 8) // 4, (self.size - offset - 8) // 4)
            found.update(_U32BE.unpack_from(self.buf, offset + 8 + 4 * k)[0]
                         for k in range(leaves))
            trunk = following
        return found

    def _inner(self, offset: int, head: int, kind: int) -> bool:
        # Whether the interior or index page's header is one.
        if head + 12 > self.size:
            return True     # cut off: the file's end is noted
        _, _, cells, content, _ = _LEAF_HEAD.unpack_from(self.buf, head)
        pointers = head + (8 if kind == 10 else 12)
        return pointers + 2 * cells <= offset + self.usable \
            and (content or 65536) <= self.usable

    def _leaf(self, offset: int, head: int) -> list[_Row] | None:
        # The messages rows of a table leaf page; None if its header is none.
        buf, size, end = self.buf, self.size, offset + self.usable
        if head + 8 > size:
            return []
        _, _, cells, content, _ = _LEAF_HEAD.unpack_from(buf, head)
        pointers = head + 8
        if pointers + 2 * cells > end or not pointers + 2 * cells - offset \
                <= (content or 65536) <= self.usable:
            return None
        rows: list[_Row] = []
        others: list[int] = []
        for k in range(cells):
            at = pointers + 2 * k
            if at + 2 > size:
                break
            cell = offset + _U16BE.unpack_from(buf, at)[0]
            if cell >= size:
                continue    # cut off
            if not pointers + 2 * cells <= cell < end:
                self.damage.note(at, BAD_RECORD)
                continue
            found = self._cell(cell, end)
            if isinstance(found, str):
                if found:
                    self.damage.note(cell, found)
            elif found.row is None:
                others.append(cell)
            else:
                rows.append(found.row)
        if rows:
            for cell in others:   # on a page of messages rows, a row that is none
                self.damage.note(cell, BAD_RECORD)
        return rows

    def _cell(self, cell: int, end: int, strict: bool = False) -> _Cell | str:
        """Return the table leaf cell at `cell` (within the page's `end`), or what is wrong.

        What is wrong: '' for a cell the file's end cuts off (noted as its truncation).
        strict: only a messages row, all of it within the page (for cells found by shape).
        """
        buf, usable = self.buf, self.usable
        found = _varint(buf, cell, end)
        if found is None:
            return BAD_LENGTH
        payload, at = found
        found = _varint(buf, at, end)
        if found is None:
            return BAD_LENGTH
        rowid, at = found
        rowid -= (rowid >> 63) << 64    # a signed 64-bit integer
        most = usable - 35
        if payload <= most:
            local = payload
        else:
            least = (usable - 12) * 32 // 255 - 23
            local = least + (payload - least) % (usable - 4)
            local = local if local <= most else least
        stop = at + local + (4 if local < payload else 0)
        if stop > end or (strict and local < payload):
            return BAD_LENGTH
        if stop > self.size:
            return ''   # cut off by the file's end
        found = _varint(buf, at, at + local)
        if found is None:
            return BAD_LENGTH
        header, pos = found
        if not 0 < header <= min(local, payload):
            return BAD_LENGTH
        serials = []
        while pos < at + header:
            found = _varint(buf, pos, at + header)
            if found is None:
                return BAD_LENGTH
            serial, pos = found
            serials.append(serial)
        sizes = [_serial_size(s) for s in serials]
        if None in sizes or header + sum(s or 0 for s in sizes) != payload:
            return BAD_LENGTH
        pages: list[int] = []
        if local < payload:
            page = _U32BE.unpack_from(buf, at + local)[0]
            for _ in range(-(-(payload - local) // (usable - 4))):
                if not 0 < page <= self.pages:
                    return BAD_LENGTH
                if (page - 1) * self.page_size + 4 > self.size:
                    return ''
                pages.append(page)
                page = _U32BE.unpack_from(buf, (page - 1) * self.page_size)[0]
            self.overflow.update(pages)
        if not (len(serials) == 4 and serials[0] == 0 and serials[1] in _INT_SIZES
                and serials[2] in _INT_SIZES and serials[3] >= 12 and not serials[3] % 2):
            return BAD_RECORD if strict else _Cell(None, stop, pages)
        value = at + header
        after = value + (sizes[1] or 0) + (sizes[2] or 0)
        if after > at + local:
            return BAD_RECORD
        topic = _integer(buf, value, serials[1])
        log_time = _integer(buf, value + (sizes[1] or 0), serials[2])
        if topic not in self.topics or rowid < 1:
            return BAD_RECORD
        row = _Row(log_time, rowid, topic, at, local, pages[0] if pages else 0, after - at,
                   (serials[3] - 12) // 2)
        return _Cell(row, stop, pages)

    def _lost_and_found(self, offset: int, head: int) -> list[_Row]:
        # The messages rows in a page that is no database page, found by their shape: a
        # record header (its size, then NULL for the row id) after two varints.
        end = min(offset + self.usable, self.size)
        rows: list[_Row] = []
        taken = head
        for match in _HEADER.finditer(self.buf, head, end):
            record = match.start()
            if record < taken:
                continue
            for cell in range(max(record - 18, taken), record - 1):
                found = self._cell(cell, end, strict=True)
                if isinstance(found, _Cell) and found.row is not None \
                        and found.row.payload == record:
                    rows.append(found.row)
                    taken = found.end
                    break
        return rows

    def data(self, row: _Row) -> bytes:
        """Return the row's data."""
        buf = self.buf
        want = row.start + row.length
        if want <= row.local:
            return buf[row.payload + row.start:row.payload + want]
        parts = [buf[row.payload:row.payload + row.local]]
        got = row.local
        page = row.overflow
        while got < want and page:
            offset = (page - 1) * self.page_size
            take = min(self.usable - 4, want - got)
            parts.append(buf[offset + 4:offset + 4 + take])
            got += take
            page = _U32BE.unpack_from(buf, offset)[0]
        return b''.join(parts)[row.start:want]

    def rows(self) -> Iterator[_Row]:
        """Yield the rows, in rosbags' order: by log time, then row id."""
        columns = self._columns
        for k in self._order.tolist():
            yield _Row(*(column[k] for column in columns))


def _sqlite_connections(path: Path, owner: object) -> list[Connection]:
    """Return the file's topics as rosbags' SQLite reader makes them (message counts 0).

    Read through SQLite, which reads a file shorter than its header says with
    writable_schema (the tables it reads here are at the file's start).
    """
    db = sqlite3.connect(f'file:{pathname2url(str(path))}?immutable=1', uri=True)
    try:
        db.execute('PRAGMA writable_schema=ON')
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {'messages', 'topics'} <= tables:
            raise ReaderError('it has no messages or topics table')
        columns = {r[1] for r in db.execute('PRAGMA table_info(topics)')}
        if 'schema' in tables:
            row = db.execute('SELECT schema_version FROM schema').fetchone()
            schema = int(row[0]) if row else -1
        else:
            schema = 2 if 'offered_qos_profiles' in columns else 1
        definitions: dict[str, MessageDefinition] = {}
        if schema >= 4:
            for name, encoding, text in db.execute(
                    'SELECT topic_type, encoding, encoded_message_definition '
                    'FROM message_definitions ORDER BY id'):
                definitions.setdefault(name, MessageDefinition(
                    _FORMATS.get(encoding, MessageDefinitionFormat.NONE), text))
        fields = ['id', 'name', 'type', 'serialization_format',
                  'offered_qos_profiles' if schema >= 2 else "''",
                  'type_description_hash' if schema >= 4 else "''"]
        none = MessageDefinition(MessageDefinitionFormat.NONE, '')
        return [Connection(cid, topic, msgtype, definitions.get(msgtype, none), digest, 0,
                           ConnectionExtRosbag2(fmt, parse_qos(qos) if schema >= 2 else []),
                           owner)
                for cid, topic, msgtype, fmt, qos, digest in db.execute(
                    f'SELECT {", ".join(fields)} FROM topics ORDER BY id')]
    finally:
        db.close()


class SalvageSqlite3Reader(Sqlite3Reader):
    """rosbags' SQLite reader that reads, after SQLite's error, what the file's pages hold.

    SQLite stops at the first damaged page with "database disk image is malformed" (or
    refuses the whole file, one shorter than its header says): opening, the topics are
    then read with writable_schema and the messages from the pages (SqlitePages); reading,
    `salvage` turns to the pages (from where SQLite stopped: see bag_reader._counted).
    """

    def __init__(self, path: RPath) -> None:
        super().__init__(path)
        self.damage = Damage()
        self._pages: SqlitePages | None = None

    @property
    def salvaging(self) -> bool:
        """Whether the messages are read from the pages."""
        return self._pages is not None

    def _open(self) -> None:
        try:
            super()._open()
        except apsw.NotADBError:
            raise   # its header is no SQLite header: nothing in it to read
        except apsw.Error as exc:
            self._salvage_open(exc)

    def _salvage_open(self, exc: apsw.Error) -> None:
        path = Path(str(self.path))
        try:
            self.connections = _sqlite_connections(path, self)
        except sqlite3.Error as err:
            raise ReaderError(f'{exc}; its topics cannot be read: {err}') from None
        self.salvage(exc)
        assert self._pages is not None
        times = self._pages.times
        counts = Counter(self._pages.topics_read.tolist())
        self.connections = [c._replace(msgcount=counts.get(c.id, 0)) for c in self.connections]
        if len(times):
            start, end = int(times.min()), int(times.max()) + 1
            self.metadata = ReaderMetadata(end - start, start, end, len(times), None, None,
                                           None, None)
        else:
            self.metadata = ReaderMetadata(0, MAXSIZE, 0, 0, None, None, None, None)

    def salvage(self, exc: Exception) -> None:
        """Read the messages from the file's pages from now on (SQLite failed with `exc`)."""
        if self._pages is not None:
            return
        self._pages = SqlitePages(Path(str(self.path)), [c.id for c in self.connections],
                                  self.damage)
        if not self.damage.found:
            self.damage.note(self._page_sqlite_names(), f'a page SQLite cannot read ({exc})')

    def _page_sqlite_names(self) -> int:
        # The offset of the first page SQLite's integrity check names; 0 if none.
        db = sqlite3.connect(f'file:{pathname2url(str(self.path))}?immutable=1', uri=True)
        try:
            db.execute('PRAGMA writable_schema=ON')
            text = ' '.join(r[0] for r in db.execute('PRAGMA integrity_check(10)'))
        except sqlite3.Error:
            return 0
        finally:
            db.close()
        pages = [int(p) for p in re.findall(r'[Pp]age (\d+)', text)]
        assert self._pages is not None
        return (min(pages) - 1) * self._pages.page_size if pages else 0

    def close(self) -> None:
        """Close the file (and its pages)."""
        pages, self._pages = self._pages, None
        if pages is not None:
            pages.close()
        super().close()

    def messages(self, connections: Collection[Connection], start: int | None = None,
                 stop: int | None = None) -> Generator[tuple[Connection, int, bytes], None, None]:
        """Yield the messages as rosbags' reader does: through SQLite, or from the pages."""
        if self._pages is None:
            return super().messages(connections, start, stop)
        return self._salvaged(self._pages, {c.id for c in connections}, start, stop)

    def _salvaged(self, pages: SqlitePages, ids: Collection[int], start: int | None,
                  stop: int | None) -> Generator[tuple[Connection, int, bytes], None, None]:
        conns = {c.id: c for c in self.connections}
        lo, hi = 0 if start is None else start, MAXSIZE if stop is None else stop
        for row in pages.rows():
            if row.topic in ids and lo <= row.time < hi:
                yield conns[row.topic], row.time, pages.data(row)


# --- the reader --------------------------------------------------------------------------------

class SalvageDirectoryReader(DirectoryReader):
    """rosbags' rosbag2 directory reader on the salvaging storage readers."""

    STORAGE_PLUGINS: Mapping[str, type[ReaderProtocol]] = {
        'mcap': SalvageMcapReader,
        'sqlite3': SalvageSqlite3Reader,
    }


class SalvageReader(Reader):
    """rosbags' Reader on the salvaging readers: a damaged file gives what it still holds.

    Each storage file has its `damage` (Damage), complete after a whole pass over it.
    """

    STORAGE_PLUGINS: Mapping[str, type[ReaderProtocol]] = {
        'dir': SalvageDirectoryReader,
        '.mcap': SalvageMcapReader,
        '.db3': SalvageSqlite3Reader,
    }
