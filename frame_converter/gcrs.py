"""ECEF (ITRS) <-> GCRS: the ECI everybody else means, IAU 2006/2000A through ERFA.

GCRS is the Geocentric Celestial Reference System. The celestial-to-terrestrial matrix is
ERFA's (the IAU SOFA routines): C_ITRS^GCRS = (W R3(ERA) Q)^T with Q = c2ixys(xys06a) (bias,
precession and nutation, IAU 2006/2000A, as c2i06a), ERA = era00(UT1) the Earth rotation angle and
W = pom00(xp, yp, s') the polar motion. Its derivatives, which the velocity, acceleration and
angular rate need, take the Earth rotation rate analytically and the precession-nutation
rate by a central difference of Q. Time stamps are UTC, seconds and nanoseconds since the
Unix epoch, with leap seconds as ERFA's tables have them; dUT1 = UT1 - UTC in seconds and
polar motion xp, yp in arcseconds come from the IERS bulletins.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import warnings

import erfa
import numpy as np
from numpy.typing import ArrayLike

from ._compiled import core as _core
from ._arrays import batch, FloatArray
from .frames import FrameMotion

__all__ = ['EarthOrientation', 'ERA_RATE', 'utc_julian_date', 'gcrs_motion', 'GcrsClock',
           'celestial_to_terrestrial_equinox', 'cip_xys']

ARCSEC = math.pi / (180.0 * 3600.0)   # rad
# d ERA / d UT1: 2 pi 1.00273781191135448 rad per UT1 day (IERS Conventions 2010, eq. 5.15).
ERA_RATE = 2.0 * math.pi * 1.00273781191135448 / 86400.0   # rad/s
# Half-width of the central difference of Q: the fastest nutation terms (days) make its
# truncation error negligible, and 1e-16 rounding over 2 minutes is 1e-18 rad/s.
_DQ_STEP = 60.0   # s
_DAY = 86400.0
_UNIX_EPOCH_JD = 2440587.5


@dataclass(frozen=True)
class EarthOrientation:
    """IERS Earth orientation parameters: dut1 = UT1 - UTC (s), xp, yp (arcsec)."""

    dut1: float = 0.0
    xp: float = 0.0
    yp: float = 0.0

    def __post_init__(self) -> None:
        for name in ('dut1', 'xp', 'yp'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite')
        if abs(self.dut1) > 1.0:
            raise ValueError('dut1 = UT1 - UTC is kept within +-0.9 s by leap seconds')
        if abs(self.xp) > 2.0 or abs(self.yp) > 2.0:
            raise ValueError("polar motion beyond +-2 arcsec is not the Earth's")


def utc_julian_date(sec: ArrayLike, nanosec: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Return ERFA's two-part UTC quasi Julian Date of Unix-epoch stamps (sec, nanosec).

    Unix time counts 86400 s a day; ERFA's UTC dates stretch the days that end in a leap
    second. The stamp is split into its day and its time of day, and erfa.dtf2d places that
    time in the day the way ERFA does.
    """
    s = np.asarray(sec)
    ns = np.asarray(nanosec)
    if not (np.issubdtype(s.dtype, np.integer) and np.issubdtype(ns.dtype, np.integer)):
        raise ValueError('sec and nanosec must be integers')
    days, sod = np.divmod(s.astype(np.int64), 86400)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', erfa.ErfaWarning)
        iy, im, iday, _ = erfa.jd2cal(_UNIX_EPOCH_JD + days.astype(np.float64), 0.0)
        seconds = (sod % 60).astype(np.float64) + ns.astype(np.float64) * 1e-9
        utc1, utc2 = erfa.dtf2d('UTC', iy, im, iday, sod // 3600, (sod % 3600) // 60,
                                seconds)
    return utc1, utc2


def _time_scales(utc1: FloatArray, utc2: FloatArray,
                 dut1: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    # ERFA warns of 'dubious years' beyond its leap-second table (the future): the
    # conversion still uses the last known TAI - UTC, as ERFA does.
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', erfa.ErfaWarning)
        tai1, tai2 = erfa.utctai(utc1, utc2)
        tt1, tt2 = erfa.taitt(tai1, tai2)
        ut11, ut12 = erfa.utcut1(utc1, utc2, dut1)
    return tt1, tt2, ut11, ut12


# The CIP coordinates X, Y and the CIO locator s are smooth in time: on a one-hour grid a
# cubic interpolant is within 1e-14 rad of the full IAU 2006/2000A series (the fastest
# nutation terms of note have periods of 5.6 and 13.7 days). The series is evaluated once
# per grid node (hours since J2000, TT) and kept, so a node converting messages pays for
# it once an hour rather than three times a message, and a long batch once an hour of
# its span.
_GRID_STEP = 1.0 / 24.0   # days
_J2000 = 2451545.0
_NODES: dict[int, tuple[float, float, float]] = {}
_MAX_NODES = 1 << 17      # 15 years of hourly nodes, 3 MB


def cip_xys(tt1: FloatArray, tt2: FloatArray,
            exact: bool = False) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return X, Y, s (rad) at TT dates: interpolated on the cached grid, or the series.

    The series is used directly when asked (`exact`), or when the dates are so sparse that
    their grid nodes not yet kept outnumber the dates themselves.
    """
    days = (np.asarray(tt1, dtype=np.float64) - _J2000) + np.asarray(tt2, dtype=np.float64)
    u = days / _GRID_STEP
    k = np.floor(u)
    needed = np.unique(k.astype(np.int64).reshape(-1, 1) + np.arange(-1, 3)).tolist()
    missing = [node for node in needed if node not in _NODES]
    if exact or len(missing) > max(days.size, 4):
        x, y, s = erfa.xys06a(tt1, tt2)
        return x, y, s
    if missing:
        if len(_NODES) + len(missing) > _MAX_NODES:
            _NODES.clear()
            missing = needed
        x, y, s = erfa.xys06a(_J2000, np.asarray(missing, dtype=np.float64) * _GRID_STEP)
        _NODES.update(zip(missing, zip(x.tolist(), y.tolist(), s.tolist())))
    nodes = np.array([_NODES[node] for node in needed])
    f = u - k
    # Four-point (cubic) Lagrange interpolation on nodes k-1 .. k+2, found among the
    # needed ones by position (they are sorted; a gap between dates skips nodes).
    index = np.searchsorted(needed, k.astype(np.int64))
    weights = (-f * (f - 1.0) * (f - 2.0) / 6.0, (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
               -(f + 1.0) * f * (f - 2.0) / 2.0, (f + 1.0) * f * (f - 1.0) / 6.0)
    xys = sum(w[..., None] * nodes[index + j - 1] for j, w in enumerate(weights))
    return xys[..., 0], xys[..., 1], xys[..., 2]


def _orientation(sec: ArrayLike, nanosec: ArrayLike, eop: EarthOrientation,
                 exact: bool) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                       FloatArray]:
    """Q (precession-nutation), Q' (1/s), Q'' (1/s^2), ERA (rad), W (polar motion) at stamps."""
    utc1, utc2 = utc_julian_date(sec, nanosec)
    tt1, tt2, ut11, ut12 = _time_scales(utc1, utc2, eop.dut1)
    h = _DQ_STEP / _DAY
    q = erfa.c2ixys(*cip_xys(tt1, tt2, exact))
    q_plus = erfa.c2ixys(*cip_xys(tt1, tt2 + h, exact))
    q_minus = erfa.c2ixys(*cip_xys(tt1, tt2 - h, exact))
    q_dot = (q_plus - q_minus) / (2.0 * _DQ_STEP)
    q_ddot = (q_plus - 2.0 * q + q_minus) / _DQ_STEP ** 2
    era = erfa.era00(ut11, ut12)
    w = erfa.pom00(eop.xp * ARCSEC, eop.yp * ARCSEC, erfa.sp00(tt1, tt2))
    return q, q_dot, q_ddot, era, w


def _assemble(q: ArrayLike, q_dot: ArrayLike, era: ArrayLike, w: ArrayLike) -> FrameMotion:
    """C_e^i = (W R3(ERA) Q)^T with its derivatives and omega_ie^e: one compiled call."""
    n, batched, (q_, qd_, era_, w_) = batch(
        (np.asarray(q, dtype=np.float64), 2), (np.asarray(q_dot, dtype=np.float64), 2),
        (np.asarray(era, dtype=np.float64), 0), (np.asarray(w, dtype=np.float64), 2))
    c, c_dot, c_ddot, w_ie = (np.empty((n, 9)), np.empty((n, 9)), np.empty((n, 9)),
                              np.empty((n, 3)))
    _core.gcrs_motion(q_.reshape(-1, 9), qd_.reshape(-1, 9), era_, w_.reshape(-1, 9),
                      ERA_RATE, c, c_dot, c_ddot, w_ie)
    return FrameMotion.from_rows(c, c_dot, c_ddot, w_ie, batched)


def gcrs_motion(sec: ArrayLike, nanosec: ArrayLike,
                eop: EarthOrientation = EarthOrientation(), exact: bool = False) -> FrameMotion:
    """Return C_ITRS^GCRS at UTC stamps (sec, nanosec), with its time derivatives.

    For one stamp or a batch (shapes () or (N,)). The result takes the place of `dt` in the
    ECEF <-> ECI conversions (`frame_converter.ecef2eci` and the rest); omega_ie^e is the
    Earth's angular velocity relative to GCRS, resolved in ITRS. The CIP's X, Y, s come from
    the hourly grid (within 1e-14 rad), or with `exact` from the full series at every stamp.
    """
    q, q_dot, _, era, w = _orientation(sec, nanosec, eop, exact)
    return _assemble(q, q_dot, era, w)


class GcrsClock:
    """GCRS motion for a stream of stamps, as a node converts them, from minute nodes.

    Q and W move smoothly (the fastest nutation terms of note have periods of days:
    Q'' < 3e-17 /s^2, its rate < 2e-22 /s^3), and ERA is linear in UT1 (IERS Conventions
    2010, eq. 5.15), with UT1 - UTC the constant dut1. So ERFA is asked once a minute, at
    the stamp's whole minute, and each stamp takes Q + Q' dt + Q'' dt^2 / 2, Q' + Q'' dt
    and ERA + ERA' dt from there (dt < 60 s): within 1e-12 rad of `gcrs_motion` at the
    stamp, its rate within 1e-17 /s. A leap second inside the minute is not modelled (Unix
    stamps cannot name it).
    """

    def __init__(self, eop: EarthOrientation) -> None:
        self._eop = eop
        self._node: int | None = None
        self._q = self._q_dot = self._q_ddot = self._w = np.eye(3).reshape(9)
        self._era = 0.0

    def node_terms(self, node: int) -> tuple[FloatArray, FloatArray, FloatArray, float,
                                             FloatArray]:
        """Return Q, Q', Q'' (9 each, row-major), ERA and W at the whole minute `node` (s).

        ERFA is asked when the minute changes; the terms are kept until the next one.
        """
        if node != self._node:
            q, q_dot, q_ddot, era, w = _orientation(node, 0, self._eop, False)
            self._q, self._q_dot = q.reshape(9), q_dot.reshape(9)
            self._q_ddot, self._w = q_ddot.reshape(9), w.reshape(9)
            self._era = float(era)
            self._node = node
        return self._q, self._q_dot, self._q_ddot, self._era, self._w


def celestial_to_terrestrial_equinox(sec: ArrayLike, nanosec: ArrayLike,
                                     eop: EarthOrientation = EarthOrientation()) -> FloatArray:
    """Return GCRS -> ITRS by the equinox route: W R3(GAST) NPB (pnm06a, gst06a).

    An independent path through ERFA to the same matrix, for checking the CIO route that
    `gcrs_motion` uses.
    """
    utc1, utc2 = utc_julian_date(sec, nanosec)
    tt1, tt2, ut11, ut12 = _time_scales(utc1, utc2, eop.dut1)
    npb = erfa.pnm06a(tt1, tt2)
    gst = erfa.gst06a(ut11, ut12, tt1, tt2)
    w = erfa.pom00(eop.xp * ARCSEC, eop.yp * ARCSEC, erfa.sp00(tt1, tt2))
    out: FloatArray = erfa.c2teqx(npb, gst, w)
    return out
