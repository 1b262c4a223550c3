"""convert_bag's inputs: any recording a robot has, read as one rosbag2 stream of CDR messages.

`open_input(path)` opens

- a rosbag2 of any metadata version rosbags reads (Foxy to Jazzy and later), SQLite or
  MCAP, in one file or split into several (`ros2 bag record --max-bag-size`), compressed
  per file or per message (zstd) or in MCAP chunks (zstd, lz4): rosbags' Reader reads it as
  one bag in log-time order, and bag_reader hands its messages on in batches;
- a ROS 1 `.bag`: rosbags' AnyReader with the bag's own definitions, each message turned
  into CDR by rosbags' converter exactly as `rosbags-convert` turns the bag into a rosbag2
  (the types renamed the ROS 2 way, `std_msgs/Header` without `seq`, every string, frame
  ids among them, as recorded).

Either way the input says which connections it has (rosbag2 connections: ROS 2 type
names), adds their copies to the output bag, and yields (connection id, log time, CDR
data) batches. A topic of a bag without definitions (Humble and Iron never store them in
SQLite) takes the definition of Jazzy's type store; one whose type is not there is copied
byte for byte without a definition, as rosbag2 writes a type it has no definition of, with
a warning line.

A rosbag2's storage files are read by bag_reader's salvaging readers: a damaged file (a
truncated or corrupt MCAP or SQLite file) gives every message it still holds, and
`damaged()` says afterwards, a line per file, what is damaged, where, and how many messages
are lost against its summary's or metadata.yaml's count.
"""

from __future__ import annotations

from pathlib import Path, PurePath
from typing import Any, Final, Iterator, Sequence

from rosbags.convert.converter import create_connections_converters
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection, ConnectionExtRosbag2
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys import get_typestore, Stores

from .bag_reader import BagMessages, Batch, batched, Damage, SalvageReader
from .bag_storage import BagWriter

__all__ = ['InputError', 'Rosbag2Input', 'Ros1Input', 'damage_line', 'open_input', 'JAZZY']

JAZZY: Final = get_typestore(Stores.ROS2_JAZZY)


class InputError(Exception):
    """The input cannot be opened: one line naming it and why."""


def one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 300 else text[:297] + '...'


class Rosbag2Input:
    """A rosbag2 (any version rosbags reads; split, compressed), through rosbags' Reader."""

    def __init__(self, path: Path) -> None:
        if path.is_dir() and not (path / 'metadata.yaml').exists():
            raise InputError(f'input {path} is no rosbag2 (a directory without metadata.yaml)')
        self.path = path
        try:
            # A damaged storage file gives what it still holds; damaged() says what is lost.
            self.reader = SalvageReader(path)
            self.reader.open()
        except Exception as exc:  # noqa: B902 (rosbags, yaml, sqlite, zstd and OS errors)
            raise InputError(f'input {path} is not a readable rosbag2: {one_line(exc)}') \
                from None
        self.connections: Sequence[Connection] = self.reader.connections
        self.message_count: int = self.reader.message_count
        storages = getattr(self.reader.storage, 'storages', [self.reader.storage])
        # The output's storage unless --storage says otherwise: the input's.
        self.storage = 'mcap' if storages and isinstance(storages[0], McapReader) \
            else 'sqlite3'
        # Its storage files, read one after the other (a split bag has several).
        self.parts: int = max(len(storages), 1)

    def copy_connections(self, writer: BagWriter) -> tuple[dict[int, Connection], list[str]]:
        """Add the copy of each connection to `writer`; return them by input id, and warnings.

        Connections of one topic, type and QoS (a split bag's files) share one copy.
        """
        copies: dict[int, Connection] = {}
        warnings = []
        for conn in self.connections:
            same = [c for c in writer.connections if c.topic == conn.topic
                    and c.msgtype == conn.msgtype and c.ext == conn.ext]
            if same:
                copies[conn.id] = same[0]
                continue
            ext = conn.ext
            assert isinstance(ext, ConnectionExtRosbag2)
            if conn.msgdef.data and conn.digest:
                copies[conn.id] = writer.add_connection(
                    conn.topic, conn.msgtype, msgdef=conn.msgdef.data, rihs01=conn.digest,
                    serialization_format=ext.serialization_format,
                    offered_qos_profiles=ext.offered_qos_profiles)
            elif conn.msgtype in JAZZY.fielddefs:
                # An older bag without definitions: Jazzy's definition of the type.
                copies[conn.id] = writer.add_connection(
                    conn.topic, conn.msgtype, typestore=JAZZY,
                    serialization_format=ext.serialization_format,
                    offered_qos_profiles=ext.offered_qos_profiles)
            else:
                copies[conn.id] = writer.add_undefined_connection(
                    conn.topic, conn.msgtype, serialization_format=ext.serialization_format,
                    offered_qos_profiles=ext.offered_qos_profiles)
                warnings.append(f'topic {conn.topic}: no definition of {conn.msgtype} in the '
                                'bag or in Jazzy; copied byte for byte without one')
        return copies, warnings

    def batches(self, parts: Sequence[int] | None = None) -> Iterator[Batch]:
        """Yield the messages, as rosbags' Reader yields them, in batches (bag_reader).

        parts: only those storage files (0 to parts - 1), each as within the whole bag.
        """
        return iter(BagMessages(self.reader, parts))

    def last_first(self, part: int) -> Iterator[Batch] | None:
        """Yield file `part`'s chunks, the last first (bag_reader); None if it cannot."""
        return BagMessages(self.reader).last_first(part)

    def damaged(self, parts: Sequence[int] | None = None) -> list[str]:
        """Return a line for each damaged storage file (of these parts), after reading it.

        Which file, that it is truncated or corrupt, where (the first damaged byte found),
        in words, and how many messages its last whole pass did not read against the count
        its summary (MCAP) or metadata.yaml gives.
        """
        storages = getattr(self.reader.storage, 'storages', [self.reader.storage])
        lines = []
        for k, storage in enumerate(storages):
            damage = getattr(storage, 'damage', None)
            if (parts is None or k in parts) and isinstance(damage, Damage) and damage.found:
                lines.append(damage_line(Path(str(storage.path)), damage,
                                         *self._expected(storage)))
        return lines

    def _expected(self, storage: Any) -> tuple[int | None, str]:
        # The messages the file holds: as its summary says, or else metadata.yaml.
        count = getattr(storage, 'summary_count', None)
        if count is not None:
            return count, "the bag's summary"
        bag = self.reader.storage
        if isinstance(bag, DirectoryReader):
            name = Path(str(storage.path)).name
            for info in bag.files:
                if PurePath(info['path']).name == name:
                    return info['message_count'], 'metadata.yaml'
            if len(bag.storages) == 1:
                return bag.metadata.message_count, 'metadata.yaml'
        return None, ''

    def close(self) -> None:
        """Close the reader."""
        self.reader.close()


def damage_line(path: Path, damage: Damage, expected: int | None, source: str) -> str:
    """Say a storage file's damage in one line (see Rosbag2Input.damaged)."""
    said = []
    if damage.truncated is not None:
        said.append(f'truncated at byte {damage.truncated[0]} ({damage.truncated[1]})')
    if damage.places:
        first = min(damage.places)
        more = len(damage.places) - 1
        said.append(f'corrupt at byte {first} ({damage.places[first]}' + (
            f'; {more} more damaged place{"s" if more > 1 else ""}' if more else '') + ')')
    if expected is None:
        lost = f'{damage.read:,} messages read; how many are lost is unknown (no summary, ' \
            'no metadata.yaml)'
    else:
        lost = f'{max(expected - damage.read, 0):,} of {expected:,} messages ({source}) not read'
    return f'input {path} is {" and ".join(said)}: {lost}'


class Ros1Input:
    """A ROS 1 bag, its messages in CDR as rosbags-convert writes them into a rosbag2."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.storage = 'mcap'
        self.parts = 1
        try:
            self.reader = AnyReader([path])
            self.reader.open()
        except Exception as exc:  # noqa: B902 (rosbags' reader and type parser, OS errors)
            raise InputError(f'input {path} is not a readable ROS 1 bag: {one_line(exc)}') \
                from None
        self.connections: Sequence[Connection] = self.reader.connections
        self.message_count: int = self.reader.message_count
        self._convert: dict[int, Any] = {}

    def copy_connections(self, writer: BagWriter) -> tuple[dict[int, Connection], list[str]]:
        """Add each connection's rosbag2 copy to `writer` (rosbags-convert's); by input id."""
        try:
            connmap, convmap = create_connections_converters(
                self.connections, None, self.reader, writer)
        except Exception as exc:  # noqa: B902 (a definition rosbags cannot turn into ROS 2)
            raise InputError(f'input {self.path}: cannot convert its definitions: '
                             f'{one_line(exc)}') from None
        self._convert = {c.id: convmap[c.msgtype] for c in self.connections}
        # Topics and types as the copies name them (tf/tfMessage is tf2_msgs/TFMessage).
        renamed = {c.id: connmap[(c.id, c.owner)].msgtype for c in self.connections}
        self.connections = [c._replace(msgtype=renamed[c.id]) for c in self.connections]
        return {c.id: connmap[(c.id, c.owner)] for c in self.connections}, []

    def batches(self, parts: Sequence[int] | None = None) -> Iterator[Batch]:
        """Yield the messages in log-time order, each turned into CDR, in batches.

        parts: [0] or None, the bag's one file.
        """
        convert = self._convert
        return batched((c, t, bytes(convert[c.id](d))) for c, t, d in self.reader.messages())

    def last_first(self, part: int) -> Iterator[Batch] | None:
        """None: a ROS 1 bag is read forwards only."""
        return None

    def damaged(self, parts: Sequence[int] | None = None) -> list[str]:
        """Nothing: a ROS 1 bag that cannot be read is refused (rosbags' error)."""
        return []

    def close(self) -> None:
        """Close the reader."""
        self.reader.close()


def open_input(path: Path) -> Rosbag2Input | Ros1Input:
    """Open a bag: a ROS 1 `.bag` file, or a rosbag2 (directory, .mcap or .db3 file).

    Raises InputError with the reason in one line.
    """
    if not path.exists():
        raise InputError(f'input {path} does not exist')
    if path.is_file() and path.suffix == '.bag':
        return Ros1Input(path)
    return Rosbag2Input(path)
