"""Groves' frame transformations: ECEF <-> ECI (eqs 2.145-2.149), ECEF <-> NED (2.150-2.153).

Notation follows Groves: r_eb^e is the position of body b relative to the Earth frame e,
resolved in e axes; v, a, omega likewise. Frames: e = ECEF (REP 105 `earth`), i = ECI (Groves':
a frame that coincided with ECEF at t0 and does not rotate, or, given its `FrameMotion`, any
inertial frame, GCRS among them), n = local navigation frame, NED. Units: metres, seconds,
radians. Every function takes one state, vectors of shape (3,), or a batch, shape (N, 3)
with times, latitudes and longitudes of shape (N,), broadcasting scalars. Each checks its
arguments, then makes one call into the compiled core (`_core`), where the equations are
coded once, per state.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from ._compiled import core as _core
from ._arrays import all_finite, as_matrices, as_scalars, as_vectors, batch, check_batch, \
    FloatArray, refuse_non_finite, unbatch
from .wgs84 import ecef2geodetic, Ellipsoid, geodetic2ecef, WGS84

__all__ = [
    'elapsed_seconds', 'split_seconds',
    'FrameMotion', 'EciTime', 'groves_motion', 'eci_dcm', 'ecef2eci_kinematics',
    'ecef2eci', 'ecef2eciv', 'ecef2ecia', 'ecef2eci_rate', 'ecef2eci_attitude',
    'eci2ecef', 'eci2ecefv', 'eci2ecefa', 'eci2ecef_rate', 'eci2ecef_attitude',
    'ned_dcm', 'ecef2ned', 'ned_displacement', 'ned2ecef', 'ecef2nedv', 'ned2ecefv',
    'transport_rate',
    'ecef2ned_rate', 'ned2ecef_rate', 'ecef2ned_attitude', 'C_NED_ENU', 'ned2enu', 'enu2ned',
    'geodetic2enu', 'enu2geodetic',
]

_NS = 1_000_000_000


# --- time -----------------------------------------------------------------------------------

def split_seconds(seconds: float) -> tuple[int, int]:
    """Split a time in seconds into whole seconds and nanoseconds (0 <= ns < 1e9)."""
    if not math.isfinite(seconds):
        raise ValueError('seconds must be finite')
    whole = math.floor(seconds)
    nanos = round((seconds - whole) * _NS)
    if nanos == _NS:
        whole, nanos = whole + 1, 0
    return int(whole), int(nanos)


def elapsed_seconds(sec: ArrayLike, nanosec: ArrayLike,
                    t0_sec: int = 0, t0_nanosec: int = 0) -> FloatArray:
    """T - t0 in seconds, for t given as integer seconds and nanoseconds (a ROS stamp).

    The difference is taken in integers before the conversion to float, so a Unix-epoch
    stamp keeps nanosecond precision: a float of the stamp itself (about 1.7e9 s) would
    round it to 0.24 microseconds before the difference.
    """
    if type(sec) is int and type(nanosec) is int:
        # One stamp, as the node has it: Python integers are exact, and the float
        # arithmetic below is the same, without a dozen numpy calls.
        return np.asarray(float(sec - t0_sec) + float(nanosec - t0_nanosec) * 1e-9)
    s = np.asarray(sec)
    ns = np.asarray(nanosec)
    if not (np.issubdtype(s.dtype, np.integer) and np.issubdtype(ns.dtype, np.integer)):
        raise ValueError('sec and nanosec must be integers')
    ds = s.astype(np.int64) - np.int64(t0_sec)
    dns = ns.astype(np.int64) - np.int64(t0_nanosec)
    return ds.astype(np.float64) + dns.astype(np.float64) * 1e-9


# --- ECEF <-> ECI ---------------------------------------------------------------------------
# Each conversion takes the inertial frame as `dt`, t - t0 in seconds for Groves' ECI turning
# at `omega_ie` (eq. 2.145), or as a FrameMotion: C_e^i, its derivatives and omega_ie^e, of
# Groves' ECI (`groves_motion`) or of GCRS (`frame_converter.gcrs.gcrs_motion`). Either way
# the same kernels run: eqs 2.146-2.149 in the form r^i = C r^e, v^i = C v^e + C' r^e,
# a^i = C a^e + 2 C' v^e + C'' r^e, omega_ib^i = C (omega_eb^e + omega_ie^e), C_b^i = C C_b^e,
# which for Groves' C' = C Omega_ie and C'' = C Omega_ie Omega_ie are Groves' own.

@dataclass(frozen=True)
class FrameMotion:
    """C_e^i and its first and second time derivatives (1/s, 1/s^2), and omega_ie^e (rad/s).

    Shapes (3, 3) and (3,) for one instant, (N, 3, 3) and (N, 3) for a batch; each field
    broadcasts on its own. Checked on construction: float64, those shapes, finite.
    """

    c: FloatArray
    c_dot: FloatArray
    c_ddot: FloatArray
    w_ie_e: FloatArray

    def __post_init__(self) -> None:
        """Check the fields once, so each conversion that takes the motion need not."""
        for name in ('c', 'c_dot', 'c_ddot'):
            object.__setattr__(self, name, as_matrices(getattr(self, name), name))
        object.__setattr__(self, 'w_ie_e', as_vectors(self.w_ie_e, 'w_ie_e'))
        check_batch(*self.batch_items())

    def batch_items(self) -> list[tuple[FloatArray, int]]:
        """Return the fields as (array, core_ndim), as `_arrays.batch` takes them."""
        return [(self.c, 2), (self.c_dot, 2), (self.c_ddot, 2), (self.w_ie_e, 1)]

    @classmethod
    def from_rows(cls, c: FloatArray, c_dot: FloatArray, c_ddot: FloatArray,
                  w_ie_e: FloatArray, batched: bool) -> FrameMotion:
        """Return the motion a core loop wrote: (N, 9) row-major matrices and (N, 3)."""
        n = c.shape[0]
        return cls(c=unbatch(c.reshape(n, 3, 3), batched),
                   c_dot=unbatch(c_dot.reshape(n, 3, 3), batched),
                   c_ddot=unbatch(c_ddot.reshape(n, 3, 3), batched),
                   w_ie_e=unbatch(w_ie_e, batched))

    def omega(self) -> FloatArray:
        """Return C_i^e C_e^i', the Earth-rate cross-product matrix [omega_ie^e x] it implies."""
        out: FloatArray = self.c.mT @ self.c_dot
        return out


# t - t0 in seconds (Groves' ECI), or the motion of any inertial frame.
EciTime: TypeAlias = ArrayLike | FrameMotion


def groves_motion(dt: ArrayLike, omega_ie: float = WGS84.omega_ie) -> FrameMotion:
    """Return the motion of Groves' ECI at t - t0 = dt (s): eq. 2.145 and its derivatives."""
    n, batched, (dt_,) = batch((as_scalars(dt, 'dt'), 0))
    c, c_dot, c_ddot, w = np.empty((n, 9)), np.empty((n, 9)), np.empty((n, 9)), np.empty((n, 3))
    _core.groves_motion(dt_, omega_ie, c, c_dot, c_ddot, w)
    return FrameMotion.from_rows(c, c_dot, c_ddot, w, batched)


def eci_dcm(dt: ArrayLike, omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """C_e^i at t - t0 = `dt` seconds (Groves eq. 2.145); its transpose is C_i^e."""
    return groves_motion(dt, omega_ie).c


def _eci(kind: int, inverse: bool, dt: EciTime, omega_ie: float | None,
         *args: tuple[str, FloatArray, int]) -> FloatArray:
    """One call of the core's ECEF <-> ECI loop on (name, array, core_ndim) arguments.

    The arrays' shapes are checked here; their finiteness by the loop as it reads them when
    it builds eq. 2.145 from a dt, or here before a motion (itself checked on construction).
    """
    named = [(name, x) for name, x, _ in args]
    items = [(x, core) for _, x, core in args]
    width = 9 if kind == _core.ATTITUDE else 3
    if isinstance(dt, FrameMotion):
        if omega_ie is not None:
            raise ValueError('omega_ie is the rate of a dt: a FrameMotion carries its own')
        if not all_finite(*(x for _, x in named)):
            refuse_non_finite(0, *named)
        n, batched, (c, c_dot, c_ddot, w, *xs) = batch(*dt.batch_items(), *items)
        x0, x1, x2 = _operands(xs)
        out = np.empty((n, width))
        _core.inertial(kind, inverse, c.reshape(-1, 9), c_dot.reshape(-1, 9),
                       c_ddot.reshape(-1, 9), w, x0, x1, x2, out)
    else:
        dt_ = as_scalars(dt, 'dt', check=False)
        n, batched, (dt_b, *xs) = batch((dt_, 0), *items)
        x0, x1, x2 = _operands(xs)
        out = np.empty((n, width))
        rate = WGS84.omega_ie if omega_ie is None else omega_ie
        bad = _core.groves(kind, inverse, dt_b, rate, x0, x1, x2, out)
        refuse_non_finite(bad, ('dt', dt_), *named)
    return unbatch(out.reshape(n, 3, 3) if width == 9 else out, batched)


def _operands(xs: list[FloatArray]) -> list[FloatArray]:
    """Return the core loop's three operands (r or omega or C_b, v, a), rows flat, r reused."""
    flat = [x.reshape(x.shape[0], -1) for x in xs]
    return flat + [flat[0]] * (3 - len(flat))


def _vec(value: ArrayLike, name: str) -> tuple[str, FloatArray, int]:
    return name, as_vectors(value, name, check=False), 1


def _mat(value: ArrayLike, name: str) -> tuple[str, FloatArray, int]:
    return name, as_matrices(value, name, check=False), 2


def ecef2eci_kinematics(r_eb_e: ArrayLike, v_eb_e: ArrayLike, a_eb_e: ArrayLike,
                        omega_eb_e: ArrayLike, c_b_e: ArrayLike, dt: EciTime,
                        omega_ie: float | None = None) -> tuple[FloatArray, ...]:
    """Return a whole state in the ECI frame: (r_ib^i, v_ib^i, a_ib^i, omega_ib^i, C_b^i).

    The same as ecef2eci, ecef2eciv, ecef2ecia, ecef2eci_rate and ecef2eci_attitude (eqs
    2.145-2.149) with the same `dt` (or FrameMotion) and `omega_ie`; for a dt in one pass
    over the batch with C_e^i built once per state.
    """
    args = [_vec(r_eb_e, 'r_eb_e'), _vec(v_eb_e, 'v_eb_e'), _vec(a_eb_e, 'a_eb_e'),
            _vec(omega_eb_e, 'omega_eb_e'), _mat(c_b_e, 'c_b_e')]
    if isinstance(dt, FrameMotion):
        # The core has no one-pass loop over a given motion: five passes, the same kernels.
        check_batch(*dt.batch_items(), *((x, core) for _, x, core in args))
        r, v, a, w, c = (x for _, x, _ in args)
        return (ecef2eci(r, dt, omega_ie), ecef2eciv(r, v, dt, omega_ie),
                ecef2ecia(r, v, a, dt, omega_ie), ecef2eci_rate(w, dt, omega_ie),
                ecef2eci_attitude(c, dt, omega_ie))
    dt_ = as_scalars(dt, 'dt', check=False)
    n, batched, (dt_b, r, v, a, w, c) = batch((dt_, 0), *((x, core) for _, x, core in args))
    outs = [np.empty((n, 3)) for _ in range(4)]
    c_i = np.empty((n, 9))
    rate = WGS84.omega_ie if omega_ie is None else omega_ie
    bad = _core.groves_kinematics(dt_b, rate, r, v, a, w, c.reshape(c.shape[0], 9),
                                  outs[0], outs[1], outs[2], outs[3], c_i)
    refuse_non_finite(bad, ('dt', dt_), *((name, x) for name, x, _ in args))
    return (*(unbatch(o, batched) for o in outs), unbatch(c_i.reshape(n, 3, 3), batched))


def ecef2eci(r_eb_e: ArrayLike, dt: EciTime, omega_ie: float | None = None) -> FloatArray:
    """r_ib^i = C_e^i r_eb^e (Groves eq. 2.146), metres."""
    return _eci(_core.R, False, dt, omega_ie, _vec(r_eb_e, 'r_eb_e'))


def ecef2eciv(r_eb_e: ArrayLike, v_eb_e: ArrayLike, dt: EciTime,
              omega_ie: float | None = None) -> FloatArray:
    """v_ib^i = C_e^i v_eb^e + C_e^i' r_eb^e (Groves eq. 2.147: C_e^i' = C_e^i Omega_ie), m/s."""
    return _eci(_core.V, False, dt, omega_ie, _vec(r_eb_e, 'r_eb_e'), _vec(v_eb_e, 'v_eb_e'))


def ecef2ecia(r_eb_e: ArrayLike, v_eb_e: ArrayLike, a_eb_e: ArrayLike, dt: EciTime,
              omega_ie: float | None = None) -> FloatArray:
    """a_ib^i = C_e^i a_eb^e + 2 C_e^i' v_eb^e + C_e^i'' r_eb^e (Groves eq. 2.148), m/s^2."""
    return _eci(_core.A, False, dt, omega_ie, _vec(r_eb_e, 'r_eb_e'), _vec(v_eb_e, 'v_eb_e'),
                _vec(a_eb_e, 'a_eb_e'))


def ecef2eci_rate(omega_eb_e: ArrayLike, dt: EciTime,
                  omega_ie: float | None = None) -> FloatArray:
    """omega_ib^i = C_e^i (omega_eb^e + omega_ie^e) (Groves eq. 2.149), rad/s."""
    return _eci(_core.RATE, False, dt, omega_ie, _vec(omega_eb_e, 'omega_eb_e'))


def ecef2eci_attitude(c_b_e: ArrayLike, dt: EciTime,
                      omega_ie: float | None = None) -> FloatArray:
    """C_b^i = C_e^i C_b^e (Groves section 2.5.1)."""
    return _eci(_core.ATTITUDE, False, dt, omega_ie, _mat(c_b_e, 'c_b_e'))


def eci2ecef(r_ib_i: ArrayLike, dt: EciTime, omega_ie: float | None = None) -> FloatArray:
    """r_eb^e = C_i^e r_ib^i (Groves eq. 2.146), metres."""
    return _eci(_core.R, True, dt, omega_ie, _vec(r_ib_i, 'r_ib_i'))


def eci2ecefv(r_ib_i: ArrayLike, v_ib_i: ArrayLike, dt: EciTime,
              omega_ie: float | None = None) -> FloatArray:
    """v_eb^e = C_i^e (v_ib^i - C_e^i' r_eb^e) (Groves eq. 2.147), m/s."""
    return _eci(_core.V, True, dt, omega_ie, _vec(r_ib_i, 'r_ib_i'), _vec(v_ib_i, 'v_ib_i'))


def eci2ecefa(r_ib_i: ArrayLike, v_ib_i: ArrayLike, a_ib_i: ArrayLike, dt: EciTime,
              omega_ie: float | None = None) -> FloatArray:
    """a_eb^e = C_i^e (a_ib^i - 2 C_e^i' v_eb^e - C_e^i'' r_eb^e) (Groves eq. 2.148), m/s^2."""
    return _eci(_core.A, True, dt, omega_ie, _vec(r_ib_i, 'r_ib_i'), _vec(v_ib_i, 'v_ib_i'),
                _vec(a_ib_i, 'a_ib_i'))


def eci2ecef_rate(omega_ib_i: ArrayLike, dt: EciTime,
                  omega_ie: float | None = None) -> FloatArray:
    """omega_eb^e = C_i^e omega_ib^i - omega_ie^e (Groves eq. 2.149), rad/s."""
    return _eci(_core.RATE, True, dt, omega_ie, _vec(omega_ib_i, 'omega_ib_i'))


def eci2ecef_attitude(c_b_i: ArrayLike, dt: EciTime,
                      omega_ie: float | None = None) -> FloatArray:
    """C_b^e = C_i^e C_b^i (Groves section 2.5.1)."""
    return _eci(_core.ATTITUDE, True, dt, omega_ie, _mat(c_b_i, 'c_b_i'))


# --- ECEF <-> NED ---------------------------------------------------------------------------

def _lat_lon(lat: ArrayLike, lon: ArrayLike) -> tuple[FloatArray, FloatArray]:
    lat_ = as_scalars(lat, 'lat')
    lon_ = as_scalars(lon, 'lon')
    check_batch((lat_, 0), (lon_, 0))
    if np.any(np.abs(lat_) > math.pi / 2):
        raise ValueError('lat must be within [-pi/2, pi/2] rad')
    return lat_, lon_


def ned_dcm(lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """C_e^n at geodetic latitude and longitude (rad), Groves eq. 2.150; C_n^e is its transpose."""
    n, batched, (lat_, lon_) = batch(*((x, 0) for x in _lat_lon(lat, lon)))
    out = np.empty((n, 3, 3))
    _core.ned_dcm(lat_, lon_, out)
    return unbatch(out, batched)


def _origin(lat0: float, lon0: float, h0: float,
            ellipsoid: Ellipsoid) -> tuple[FloatArray, FloatArray]:
    c_e_n = ned_dcm(lat0, lon0)
    if c_e_n.ndim != 2:
        raise ValueError('the origin must be one point')
    return geodetic2ecef(lat0, lon0, h0, ellipsoid), c_e_n


def ecef2ned(r_eb_e: ArrayLike, lat0: float, lon0: float, h0: float,
             ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """NED displacement (m) of ECEF position r_eb^e from the origin (lat0, lon0 rad, h0 m).

    r^n = C_e^n(lat0, lon0) (r_eb^e - r_e0^e), resolved in the NED axes at the origin.
    """
    r_e0, c_e_n = _origin(lat0, lon0, h0, ellipsoid)
    return ned_displacement(r_eb_e, r_e0, c_e_n)


def ned_displacement(r_eb_e: ArrayLike, r_e0_e: FloatArray, c_e_n: FloatArray) -> FloatArray:
    """Return C_e^n (r_eb^e - r_e0^e), m, for an origin already in ECEF with its C_e^n.

    The body of ecef2ned, for callers that convert many positions against one origin.
    """
    r_ = as_vectors(r_eb_e, 'r_eb_e', check=False)
    r0 = as_vectors(r_e0_e, 'r_e0_e')
    c = as_matrices(c_e_n, 'c_e_n')
    if r0.shape != (3,) or c.shape != (3, 3):
        raise ValueError('the origin must be one point: r_e0_e (3,) and c_e_n (3, 3)')
    n, batched, (r,) = batch((r_, 1))
    out = np.empty((n, 3))
    bad = _core.ned_displacement(r, np.ascontiguousarray(c), np.ascontiguousarray(r0), out)
    refuse_non_finite(bad, ('r_eb_e', r_))
    return unbatch(out, batched)


def ned2ecef(r_n: ArrayLike, lat0: float, lon0: float, h0: float,
             ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """ECEF position r_eb^e (m) of a NED displacement r^n (m) from (lat0, lon0 rad, h0 m)."""
    n, batched, (r,) = batch((as_vectors(r_n, 'r_n'), 1))
    r_e0, c_e_n = _origin(lat0, lon0, h0, ellipsoid)
    out = np.empty((n, 3))
    _core.ned2ecef(r, c_e_n, r_e0, out)
    return unbatch(out, batched)


def _resolve(v: FloatArray, lat: ArrayLike, lon: ArrayLike, inverse: bool) -> FloatArray:
    n, batched, (v_, lat_, lon_) = batch((v, 1), *((x, 0) for x in _lat_lon(lat, lon)))
    out = np.empty((n, 3))
    _core.ecef2nedv(v_, lat_, lon_, inverse, out)
    return unbatch(out, batched)


def ecef2nedv(v_e: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """Resolve vectors (velocity, acceleration) in NED: v^n = C_e^n v^e (Groves eq. 2.152)."""
    return _resolve(as_vectors(v_e, 'v_e'), lat, lon, False)


def ned2ecefv(v_n: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """Resolve NED vectors in ECEF: v^e = C_n^e v^n (Groves eq. 2.152)."""
    return _resolve(as_vectors(v_n, 'v_n'), lat, lon, True)


def transport_rate(v_eb_n: ArrayLike, lat: ArrayLike, h: ArrayLike,
                   ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """omega_en^n, the turn rate of a NED frame carried at velocity v_eb^n (Groves eq. 5.44).

    (v_E / (R_E + h), -v_N / (R_N + h), -v_E tan L / (R_E + h)), rad/s. Undefined at the
    poles, where tan L diverges: raises ValueError there.
    """
    n, batched, (v, lat_, h_) = batch((as_vectors(v_eb_n, 'v_eb_n'), 1),
                                      (as_scalars(lat, 'lat'), 0), (as_scalars(h, 'h'), 0))
    if np.any(np.abs(lat_) >= math.pi / 2):
        raise ValueError('the transport rate is undefined at the poles')
    out = np.empty((n, 3))
    _core.transport_rate(v, lat_, h_, ellipsoid.R0, ellipsoid.e2, out)
    return unbatch(out, batched)


def _ned_rate(w: FloatArray, lat: ArrayLike, lon: ArrayLike, omega_en_n: ArrayLike | None,
              inverse: bool) -> FloatArray:
    items = [(w, 1), *((x, 0) for x in _lat_lon(lat, lon))]
    if omega_en_n is not None:
        items.append((as_vectors(omega_en_n, 'omega_en_n'), 1))
    n, batched, arrays = batch(*items)
    w_en = arrays[3] if omega_en_n is not None else np.zeros((1, 3))
    out = np.empty((n, 3))
    _core.ned_rate(arrays[0], arrays[1], arrays[2], w_en, inverse, out)
    return unbatch(out, batched)


def ecef2ned_rate(omega_eb_e: ArrayLike, lat: ArrayLike, lon: ArrayLike,
                  omega_en_n: ArrayLike | None = None) -> FloatArray:
    """omega_nb^n = C_e^n omega_eb^e - omega_en^n (Groves eq. 2.153), rad/s.

    Leave `omega_en_n` None for a NED frame fixed to the Earth (no transport rate).
    """
    return _ned_rate(as_vectors(omega_eb_e, 'omega_eb_e'), lat, lon, omega_en_n, False)


def ned2ecef_rate(omega_nb_n: ArrayLike, lat: ArrayLike, lon: ArrayLike,
                  omega_en_n: ArrayLike | None = None) -> FloatArray:
    """omega_eb^e = C_n^e (omega_nb^n + omega_en^n) (Groves eq. 2.153), rad/s."""
    return _ned_rate(as_vectors(omega_nb_n, 'omega_nb_n'), lat, lon, omega_en_n, True)


def ecef2ned_attitude(c_b_e: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """C_b^n = C_e^n C_b^e (Groves section 2.5.2)."""
    n, batched, (c, lat_, lon_) = batch((as_matrices(c_b_e, 'c_b_e'), 2),
                                        *((x, 0) for x in _lat_lon(lat, lon)))
    out = np.empty((n, 3, 3))
    _core.ecef2ned_attitude(c, lat_, lon_, out)
    return unbatch(out, batched)


# ENU (REP 103) is the NED frame with its axes reordered: (E, N, U) = (N_2, N_1, -N_3), a
# proper rotation (180 deg about the North-East bisector) that is its own inverse, so it
# serves both directions, and for attitudes C_b^enu = C_NED_ENU C_b^ned.
C_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
C_NED_ENU.setflags(write=False)


def ned2enu(v_ned: ArrayLike) -> FloatArray:
    """Reorder NED components (N, E, D) of vectors (3,) or (N, 3) as ENU (E, N, U)."""
    n, batched, (v,) = batch((as_vectors(v_ned, 'v_ned'), 1))
    out = np.empty((n, 3))
    _core.matvec3(C_NED_ENU[None], v, False, out)
    return unbatch(out, batched)


def enu2ned(v_enu: ArrayLike) -> FloatArray:
    """Reorder ENU components (E, N, U) of vectors (3,) or (N, 3) as NED (N, E, D)."""
    return ned2enu(v_enu)


def geodetic2enu(lat: ArrayLike, lon: ArrayLike, h: ArrayLike, lat0: float, lon0: float,
                 h0: float, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """ENU displacement (m) of geodetic points (lat, lon rad, h m) from (lat0, lon0 rad, h0 m).

    REP 103's local frame with axes fixed at the origin, as robot_localization's fromLL
    answers: Groves eq. 2.112 to ECEF, then r^n = C_e^n(lat0, lon0) (r_eb^e - r_e0^e) reordered as
    ENU. Scalars give shape (3,), arrays of shape (N,) give (N, 3).
    """
    return ned2enu(ecef2ned(geodetic2ecef(lat, lon, h, ellipsoid), lat0, lon0, h0, ellipsoid))


def enu2geodetic(r_enu: ArrayLike, lat0: float, lon0: float, h0: float,
                 ellipsoid: Ellipsoid = WGS84) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Geodetic latitude, longitude (rad), height (m) of ENU displacements (m) from an origin.

    The inverse of geodetic2enu (robot_localization's toLL), the origin (lat0, lon0 rad, h0
    m). Raises ValueError for a displacement within 100 km of the Earth's centre.
    """
    return ecef2geodetic(ned2ecef(enu2ned(r_enu), lat0, lon0, h0, ellipsoid), ellipsoid)
