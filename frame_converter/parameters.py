"""The node's parameters: their schema, their declaration and what is said about bad ones.

The schema (PARAMETERS) gives each parameter's default, description, range and read-only
flag; rclpy checks types, ranges and read-only flags against it, the checks across fields
and of allowed words are the settings' (pipeline.settings_from). At start-up, an override
that rclpy refuses ends in one line (ParameterError) saying what the parameter takes, and
an override the node does not declare is warned about, with the closest name it has.
"""

from __future__ import annotations

import difflib
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from . import conversions
from .converter import ALTITUDE_RANGE, ECI_MODELS, LATITUDE_RANGE, LONGITUDE_RANGE, NED_MODES, \
    OUTPUT_FRAMES, TWIST_FRAMES
from .converter import ALTITUDE_REFERENCES, IMU_ACCELERATIONS, IMU_ORIENTATION_REFERENCES, \
    IMU_OUTPUTS
from .pipeline import ORIGINS
from .spinning import EXECUTORS
from .wgs84 import WGS84

__all__ = ['PARAMETERS', 'ParameterError', 'declare_parameters', 'parameter_values',
           'warn_unknown_overrides']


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
    'altitude': (0.0, 'NED/ENU origin: height above altitude_reference (the WGS-84 '
                 'ellipsoid, or mean sea level), metres', _range(*ALTITUDE_RANGE), False, ''),
    'altitude_reference': ('ellipsoid', 'what every geographic height read or written is '
                           'above (altitude, NavSatFix in and out, origin, the services): '
                           'the WGS-84 ellipsoid, or msl (the EGM96 geoid)', None, False,
                           'one of: ' + ', '.join(ALTITUDE_REFERENCES)),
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
    'data_plane': (True, 'take, convert and publish each message in compiled code on rcl, in '
                   "a thread of the node's (false: every message through rclpy's executor)",
                   None, True, ''),
    'autostart': (True, 'configure and activate at start (false: start unconfigured, for '
                  'ros2 lifecycle or a lifecycle manager)', None, True, ''),
    'origin_max_std': (0.0, 'first_fix and ~/reset_origin take only a fix whose horizontal '
                       'standard deviation is at most this, metres (0: any fix)',
                       _range(0.0, 1.0e6), False, ''),
    'fix_output': (False, 'publish fix (NavSatFix) of every converted Odometry', None, True,
                   ''),
    'publish_tf': (False, 'publish TF: /tf_static earth -> ned and -> enu (the origin), '
                   '/tf eci -> earth at each converted Odometry stamp; needs tf2_msgs',
                   None, False, ''),
    'imu_orientation_reference': (
        'enu', 'what a sensor-framed Imu orientation is relative to: the local-level enu or '
        'ned axes at the body (REP 145; those of the origin without an Odometry within '
        'max_odom_age), or ecef', None, False,
        'one of: ' + ', '.join(IMU_ORIENTATION_REFERENCES)),
    'imu_acceleration': (
        'auto', 'what an Imu linear_acceleration holds: auto (a_eb^e when ECEF-framed, the '
        'specific force f_ib^b when sensor-framed, REP 145), specific_force or kinematic',
        None, False, 'one of: ' + ', '.join(IMU_ACCELERATIONS)),
    'imu_outputs': (
        'raw', 'what a sensor-framed Imu outputs carry: raw (the sensor rate and '
        'acceleration) or kinematic (the body rate and acceleration relative to each output '
        'frame, gravity and the Earth rate removed, in sensor axes)', None, False,
        'one of: ' + ', '.join(IMU_OUTPUTS)),
}


TF_UNAVAILABLE = ('publish_tf:=true needs the tf2_msgs package, which cannot be imported here '
                  '(source a ROS install, or build it into the venv with make venv)')


class ParameterError(ValueError):
    """A parameter's start-up value that it cannot take, said in one line."""


def declare_parameters(node: Node) -> None:
    """Declare every parameter of PARAMETERS on `node`, with its descriptor.

    A value given at start-up (-p, a parameter file, parameter_overrides) that rclpy
    refuses, for its type or its range, raises ParameterError naming the parameter, the
    value and what it takes, instead of rclpy's exception.
    """
    for name, (default, description, fp_range, read_only, constraints) in PARAMETERS.items():
        descriptor = ParameterDescriptor(description=description, read_only=read_only,
                                         additional_constraints=constraints)
        if fp_range is not None:
            descriptor.floating_point_range = fp_range
        try:
            node.declare_parameter(name, default, descriptor)
        except (InvalidParameterTypeException, InvalidParameterValueException):
            raise ParameterError(_refusal(name, _overrides(node)[name].value)) from None


def parameter_values(node: Node, changes: list[Parameter] | None = None) -> dict[str, Any]:
    """Return every parameter of PARAMETERS by name: its value, or its value in `changes`.

    Raises ParameterError for an executor the node has none of (read-only: at start-up),
    and for publish_tf true where tf2_msgs cannot be imported.
    """
    values = {name: node.get_parameter(name).value for name in PARAMETERS}
    for param in changes or []:
        if param.name in values:
            values[param.name] = param.value
    if values['executor'] not in EXECUTORS:
        raise ParameterError(_refusal('executor', values['executor']))
    if values['publish_tf'] and conversions.TF_MESSAGE is None:
        raise ParameterError(TF_UNAVAILABLE)
    return values


def warn_unknown_overrides(node: Node) -> list[str]:
    """Warn once on `node`'s logger about each start-up value it has no parameter for.

    Call when the node has declared everything it will (its qos_overrides come with its
    topics). Returns the warnings, one per override, each naming the closest parameter
    the node has.
    """
    declared = list(node.list_parameters([], 0).names)
    warnings = []
    for name, param in _overrides(node).items():
        if node.has_parameter(name):
            continue
        close = difflib.get_close_matches(name, declared, n=1)
        hint = f'did you mean {close[0]}?' if close else \
            f'it has none like it (ros2 param list {node.get_fully_qualified_name()})'
        warnings.append(f'ignoring {name}:={_shown(param.value)}: '
                        f'{node.get_fully_qualified_name()} has no parameter {name}; {hint}')
    for warning in warnings:
        node.get_logger().warning(warning)
    return warnings


def _overrides(node: Node) -> dict[str, Parameter]:
    # rclpy (Jazzy, 7.1) has no public getter of the start-up values. This is the dict
    # its declare_parameter() itself reads: the context's and the node's own --ros-args
    # (-p, --params-file, global and by node name) merged with the constructor's
    # parameter_overrides; the rcl node's get_parameters() would miss the latter.
    overrides: dict[str, Parameter] = node._parameter_overrides
    return overrides


_KINDS = {Parameter.Type.BOOL: 'a boolean', Parameter.Type.INTEGER: 'an integer',
          Parameter.Type.DOUBLE: 'a floating-point number', Parameter.Type.STRING: 'a string',
          Parameter.Type.STRING_ARRAY: 'a list of strings'}


def _kind(value: Any) -> Parameter.Type | None:
    try:
        kind: Parameter.Type = Parameter.Type.from_parameter_value(value)
    except TypeError:
        return None
    return kind


def _kind_name(kind: Parameter.Type | None) -> str:
    return _KINDS.get(kind, 'of another type') if kind is not None else 'of another type'


def _shown(value: Any) -> str:
    # As written after -p name:= or in a parameter file (YAML); strings quoted, so that
    # '5' and 5 read differently.
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return '[' + ', '.join(_shown(v) for v in value) + ']'
    return str(value)


def _refusal(name: str, value: Any) -> str:
    """Return the line refusing `value` for parameter `name`: what it takes, how to write it."""
    default, _, fp_range, _, constraints = PARAMETERS[name]
    wanted, given = _kind(default), _kind(value)
    takes = _kind_name(wanted)
    if fp_range is not None:
        takes += f' from {fp_range[0].from_value!r} to {fp_range[0].to_value!r}'
    if constraints:
        takes += f' ({constraints})'
    line = f'{name}:={_shown(value)}'
    if given != wanted:
        line += f' is {_kind_name(given)}'
    line += f'; {name} takes {takes}'
    # rclpy converts nothing: 52 is an integer and no double, 5 no string.
    if wanted == Parameter.Type.DOUBLE and given == Parameter.Type.INTEGER \
            and abs(value) < 2 ** 53:
        line += f': write {float(value)!r}'
    elif wanted == Parameter.Type.STRING and given != Parameter.Type.STRING:
        line += f": quote it, '{_shown(value)}'"
    elif wanted == Parameter.Type.STRING_ARRAY and given == Parameter.Type.STRING:
        line += f': write [{value}]'
    return line
