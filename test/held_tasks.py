"""A Dask worker preload for the tests: a worker converts nothing while a file exists.

`FLEET_TEST_HOLD` names the file. At its start each worker gives its thread a wait (at
most 120 s) for the file to go, after creating `<file>.<worker's pid>`, so that a test
knows which workers are up; the conversions queue behind it, then run as they would have.
A run stays on for as long as the test needs, whatever the machine's load; none of
frame_converter's code is replaced.
"""

from __future__ import annotations

import os
from pathlib import Path
import time
from typing import Any


def hold_while(hold: Path) -> None:
    """Create `<hold>.<pid>`, then wait for `hold` to be gone (at most 120 s)."""
    hold.with_name(f'{hold.name}.{os.getpid()}').touch()
    deadline = time.monotonic() + 120
    while hold.exists() and time.monotonic() < deadline:
        time.sleep(0.01)


def dask_setup(worker: Any) -> None:
    """Give the worker's thread (convert_bag starts each with one) the wait, first."""
    worker.executors['default'].submit(hold_while, Path(os.environ['FLEET_TEST_HOLD']))
