# cython: language_level=3, cdivision=True
"""atan2 and sin/cos without a branch on the argument, per value, for batch loops that the
compiler vectorises: libm's are calls (20-50 ns each on the benchmark's VM) that keep a
loop scalar.

Both are fdlibm 5.3's (Sun Microsystems, 1993, as musl carries it: s_atan.c, e_atan2.c,
k_sin.c, k_cos.c, __rem_pio2.c): the same polynomials and constants, fdlibm's branches on
the argument's range replaced by selects between the same candidates, so that every lane
computes the same operations. Each stays within 1 ulp of glibc's (test/test_trig.py).
Angles in radians; the constants are fdlibm's, digit for digit.
"""

from libc.math cimport copysign, cos, fabs, sin


cdef inline double sincos_limit() noexcept nogil:
    # The largest |x| (rad) sincos_small is contracted for: n = x / (pi / 2) below 2^19,
    # so that n times a 33-bit part of pi / 2 is exact.
    return 8.2e5


cdef inline double atan2_1(double y, double x) noexcept nogil:
    # The angle of (x, y) in [-pi, pi], as C's atan2 (signed zeros included) for finite
    # |x|, |y| below 1e307 and not both below DBL_MIN (2.2e-308: the division's denominator
    # is kept from zero there); NaN for a NaN or an infinite input. The octant's ratio a = min / max of
    # |x|, |y| in [0, 1] is reduced as fdlibm's atan reduces its argument ((a - k) /
    # (1 + k a) about k = 1/2 and 1, from min and max directly, one division); atan(a) =
    # atan(k) + u - u (s1 + s2) of the reduced u, atan(k) in two parts; then the octant's
    # pi/2 - t and pi - t.
    cdef double atan_half_hi = 4.63647609000806093515e-01
    cdef double atan_half_lo = 2.26987774529616870924e-17
    cdef double atan_one_hi = 7.85398163397448278999e-01
    cdef double atan_one_lo = 3.06161699786838301793e-17
    cdef double at0 = 3.33333333333329318027e-01, at1 = -1.99999999998764832476e-01
    cdef double at2 = 1.42857142725034663711e-01, at3 = -1.11111104054623557880e-01
    cdef double at4 = 9.09088713343650656196e-02, at5 = -7.69187620504482999495e-02
    cdef double at6 = 6.66107313738753120669e-02, at7 = -5.83357013379057348645e-02
    cdef double at8 = 4.97687799461593236017e-02, at9 = -3.65315727442169155270e-02
    cdef double at10 = 1.62858201153657823623e-02
    cdef double pio2_hi = 1.57079632679489655800e+00, pio2_lo = 6.12323399573676603587e-17
    cdef double pi_hi = 3.1415926535897931160e+00, pi_lo = 1.2246467991473531772e-16
    cdef double ax = fabs(x), ay = fabs(y)
    cdef bint swap = ay > ax
    # Written as the processor's max and min (a NaN in either is kept in one of them).
    cdef double mx = ay if ay > ax else ax
    cdef double mn = ax if ax < ay else ay
    # fdlibm's intervals: a < 7/16 unreduced (k = 0), below 11/16 about k = 1/2, else 1.
    cdef bint small = mn <= 0.4375 * mx
    cdef bint half = mn < 0.6875 * mx
    cdef double k = 0.0 if small else (0.5 if half else 1.0)
    cdef double hi = 0.0 if small else (atan_half_hi if half else atan_one_hi)
    cdef double lo = 0.0 if small else (atan_half_lo if half else atan_one_lo)
    cdef double den = mx + k * mn
    den = den if den > 2.2250738585072014e-308 else 2.2250738585072014e-308
    cdef double u = (mn - k * mx) / den
    cdef double z = u * u
    cdef double w = z * z
    cdef double s1 = z * (at0 + w * (at2 + w * (at4 + w * (at6 + w * (at8 + w * at10)))))
    cdef double s2 = w * (at1 + w * (at3 + w * (at5 + w * (at7 + w * at9))))
    cdef double t = hi - ((u * (s1 + s2) - lo) - u)
    cdef double t_swap = pio2_hi - (t - pio2_lo)
    t = t_swap if swap else t
    cdef double t_back = pi_hi - (t - pi_lo)
    t = t_back if copysign(1.0, x) < 0.0 else t
    return copysign(t, y)


cdef inline void sincos_small(double x, double* s, double* c) noexcept nogil:
    # sin x and cos x for |x| <= sincos_limit(): x = n pi/2 + (y0 + y1), |y0| <= pi/4, by
    # __rem_pio2's medium case (both rounds: pi/2 = pio2_1 + pio2_2 + pio2_2t), fdlibm's
    # __kernel_sin(y0, y1, 1) and __kernel_cos(y0, y1), and the quadrant n mod 4 by selects.
    cdef double toint = 6755399441055744.0     # 1.5 * 2^52: (u + toint) - toint rounds u
    cdef double invpio2 = 6.36619772367581382433e-01
    cdef double pio2_1 = 1.57079632673412561417e+00, pio2_2 = 6.07710050630396597660e-11
    cdef double pio2_2t = 2.02226624879595063154e-21
    cdef double s1 = -1.66666666666666324348e-01, s2 = 8.33333333332248946124e-03
    cdef double s3 = -1.98412698298579493134e-04, s4 = 2.75573137070700676789e-06
    cdef double s5 = -2.50507602534068634195e-08, s6 = 1.58969099521155010221e-10
    cdef double c1 = 4.16666666666666019037e-02, c2 = -1.38888888888741095749e-03
    cdef double c3 = 2.48015872894767294178e-05, c4 = -2.75573143513906633035e-07
    cdef double c5 = 2.08757232129817482790e-09, c6 = -1.13596475577881948265e-11
    cdef double fn = (x * invpio2 + toint) - toint
    cdef double r = x - fn * pio2_1            # exact
    cdef double w = fn * pio2_2
    cdef double t = r
    r = t - w
    w = fn * pio2_2t - ((t - r) - w)
    cdef double y0 = r - w
    cdef double y1 = (r - y0) - w
    cdef double z = y0 * y0
    cdef double zz = z * z
    cdef double v = z * y0
    cdef double rs = s2 + z * (s3 + z * s4) + z * zz * (s5 + z * s6)
    cdef double sn = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * s1)
    cdef double rc = z * (c1 + z * (c2 + z * c3)) + zz * zz * (c4 + z * (c5 + z * c6))
    cdef double hz = 0.5 * z
    cdef double one_hz = 1.0 - hz
    cdef double cs = one_hz + (((1.0 - one_hz) - hz) + (z * rc - y0 * y1))
    # q = n mod 4 in {-2, ..., 2}: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s) for
    # q = 0, 1, +-2, -1.
    cdef double q = fn - 4.0 * ((fn * 0.25 + toint) - toint)
    cdef bint odd = (q == 1.0) | (q == -1.0)
    cdef double sin_sign = 1.0 if (q == 0.0) | (q == 1.0) else -1.0
    cdef double cos_sign = 1.0 if (q == 0.0) | (q == -1.0) else -1.0
    s[0] = sin_sign * (cs if odd else sn)
    c[0] = cos_sign * (sn if odd else cs)


cdef inline void sincos_1(double x, double* s, double* c) noexcept nogil:
    # sin x and cos x for any x: sincos_small, libm's beyond its range.
    if fabs(x) <= sincos_limit():
        sincos_small(x, s, c)
    else:
        s[0] = sin(x)
        c[0] = cos(x)


cdef inline void sincos_n(const double* x, Py_ssize_t n, double* s, double* c) noexcept nogil:
    # sincos_1 over n values: sincos_small in a loop that vectorises, then libm's for any
    # value beyond its range (NaN included).
    cdef Py_ssize_t i
    cdef double far = 0.0          # a flag as a double: the loop vectorises
    for i in range(n):
        sincos_small(x[i], &s[i], &c[i])
        far = far if fabs(x[i]) <= sincos_limit() else 1.0
    if far != 0.0:
        for i in range(n):
            if not fabs(x[i]) <= sincos_limit():
                s[i] = sin(x[i])
                c[i] = cos(x[i])
