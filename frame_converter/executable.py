"""The executables' first steps: stop signals heard before anything heavy is imported.

`frame_converter` (the node's executable, scripts/frame_converter) starts here, then runs
`frame_converter.node.main` with the handler. The node's imports (numpy, the compiled
core, rclpy and the message types) take some 0.4 s; a SIGINT in that time used to find
Python's default handler and end in a KeyboardInterrupt traceback and exit -2. This module
imports nothing but the standard library's `signal`, so the handler that records a stop is
installed within milliseconds of the interpreter's start; a signal that came before the
node's imports stops the script with status 0, one during them the node's `run` at once.
It imports no module of the package: the node imports it (through spinning), not it the
node.

The installed script (scripts/frame_converter) holds both signals blocked from its first
line, before site and the ROS wheels' re-execution of Python; what remains is the
interpreter's own start to that line, some 10 ms.
"""

from __future__ import annotations

import signal
from types import FrameType

__all__ = ['STOP_SIGNALS', 'StopSignals', 'hold_stop_signals', 'ignore_stop_signals']

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """The Python-level handler of SIGINT and SIGTERM while an executable runs: it records.

    Installed before rclpy.init(), so that rclpy's own handlers, which shut the context
    down, chain to it (rclpy calls the handler it replaced). In place of Python's default
    SIGINT handler, it raises no KeyboardInterrupt: the shutdown ends the spin, and a
    second signal finds nothing to interrupt.
    """

    def __init__(self) -> None:
        self.received: list[int] = []

    def install(self) -> StopSignals:
        """Make this the handler of SIGINT and SIGTERM; return self."""
        for sig in STOP_SIGNALS:
            signal.signal(sig, self)
        return self

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        """Record `signum`; ignore both signals from now on."""
        self.received.append(signum)
        # rclpy's handler has already shut the context down (it ran first, then chained
        # here): a second signal could only race the teardown (an EventsExecutor aborted
        # on a SIGTERM 50 ms after the SIGINT), so from now on both are ignored.
        ignore_stop_signals()


def ignore_stop_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on (a process that is stopping)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def hold_stop_signals() -> StopSignals:
    """Install the handler, then deliver what the script's block held; return the handler.

    The installed script (scripts/frame_converter) blocks SIGINT and SIGTERM from its first
    line; a signal that came since is delivered here, to the handler, and recorded.
    """
    stops = StopSignals().install()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    return stops
