"""Groves' frame transformations: ECEF <-> ECI (eqs 2.145-2.149), ECEF <-> NED (2.150-2.153).

Notation follows Groves: r_eb^e is the position of body b relative to the Earth frame e,
resolved in e axes; v, a, omega likewise. Frames: e = ECEF (REP 105 `earth`), i = ECI (a frame
that coincided with ECEF at t0 and does not rotate), n = local navigation frame, NED. Units:
metres, seconds, radians. Every function takes one state, vectors of shape (3,), or a batch,
shape (N, 3) with times, latitudes and longitudes of shape (N,), broadcasting scalars.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import as_matrices, as_scalars, as_vectors, batched, check_batch, FloatArray, \
    matrices_from, matvec, vectors_from
from .rotations import _elementary, compose_rotations
from .wgs84 import Ellipsoid, geodetic2ecef, radii_of_curvature, WGS84

__all__ = [
    'elapsed_seconds', 'split_seconds',
    'eci_dcm', 'ecef2eci', 'ecef2eciv', 'ecef2ecia', 'ecef2eci_rate', 'ecef2eci_attitude',
    'eci2ecef', 'eci2ecefv', 'eci2ecefa', 'eci2ecef_rate', 'eci2ecef_attitude',
    'ned_dcm', 'ecef2ned', 'ned_displacement', 'ned2ecef', 'ecef2nedv', 'ned2ecefv',
    'transport_rate',
    'ecef2ned_rate', 'ned2ecef_rate', 'ecef2ned_attitude', 'C_NED_ENU', 'ned2enu', 'enu2ned',
    'tracking_dcm_enu', 'tracking2enu',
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

def eci_dcm(dt: ArrayLike, omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """C_e^i at t - t0 = `dt` seconds (Groves eq. 2.145); its transpose is C_i^e."""
    return _elementary(-omega_ie * as_scalars(dt, 'dt'), 3)


def _earth_rotation(dt: ArrayLike, omega_ie: float) -> tuple[FloatArray, FloatArray]:
    dt_ = as_scalars(dt, 'dt')
    angle = omega_ie * dt_
    return np.cos(angle), np.sin(angle)


def _turn_z(v: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """Components of v after C = [[c, -s, 0], [s, c, 0], [0, 0, 1]], written out for speed."""
    x, y = v[..., 0], v[..., 1]
    return vectors_from(c * x - s * y, s * x + c * y, v[..., 2])


def _turn_z_rows(m: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """C m for matrices m (…, 3, 3), C as in _turn_z: its rows mix, row 3 stays."""
    out = np.empty(np.broadcast_shapes(m.shape, np.shape(c) + (1, 1)))
    c_ = np.asarray(c)[..., None]
    s_ = np.asarray(s)[..., None]
    out[..., 0, :] = c_ * m[..., 0, :] - s_ * m[..., 1, :]
    out[..., 1, :] = s_ * m[..., 0, :] + c_ * m[..., 1, :]
    out[..., 2, :] = m[..., 2, :]
    return out


def _earth_rate_cross(v: FloatArray, omega_ie: float) -> FloatArray:
    """Omega_ie v = (0, 0, omega_ie) x v, the same in e and i axes."""
    return vectors_from(-omega_ie * v[..., 1], omega_ie * v[..., 0], 0.0)


@batched(r_eb_e=1, dt=0)
def ecef2eci(r_eb_e: ArrayLike, dt: ArrayLike,
             omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """r_ib^i = C_e^i r_eb^e (Groves eq. 2.146), metres."""
    r = as_vectors(r_eb_e, 'r_eb_e')
    check_batch((r, 1), (np.asarray(dt), 0))
    return _turn_z(r, *_earth_rotation(dt, omega_ie))


@batched(r_eb_e=1, v_eb_e=1, dt=0)
def ecef2eciv(r_eb_e: ArrayLike, v_eb_e: ArrayLike, dt: ArrayLike,
              omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """v_ib^i = C_e^i (v_eb^e + Omega_ie^e r_eb^e) (Groves eq. 2.147), m/s."""
    r = as_vectors(r_eb_e, 'r_eb_e')
    v = as_vectors(v_eb_e, 'v_eb_e')
    check_batch((r, 1), (v, 1), (np.asarray(dt), 0))
    return _turn_z(v + _earth_rate_cross(r, omega_ie), *_earth_rotation(dt, omega_ie))


@batched(r_eb_e=1, v_eb_e=1, a_eb_e=1, dt=0)
def ecef2ecia(r_eb_e: ArrayLike, v_eb_e: ArrayLike, a_eb_e: ArrayLike, dt: ArrayLike,
              omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """a_ib^i = C_e^i (a_eb^e + 2 Omega_ie v_eb^e + Omega_ie Omega_ie r_eb^e) (eq. 2.148)."""
    r = as_vectors(r_eb_e, 'r_eb_e')
    v = as_vectors(v_eb_e, 'v_eb_e')
    a = as_vectors(a_eb_e, 'a_eb_e')
    check_batch((r, 1), (v, 1), (a, 1), (np.asarray(dt), 0))
    total = a + 2.0 * _earth_rate_cross(v, omega_ie) \
        + _earth_rate_cross(_earth_rate_cross(r, omega_ie), omega_ie)
    return _turn_z(total, *_earth_rotation(dt, omega_ie))


@batched(omega_eb_e=1, dt=0)
def ecef2eci_rate(omega_eb_e: ArrayLike, dt: ArrayLike,
                  omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """omega_ib^i = C_e^i (omega_eb^e + (0, 0, omega_ie)) (Groves eq. 2.149), rad/s."""
    w = as_vectors(omega_eb_e, 'omega_eb_e')
    check_batch((w, 1), (np.asarray(dt), 0))
    return _turn_z(w + np.array([0.0, 0.0, omega_ie]), *_earth_rotation(dt, omega_ie))


@batched(c_b_e=2, dt=0)
def ecef2eci_attitude(c_b_e: ArrayLike, dt: ArrayLike,
                      omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """C_b^i = C_e^i C_b^e (Groves section 2.5.1)."""
    c = as_matrices(c_b_e, 'c_b_e')
    check_batch((c, 2), (np.asarray(dt), 0))
    return _turn_z_rows(c, *_earth_rotation(dt, omega_ie))


@batched(r_ib_i=1, dt=0)
def eci2ecef(r_ib_i: ArrayLike, dt: ArrayLike,
             omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """r_eb^e = C_i^e r_ib^i (Groves eq. 2.146), metres."""
    r = as_vectors(r_ib_i, 'r_ib_i')
    check_batch((r, 1), (np.asarray(dt), 0))
    c, s = _earth_rotation(dt, omega_ie)
    return _turn_z(r, c, -s)


@batched(r_ib_i=1, v_ib_i=1, dt=0)
def eci2ecefv(r_ib_i: ArrayLike, v_ib_i: ArrayLike, dt: ArrayLike,
              omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """v_eb^e = C_i^e (v_ib^i - Omega_ie^i r_ib^i) (Groves eq. 2.147), m/s."""
    r = as_vectors(r_ib_i, 'r_ib_i')
    v = as_vectors(v_ib_i, 'v_ib_i')
    check_batch((r, 1), (v, 1), (np.asarray(dt), 0))
    c, s = _earth_rotation(dt, omega_ie)
    return _turn_z(v - _earth_rate_cross(r, omega_ie), c, -s)


@batched(r_ib_i=1, v_ib_i=1, a_ib_i=1, dt=0)
def eci2ecefa(r_ib_i: ArrayLike, v_ib_i: ArrayLike, a_ib_i: ArrayLike, dt: ArrayLike,
              omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """a_eb^e = C_i^e (a_ib^i - 2 Omega_ie v_ib^i + Omega_ie Omega_ie r_ib^i) (eq. 2.148)."""
    r = as_vectors(r_ib_i, 'r_ib_i')
    v = as_vectors(v_ib_i, 'v_ib_i')
    a = as_vectors(a_ib_i, 'a_ib_i')
    check_batch((r, 1), (v, 1), (a, 1), (np.asarray(dt), 0))
    total = a - 2.0 * _earth_rate_cross(v, omega_ie) \
        + _earth_rate_cross(_earth_rate_cross(r, omega_ie), omega_ie)
    c, s = _earth_rotation(dt, omega_ie)
    return _turn_z(total, c, -s)


@batched(omega_ib_i=1, dt=0)
def eci2ecef_rate(omega_ib_i: ArrayLike, dt: ArrayLike,
                  omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """omega_eb^e = C_i^e (omega_ib^i - (0, 0, omega_ie)) (Groves eq. 2.149), rad/s."""
    w = as_vectors(omega_ib_i, 'omega_ib_i')
    check_batch((w, 1), (np.asarray(dt), 0))
    c, s = _earth_rotation(dt, omega_ie)
    return _turn_z(w - np.array([0.0, 0.0, omega_ie]), c, -s)


@batched(c_b_i=2, dt=0)
def eci2ecef_attitude(c_b_i: ArrayLike, dt: ArrayLike,
                      omega_ie: float = WGS84.omega_ie) -> FloatArray:
    """C_b^e = C_i^e C_b^i (Groves section 2.5.1)."""
    c = as_matrices(c_b_i, 'c_b_i')
    check_batch((c, 2), (np.asarray(dt), 0))
    cos, sin = _earth_rotation(dt, omega_ie)
    return _turn_z_rows(c, cos, -sin)


# --- ECEF <-> NED ---------------------------------------------------------------------------

def _lat_lon(lat: ArrayLike, lon: ArrayLike) -> tuple[FloatArray, FloatArray]:
    lat_ = as_scalars(lat, 'lat')
    lon_ = as_scalars(lon, 'lon')
    check_batch((lat_, 0), (lon_, 0))
    if np.any(np.abs(lat_) > math.pi / 2):
        raise ValueError('lat must be within [-pi/2, pi/2] rad')
    return lat_, lon_


def ned_dcm(lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """C_e^n at geodetic latitude and longitude (rad) (Groves eq. 2.150); C_n^e is its transpose.

    Written out rather than composed from rotations, as the batch paths use it per state.
    """
    lat_, lon_ = _lat_lon(lat, lon)
    sl, cl = np.sin(lat_), np.cos(lat_)
    so, co = np.sin(lon_), np.cos(lon_)
    return matrices_from([[-sl * co, -sl * so, cl], [-so, co, 0.0],
                          [-cl * co, -cl * so, -sl]])


def ecef2ned(r_eb_e: ArrayLike, lat0: float, lon0: float, h0: float,
             ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """NED displacement (m) of ECEF position r_eb^e from the origin (lat0, lon0 rad, h0 m).

    r^n = C_e^n(lat0, lon0) (r_eb^e - r_e0^e), resolved in the NED axes at the origin,
    computed as C r - C r_e0 so that a batch is read once, with no temporary of its size;
    the rounding this adds is an ulp of the geocentric distance (1e-9 m at the surface).
    """
    c_e_n = ned_dcm(lat0, lon0)
    if c_e_n.ndim != 2:
        raise ValueError('the origin must be one point')
    return ned_displacement(r_eb_e, geodetic2ecef(lat0, lon0, h0, ellipsoid), c_e_n)


def ned_displacement(r_eb_e: ArrayLike, r_e0_e: FloatArray, c_e_n: FloatArray) -> FloatArray:
    """Return C_e^n (r_eb^e - r_e0^e), m, for an origin already in ECEF with its C_e^n.

    The body of ecef2ned, for callers that convert many positions against one origin.
    """
    r = as_vectors(r_eb_e, 'r_eb_e')
    offset = c_e_n @ r_e0_e
    if r.ndim == 1:
        one: FloatArray = c_e_n @ r - offset
        return one
    # C r^T is (3, N) with contiguous rows: the offset is taken off there, and the
    # transpose hands back (N, 3) without a copy, as matvec does.
    rows: FloatArray = c_e_n @ r.T
    rows -= offset[:, None]
    return rows.T


@batched(r_n=1)
def ned2ecef(r_n: ArrayLike, lat0: float, lon0: float, h0: float,
             ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """ECEF position r_eb^e (m) of a NED displacement r^n (m) from (lat0, lon0 rad, h0 m)."""
    r = as_vectors(r_n, 'r_n')
    origin = geodetic2ecef(lat0, lon0, h0, ellipsoid)
    return origin + matvec(ned_dcm(lat0, lon0).mT, r)


@batched(v_e=1, lat=0, lon=0)
def ecef2nedv(v_e: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """Resolve vectors (velocity, acceleration) in NED: v^n = C_e^n v^e (Groves eq. 2.152)."""
    v = as_vectors(v_e, 'v_e')
    c = ned_dcm(lat, lon)
    check_batch((v, 1), (c, 2))
    return matvec(c, v)


@batched(v_n=1, lat=0, lon=0)
def ned2ecefv(v_n: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """Resolve NED vectors in ECEF: v^e = C_n^e v^n (Groves eq. 2.152)."""
    v = as_vectors(v_n, 'v_n')
    c = ned_dcm(lat, lon)
    check_batch((v, 1), (c, 2))
    return matvec(c.mT, v)


def transport_rate(v_eb_n: ArrayLike, lat: ArrayLike, h: ArrayLike,
                   ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """omega_en^n, the turn rate of a NED frame carried at velocity v_eb^n (Groves eq. 5.44).

    (v_E / (R_E + h), -v_N / (R_N + h), -v_E tan L / (R_E + h)), rad/s. Undefined at the
    poles, where tan L diverges: raises ValueError there.
    """
    v = as_vectors(v_eb_n, 'v_eb_n')
    lat_ = as_scalars(lat, 'lat')
    h_ = as_scalars(h, 'h')
    check_batch((v, 1), (lat_, 0), (h_, 0))
    if np.any(np.abs(lat_) >= math.pi / 2):
        raise ValueError('the transport rate is undefined at the poles')
    r_n, r_e = radii_of_curvature(lat_, ellipsoid)
    v_n, v_e = v[..., 0], v[..., 1]
    east = v_e / (r_e + h_)
    return vectors_from(east, -v_n / (r_n + h_), -east * np.tan(lat_))


def ecef2ned_rate(omega_eb_e: ArrayLike, lat: ArrayLike, lon: ArrayLike,
                  omega_en_n: ArrayLike | None = None) -> FloatArray:
    """omega_nb^n = C_e^n omega_eb^e - omega_en^n (Groves eq. 2.153), rad/s.

    Leave `omega_en_n` None for a NED frame fixed to the Earth (no transport rate).
    """
    w = ecef2nedv(omega_eb_e, lat, lon)
    if omega_en_n is None:
        return w
    wen = as_vectors(omega_en_n, 'omega_en_n')
    check_batch((w, 1), (wen, 1))
    return w - wen


def ned2ecef_rate(omega_nb_n: ArrayLike, lat: ArrayLike, lon: ArrayLike,
                  omega_en_n: ArrayLike | None = None) -> FloatArray:
    """omega_eb^e = C_n^e (omega_nb^n + omega_en^n) (Groves eq. 2.153), rad/s."""
    w = as_vectors(omega_nb_n, 'omega_nb_n')
    if omega_en_n is not None:
        wen = as_vectors(omega_en_n, 'omega_en_n')
        check_batch((w, 1), (wen, 1))
        w = w + wen
    return ned2ecefv(w, lat, lon)


def ecef2ned_attitude(c_b_e: ArrayLike, lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """C_b^n = C_e^n C_b^e (Groves section 2.5.2)."""
    c = as_matrices(c_b_e, 'c_b_e')
    cen = ned_dcm(lat, lon)
    check_batch((c, 2), (cen, 2))
    return cen @ c


# ENU (REP 103) is the NED frame with its axes reordered: (E, N, U) = (N_2, N_1, -N_3), a
# proper rotation (180 deg about the North-East bisector) that is its own inverse, so it
# serves both directions, and for attitudes C_b^enu = C_NED_ENU C_b^ned.
C_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
C_NED_ENU.setflags(write=False)


def ned2enu(v_ned: ArrayLike) -> FloatArray:
    """Reorder NED components (N, E, D) of vectors (3,) or (N, 3) as ENU (E, N, U)."""
    v = as_vectors(v_ned, 'v_ned')
    return vectors_from(v[..., 1], v[..., 0], -v[..., 2])


def enu2ned(v_enu: ArrayLike) -> FloatArray:
    """Reorder ENU components (E, N, U) of vectors (3,) or (N, 3) as NED (N, E, D)."""
    return ned2enu(v_enu)


# --- tracking frame -------------------------------------------------------------------------

# Axes of the frame reached by a rotation of 180 degrees about (0, 1, 1)/sqrt(2): it carries
# the axes (x, y, z) of the seed's intermediate frame to (-E, U, N), so the tracking frame's
# second rotation is a plain rotation about axis 2 followed by this relabelling.
_RELABEL = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def tracking_dcm_enu(phi: ArrayLike, theta: ArrayLike) -> FloatArray:
    """C_b^enu of a tracking frame whose axis b1 points along the line of sight.

    `phi` is the line of sight's angle from the local vertical (zenith angle) and `theta`
    its horizontal angle measured from West towards North, both radians; so azimuth (from
    North through East) is theta - pi/2 and elevation is pi/2 - phi. Built, as in seed 002
    Problem 1, from successive elementary rotations: b -> c is a turn about b3 by
    phi - pi/2, c -> ENU a turn about c2 by theta and an axis relabelling.
    """
    phi_ = as_scalars(phi, 'phi')
    theta_ = as_scalars(theta, 'theta')
    check_batch((phi_, 0), (theta_, 0))
    c_b_c = compose_rotations([(3, phi_ - math.pi / 2)])
    c_c_enu = _RELABEL @ compose_rotations([(2, theta_)])
    return c_c_enu @ c_b_c


def tracking2enu(d: ArrayLike, phi: ArrayLike, theta: ArrayLike) -> FloatArray:
    """ENU components of a vector of length `d` along the tracking frame's axis b1.

    See `tracking_dcm_enu` for the angles; the result has the unit of `d`.
    """
    d_ = as_scalars(d, 'd')
    dcm = tracking_dcm_enu(phi, theta)
    check_batch((d_, 0), (dcm, 2))
    return dcm[..., :, 0] * d_[..., None]
