"""A recorded bag converted offline, exactly as the node would convert it: the bag tool's API.

The node is created on a private Context with discovery off and never spun: its parameters
(defaults, parameter file, -p, validation), namespace, remaps, topic names and output QoS
are the node's own, and so is its `pipeline.Pipeline`, which is fed the bag's Odometry and
Imu in log-time order as CDR bytes. The input is any rosbag2 rosbags reads (split,
compressed, with or without definitions) or a ROS 1 bag (bag_input); every topic of it is
copied untouched (a ROS 1 bag's in CDR, as rosbags-convert writes it); each output of a
converted message is written at the log time of its input. The messages are read in
batches (bag_reader: an indexed MCAP's chunks directly, anything else through rosbags), and
written by bag_storage's writers, to one output file (MCAP unless --storage says otherwise
for a ROS 1 input; a split input's files become one).

A later file of a split bag can be converted on its own (`convert_source(part=k)`): the
pipeline is first given the state the earlier files leave (`_rebuild`), and the output is
that file's part of the converted bag. The command line (`bag`) runs one conversion here,
the fleet (`fleet`) many inputs and files so, on Dask; both on this module, which imports
neither.
"""
from __future__ import annotations

import argparse
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import sqlite3
import sys
import time
from typing import Any, Callable, Final, Iterator, Literal, Sequence

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import Qos, QosDurability, \
    QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, WriterError
from tqdm import tqdm

from .bag_input import InputError, JAZZY, one_line as _one_line, open_input, Ros1Input, \
    Rosbag2Input
from .bag_reader import Batch
from .bag_storage import BagWriter
from .conversions import tf_cdr
from .converter import INTERNAL_ERROR, REASONS
from .node import FrameConverterNode
from .pipeline import Fed

__all__ = ['BAG_VERSION', 'BagError', 'check_output', 'check_parameters', 'convert_source',
           'DAMAGED', 'Interrupted', 'open_source', 'Options', 'replace_output', 'STORAGES',
           'Summary']

ODOMETRY = 'nav_msgs/msg/Odometry'
IMU = 'sensor_msgs/msg/Imu'
NAVSATFIX = 'sensor_msgs/msg/NavSatFix'
# The outputs' type where it is not the input's: a NavSatFix gives position-only Odometry.
OUTPUT_TYPES = {'gnss': ODOMETRY}
TF = 'tf2_msgs/msg/TFMessage'
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
# Jazzy's rosbag2 writes metadata version 8 (version 9 changed the QoS format after Jazzy).
BAG_VERSION: Final[Literal[8]] = 8
# The exit status of a conversion whose input is damaged (docs/bad-input.md): converted
# what it still holds, and said per file what is lost.
DAMAGED: Final = 3


Input = Rosbag2Input | Ros1Input


class BagError(Exception):
    """A problem with the command line, the input or the output, said in one line."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived: stop, clean up, exit with 128 + the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@dataclass
class Summary:
    """What a conversion read and wrote, per topic, and what the node dropped and skipped."""

    input: Path
    output: Path
    storage: str
    read: Counter[str] = field(default_factory=Counter)
    converted: Counter[str] = field(default_factory=Counter)
    written: Counter[str] = field(default_factory=Counter)
    types: dict[str, str] = field(default_factory=dict)
    inputs: tuple[str, ...] = ()
    dropped: Counter[str] = field(default_factory=Counter)
    skipped: Counter[str] = field(default_factory=Counter)
    noted: Counter[str] = field(default_factory=Counter)
    warnings: list[str] = field(default_factory=list)
    damaged: list[str] = field(default_factory=list)    # a line per damaged input file
    seconds: float = 0.0

    @property
    def messages(self) -> int:
        """Messages read, all topics."""
        return sum(self.read.values())

    def add(self, other: Summary) -> None:
        """Add the counts, topics, warnings and time of another file's summary of one bag."""
        for mine, theirs in ((self.read, other.read), (self.converted, other.converted),
                             (self.written, other.written), (self.dropped, other.dropped),
                             (self.skipped, other.skipped), (self.noted, other.noted)):
            mine.update(theirs)
        for topic, msgtype in other.types.items():
            self.types.setdefault(topic, msgtype)
        self.inputs = self.inputs or other.inputs
        self.warnings += [w for w in other.warnings if w not in self.warnings]
        self.damaged += other.damaged
        self.seconds += other.seconds

    def text(self) -> str:
        """Return the summary as printed at the end of a run."""
        total = sum(self.read.values())
        rate = total / self.seconds if self.seconds > 0 else 0.0
        lines = [f'convert_bag: {self.input} -> {self.output} ({self.storage})',
                 f'  {total} messages read in {self.seconds:.1f} s ({rate:.0f} messages/s)']
        width = max([len(t) for t in self.types] + [5])
        type_width = max([len(t) for t in self.types.values()] + [22])
        lines.append(f'  {"topic":<{width}}  {"type":<{type_width}} {"read":>9} '
                     f'{"converted":>9} {"written":>9}')
        for topic, msgtype in self.types.items():
            read = str(self.read[topic]) if topic in self.read else '-'
            converted = str(self.converted[topic]) if topic in self.inputs else '-'
            lines.append(f'  {topic:<{width}}  {msgtype:<{type_width}} {read:>9} '
                         f'{converted:>9} {self.written[topic]:>9}')
        reasons = [*REASONS, INTERNAL_ERROR]
        lines.append('  dropped: ' + (', '.join(
            f'{r} {self.dropped[r]}' for r in reasons if self.dropped[r]) or 'none'))
        lines.append('  Imu without Odometry within max_odom_age: ' + (', '.join(
            f'{o}/imu {n}' for o, n in sorted(self.skipped.items())) or 'none'))
        lines.append('  noted: ' + (', '.join(
            f"{k.replace('_', ' ')} {n}" for k, n in sorted(self.noted.items())) or 'none'))
        lines += [f'  {line}' for line in self.damaged]
        return '\n'.join(lines)


# --- command line -------------------------------------------------------------------------

@dataclass(frozen=True)
class Options:
    """How every input is converted: the node's parameters, remaps and namespace, the storage.

    Picklable: fleet.py hands it to Dask's workers with each task.
    """

    params_file: Path | None = None
    remap: tuple[str, ...] = ()
    param: tuple[str, ...] = ()
    namespace: str = ''
    storage: str | None = None
    overwrite: bool = False

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> Options:
        """Return the options of a parsed command line."""
        return cls(args.params_file, tuple(args.remap), tuple(args.param), args.namespace,
                   args.storage, args.overwrite)

    def ros_args(self) -> list[str]:
        """Return the node's --ros-args; BagError if the parameter file does not exist."""
        ros = ['--ros-args']
        if self.params_file is not None:
            if not self.params_file.is_file():
                raise BagError(f'parameter file {self.params_file} does not exist')
            ros += ['--params-file', str(self.params_file)]
        for remap in self.remap:
            ros += ['-r', remap]
        for param in self.param:
            ros += ['-p', param]
        return ros


# --- input and output ----------------------------------------------------------------------

def check_output(output: Path, source: Path, overwrite: bool) -> None:
    """Raise BagError if `output` may not be written (or replaced, with overwrite)."""
    if output.resolve() == source.resolve():
        raise BagError(f'output {output} is the input')
    if not output.parent.is_dir():
        raise BagError(f'output directory {output.parent} does not exist')
    if output.exists() or output.is_symlink():
        if not overwrite:
            raise BagError(f'output {output} exists (use --overwrite to replace it)')
        if not output.is_dir() or (any(output.iterdir())
                                   and not (output / 'metadata.yaml').exists()):
            raise BagError(f'output {output} exists and is no rosbag2; not replacing it')


def _qos(profile: Any) -> Qos:
    # rmw's enum values, which rclpy and rosbags both use.
    def duration(d: Any) -> QosTime:
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return QosTime(sec, nsec)
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def open_source(path: Path) -> Input:
    """Open the input (bag_input.open_input); BagError with its one-line reason."""
    try:
        return open_input(path)
    except InputError as exc:
        raise BagError(str(exc)) from None


def _batches(source: Input, parts: Sequence[int] | None = None) -> Iterator[Batch]:
    # The input's messages (of these files) in batches. Errors of the reader itself (a
    # truncated or corrupt file, a chunk that does not decompress, found mid-way), not of
    # the conversion, become the input's error.
    try:
        yield from source.batches(parts)
    except Exception as exc:  # noqa: B902
        raise BagError(f'input {source.path} is damaged: {_one_line(exc)}') from None


# --- the conversion ------------------------------------------------------------------------

# What the node's rcl context must not take from the environment: any discovery of peers
# (ROS_LOCALHOST_ONLY, deprecated, overrides the range in rcl_init), and Fast DDS's own
# discovery server. rclpy's InitOptions has no discovery options, so the environment is set
# around rcl_init and the node's participant, and given back.
DISCOVERY_OFF: Final = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF', 'ROS_LOCALHOST_ONLY': None,
                        'ROS_STATIC_PEERS': None, 'ROS_DISCOVERY_SERVER': None}


@contextmanager
def _environment(values: dict[str, str | None]) -> Iterator[None]:
    # os.environ set to `values` (None: unset) for the block, then as it was.
    before = {name: os.environ.get(name) for name in values}
    try:
        for name, value in values.items():
            _set_env(name, value)
        yield
    finally:
        for name, value in before.items():
            _set_env(name, value)


def _set_env(name: str, value: str | None) -> None:
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value


def _make_node(options: Options, context: rclpy.Context) -> FrameConverterNode:
    # The node must talk to nobody and start no thread, whatever the environment and the
    # parameters say: no discovery, no rosout, no parameter or lifecycle services, no data
    # plane, configured at once (constructor overrides win over --params-file and -p; the
    # bag feeds the pipeline).
    try:
        with _environment(DISCOVERY_OFF):
            # No rclpy signal handlers: they would shut the context down and let the loop
            # run on; main() turns SIGINT and SIGTERM into Interrupted, which cleans up.
            rclpy.init(args=options.ros_args(), context=context,
                       signal_handler_options=SignalHandlerOptions.NO)
            return FrameConverterNode(
                context=context, namespace=options.namespace, enable_rosout=False,
                start_parameter_services=False, enable_communication_interface=False,
                parameter_overrides=[Parameter('data_plane', value=False),
                                     Parameter('autostart', value=True)])
    except BagError:
        raise
    except Exception as exc:  # noqa: B902 (ValueError, rclpy's parameter and name errors)
        raise BagError(f'invalid parameters: {_one_line(exc)}') from None


def _convert(source: Input, node: FrameConverterNode, writer: BagWriter,
             summary: Summary, part: int | None = None, progress: bool = True) -> None:
    # The whole input, or its file `part` (then the output is that file's part of the
    # converted bag: the same connections in every part, each file's messages and outputs).
    typestore = JAZZY
    pipeline = node.pipeline
    kinds = (('odom', ODOMETRY, pipeline.odometry), ('imu', IMU, pipeline.imu),
             ('gnss', NAVSATFIX, pipeline.navsatfix))
    summary.inputs = tuple(node.input_topic(kind) for kind, _, _ in kinds)
    handlers: dict[int, tuple[Any, tuple[int, ...]]] = {}
    state: dict[int, Callable[[bytes], Fed]] = {}     # Odometry and NavSatFix: the state
    odometry: set[int] = set()
    copies, summary.warnings = source.copy_connections(writer)
    connections = source.connections
    for conn in connections:
        summary.types.setdefault(conn.topic, conn.msgtype)
        summary.read[conn.topic] += 0   # listed even when it holds no message
    if not any(conn.topic in summary.inputs for conn in connections):
        raise _without_inputs(source.path, list(zip(summary.inputs, (ODOMETRY, IMU, NAVSATFIX))),
                              summary.types)
    for (kind, msgtype, feed), topic in zip(kinds, summary.inputs):
        outputs = []
        if kind == 'gnss' and not any(conn.topic == topic for conn in connections):
            continue   # no */gnss topics from a bag without NavSatFix
        # The Odometry's NavSatFix (`fix`), as the node publishes it, after the frames'.
        extra = [(node.fix_publisher, NAVSATFIX)] if kind == 'odom' \
            and node.fix_publisher is not None else []
        for pub, out_type in [*((p, OUTPUT_TYPES.get(kind, msgtype))
                                for p in node.output_publishers(kind)), *extra]:
            if pub.topic_name in summary.types:
                raise BagError(f'output topic {pub.topic_name} is already in the input')
            outputs.append(writer.add_connection(
                pub.topic_name, out_type, typestore=typestore,
                offered_qos_profiles=[_qos(pub.qos_profile)]).id)
            summary.types[pub.topic_name] = out_type
        for conn in connections:
            if conn.topic == topic:
                if conn.msgtype != msgtype:
                    raise BagError(f'input topic {topic} holds {conn.msgtype}, not {msgtype}')
                handlers[conn.id] = (feed, tuple(outputs))
                if kind != 'imu':
                    state[conn.id] = feed
                if kind == 'odom':
                    odometry.add(conn.id)
    tf_ids = _tf_connections(node, writer, typestore, summary)
    # /tf_static of an origin from the parameters, written before the first converted
    # message (at its log time); one from a fix comes with that Odometry.
    pending = bool(tf_ids)
    before: tuple[Counter[str], ...] = (Counter(), Counter(), Counter())
    if part:
        # What the earlier files leave: the fix, the origin, whether /tf_static was written.
        seen = _rebuild(source, part, pipeline, state, odometry, set(handlers), pending)
        pending = pending and not seen
        before = (Counter(pipeline.dropped), pipeline.skipped, pipeline.noted)

    # Per message only what must happen per message: the copy, the pipeline's decision and
    # its outputs, each one append to the storage. Messages come in batches (an MCAP
    # chunk's); the progress bar moves per batch; counts come from the storage at the end.
    record = writer.fast.record
    copy_ids = {cid: conn.id for cid, conn in copies.items()}
    converted = dict.fromkeys(handlers, 0)
    bar = tqdm(total=source.message_count, unit='msg', file=sys.stderr,
               disable=not (progress and sys.stderr.isatty()))
    try:
        for ids, times, datas in _batches(source, None if part is None else [part]):
            for cid, log_time, data in zip(ids, times, datas):
                record(copy_ids[cid], log_time, data)
                handler = handlers.get(cid)
                if handler is None:
                    continue
                feed, output_ids = handler
                if pending:
                    pending = False
                    static = pipeline.static_transforms(*divmod(log_time, 1_000_000_000))
                    if static:
                        record(tf_ids[1], log_time, tf_cdr(static))
                wrote = False
                fed = feed(data)
                for out_id, blob in zip(output_ids, fed.outputs):
                    if blob is not None:
                        record(out_id, log_time, blob)
                        wrote = True
                if fed.fix is not None:   # the NavSatFix, last of the Odometry's outputs
                    record(output_ids[-1], log_time, fed.fix)
                converted[cid] += wrote
                if fed.tf:
                    record(tf_ids[0], log_time, tf_cdr(fed.tf))
                if fed.tf_static:
                    record(tf_ids[1], log_time, tf_cdr(fed.tf_static))
            bar.update(len(ids))
    finally:
        bar.close()
    summary.damaged = source.damaged(None if part is None else [part])
    storage = writer.fast
    storage.flush()
    topics = {conn.id: conn.topic for conn in writer.connections}
    for conn_id in set(copy_ids.values()):
        summary.read[topics[conn_id]] += storage.counts[conn_id]
    for conn_id, n in storage.counts.items():
        summary.written[topics[conn_id]] += n
    for conn in connections:
        if converted.get(conn.id):
            summary.converted[conn.topic] += converted[conn.id]
    summary.dropped.update(pipeline.dropped - before[0])
    summary.skipped.update(pipeline.skipped - before[1])
    summary.noted.update(pipeline.noted - before[2])


def _without_inputs(path: Path, inputs: Sequence[tuple[str, str]],
                    types: dict[str, str]) -> BagError:
    # The error of a bag with none of the node's (resolved) inputs: they, the bag's topics,
    # and a remap onto its first topic of each input's type.
    wanted = ', '.join(f'{topic} ({msgtype.rsplit("/", 1)[1]})' for topic, msgtype in inputs)
    topics = sorted(types)
    remaps = [f'-r {topic}:={found}' for topic, msgtype in inputs
              if (found := next((t for t in topics if types[t] == msgtype), None))]
    return BagError(f'input {path} has none of the inputs {wanted}; its topics: ' + (
        ', '.join(f'{t} ({types[t]})' for t in topics) or 'none') + '; ' + (
        'remap with ' + ' '.join(remaps) if remaps
        else 'none of them is an Odometry, Imu or NavSatFix to remap'))


def _rebuild(source: Input, part: int, pipeline: Any, state: dict[int, Callable[[bytes], Fed]],
             odometry: set[int], handled: set[int], pending: bool) -> bool:
    """Give `pipeline` the state the files before `part` leave; return if they had an input.

    Converting the bag in one process, file `part` starts with: the origin (first_fix: the
    first fix that passed its checks), the latest fix (what an Imu borrows within
    max_odom_age), and /tf_static written or not (at the first Odometry, Imu or NavSatFix).
    Only Odometry and NavSatFix change the first two (an Imu reads them), and nothing is
    published of what is fed here. The earlier files' Odometry and NavSatFix are fed in
    order from the first file until the origin is taken (and an input message seen, while
    /tf_static waits); of what follows, only the last Odometry that converts and the
    messages after it matter, since a converted Odometry sets the whole fix whatever was
    before it (a NavSatFix only where the fix is stale or has no velocity): those are found
    from the last file backwards, each file read once, and fed in order.
    """
    seen = False
    resume: tuple[int, int] | None = None   # (file, messages of it fed) once origin is taken
    for q in range(part):
        index = 0
        for ids, _, datas in _batches(source, [q]):
            for cid, data in zip(ids, datas):
                index += 1
                seen = seen or cid in handled
                feed = state.get(cid)
                if feed is not None:
                    feed(data)
                if not pipeline.awaiting_origin and (seen or not pending):
                    resume = (q, index)
                    break
            if resume:
                break
        if resume:
            break
    if resume is None:
        return seen   # every earlier message is fed
    tails: list[list[tuple[int, bytes]]] = []
    for q in range(part - 1, resume[0] - 1, -1):
        tail, found = _last_fix(source, q, resume[1] if q == resume[0] else 0, state,
                                odometry)
        tails.append(tail)
        if found:
            break
    for tail in reversed(tails):
        for cid, data in tail:
            state[cid](data)
    return seen


def _last_fix(source: Input, q: int, skip: int, state: dict[int, Callable[[bytes], Fed]],
              odometry: set[int]) -> tuple[list[tuple[int, bytes]], bool]:
    """Return file q's Odometry and NavSatFix from its last Odometry that converts on.

    (After its first `skip` messages.) Its Odometry are tried last first, fed to the
    pipeline until one converts (one that does not changes no state), so that what is
    kept is the messages since the last converted one: few. Also returns whether one
    converted; if none did, every Odometry and NavSatFix of the file. An MCAP file is read
    from its last chunk back to the one that holds that Odometry (usually the last); any
    other, forwards and whole.
    """
    backwards = source.last_first(q) if skip == 0 else None
    if backwards is not None:
        later: list[list[tuple[int, bytes]]] = []   # the chunks after, the last first
        for ids, _, datas in backwards:
            mine = [(cid, data) for cid, data in zip(ids, datas) if cid in state]
            for j in range(len(mine) - 1, -1, -1):
                cid, data = mine[j]
                if cid in odometry and state[cid](data).dropped is None:
                    return mine[j:] + [m for chunk in reversed(later) for m in chunk], True
            later.append(mine)
        return [m for chunk in reversed(later) for m in chunk], False
    tail: list[tuple[int, bytes]] = []
    found = False
    index = 0
    for ids, _, datas in _batches(source, [q]):
        start = len(tail)
        for cid, data in zip(ids, datas):
            index += 1
            if index > skip and cid in state:
                tail.append((cid, data))
        for j in range(len(tail) - 1, start - 1, -1):
            cid, data = tail[j]
            if cid in odometry and state[cid](data).dropped is None:
                del tail[:j]
                found = True
                break
    return tail, found


def _tf_connections(node: FrameConverterNode, writer: BagWriter, typestore: Any,
                    summary: Summary) -> tuple[int, ...]:
    # With publish_tf, the ids of /tf and /tf_static (the node's names and QoS); an input's
    # TFMessage topic of that name (a robot's own /tf) takes the node's transforms too.
    if not node.pipeline.publish_tf:
        return ()
    ids = []
    for pub in node.tf_publishers():
        same = [c for c in writer.connections if c.topic == pub.topic_name]
        if same and same[0].msgtype != TF:
            raise BagError(f'input topic {pub.topic_name} holds {same[0].msgtype}, not {TF}')
        ids.append(same[0].id if same else writer.add_connection(
            pub.topic_name, TF, typestore=typestore,
            offered_qos_profiles=[_qos(pub.qos_profile)]).id)
        summary.types.setdefault(pub.topic_name, TF)
    return tuple(ids)


def replace_output(staged: Path, output: Path, aside: Path) -> None:
    """Rename the complete bag `staged` to `output`, replacing what is there."""
    # The old output is moved aside first and back if the rename fails, so that OUTPUT is
    # always either the old bag or the new one.
    if not (output.exists() or output.is_symlink()):
        staged.rename(output)
        return
    # SIGINT and SIGTERM wait for both renames (main's handler raises Interrupted, which
    # would leave the old bag aside in the staging directory the caller then removes).
    held = signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, signal.SIGTERM))
    try:
        output.rename(aside)
        try:
            staged.rename(output)
        except OSError:
            aside.rename(output)
            raise
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def check_parameters(options: Options) -> None:
    """Raise BagError if the node refuses the options' parameters (as each conversion would)."""
    context = rclpy.Context()
    node: FrameConverterNode | None = None
    try:
        node = _make_node(options, context)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def convert_source(source: Input, staged: Path, options: Options, output: Path | None = None,
                   part: int | None = None, progress: bool = True) -> Summary:
    """Convert the open input (or its file `part`) into a new bag at `staged`; its summary.

    `output` is the name the summary gives the bag (default `staged`). Raises BagError; a
    failure leaves `staged` half written, for the caller to remove.
    """
    started = time.monotonic()
    storage = options.storage or source.storage
    summary = Summary(input=source.path, output=output or staged, storage=storage)
    context = rclpy.Context()
    node: FrameConverterNode | None = None
    try:
        node = _make_node(options, context)
        try:
            writer = BagWriter(staged, version=BAG_VERSION, storage_plugin=STORAGES[storage])
            try:
                writer.open()
                _convert(source, node, writer, summary, part, progress)
                writer.close()
            except BaseException:
                writer.abort()
                raise
        except (OSError, sqlite3.Error, WriterError) as exc:
            raise BagError(f'cannot write {summary.output}: {_one_line(exc)}') from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    summary.seconds = time.monotonic() - started
    return summary


