"""convert_bag's output storage: rosbag2 MCAP and SQLite written without per-message overhead.

rosbags' `Writer` does the bag's own work as before (connections, message definitions, QoS
profiles, metadata.yaml, version 8); `BagWriter` only puts these storage classes in the place
of rosbags' and adds `record(channel_id, log_time, data)`, one call per message that does no
more than append the message to the storage:

- `McapStorage` writes the MCAP as rosbags' own writer lays it out (schemas and channels,
  then chunks of about 1 MiB of message records, uncompressed, each followed by its message
  indexes; a rosbag2 metadata record; the summary with schemas, channels, chunk indexes,
  the metadata index, statistics and summary offsets; the footer), but builds each message
  record with one `struct.pack` into the open chunk and keeps the indexes in arrays, instead
  of a BytesIO and a dozen calls per message.
- `Sqlite3Storage` is rosbags' SQLite writer (same schema, one transaction, committed at the
  end) whose messages are inserted by `executemany` in batches, with the journal in memory
  and no sync, as rosbag2's own SQLite plugin writes by default.

Per channel message counts and the first and last log time are gathered by the storages (in
bulk, per chunk or batch) and handed to rosbags' `Writer` when it closes, which writes them
into metadata.yaml as it always does.
"""

from __future__ import annotations

from array import array
from collections import Counter
from operator import itemgetter
from pathlib import Path
import struct
import sys
from typing import BinaryIO, cast, Final, Mapping, Protocol, Sequence

from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinition, \
    MessageDefinitionFormat, Qos
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.metadata import dump_qos_v8
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

__all__ = ['BagWriter', 'FastStorage', 'McapStorage', 'Sqlite3Storage', 'CHUNK_SIZE']

MAGIC: Final = b'\x89MCAP0\r\n'
CHUNK_SIZE: Final = 1 << 20     # bytes of records after which a chunk is closed, as rosbags
SQLITE_BATCH: Final = 4096      # rows per executemany
LIBRARY: Final = 'frame_converter convert_bag'

# MCAP opcodes.
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, \
    0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX = 0x07, \
    0x08, 0x0B, 0x0C, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F

# A message record's opcode, length, channel id, sequence, log time and publish time.
_MESSAGE: Final = struct.Struct('<BQHIQQ')
_MESSAGE_FIXED: Final = 2 + 4 + 8 + 8
# A chunk record up to its records: opcode, length, start and end time, uncompressed size,
# uncompressed CRC (0: none, as rosbags), compression (the empty string), records' length.
_CHUNK: Final = struct.Struct('<BQQQQIIQ')
_CHUNK_FIXED: Final = 8 + 8 + 8 + 4 + 4 + 8
_RECORD: Final = struct.Struct('<BQ')
_U16: Final = struct.Struct('<H')
_U32: Final = struct.Struct('<I')
_U64: Final = struct.Struct('<Q')
_ID_COUNT: Final = struct.Struct('<HQ')
_BIG_ENDIAN: Final = sys.byteorder == 'big'
assert array('Q').itemsize == 8


class FastStorage(Protocol):
    """What BagWriter needs of a storage beyond rosbags' storage protocol."""

    path: Path
    counts: dict[int, int]          # messages per channel id, up to the last flush
    start_time: int | None          # first and last log time written, None before any
    end_time: int | None

    def record(self, channel: int, log_time: int, data: bytes) -> None:
        """Append one message of channel `channel` (a connection id) at `log_time` (ns)."""

    def flush(self) -> None:
        """Write what is pending, so that counts and times are complete."""


def _string(text: str) -> bytes:
    data = text.encode()
    return _U32.pack(len(data)) + data


def _encoding(connection: Connection) -> str:
    # A definition's encoding as rosbag2 names it; none for a type without one (rosbag2's
    # MessageDefinition::empty_message_definition_for: an empty text, an empty encoding).
    return {MessageDefinitionFormat.MSG: 'ros2msg', MessageDefinitionFormat.IDL: 'ros2idl',
            MessageDefinitionFormat.NONE: ''}[connection.msgdef.format]


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD.pack(opcode, len(body)) + body


def _u64s(values: array[int]) -> bytes:
    if _BIG_ENDIAN:
        values = array('Q', values)
        values.byteswap()
    return values.tobytes()


class McapStorage:
    """A rosbag2 MCAP storage file: chunked, indexed, with a summary (see the module doc)."""

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        if compression != CompressionMode.NONE:
            raise WriterError('convert_bag writes uncompressed MCAP only')
        self.path = path / f'{path.name}.mcap'
        self.counts: dict[int, int] = {}
        self.start_time: int | None = None
        self.end_time: int | None = None
        self._file: BinaryIO = self.path.open('xb')
        self._file.write(MAGIC + _record(OP_HEADER, _string('ros2') + _string(LIBRARY)))
        self._schemas: dict[str, int] = {}      # message type -> schema id
        self._schema_records: list[bytes] = []
        self._channel_records: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._chunk = bytearray()
        # Per channel, the open chunk's (log time, offset in the chunk) pairs, flat.
        self._index: dict[int, array[int]] = {}

    # --- rosbags' storage protocol ---------------------------------------------------------

    def add_msgtype(self, connection: Connection) -> None:
        """Add the schema of the connection's message type (once per type)."""
        schema_id = len(self._schemas) + 1
        self._schemas[connection.msgtype] = schema_id
        record = _record(OP_SCHEMA, _U16.pack(schema_id) + _string(connection.msgtype)
                         + _string(_encoding(connection)) + _string(connection.msgdef.data))
        self._schema_records.append(record)
        self._file.write(record)

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Add a channel: the connection's topic, its schema and its QoS profiles."""
        if connection.id in self.counts or not 0 < connection.id < 1 << 16:
            raise WriterError(f'cannot add channel {connection.id} to {self.path}')
        ext = cast(ConnectionExtRosbag2, connection.ext)
        metadata = _string('offered_qos_profiles') + _string(offered_qos_profiles)
        record = _record(OP_CHANNEL, _U16.pack(connection.id)
                         + _U16.pack(self._schemas[connection.msgtype])
                         + _string(connection.topic) + _string(ext.serialization_format)
                         + _U32.pack(len(metadata)) + metadata)
        self._channel_records.append(record)
        self._file.write(record)
        self.counts[connection.id] = 0
        self._index[connection.id] = array('Q')

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Append one message (rosbags' protocol; `record` is the same, by id)."""
        self.record(connection.id, timestamp, bytes(data))

    def close(self, version: int, metadata: str) -> None:
        """Close the last chunk; write the rosbag2 metadata, the summary and the footer."""
        self.flush()
        out = self._file
        metadata_start = out.tell()
        entries = _string('serialized_metadata') + _string(metadata)
        out.write(_record(OP_METADATA, _string('rosbag2') + _U32.pack(len(entries)) + entries))
        metadata_end = out.tell()
        out.write(_record(OP_DATA_END, _U32.pack(0)))

        groups: list[tuple[int, int, int]] = []    # opcode, start, length
        summary_start = out.tell()
        for opcode, records in ((OP_SCHEMA, self._schema_records),
                                (OP_CHANNEL, self._channel_records),
                                (OP_CHUNK_INDEX, self._chunk_indexes)):
            if records:
                start = out.tell()
                out.write(b''.join(records))
                groups.append((opcode, start, out.tell() - start))
        start = out.tell()
        out.write(_record(OP_METADATA_INDEX, _U64.pack(metadata_start)
                          + _U64.pack(metadata_end - metadata_start) + _string('rosbag2')))
        groups.append((OP_METADATA_INDEX, start, out.tell() - start))
        start = out.tell()
        counts = b''.join(_ID_COUNT.pack(c, n) for c, n in sorted(self.counts.items()))
        out.write(_record(OP_STATISTICS, struct.pack(
            '<QHIIIIQQI', sum(self.counts.values()), len(self._schema_records),
            len(self._channel_records), 0, 1, len(self._chunk_indexes),
            self.start_time or 0, self.end_time or 0, len(counts)) + counts))
        groups.append((OP_STATISTICS, start, out.tell() - start))
        summary_offset_start = out.tell()
        out.write(b''.join(_record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', *group))
                           for group in groups))
        out.write(_record(OP_FOOTER, struct.pack('<QQI', summary_start,
                                                 summary_offset_start, 0)) + MAGIC)
        out.close()

    def abort(self) -> None:
        """Close the file as it is (the caller removes it)."""
        self._file.close()

    # --- the fast path ---------------------------------------------------------------------

    def record(self, channel: int, log_time: int, data: bytes) -> None:
        """Append one message record to the open chunk; close the chunk when it is full."""
        chunk = self._chunk
        index = self._index[channel]
        index.append(log_time)
        index.append(len(chunk))
        chunk += _MESSAGE.pack(OP_MESSAGE, _MESSAGE_FIXED + len(data), channel, 0, log_time,
                               log_time)
        chunk += data
        if len(chunk) >= CHUNK_SIZE:
            self.flush()

    def flush(self) -> None:
        """Write the open chunk, if it holds a message, then its message indexes."""
        chunk = self._chunk
        if not chunk:
            return
        indexes = {c: index for c, index in self._index.items() if index}
        times = [index[0::2] for index in indexes.values()]
        start, end = min(min(t) for t in times), max(max(t) for t in times)
        out = self._file
        chunk_start = out.tell()
        out.write(_CHUNK.pack(OP_CHUNK, _CHUNK_FIXED + len(chunk), start, end, len(chunk), 0,
                              0, len(chunk)))
        out.write(chunk)
        chunk_end = out.tell()
        offsets = []
        for channel, index in sorted(indexes.items()):
            offsets.append(_ID_COUNT.pack(channel, out.tell()))
            out.write(_RECORD.pack(OP_MESSAGE_INDEX, 6 + 8 * len(index)) + _U16.pack(channel)
                      + _U32.pack(8 * len(index)) + _u64s(index))
            self.counts[channel] += len(index) // 2
            self._index[channel] = array('Q')
        offset_map = b''.join(offsets)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            '<QQQQI', start, end, chunk_start, chunk_end - chunk_start, len(offset_map))
            + offset_map + struct.pack('<QIQQ', out.tell() - chunk_end, 0, len(chunk),
                                       len(chunk))))
        self.start_time = start if self.start_time is None else min(self.start_time, start)
        self.end_time = end if self.end_time is None else max(self.end_time, end)
        self._chunk = bytearray()


class Sqlite3Storage(Sqlite3Writer):
    """rosbags' rosbag2 SQLite storage, its messages inserted by executemany in batches."""

    INSERT: Final = 'INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)'
    # rosbags' (and rosbag2's) index on the log times, built once at close rather than kept
    # up to date row by row: 1.9 against 2.6 us a row on the CI VM.
    INDEX: Final = 'CREATE INDEX timestamp_idx ON messages (timestamp ASC)'

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        super().__init__(path, compression)
        # rosbag2's own SQLite plugin writes so by default: the journal in memory, no sync
        # per commit. (The bag is written under a temporary name and discarded on failure.)
        self.conn.execute('PRAGMA journal_mode=MEMORY')
        self.conn.execute('PRAGMA synchronous=OFF')
        self.conn.execute('DROP INDEX timestamp_idx')
        self.counts: dict[int, int] = {}
        self.start_time: int | None = None
        self.end_time: int | None = None
        self._rows: list[tuple[int, int, bytes]] = []

    def add_msgtype(self, connection: Connection) -> None:
        """Add the type's definition row; none for a type without a definition.

        rosbag2 writes such a type a row with an empty encoding, which rosbags (0.11) cannot
        read back; a type without a row is what both read as one without a definition.
        """
        if connection.msgdef.format != MessageDefinitionFormat.NONE:
            super().add_msgtype(connection)

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Add the topic (rosbags' row)."""
        super().add_connection(connection, offered_qos_profiles)
        self.counts[connection.id] = 0

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Append one message (rosbags' protocol; `record` is the same, by id)."""
        self.record(connection.id, timestamp, bytes(data))

    def record(self, channel: int, log_time: int, data: bytes) -> None:
        """Queue one message row; insert the batch when it is full."""
        rows = self._rows
        rows.append((channel, log_time, data))
        if len(rows) >= SQLITE_BATCH:
            self.flush()

    def flush(self) -> None:
        """Insert the queued rows (in the bag's one transaction)."""
        rows = self._rows
        if not rows:
            return
        unknown = Counter(map(itemgetter(0), rows))
        for channel, n in unknown.items():
            if channel not in self.counts:
                raise WriterError(f'message for unknown topic id {channel}')
            self.counts[channel] += n
        times = list(map(itemgetter(1), rows))
        start, end = min(times), max(times)
        self.cursor.executemany(self.INSERT, rows)
        self.start_time = start if self.start_time is None else min(self.start_time, start)
        self.end_time = end if self.end_time is None else max(self.end_time, end)
        self._rows = []

    def close(self, version: int, metadata: str) -> None:
        """Insert what is queued, index, then close as rosbags does (metadata row, commit)."""
        self.flush()
        self.cursor.execute(self.INDEX)
        super().close(version, metadata)


class BagWriter(Writer):
    """rosbags' rosbag2 Writer on convert_bag's storages, with `record` for the hot path.

    Use it as rosbags' Writer (open, add_connection, close or abort); between, write each
    message with `record(connection.id, log_time, data)` (or `write`, the same). At close
    the storage's counts and times go into metadata.yaml.
    """

    STORAGE_PLUGINS: Mapping[StoragePlugin, type[McapStorage | Sqlite3Storage]] = {
        StoragePlugin.SQLITE3: Sqlite3Storage,
        StoragePlugin.MCAP: McapStorage,
    }

    def set_compression(self, mode: CompressionMode, fmt: CompressionFormat) -> None:
        """Refuse compression: these storages write uncompressed messages only."""
        if mode != CompressionMode.NONE:
            raise WriterError('convert_bag writes uncompressed bags only')

    def add_undefined_connection(self, topic: str, msgtype: str, *,
                                 serialization_format: str = 'cdr',
                                 offered_qos_profiles: Sequence[Qos] = ()) -> Connection:
        """Add a topic whose type has no definition here, as rosbag2 writes one.

        The type has an empty definition of no format and an empty type hash (rosbag2's
        empty_message_definition_for); its messages are copied as they are. rosbags' own
        add_connection insists on a definition and a hash, so its steps are taken here.
        """
        if self.storage is None:
            raise WriterError('Bag was not opened.')
        connection = Connection(
            id=len(self.connections) + 1, topic=topic, msgtype=msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.NONE, ''), digest='', msgcount=0,
            ext=ConnectionExtRosbag2(serialization_format=serialization_format,
                                     offered_qos_profiles=list(offered_qos_profiles)),
            owner=self)
        if any(c.topic == topic and c.msgtype == msgtype and c.ext == connection.ext
               for c in self.connections):
            raise WriterError(f'Connection can only be added once: {connection!r}.')
        if msgtype not in self.added_types:
            self.storage.add_msgtype(connection)
            self.added_types.add(msgtype)
        # Version 8's QoS string: convert_bag writes version 8 (bag_conversion.BAG_VERSION) only.
        self.storage.add_connection(connection, dump_qos_v8(list(offered_qos_profiles)))
        self.connections.append(connection)
        self.counts[connection.id] = 0
        return connection

    @property
    def fast(self) -> FastStorage:
        """Return the open storage (raise WriterError if the bag is not open)."""
        if self.storage is None:
            raise WriterError('Bag was not opened.')
        return cast(FastStorage, self.storage)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Write one message (as rosbags' Writer.write, without its compression modes)."""
        if connection not in self.connections:
            raise WriterError(f'Tried to write to unknown connection {connection!r}.')
        self.fast.record(connection.id, timestamp, bytes(data))

    def close(self) -> None:
        """Flush the storage, take its counts and times, and close as rosbags does."""
        storage = self.fast
        storage.flush()
        self.counts.update(storage.counts)
        if storage.start_time is not None and storage.end_time is not None:
            self.min_timestamp = storage.start_time
            self.max_timestamp = storage.end_time
        super().close()
