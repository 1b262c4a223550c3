"""What publish_tf costs per Odometry: the Pipeline in a warm loop with and without it.

Run: .venv/bin/python bench/tf_cost.py   (prints microseconds per message, best of 7 runs)
Also times the node's share: the /tf message's CDR bytes (conversions.tf_cdr), which the
node publishes and convert_bag writes.
"""

from __future__ import annotations

import sys
import time

from frame_converter.conversions import tf_cdr, to_cdr
from frame_converter.converter import Settings
from frame_converter.pipeline import Pipeline
from frame_converter.wgs84 import geodetic2ecef

sys.path.insert(0, 'test')
from messages import make_odom  # noqa: E402

N = 20_000
REPEATS = 7


def best(fn, n: int = N) -> float:
    """Return the best of REPEATS runs of n calls of fn, microseconds per call."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - start) / n * 1e6)
    return min(times)


def measure(model: str, data: bytes) -> str:
    """Return the figures of one eci_model, as printed."""
    settings = Settings(outputs=('eci', 'ned', 'enu'), latitude=48.1, longitude=11.6,
                        eci_model=model)
    off, on = Pipeline(settings), Pipeline(settings)
    on.publish_tf = True
    base = best(lambda: off.odometry(data))
    with_tf = best(lambda: on.odometry(data))
    transforms = on.odometry(data).tf
    cdr = best(lambda: tf_cdr(transforms))
    return (f"{model}: Pipeline.odometry {base:.2f} us, with publish_tf {with_tf:.2f} us "
            f"(+{with_tf - base:.2f}); the /tf message's CDR (tf_cdr) {cdr:.2f} us")


def main() -> None:
    """Print the figures for both ECI models."""
    data = to_cdr(make_odom(geodetic2ecef(0.84, 0.2, 500.0), v=(10.0, 2.0, 0.5),
                            t=(1_735_732_800, 250_000_000), pose_cov=[[0.01] * 6] * 6,
                            twist_cov=[[0.001] * 6] * 6))
    for model in ('groves', 'gcrs'):
        print(measure(model, data))


if __name__ == '__main__':
    main()
