"""The node's message path below rclpy: where it can run, and its control from Python.

`DataPlane` runs `_plane.Plane`, the compiled thread that takes each input message through
rcl, decides it with the pipeline's compiled Stream and publishes its outputs through rcl,
without the interpreter. The node keeps rclpy's subscriptions and publishers (names after
remaps, QoS and qos_overrides); the executor no longer waits on the inputs, whose
subscriptions have no rclpy event handlers: the thread reads their incompatible-QoS and
incompatible-type events itself (`events`). Python sees a message only where the
decision is not a plain conversion (`slow`), and changes the configuration between two
messages (`held`). `unavailable()` says why it cannot run here.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Callable, Iterator, NamedTuple, Sequence

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

from .pipeline import Pipeline

__all__ = ['DataPlane', 'EventStatus', 'RMW_WITH_SERIALIZED_TAKE', 'unavailable']

try:
    from . import _plane
    _WHY_NOT = ''
except ImportError as exc:   # not built (no rcl headers at build time), or no librcl here
    _WHY_NOT = f'the compiled data plane cannot be loaded ({exc})'

# The rmw implementations whose serialized take and publish rcl passes through (rmw's
# rmw_take_serialized_message / rmw_publish_serialized_message).
RMW_WITH_SERIALIZED_TAKE = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp',
                            'rmw_cyclonedds_cpp', 'rmw_connextdds', 'rmw_zenoh_cpp')


def unavailable() -> str | None:
    """Return why the data plane cannot run in this process, or None where it can."""
    if _WHY_NOT:
        return _WHY_NOT
    rmw = _plane.rmw_implementation()
    if rmw not in RMW_WITH_SERIALIZED_TAKE:
        return f'{rmw} is not an rmw known to take and publish serialized messages'
    return None


class EventStatus(NamedTuple):
    """An input's event: rmw_requested_qos_incompatible_event_status_t's fields.

    The fields of rclpy's QoSRequestedIncompatibleQoSInfo and IncompatibleTypeInfo (which
    has the first two), for the same callbacks.
    """

    total_count: int
    total_count_change: int
    last_policy_kind: int


def _pointer(entity: Subscription | Publisher) -> int:
    # The rcl entity behind rclpy's handle (rcl_subscription_t*, rcl_publisher_t*).
    return int(entity.handle.pointer)


class DataPlane:
    """The compiled thread that carries `node`'s input messages, and its control.

    inputs: per kind (Odometry, Imu, NavSatFix) its rclpy subscription and its publishers,
    in the order of pipeline.outputs (subscriptions made without rclpy event handlers); fix:
    the `fix` publisher or None; slow(kind, data): the rclpy path for one message (kind 0
    odom, 1 imu, 2 gnss); events[kind]: the callbacks of an input's incompatible-QoS and
    incompatible-type events, in that order; failed(words): an rcl error in the thread,
    returns whether to go on.
    """

    def __init__(self, node: Node, pipeline: Pipeline,
                 inputs: Sequence[tuple[Subscription, Sequence[Publisher]]],
                 fix: Publisher | None, slow: Callable[[int, bytes], None],
                 events: Sequence[tuple[Callable[[EventStatus], None], ...]],
                 failed: Callable[[str], bool]) -> None:
        if _WHY_NOT:
            raise RuntimeError(_WHY_NOT)
        self._pipeline = pipeline
        self.subscriptions = tuple(sub for sub, _ in inputs)
        context: Any = node.context.handle   # rclpy's Context handle: rcl_context_t*
        self._plane = _plane.Plane(
            int(context.pointer),
            tuple((_pointer(sub), tuple(_pointer(p) for p in pubs)) for sub, pubs in inputs),
            _pointer(fix) if fix is not None else 0, slow,
            lambda: pipeline.direct_stream,
            lambda kind, what, *status: events[kind][what](EventStatus(*status)), failed)
        # A shutdown of the context, whoever makes it, ends the thread (it also sees the
        # context invalid within one wait). Not joined there: rclpy runs these callbacks
        # under the context's lock, which the thread's failed() may be waiting for.
        # (A bound method of this object: rclpy keeps it weakly.)
        node.context.on_shutdown(self._shut_down)

    def _shut_down(self) -> None:
        self._plane.request_stop()

    def start(self) -> None:
        """Start the thread: the inputs' messages (queued until then) are carried from now."""
        self._plane.start()

    @contextmanager
    def held(self) -> Iterator[None]:
        """Hold the messages while the block changes the pipeline; then decide by its state."""
        self._plane.hold()
        try:
            yield
        finally:
            self._plane.release(self._pipeline.direct_stream)

    @property
    def messages(self) -> tuple[int, int]:
        """(messages carried in compiled code, messages handed to Python) so far."""
        return self._plane.fast_messages, self._plane.slow_messages

    @property
    def running(self) -> bool:
        """Whether the thread runs: started, not stopped, and its context not shut down."""
        return bool(self._plane.running)

    @property
    def errors(self) -> int:
        """The rcl errors the thread met (said at most once a second)."""
        return int(self._plane.errors)

    def stop(self) -> None:
        """Stop the thread and wait for it (before the subscriptions are destroyed).

        From the thread itself (a slow message's Python), it ends after that message.
        """
        self._plane.stop()
