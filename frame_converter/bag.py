"""`convert_bag`: a recorded bag converted offline, exactly as the node would convert it.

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

Run: convert_bag INPUT OUTPUT [--params-file FILE] [-p NAME:=VALUE] [-r FROM:=TO]
[--namespace NS] [--storage mcap|sqlite3] [--overwrite]   (or python -m frame_converter.bag)
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import signal
import sqlite3
import sys
import tempfile
import time
from typing import Any, Final, Iterator, Literal, Sequence

import rclpy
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

__all__ = ['BagError', 'Summary', 'run', 'main']

ODOMETRY = 'nav_msgs/msg/Odometry'
IMU = 'sensor_msgs/msg/Imu'
NAVSATFIX = 'sensor_msgs/msg/NavSatFix'
# The outputs' type where it is not the input's: a NavSatFix gives position-only Odometry.
OUTPUT_TYPES = {'gnss': ODOMETRY}
TF = 'tf2_msgs/msg/TFMessage'
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
# Jazzy's rosbag2 writes metadata version 8 (version 9 changed the QoS format after Jazzy).
BAG_VERSION: Final[Literal[8]] = 8


Input = Rosbag2Input | Ros1Input


class BagError(Exception):
    """A problem with the command line, the input or the output, said in one line."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived: stop, clean up, exit with 128 + the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, frame: Any) -> None:
    raise Interrupted(signum)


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
    seconds: float = 0.0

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
        return '\n'.join(lines)


# --- command line -------------------------------------------------------------------------

def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Return the parsed command line (argparse exits with status 2 on a bad one)."""
    parser = argparse.ArgumentParser(
        prog='convert_bag', description='Convert the ECEF Odometry and Imu of a rosbag2 '
        '(MCAP or SQLite) offline, exactly as the frame_converter node would.')
    parser.add_argument('input', type=Path, help='the recorded bag (directory or file)')
    parser.add_argument('output', type=Path, help='the bag to write (a directory)')
    parser.add_argument('--params-file', type=Path,
                        help="the node's parameter file (keyed /** or by node name)")
    parser.add_argument('-r', '--remap', action='append', default=[], metavar='FROM:=TO',
                        help='topic remap, as --ros-args -r (repeatable)')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='one parameter, as --ros-args -p (repeatable)')
    parser.add_argument('--namespace', default='', help="the node's namespace")
    parser.add_argument('--storage', choices=sorted(STORAGES),
                        help="output storage (default: the input's)")
    parser.add_argument('--overwrite', action='store_true', help='replace an existing output')
    return parser.parse_args(argv)


def _ros_args(args: argparse.Namespace) -> list[str]:
    ros = ['--ros-args']
    if args.params_file is not None:
        if not args.params_file.is_file():
            raise BagError(f'parameter file {args.params_file} does not exist')
        ros += ['--params-file', str(args.params_file)]
    for remap in args.remap:
        ros += ['-r', remap]
    for param in args.param:
        ros += ['-p', param]
    return ros


# --- input and output ----------------------------------------------------------------------

def _check_output(output: Path, source: Path, overwrite: bool) -> None:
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


def _batches(source: Input) -> Iterator[Batch]:
    # The input's messages in batches. Errors of the reader itself (a truncated or corrupt
    # file, a chunk that does not decompress, found mid-way), not of the conversion, become
    # the input's error.
    try:
        yield from source.batches()
    except Exception as exc:  # noqa: B902
        raise BagError(f'input {source.path} is damaged: {_one_line(exc)}') from None


# --- the conversion ------------------------------------------------------------------------

def _make_node(args: argparse.Namespace, context: rclpy.Context) -> FrameConverterNode:
    try:
        # No rclpy signal handlers: they would shut the context down and let the loop run
        # on; main() turns SIGINT and SIGTERM into Interrupted, which cleans up.
        rclpy.init(args=_ros_args(args), context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        return FrameConverterNode(context=context, namespace=args.namespace,
                                  enable_rosout=False, start_parameter_services=False)
    except BagError:
        raise
    except Exception as exc:  # noqa: B902 (ValueError, rclpy's parameter and name errors)
        raise BagError(f'invalid parameters: {_one_line(exc)}') from None


def _convert(source: Input, node: FrameConverterNode, writer: BagWriter,
             summary: Summary) -> None:
    typestore = JAZZY
    pipeline = node.pipeline
    kinds = (('odom', ODOMETRY, pipeline.odometry), ('imu', IMU, pipeline.imu),
             ('gnss', NAVSATFIX, pipeline.navsatfix))
    summary.inputs = tuple(node.input_topic(kind) for kind, _, _ in kinds)
    handlers: dict[int, tuple[Any, tuple[int, ...]]] = {}
    copies, summary.warnings = source.copy_connections(writer)
    connections = source.connections
    for conn in connections:
        summary.types.setdefault(conn.topic, conn.msgtype)
        summary.read[conn.topic] += 0   # listed even when it holds no message
    if not any(conn.topic in summary.inputs for conn in connections):
        raise BagError(f'the input has neither {summary.inputs[0]} nor {summary.inputs[1]} '
                       '(remap with -r); its topics: ' + ', '.join(sorted(summary.types)))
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
    tf_ids = _tf_connections(node, writer, typestore, summary)
    # /tf_static of an origin from the parameters, written before the first converted
    # message (at its log time); one from a fix comes with that Odometry.
    pending = bool(tf_ids)

    # Per message only what must happen per message: the copy, the pipeline's decision and
    # its outputs, each one append to the storage. Messages come in batches (an MCAP
    # chunk's); the progress bar moves per batch; counts come from the storage at the end.
    record = writer.fast.record
    copy_ids = {cid: conn.id for cid, conn in copies.items()}
    converted = dict.fromkeys(handlers, 0)
    progress = tqdm(total=source.message_count, unit='msg', file=sys.stderr,
                    disable=not sys.stderr.isatty())
    try:
        for ids, times, datas in _batches(source):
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
            progress.update(len(ids))
    finally:
        progress.close()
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
    summary.dropped.update(pipeline.dropped)
    summary.skipped.update(pipeline.skipped)
    summary.noted.update(pipeline.noted)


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


def _replace(staged: Path, output: Path, aside: Path) -> None:
    # The old output is moved aside first and back if the rename fails, so that OUTPUT is
    # always either the old bag or the new one.
    if not (output.exists() or output.is_symlink()):
        staged.rename(output)
        return
    output.rename(aside)
    try:
        staged.rename(output)
    except OSError:
        aside.rename(output)
        raise


def run(argv: Sequence[str] | None = None) -> Summary:
    """Convert as the command line says; return the summary, raise BagError on a problem.

    The output is written to a temporary directory beside OUTPUT and renamed at the end,
    so OUTPUT is the complete bag or, after a failure, what it was before.
    """
    args = parse_args(argv)
    started = time.monotonic()
    # The node must not talk to anything: no discovery, no rosout, no parameter services.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    output: Path = args.output
    try:
        source = open_input(args.input)
    except InputError as exc:
        raise BagError(str(exc)) from None
    context = rclpy.Context()
    node: FrameConverterNode | None = None
    try:
        _check_output(output, args.input, args.overwrite)
        storage = args.storage or source.storage
        summary = Summary(input=args.input, output=output, storage=storage)
        node = _make_node(args, context)
        try:
            scratch = Path(tempfile.mkdtemp(prefix=f'.{output.name}.', suffix='.partial',
                                            dir=output.parent))
        except OSError as exc:
            raise BagError(f'cannot write beside {output}: {_one_line(exc)}') from None
        try:
            staged = scratch / output.name
            writer = BagWriter(staged, version=BAG_VERSION,
                               storage_plugin=STORAGES[storage])
            try:
                writer.open()
                _convert(source, node, writer, summary)
                writer.close()
            except BaseException:
                writer.abort()
                raise
            _replace(staged, output, scratch / 'replaced')
        except (OSError, sqlite3.Error, WriterError) as exc:
            raise BagError(f'cannot write {output}: {_one_line(exc)}') from None
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        source.close()
    summary.seconds = time.monotonic() - started
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """Run convert_bag; print the summary; return 0, or 1 with one line on stderr.

    SIGINT and SIGTERM stop it with 128 + the signal's number, the output not written.
    """
    handled = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, _interrupt) for s in handled}
    try:
        summary = run(argv)
    except BagError as exc:
        print(f'convert_bag: {exc}', file=sys.stderr)
        return 1
    except Interrupted as exc:
        print(f'convert_bag: stopped by {exc}; no output written', file=sys.stderr)
        return 128 + exc.signum
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    for warning in summary.warnings:
        print(f'convert_bag: warning: {warning}', file=sys.stderr)
    print(summary.text())
    return 0


if __name__ == '__main__':
    sys.exit(main())
