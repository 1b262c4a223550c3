"""convert_bag's throughput and peak RSS, against a plain rosbags copy of the same bag.

The bag: half ECEF Odometry, half ECEF-framed Imu (100 Hz each, with covariances), MCAP
(or SQLite with --storage sqlite3). Timed, alternately and repeated, each in a process of its
own: (a) `convert_bag` on it (outputs eci, ned; the output in the input's storage), (b) a
plain copy with rosbags into the same storage (read, deserialize_cdr, serialize_cdr, write;
no conversion). Reports messages read per second for both, their ratio (target >= 3.0 for
MCAP, issue 18's; >= 2.0 for SQLite, issue 13's, where SQLite's own inserts bound it) and
each process's peak RSS (target < 500 MB for convert_bag).

Run: python bench/bag_bench.py [--messages N] [--repeats R] [--storage mcap|sqlite3]
[--output DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import shutil
import statistics
import struct
import subprocess
import sys
import time
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402

from frame_converter.processes import die_with_parent  # noqa: E402
from rosbags.typesys import get_typestore, Stores  # noqa: E402

MESSAGES = 1_000_000
REPEATS = 3
# convert_bag's messages per second over the plain copy's, per storage.
TARGET_RATIO = {'mcap': 3.0, 'sqlite3': 2.0}
PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
TARGET_RSS_MB = 500.0
STEP_NS = 10_000_000    # 100 Hz of Odometry, and as many Imu, 1 ms after each
START_NS = 1_765_000_000 * 10 ** 9
CONVERT_ARGS = ['-p', 'outputs:=[eci, ned]']
# A CDR message starts with a 4-byte encapsulation header, then header.stamp (int32 sec,
# uint32 nanosec): the bag's messages are one of each serialised once, re-stamped.
STAMP = struct.Struct('<iI')
STAMP_OFFSET = 4


def summary(values: list[float]) -> dict[str, float]:
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values)}


def make_bag(path: Path, messages: int, storage: str = 'mcap', first: int = 0,
             writer_class: type[Writer] = Writer) -> None:
    """Write `messages` messages, Odometry and Imu alternating, each at its stamp.

    first: the index of the first (a later file of a split bag goes on from the last);
    writer_class: rosbags' Writer, or convert_bag's faster BagWriter.
    """
    from rclpy.serialization import serialize_message

    sys.path.insert(0, str(ROOT / 'bench'))
    from publisher import imu, odometry   # the node benchmark's messages, covariances in

    templates = [('/ecef/odom', 'nav_msgs/msg/Odometry', bytearray(serialize_message(odometry()))),
                 ('/ecef/imu', 'sensor_msgs/msg/Imu', bytearray(serialize_message(imu())))]
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with writer_class(path, version=8, storage_plugin=PLUGINS[storage]) as writer:
        conns = [writer.add_connection(topic, msgtype, typestore=typestore)
                 for topic, msgtype, _ in templates]
        for k in range(first, first + messages):
            data = templates[k % 2][2]
            t = START_NS + (k // 2) * STEP_NS + (k % 2) * 1_000_000
            STAMP.pack_into(data, STAMP_OFFSET, *divmod(t, 10 ** 9))
            writer.write(conns[k % 2], t, bytes(data))


def plain_copy(source: Path, target: Path, storage: str = 'mcap') -> int:
    """Copy a bag with rosbags, every message deserialised and serialised again."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    count = 0
    with Reader(source) as reader, Writer(target, version=8,
                                          storage_plugin=PLUGINS[storage]) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=typestore)
                 for c in reader.connections}
        for conn, log_time, data in reader.messages():
            msg = typestore.deserialize_cdr(data, conn.msgtype)
            writer.write(conns[conn.id], log_time, typestore.serialize_cdr(msg, conn.msgtype))
            count += 1
    return count


def timed(command: list[str], report: Path) -> tuple[float, float]:
    """Run the Python `command` (the interpreter's arguments); return wall time and peak RSS.

    Seconds, and MB of the program's own peak, which bench/peak_rss.py records in `report`.
    """
    started = time.perf_counter()
    proc = subprocess.Popen([sys.executable, str(ROOT / 'bench' / 'peak_rss.py'), str(report),
                             *command], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, preexec_fn=die_with_parent)
    try:
        assert proc.stderr is not None
        err = proc.stderr.read()
        proc.wait()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    seconds = time.perf_counter() - started
    if proc.returncode != 0:
        raise RuntimeError(f'{command} failed ({proc.returncode}): {err.decode()[-2000:]}')
    return seconds, int(report.read_text()) / 1024.0


def run(output_dir: Path, messages: int = MESSAGES, repeats: int = REPEATS,
        storage: str = 'mcap') -> dict[str, Any]:
    """Make the bag in output_dir, time convert_bag and the plain copy; return the figures."""
    output_dir.mkdir(parents=True, exist_ok=True)
    work = output_dir / 'bag_bench'
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    source = work / 'input'
    started = time.perf_counter()
    make_bag(source, messages, storage)
    made = time.perf_counter() - started
    commands = {
        'convert_bag': ['-m', 'frame_converter.bag', str(source), str(work / 'converted'),
                        *CONVERT_ARGS, '--overwrite'],
        'rosbags_copy': [str(Path(__file__).resolve()), '--copy', str(source),
                         str(work / 'copied'), '--storage', storage],
    }
    rates: dict[str, list[float]] = {name: [] for name in commands}
    rss: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(repeats):
        for name, command in commands.items():   # alternately: the machine's load drifts
            shutil.rmtree(work / 'copied', ignore_errors=True)
            seconds, peak = timed(command, work / 'peak_rss_kb')
            rates[name].append(messages / seconds)
            rss[name].append(peak)
            print(f'  {name}: {messages} messages in {seconds:.1f} s '
                  f'({messages / seconds:.0f}/s), peak RSS {peak:.0f} MB', flush=True)
    peak_rss = max(rss['convert_bag'])
    shutil.rmtree(work, ignore_errors=True)
    # The median of the per-repeat ratios (the two alternate), as the node's figures are.
    ratios = summary([c / p for c, p in zip(rates['convert_bag'], rates['rosbags_copy'])])
    ratio = ratios['median']
    return {
        'messages': messages, 'repeats': repeats, 'storage': storage, 'bag_made_s': made,
        'convert_bag_per_s': summary(rates['convert_bag']),
        'rosbags_copy_per_s': summary(rates['rosbags_copy']),
        'ratio': ratio, 'ratio_target': TARGET_RATIO[storage],
        'ratio_met': ratio >= TARGET_RATIO[storage], 'ratio_per_repeat': ratios,
        'convert_bag_peak_rss_mb': peak_rss, 'rosbags_copy_peak_rss_mb': max(
            rss['rosbags_copy']),
        'rss_target_mb': TARGET_RSS_MB, 'rss_met': peak_rss < TARGET_RSS_MB,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--messages', type=int, default=MESSAGES)
    parser.add_argument('--repeats', type=int, default=REPEATS)
    parser.add_argument('--storage', choices=sorted(PLUGINS), default='mcap')
    parser.add_argument('--output', type=Path, default=ROOT / 'bench_output')
    parser.add_argument('--copy', nargs=2, type=Path, metavar=('SOURCE', 'TARGET'),
                        help=argparse.SUPPRESS)   # the timed plain copy's own process
    args = parser.parse_args()
    if args.copy:
        plain_copy(*args.copy, args.storage)
        return 0
    results = run(args.output, args.messages, args.repeats, args.storage)
    print(json.dumps(results, indent=2))
    (args.output / 'bag_bench.json').write_text(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
