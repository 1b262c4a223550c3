"""The benchmark's subscriber process: counts arrivals, reads latencies off the stamps.

A process of its own (not a thread of the harness), with raw subscriptions (no message
objects built: the stamp is read off the CDR bytes), reliable and `--depth` deep, on
/<ns>/<output>/<kind> for every target namespace, output and kind, so that the instrument
neither falls behind nor drops what the target delivers. With `--tf`, also on /tf (as
tf2's listeners subscribe, reliable, 100 deep), drained and counted, not collected.

Commands on stdin, one answer line each on stdout:
  `reset`                      forget all arrivals
  `collect NS KIND N QUIET`    wait until N arrivals on /NS/*/KIND, or none for QUIET s;
                               answers `collected {...}` (JSON: count per output, first and
                               last arrival, latency percentiles in us)
  `matched`                    `matched {topic: publisher count, ...}` (JSON)
  `quit`
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import threading
import time
from typing import Any, Callable

from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

STAMP = struct.Struct('<iI')   # header.stamp after the 4-byte CDR encapsulation header


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--namespaces', default='node')
    parser.add_argument('--outputs', default='eci,ned')
    parser.add_argument('--depth', type=int, default=10)
    parser.add_argument('--tf', action='store_true', help='also subscribe to /tf')
    args, ros_args = parser.parse_known_args()
    # No rclpy signal handlers: SIGTERM or SIGINT from the harness ends the process.
    rclpy.init(args=[sys.argv[0], *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('bench_subscriber')
    lock = threading.Lock()
    # (ns, kind) -> output -> list of (arrival ns, stamp ns)
    arrivals: dict[tuple[str, str], dict[str, list[tuple[int, int]]]] = {}
    subs = []

    def store(key: tuple[str, str], out: str) -> Callable[[Any], None]:
        def callback(data: bytes) -> None:
            now = time.monotonic_ns()
            sec, nanosec = STAMP.unpack_from(data, 4)
            with lock:
                arrivals[key][out].append((now, sec * 10 ** 9 + nanosec))
        return callback

    for ns in args.namespaces.split(','):
        for kind, msg_type in (('odom', Odometry), ('imu', Imu)):
            arrivals[ns, kind] = {}
            for out in args.outputs.split(','):
                arrivals[ns, kind][out] = []
                qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
                subs.append(node.create_subscription(
                    msg_type, f'/{ns}/{out}/{kind}', store((ns, kind), out), qos, raw=True))
    if args.tf:
        from tf2_msgs.msg import TFMessage
        subs.append(node.create_subscription(
            TFMessage, '/tf', lambda data: None,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE), raw=True))
    stop = threading.Event()
    callbacks = [(sub.handle, sub.msg_type, sub.callback) for sub in subs]
    context = node.context

    def spin() -> None:
        # Not an executor: one wait, then every subscription drained of all it holds.
        # rclpy's executor takes one message per wait and rebuilds its wait set each time,
        # which made this instrument cost as much CPU per message as the relay it measures.
        wait_set = _rclpy.WaitSet(len(callbacks), 0, 0, 0, 0, 0, context.handle)
        while not stop.is_set() and context.ok():
            wait_set.clear_entities()
            for handle, _, _ in callbacks:
                wait_set.add_subscription(handle)
            wait_set.wait(50_000_000)   # ns
            for handle, msg_type, callback in callbacks:
                while (taken := handle.take_message(msg_type, True)) is not None:
                    callback(taken[0])

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    print('ready', flush=True)
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == 'quit':
            break
        if words[0] == 'reset':
            with lock:
                for outputs in arrivals.values():
                    for out in outputs:
                        outputs[out] = []
            print('reset', flush=True)
        elif words[0] == 'matched':
            counts = {s.topic_name: s.get_publisher_count() for s in subs}
            print('matched ' + json.dumps(counts), flush=True)
        elif words[0] == 'collect':
            key, expected, quiet = (words[1], words[2]), int(words[3]), float(words[4])
            print('collected ' + json.dumps(collect(arrivals[key], lock, expected, quiet)),
                  flush=True)
    stop.set()
    thread.join(timeout=5.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def collect(outputs: dict[str, list[tuple[int, int]]], lock: threading.Lock, expected: int,
            quiet: float) -> dict[str, Any]:
    """Wait for `expected` arrivals on each output (or `quiet` s without one); summarise."""
    last_total, last_change = -1, time.monotonic()
    while True:
        with lock:
            counts = [len(v) for v in outputs.values()]
        if min(counts) >= expected:
            break
        if sum(counts) != last_total:
            last_total, last_change = sum(counts), time.monotonic()
        elif time.monotonic() - last_change > quiet:
            break
        time.sleep(0.005)
    with lock:
        pairs = np.array([p for v in outputs.values() for p in v], dtype=np.int64)
        result: dict[str, Any] = {'count': {out: len(v) for out, v in outputs.items()}}
    if len(pairs):
        latency = (pairs[:, 0] - pairs[:, 1]) / 1e3
        result.update(first_ns=int(pairs[:, 0].min()), last_ns=int(pairs[:, 0].max()),
                      p50_us=float(np.percentile(latency, 50)),
                      p99_us=float(np.percentile(latency, 99)),
                      max_us=float(latency.max()))
    return result


if __name__ == '__main__':
    sys.exit(main())
