"""The gravity model: WGS-84 normal gravity g_b, in NED or ECEF axes (Groves section 2.4.7).

One model, for every frame: Somigliana's surface gravity (Groves eq. 2.134) with its height
terms down (eq. 2.139, second order in the height h, its latitude term f (1 - 2 sin^2 L)
included) and north (eq. 2.140), a vector in the NED axes of the geodetic latitude L; ECEF
takes it through C_n^e (eq. 2.150), as every other quantity of a message. Gravity here is the
gravitational attraction plus the centrifugal term of the Earth's rotation (eq. 2.133): what
an accelerometer at rest on the Earth measures as minus its specific force.

Chosen over Groves' other model, J2 gravitation plus the centrifugal term in ECEF axes
(eqs 2.142, 2.144), by their errors against the exact WGS-84 normal field (the closed form in
ellipsoidal coordinates, NIMA TR8350.2 eqs 4-1..4-6; test/test_gravity.py) for latitudes from
-90 to 90 deg and heights from -1 to +20 km:

    model                        vector       magnitude    direction
    Somigliana, eqs 2.134-2.140  1.6e-6 m/s^2 1.5e-6 m/s^2 9.5e-8 rad   (chosen)
    the same, down only          1.6e-4 m/s^2 1.5e-6 m/s^2 1.7e-5 rad
    J2 + centrifugal             1.2e-4 m/s^2 1.2e-4 m/s^2 6.3e-6 rad

The exact normal gravity is along the ellipsoid normal on the ellipsoid (it is an equipotential
surface of the normal field) and leans north or south of it with height, 1.6e-4 m/s^2 at
20 km and 45 deg: eq. 2.140 models that lean, a down-only vector does not. The J2 model's
error is the normal field's J4 term (largest at the poles). The height expansion's error
grows as h^3: 2e-5 m/s^2 at 50 km, 1.5e-4 at 100 km (where the J2 model becomes the better),
9e-3 at 400 km: this model is for the atmosphere, not for orbits.

Angles are radians, heights and positions metres (r_eb^e, ECEF), gravity m/s^2. Each function
takes one state or a batch (leading axis N), broadcasting scalars, checks its arguments, then
makes one call into the compiled core.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._compiled import core as _core
from ._arrays import as_scalars, as_vectors, batch, FloatArray, refuse_non_finite, unbatch
from .wgs84 import Ellipsoid, WGS84

__all__ = ['gravity_ned', 'gravity_ecef', 'normal_gravity']


def _constants(ellipsoid: Ellipsoid) -> tuple[float, float, float, float, float, float]:
    return (ellipsoid.R0, ellipsoid.e2, ellipsoid.omega_ie, ellipsoid.mu, ellipsoid.gamma_e,
            ellipsoid.somigliana_k)


def gravity_ned(lat: ArrayLike, h: ArrayLike, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """Gravity g_b^n (m/s^2) in NED axes at geodetic latitude `lat` (rad) and height `h` (m).

    North -8.08e-9 h sin 2L (Groves eq. 2.140), east zero, down by eqs 2.134 and 2.139; it
    does not depend on the longitude. Scalars give shape (3,), arrays of shape (N,) give
    (N, 3). Within 1.6e-6 m/s^2 of the exact WGS-84 normal gravity from -1 to +20 km.
    """
    n, batched, (lat_, h_) = batch((as_scalars(lat, 'lat'), 0), (as_scalars(h, 'h'), 0))
    if np.any(np.abs(lat_) > math.pi / 2):
        raise ValueError('lat must be within [-pi/2, pi/2] rad')
    out = np.empty((n, 3))
    _core.gravity_ned(lat_, h_, *_constants(ellipsoid), out)
    return unbatch(out, batched)


def gravity_ecef(r_eb_e: ArrayLike, ellipsoid: Ellipsoid = WGS84,
                 iterations: int = 2) -> FloatArray:
    """Gravity g_b^e (m/s^2) in ECEF axes at the ECEF position r_eb^e (m).

    The NED vector of `gravity_ned` at the position's geodetic latitude and height
    (`ecef2geodetic`'s Bowring iteration, `iterations` steps), turned by C_n^e (Groves
    eq. 2.150). One position (3,) gives (3,), a batch (N, 3) gives (N, 3). Raises ValueError
    for positions within 100 km of the Earth's centre (`MIN_GEOCENTRIC_RADIUS`), where the
    geodetic latitude is not unique.
    """
    r_ = as_vectors(r_eb_e, 'r_eb_e', check=False)
    n, batched, (r,) = batch((r_, 1))
    out = np.empty((n, 3))
    bad, centre = _core.gravity_ecef(r, *_constants(ellipsoid), iterations, out)
    refuse_non_finite(bad, ('r_eb_e', r_))
    if centre >= 0:
        raise ValueError(f'r_eb_e is within {_core.MIN_GEOCENTRIC_RADIUS / 1e3:.0f} km of the '
                         f'Earth centre: latitude is undefined')
    return unbatch(out, batched)


def normal_gravity(lat: ArrayLike, h: ArrayLike, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """Magnitude |g_b| (m/s^2) of `gravity_ned` at geodetic latitude `lat` (rad), height `h` (m).

    On the ellipsoid it is Somigliana's formula (Groves eq. 2.134): 9.7803253359 m/s^2 on the
    equator, 9.8321849378 m/s^2 at the poles. Scalars give a scalar, shape (N,) gives (N,).
    """
    g = gravity_ned(lat, h, ellipsoid)
    result: FloatArray = np.sqrt(np.einsum('...i,...i->...', g, g))
    return result
