"""frame_converter with its conversion timed in place: `make bench` figure 3.

The node's own `_convert_odom` and `_convert_imu` (reading the message, the math, filling
the outputs: everything of the callback but rclpy's take and publish) are wrapped in a
perf_counter; a line on stdin asks for the totals since the last request, answered with
one line `conversion <kind> <count> <seconds>` per kind on stdout. Measured inside the
running node rather than in a loop of its own: between two messages the executor and DDS
run and take the caches, and a loop that keeps numpy's code and data hot reports less than
half of what a message costs in the node.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, Callable

from frame_converter import node

TOTALS: dict[str, list[float]] = {'odom': [0, 0.0], 'imu': [0, 0.0]}


def _timed(kind: str, method: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(self: Any, msg: Any, config: Any) -> Any:
        start = time.perf_counter()
        try:
            return method(self, msg, config)
        finally:
            total = TOTALS[kind]
            total[0] += 1
            total[1] += time.perf_counter() - start
    return wrapper


def _report_on_request() -> None:
    # The harness writes a line to ask for the totals so far, and resets them.
    for _ in sys.stdin:
        for kind, (count, seconds) in TOTALS.items():
            print(f'conversion {kind} {count:.0f} {seconds!r}', flush=True)
            TOTALS[kind] = [0, 0.0]


def main() -> int:
    cls = node.FrameConverterNode
    cls._convert_odom = _timed('odom', cls._convert_odom)   # type: ignore[method-assign]
    cls._convert_imu = _timed('imu', cls._convert_imu)      # type: ignore[method-assign]
    threading.Thread(target=_report_on_request, daemon=True).start()
    return node.main()


if __name__ == '__main__':
    sys.exit(main())
