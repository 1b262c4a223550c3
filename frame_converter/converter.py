"""One vehicle state, converted from ECEF to the ECI, NED and ENU outputs, covariances included.

This is the node's logic on plain arrays (no rclpy, no message types): `conversions` maps
messages to the dataclasses here and back, and the node only wires topics to these calls.

Conventions. The Odometry pose is r_eb^e and q_b^e; its twist is resolved in the child
(body) axes or, with twist_frame 'parent', in ECEF axes. A pose covariance is resolved in
the parent frame's axes, position first, then small rotations about the parent's x, y, z
(REP 103 / nav_msgs). Covariances are 6x6 (Odometry) or 3x3 (Imu) arrays; None stands for a
field the sender marked as not provided (element 0 = -1), which is passed through untouched.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import functools
import math
from typing import ParamSpec, TypeVar

import numpy as np

from ._arrays import all_finite, FloatArray
# The per-message path calls the core's unchecked kernels (leading underscore): the
# message's numbers are checked once, on the way in, and the results on the way out.
from .covariance import _propagate, block_diag2, symmetrize
from .frames import C_NED_ENU, elapsed_seconds, ned_dcm, ned_displacement, \
    split_seconds, transport_rate
from .gcrs import EarthOrientation, gcrs_motion
from .inertial import _ecef2inertial, _ecef2inertial_rate, _ecef2inertiala, \
    _ecef2inertialv, FrameMotion, groves_motion
from .rotations import _dcm2quat, _normalize, _quat2dcm, _skew
from .wgs84 import ecef2geodetic, geodetic2ecef, WGS84

__all__ = ['TWIST_FRAMES', 'ECI_MODELS', 'NED_MODES', 'OUTPUT_FRAMES', 'REASONS',
           'ConversionError', 'Settings', 'OdometryState', 'ImuState', 'EcefFix', 'eci_motion',
           'convert_odometry', 'convert_imu']

TWIST_FRAMES = ('child', 'parent')
ECI_MODELS = ('groves', 'gcrs')
NED_MODES = ('fixed', 'local_level')
OUTPUT_FRAMES = ('eci', 'ned', 'enu')

# Why a message is dropped; each is counted under its name in /diagnostics.
REASONS = {
    'non_finite': 'a NaN or infinite value',
    'bad_quaternion': 'a zero or non-unit orientation quaternion',
    'wrong_frame_id': 'a header.frame_id or child_frame_id that does not fit',
    'bad_stamp': 'a header stamp with nanosec outside [0, 1e9)',
    'degenerate_position': 'a position where the local-level NED frame is undefined',
    'non_finite_result': 'finite input whose conversion overflows',
}

P = ParamSpec('P')
R = TypeVar('R')
_I3 = np.eye(3)
_I3.setflags(write=False)
_T_NED_ENU = block_diag2(C_NED_ENU, C_NED_ENU)   # turns a 6x6 (linear, angular) covariance
_T_NED_ENU.setflags(write=False)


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
    origin_ecef: FloatArray = field(init=False, repr=False, compare=False)
    c_e_n0: FloatArray = field(init=False, repr=False, compare=False)
    t_e_n0: FloatArray = field(init=False, repr=False, compare=False)
    eop: EarthOrientation = field(init=False, repr=False, compare=False)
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
        origin = geodetic2ecef(math.radians(self.latitude), math.radians(self.longitude),
                               self.altitude)
        if np.linalg.norm(origin) < 100e3:
            raise ValueError('altitude puts the origin at the Earth centre')
        object.__setattr__(self, 'origin_ecef', origin)
        object.__setattr__(self, 'c_e_n0', ned_dcm(self.lat0, self.lon0))
        # diag(C_e^n0, C_e^n0): the fixed frame's turn of a 6x6 pose or twist covariance,
        # read-only since every message shares it.
        t_e_n0 = block_diag2(self.c_e_n0, self.c_e_n0)
        t_e_n0.setflags(write=False)
        object.__setattr__(self, 't_e_n0', t_e_n0)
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

    r (m) and v_e (m/s, ECEF axes), r_cov (3, 3) or None; geodetic: its latitude,
    longitude, height (rad, rad, m), None if not needed. The velocity covariance in ECEF
    axes, v_cov, is worked out from the twist's (c_twist_e v_twist_cov c_twist_e^T, no
    rotation when c_twist_e is None) only if an Imu conversion asks for it.
    """

    r: FloatArray
    v_e: FloatArray
    r_cov: FloatArray | None
    geodetic: tuple[float, float, float] | None
    v_twist_cov: FloatArray | None = None
    c_twist_e: FloatArray | None = None

    @functools.cached_property
    def v_cov(self) -> FloatArray | None:
        """Covariance of v_e, (m/s)^2, ECEF axes, or None."""
        if self.v_twist_cov is None or self.c_twist_e is None:
            return self.v_twist_cov
        return _propagate(self.c_twist_e, self.v_twist_cov)


def _unit_quaternion(q: FloatArray, tolerance: float) -> FloatArray:
    try:
        return _normalize(q, tolerance)
    except ValueError as exc:
        raise ConversionError('bad_quaternion', str(exc)) from None


def _check_finite(**arrays: FloatArray | None) -> None:
    if all_finite(*arrays.values()):
        return
    for name, arr in arrays.items():
        if arr is not None and not all_finite(arr):
            raise ConversionError('non_finite', f'{name} is not finite')


def _geodetic(r: FloatArray) -> tuple[float, float, float]:
    try:
        lat, lon, h = ecef2geodetic(r)
    except ValueError as exc:
        raise ConversionError('degenerate_position', str(exc)) from None
    if abs(float(lat)) >= math.pi / 2:
        raise ConversionError('degenerate_position',
                              'on the polar axis the NED axes are undefined')
    return float(lat), float(lon), float(h)


def _transport_jacobian(lat: float, h: float) -> FloatArray:
    """K with omega_en^n = K v_eb^n: eq. 5.44 is linear in the velocity."""
    return transport_rate(np.eye(3), lat, h).T


def _pose_jacobian_eci(c_e_out: FloatArray, r: FloatArray, child: bool,
                       motion: FrameMotion) -> FloatArray:
    """Return d(v_ib, omega_ib)/d(r, psi): how pose errors enter the inertial twist.

    v_ib = C_e^out C_i^e (C_e^i v_eb^e + C_e^i' r), with C_i^e C_e^i' = [omega_ie x]: the
    position enters through omega_ie x r; in child axes, where C_e^out = C_e^b, an
    attitude error psi (about ECEF axes, C_b^e = (I + [psi x]) C_b^e) enters as
    C_e^b [u x] psi for each ECEF-resolved term u.
    """
    omega = motion.omega()
    jac = np.zeros((6, 6))
    jac[:3, :3] = c_e_out @ omega
    if child:
        jac[:3, 3:] = c_e_out @ _skew(omega @ r)
        jac[3:, 3:] = c_e_out @ _skew(motion.w_ie_e)
    return jac


def _twist_cov(jac_twist: FloatArray | None, twist_cov: FloatArray | None,
               jac_pose: FloatArray | None = None,
               pose_cov: FloatArray | None = None) -> FloatArray | None:
    """J_t Sigma_twist J_t^T (+ J_p Sigma_pose J_p^T); a None J_t is the identity."""
    if twist_cov is None:
        return None
    out = symmetrize(twist_cov) if jac_twist is None \
        else _propagate(jac_twist, twist_cov)
    if jac_pose is not None and pose_cov is not None:
        out = out + _propagate(jac_pose, pose_cov)
    return out


def _set_quaternions(outputs: dict[str, OdometryState] | dict[str, ImuState],
                     attitudes: dict[str, FloatArray]) -> None:
    """Set each output's q from its C_b^out, all in one batched dcm2quat call."""
    names = [n for n in attitudes if n in outputs]
    if names:
        quats = _dcm2quat(np.stack([attitudes[n] for n in names]))
        for name, q in zip(names, quats):
            outputs[name].q = q


def _enu_odometry(ned: OdometryState, child: bool) -> OdometryState:
    """Return the NED output with its axes relabelled ENU; the caller sets its attitude."""
    c = C_NED_ENU
    twist_cov = ned.twist_cov
    if not child and twist_cov is not None:
        twist_cov = _propagate(_T_NED_ENU, twist_cov)
    return OdometryState(
        r=c @ ned.r, q=ned.q,
        v=ned.v if child else c @ ned.v, w=ned.w if child else c @ ned.w,
        pose_cov=None if ned.pose_cov is None else _propagate(_T_NED_ENU, ned.pose_cov),
        twist_cov=twist_cov)


def _overflow_is_a_drop(func: Callable[P, R]) -> Callable[P, R]:
    """Turn an overflow of finite inputs into ConversionError('non_finite_result').

    Inputs are checked finite first, so a core function refusing a non-finite intermediate
    (say v_eb^e = C_b^e v_eb^b of velocities near 1e308) means the conversion overflowed;
    numpy's own overflow warnings are silenced, since _check_result catches the results.
    """
    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with np.errstate(over='ignore', invalid='ignore'):
            try:
                return func(*args, **kwargs)
            except ConversionError:
                raise
            except ValueError as exc:
                raise ConversionError('non_finite_result', str(exc)) from None
    return wrapper


def eci_motion(settings: Settings, stamp: tuple[int, int]) -> FrameMotion:
    """Return C_e^i and its derivatives at a header stamp (sec, nanosec), per eci_model."""
    if settings.eci_model == 'gcrs':
        return gcrs_motion(stamp[0], stamp[1], settings.eop)
    dt = float(elapsed_seconds(stamp[0], stamp[1], *settings.t0_split))
    return groves_motion(dt, settings.earth_rate)


@_overflow_is_a_drop
def convert_odometry(settings: Settings, stamp: tuple[int, int],
                     odom: OdometryState) -> tuple[dict[str, OdometryState], EcefFix]:
    """Convert one ECEF Odometry stamped (sec, nanosec) to each of settings.outputs.

    ECI: eqs 2.145-2.147 and 2.149 (or GCRS) with the inertial twist (v_ib, omega_ib). NED: the
    position is the displacement from the origin in the origin's NED axes; attitude and
    twist use the origin's axes ('fixed') or the body's own ('local_level', with eq. 5.44's
    transport rate, giving omega_nb). Returns the outputs and the ECEF fix for the Imu.
    Raises ConversionError.
    """
    _check_finite(r=odom.r, q=odom.q, v=odom.v, w=odom.w, pose_covariance=odom.pose_cov,
                  twist_covariance=odom.twist_cov)
    child = settings.twist_frame == 'child'
    q = _unit_quaternion(odom.q, settings.quaternion_tolerance)
    c_b_e = _quat2dcm(q)
    v_e = c_b_e @ odom.v if child else odom.v
    w_e = c_b_e @ odom.w if child else odom.w
    geodetic = _geodetic(odom.r) if settings.ned_mode == 'local_level' else None
    outputs: dict[str, OdometryState] = {}
    # Each output's C_b^out, turned into quaternions together at the end.
    attitudes: dict[str, FloatArray] = {}

    if 'eci' in settings.outputs:
        motion = eci_motion(settings, stamp)
        c_e_i = motion.c
        c_b_i = attitudes['eci'] = c_e_i @ c_b_e
        v_i = _ecef2inertialv(motion, odom.r, v_e)
        w_i = _ecef2inertial_rate(motion, w_e)
        c_e_out = c_b_i.T @ c_e_i if child else c_e_i
        t_e_i = block_diag2(c_e_i, c_e_i)
        outputs['eci'] = OdometryState(
            r=_ecef2inertial(motion, odom.r), q=q,
            v=c_b_i.T @ v_i if child else v_i, w=c_b_i.T @ w_i if child else w_i,
            pose_cov=None if odom.pose_cov is None
            else _propagate(t_e_i, odom.pose_cov),
            twist_cov=_twist_cov(None if child else t_e_i,
                                 odom.twist_cov,
                                 _pose_jacobian_eci(c_e_out, odom.r, child, motion),
                                 odom.pose_cov))

    if 'ned' in settings.outputs or 'enu' in settings.outputs:
        if geodetic is None:
            c_e_n, t_pose, t_twist = settings.c_e_n0, settings.t_e_n0, settings.t_e_n0
        else:
            # Position stays in the origin's axes, the rest turns to the body's own.
            c_e_n = ned_dcm(geodetic[0], geodetic[1])
            t_pose = block_diag2(settings.c_e_n0, c_e_n)
            t_twist = block_diag2(c_e_n, c_e_n)
        c_b_n = attitudes['ned'] = c_e_n @ c_b_e
        jac = None if child else t_twist
        # Eqs 2.152/2.153 with the C_e^n already at hand (cached for the fixed origin).
        if geodetic is None:
            v_out = odom.v if child else c_e_n @ v_e
            w_out = odom.w if child else c_e_n @ w_e
        else:
            k = _transport_jacobian(geodetic[0], geodetic[2])
            v_n = c_e_n @ v_e
            w_en = transport_rate(v_n, geodetic[0], geodetic[2])
            w_nb = c_e_n @ w_e - w_en
            c_in_n = c_b_n if child else c_e_n
            c_n_out = c_b_n.T if child else _I3
            # t_twist is built in this branch, so it may be written into.
            jac = block_diag2(_I3, _I3) if jac is None else jac
            jac[3:, :3] = -c_n_out @ k @ c_in_n
            v_out = odom.v if child else v_n
            w_out = c_b_n.T @ w_nb if child else w_nb
        ned = OdometryState(
            r=ned_displacement(odom.r, settings.origin_ecef, settings.c_e_n0),
            q=q, v=v_out, w=w_out,
            pose_cov=None if odom.pose_cov is None
            else _propagate(t_pose, odom.pose_cov),
            twist_cov=_twist_cov(jac, odom.twist_cov))
        if 'ned' in settings.outputs:
            outputs['ned'] = ned
        if 'enu' in settings.outputs:
            attitudes['enu'] = C_NED_ENU @ c_b_n
            outputs['enu'] = _enu_odometry(ned, child)

    _set_quaternions(outputs, attitudes)
    for name, out in outputs.items():
        _check_result(name, out.r, out.q, out.v, out.w, out.pose_cov, out.twist_cov)

    fix = EcefFix(r=odom.r, v_e=v_e,
                  r_cov=None if odom.pose_cov is None else odom.pose_cov[:3, :3],
                  geodetic=geodetic,
                  v_twist_cov=None if odom.twist_cov is None else odom.twist_cov[:3, :3],
                  c_twist_e=c_b_e if child else None)
    return outputs, fix


def _check_result(name: str, *arrays: FloatArray | None) -> None:
    if not all_finite(*arrays):
        raise ConversionError('non_finite_result', f'the {name} output overflows')


Covariances3 = tuple[FloatArray | None, FloatArray | None, FloatArray | None]


def _rotate_covariances(c: FloatArray, covs: Covariances3,
                        rotate: tuple[bool, bool, bool]) -> Covariances3:
    """C Sigma C^T for each covariance flagged and present, in one stacked product.

    The others (not converted, or marked absent) are returned as they are.
    """
    picked = [(k, cov) for k, cov in enumerate(covs) if rotate[k] and cov is not None]
    if not picked:
        return covs
    rotated = _propagate(c, np.stack([cov for _, cov in picked]))
    out = list(covs)
    for (k, _), cov in zip(picked, rotated):
        out[k] = cov
    return out[0], out[1], out[2]


@_overflow_is_a_drop
def convert_imu(settings: Settings, stamp: tuple[int, int], imu: ImuState, ecef_framed: bool,
                fix: EcefFix | None) -> tuple[dict[str, ImuState], list[str]]:
    """Convert one Imu stamped (sec, nanosec); return the outputs and those needing a fix.

    ECEF-framed (`ecef_framed`): orientation q_b^e, angular rate omega_eb^e and acceleration
    a_eb^e, converted with eqs 2.148/2.149 (ECI) and 2.152/2.153 (NED). Otherwise (REP 145
    sensor frame) only the orientation and its covariance are converted. `fix` is the latest
    Odometry within max_odom_age, or None: the ECI acceleration needs its r and v, and the
    local-level NED axes its position; outputs that need it and lack it are listed.
    Raises ConversionError.
    """
    _check_finite(orientation=imu.q, angular_velocity=imu.w, linear_acceleration=imu.a,
                  orientation_covariance=imu.q_cov, angular_velocity_covariance=imu.w_cov,
                  linear_acceleration_covariance=imu.a_cov)
    c_b_e = None if imu.q is None \
        else _quat2dcm(_unit_quaternion(imu.q, settings.quaternion_tolerance))
    w_e = imu.w if ecef_framed else None
    a_e = imu.a if ecef_framed else None
    outputs: dict[str, ImuState] = {}
    missing: list[str] = []
    attitudes: dict[str, FloatArray] = {}

    if 'eci' in settings.outputs:
        if a_e is not None and fix is None:
            missing.append('eci')
        else:
            motion = eci_motion(settings, stamp)
            c_e_i = motion.c
            a_i = imu.a
            q_cov, w_cov, a_cov = _rotate_covariances(
                c_e_i, (imu.q_cov, imu.w_cov, imu.a_cov),
                (c_b_e is not None, w_e is not None, a_e is not None))
            if a_e is not None and fix is not None:
                a_i = _ecef2inertiala(motion, fix.r, fix.v_e, a_e)
                if a_cov is not None:
                    # a_ib^i = C a + 2 C' v + C'' r: the Odometry's r and v errors enter too.
                    if fix.r_cov is not None:
                        a_cov = a_cov + _propagate(motion.c_ddot, fix.r_cov)
                    if fix.v_cov is not None:
                        a_cov = a_cov + _propagate(2.0 * motion.c_dot, fix.v_cov)
            if c_b_e is not None:
                attitudes['eci'] = c_e_i @ c_b_e
            outputs['eci'] = ImuState(
                q=imu.q,
                w=imu.w if w_e is None else _ecef2inertial_rate(motion, w_e),
                a=a_i, q_cov=q_cov, w_cov=w_cov, a_cov=a_cov)

    local = settings.ned_mode == 'local_level'
    wants_ned = 'ned' in settings.outputs or 'enu' in settings.outputs
    touches_ned = c_b_e is not None or w_e is not None or a_e is not None
    if wants_ned and local and touches_ned and (fix is None or fix.geodetic is None):
        missing.extend(o for o in ('ned', 'enu') if o in settings.outputs)
    elif wants_ned:
        if local and fix is not None and fix.geodetic is not None:
            lat, lon, h = fix.geodetic
            c_e_n = ned_dcm(lat, lon)
        else:
            lat, lon, h = settings.lat0, settings.lon0, settings.altitude
            c_e_n = settings.c_e_n0
        c_b_n = None if c_b_e is None else c_e_n @ c_b_e
        if c_b_n is not None:
            attitudes['ned'] = c_b_n
        flags = (c_b_e is not None, w_e is not None, a_e is not None)
        q_cov, w_cov, a_cov = _rotate_covariances(
            c_e_n, (imu.q_cov, imu.w_cov, imu.a_cov), flags)
        w_n = imu.w
        if w_e is not None:
            w_en = None
            w_n = c_e_n @ w_e   # eq. 2.153
            if local and fix is not None:
                w_en = transport_rate(c_e_n @ fix.v_e, lat, h)
                w_n = w_n - w_en
            if w_cov is not None and w_en is not None and fix is not None \
                    and fix.v_cov is not None:
                w_cov = w_cov + _propagate(_transport_jacobian(lat, h) @ c_e_n, fix.v_cov)
        ned = ImuState(
            q=imu.q,
            w=w_n,
            a=imu.a if a_e is None else c_e_n @ a_e,
            q_cov=q_cov, w_cov=w_cov, a_cov=a_cov)
        if 'ned' in settings.outputs:
            outputs['ned'] = ned
        if 'enu' in settings.outputs:
            c = C_NED_ENU
            if c_b_n is not None:
                attitudes['enu'] = c @ c_b_n
            enu_covs = _rotate_covariances(c, (ned.q_cov, ned.w_cov, ned.a_cov), flags)
            outputs['enu'] = ImuState(
                q=imu.q,
                w=c @ w_n if w_e is not None else w_n,
                a=c @ ned.a if a_e is not None else ned.a,
                q_cov=enu_covs[0], w_cov=enu_covs[1], a_cov=enu_covs[2])

    _set_quaternions(outputs, attitudes)
    for name, out in outputs.items():
        _check_result(name, out.q, out.w, out.a, out.q_cov, out.w_cov, out.a_cov)
    return outputs, missing
