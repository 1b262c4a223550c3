"""The frame_converter node: ECEF Odometry and Imu republished in ECI, NED and ENU.

Thin glue: the parameters (`parameters`), topics and their QoS (`qos`), the services and
the diagnostics timer of a managed node (`managed`); every message goes to the node's
`pipeline.Pipeline`, and what it returns is published, by the data plane (`data_plane`) or
here; `spinning` runs it. Run with `ros2 run frame_converter frame_converter`.
"""

from __future__ import annotations

from functools import partial
import sys
import threading
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu, NavSatFix
from std_srvs.srv import Trigger

from .conversions import origin_fix
from .diagnostics import describe, lifecycle_status, Reporter
from .geographic import geographic_services, reexpressed_altitude
from .managed import ManagedNode
from .parameters import declare_parameters, parameter_values, warn_unknown_overrides
from .pipeline import Fed, ORIGIN_KEYS, Pipeline, settings_from
from .qos import imu_input_qos, incompatible_qos_handler, incompatible_type_handler, \
    INPUT_DEPTH, latched_qos, overriding_options, reliable_qos
from .spinning import run, StopSignals
from .tf_output import TfOutput

__all__ = ['FrameConverterNode', 'main']

DIAGNOSTICS_PERIOD = 1.0


class FrameConverterNode(ManagedNode):
    """Subscribe to ecef/odom and ecef/imu; publish eci/*, ned/* and enu/* conversions.

    A managed node (`managed.ManagedNode`): the parameters, /diagnostics and the lifecycle
    services at once; the topics, the ~/reset_origin and geographic services and the
    `pipeline` (a `pipeline.Pipeline`, which every message goes to) made by configure, the
    outputs published while active. `autostart` (true by default) configures and activates
    it as it starts.
    """

    pipeline: Pipeline

    def __init__(self, node_name: str = 'frame_converter', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        declare_parameters(self)
        self._executor_choice = str(parameter_values(self)['executor'])
        # The thread writing a fix's origin into the parameters (0: none).
        self._mirroring_origin = 0
        self._checking = False   # the parameter callbacks added (configure to teardown)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics)
        self.start(bool(self.get_parameter('autostart').value))

    def configure(self) -> None:
        """Check the parameters; make the pipeline, the topics and the services."""
        values = parameter_values(self)
        self.pipeline = Pipeline.from_values(values)
        self._reporter = Reporter(self.get_logger(), self.pipeline)
        # Incompatible-QoS peers seen, per fully resolved topic.
        self.incompatible_qos = self._reporter.incompatible_qos
        overrides = overriding_options()
        self._qos_handler = partial(incompatible_qos_handler, self.get_logger(),
                                    self.incompatible_qos)
        outputs = self.pipeline.outputs
        self._odom_pubs = tuple(self._output(Odometry, f'{o}/odom', overrides) for o in outputs)
        self._imu_pubs = tuple(self._output(Imu, f'{o}/imu', overrides) for o in outputs)
        # The inputs, in the data plane's order (odom, imu, gnss), each callback what the
        # rclpy path does with one of its messages; subscribed once it is known who carries
        # them.
        self._input(Odometry, 'ecef/odom', partial(
            self._on_message, self._odom_pubs, self.pipeline.odometry, 'Odometry'),
            reliable_qos(INPUT_DEPTH), overrides)
        self._input(Imu, 'ecef/imu', partial(
            self._on_message, self._imu_pubs, self.pipeline.imu, 'Imu'), imu_input_qos(),
            overrides)
        self._init_gnss(overrides)
        # Before the parameter callbacks: the subscriptions declare their qos_overrides.
        self.carry_inputs(bool(values['data_plane']), self.pipeline, (
            self._odom_pubs, self._imu_pubs, self._gnss_pubs), self._fix_pub)
        self.create_service(Trigger, '~/reset_origin', self._reset_origin)
        self._geographic = geographic_services(self, self.pipeline)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._checking = True
        self._tf = TfOutput(self)
        warn_unknown_overrides(self)

    def activate(self) -> None:
        """Publish the origin in use and the static transforms, now that they go out."""
        self._tf.refresh(self.pipeline, again=True)
        if not self.pipeline.awaiting_origin:
            self._publish_origin()

    def teardown(self) -> None:
        """Forget the configuration: the parameter callbacks go, the pipeline with its origin."""
        if self._checking:
            self.remove_on_set_parameters_callback(self._check_parameters)
            self.remove_post_set_parameters_callback(self._apply_parameters)
            self._checking = False

    def _input(self, msg_type: Any, topic: str, callback: Any, qos: Any,
               overrides: QoSOverridingOptions) -> None:
        resolved = self.resolve_topic_name(topic)
        self.add_input(msg_type, topic, callback, qos, overrides, (
            self._qos_handler('subscription', resolved),
            incompatible_type_handler(self.get_logger(), resolved)))

    def _output(self, msg_type: Any, topic: str, overrides: QoSOverridingOptions) -> Any:
        return self.create_lifecycle_publisher(
            msg_type, topic, reliable_qos(), qos_overriding_options=overrides,
            event_callbacks=PublisherEventCallbacks(
                incompatible_qos=self._qos_handler('publisher', self.resolve_topic_name(topic))))

    def input_topic(self, kind: str) -> str:
        """Return the resolved name of the input topic of kind 'odom', 'imu' or 'gnss'."""
        return self.resolve_topic_name('gnss/fix' if kind == 'gnss' else f'ecef/{kind}')

    @property
    def fix_publisher(self) -> Any:
        """The publisher of `fix` (NavSatFix of each Odometry), or None with fix_output off."""
        return self._fix_pub

    def output_publishers(self, kind: str) -> tuple[Any, ...]:
        """Return the publishers of kind 'odom', 'imu' or 'gnss', in the order of Fed.outputs."""
        return {'odom': self._odom_pubs, 'imu': self._imu_pubs, 'gnss': self._gnss_pubs}[kind]

    @property
    def executor_choice(self) -> str:
        """What spins the node: 'events' or 'single_threaded' (read-only parameter)."""
        return self._executor_choice

    # --- parameters ---------------------------------------------------------------------

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # rclpy has checked types, ranges and read-only flags; these are the checks across
        # fields and of allowed words, made on the whole would-be configuration.
        try:
            settings_from(parameter_values(self, params))
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        if self._mirroring_origin == threading.get_ident():
            return   # the pipeline's own origin from a fix, already in use
        names = {p.name for p in params}
        with self._held():
            values, before = parameter_values(self), self.pipeline.settings
            self.pipeline.configure(settings_from(values), str(values['origin']),
                                    origin_set=bool(names & set(ORIGIN_KEYS)))
            if 'altitude_reference' in names and 'altitude' not in names:
                # The same origin, its altitude said above the new reference (once).
                altitude, words = reexpressed_altitude(before, self.pipeline.settings)
                self.set_parameters([Parameter('altitude', value=altitude)])
                self.get_logger().info(words)
            self.pipeline.origin_max_std = float(values['origin_max_std'])
            if names & {*ORIGIN_KEYS, 'origin'} and not self.pipeline.awaiting_origin:
                self._publish_origin()
            self.pipeline.publish_tf = bool(values['publish_tf'])
            self._tf.refresh(self.pipeline)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params))

    def _mirror_origin(self, fed: Fed, kind: str, stamp: tuple[int, int]) -> None:
        # The origin a fix became, written into the node's own parameters (one event).
        settings = fed.origin
        assert settings is not None
        self._mirroring_origin = threading.get_ident()
        try:
            result = self.set_parameters_atomically([
                Parameter('latitude', value=settings.latitude),
                Parameter('longitude', value=settings.longitude),
                Parameter('altitude', value=settings.altitude)])
        finally:
            self._mirroring_origin = 0
        if not result.successful:
            self.get_logger().error(f'the origin from a fix is in use, but the parameters '
                                    f'refused it: {result.reason}')
        self.get_logger().info(
            f'NED/ENU origin from the {kind} stamped {stamp[0]}.{stamp[1]:09d}: '
            f'latitude {settings.latitude} deg, longitude {settings.longitude} deg, '
            f'altitude {settings.altitude} m')
        self._publish_origin(stamp)

    def _reset_origin(self, request: Trigger.Request,
                      response: Trigger.Response) -> Trigger.Response:
        with self._held():
            response.success, response.message = self.pipeline.reset_origin()
        if response.success:
            self.get_logger().info('origin reset: ' + response.message)
        return response

    def tf_publishers(self) -> tuple[Any, Any]:
        """Return the /tf and /tf_static publishers (None until publish_tf is first on)."""
        return self._tf.tf, self._tf.tf_static

    # --- messages -----------------------------------------------------------------------

    def _on_message(self, publishers: tuple[Any, ...], feed: Any, kind: str,
                    msg: bytes) -> None:
        # What one message became: `fix`, TF, the origin's parameters and the words for the
        # rest, then its outputs; so that whoever has an output finds the rest done (the data
        # plane's thread runs this for the messages it hands to Python).
        fed = feed(msg)
        if not fed.plain:
            self._publish_rest(fed, kind)
        for publisher, out in zip(publishers, fed.outputs):
            if out is not None:
                publisher.publish(out)

    def _publish_rest(self, fed: Fed, kind: str) -> None:
        if fed.fix is not None and self._fix_pub is not None:
            self._fix_pub.publish(fed.fix)
        if fed.tf:
            self._tf.send(fed.tf)
        if fed.tf_static:
            self._tf.send_static(fed.tf_static)
        if fed.origin is not None:
            self._mirror_origin(fed, kind, divmod(self.pipeline.fix.stamp_ns, 1_000_000_000))
        elif fed.dropped is not None or fed.skipped or fed.refused_origin is not None:
            self._reporter.report(kind, fed)

    # --- GNSS ---------------------------------------------------------------------------

    def _init_gnss(self, overrides: QoSOverridingOptions) -> None:
        # gnss/fix in (sensor data, as ecef/imu), */gnss position-only Odometry and fix out,
        # and origin (transient local: a late subscriber gets the origin in use at once).
        self._gnss_pubs = tuple(self._output(Odometry, f'{o}/gnss', overrides)
                                for o in self.pipeline.outputs)
        self._fix_pub = self._output(NavSatFix, 'fix', overrides) \
            if self.pipeline.settings.fix_output else None
        self._origin_pub = self.create_lifecycle_publisher(NavSatFix, 'origin', latched_qos())
        self._input(NavSatFix, 'gnss/fix', partial(
            self._on_message, self._gnss_pubs, self.pipeline.navsatfix, 'NavSatFix'),
            imu_input_qos(), overrides)
        if not self.pipeline.awaiting_origin:
            self._publish_origin()

    def _publish_origin(self, stamp: tuple[int, int] | None = None) -> None:
        # The origin in use, stamped now or with the fix it came from.
        if stamp is None:
            stamp = self.get_clock().now().seconds_nanoseconds()
        self._origin_pub.publish(origin_fix(self.pipeline.settings, stamp))

    # --- diagnostics --------------------------------------------------------------------

    def diagnostic_status(self, reported: bool = False) -> DiagnosticStatus:
        """Return the state and counters as one DiagnosticStatus, WARN while dropping."""
        name, state = self.get_name(), self.lifecycle_state
        with self._held():
            if state in ('active', 'inactive'):
                return self._reporter.status(name, self.get_fully_qualified_name(), reported,
                                             state, self.received_while_inactive)
        return lifecycle_status(name, self.get_fully_qualified_name(), state,
                                self.received_while_inactive)

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray(status=[self.diagnostic_status(reported=True)])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)


def _announced() -> FrameConverterNode:
    # The node, having said what it converts (before the executor's line).
    node = FrameConverterNode()
    if node.lifecycle_state == 'active':
        node.get_logger().info(describe(node))
    return node


def main(args: list[str] | None = None, stops: StopSignals | None = None) -> int:
    """Run the node until SIGINT or SIGTERM (`stops`: the script's handler); exit status."""
    try:
        run(_announced, args, stops)
    except ValueError as exc:
        # An invalid configuration at start-up (ParameterError among them): say why in
        # one line, and fail.
        print(f'frame_converter: invalid parameters: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
