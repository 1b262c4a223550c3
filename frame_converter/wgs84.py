"""The WGS-84 Earth model: constants, radii of curvature, geodetic <-> ECEF position.

Angles are radians; lengths are metres. Latitude L is geodetic, longitude lambda is positive
east, h is the height above the ellipsoid. Positions are r_eb^e, ECEF (REP 105 `earth`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from ._compiled import core as _core
from ._arrays import as_scalars, as_vectors, batch, FloatArray, refuse_non_finite, unbatch

__all__ = ['Ellipsoid', 'WGS84', 'MIN_GEOCENTRIC_RADIUS', 'NEAR_CENTRE', 'radii_of_curvature',
           'geodetic2ecef', 'ecef2geodetic']


@dataclass(frozen=True)
class Ellipsoid:
    """A reference ellipsoid with its rotation rate and gravity (Groves sections 2.4.3, 2.4.7).

    R0: equatorial radius, metres. e: eccentricity. omega_ie: Earth rotation rate, rad/s
    (table 2.1). mu: the Earth's gravitational constant GM, m^3/s^2 (the atmosphere's mass
    included). J2: the second gravitational zonal harmonic, dimensionless (eq. 2.142).
    gamma_e: normal gravity on the equator, m/s^2, and somigliana_k: Somigliana's constant
    (R_P gamma_p) / (R0 gamma_e) - 1, dimensionless, gamma_p the normal gravity at the
    poles (eq. 2.134).
    """

    R0: float
    e: float
    omega_ie: float
    mu: float
    J2: float
    gamma_e: float
    somigliana_k: float

    @property
    def e2(self) -> float:
        """Eccentricity squared."""
        return self.e * self.e

    @property
    def R_P(self) -> float:
        """Polar radius R_P = R0 sqrt(1 - e^2), metres (eq. 2.89)."""
        return self.R0 * math.sqrt(1.0 - self.e2)

    @property
    def flattening(self) -> float:
        """Flattening f = 1 - R_P / R0."""
        return 1.0 - self.R_P / self.R0


# The WGS-84 values as Groves gives them (table 2.1, eqs 2.134 and 2.142), but Somigliana's k
# to NIMA TR8350.2's (2000, table 3.4) 14 digits: Groves' 0.001931853 is 3.5e-9 m/s^2 off
# the published normal gravity at the poles.
WGS84 = Ellipsoid(R0=6378137.0, e=0.0818191908425, omega_ie=7.292115e-5, mu=3.986004418e14,
                  J2=1.082627e-3, gamma_e=9.7803253359, somigliana_k=0.00193185265241)

# Below this geocentric radius the geodetic latitude is not unique (the ellipsoid's evolute
# reaches about 43 km from the centre); we refuse such points rather than guess.
MIN_GEOCENTRIC_RADIUS: float = _core.MIN_GEOCENTRIC_RADIUS
# The reason given wherever such a point is refused.
NEAR_CENTRE = (f'r_eb_e is within {MIN_GEOCENTRIC_RADIUS / 1e3:g} km of the Earth centre: '
               'latitude is undefined')


def radii_of_curvature(lat: ArrayLike,
                       ellipsoid: Ellipsoid = WGS84) -> tuple[FloatArray, FloatArray]:
    """Meridian R_N and transverse R_E radii of curvature at geodetic latitude `lat`, metres.

    Groves eqs 2.105 and 2.106. `lat` in radians, scalar or shape (N,).
    """
    n, batched, (lat_,) = batch((as_scalars(lat, 'lat'), 0))
    r_n, r_e = np.empty(n), np.empty(n)
    _core.radii_of_curvature(lat_, ellipsoid.R0, ellipsoid.e2, r_n, r_e)
    return unbatch(r_n, batched), unbatch(r_e, batched)


def geodetic2ecef(lat: ArrayLike, lon: ArrayLike, h: ArrayLike,
                  ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """ECEF position r_eb^e (metres) of geodetic latitude, longitude (radians) and height (m).

    Groves eq. 2.112. Scalars give shape (3,), arrays of shape (N,) give (N, 3).
    """
    n, batched, (lat_, lon_, h_) = batch((as_scalars(lat, 'lat'), 0),
                                         (as_scalars(lon, 'lon'), 0), (as_scalars(h, 'h'), 0))
    if np.any(np.abs(lat_) > math.pi / 2):
        raise ValueError('lat must be within [-pi/2, pi/2] rad')
    out = np.empty((n, 3))
    _core.geodetic2ecef(lat_, lon_, h_, ellipsoid.R0, ellipsoid.e2, out)
    return unbatch(out, batched)


def ecef2geodetic(r_eb_e: ArrayLike, ellipsoid: Ellipsoid = WGS84,
                  iterations: int = 2) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Geodetic latitude, longitude (radians) and height (m) of ECEF position r_eb^e (m).

    Bowring's iteration on the reduced latitude (Bowring 1976, the method behind Groves'
    section 2.4.2), written without trigonometric calls (`_core.ecef2geodetic_1`): two
    steps converge to well under a micrometre for heights from -10 km to beyond
    40,000 km, poles included. The height uses p cos L + z sin L - R0 sqrt(1 - e^2 sin^2 L),
    which stays accurate at the poles where p / cos L does not.

    Raises ValueError for points within MIN_GEOCENTRIC_RADIUS (100 km) of the Earth's centre,
    where the geodetic latitude is not unique.
    """
    r_ = as_vectors(r_eb_e, 'r_eb_e', check=False)
    n, batched, (r,) = batch((r_, 1))
    lat, lon, h = np.empty(n), np.empty(n), np.empty(n)
    bad, centre = _core.ecef2geodetic(r, ellipsoid.R0, ellipsoid.e2, iterations, lat, lon, h)
    refuse_non_finite(bad, ('r_eb_e', r_))
    if centre >= 0:
        raise ValueError(NEAR_CENTRE)
    return unbatch(lat, batched), unbatch(lon, batched), unbatch(h, batched)
