"""The WGS-84 Earth model: constants, radii of curvature, geodetic <-> ECEF position.

Angles are radians; lengths are metres. Latitude L is geodetic, longitude lambda is positive
east, h is the height above the ellipsoid. Positions are r_eb^e, ECEF (REP 105 `earth`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import as_scalars, as_vectors, batched, check_batch, FloatArray, vectors_from

__all__ = ['Ellipsoid', 'WGS84', 'radii_of_curvature', 'geodetic2ecef', 'ecef2geodetic']


@dataclass(frozen=True)
class Ellipsoid:
    """A reference ellipsoid with its rotation rate (Groves section 2.4.3, table 2.1).

    R0: equatorial radius, metres. e: eccentricity. omega_ie: Earth rotation rate, rad/s.
    """

    R0: float
    e: float
    omega_ie: float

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


WGS84 = Ellipsoid(R0=6378137.0, e=0.0818191908425, omega_ie=7.292115e-5)

# Below this geocentric radius the geodetic latitude is not unique (the ellipsoid's evolute
# reaches about 43 km from the centre); we refuse such points rather than guess.
MIN_GEOCENTRIC_RADIUS = 100e3


def radii_of_curvature(lat: ArrayLike,
                       ellipsoid: Ellipsoid = WGS84) -> tuple[FloatArray, FloatArray]:
    """Meridian R_N and transverse R_E radii of curvature at geodetic latitude `lat`, metres.

    Groves eqs 2.105 and 2.106. `lat` in radians, scalar or shape (N,).
    """
    lat_ = as_scalars(lat, 'lat')
    s2 = np.sin(lat_) ** 2
    denom = 1.0 - ellipsoid.e2 * s2
    r_e = ellipsoid.R0 / np.sqrt(denom)
    r_n = ellipsoid.R0 * (1.0 - ellipsoid.e2) / denom ** 1.5
    return r_n, r_e


@batched(lat=0, lon=0, h=0)
def geodetic2ecef(lat: ArrayLike, lon: ArrayLike, h: ArrayLike,
                  ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """ECEF position r_eb^e (metres) of geodetic latitude, longitude (radians) and height (m).

    Groves eq. 2.112. Scalars give shape (3,), arrays of shape (N,) give (N, 3).
    """
    lat_ = as_scalars(lat, 'lat')
    lon_ = as_scalars(lon, 'lon')
    h_ = as_scalars(h, 'h')
    check_batch((lat_, 0), (lon_, 0), (h_, 0))
    if np.any(np.abs(lat_) > math.pi / 2):
        raise ValueError('lat must be within [-pi/2, pi/2] rad')
    sin_lat = np.sin(lat_)
    cos_lat = np.cos(lat_)
    r_e = ellipsoid.R0 / np.sqrt(1.0 - ellipsoid.e2 * sin_lat ** 2)
    return vectors_from((r_e + h_) * cos_lat * np.cos(lon_),
                        (r_e + h_) * cos_lat * np.sin(lon_),
                        ((1.0 - ellipsoid.e2) * r_e + h_) * sin_lat)


@batched(r_eb_e=1)
def ecef2geodetic(r_eb_e: ArrayLike, ellipsoid: Ellipsoid = WGS84,
                  iterations: int = 2) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Geodetic latitude, longitude (radians) and height (m) of ECEF position r_eb^e (m).

    Bowring's iteration on the reduced latitude (Bowring 1976, the method behind Groves'
    section 2.4.2), written without trigonometric calls: each step is a closed form,
    two steps converge to well under a micrometre for heights from -10 km to beyond
    40,000 km, poles included, and the batch needs no data-dependent loop. The height uses
    p cos L + z sin L - R0 sqrt(1 - e^2 sin^2 L), which stays accurate at the poles where
    p / cos L does not.

    Raises ValueError for points within 100 km of the Earth's centre, where the geodetic
    latitude is not unique.
    """
    r = as_vectors(r_eb_e, 'r_eb_e')
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    p = np.sqrt(x * x + y * y)
    if np.any(p * p + z * z < MIN_GEOCENTRIC_RADIUS ** 2):
        raise ValueError('r_eb_e is within 100 km of the Earth centre: latitude is undefined')
    a = ellipsoid.R0
    e2 = ellipsoid.e2
    one_f = ellipsoid.R_P / a
    ep2_b = e2 / (1.0 - e2) * ellipsoid.R_P
    e2_a = e2 * a
    # The reduced latitude beta is carried as (cos, sin) and each step's latitude as the
    # (denominator, numerator) of its tangent, so the iteration needs no trigonometry.
    cos_b, sin_b = one_f * p, z
    inv = 1.0 / np.sqrt(cos_b * cos_b + sin_b * sin_b)
    cos_b, sin_b = cos_b * inv, sin_b * inv
    for _ in range(iterations):
        num = z + ep2_b * (sin_b * sin_b * sin_b)
        den = p - e2_a * (cos_b * cos_b * cos_b)
        fnum = one_f * num
        inv = 1.0 / np.sqrt(den * den + fnum * fnum)
        cos_b, sin_b = den * inv, fnum * inv
    lat = np.arctan2(num, den)
    inv = 1.0 / np.sqrt(num * num + den * den)
    sin_lat, cos_lat = num * inv, den * inv
    h = p * cos_lat + z * sin_lat - a * np.sqrt(1.0 - e2 * (sin_lat * sin_lat))
    lon = np.arctan2(y, x)
    return lat, lon, h
