# cython: language_level=3, cdivision=True
"""The reference ellipsoid's kernels, per state: radii of curvature (Groves eqs 2.105,
2.106), curvilinear to Cartesian (eq. 2.112) and back (Bowring's iteration, the angles by
_trig's atan2, so that a batch loop over them vectorises).

Every kernel takes the ellipsoid as R0 (equatorial radius, m) and e2 (eccentricity
squared), latitudes and longitudes in radians, heights in metres above the ellipsoid.
"""

from libc.math cimport cos, sin, sqrt

from ._trig cimport atan2_1


cdef inline double min_geocentric_radius() noexcept nogil:
    # Below this geocentric radius (m) the geodetic latitude is not unique: the ellipsoid's
    # evolute reaches about 43 km from the centre.
    return 100e3


cdef inline void radii_1(double lat, double R0, double e2, double* r_n,
                         double* r_e) noexcept nogil:
    # Meridian and transverse radii of curvature, eqs 2.105 and 2.106.
    cdef double s = sin(lat)
    cdef double denom = 1.0 - e2 * s * s
    r_e[0] = R0 / sqrt(denom)
    r_n[0] = R0 * (1.0 - e2) / (denom * sqrt(denom))


cdef inline void geodetic2ecef_1(double lat, double lon, double h, double R0, double e2,
                                 double* out) noexcept nogil:
    # r_eb^e of geodetic latitude, longitude and height, eq. 2.112.
    cdef double r_n, r_e
    cdef double sl = sin(lat)
    cdef double cl = cos(lat)
    radii_1(lat, R0, e2, &r_n, &r_e)
    out[0] = (r_e + h) * cl * cos(lon)
    out[1] = (r_e + h) * cl * sin(lon)
    out[2] = ((1.0 - e2) * r_e + h) * sl


cdef inline void bowring_1(const double* r, double R0, double e2, double one_f,
                           double ep2_b, int iterations, double* num, double* den,
                           double* h) noexcept nogil:
    # Bowring's iteration on the reduced latitude beta, carried as (cos, sin), and each
    # step's latitude as the (denominator, numerator) of its tangent: no trigonometry and
    # no branch, so a batch loop over it vectorises. Two steps converge to well under a
    # micrometre from -10 km to beyond 40,000 km, poles included. The height
    # p cos L + z sin L - R0 sqrt(1 - e^2 sin^2 L) stays accurate at the poles, where
    # p / cos L does not. one_f = sqrt(1 - e^2), ep2_b = e^2 / (1 - e^2) R0 one_f.
    cdef double x = r[0], y = r[1], z = r[2]
    cdef double p = sqrt(x * x + y * y)
    cdef double e2_a = e2 * R0
    cdef double cos_b = one_f * p, sin_b = z
    cdef double inv = 1.0 / sqrt(cos_b * cos_b + sin_b * sin_b)
    cdef double n_ = z, d_ = p, fnum
    cdef int k
    cos_b = cos_b * inv
    sin_b = sin_b * inv
    for k in range(iterations):
        n_ = z + ep2_b * (sin_b * sin_b * sin_b)
        d_ = p - e2_a * (cos_b * cos_b * cos_b)
        fnum = one_f * n_
        inv = 1.0 / sqrt(d_ * d_ + fnum * fnum)
        cos_b = d_ * inv
        sin_b = fnum * inv
    inv = 1.0 / sqrt(n_ * n_ + d_ * d_)
    cdef double sin_lat = n_ * inv, cos_lat = d_ * inv
    h[0] = p * cos_lat + z * sin_lat - R0 * sqrt(1.0 - e2 * (sin_lat * sin_lat))
    num[0] = n_
    den[0] = d_


cdef inline void geodetic_1(const double* r, double R0, double e2, double one_f, double ep2_b,
                            int iterations, double* lat, double* lon, double* h) noexcept nogil:
    # Geodetic latitude, longitude (rad) and height (m) of r_eb^e by bowring_1, without a
    # branch (no check of the centre): lat = atan2(num, den), lon = atan2(y, x).
    cdef double num, den
    bowring_1(r, R0, e2, one_f, ep2_b, iterations, &num, &den, h)
    lat[0] = atan2_1(num, den)
    lon[0] = atan2_1(r[1], r[0])


cdef inline bint ecef2geodetic_1(const double* r, double R0, double e2, int iterations,
                                 double* lat, double* lon, double* h) noexcept nogil:
    # geodetic_1 of r_eb^e; False within 100 km of the centre, where the latitude is not
    # unique.
    cdef double r_min = min_geocentric_radius()
    if r[0] * r[0] + r[1] * r[1] + r[2] * r[2] < r_min * r_min:
        return False
    cdef double one_f = sqrt(1.0 - e2)
    geodetic_1(r, R0, e2, one_f, e2 / (1.0 - e2) * R0 * one_f, iterations, lat, lon, h)
    return True
