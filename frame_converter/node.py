"""The frame_converter node: ECEF Odometry and Imu republished in ECI, NED and ENU.

Thin glue: parameters and topics here, message <-> array mapping in `conversions`, the
conversion itself in `converter`. Run with `ros2 run frame_converter frame_converter`
or `ros2 launch frame_converter frame_converter.launch.xml`.
"""

from __future__ import annotations

from collections import Counter
import copy
import math
import sys
import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data, QoSPolicyKind, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu
from rclpy.task import Future
from std_srvs.srv import Trigger

from .converter import ALTITUDE_RANGE, ECI_MODELS, INTERNAL_ERROR, LATITUDE_RANGE, \
    LONGITUDE_RANGE, NED_MODES, OUTPUT_FRAMES, REASONS, TWIST_FRAMES
from .pipeline import Fed, ORIGIN_KEYS, ORIGINS, Pipeline, settings_from
from .wgs84 import WGS84

__all__ = ['FrameConverterNode', 'spin_until_shutdown', 'main']

# A dropped message is warned about at most this often per reason, seconds.
WARN_PERIOD = 5.0
DIAGNOSTICS_PERIOD = 1.0
# How long an executor error may precede the context's shutdown and still be one, s.
SHUTDOWN_GRACE = 1.0
# Queue depths. Inputs: executor stalls of a few tens of milliseconds overflow a depth of 10
# at 400 messages/s (measured: 20-43 lost in 3,200), 100 lost none.
OUTPUT_DEPTH = 10
INPUT_DEPTH = 100
WAITING_FOR_ORIGIN = 'waiting_for_origin'
# The qos_overrides policy, and the value on this node's side, that matches a peer after an
# incompatible-QoS event, per side (a subscription can only ask for less, a publisher offer
# more). Other policies have no override parameter: the peer has to change.
QOS_FIXES = {
    'subscription': {QoSPolicyKind.RELIABILITY: ('reliability', 'best_effort'),
                     QoSPolicyKind.DURABILITY: ('durability', 'volatile')},
    'publisher': {QoSPolicyKind.RELIABILITY: ('reliability', 'reliable'),
                  QoSPolicyKind.DURABILITY: ('durability', 'transient_local')},
}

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


def reliable_qos(depth: int = OUTPUT_DEPTH) -> QoSProfile:
    """Return a fresh reliable profile: depth 10 for the outputs, 100 for ecef/odom.

    Fresh per topic: rclpy writes qos_overrides into the profile object it is given, so a
    shared one (or the module-level qos_profile_sensor_data) would carry one topic's
    override to the next topic, and to other nodes in the process.
    """
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def imu_input_qos() -> QoSProfile:
    """Return a fresh sensor-data profile (REP 2003: best effort) with depth 100, for ecef/imu."""
    profile = copy.copy(qos_profile_sensor_data)
    profile.depth = INPUT_DEPTH
    return profile


def qos_fix(side: str, topic: str, policy: int) -> str:
    """Return the advice for an incompatible `policy` on `topic` (fully resolved).

    side: 'subscription' or 'publisher'. Names the qos_overrides parameter that makes this
    node's side match, where there is one.
    """
    kind = QoSPolicyKind(policy)
    fix = QOS_FIXES[side].get(kind)
    if fix is None:
        return f'the peer has to change its {kind.name} policy'
    name, value = fix
    return f'start the node with -p qos_overrides.{topic}.{side}.{name}:={value}, ' \
        f'or change the peer'


def _range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


# name: (default, description, floating-point range or None, read_only, constraints)
PARAMETERS: dict[str, tuple[Any, str, list[FloatingPointRange] | None, bool, str]] = {
    'origin': ('parameters', 'NED/ENU origin from latitude/longitude/altitude (parameters) '
               'or from the first valid Odometry and after each ~/reset_origin (first_fix)',
               None, False, 'one of: ' + ', '.join(ORIGINS)),
    'latitude': (0.0, 'NED/ENU origin: geodetic latitude (WGS-84), degrees',
                 _range(*LATITUDE_RANGE), False, ''),
    'longitude': (0.0, 'NED/ENU origin: longitude, degrees, positive east',
                  _range(*LONGITUDE_RANGE), False, ''),
    'altitude': (0.0, 'NED/ENU origin: height above the WGS-84 ellipsoid, metres',
                 _range(*ALTITUDE_RANGE), False, ''),
    't0': (0.0, 'time at which ECI and ECEF coincide, seconds, in the clock of the stamps',
           None, False, ''),
    'earth_rate': (WGS84.omega_ie, 'rotation rate of ECEF relative to ECI, rad/s',
                   _range(0.0, 1.0e-3), False, ''),
    'ecef_frame_id': ('earth', 'frame_id of the ECEF inputs (REP 105 earth)', None, False,
                      'non-empty, distinct from the output frame ids'),
    'eci_frame_id': ('eci', 'frame_id of the ECI outputs', None, False, 'non-empty'),
    'ned_frame_id': ('ned', 'frame_id of the NED outputs', None, False, 'non-empty'),
    'enu_frame_id': ('enu', 'frame_id of the ENU outputs', None, False, 'non-empty'),
    'twist_frame': ('child', 'axes of the Odometry twist: child (nav_msgs) or parent (ECEF)',
                    None, False, 'one of: ' + ', '.join(TWIST_FRAMES)),
    'ned_mode': ('fixed', 'NED axes fixed at the origin, or local_level at the body',
                 None, False, 'one of: ' + ', '.join(NED_MODES)),
    'outputs': (['eci', 'ned'], 'frames to publish', None, True,
                'distinct names from: ' + ', '.join(OUTPUT_FRAMES)),
    'max_odom_age': (0.5, 'how far apart in stamp time the Odometry used for an Imu may be, s',
                     _range(0.0, 3600.0), False, ''),
    'quaternion_tolerance': (1e-3, 'largest | |q| - 1 | renormalised; beyond it, dropped',
                             _range(0.0, 0.5), False, ''),
    'eci_model': ('groves', 'ECI frame: groves (eq. 2.145 from t0 at earth_rate) or gcrs '
                  '(IAU 2006/2000A, stamps read as UTC)', None, False,
                  'one of: ' + ', '.join(ECI_MODELS)),
    'dut1': (0.0, 'UT1 - UTC for eci_model gcrs, seconds (IERS Bulletin A)',
             _range(-1.0, 1.0), False, ''),
    'polar_motion_x': (0.0, 'pole x coordinate for eci_model gcrs, arcseconds (IERS)',
                       _range(-2.0, 2.0), False, ''),
    'polar_motion_y': (0.0, 'pole y coordinate for eci_model gcrs, arcseconds (IERS)',
                       _range(-2.0, 2.0), False, ''),
    'executor': ('events', 'what spins the node: events (rclpy.experimental.EventsExecutor, '
                 'a third of the CPU per message) or single_threaded (rclpy.spin)', None, True,
                 'one of: ' + ', '.join(EXECUTORS)),
}


class FrameConverterNode(Node):
    """Subscribe to ecef/odom and ecef/imu; publish eci/*, ned/* and enu/* conversions.

    Parameters, topics, the ~/reset_origin service and the diagnostics timer; every message
    goes to `pipeline` (a `pipeline.Pipeline`), and what it returns is published.
    """

    def __init__(self, node_name: str = 'frame_converter', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        for name, (default, description, fp_range, read_only, constraints) in \
                PARAMETERS.items():
            descriptor = ParameterDescriptor(description=description, read_only=read_only,
                                             additional_constraints=constraints)
            if fp_range is not None:
                descriptor.floating_point_range = fp_range
            self.declare_parameter(name, default, descriptor)
        values = self._parameter_values()
        _check_executor(values)
        self.pipeline = Pipeline.from_values(values)
        self._executor_choice = str(values['executor'])
        self._last_warning: dict[str, float] = {}
        self._drops_since_report = 0
        self._mirroring_origin = False
        # Incompatible-QoS peers seen, per fully resolved topic.
        self.incompatible_qos: Counter[str] = Counter()

        # Durability too, so that every qos_fix() names a parameter that exists.
        overrides = QoSOverridingOptions(policy_kinds=(
            QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY,
            QoSPolicyKind.DURABILITY))
        outputs = self.pipeline.outputs
        self._odom_pubs = tuple(self._output(Odometry, f'{o}/odom', overrides) for o in outputs)
        self._imu_pubs = tuple(self._output(Imu, f'{o}/imu', overrides) for o in outputs)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # Raw: the callbacks take the CDR bytes, and publish bytes, with no message objects.
        self.create_subscription(
            Odometry, 'ecef/odom', self._on_odom, reliable_qos(INPUT_DEPTH), raw=True,
            qos_overriding_options=overrides, event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self._incompatible_qos_handler('subscription', 'ecef/odom')))
        self.create_subscription(
            Imu, 'ecef/imu', self._on_imu, imu_input_qos(), raw=True,
            qos_overriding_options=overrides, event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self._incompatible_qos_handler('subscription', 'ecef/imu')))
        self.create_service(Trigger, '~/reset_origin', self._reset_origin)
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    def _output(self, msg_type: Any, topic: str, overrides: QoSOverridingOptions) -> Any:
        return self.create_publisher(
            msg_type, topic, reliable_qos(), qos_overriding_options=overrides,
            event_callbacks=PublisherEventCallbacks(
                incompatible_qos=self._incompatible_qos_handler('publisher', topic)))

    def _incompatible_qos_handler(self, side: str, name: str) -> Callable[[Any], None]:
        # The resolved name (namespace and remaps applied) is the one qos_overrides uses.
        topic = self.resolve_topic_name(name)

        def handle(event: Any) -> None:
            first = not self.incompatible_qos[topic]
            self.incompatible_qos[topic] += max(int(event.total_count_change), 1)
            if first:
                # Once per topic: a peer that cannot match stays so until it is changed.
                policy = QoSPolicyKind(event.last_policy_kind).name
                peer = 'publisher' if side == 'subscription' else 'subscription'
                self.get_logger().warning(
                    f'{topic}: a {peer} with incompatible QoS ({policy}) was found; no '
                    f'messages flow between them. To match it, '
                    f'{qos_fix(side, topic, event.last_policy_kind)}')
        return handle

    def input_topic(self, kind: str) -> str:
        """Return the resolved name of the input topic of kind 'odom' or 'imu' (remaps applied)."""
        return self.resolve_topic_name(f'ecef/{kind}')

    def output_publishers(self, kind: str) -> tuple[Any, ...]:
        """Return the publishers of kind 'odom' or 'imu', in the order of Fed.outputs."""
        return self._odom_pubs if kind == 'odom' else self._imu_pubs

    @property
    def executor_choice(self) -> str:
        """What spins the node: 'events' or 'single_threaded' (read-only parameter)."""
        return self._executor_choice

    # --- parameters ---------------------------------------------------------------------

    def _parameter_values(self, changes: list[Parameter] | None = None) -> dict[str, Any]:
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        for param in changes or []:
            if param.name in values:
                values[param.name] = param.value
        return values

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # rclpy has checked types, ranges and read-only flags; these are the checks across
        # fields and of allowed words, made on the whole would-be configuration.
        try:
            settings_from(self._parameter_values(params))
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        if self._mirroring_origin:
            return   # the pipeline's own origin from a fix, already in use
        values = self._parameter_values()
        names = {p.name for p in params}
        self.pipeline.configure(settings_from(values), str(values['origin']),
                                origin_set=bool(names & set(ORIGIN_KEYS)))
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params))

    def _mirror_origin(self, fed: Fed, stamp: tuple[int, int]) -> None:
        # The origin a fix became, written into the node's own parameters (one event).
        settings = fed.origin
        assert settings is not None
        self._mirroring_origin = True
        try:
            result = self.set_parameters_atomically([
                Parameter('latitude', value=settings.latitude),
                Parameter('longitude', value=settings.longitude),
                Parameter('altitude', value=settings.altitude)])
        finally:
            self._mirroring_origin = False
        if not result.successful:
            self.get_logger().error(f'the origin from a fix is in use, but the parameters '
                                    f'refused it: {result.reason}')
        self.get_logger().info(
            f'NED/ENU origin from the Odometry stamped {stamp[0]}.{stamp[1]:09d}: '
            f'latitude {settings.latitude} deg, longitude {settings.longitude} deg, '
            f'altitude {settings.altitude} m')

    def _reset_origin(self, request: Trigger.Request,
                      response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.pipeline.reset_origin()
        if response.success:
            self.get_logger().info('origin reset: ' + response.message)
        return response

    # --- messages -----------------------------------------------------------------------

    def _warn_throttled(self, key: str, message: str) -> None:
        # rclpy's own throttling is per call site; this is per reason.
        now = time.monotonic()
        if now - self._last_warning.get(key, -math.inf) >= WARN_PERIOD:
            self._last_warning[key] = now
            self.get_logger().warning(message)

    def _report(self, kind: str, fed: Fed) -> None:
        # Everything but a plain conversion: a drop, outputs skipped or held, the origin.
        pipeline = self.pipeline
        if fed.dropped is not None:
            reason = fed.dropped.reason
            if reason == INTERNAL_ERROR:
                self.get_logger().error(f'{kind} conversion failed: {fed.dropped.detail}')
            self._drops_since_report += 1
            self._warn_throttled(reason, f'dropped an {kind} message ({fed.dropped}); '
                                 f'{pipeline.dropped[reason]} dropped for this reason so far')
        for output in fed.skipped:
            self._warn_throttled(
                f'skipped:{output}', f'no {output}/imu output: no Odometry within '
                f'max_odom_age of the Imu stamp ({pipeline.skipped[output]} so far)')
        if fed.refused_origin is not None:
            self._warn_throttled('origin', f'an Odometry cannot be the origin: '
                                 f'{fed.refused_origin}')

    def _on_odom(self, msg: bytes) -> None:
        fed = self.pipeline.odometry(msg)
        for publisher, out in zip(self._odom_pubs, fed.outputs):
            if out is not None:
                publisher.publish(out)
        if fed.origin is not None:
            fix = self.pipeline.fix.stamp_ns
            self._mirror_origin(fed, divmod(fix, 1_000_000_000))
        elif fed.dropped is not None or fed.refused_origin is not None:
            self._report('Odometry', fed)

    def _on_imu(self, msg: bytes) -> None:
        fed = self.pipeline.imu(msg)
        for publisher, out in zip(self._imu_pubs, fed.outputs):
            if out is not None:
                publisher.publish(out)
        if fed.dropped is not None or fed.skipped:
            self._report('Imu', fed)

    # --- diagnostics --------------------------------------------------------------------

    def diagnostic_status(self) -> DiagnosticStatus:
        """Return the counters as one DiagnosticStatus, WARN while messages are dropped."""
        pipeline = self.pipeline
        status = DiagnosticStatus()
        status.name = f'{self.get_name()}: conversion'
        status.hardware_id = self.get_fully_qualified_name()
        problems = []
        if self._drops_since_report:
            problems.append('dropping messages: ' + ', '.join(
                f'{reason} ({count})' for reason, count in sorted(pipeline.dropped.items())))
        if self.incompatible_qos:
            problems.append('incompatible QoS on ' + ', '.join(sorted(self.incompatible_qos)))
        if problems:
            status.level = DiagnosticStatus.WARN
            status.message = '; '.join(problems)
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'converting'
        if pipeline.awaiting_origin:
            status.message += '; NED/ENU waiting for the first valid Odometry (origin)'
        values = [(f'received {k}', v) for k, v in sorted(pipeline.received.items())]
        values += [(f'published {k}', v) for k, v in sorted(pipeline.published.items())]
        values += [(f'dropped {k}', pipeline.dropped[k]) for k in [*REASONS, INTERNAL_ERROR]]
        values += [(f'imu without odometry {k}', v)
                   for k, v in sorted(pipeline.skipped.items())]
        values += [(f'{WAITING_FOR_ORIGIN} {k}', v)
                   for k, v in sorted(pipeline.waiting_for_origin.items())]
        values += [(f'incompatible qos {k}', v) for k, v in sorted(self.incompatible_qos.items())]
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values]
        return status

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [self.diagnostic_status()]
        self._drops_since_report = 0
        self._diagnostics.publish(array)


def _check_executor(values: dict[str, Any]) -> None:
    if values['executor'] not in EXECUTORS:
        raise ValueError(f'executor must be one of {EXECUTORS}, got {values["executor"]!r}')


def _shut_down_within(seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while rclpy.ok():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def _spin(node: Node, events: bool) -> None:
    if not events or EventsExecutor is None:
        single = SingleThreadedExecutor(context=node.context)
        try:
            rclpy.spin(node, single)
        finally:
            single.shutdown()
        return
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    never: Future = Future()
    try:
        # Never spin() or spin_once() without a timeout (see SPIN_SLICE).
        while node.context.ok():
            executor.spin_until_future_complete(never, timeout_sec=SPIN_SLICE)
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=SHUTDOWN_GRACE)


def spin_until_shutdown(node: Node, events: bool = False) -> None:
    """Spin `node` until SIGINT or SIGTERM shuts rclpy down; a clean stop returns.

    With `events`, on rclpy's EventsExecutor where this rclpy has one (it dispatches each
    message from the middleware's event without rebuilding a wait set over every entity);
    otherwise with rclpy.spin.
    """
    try:
        _spin(node, events)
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


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the process exit status."""
    rclpy.init(args=args)
    node: FrameConverterNode | None = None
    status = 0
    try:
        node = FrameConverterNode()
        events = node.executor_choice == 'events'
        if events and EventsExecutor is None:
            node.get_logger().info('this rclpy has no EventsExecutor: spinning with rclpy.spin')
        node.get_logger().info('converting; spinning with ' + (
            'the EventsExecutor' if events and EventsExecutor is not None else 'rclpy.spin'))
        spin_until_shutdown(node, events)
    except ValueError as exc:
        # An invalid configuration at start-up: say why, and fail.
        print(f'frame_converter: invalid parameters: {exc}', file=sys.stderr)
        status = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
