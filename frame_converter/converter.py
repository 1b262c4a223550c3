"""One vehicle state, converted from ECEF to the ECI, NED and ENU outputs, covariances included.

The conversion's settings and its words, on plain arrays (no rclpy, no message types).
Every message is decided by one compiled call (`_pipeline.Stream`, built by
`Settings.stream`): converted, or dropped with a reason code, which `refusal` puts into
words. `pipeline.Pipeline` feeds it messages; `convert_odometry` and `convert_imu` feed it
the dataclasses below, for library users and tests.

Conventions. The Odometry pose is r_eb^e and q_b^e; its twist is resolved in the child
(body) axes or, with twist_frame 'parent', in ECEF axes. A pose covariance is resolved in
the parent frame's axes, position first, then small rotations about the parent's x, y, z
(REP 103 / nav_msgs). Covariances are 6x6 (Odometry) or 3x3 (Imu) arrays; None stands for a
field the sender marked as not provided (element 0 = -1), which is passed through untouched.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from . import _cdr, _pipeline, _state
from ._arrays import FloatArray
from ._state import Fix
from .frames import split_seconds
from .gcrs import EarthOrientation, ERA_RATE, GcrsClock
from .geoid import ellipsoid2msl, grid as geoid_grid, msl2ellipsoid
from .wgs84 import MIN_GEOCENTRIC_RADIUS, NEAR_CENTRE, WGS84

__all__ = ['TWIST_FRAMES', 'ECI_MODELS', 'NED_MODES', 'ALTITUDE_REFERENCES', 'OUTPUT_FRAMES',
           'OUTPUT_BITS',
           'OUTPUT_ROWS', 'LATITUDE_RANGE', 'LONGITUDE_RANGE', 'ALTITUDE_RANGE', 'REASONS',
           'INTERNAL_ERROR', 'ConversionError', 'Settings',
           'OdometryState', 'ImuState', 'Fix', 'refusal', 'convert_odometry', 'convert_imu',
           'ODOM_FIELDS', 'IMU_FIELDS', 'NAVSATFIX_FIELDS', 'IMU_ORIENTATION_REFERENCES',
           'IMU_ACCELERATIONS', 'IMU_OUTPUTS']

TWIST_FRAMES = ('child', 'parent')
ECI_MODELS = ('groves', 'gcrs')
NED_MODES = ('fixed', 'local_level')
# What every geographic height read or written is above: the WGS-84 ellipsoid, or mean sea
# level (the EGM96 geoid, frame_converter.geoid).
ALTITUDE_REFERENCES = ('ellipsoid', 'msl')
OUTPUT_FRAMES = ('eci', 'ned', 'enu')
# What a sensor-framed Imu's orientation is relative to (REP 145: the local-level ENU or NED
# axes at the body; ecef the reading of an ECEF-framed one), and the core's code of each.
IMU_ORIENTATION_REFERENCES = ('enu', 'ned', 'ecef')
_IMU_REF_CODES = {'enu': _pipeline.IMU_REF_ENU, 'ned': _pipeline.IMU_REF_NED,
                  'ecef': _pipeline.IMU_REF_ECEF}
# What an Imu's linear_acceleration holds (auto: a_eb^e ECEF-framed, the specific force
# f_ib^b sensor-framed, REP 145), and what a sensor-framed Imu's outputs carry (raw: the
# sensor's rate and acceleration; kinematic: the body's relative to each output's frame).
IMU_ACCELERATIONS = ('auto', 'specific_force', 'kinematic')
IMU_OUTPUTS = ('raw', 'kinematic')
_IMU_ACCEL_CODES = {'auto': _pipeline.IMU_ACCEL_AUTO,
                    'specific_force': _pipeline.IMU_ACCEL_SPECIFIC_FORCE,
                    'kinematic': _pipeline.IMU_ACCEL_KINEMATIC}
_IMU_OUTPUTS_CODES = {'raw': _pipeline.IMU_OUTPUTS_RAW,
                      'kinematic': _pipeline.IMU_OUTPUTS_KINEMATIC}
# Each output's bit in the core's mask and its row in the core's output buffers.
OUTPUT_BITS = {'eci': _pipeline.ECI, 'ned': _pipeline.NED, 'enu': _pipeline.ENU}
OUTPUT_ROWS = {'eci': 0, 'ned': 1, 'enu': 2}
# The ranges of the origin's latitude, longitude (degrees) and altitude (metres above the
# ellipsoid), which the node's parameters declare.
LATITUDE_RANGE = (-90.0, 90.0)
LONGITUDE_RANGE = (-180.0, 180.0)
ALTITUDE_RANGE = (-1.0e4, 1.0e8)
# The stamps' seconds the compiled path takes in 64-bit integers with t0 subtracted.
T0_LIMIT = 2 ** 62

# Why a message is dropped; each is counted under its name in /diagnostics.
REASONS = {
    'non_finite': 'a NaN or infinite value',
    'bad_quaternion': "a non-unit orientation quaternion (an Odometry's all-zero one too; "
                      "an Imu's all-zero one is none)",
    'wrong_frame_id': 'a header.frame_id or child_frame_id that does not fit',
    'bad_stamp': 'a header stamp with nanosec outside [0, 1e9)',
    'degenerate_position': 'a position where the local-level NED frame is undefined',
    'non_finite_result': 'finite input whose conversion overflows',
    'malformed': 'serialized bytes that hold no such message (truncated or corrupted)',
    'no_fix': 'a NavSatFix whose status is STATUS_NO_FIX',
    'out_of_range': 'a NavSatFix latitude, longitude or height out of its range',
    'bad_covariance': 'a NavSatFix covariance type that is none, a negative variance or a '
                      'non-symmetric KNOWN covariance',
    'no_orientation': 'a sensor-framed Imu without orientation for imu_outputs kinematic',
}
# An exception in a conversion: counted, never raised out of a callback.
INTERNAL_ERROR = 'internal_error'


class ConversionError(ValueError):
    """A message that cannot be converted; `reason` is one of REASONS."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


def _check_frame_id(name: str) -> None:
    # A frame id the compiled path compares and writes as CDR bytes: UTF-8, no NUL.
    if not name:
        raise ValueError('frame ids must not be empty')
    try:
        raw = name.encode()
    except UnicodeEncodeError:
        raise ValueError(f'frame id {name!r} is not UTF-8') from None
    if b'\0' in raw or len(raw) + 1 > _cdr.STRING_LIMIT:
        raise ValueError(f'frame id {name!r} holds a NUL or is {_cdr.STRING_LIMIT} bytes '
                         f'or longer')


@dataclass(frozen=True)
class Settings:
    """Validated conversion settings, immutable so one message sees one consistent set.

    latitude, longitude: NED/ENU origin, degrees; altitude: metres above altitude_reference
    (ALTITUDE_REFERENCES: the ellipsoid, or mean sea level, which NavSatFix altitudes in and
    out are then above too);
    t0: seconds in the stamps' clock at which ECI and ECEF coincide; earth_rate: rad/s;
    max_odom_age: seconds; quaternion_tolerance: how far |q| may be from 1 and still be
    renormalised; eci_model: 'groves' (eq. 2.145, from t0 at earth_rate) or 'gcrs' (IAU
    2006/2000A, stamps read as UTC) with dut1 (s) and polar motion (arcsec); the frame ids
    of the ECEF inputs (REP 105 earth) and of each output; imu_orientation_reference: what
    a sensor-framed Imu's orientation is relative to (IMU_ORIENTATION_REFERENCES);
    imu_acceleration, imu_outputs: what an Imu's acceleration holds (IMU_ACCELERATIONS) and
    a sensor-framed one's outputs carry (IMU_OUTPUTS); fix_output: whether each Odometry
    also gives its NavSatFix (`fix`). Raises ValueError naming the first bad value or the
    combination that cannot be honoured.
    """

    latitude: float = 0.0
    longitude: float = 0.0
    altitude: float = 0.0
    t0: float = 0.0
    earth_rate: float = WGS84.omega_ie
    twist_frame: str = 'child'
    ned_mode: str = 'fixed'
    outputs: tuple[str, ...] = ('eci', 'ned')
    max_odom_age: float = 0.5
    quaternion_tolerance: float = 1e-3
    eci_model: str = 'groves'
    dut1: float = 0.0
    polar_motion_x: float = 0.0
    polar_motion_y: float = 0.0
    ecef_frame_id: str = 'earth'
    eci_frame_id: str = 'eci'
    ned_frame_id: str = 'ned'
    enu_frame_id: str = 'enu'
    fix_output: bool = False
    imu_orientation_reference: str = 'enu'
    imu_acceleration: str = 'auto'
    imu_outputs: str = 'raw'
    altitude_reference: str = 'ellipsoid'
    core: _state.Config = field(init=False, repr=False, compare=False)
    eop: EarthOrientation = field(init=False, repr=False, compare=False)
    motion: _state.EciMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ('latitude', 'longitude', 'altitude', 't0', 'earth_rate', 'max_odom_age',
                     'quaternion_tolerance'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite')
        for name, (low, high) in (('latitude', LATITUDE_RANGE), ('longitude', LONGITUDE_RANGE),
                                  ('altitude', ALTITUDE_RANGE)):
            if not low <= getattr(self, name) <= high:
                raise ValueError(f'{name} {getattr(self, name)} is outside [{low:g}, {high:g}]')
        if self.twist_frame not in TWIST_FRAMES:
            raise ValueError(f'twist_frame must be one of {TWIST_FRAMES}, '
                             f'got {self.twist_frame!r}')
        if self.eci_model not in ECI_MODELS:
            raise ValueError(f'eci_model must be one of {ECI_MODELS}, got {self.eci_model!r}')
        object.__setattr__(self, 'eop', EarthOrientation(
            self.dut1, self.polar_motion_x, self.polar_motion_y))
        if self.ned_mode not in NED_MODES:
            raise ValueError(f'ned_mode must be one of {NED_MODES}, got {self.ned_mode!r}')
        unknown = [o for o in self.outputs if o not in OUTPUT_FRAMES]
        if unknown or not self.outputs or len(set(self.outputs)) != len(self.outputs):
            raise ValueError(f'outputs must be distinct names from {OUTPUT_FRAMES}, '
                             f'got {list(self.outputs)}')
        if self.imu_orientation_reference not in IMU_ORIENTATION_REFERENCES:
            raise ValueError(f'imu_orientation_reference must be one of '
                             f'{IMU_ORIENTATION_REFERENCES}, '
                             f'got {self.imu_orientation_reference!r}')
        for name, words in (('imu_acceleration', IMU_ACCELERATIONS),
                            ('imu_outputs', IMU_OUTPUTS)):
            if getattr(self, name) not in words:
                raise ValueError(f'{name} must be one of {words}, got {getattr(self, name)!r}')
        if self.imu_outputs == 'kinematic' and self.imu_acceleration == 'kinematic':
            raise ValueError("imu_outputs 'kinematic' removes gravity from a specific force: "
                             "with imu_acceleration 'kinematic' a sensor-framed Imu's "
                             'acceleration says relative to no frame')
        if self.altitude_reference not in ALTITUDE_REFERENCES:
            raise ValueError(f'altitude_reference must be one of {ALTITUDE_REFERENCES}, '
                             f'got {self.altitude_reference!r}')
        if self.max_odom_age < 0.0:
            raise ValueError('max_odom_age must not be negative')
        if not 0.0 <= self.quaternion_tolerance < 1.0:
            raise ValueError('quaternion_tolerance must be within [0, 1)')
        core = _state.Config(
            self.twist_frame == 'child', self.ned_mode == 'local_level',
            self.eci_model == 'gcrs', sum(OUTPUT_BITS[o] for o in self.outputs),
            self.quaternion_tolerance, self.earth_rate, WGS84.R0, WGS84.e2, self.lat0,
            self.lon0, self.ellipsoid_altitude,
            imu_reference=_IMU_REF_CODES[self.imu_orientation_reference],
            imu_acceleration=_IMU_ACCEL_CODES[self.imu_acceleration],
            imu_outputs=_IMU_OUTPUTS_CODES[self.imu_outputs])
        if math.hypot(*core.origin_ecef) < MIN_GEOCENTRIC_RADIUS:
            raise ValueError('altitude puts the origin at the Earth centre')
        object.__setattr__(self, 'core', core)
        t0_sec, t0_nanosec = split_seconds(self.t0)
        if abs(t0_sec) > T0_LIMIT:
            raise ValueError(f't0 {self.t0} s is beyond +-2^62 s')
        # Per-message GCRS motion from minute nodes, kept with the settings it belongs to.
        object.__setattr__(self, 'motion', _state.EciMotion(
            self.eci_model == 'gcrs' and 'eci' in self.outputs, self.earth_rate, t0_sec,
            t0_nanosec, GcrsClock(self.eop), ERA_RATE))
        names = [self.ecef_frame_id, *self.frame_ids.values()]
        for name in names:
            _check_frame_id(name)
        if len(set(names)) != len(names):
            raise ValueError(f'frame ids must be distinct, got {names}')

    @property
    def frame_ids(self) -> dict[str, str]:
        """The frame id of each output frame (eci, ned, enu)."""
        return {'eci': self.eci_frame_id, 'ned': self.ned_frame_id, 'enu': self.enu_frame_id}

    def stream(self, fix: Fix, counts: _state.Counts | None = None) -> _pipeline.Stream:
        """Return the compiled decision per message for these settings.

        It shares `fix` and `counts` (new counts if None) with the streams of other settings.
        """
        frame_ids = self.frame_ids
        stream = _pipeline.Stream(
            self.core, self.ecef_frame_id.encode(), self.outputs,
            tuple(frame_ids[o].encode() for o in self.outputs),
            tuple(OUTPUT_ROWS[o] for o in self.outputs), math.floor(self.max_odom_age * 1e9),
            self.motion, fix, counts)
        # A NavSatFix's height takes the origin altitude's range, above the same reference.
        stream.gnss(*ALTITUDE_RANGE, self.fix_output,
                    geoid_grid() if self.altitude_reference == 'msl' else None)
        return stream

    @property
    def ellipsoid_altitude(self) -> float:
        """The origin's height above the WGS-84 ellipsoid, m (altitude, or altitude + N)."""
        if self.altitude_reference == 'msl':
            return float(msl2ellipsoid(self.lat0, self.lon0, self.altitude))
        return self.altitude

    def geographic_height(self, lat: float, lon: float, h: float) -> float:
        """Return a height above the ellipsoid (m) at (lat, lon rad) as above the reference."""
        return float(ellipsoid2msl(lat, lon, h)) if self.altitude_reference == 'msl' else h

    def ellipsoid_height(self, lat: float, lon: float, height: float) -> float:
        """Return a height above the reference (m) at (lat, lon rad) as above the ellipsoid."""
        if self.altitude_reference == 'msl':
            return float(msl2ellipsoid(lat, lon, height))
        return height

    @property
    def lat0(self) -> float:
        """Origin latitude, radians."""
        return math.radians(self.latitude)

    @property
    def lon0(self) -> float:
        """Origin longitude, radians."""
        return math.radians(self.longitude)


@dataclass
class OdometryState:
    """One Odometry's content as arrays: r (m), q = (w, x, y, z), twist v (m/s), w (rad/s).

    pose_cov and twist_cov are (6, 6), or None when the sender marked them not provided.
    """

    r: FloatArray
    q: FloatArray
    v: FloatArray
    w: FloatArray
    pose_cov: FloatArray | None
    twist_cov: FloatArray | None


@dataclass
class ImuState:
    """One Imu's content as arrays; a field is None when its covariance marks it absent.

    q = (w, x, y, z) orientation, w angular rate (rad/s), a linear acceleration (m/s^2); the
    covariances are (3, 3).
    """

    q: FloatArray | None
    w: FloatArray | None
    a: FloatArray | None
    q_cov: FloatArray | None
    w_cov: FloatArray | None
    a_cov: FloatArray | None


def _span(start: int, size: int) -> slice:
    return slice(start, start + size)


ODOM_FIELDS = {
    'r': _span(_pipeline.ODOM_R, 3), 'q': _span(_pipeline.ODOM_Q, 4),
    'v': _span(_pipeline.ODOM_V, 3), 'w': _span(_pipeline.ODOM_W, 3),
    'pose covariance': _span(_pipeline.ODOM_POSE_COV, 36),
    'twist covariance': _span(_pipeline.ODOM_TWIST_COV, 36)}
IMU_FIELDS = {
    'orientation': _span(_pipeline.IMU_Q, 4), 'angular velocity': _span(_pipeline.IMU_W, 3),
    'linear acceleration': _span(_pipeline.IMU_A, 3),
    'orientation covariance': _span(_pipeline.IMU_Q_COV, 9),
    'angular velocity covariance': _span(_pipeline.IMU_W_COV, 9),
    'linear acceleration covariance': _span(_pipeline.IMU_A_COV, 9)}
NAVSATFIX_FIELDS = {
    'status.status': _span(_pipeline.NAVSATFIX_STATUS, 1),
    'status.service': _span(_pipeline.NAVSATFIX_SERVICE, 1),
    'latitude': _span(_pipeline.NAVSATFIX_LAT, 1),
    'longitude': _span(_pipeline.NAVSATFIX_LON, 1),
    'altitude': _span(_pipeline.NAVSATFIX_ALT, 1),
    'position_covariance': _span(_pipeline.NAVSATFIX_COV, 9),
    'position_covariance_type': _span(_pipeline.NAVSATFIX_COV_TYPE, 1)}
# Why CDR bytes are no message, for the 'malformed' drop's detail.
_CDR_ERRORS = {
    _cdr.TRUNCATED: 'the bytes end inside the message (truncated)',
    _cdr.BAD_ENCAPSULATION: 'the encapsulation is neither CDR_LE nor CDR_BE',
    _cdr.BAD_STRING: 'a frame id string is corrupted (length or terminator)',
    _cdr.OVERSIZED: 'bytes follow the message beyond its alignment padding',
}
_REASON_OF = {
    _pipeline.NON_FINITE: 'non_finite', _pipeline.BAD_QUATERNION: 'bad_quaternion',
    _pipeline.DEGENERATE_CENTRE: 'degenerate_position', _pipeline.DEGENERATE_POLE:
    'degenerate_position', _pipeline.NON_FINITE_RESULT: 'non_finite_result',
    _pipeline.WRONG_FRAME_ID: 'wrong_frame_id', _pipeline.BAD_STAMP: 'bad_stamp',
    _pipeline.NO_ORIENTATION: 'no_orientation',
    **dict.fromkeys(_CDR_ERRORS, 'malformed'),
    _pipeline.NO_FIX: 'no_fix', _pipeline.OUT_OF_RANGE: 'out_of_range',
    _pipeline.BAD_COVARIANCE: 'bad_covariance'}


def refusal(code: int, stream: _pipeline.Stream, settings: Settings,
            odometry: bool, navsatfix: bool = False) -> ConversionError:
    """Return the ConversionError of a reason code of `stream`'s last message, in words.

    The code and the stream's drop_field, drop_value and drop_text are the compiled
    decision's; this only says them. navsatfix: the message was a NavSatFix.
    """
    reason = _REASON_OF.get(code, INTERNAL_ERROR)
    field_ = stream.drop_field
    if code in _CDR_ERRORS:
        text = _CDR_ERRORS[code]
    elif code == _pipeline.WRONG_FRAME_ID:
        got = stream.drop_text.decode('utf-8', 'replace')
        if field_ == _pipeline.CHILD_FRAME_ID:
            text = f'child_frame_id {got!r} names no body'
        elif odometry:
            text = f'header.frame_id {got!r} is not {settings.ecef_frame_id!r}'
        else:
            text = 'header.frame_id is empty'
    elif code == _pipeline.BAD_STAMP:
        text = f'nanosec {int(stream.drop_value)} is outside [0, 1e9)'
    elif code in (_pipeline.NO_FIX, _pipeline.OUT_OF_RANGE, _pipeline.BAD_COVARIANCE):
        text = _gnss_words(code, field_, stream.drop_value)
    elif code == _pipeline.NON_FINITE:
        fields = NAVSATFIX_FIELDS if navsatfix else ODOM_FIELDS if odometry else IMU_FIELDS
        name = next((n for n, part in fields.items()
                     if part.start <= field_ < part.stop), 'a number')
        text = f'{name} is not finite'
    elif code == _pipeline.BAD_QUATERNION:
        text = f'quaternion norm {stream.drop_value:.3g} away from 1 exceeds the tolerance ' \
            f'{settings.quaternion_tolerance:g}'
    elif code == _pipeline.DEGENERATE_CENTRE:
        text = NEAR_CENTRE
    elif code == _pipeline.DEGENERATE_POLE:
        text = 'on the polar axis the NED axes are undefined'
    elif code == _pipeline.NON_FINITE_RESULT:
        text = 'the conversion overflows'
    elif code == _pipeline.NO_ORIENTATION:
        text = 'kinematic outputs turn gravity and the Earth rate into the sensor axes by ' \
            'its orientation, which is marked not provided'
    else:
        text = f'reason code {code}'
    return ConversionError(reason, text)


# The ranges of a NavSatFix's numbers (the origin's), for the out_of_range drop's detail.
_NAVSATFIX_RANGES = {'latitude': (LATITUDE_RANGE, 'deg'), 'longitude': (LONGITUDE_RANGE, 'deg'),
                     'altitude': (ALTITUDE_RANGE, 'm')}


def _gnss_words(code: int, index: int, value: float) -> str:
    # A NavSatFix drop's detail: the field at fault (index, NAVSATFIX_* layout), its value.
    name = next((n for n, part in NAVSATFIX_FIELDS.items()
                 if part.start <= index < part.stop), 'a number')
    if code == _pipeline.NO_FIX:
        return f'status.status is STATUS_NO_FIX ({value:g})'
    if code == _pipeline.OUT_OF_RANGE:
        (low, high), unit = _NAVSATFIX_RANGES.get(name, ((math.nan, math.nan), ''))
        return f'{name} {value:g} is outside [{low:g}, {high:g}] {unit}'
    if name == 'position_covariance_type':
        return f'position_covariance_type {value:g} is none of 0-3'
    element = index - _pipeline.NAVSATFIX_COV
    if element % 4 == 0:
        return f'position_covariance variance {element // 3} is negative ({value:g} m^2)'
    return f'the KNOWN position_covariance is not symmetric: element {element} differs ' \
        f'from its transpose by {value:.3g} m^2'


def _stamp_of(stamp: tuple[int, int]) -> tuple[int, int]:
    sec, nanosec = stamp
    return int(sec), int(nanosec)


def _odometry_state(row: FloatArray, source: OdometryState) -> OdometryState:
    def cov(start: int, original: FloatArray | None) -> FloatArray | None:
        return None if original is None else row[start:start + 36].reshape(6, 6)
    return OdometryState(
        r=row[ODOM_FIELDS['r']], q=row[ODOM_FIELDS['q']], v=row[ODOM_FIELDS['v']],
        w=row[ODOM_FIELDS['w']], pose_cov=cov(_pipeline.ODOM_POSE_COV, source.pose_cov),
        twist_cov=cov(_pipeline.ODOM_TWIST_COV, source.twist_cov))


# A body frame id the library API gives its states (the decision asks for one).
_BODY = b'/body'


def convert_odometry(settings: Settings, stamp: tuple[int, int],
                     odom: OdometryState) -> tuple[dict[str, OdometryState], Fix]:
    """Convert one ECEF Odometry stamped (sec, nanosec) to each of settings.outputs.

    ECI: eqs 2.145-2.147 and 2.149 (or GCRS) with the inertial twist (v_ib, omega_ib). NED: the
    position is the displacement from the origin in the origin's NED axes; attitude and
    twist use the origin's axes ('fixed') or the body's own ('local_level', with eq. 5.44's
    transport rate, giving omega_nb). Returns the outputs and the ECEF fix for the Imu.
    Raises ConversionError. The message's decision, as the node makes it.
    """
    inp = np.zeros(_pipeline.ODOM_SIZE)
    for name, value in (('r', odom.r), ('q', odom.q), ('v', odom.v), ('w', odom.w),
                        ('pose covariance', odom.pose_cov),
                        ('twist covariance', odom.twist_cov)):
        if value is None:
            inp[ODOM_FIELDS[name].start] = -1.0   # not provided
        else:
            inp[ODOM_FIELDS[name]] = np.ravel(value)
    stream = settings.stream(Fix())
    out = np.empty((3, _pipeline.ODOM_SIZE))
    ecef = settings.ecef_frame_id.encode()
    code = stream.odometry_numbers(*_stamp_of(stamp), ecef, ecef + _BODY, inp, out)
    if code:
        raise refusal(code, stream, settings, True)
    return ({o: _odometry_state(out[OUTPUT_ROWS[o]], odom) for o in settings.outputs},
            stream.fix)


def convert_imu(settings: Settings, stamp: tuple[int, int], imu: ImuState, ecef_framed: bool,
                fix: Fix | None) -> tuple[dict[str, ImuState], list[str]]:
    """Convert one Imu stamped (sec, nanosec); return the outputs and those needing a fix.

    ECEF-framed (`ecef_framed`): orientation q_b^e, angular rate omega_eb^e and acceleration
    a_eb^e, converted with eqs 2.148/2.149 (ECI) and 2.152/2.153 (NED). Otherwise (REP 145
    sensor frame), with imu_outputs 'raw', only the orientation and its covariance are
    converted, the orientation read as relative to settings.imu_orientation_reference (the
    local-level ENU or NED axes at the fix's position, or the origin's without a fix). `fix` is
    the latest Odometry's, used where it is within max_odom_age of the stamp: the ECI
    acceleration needs its r and v, and the local-level NED axes its position; outputs that
    need it and lack it are listed. settings.imu_acceleration 'specific_force' makes an ECEF-
    framed f_ib^e the a_eb^e = f + g - 2 Omega_ie v (eq. 5.36, r and v from the fix);
    imu_outputs 'kinematic' makes a sensor-framed Imu's rate and specific force the body's
    relative to each output's frame, in its axes (ECI: omega_ib^b, f + gamma^b; NED/ENU:
    omega_eb^b or omega_nb^b, f + g^b - 2 C_e^b Omega_ie v). Fields that are None stay None.
    Raises ConversionError.
    """
    inp = np.zeros(_pipeline.IMU_SIZE)
    parts = (('orientation', imu.q, 'orientation covariance', imu.q_cov),
             ('angular velocity', imu.w, 'angular velocity covariance', imu.w_cov),
             ('linear acceleration', imu.a, 'linear acceleration covariance', imu.a_cov))
    for name, value, cov_name, cov in parts:
        if value is not None:
            inp[IMU_FIELDS[name]] = value
        if value is None:
            inp[IMU_FIELDS[cov_name].start] = -1.0   # not provided
        elif cov is not None:
            inp[IMU_FIELDS[cov_name]] = np.ravel(cov)
    stream = settings.stream(Fix() if fix is None else fix)
    out = np.empty((3, _pipeline.IMU_SIZE))
    frame = settings.ecef_frame_id.encode() if ecef_framed else b'imu'
    code = stream.imu_numbers(*_stamp_of(stamp), frame, inp, out)
    if code:
        raise refusal(code, stream, settings, False)
    missing = stream.missing
    outputs = {}
    for o in settings.outputs:
        if missing & OUTPUT_BITS[o]:
            continue
        row = out[OUTPUT_ROWS[o]]
        values = [None if v is None else row[IMU_FIELDS[n]] for n, v, _, _ in parts]
        covs = [None if v is None or c is None else row[IMU_FIELDS[cn]].reshape(3, 3)
                for _, v, cn, c in parts]
        outputs[o] = ImuState(q=values[0], w=values[1], a=values[2], q_cov=covs[0],
                              w_cov=covs[1], a_cov=covs[2])
    return outputs, [o for o in settings.outputs if missing & OUTPUT_BITS[o]]
