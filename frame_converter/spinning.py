"""What spins a node, and how an executable starts and stops as a user types it.

`run(make_node)` is an executable's main loop: rclpy.init, the node, the spin on the
executor its `executor` parameter names (rclpy's EventsExecutor, or rclpy.spin), and a
clean stop on SIGINT or SIGTERM. The first such signal ends the spin (StopOnSignal), the
context shut down once the executor is gone; any further one is ignored until the process
has exited, so a second SIGINT (a launch's process group gets one from the terminal or
supervisor and another forwarded by `ros2 launch`, 10-50 ms apart) cannot turn the clean
stop into a KeyboardInterrupt out of destroy_node(), an exit by signal or an abort.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from typing import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from .executable import ignore_stop_signals, STOP_SIGNALS, StopSignals

__all__ = ['EventsExecutor', 'EXECUTORS', 'SPIN_SLICE', 'SHUTDOWN_GRACE', 'STOP_SIGNALS',
           'spin_until_shutdown', 'StopOnSignal', 'StopSignals', 'run']

EventsExecutor: Callable[..., Executor] | None
try:   # rclpy's C++ events executor: Jazzy from rclpy 7.1.4 (the backport of ros2/rclpy#1391)
    from rclpy.experimental.events_executor import EventsExecutor
except ImportError:   # older Jazzy
    EventsExecutor = None
EXECUTORS = ('events', 'single_threaded')
# How long one EventsExecutor call may wait for work, s. It must be finite: without a
# timeout, Jazzy's EventsExecutor (rclpy 7.1.5) runs no callback, spins a core and holds a
# lock that rclpy.shutdown() waits on, so no signal stops it.
SPIN_SLICE = 1.0
# How long an executor error may precede the context's shutdown and still be one, s.
SHUTDOWN_GRACE = 1.0


def _shut_down_within(seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while rclpy.ok():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


class StopOnSignal:
    """SIGINT and SIGTERM seen by the spin at once, with the context left up until it ends.

    rclpy's own handlers shut the context down from their signal thread, whatever the
    executor is doing: an EventsExecutor that is building its wait set then raises
    ("failed to initialize wait set: the given context is not valid"), keeps the node's
    callbacks registered, and aborts the process when it is destroyed ("Destroying callback
    manager with callbacks remaining": 7 runs in 1,800 with two SIGINTs 10 ms apart). So
    run() starts rclpy without them, and this, made in the main thread, has the signal
    module write each signal to a pipe (signal.set_wakeup_fd): a thread reads it and
    completes `stopped`, the future the spin waits on; the executor returns, is taken
    down, and only then is the context shut down.
    """

    def __init__(self) -> None:
        self.stopped: Future = Future()
        self._read, self._write = os.pipe()
        os.set_blocking(self._write, False)
        self._previous = signal.set_wakeup_fd(self._write, warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, daemon=True,
                                        name='frame_converter stop signals')
        self._thread.start()

    def _watch(self) -> None:
        while True:
            data = os.read(self._read, 64)
            if not data or 0 in data:   # close() writes a 0, which no signal is
                return
            if any(signum in STOP_SIGNALS for signum in data) and not self.stopped.done():
                self.stopped.set_result(True)

    def close(self) -> None:
        """Give the wakeup fd back and end the thread."""
        signal.set_wakeup_fd(self._previous)
        os.write(self._write, b'\0')
        self._thread.join()
        os.close(self._read)
        os.close(self._write)


def _spin(node: Node, events: bool, stopped: Future) -> None:
    # The executor is made, and said, before the spin: a signal that comes once the node
    # says it spins finds no executor half made (rclpy's Executor.__del__ fails on one
    # whose __init__ met a shut-down context, and says so on stderr).
    executor: Executor
    if not events or EventsExecutor is None:
        executor = SingleThreadedExecutor(context=node.context)
        said = 'spinning with rclpy.spin'
    else:
        executor = EventsExecutor(context=node.context)
        said = 'spinning with the EventsExecutor'
    executor.add_node(node)
    try:
        node.get_logger().info(said)
        # Never spin() or spin_once() without a timeout (see SPIN_SLICE).
        while node.context.ok() and not stopped.done():
            executor.spin_until_future_complete(stopped, timeout_sec=SPIN_SLICE)
    finally:
        # Shut down even when removing the node fails: an EventsExecutor destroyed with a
        # node's callbacks still registered aborts the process.
        try:
            executor.remove_node(node)
        finally:
            executor.shutdown(timeout_sec=SHUTDOWN_GRACE)


def spin_until_shutdown(node: Node, events: bool = False,
                        stopped: Future | None = None) -> None:
    """Spin `node` until rclpy shuts down or `stopped` is done; a clean stop returns.

    With `events`, on rclpy's EventsExecutor where this rclpy has one (it dispatches each
    message from the middleware's event without rebuilding a wait set over every entity);
    otherwise with rclpy.spin. Logs which, on the node's logger, once it spins.
    """
    if events and EventsExecutor is None:
        node.get_logger().info('this rclpy has no EventsExecutor')
    try:
        _spin(node, events, Future() if stopped is None else stopped)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (_rclpy.RCLError, RuntimeError):
        # A signal shuts the context down from rclpy's signal handler. If that lands while
        # the executor builds its wait set, rclpy raises RCLError (ros2/rclpy#398,
        # ros2/ros2cli#854); while it takes or publishes a message, an RCLError or a
        # RuntimeError from pybind11 (seen in our SIGINT-mid-burst test), sometimes a
        # moment before the context reports the shutdown. Once the context is down either
        # is a clean stop; otherwise it is a real error.
        if not _shut_down_within(SHUTDOWN_GRACE):
            raise


def _executor_of(node: Node) -> str:
    return str(node.get_parameter('executor').value) if node.has_parameter('executor') \
        else EXECUTORS[0]


def run(make_node: Callable[[], Node], args: list[str] | None = None,
        stops: StopSignals | None = None) -> None:
    """Run the node `make_node()` makes until SIGINT or SIGTERM, then destroy it cleanly.

    args: the command line (rclpy.init's). stops: the stop-signal handler the script
    installed before its imports (executable.hold_stop_signals), whose signals, if any, stop
    the run before the node is made; None: installed here. The node's `executor`
    parameter, where it has one, chooses what spins it (EXECUTORS; events without one). An
    exception out of make_node() (an invalid configuration, say) is raised after the
    cleanup, unless a stop signal came first. On return SIGINT and SIGTERM are left
    ignored: the process is stopping, and a signal during the interpreter's exit would
    still kill it (Python resets its own handlers to the default ones there).
    """
    if stops is None:
        stops = StopSignals().install()
    node: Node | None = None
    watch: StopOnSignal | None = None
    try:
        if stops.received:
            return
        watch = StopOnSignal()
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        if not stops.received:
            spin_until_shutdown(node, _executor_of(node) == 'events', watch.stopped)
    except Exception:  # noqa: B902
        # After a stop signal, whatever the shut-down context makes rclpy raise (a node
        # made on it, say) is part of the stop.
        if not stops.received:
            raise
    finally:
        try:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            ignore_stop_signals()
            if watch is not None:
                watch.close()
