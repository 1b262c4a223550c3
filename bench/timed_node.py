"""frame_converter with its conversion timed in place: `make bench`'s conversion figure.

The node's callbacks `_on_odom` and `_on_imu` are timed in the CPU time of the thread
that runs them (time.thread_time: on a shared machine a wall clock would count the
moments another process has the core), less the time spent in `_publish` (rclpy's
serialisation and DDS): what is left is the node's own work per message (reading the
message, the checks, the math, filling the outputs), comparable with the CPU time per
message the harness reads off /proc for a relay. A line on
stdin asks for the totals since the last request, answered with one line
`conversion <kind> <count> <seconds>` per kind on stdout. Measured inside the running node
rather than in a loop of its own: between two messages the executor and DDS run and take
the caches, and a loop that keeps the code and data hot reports less than a message costs
in the node.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, Callable

from frame_converter import node

TOTALS: dict[str, list[float]] = {'odom': [0, 0.0], 'imu': [0, 0.0]}
PUBLISHING = [0.0]   # seconds spent in _publish during the current callback


def _timed(kind: str, method: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(self: Any, msg: Any) -> Any:
        PUBLISHING[0] = 0.0
        start = time.thread_time()
        try:
            return method(self, msg)
        finally:
            total = TOTALS[kind]
            total[0] += 1
            total[1] += time.thread_time() - start - PUBLISHING[0]
    return wrapper


def _untimed(method: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(self: Any, *args: Any) -> Any:
        start = time.thread_time()
        try:
            return method(self, *args)
        finally:
            PUBLISHING[0] += time.thread_time() - start
    return wrapper


def _report_on_request() -> None:
    # The harness writes a line to ask for the totals so far, and resets them.
    for _ in sys.stdin:
        for kind, (count, seconds) in TOTALS.items():
            print(f'conversion {kind} {count:.0f} {seconds!r}', flush=True)
            TOTALS[kind] = [0, 0.0]


def main() -> int:
    cls = node.FrameConverterNode
    cls._on_odom = _timed('odom', cls._on_odom)   # type: ignore[method-assign]
    cls._on_imu = _timed('imu', cls._on_imu)      # type: ignore[method-assign]
    cls._publish = _untimed(cls._publish)         # type: ignore[method-assign]
    threading.Thread(target=_report_on_request, daemon=True).start()
    return node.main()


if __name__ == '__main__':
    sys.exit(main())
