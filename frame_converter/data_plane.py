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

from collections import Counter
from contextlib import AbstractContextManager, contextmanager, nullcontext
from functools import partial
from typing import Any, Callable, Iterator, NamedTuple, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

from .pipeline import Pipeline

__all__ = ['DataPlane', 'EventStatus', 'PlaneNode', 'RMW_WITH_SERIALIZED_TAKE', 'unavailable']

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
    returns whether to go on; tf(): the /tf publisher or None (not made yet), asked each
    time the pipeline's Stream is taken into use.
    """

    def __init__(self, node: Node, pipeline: Pipeline,
                 inputs: Sequence[tuple[Subscription, Sequence[Publisher]]],
                 fix: Publisher | None, slow: Callable[[int, bytes], None],
                 events: Sequence[tuple[Callable[[EventStatus], None], ...]],
                 failed: Callable[[str], bool],
                 tf: Callable[[], Publisher | None] = lambda: None) -> None:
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
            lambda kind, what, *status: events[kind][what](EventStatus(*status)), failed,
            lambda: _pointer(pub) if (pub := tf()) is not None else 0)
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


class PlaneNode(LifecycleNode):
    """A managed Node whose input subscriptions a DataPlane may carry: the plane's wiring.

    carry_inputs() makes the inputs' subscriptions (raw, without rclpy's event handlers
    when the plane will read the events) or says in one line why every message goes
    through rclpy; start_carrying() starts converting them (in a new DataPlane's thread, or
    in the executor's callbacks), stop_carrying() stops it: the plane's thread ends, the
    executor takes each message and only counts it (`received_while_inactive`), as a
    managed node's inactive state wants. The executor waits only on what the plane does
    not carry. Parameter changes take the plane's hold (`_held`), so that a user's change
    and a fix's origin mirrored from the plane's thread are set one after the other, whole.
    Destroying the node, or one of the inputs, stops the thread before the handles go.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._plane: DataPlane | None = None
        # What a DataPlane is made of (pipeline, publishers, fix), where one can run.
        self._planned: tuple[Any, ...] | None = None
        self._carrying = False
        # Per input: how to subscribe to it, and its events' callbacks.
        self._specs: list[tuple[Any, ...]] = []
        self._events: list[tuple[Callable[[EventStatus], None], ...]] = []
        self._inputs: list[Subscription] = []
        self.received_while_inactive: Counter[str] = Counter()
        super().__init__(*args, **kwargs)

    def add_input(self, msg_type: Any, topic: str, callback: Callable[[bytes], None],
                  qos: Any, overrides: QoSOverridingOptions,
                  events: tuple[Callable[[EventStatus], None], ...]) -> None:
        """Add an input (subscribed by carry_inputs), in the data plane's order.

        callback: what the rclpy path does with one of its messages (CDR bytes); events:
        the callbacks of its incompatible-QoS and incompatible-type events.
        """
        self._specs.append((msg_type, topic, callback, qos, overrides))
        self._events.append(events)

    def carry_inputs(self, wanted: bool, pipeline: Pipeline,
                     publishers: Sequence[Sequence[Publisher]], fix: Publisher | None) -> None:
        """Subscribe to the inputs, to be carried by a DataPlane if `wanted` and it can run.

        pipeline: the node's; publishers: per input, its outputs; fix: the `fix` publisher
        or None. Nothing is converted before start_carrying().
        """
        why = unavailable() if wanted else None
        if wanted and why is None:
            self._planned = (pipeline, publishers, fix)
        self._subscribe(events=self._planned is None)
        if why is not None:
            self.get_logger().warning(f'every message goes through rclpy: {why}')

    def _subscribe(self, events: bool) -> list[Subscription]:
        # The inputs' subscriptions, raw: the callbacks take the CDR bytes, and publish
        # bytes, with no message objects. events: with rclpy's handlers of the events (else
        # none at all: the data plane reads the events itself).
        self._inputs = [self.create_subscription(
            msg_type, topic, partial(self._arrived, msg_type.__name__, callback), qos,
            raw=True, qos_overriding_options=overrides,
            event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self._events[k][0], incompatible_type=self._events[k][1])
            if events else SubscriptionEventCallbacks(use_default_callbacks=False))
            for k, (msg_type, topic, callback, qos, overrides) in enumerate(self._specs)]
        return self._inputs

    def _arrived(self, kind: str, callback: Callable[[bytes], None], data: bytes) -> None:
        # A message the executor took: converted while carrying (under the plane's hold, in
        # case the executor took it as the plane started), else only counted.
        plane = self._plane
        if not self._carrying:
            self.received_while_inactive[kind] += 1
        elif plane is None:
            callback(data)
        else:
            with plane.held():
                callback(data)

    @property
    def input_subscriptions(self) -> tuple[Subscription, ...]:
        """The input subscriptions (ecef/odom, ecef/imu, gnss/fix), whoever carries them."""
        return tuple(self._inputs)

    def tf_publishers(self) -> tuple[Any, Any]:
        """Return the /tf and /tf_static publishers, None until made (here: none).

        The data plane publishes /tf on the first (a node with TF overrides this).
        """
        return None, None

    def start_carrying(self) -> None:
        """Convert the inputs' messages from now on: by a new DataPlane where one can run."""
        self._carrying = True
        if self._planned is not None and self._plane is None:
            pipeline, publishers, fix = self._planned
            try:
                self._plane = DataPlane(
                    self, pipeline, list(zip(self._inputs, publishers)), fix,
                    lambda kind, data: self._specs[kind][2](data), self._events,
                    self._plane_failed, lambda: self.tf_publishers()[0])
            except RuntimeError as exc:   # rcl could not make its wait set
                self._planned = None
                self.get_logger().warning(
                    f'every message goes through rclpy (without QoS events): {exc}')
            else:
                self._plane.start()
        self._wake_executor()

    def stop_carrying(self) -> None:
        """Stop converting: the plane's thread ends, the executor counts what comes."""
        self._carrying = False
        self._stop_plane()
        self._wake_executor()

    def destroy_inputs(self) -> None:
        """Stop carrying the inputs and destroy their subscriptions (a managed cleanup)."""
        self.stop_carrying()
        for sub in self._inputs:
            super().destroy_subscription(sub)
        self._specs, self._events, self._inputs, self._planned = [], [], [], None

    def _stop_plane(self) -> None:
        if self._plane is not None:
            self._plane.stop()
            self._plane = None

    def _plane_failed(self, words: str) -> bool:
        # An rcl error in the data plane's thread: said, unless the context is going down
        # (a stop); the thread goes on while the context is up.
        if self.context.ok():
            self.get_logger().error(f'data plane: {words}')
        return self.context.ok()

    @property
    def subscriptions(self) -> Iterator[Subscription]:
        """The subscriptions an executor waits on: the inputs not carried by the data plane."""
        taken = self._plane.subscriptions if self._plane is not None else ()
        return (s for s in super().subscriptions if s not in taken)

    @property
    def data_plane(self) -> DataPlane | None:
        """The compiled data plane carrying the inputs, or None (data_plane off, or here not)."""
        return self._plane

    def _held(self) -> AbstractContextManager[None]:
        # The control plane's changes of the pipeline, made between two messages.
        return self._plane.held() if self._plane is not None else nullcontext()

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """Set each parameter (rclpy's), between two messages of the data plane."""
        with self._held():
            return super().set_parameters(parameter_list)

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """Set the parameters at once (rclpy's), between two messages of the data plane.

        One lock for a user's change and a fix's origin written into the parameters (from
        the data plane's thread, which holds it): the one set after the other, whole.
        """
        with self._held():
            return super().set_parameters_atomically(parameter_list)

    def destroy_node(self) -> None:
        """Stop the data plane's thread, then destroy the node and its entities."""
        self._stop_plane()
        super().destroy_node()

    def destroy_subscription(self, subscription: Subscription) -> bool:
        """Destroy a subscription; an input's stops the data plane first (said once).

        The other inputs go through the executor from then on (without their QoS events).
        """
        if self._plane is not None and subscription in self._plane.subscriptions:
            self._stop_plane()
            self._planned = None
            self.get_logger().warning(
                f'input {subscription.topic_name} destroyed: the data plane stopped, the '
                'other inputs go through rclpy')
        return bool(super().destroy_subscription(subscription))
