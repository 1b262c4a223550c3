# cython: language_level=3, cdivision=True
"""The gravity model of the compiled core: WGS-84 normal gravity g_b, Groves section 2.4.7.

One model for every output of a message: Somigliana's surface gravity (eq. 2.134), its
height terms down (eq. 2.139, second order in h, with the latitude term f (1 - 2 sin^2 L))
and its north component (eq. 2.140, the plumb line's curvature with height), a vector in
NED axes at the body's geodetic latitude L and height h; every other frame takes it through
the same rotation as its other quantities (ECEF: g_b^e = C_n^e^T g_b^n, eq. 2.150).

g_b is gravity, the gravitational attraction plus the centrifugal term of the Earth's
rotation (eq. 2.133), what an accelerometer at rest on the Earth reads as -f_ib^b.
Measured against the exact WGS-84 normal field (the closed form in ellipsoidal
coordinates, NIMA TR8350.2 eqs 4-1..4-6, test/test_gravity.py) for L in [-90, 90] deg and
h in [-1, 20] km: at most 1.6e-6 m/s^2 as a vector, 1.5e-6 m/s^2 in magnitude (the
expansion's third order in h, at 20 km) and 9.5e-8 rad in direction. Groves' other model,
J2 gravitation plus the centrifugal term (eqs 2.142, 2.144), errs by 1.2e-4 m/s^2 there
(the normal field's J4, at the poles): the better of the two below about 90 km.

Units: metres, seconds, radians, m/s^2. Every function is inline and nogil.
"""

from libc.math cimport cos, sin, sqrt

from ._linalg cimport mat3t_vec

ctypedef struct Gravity:
    # The model's coefficients for one ellipsoid, computed once (gravity_model_1).
    double gamma_e      # normal gravity on the equator, m/s^2 (eq. 2.134)
    double k            # Somigliana's constant, (R_P gamma_p) / (R0 gamma_e) - 1
    double e2           # eccentricity squared
    double c_h          # 2 / R0 (1 + f + omega_ie^2 R0^2 R_P / mu), 1/m (eq. 2.139)
    double c_hl         # 4 f / R0, 1/m: the sin^2 L part of eq. 2.139's first-order term
    double c_hh         # 3 / R0^2, 1/m^2 (eq. 2.139)


cdef inline void gravity_model_1(double R0, double e2, double omega, double mu,
                                 double gamma_e, double k, Gravity* g) noexcept nogil:
    # Eq. 2.139's coefficients from the ellipsoid (R0, e^2), its rotation rate omega_ie
    # (rad/s) and its GM mu (m^3/s^2); f = 1 - R_P / R0, R_P = R0 sqrt(1 - e^2) (eq. 2.89).
    cdef double one_f = sqrt(1.0 - e2)
    cdef double f = 1.0 - one_f
    g.gamma_e = gamma_e
    g.k = k
    g.e2 = e2
    g.c_h = 2.0 / R0 * (1.0 + f + omega * omega * R0 * R0 * (R0 * one_f) / mu)
    g.c_hl = 4.0 * f / R0
    g.c_hh = 3.0 / (R0 * R0)


cdef inline void gravity_ned_1(const Gravity* g, double lat, double h,
                               double* out) noexcept nogil:
    # g_b^n at geodetic latitude `lat` and height h (m): north -8.08e-9 h sin 2L (eq. 2.140,
    # Groves' coefficient in 1/s^2, h in metres), east zero, down
    # g_0(L) [1 - 2/R0 (1 + f (1 - 2 sin^2 L) + omega^2 R0^2 R_P / mu) h + 3 h^2 / R0^2]
    # (eq. 2.139) with g_0(L) = gamma_e (1 + k sin^2 L) / sqrt(1 - e^2 sin^2 L) (eq. 2.134).
    cdef double s = sin(lat), c = cos(lat)
    cdef double s2 = s * s
    cdef double g0 = g.gamma_e * (1.0 + g.k * s2) / sqrt(1.0 - g.e2 * s2)
    out[0] = -8.08e-9 * h * (2.0 * s * c)
    out[1] = 0.0
    out[2] = g0 * (1.0 - (g.c_h - g.c_hl * s2) * h + g.c_hh * h * h)


cdef inline void gravity_ecef_1(const Gravity* g, const double* c_e_n, double lat, double h,
                                double* out) noexcept nogil:
    # g_b^e = C_n^e g_b^n, C_e^n (eq. 2.150) at the body's latitude and longitude, which the
    # caller has for its NED/ENU outputs.
    cdef double g_n[3]
    gravity_ned_1(g, lat, h, g_n)
    mat3t_vec(c_e_n, g_n, out)
