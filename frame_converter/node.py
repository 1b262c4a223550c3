"""The frame_converter node: ECEF Odometry and Imu republished in ECI, NED and ENU.

Thin glue: parameters and topics here, message <-> array mapping in `conversions`, the
conversion itself in `converter`. Run with `ros2 run frame_converter frame_converter`
or `ros2 launch frame_converter frame_converter.launch.xml`.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from functools import partial
import math
import sys
import time
from typing import Any, Callable, Iterable, TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from .conversions import Incoming, LatestFix, read_imu, read_odometry, serialized_path, \
    write_imu, write_odometry
from .converter import ConversionError, convert_imu_buffer, convert_odometry_buffer, \
    Fix, OUTPUT_BITS, OUTPUT_ROWS, REASONS, Settings
from ._core import ECEF_FRAMED, Serialized
from .parameters import declare_parameters, ORIGINS, parameter_values, \
    warn_unknown_overrides
from .qos import imu_input_qos, incompatible_qos_handler, INPUT_DEPTH, overriding_options, \
    reliable_qos
from .spinning import EXECUTORS, run
from .wgs84 import ecef2geodetic

__all__ = ['FrameConverterNode', 'NodeConfig', 'main']

# A dropped message is warned about at most this often per reason, seconds.
WARN_PERIOD = 5.0
DIAGNOSTICS_PERIOD = 1.0
INTERNAL_ERROR = 'internal_error'
WAITING_FOR_ORIGIN = 'waiting_for_origin'
# The outputs whose origin first_fix mode waits for; ECI has none.
LOCAL_OUTPUTS = ('ned', 'enu')
_ORIGIN_KEYS = ('latitude', 'longitude', 'altitude')
T = TypeVar('T')

_FRAME_KEYS = {'eci': 'eci_frame_id', 'ned': 'ned_frame_id', 'enu': 'enu_frame_id'}


@dataclass(frozen=True)
class NodeConfig:
    """Everything one message's conversion reads, replaced whole on a parameter change."""

    settings: Settings
    ecef_frame_id: str
    frame_ids: dict[str, str]
    origin: str = 'parameters'
    executor: str = 'events'
    # The one-call conversion of CDR bytes with this configuration (None: none can be had).
    serialized: Serialized | None = field(default=None, compare=False, repr=False)

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> NodeConfig:
        """Build from parameter values; raise ValueError with the reason if they don't fit."""
        frame_ids = {out: str(values[key]) for out, key in _FRAME_KEYS.items()}
        ecef = str(values['ecef_frame_id'])
        names = [ecef, *frame_ids.values()]
        if not all(names):
            raise ValueError('frame ids must not be empty')
        if len(set(names)) != len(names):
            raise ValueError(f'frame ids must be distinct, got {names}')
        if values['origin'] not in ORIGINS:
            raise ValueError(f'origin must be one of {ORIGINS}, got {values["origin"]!r}')
        if values['executor'] not in EXECUTORS:
            raise ValueError(f'executor must be one of {EXECUTORS}, '
                             f'got {values["executor"]!r}')
        settings = Settings(
            latitude=float(values['latitude']), longitude=float(values['longitude']),
            altitude=float(values['altitude']), t0=float(values['t0']),
            earth_rate=float(values['earth_rate']), twist_frame=str(values['twist_frame']),
            ned_mode=str(values['ned_mode']), outputs=tuple(values['outputs']),
            max_odom_age=float(values['max_odom_age']),
            quaternion_tolerance=float(values['quaternion_tolerance']),
            eci_model=str(values['eci_model']), dut1=float(values['dut1']),
            polar_motion_x=float(values['polar_motion_x']),
            polar_motion_y=float(values['polar_motion_y']))
        return cls(settings=settings, ecef_frame_id=ecef, frame_ids=frame_ids,
                   origin=str(values['origin']), executor=str(values['executor']),
                   serialized=serialized_path(settings, ecef, frame_ids))


class FrameConverterNode(Node):
    """Subscribe to ecef/odom and ecef/imu; publish eci/*, ned/* and enu/* conversions."""

    def __init__(self, node_name: str = 'frame_converter', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        declare_parameters(self)
        self._config = NodeConfig.from_values(parameter_values(self))

        self.received: Counter[str] = Counter()
        self.published: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.skipped: Counter[str] = Counter()
        self._drops_since_report = 0
        self._last_warning: dict[str, float] = {}
        # The latest converted Odometry, for the Imus: written by either path.
        self._latest = LatestFix()
        # first_fix: NED/ENU outputs wait for a valid Odometry to become the origin.
        self._awaiting_origin = self._config.origin == 'first_fix'
        self._setting_origin = False
        self.waiting_for_origin: Counter[str] = Counter()
        # Incompatible-QoS peers seen, per fully resolved topic.
        self.incompatible_qos: Counter[str] = Counter()

        overrides = overriding_options()
        self._qos_handler = partial(incompatible_qos_handler, self.get_logger(),
                                    self.incompatible_qos)
        outputs = self._config.settings.outputs
        # One output message per topic, refilled for each input (publish() serialises).
        self._odom_out = {o: Odometry() for o in outputs}
        self._imu_out = {o: Imu() for o in outputs}
        self._odom_pubs = {o: self._output(Odometry, f'{o}/odom', overrides) for o in outputs}
        self._imu_pubs = {o: self._output(Imu, f'{o}/imu', overrides) for o in outputs}
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # Raw: the callbacks take the CDR bytes, and publish bytes, with no message objects.
        self.create_subscription(
            Odometry, 'ecef/odom', self._on_odom, reliable_qos(INPUT_DEPTH), raw=True,
            qos_overriding_options=overrides, event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self._qos_handler(
                    'subscription', self.resolve_topic_name('ecef/odom'))))
        self.create_subscription(
            Imu, 'ecef/imu', self._on_imu, imu_input_qos(), raw=True,
            qos_overriding_options=overrides, event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=self._qos_handler(
                    'subscription', self.resolve_topic_name('ecef/imu'))))
        self.create_service(Trigger, '~/reset_origin', self._reset_origin)
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        warn_unknown_overrides(self)

    def _output(self, msg_type: Any, topic: str, overrides: QoSOverridingOptions) -> Any:
        return self.create_publisher(
            msg_type, topic, reliable_qos(), qos_overriding_options=overrides,
            event_callbacks=PublisherEventCallbacks(
                incompatible_qos=self._qos_handler('publisher', self.resolve_topic_name(topic))))

    @property
    def config(self) -> NodeConfig:
        """The configuration the next message will be converted with."""
        return self._config

    # --- parameters ---------------------------------------------------------------------

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # rclpy has checked types, ranges and read-only flags; these are the checks across
        # fields and of allowed words, made on the whole would-be configuration.
        try:
            NodeConfig.from_values(parameter_values(self, params))
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        # One assignment: a message is converted with the old configuration or the new one,
        # never a mix (the executor runs callbacks one at a time).
        self._config = NodeConfig.from_values(parameter_values(self))
        if self._setting_origin:
            return   # the node's own origin from a fix, logged by _adopt_origin
        names = {p.name for p in params}
        if names & set(_ORIGIN_KEYS):
            self._awaiting_origin = False   # set by hand: wins until the next reset
        if 'origin' in names:
            self._awaiting_origin = self._config.origin == 'first_fix'
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params))

    # --- the origin from a fix ----------------------------------------------------------

    def _reset_origin(self, request: Trigger.Request,
                      response: Trigger.Response) -> Trigger.Response:
        if self._config.origin != 'first_fix':
            response.success = False
            response.message = (
                "origin is 'parameters': the NED/ENU origin is latitude, longitude and "
                'altitude; start with origin:=first_fix to take it from a fix')
            return response
        self._awaiting_origin = True
        response.success = True
        response.message = 'the next valid Odometry becomes the NED/ENU origin'
        self.get_logger().info('origin reset: ' + response.message)
        return response

    def _origin_candidate(self, position: Any) -> NodeConfig | None:
        """Return the configuration with the fix's geodetic position as origin, or None.

        None where the position cannot be one (non-finite, near the Earth's centre); a
        message that does not convert is refused later, by its conversion.
        """
        try:
            lat, lon, h = ecef2geodetic(position)
            values = parameter_values(self)
            values.update(latitude=math.degrees(float(lat)),
                          longitude=math.degrees(float(lon)), altitude=float(h))
            return NodeConfig.from_values(values)
        except ValueError:
            return None

    def _adopt_origin(self, candidate: NodeConfig, stamp: tuple[int, int]) -> bool:
        """Make `candidate`'s origin the node's, through its own parameters; True if done."""
        settings = candidate.settings
        self._setting_origin = True
        try:
            # Atomically: one parameter event, and no configuration with half an origin.
            result = self.set_parameters_atomically([
                Parameter('latitude', value=settings.latitude),
                Parameter('longitude', value=settings.longitude),
                Parameter('altitude', value=settings.altitude)])
        finally:
            self._setting_origin = False
        if not result.successful:
            self._warn_throttled('origin', f'an Odometry at latitude {settings.latitude}, '
                                 f'longitude {settings.longitude}, altitude '
                                 f'{settings.altitude} m cannot be the origin: '
                                 f'{result.reason}')
            return False
        self._config = candidate
        self._awaiting_origin = False
        self.get_logger().info(
            f'NED/ENU origin from the Odometry stamped {stamp[0]}.{stamp[1]:09d}: '
            f'latitude {settings.latitude} deg, longitude {settings.longitude} deg, '
            f'altitude {settings.altitude} m')
        return True

    def _hold_local(self, kind: str,
                    messages: list[tuple[str, T]]) -> list[tuple[str, T]]:
        # Waiting for the origin: NED/ENU outputs are not published, only counted.
        kept = []
        for output, out_msg in messages:
            if output in LOCAL_OUTPUTS:
                self.waiting_for_origin[f'{output}/{kind}'] += 1
            else:
                kept.append((output, out_msg))
        return kept

    # --- messages -----------------------------------------------------------------------

    def _warn_throttled(self, key: str, message: str) -> None:
        # rclpy's own throttling is per call site; this is per reason.
        now = time.monotonic()
        if now - self._last_warning.get(key, -math.inf) >= WARN_PERIOD:
            self._last_warning[key] = now
            self.get_logger().warning(message)

    def _drop(self, kind: str, reason: str, detail: str) -> None:
        self.dropped[reason] += 1
        self._drops_since_report += 1
        self._warn_throttled(reason, f'dropped an {kind} message ({reason}: {detail}); '
                             f'{self.dropped[reason]} dropped for this reason so far')

    def _skip(self, output: str) -> None:
        self.skipped[output] += 1
        self._warn_throttled(
            f'skipped:{output}', f'no {output}/imu output: no Odometry within max_odom_age '
            f'of the Imu stamp ({self.skipped[output]} so far)')

    def _guarded(self, kind: str, convert: Callable[[Any, NodeConfig], T],
                 msg: Any, config: NodeConfig | None = None) -> T | None:
        # A callback must never take the node down: every failure becomes a counted drop.
        try:
            return convert(msg, self._config if config is None else config)
        except ConversionError as exc:
            self._drop(kind, exc.reason, exc.detail)
        except Exception as exc:  # noqa: B902
            self.get_logger().error(f'{kind} conversion failed: {exc!r}')
            self._drop(kind, INTERNAL_ERROR, repr(exc))
        return None

    def _publish(self, publishers: dict[str, Any], kind: str,
                 messages: Iterable[tuple[str, Any]]) -> None:
        for output, out_msg in messages:
            publishers[output].publish(out_msg)
            self.published[f'{output}/{kind}'] += 1

    def _publish_present(self, outputs: tuple[bytes | None, ...]) -> None:
        # An Imu's outputs from the compiled call: None where it needs a fix and has none.
        messages = []
        for output, data in zip(self._config.settings.outputs, outputs):
            if data is None:
                self._skip(output)
            else:
                messages.append((output, data))
        self._publish(self._imu_pubs, 'imu', messages)

    def _convert_odom(self, msg: Incoming,
                      config: NodeConfig) -> tuple[list[tuple[str, Any]], Fix]:
        if msg.frame_id != config.ecef_frame_id:
            raise ConversionError('wrong_frame_id', f'header.frame_id '
                                  f'{msg.frame_id!r} is not {config.ecef_frame_id!r}')
        if not msg.child_frame_id or msg.child_frame_id == msg.frame_id:
            raise ConversionError('wrong_frame_id',
                                  f'child_frame_id {msg.child_frame_id!r} names no body')
        rows, fix = convert_odometry_buffer(config.settings, _stamp(msg), msg.numbers,
                                            bool(msg.flags & 1), bool(msg.flags & 2))
        return [(o, write_odometry(msg, rows[OUTPUT_ROWS[o]], config.frame_ids[o],
                                   self._odom_out[o]))
                for o in config.settings.outputs], fix

    def _on_odom(self, msg: Odometry | bytes) -> None:
        self.received['odom'] += 1
        fast = self._config.serialized
        if fast is not None and not self._awaiting_origin and type(msg) is bytes:
            outputs = _fast(fast.odometry, msg, self._latest)
            if outputs is not None:
                self._publish(self._odom_pubs, 'odom',
                              zip(self._config.settings.outputs, outputs))
                return
        # Objects, and bytes with anything to say: read, checked and converted step by step.
        incoming = self._guarded('Odometry', _read_odometry, msg)
        if incoming is None:
            return
        # Waiting for the origin, the message is converted with its own position as the
        # origin (NED zero); only if it converts does that origin become the node's.
        candidate = self._origin_candidate(incoming.numbers[:3]) \
            if self._awaiting_origin else None
        done = self._guarded('Odometry', self._convert_odom, incoming, candidate)
        if done is None:
            return
        messages, fix = done
        self._latest.store(fix.packed[0], fix.packed[1], incoming.stamp_ns)
        if self._awaiting_origin and (candidate is None
                                      or not self._adopt_origin(candidate, _stamp(incoming))):
            messages = self._hold_local('odom', messages)
        self._publish(self._odom_pubs, 'odom', messages)

    def _convert_imu(self, msg: Incoming,
                     config: NodeConfig) -> tuple[list[tuple[str, Any]], list[str]]:
        frame_id = msg.frame_id
        if not frame_id:
            raise ConversionError('wrong_frame_id', 'header.frame_id is empty')
        ecef_framed = frame_id == config.ecef_frame_id
        stamp = _stamp(msg)
        latest = self._latest
        fix = latest if latest.valid and abs(msg.stamp_ns - latest.stamp_ns) \
            <= config.settings.max_odom_age * 1e9 else None
        flags = msg.flags | (ECEF_FRAMED if ecef_framed else 0)
        rows, missing = convert_imu_buffer(config.settings, stamp, msg.numbers, flags, fix)
        return [(o, write_imu(msg, rows[OUTPUT_ROWS[o]],
                              config.frame_ids[o] if ecef_framed else frame_id,
                              self._imu_out[o]))
                for o in config.settings.outputs if not missing & OUTPUT_BITS[o]], \
            [o for o in config.settings.outputs if missing & OUTPUT_BITS[o]]

    def _on_imu(self, msg: Imu | bytes) -> None:
        self.received['imu'] += 1
        fast = self._config.serialized
        if fast is not None and not self._awaiting_origin and type(msg) is bytes:
            outputs = _fast(fast.imu, msg, self._latest)
            if outputs is not None:
                self._publish_present(outputs)
                return
        incoming = self._guarded('Imu', _read_imu, msg)
        if incoming is None:
            return
        done = self._guarded('Imu', self._convert_imu, incoming)
        if done is None:
            return
        messages, missing = done
        for output in missing:
            self._skip(output)
        if self._awaiting_origin:   # an Imu never sets the origin
            messages = self._hold_local('imu', messages)
        self._publish(self._imu_pubs, 'imu', messages)

    # --- diagnostics --------------------------------------------------------------------

    def diagnostic_status(self) -> DiagnosticStatus:
        """Return the counters as one DiagnosticStatus, WARN while messages are dropped."""
        status = DiagnosticStatus()
        status.name = f'{self.get_name()}: conversion'
        status.hardware_id = self.get_fully_qualified_name()
        problems = []
        if self._drops_since_report:
            problems.append('dropping messages: ' + ', '.join(
                f'{reason} ({count})' for reason, count in sorted(self.dropped.items())))
        if self.incompatible_qos:
            problems.append('incompatible QoS on ' + ', '.join(sorted(self.incompatible_qos)))
        if problems:
            status.level = DiagnosticStatus.WARN
            status.message = '; '.join(problems)
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'converting'
        if self._awaiting_origin:
            status.message += '; NED/ENU waiting for the first valid Odometry (origin)'
        values = [(f'received {k}', v) for k, v in sorted(self.received.items())]
        values += [(f'published {k}', v) for k, v in sorted(self.published.items())]
        values += [(f'dropped {k}', self.dropped[k]) for k in [*REASONS, INTERNAL_ERROR]]
        values += [(f'imu without odometry {k}', v) for k, v in sorted(self.skipped.items())]
        values += [(f'{WAITING_FOR_ORIGIN} {k}', v)
                   for k, v in sorted(self.waiting_for_origin.items())]
        values += [(f'incompatible qos {k}', v) for k, v in sorted(self.incompatible_qos.items())]
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values]
        return status

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [self.diagnostic_status()]
        self._drops_since_report = 0
        self._diagnostics.publish(array)


def _fast(convert: Callable[[bytes, LatestFix], T | None], msg: bytes,
          latest: LatestFix) -> T | None:
    # The one compiled call; whatever it raises (a MemoryError making the outputs) sends
    # the message down the checked path, which counts it.
    try:
        return convert(msg, latest)
    except Exception:  # noqa: B902
        return None


def _stamp(msg: Incoming) -> tuple[int, int]:
    """(sec, nanosec) of a message's header stamp, refusing nanosec >= 1e9."""
    if not 0 <= msg.nanosec < 1_000_000_000:
        raise ConversionError('bad_stamp', f'nanosec {msg.nanosec} is outside [0, 1e9)')
    return msg.sec, msg.nanosec


def _read_odometry(msg: Odometry | bytes, config: NodeConfig) -> Incoming:
    return read_odometry(msg)


def _read_imu(msg: Imu | bytes, config: NodeConfig) -> Incoming:
    return read_imu(msg)


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; return the process exit status."""
    try:
        run(FrameConverterNode, args)
    except ValueError as exc:
        # An invalid configuration at start-up (ParameterError among them): say why in
        # one line, and fail.
        print(f'frame_converter: invalid parameters: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
