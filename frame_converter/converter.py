"""One vehicle state, converted from ECEF to the ECI, NED and ENU outputs, covariances included.

This is the node's logic on plain arrays (no rclpy, no message types): `conversions` maps
messages to flat buffers (the `_core` ODOM_* and IMU_* layouts) and back, and the node only
wires topics to these calls. Each message is one call into the compiled core
(`_core.odometry`, `_core.imu`), which checks the numbers, converts and reports why a
message is dropped. `convert_odometry` and `convert_imu` are the same calls on the
dataclasses below, for library users and tests.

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

from . import _core
from ._arrays import FloatArray
from .frames import elapsed_seconds, split_seconds
from .gcrs import EarthOrientation, GcrsClock
from .wgs84 import MIN_GEOCENTRIC_RADIUS, NEAR_CENTRE, WGS84

__all__ = ['TWIST_FRAMES', 'ECI_MODELS', 'NED_MODES', 'OUTPUT_FRAMES', 'REASONS',
           'ConversionError', 'Settings', 'OdometryState', 'ImuState', 'EcefFix',
           'convert_odometry', 'convert_imu', 'convert_odometry_buffer', 'convert_imu_buffer',
           'PackedFix', 'Fix']

TWIST_FRAMES = ('child', 'parent')
ECI_MODELS = ('groves', 'gcrs')
NED_MODES = ('fixed', 'local_level')
OUTPUT_FRAMES = ('eci', 'ned', 'enu')
# Each output's bit in the core's mask and its row in the core's output buffers.
OUTPUT_BITS = {'eci': _core.ECI, 'ned': _core.NED, 'enu': _core.ENU}
OUTPUT_ROWS = {'eci': 0, 'ned': 1, 'enu': 2}

# Why a message is dropped; each is counted under its name in /diagnostics.
REASONS = {
    'non_finite': 'a NaN or infinite value',
    'bad_quaternion': 'a zero or non-unit orientation quaternion',
    'wrong_frame_id': 'a header.frame_id or child_frame_id that does not fit',
    'bad_stamp': 'a header stamp with nanosec outside [0, 1e9)',
    'degenerate_position': 'a position where the local-level NED frame is undefined',
    'non_finite_result': 'finite input whose conversion overflows',
    'malformed': 'serialized bytes that hold no such message (truncated or corrupted)',
}
_NO_MOTION = np.zeros(30)
_NO_MOTION.setflags(write=False)
_NO_FIX = np.zeros(_core.FIX_SIZE)
_NO_FIX.setflags(write=False)


class ConversionError(ValueError):
    """A message that cannot be converted; `reason` is one of REASONS."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class Settings:
    """Validated conversion settings, immutable so one message sees one consistent set.

    latitude, longitude: NED/ENU origin, degrees; altitude: metres above the ellipsoid;
    t0: seconds in the stamps' clock at which ECI and ECEF coincide; earth_rate: rad/s;
    max_odom_age: seconds; quaternion_tolerance: how far |q| may be from 1 and still be
    renormalised; eci_model: 'groves' (eq. 2.145, from t0 at earth_rate) or 'gcrs' (IAU
    2006/2000A, stamps read as UTC) with dut1 (s) and polar motion (arcsec). Raises
    ValueError naming the first bad value.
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
    core: _core.Config = field(init=False, repr=False, compare=False)
    eop: EarthOrientation = field(init=False, repr=False, compare=False)
    gcrs_clock: GcrsClock = field(init=False, repr=False, compare=False)
    t0_split: tuple[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ('latitude', 'longitude', 'altitude', 't0', 'earth_rate', 'max_odom_age',
                     'quaternion_tolerance'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite')
        if not -90.0 <= self.latitude <= 90.0:
            raise ValueError(f'latitude {self.latitude} deg is outside [-90, 90]')
        if not -180.0 <= self.longitude <= 180.0:
            raise ValueError(f'longitude {self.longitude} deg is outside [-180, 180]')
        if self.twist_frame not in TWIST_FRAMES:
            raise ValueError(f'twist_frame must be one of {TWIST_FRAMES}, '
                             f'got {self.twist_frame!r}')
        if self.eci_model not in ECI_MODELS:
            raise ValueError(f'eci_model must be one of {ECI_MODELS}, got {self.eci_model!r}')
        object.__setattr__(self, 'eop', EarthOrientation(
            self.dut1, self.polar_motion_x, self.polar_motion_y))
        # Per-message GCRS motion from minute nodes, kept with the settings it belongs to.
        object.__setattr__(self, 'gcrs_clock', GcrsClock(self.eop))
        if self.ned_mode not in NED_MODES:
            raise ValueError(f'ned_mode must be one of {NED_MODES}, got {self.ned_mode!r}')
        unknown = [o for o in self.outputs if o not in OUTPUT_FRAMES]
        if unknown or not self.outputs or len(set(self.outputs)) != len(self.outputs):
            raise ValueError(f'outputs must be distinct names from {OUTPUT_FRAMES}, '
                             f'got {list(self.outputs)}')
        if self.max_odom_age < 0.0:
            raise ValueError('max_odom_age must not be negative')
        if not 0.0 <= self.quaternion_tolerance < 1.0:
            raise ValueError('quaternion_tolerance must be within [0, 1)')
        core = _core.Config(
            self.twist_frame == 'child', self.ned_mode == 'local_level',
            self.eci_model == 'gcrs', sum(OUTPUT_BITS[o] for o in self.outputs),
            self.quaternion_tolerance, self.earth_rate, WGS84.R0, WGS84.e2, self.lat0,
            self.lon0, self.altitude)
        if math.hypot(*core.origin_ecef) < MIN_GEOCENTRIC_RADIUS:
            raise ValueError('altitude puts the origin at the Earth centre')
        object.__setattr__(self, 'core', core)
        object.__setattr__(self, 't0_split', split_seconds(self.t0))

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


@dataclass(frozen=True)
class EcefFix:
    """The latest Odometry's position and velocity in ECEF, kept for the Imu conversion.

    r (m) and v_e (m/s, ECEF axes); their covariances r_cov, v_cov and cross-covariance
    rv_cov (3, 3 each, ECEF axes; None: not provided, or for rv_cov zero); geodetic: its
    latitude, longitude, height (rad, rad, m), None if not needed. In child twist axes v_e =
    C_b^e v^b carries the attitude's error too, so v_cov and rv_cov hold the pose's share.
    `packed` is the fix in the core's FIX_* layout with its flags.
    """

    r: FloatArray
    v_e: FloatArray
    r_cov: FloatArray | None
    geodetic: tuple[float, float, float] | None
    v_cov: FloatArray | None = None
    rv_cov: FloatArray | None = None
    packed: tuple[FloatArray, int] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        buf = np.zeros(_core.FIX_SIZE)
        flags = 0
        buf[_core.FIX_R:_core.FIX_R + 3] = self.r
        buf[_core.FIX_V:_core.FIX_V + 3] = self.v_e
        if self.r_cov is not None:
            buf[_core.FIX_R_COV:_core.FIX_R_COV + 9] = np.ravel(self.r_cov)
            flags |= _core.HAS_R_COV
        if self.v_cov is not None:
            buf[_core.FIX_V_COV:_core.FIX_V_COV + 9] = np.ravel(self.v_cov)
            flags |= _core.HAS_V_COV
        if self.rv_cov is not None and self.r_cov is not None and self.v_cov is not None:
            buf[_core.FIX_RV_COV:_core.FIX_RV_COV + 9] = np.ravel(self.rv_cov)
        if self.geodetic is not None:
            buf[_core.FIX_GEODETIC:_core.FIX_GEODETIC + 3] = self.geodetic
            flags |= _core.HAS_GEODETIC
        object.__setattr__(self, 'packed', (buf, flags))

    @classmethod
    def from_packed(cls, buf: FloatArray, flags: int) -> EcefFix:
        """Return the fix of the core's FIX_* buffer and flags (the arrays are views).

        The buffer is kept as it is, not packed again.
        """
        def block(start: int, present: bool) -> FloatArray | None:
            return buf[start:start + 9].reshape(3, 3) if present else None
        geo = buf[_core.FIX_GEODETIC:_core.FIX_GEODETIC + 3].tolist() \
            if flags & _core.HAS_GEODETIC else None
        has_r, has_v = bool(flags & _core.HAS_R_COV), bool(flags & _core.HAS_V_COV)
        fix = object.__new__(cls)
        for name, value in (
                ('r', buf[_core.FIX_R:_core.FIX_R + 3]),
                ('v_e', buf[_core.FIX_V:_core.FIX_V + 3]),
                ('r_cov', block(_core.FIX_R_COV, has_r)),
                ('geodetic', None if geo is None else (geo[0], geo[1], geo[2])),
                ('v_cov', block(_core.FIX_V_COV, has_v)),
                ('rv_cov', block(_core.FIX_RV_COV, has_r and has_v)),
                ('packed', (buf, flags))):
            object.__setattr__(fix, name, value)
        return fix


class PackedFix:
    """The fix as the core keeps it: the FIX_* buffer and its flags, nothing unpacked.

    What the node holds between an Odometry and the Imus that borrow it; `EcefFix` is the
    same fix with its parts as arrays.
    """

    __slots__ = ('packed',)

    def __init__(self, buf: FloatArray, flags: int) -> None:
        self.packed = (buf, flags)


Fix = EcefFix | PackedFix | _core.LatestFix


def _elapsed(settings: Settings, stamp: tuple[int, int]) -> float:
    return float(elapsed_seconds(stamp[0], stamp[1], *settings.t0_split))


def _motion(settings: Settings, stamp: tuple[int, int],
            wanted: bool) -> tuple[float, FloatArray]:
    """(t - t0, packed motion) for the core: Groves' is built inside it from t - t0."""
    if settings.eci_model == 'gcrs' and wanted:
        return 0.0, settings.gcrs_clock.packed(stamp[0], stamp[1])
    return _elapsed(settings, stamp), _NO_MOTION


_CODES = {
    _core.NON_FINITE: 'non_finite', _core.BAD_QUATERNION: 'bad_quaternion',
    _core.DEGENERATE_CENTRE: 'degenerate_position', _core.DEGENERATE_POLE:
    'degenerate_position', _core.NON_FINITE_RESULT: 'non_finite_result'}


def _error(code: int, detail: float, fields: dict[str, slice], buf: FloatArray,
           tolerance: float) -> ConversionError:
    """Return the ConversionError of a core reason code, with the detail a person needs."""
    reason = _CODES[code]
    if code == _core.NON_FINITE:
        bad = [name for name, part in fields.items() if not np.isfinite(buf[part]).all()]
        text = f'{bad[0] if bad else "a number"} is not finite'
    elif code == _core.BAD_QUATERNION:
        text = f'quaternion norm {detail:.3g} away from 1 exceeds the tolerance {tolerance:g}'
    elif code == _core.DEGENERATE_CENTRE:
        text = NEAR_CENTRE
    elif code == _core.DEGENERATE_POLE:
        text = 'on the polar axis the NED axes are undefined'
    else:
        text = 'the conversion overflows'
    return ConversionError(reason, text)


def _span(start: int, size: int) -> slice:
    return slice(start, start + size)


ODOM_FIELDS = {
    'r': _span(_core.ODOM_R, 3), 'q': _span(_core.ODOM_Q, 4), 'v': _span(_core.ODOM_V, 3),
    'w': _span(_core.ODOM_W, 3), 'pose covariance': _span(_core.ODOM_POSE_COV, 36),
    'twist covariance': _span(_core.ODOM_TWIST_COV, 36)}
IMU_FIELDS = {
    'orientation': _span(_core.IMU_Q, 4), 'angular velocity': _span(_core.IMU_W, 3),
    'linear acceleration': _span(_core.IMU_A, 3),
    'orientation covariance': _span(_core.IMU_Q_COV, 9),
    'angular velocity covariance': _span(_core.IMU_W_COV, 9),
    'linear acceleration covariance': _span(_core.IMU_A_COV, 9)}


def convert_odometry_buffer(settings: Settings, stamp: tuple[int, int], inp: FloatArray,
                            has_pose: bool, has_twist: bool) -> tuple[FloatArray, PackedFix]:
    """Convert one Odometry in the core's ODOM_* layout: one compiled call.

    Returns the (3, ODOM_SIZE) output rows (ECI, NED, ENU; those not in settings.outputs
    unset) and the fix for the Imu. Raises ConversionError.
    """
    dt, motion = _motion(settings, stamp, 'eci' in settings.outputs)
    out = np.empty((3, _core.ODOM_SIZE))
    fix = np.empty(_core.FIX_SIZE)
    code, flags, detail = _core.odometry(settings.core, inp, has_pose, has_twist, dt, motion,
                                         out, fix)
    if code:
        raise _error(code, detail, ODOM_FIELDS, inp, settings.quaternion_tolerance)
    return out, PackedFix(fix, flags)


def convert_imu_buffer(settings: Settings, stamp: tuple[int, int], inp: FloatArray,
                       flags: int, fix: Fix | None) -> tuple[FloatArray, int]:
    """Convert one Imu in the core's IMU_* layout with the flags HAS_Q/W/A, ECEF_FRAMED.

    Returns the (3, IMU_SIZE) output rows and the mask of outputs that need a fix and lack
    one (not converted). Raises ConversionError.
    """
    dt, motion = _motion(settings, stamp, 'eci' in settings.outputs)
    packed, fix_flags = _NO_FIX, 0
    if fix is not None:
        packed, fix_flags = fix.packed
    out = np.empty((3, _core.IMU_SIZE))
    code, missing, detail = _core.imu(settings.core, inp, flags, dt, motion, packed,
                                      fix_flags, fix is not None, out)
    if code:
        raise _error(code, detail, IMU_FIELDS, inp, settings.quaternion_tolerance)
    return out, missing


def _odometry_state(row: FloatArray, source: OdometryState) -> OdometryState:
    def cov(start: int, original: FloatArray | None) -> FloatArray | None:
        return None if original is None else row[start:start + 36].reshape(6, 6)
    return OdometryState(
        r=row[ODOM_FIELDS['r']], q=row[ODOM_FIELDS['q']], v=row[ODOM_FIELDS['v']],
        w=row[ODOM_FIELDS['w']], pose_cov=cov(_core.ODOM_POSE_COV, source.pose_cov),
        twist_cov=cov(_core.ODOM_TWIST_COV, source.twist_cov))


def convert_odometry(settings: Settings, stamp: tuple[int, int],
                     odom: OdometryState) -> tuple[dict[str, OdometryState], EcefFix]:
    """Convert one ECEF Odometry stamped (sec, nanosec) to each of settings.outputs.

    ECI: eqs 2.145-2.147 and 2.149 (or GCRS) with the inertial twist (v_ib, omega_ib). NED: the
    position is the displacement from the origin in the origin's NED axes; attitude and
    twist use the origin's axes ('fixed') or the body's own ('local_level', with eq. 5.44's
    transport rate, giving omega_nb). Returns the outputs and the ECEF fix for the Imu.
    Raises ConversionError.
    """
    inp = np.zeros(_core.ODOM_SIZE)
    for name, value in (('r', odom.r), ('q', odom.q), ('v', odom.v), ('w', odom.w),
                        ('pose covariance', odom.pose_cov),
                        ('twist covariance', odom.twist_cov)):
        if value is not None:
            inp[ODOM_FIELDS[name]] = np.ravel(value)
    out, fix = convert_odometry_buffer(settings, stamp, inp, odom.pose_cov is not None,
                                       odom.twist_cov is not None)
    return ({o: _odometry_state(out[OUTPUT_ROWS[o]], odom) for o in settings.outputs},
            EcefFix.from_packed(*fix.packed))


def convert_imu(settings: Settings, stamp: tuple[int, int], imu: ImuState, ecef_framed: bool,
                fix: EcefFix | None) -> tuple[dict[str, ImuState], list[str]]:
    """Convert one Imu stamped (sec, nanosec); return the outputs and those needing a fix.

    ECEF-framed (`ecef_framed`): orientation q_b^e, angular rate omega_eb^e and acceleration
    a_eb^e, converted with eqs 2.148/2.149 (ECI) and 2.152/2.153 (NED). Otherwise (REP 145
    sensor frame) only the orientation and its covariance are converted. `fix` is the latest
    Odometry within max_odom_age, or None: the ECI acceleration needs its r and v, and the
    local-level NED axes its position; outputs that need it and lack it are listed.
    Fields that are None stay None. Raises ConversionError.
    """
    inp = np.zeros(_core.IMU_SIZE)
    flags = _core.ECEF_FRAMED if ecef_framed else 0
    parts = (('orientation', imu.q, 'orientation covariance', imu.q_cov, _core.HAS_Q),
             ('angular velocity', imu.w, 'angular velocity covariance', imu.w_cov,
              _core.HAS_W),
             ('linear acceleration', imu.a, 'linear acceleration covariance', imu.a_cov,
              _core.HAS_A))
    for name, value, cov_name, cov, bit in parts:
        if value is not None:
            inp[IMU_FIELDS[name]] = value
            flags |= bit
        if cov is not None:
            inp[IMU_FIELDS[cov_name]] = np.ravel(cov)
    out, missing = convert_imu_buffer(settings, stamp, inp, flags, fix)
    outputs = {}
    for o in settings.outputs:
        if missing & OUTPUT_BITS[o]:
            continue
        row = out[OUTPUT_ROWS[o]]
        given = [(IMU_FIELDS[name] if value is not None else None,
                  IMU_FIELDS[cov_name] if cov is not None else None)
                 for name, value, cov_name, cov, _ in parts]
        values = [None if v is None else row[v] for v, _ in given]
        covs = [None if c is None else row[c].reshape(3, 3) for _, c in given]
        outputs[o] = ImuState(q=values[0], w=values[1], a=values[2], q_cov=covs[0],
                              w_cov=covs[1], a_cov=covs[2])
    return outputs, [o for o in settings.outputs if missing & OUTPUT_BITS[o]]
