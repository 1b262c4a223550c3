"""frame_converter with its conversion timed in place: `make bench`'s conversion figure.

The node's pipeline (`Pipeline.odometry` and `Pipeline.imu`, what each callback calls
before it publishes) is timed in the CPU time of the thread that runs it
(time.thread_time: on a shared machine a wall clock would count the moments another process
has the core): the node's own work per message (reading the message, the checks, the math,
writing the outputs), comparable with the CPU time per message the harness reads off /proc
for a relay. A line on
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

from frame_converter import node, pipeline

TOTALS: dict[str, list[float]] = {'odom': [0, 0.0], 'imu': [0, 0.0]}


def _timed(kind: str, method: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(self: Any, msg: Any) -> Any:
        start = time.thread_time()
        try:
            return method(self, msg)
        finally:
            total = TOTALS[kind]
            total[0] += 1
            total[1] += time.thread_time() - start
    return wrapper


def _report_on_request() -> None:
    # The harness writes a line to ask for the totals so far, and resets them.
    for _ in sys.stdin:
        for kind, (count, seconds) in TOTALS.items():
            print(f'conversion {kind} {count:.0f} {seconds!r}', flush=True)
            TOTALS[kind] = [0, 0.0]


def main() -> int:
    cls = pipeline.Pipeline
    cls.odometry = _timed('odom', cls.odometry)   # type: ignore[method-assign]
    cls.imu = _timed('imu', cls.imu)              # type: ignore[method-assign]
    threading.Thread(target=_report_on_request, daemon=True).start()
    return node.main()


if __name__ == '__main__':
    sys.exit(main())
