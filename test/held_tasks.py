"""A Dask worker preload for the tests: conversions wait while a file exists.

`FLEET_TEST_HOLD` names the file. A held task first creates `<file>.<worker's pid>`, so a
test knows which workers are busy, and waits (at most 120 s) for the file to go; then it
converts as it would have. The run stays on for as long as the test needs, whatever the
machine's load.
"""

from __future__ import annotations

import os
from pathlib import Path
import time
from typing import Any

from frame_converter import fleet


def dask_setup(worker: Any) -> None:
    """Have this worker's tasks (fleet.convert_task, pickled by name) wait for the file."""
    hold = Path(os.environ['FLEET_TEST_HOLD'])
    convert = fleet.convert_task

    def held(task: fleet.Task) -> fleet.Outcome:
        hold.with_name(f'{hold.name}.{os.getpid()}').touch()
        deadline = time.monotonic() + 120
        while hold.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        return convert(task)

    fleet.convert_task = held
