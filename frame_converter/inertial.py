"""ECEF <-> an inertial frame, for any model of the Earth's rotation: Groves' or GCRS.

An inertial frame i and the Earth-fixed frame e are related at each instant by R = C_e^i
and its time derivatives: r^i = R r^e, v^i = R v^e + R' r^e, a^i = R a^e + 2 R' v^e +
R'' r^e (Groves eqs 2.146-2.148 when R = C_e^i of eq. 2.145, where R' = R Omega_ie and
R'' = R Omega_ie Omega_ie), and omega_ib = R (omega_eb^e + omega_ie^e) (eq. 2.149).
`FrameMotion` holds R, R', R'' and omega_ie^e for one instant or a batch; `groves_motion`
builds them from eq. 2.145, `frame_converter.gcrs.gcrs_motion` from the IAU 2006/2000A
precession-nutation, the Earth rotation angle and polar motion. The functions with a
leading underscore are unchecked kernels of the public ones, for the per-message converter.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import as_matrices, as_vectors, check_batch, FloatArray, matvec
from .frames import eci_dcm
from .rotations import skew
from .wgs84 import WGS84

__all__ = ['FrameMotion', 'groves_motion', 'ecef2inertial', 'ecef2inertialv',
           'ecef2inertiala', 'ecef2inertial_rate', 'ecef2inertial_attitude', 'inertial2ecef',
           'inertial2ecefv', 'inertial2ecefa', 'inertial2ecef_rate', 'inertial2ecef_attitude']


@dataclass(frozen=True)
class FrameMotion:
    """C_e^i and its first and second time derivatives (1/s, 1/s^2), and omega_ie^e (rad/s).

    Shapes (3, 3) and (3,) for one instant, (N, 3, 3) and (N, 3) for a batch.
    """

    c: FloatArray
    c_dot: FloatArray
    c_ddot: FloatArray
    w_ie_e: FloatArray

    def omega(self) -> FloatArray:
        """Return C_i^e C_e^i', the Earth-rate cross-product matrix [omega_ie^e x] it implies."""
        out: FloatArray = self.c.mT @ self.c_dot
        return out


def groves_motion(dt: ArrayLike, omega_ie: float = WGS84.omega_ie) -> FrameMotion:
    """Return the motion of Groves' ECI at t - t0 = dt (s): eq. 2.145 and its derivatives."""
    c = eci_dcm(dt, omega_ie)
    w, om, om2 = _earth_rate(omega_ie)
    return FrameMotion(c=c, c_dot=c @ om, c_ddot=c @ om2,
                       w_ie_e=w if c.ndim == 2 else np.broadcast_to(w, c.shape[:-1]).copy())


@functools.lru_cache(maxsize=8)
def _earth_rate(omega_ie: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    # omega_ie^e, Omega_ie and Omega_ie^2 depend on the rate only: built once per rate,
    # read-only since they are shared.
    w = np.array([0.0, 0.0, omega_ie])
    om = skew(w)
    om2 = om @ om
    for arr in (w, om, om2):
        arr.setflags(write=False)
    return w, om, om2


def _check(motion: FrameMotion, *vectors: FloatArray) -> None:
    check_batch((motion.c, 2), *((v, 1) for v in vectors))


def ecef2inertial(motion: FrameMotion, r_eb_e: ArrayLike) -> FloatArray:
    """r_ib^i = C_e^i r_eb^e, metres."""
    r = as_vectors(r_eb_e, 'r_eb_e')
    _check(motion, r)
    return _ecef2inertial(motion, r)


def _ecef2inertial(motion: FrameMotion, r: FloatArray) -> FloatArray:
    return matvec(motion.c, r)


def ecef2inertialv(motion: FrameMotion, r_eb_e: ArrayLike, v_eb_e: ArrayLike) -> FloatArray:
    """v_ib^i = C_e^i v_eb^e + C_e^i' r_eb^e, m/s."""
    r = as_vectors(r_eb_e, 'r_eb_e')
    v = as_vectors(v_eb_e, 'v_eb_e')
    _check(motion, r, v)
    return _ecef2inertialv(motion, r, v)


def _ecef2inertialv(motion: FrameMotion, r: FloatArray, v: FloatArray) -> FloatArray:
    return matvec(motion.c, v) + matvec(motion.c_dot, r)


def ecef2inertiala(motion: FrameMotion, r_eb_e: ArrayLike, v_eb_e: ArrayLike,
                   a_eb_e: ArrayLike) -> FloatArray:
    """a_ib^i = C_e^i a_eb^e + 2 C_e^i' v_eb^e + C_e^i'' r_eb^e, m/s^2."""
    r = as_vectors(r_eb_e, 'r_eb_e')
    v = as_vectors(v_eb_e, 'v_eb_e')
    a = as_vectors(a_eb_e, 'a_eb_e')
    _check(motion, r, v, a)
    return _ecef2inertiala(motion, r, v, a)


def _ecef2inertiala(motion: FrameMotion, r: FloatArray, v: FloatArray,
                    a: FloatArray) -> FloatArray:
    return matvec(motion.c, a) + 2.0 * matvec(motion.c_dot, v) + matvec(motion.c_ddot, r)


def ecef2inertial_rate(motion: FrameMotion, omega_eb_e: ArrayLike) -> FloatArray:
    """omega_ib^i = C_e^i (omega_eb^e + omega_ie^e), rad/s."""
    w = as_vectors(omega_eb_e, 'omega_eb_e')
    _check(motion, w)
    return _ecef2inertial_rate(motion, w)


def _ecef2inertial_rate(motion: FrameMotion, w: FloatArray) -> FloatArray:
    return matvec(motion.c, w + motion.w_ie_e)


def ecef2inertial_attitude(motion: FrameMotion, c_b_e: ArrayLike) -> FloatArray:
    """C_b^i = C_e^i C_b^e."""
    c = as_matrices(c_b_e, 'c_b_e')
    check_batch((motion.c, 2), (c, 2))
    out: FloatArray = motion.c @ c
    return out


def inertial2ecef(motion: FrameMotion, r_ib_i: ArrayLike) -> FloatArray:
    """r_eb^e = C_i^e r_ib^i, metres."""
    r = as_vectors(r_ib_i, 'r_ib_i')
    _check(motion, r)
    return matvec(motion.c.mT, r)


def inertial2ecefv(motion: FrameMotion, r_ib_i: ArrayLike, v_ib_i: ArrayLike) -> FloatArray:
    """v_eb^e = C_i^e (v_ib^i - C_e^i' r_eb^e), m/s."""
    r_e = inertial2ecef(motion, r_ib_i)
    v = as_vectors(v_ib_i, 'v_ib_i')
    _check(motion, v)
    return matvec(motion.c.mT, v - matvec(motion.c_dot, r_e))


def inertial2ecefa(motion: FrameMotion, r_ib_i: ArrayLike, v_ib_i: ArrayLike,
                   a_ib_i: ArrayLike) -> FloatArray:
    """a_eb^e = C_i^e (a_ib^i - 2 C_e^i' v_eb^e - C_e^i'' r_eb^e), m/s^2."""
    r_e = inertial2ecef(motion, r_ib_i)
    v_e = inertial2ecefv(motion, r_ib_i, v_ib_i)
    a = as_vectors(a_ib_i, 'a_ib_i')
    _check(motion, a)
    return matvec(motion.c.mT, a - 2.0 * matvec(motion.c_dot, v_e)
                  - matvec(motion.c_ddot, r_e))


def inertial2ecef_rate(motion: FrameMotion, omega_ib_i: ArrayLike) -> FloatArray:
    """omega_eb^e = C_i^e omega_ib^i - omega_ie^e, rad/s."""
    w = as_vectors(omega_ib_i, 'omega_ib_i')
    _check(motion, w)
    return matvec(motion.c.mT, w) - motion.w_ie_e


def inertial2ecef_attitude(motion: FrameMotion, c_b_i: ArrayLike) -> FloatArray:
    """C_b^e = C_i^e C_b^i."""
    c = as_matrices(c_b_i, 'c_b_i')
    check_batch((motion.c, 2), (c, 2))
    out: FloatArray = motion.c.mT @ c
    return out
