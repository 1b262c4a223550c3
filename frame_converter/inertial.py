"""ECEF <-> an inertial frame, for any model of the Earth's rotation: Groves' or GCRS.

An inertial frame i and the Earth-fixed frame e are related at each instant by R = C_e^i
and its time derivatives: r^i = R r^e, v^i = R v^e + R' r^e, a^i = R a^e + 2 R' v^e +
R'' r^e (Groves eqs 2.146-2.148 when R = C_e^i of eq. 2.145, where R' = R Omega_ie and
R'' = R Omega_ie Omega_ie), and omega_ib = R (omega_eb^e + omega_ie^e) (eq. 2.149).
`FrameMotion` holds R, R', R'' and omega_ie^e for one instant or a batch; `groves_motion`
builds them from eq. 2.145, `frame_converter.gcrs.gcrs_motion` from the IAU 2006/2000A
precession-nutation, the Earth rotation angle and polar motion. Each function checks its
arguments and makes one call into the compiled core, where the equations are coded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._arrays import as_matrices, as_scalars, as_vectors, batch, FloatArray, unbatch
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
    n, batched, (dt_,) = batch((as_scalars(dt, 'dt'), 0))
    c, c_dot, c_ddot, w = np.empty((n, 9)), np.empty((n, 9)), np.empty((n, 9)), np.empty((n, 3))
    _core.groves_motion(dt_, omega_ie, c, c_dot, c_ddot, w)
    return FrameMotion(c=unbatch(c.reshape(n, 3, 3), batched),
                       c_dot=unbatch(c_dot.reshape(n, 3, 3), batched),
                       c_ddot=unbatch(c_ddot.reshape(n, 3, 3), batched),
                       w_ie_e=unbatch(w, batched))


def _inertial(kind: int, inverse: bool, motion: FrameMotion,
              *args: tuple[FloatArray, int]) -> FloatArray:
    """One call of the core's ECEF <-> inertial loop; `args` are checked (array, core_ndim)."""
    n, batched, (c, c_dot, c_ddot, w, *xs) = batch(
        (motion.c, 2), (motion.c_dot, 2), (motion.c_ddot, 2), (motion.w_ie_e, 1), *args)
    m = [a.reshape(a.shape[0], -1) for a in (c, c_dot, c_ddot, w)]
    flat = [x.reshape(x.shape[0], -1) for x in xs]
    flat += [flat[0]] * (3 - len(flat))
    width = 9 if kind == _core.ATTITUDE else 3
    out = np.empty((n, width))
    _core.inertial(kind, inverse, m[0], m[1], m[2], m[3], flat[0], flat[1], flat[2], out)
    return unbatch(out.reshape(n, 3, 3) if width == 9 else out, batched)


def ecef2inertial(motion: FrameMotion, r_eb_e: ArrayLike) -> FloatArray:
    """r_ib^i = C_e^i r_eb^e, metres."""
    return _inertial(_core.R, False, motion, (as_vectors(r_eb_e, 'r_eb_e'), 1))


def ecef2inertialv(motion: FrameMotion, r_eb_e: ArrayLike, v_eb_e: ArrayLike) -> FloatArray:
    """v_ib^i = C_e^i v_eb^e + C_e^i' r_eb^e, m/s."""
    return _inertial(_core.V, False, motion, (as_vectors(r_eb_e, 'r_eb_e'), 1),
                     (as_vectors(v_eb_e, 'v_eb_e'), 1))


def ecef2inertiala(motion: FrameMotion, r_eb_e: ArrayLike, v_eb_e: ArrayLike,
                   a_eb_e: ArrayLike) -> FloatArray:
    """a_ib^i = C_e^i a_eb^e + 2 C_e^i' v_eb^e + C_e^i'' r_eb^e, m/s^2."""
    return _inertial(_core.A, False, motion, (as_vectors(r_eb_e, 'r_eb_e'), 1),
                     (as_vectors(v_eb_e, 'v_eb_e'), 1), (as_vectors(a_eb_e, 'a_eb_e'), 1))


def ecef2inertial_rate(motion: FrameMotion, omega_eb_e: ArrayLike) -> FloatArray:
    """omega_ib^i = C_e^i (omega_eb^e + omega_ie^e), rad/s."""
    return _inertial(_core.RATE, False, motion, (as_vectors(omega_eb_e, 'omega_eb_e'), 1))


def ecef2inertial_attitude(motion: FrameMotion, c_b_e: ArrayLike) -> FloatArray:
    """C_b^i = C_e^i C_b^e."""
    return _inertial(_core.ATTITUDE, False, motion, (as_matrices(c_b_e, 'c_b_e'), 2))


def inertial2ecef(motion: FrameMotion, r_ib_i: ArrayLike) -> FloatArray:
    """r_eb^e = C_i^e r_ib^i, metres."""
    return _inertial(_core.R, True, motion, (as_vectors(r_ib_i, 'r_ib_i'), 1))


def inertial2ecefv(motion: FrameMotion, r_ib_i: ArrayLike, v_ib_i: ArrayLike) -> FloatArray:
    """v_eb^e = C_i^e (v_ib^i - C_e^i' r_eb^e), m/s."""
    return _inertial(_core.V, True, motion, (as_vectors(r_ib_i, 'r_ib_i'), 1),
                     (as_vectors(v_ib_i, 'v_ib_i'), 1))


def inertial2ecefa(motion: FrameMotion, r_ib_i: ArrayLike, v_ib_i: ArrayLike,
                   a_ib_i: ArrayLike) -> FloatArray:
    """a_eb^e = C_i^e (a_ib^i - 2 C_e^i' v_eb^e - C_e^i'' r_eb^e), m/s^2."""
    return _inertial(_core.A, True, motion, (as_vectors(r_ib_i, 'r_ib_i'), 1),
                     (as_vectors(v_ib_i, 'v_ib_i'), 1), (as_vectors(a_ib_i, 'a_ib_i'), 1))


def inertial2ecef_rate(motion: FrameMotion, omega_ib_i: ArrayLike) -> FloatArray:
    """omega_eb^e = C_i^e omega_ib^i - omega_ie^e, rad/s."""
    return _inertial(_core.RATE, True, motion, (as_vectors(omega_ib_i, 'omega_ib_i'), 1))


def inertial2ecef_attitude(motion: FrameMotion, c_b_i: ArrayLike) -> FloatArray:
    """C_b^e = C_i^e C_b^i."""
    return _inertial(_core.ATTITUDE, True, motion, (as_matrices(c_b_i, 'c_b_i'), 2))
