# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
# cython: cdivision=True
"""The compiled core's batch loops: every equation of the Python modules, over many states.

Groves, Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems, 2nd
ed. Every equation is coded once, per state, as an inline nogil kernel in a header-only
.pxd, by the math: _ellipsoid (the WGS-84 model, eqs 2.105, 2.106, 2.112), _rotation
(section 2.2), _inertial (ECEF <-> ECI, eqs 2.145-2.149, for any model of the inertial frame
through its C_e^i and derivatives), _local_level (ECEF <-> NED, eqs 2.150-2.153, and the
transport rate, eq. 5.44), _linalg (3x3 / 6x6 algebra), _geoid (EGM96's height above the
ellipsoid, from its grid) and _message (one message's conversion on the buffers of
_layout).

Here: `def` batch loops over those kernels, which the Python modules call once their
arguments are checked (each batched array has a leading axis of N or 1, a length-1 axis
broadcasting over the batch). The decision per message is _pipeline.pyx's, over the same
kernels. Units are SI, angles radians.
"""

from libc.math cimport asin, atan2, sqrt
from libc.stdint cimport int32_t, int64_t, uint32_t
from libc.string cimport memcmp

from ._cdr cimport CDR_OK, Header, KIND_IMU, KIND_ODOMETRY, message_size, read_message, \
    write_message
from ._ellipsoid cimport bowring_1, ecef2geodetic_1, geodetic2ecef_1, \
    min_geocentric_radius, radii_1
from ._geoid cimport geoid_height_1
from ._gravity cimport Gravity, gravity_ecef_1, gravity_model_1, gravity_ned_1
from ._inertial cimport ClockNode, Motion, clock_motion_1, gcrs_motion_1, groves_motion_1, \
    groves_motion_cs, inertial_a_1, inertial_attitude_1, inertial_op, inertial_r_1, \
    inertial_rate_1, inertial_v_1, motion_from, pack_motion
from ._layout cimport B_ECI, B_ENU, B_NED, C_BAD_QUATERNION, C_DEGENERATE_CENTRE, \
    C_DEGENERATE_POLE, C_NON_FINITE, C_NON_FINITE_RESULT, C_OK, F_GEO, F_HAS_GEO, \
    F_HAS_R_COV, F_HAS_V_COV, F_R, F_R_COV, F_RV_COV, F_SIZE, F_V, F_V_COV, I_A, I_A_COV, \
    I_ECEF, I_HAS_A, I_HAS_Q, I_HAS_W, I_Q, I_Q_COV, I_SIZE, I_W, I_W_COV, O_POSE, O_Q, O_R, \
    O_SIZE, O_TWIST, O_V, O_W
from ._linalg cimport add3, block_diag, congruence, copy, dot3, finite_all, first_bad, \
    mat3_mul, mat3_mult, mat3_vec, mat3t_vec, nan_sum, skew3, sub3, transpose3
from ._local_level cimport ned2ecef_rate_1, ned_dcm_1, ned_enu_dcm, ned_rate_1, \
    transport_rate_1
from ._rotation cimport dcm2quat_1, elementary_1, normalize_1, quat2dcm_1
from ._trig cimport atan2_1, sincos_1, sincos_n

import numpy as np

MIN_GEOCENTRIC_RADIUS = min_geocentric_radius()
cdef double _MIN_R2 = MIN_GEOCENTRIC_RADIUS * MIN_GEOCENTRIC_RADIUS


cdef extern from *:
    """
    /* libgcc's check of the processor (CPUID) and of the operating system (XGETBV: the
       AVX registers saved on a context switch); 0 off x86-64. */
    static int fc_has_avx2(void) {
    #if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx2") != 0;
    #else
        return 0;
    #endif
    }
    """
    int fc_has_avx2() nogil


def has_avx2():
    """Return if this processor and its operating system run AVX2 (_compiled's choice)."""
    return fc_has_avx2() != 0


# --- batch loops ----------------------------------------------------------------------------
# Each loop runs over N = out.shape[0]; an input whose leading axis is 1 is broadcast
# (its stride along the batch is taken as 0).

def radii_of_curvature(const double[::1] lat, double R0, double e2, double[::1] r_n,
                       double[::1] r_e):
    cdef Py_ssize_t i, n = r_n.shape[0], sl = lat.shape[0] > 1
    with nogil:
        for i in range(n):
            radii_1(lat[i * sl], R0, e2, &r_n[i], &r_e[i])


def geoid_height(const float[:, ::1] grid, double lat0, double lon0, double step,
                 const double[::1] lat, const double[::1] lon, double[::1] out):
    cdef Py_ssize_t i, n = out.shape[0]
    cdef Py_ssize_t sa = lat.shape[0] > 1, so = lon.shape[0] > 1
    with nogil:
        for i in range(n):
            out[i] = geoid_height_1(&grid[0, 0], grid.shape[0], grid.shape[1], lat0, lon0,
                                    step, lat[i * sa], lon[i * so])


def geodetic2ecef(const double[::1] lat, const double[::1] lon, const double[::1] h,
                  double R0, double e2, double[:, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0]
    cdef Py_ssize_t sa = lat.shape[0] > 1, so = lon.shape[0] > 1, sh = h.shape[0] > 1
    with nogil:
        for i in range(n):
            geodetic2ecef_1(lat[i * sa], lon[i * so], h[i * sh], R0, e2, &out[i, 0])


cdef inline bint _geodetic_points(const double* r, Py_ssize_t n, double R0, double e2,
                                  int iterations, double* lat, double* lon, double* h,
                                  bint* near_out) noexcept nogil:
    # ecef2geodetic_1 over n points r (n, 3) with no branch, in blocks of 512 points:
    # Bowring's arithmetic first (the latitude's tangent parked in lat and lon), then the
    # two atan2. Split so, each loop is short enough for the processor to overlap several
    # points' long chains of square roots and divisions (one loop of both is bound by
    # one point's latency, about twice as slow), and a block stays in the L1 cache.
    # Whether any point is not finite (returned) or near the centre (near_out) is a flag
    # selected per point, not a search, so that with a constant `iterations` the loops
    # vectorise (flags as doubles: gcc 12 vectorises no integer count of a comparison of
    # doubles).
    cdef Py_ssize_t i, i0, end
    cdef double nonfinite = 0.0, near = 0.0, t
    cdef double r_min2 = _MIN_R2      # a local: no store in the loop may change it
    cdef double one_f = sqrt(1.0 - e2)
    cdef double ep2_b = e2 / (1.0 - e2) * R0 * one_f
    for i0 in range(0, n, 512):
        end = min(i0 + 512, n)
        for i in range(i0, end):
            t = nan_sum(r + 3 * i, 3)
            nonfinite = 1.0 if t != t else nonfinite
            near = 1.0 if dot3(r + 3 * i, r + 3 * i) < r_min2 else near
            bowring_1(r + 3 * i, R0, e2, one_f, ep2_b, iterations, &lat[i], &lon[i], &h[i])
        for i in range(i0, end):
            lat[i] = atan2_1(lat[i], lon[i])
            lon[i] = atan2_1(r[3 * i + 1], r[3 * i])
    near_out[0] = near != 0.0
    return nonfinite != 0.0


cdef bint _geodetic_points_2(const double* r, Py_ssize_t n, double R0, double e2,
                             double* lat, double* lon, double* h, bint* near_out) noexcept nogil:
    # _geodetic_points with the default two iterations, a constant: unrolled, vectorised.
    return _geodetic_points(r, n, R0, e2, 2, lat, lon, h, near_out)


def ecef2geodetic(const double[:, ::1] r, double R0, double e2, int iterations,
                  double[::1] lat, double[::1] lon, double[::1] h):
    """Return the indices of the first non-finite point and of the first within 100 km of
    the centre, each -1 if none."""
    cdef Py_ssize_t i, n = lat.shape[0], bad = -1, centre = -1
    cdef bint nonfinite, near
    if n == 0:
        return bad, centre
    # The loop alone in its nogil block: gcc 12 vectorises it there, not beside the
    # searches below.
    if iterations == 2:
        with nogil:
            nonfinite = _geodetic_points_2(&r[0, 0], n, R0, e2, &lat[0], &lon[0], &h[0], &near)
    else:
        with nogil:
            nonfinite = _geodetic_points(&r[0, 0], n, R0, e2, iterations, &lat[0], &lon[0],
                                         &h[0], &near)
    if nonfinite:
        bad = first_bad(&r[0, 0], n, 3, 3)
    if near:
        for i in range(n):
            if dot3(&r[i, 0], &r[i, 0]) < _MIN_R2:
                centre = i
                break
    return bad, centre


def trig_atan2(const double[::1] y, const double[::1] x, double[::1] out):
    """_trig.atan2_1 per element, y, x and out of one length."""
    cdef Py_ssize_t i, n = out.shape[0]
    with nogil:
        for i in range(n):
            out[i] = atan2_1(y[i], x[i])


def trig_sincos(const double[::1] x, double[::1] s, double[::1] c):
    """_trig.sincos_n: sin and cos per element, x, s and c of one length."""
    if x.shape[0]:
        with nogil:
            sincos_n(&x[0], x.shape[0], &s[0], &c[0])


def elementary(const double[::1] angle, int axis, double[:, :, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0]
    with nogil:
        for i in range(n):
            elementary_1(angle[i], axis, &out[i, 0, 0])


def matmul3(const double[:, :, ::1] a, const double[:, :, ::1] b, bint a_t, bint b_t,
            double[:, :, ::1] out):
    """out = op(A) op(B) per state, op the transpose where flagged."""
    cdef Py_ssize_t i, n = out.shape[0], sa = a.shape[0] > 1, sb = b.shape[0] > 1
    cdef double tmp[9]
    with nogil:
        for i in range(n):
            if a_t:
                transpose3(&a[i * sa, 0, 0], tmp)
            else:
                copy(&a[i * sa, 0, 0], tmp, 9)
            if b_t:
                mat3_mult(tmp, &b[i * sb, 0, 0], &out[i, 0, 0])
            else:
                mat3_mul(tmp, &b[i * sb, 0, 0], &out[i, 0, 0])


def matvec3(const double[:, :, ::1] m, const double[:, ::1] v, bint transpose,
            double[:, ::1] out):
    """out = M v (or M^T v) per state."""
    cdef Py_ssize_t i, n = out.shape[0], sm = m.shape[0] > 1, sv = v.shape[0] > 1
    with nogil:
        for i in range(n):
            if transpose:
                mat3t_vec(&m[i * sm, 0, 0], &v[i * sv, 0], &out[i, 0])
            else:
                mat3_vec(&m[i * sm, 0, 0], &v[i * sv, 0], &out[i, 0])


def skew(const double[:, ::1] v, double[:, :, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0]
    with nogil:
        for i in range(n):
            skew3(&v[i, 0], &out[i, 0, 0])


def unskew(const double[:, :, ::1] m, double[:, ::1] out):
    # The axial vector of the antisymmetric part (M - M^T) / 2, so a matrix skew only to
    # rounding gives its nearest vector.
    cdef Py_ssize_t i, n = out.shape[0]
    with nogil:
        for i in range(n):
            out[i, 0] = 0.5 * (m[i, 2, 1] - m[i, 1, 2])
            out[i, 1] = 0.5 * (m[i, 0, 2] - m[i, 2, 0])
            out[i, 2] = 0.5 * (m[i, 1, 0] - m[i, 0, 1])


def quat2dcm(const double[:, ::1] q, double[:, :, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0]
    with nogil:
        for i in range(n):
            quat2dcm_1(&q[i, 0], &out[i, 0, 0])


def dcm2quat(const double[:, :, ::1] c, double[:, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0]
    with nogil:
        for i in range(n):
            dcm2quat_1(&c[i, 0, 0], &out[i, 0])


def normalize_quaternions(double[:, ::1] q):
    """Normalise quaternions in place; return the largest | |q| - 1 |."""
    cdef Py_ssize_t i, n = q.shape[0]
    cdef double off, worst = 0.0
    with nogil:
        for i in range(n):
            off = normalize_1(&q[i, 0])
            if not off <= worst:     # NaN-safe: a NaN norm is the worst
                worst = off
    return worst


def dcm2euler(const double[:, :, ::1] c, double[::1] roll, double[::1] pitch,
              double[::1] yaw):
    # Roll, pitch, yaw of C_b^n, Groves section 2.2.2; pitch in [-pi/2, pi/2].
    cdef Py_ssize_t i, n = roll.shape[0]
    cdef double s
    with nogil:
        for i in range(n):
            roll[i] = atan2(c[i, 2, 1], c[i, 2, 2])
            s = c[i, 2, 0]
            s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
            pitch[i] = -asin(s)
            yaw[i] = atan2(c[i, 1, 0], c[i, 0, 0])


def ned_dcm(const double[::1] lat, const double[::1] lon, double[:, :, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0], sa = lat.shape[0] > 1, so = lon.shape[0] > 1
    with nogil:
        for i in range(n):
            ned_dcm_1(lat[i * sa], lon[i * so], &out[i, 0, 0])


def ned_displacement(const double[:, ::1] r, const double[:, ::1] c_e_n,
                     const double[::1] r0, double[:, ::1] out):
    """C_e^n (r_eb^e - r_e0^e) per state; returns the first non-finite state, or -1."""
    # The difference is taken first, so each component keeps the precision of the
    # displacement rather than of the geocentric distance.
    cdef Py_ssize_t i, n = out.shape[0], bad = -1
    cdef double d[3]
    cdef double acc = 0.0
    with nogil:
        for i in range(n):
            acc = acc + nan_sum(&r[i, 0], 3)
            sub3(&r[i, 0], &r0[0], d)
            mat3_vec(&c_e_n[0, 0], d, &out[i, 0])
        if acc != 0.0:
            bad = first_bad(&r[0, 0], n, 3, 3)
    return bad


def ned2ecef(const double[:, ::1] r_n, const double[:, ::1] c_e_n, const double[::1] r0,
             double[:, ::1] out):
    # r_eb^e = r_e0^e + C_n^e r^n.
    cdef Py_ssize_t i, n = out.shape[0]
    with nogil:
        for i in range(n):
            mat3t_vec(&c_e_n[0, 0], &r_n[i, 0], &out[i, 0])
            add3(&out[i, 0], &r0[0], &out[i, 0])


def ecef2nedv(const double[:, ::1] v, const double[::1] lat, const double[::1] lon,
              bint inverse, double[:, ::1] out):
    # v^n = C_e^n v^e (eq. 2.152), or v^e = C_n^e v^n with `inverse`, C_e^n per state.
    cdef Py_ssize_t i, n = out.shape[0], sv = v.shape[0] > 1
    cdef Py_ssize_t sa = lat.shape[0] > 1, so = lon.shape[0] > 1
    cdef double c[9]
    with nogil:
        for i in range(n):
            ned_dcm_1(lat[i * sa], lon[i * so], c)
            if inverse:
                mat3t_vec(c, &v[i * sv, 0], &out[i, 0])
            else:
                mat3_vec(c, &v[i * sv, 0], &out[i, 0])


def ned_rate(const double[:, ::1] w, const double[::1] lat, const double[::1] lon,
             const double[:, ::1] w_en, bint inverse, double[:, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0], sw = w.shape[0] > 1, se = w_en.shape[0] > 1
    cdef Py_ssize_t sa = lat.shape[0] > 1, so = lon.shape[0] > 1
    cdef double c[9]
    with nogil:
        for i in range(n):
            ned_dcm_1(lat[i * sa], lon[i * so], c)
            if inverse:
                ned2ecef_rate_1(c, &w[i * sw, 0], &w_en[i * se, 0], &out[i, 0])
            else:
                ned_rate_1(c, &w[i * sw, 0], &w_en[i * se, 0], &out[i, 0])


def ecef2ned_attitude(const double[:, :, ::1] c_b_e, const double[::1] lat,
                      const double[::1] lon, double[:, :, ::1] out):
    # C_b^n = C_e^n C_b^e (section 2.5.2).
    cdef Py_ssize_t i, n = out.shape[0], sc = c_b_e.shape[0] > 1
    cdef Py_ssize_t sa = lat.shape[0] > 1, so = lon.shape[0] > 1
    cdef double c[9]
    with nogil:
        for i in range(n):
            ned_dcm_1(lat[i * sa], lon[i * so], c)
            mat3_mul(c, &c_b_e[i * sc, 0, 0], &out[i, 0, 0])


def transport_rate(const double[:, ::1] v_n, const double[::1] lat, const double[::1] h,
                   double R0, double e2, double[:, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0], sv = v_n.shape[0] > 1
    cdef Py_ssize_t sa = lat.shape[0] > 1, sh = h.shape[0] > 1
    with nogil:
        for i in range(n):
            transport_rate_1(&v_n[i * sv, 0], lat[i * sa], h[i * sh], R0, e2, &out[i, 0])


# Kinds of inertial conversion, for the batch loops.
R, V, A, RATE, ATTITUDE = 0, 1, 2, 3, 4


def groves(int kind, bint inverse, const double[::1] dt, double omega,
           const double[:, ::1] x0, const double[:, ::1] x1, const double[:, ::1] x2,
           double[:, ::1] out):
    """ECEF <-> Groves' ECI for one kind of quantity, the motion built per state (eq. 2.145).

    Vectors are (N or 1, 3); attitudes (N or 1, 9), row-major. Returns -1, or >= 0 if an
    input is not finite.
    """
    cdef Py_ssize_t i, n = out.shape[0], st = dt.shape[0] > 1, bad = -1
    cdef Py_ssize_t s0 = x0.shape[0] > 1, s1 = x1.shape[0] > 1, s2 = x2.shape[0] > 1
    cdef Py_ssize_t w0 = x0.shape[1], w1 = x1.shape[1], w2 = x2.shape[1]
    cdef Motion m
    cdef double acc = 0.0
    with nogil:
        for i in range(n):
            acc = acc + (nan_sum(&dt[i * st], 1) + nan_sum(&x0[i * s0, 0], w0)
                         + nan_sum(&x1[i * s1, 0], w1) + nan_sum(&x2[i * s2, 0], w2))
            groves_motion_1(dt[i * st], omega, &m)
            inertial_op(kind, inverse, &m, &x0[i * s0, 0], &x1[i * s1, 0], &x2[i * s2, 0],
                        &out[i, 0])
        if acc != 0.0:
            bad = 0     # which argument, the caller finds out
    return bad


cdef inline double _groves_states(const double* cos_, const double* sin_, double omega,
                                  const double* dt, const double* r, const double* v,
                                  const double* a, const double* w, const double* c,
                                  Py_ssize_t m, double* r_i, double* v_i, double* a_i,
                                  double* w_i, double* c_i) noexcept nogil:
    # groves_kinematics' m states, every input of m rows (C order): no stride to read at
    # run time and no branch, so the loop vectorises. Returns NaN if an input is not
    # finite, else 0 (a flag selected per state, not a sum, so that no order of additions
    # binds the loop).
    cdef Py_ssize_t j
    cdef double bad = 0.0, t
    cdef Motion mo
    for j in range(m):
        t = (nan_sum(&dt[j], 1) + nan_sum(&r[3 * j], 3) + nan_sum(&v[3 * j], 3)
             + nan_sum(&a[3 * j], 3) + nan_sum(&w[3 * j], 3) + nan_sum(&c[9 * j], 9))
        bad = t if t != t else bad
        groves_motion_cs(cos_[j], sin_[j], omega, &mo)
        inertial_r_1(&mo, &r[3 * j], &r_i[3 * j])
        inertial_v_1(&mo, &r[3 * j], &v[3 * j], &v_i[3 * j])
        inertial_a_1(&mo, &r[3 * j], &v[3 * j], &a[3 * j], &a_i[3 * j])
        inertial_rate_1(&mo, &w[3 * j], &w_i[3 * j])
        inertial_attitude_1(&mo, &c[9 * j], &c_i[9 * j])
    return bad


def groves_kinematics(const double[::1] dt, double omega, const double[:, ::1] r,
                      const double[:, ::1] v, const double[:, ::1] a,
                      const double[:, ::1] w, const double[:, ::1] c,
                      double[:, ::1] r_i, double[:, ::1] v_i, double[:, ::1] a_i,
                      double[:, ::1] w_i, double[:, ::1] c_i):
    """A whole state ECEF -> Groves' ECI in one pass: eqs 2.145-2.149, the motion once.

    The cosine and sine of -omega_ie dt come for 256 states at a time (_trig.sincos_n, a
    loop that vectorises), or once for a dt of one element. Returns -1, or >= 0 if an
    input is not finite.
    """
    cdef Py_ssize_t i, j, i0, m_, n = r_i.shape[0], st = dt.shape[0] > 1, bad = -1
    cdef Py_ssize_t sr = r.shape[0] > 1, sv = v.shape[0] > 1, sa = a.shape[0] > 1
    cdef Py_ssize_t sw = w.shape[0] > 1, sc = c.shape[0] > 1
    cdef bint every = st and sr and sv and sa and sw and sc
    cdef Motion m
    cdef double acc = 0.0
    cdef double angle[256]
    cdef double sin_[256]
    cdef double cos_[256]
    if n == 0:
        return bad
    with nogil:
        if not st:
            sincos_1(-omega * dt[0], &sin_[0], &cos_[0])
            for j in range(1, 256):
                sin_[j] = sin_[0]
                cos_[j] = cos_[0]
        for i0 in range(0, n, 256):
            m_ = min(256, n - i0)
            if st:
                for j in range(m_):
                    angle[j] = -omega * dt[i0 + j]
                sincos_n(angle, m_, sin_, cos_)
            if every:     # the batch of all N: the loop that vectorises
                acc = acc + _groves_states(cos_, sin_, omega, &dt[i0], &r[i0, 0], &v[i0, 0],
                                           &a[i0, 0], &w[i0, 0], &c[i0, 0], m_, &r_i[i0, 0],
                                           &v_i[i0, 0], &a_i[i0, 0], &w_i[i0, 0],
                                           &c_i[i0, 0])
                continue
            for j in range(m_):
                i = i0 + j
                acc = acc + (nan_sum(&dt[i * st], 1) + nan_sum(&r[i * sr, 0], 3)
                             + nan_sum(&v[i * sv, 0], 3) + nan_sum(&a[i * sa, 0], 3)
                             + nan_sum(&w[i * sw, 0], 3) + nan_sum(&c[i * sc, 0], 9))
                groves_motion_cs(cos_[j], sin_[j], omega, &m)
                inertial_r_1(&m, &r[i * sr, 0], &r_i[i, 0])
                inertial_v_1(&m, &r[i * sr, 0], &v[i * sv, 0], &v_i[i, 0])
                inertial_a_1(&m, &r[i * sr, 0], &v[i * sv, 0], &a[i * sa, 0], &a_i[i, 0])
                inertial_rate_1(&m, &w[i * sw, 0], &w_i[i, 0])
                inertial_attitude_1(&m, &c[i * sc, 0], &c_i[i, 0])
        if acc != 0.0:
            bad = 0     # which argument, the caller finds out
    return bad


def inertial(int kind, bint inverse, const double[:, ::1] c, const double[:, ::1] c_dot,
             const double[:, ::1] c_ddot, const double[:, ::1] w, const double[:, ::1] x0,
             const double[:, ::1] x1, const double[:, ::1] x2, double[:, ::1] out):
    """ECEF <-> any inertial frame given C_e^i (N or 1, 9), C', C'' and omega_ie^e (N or 1, 3)."""
    cdef Py_ssize_t i, n = out.shape[0], sc = c.shape[0] > 1, sd = c_dot.shape[0] > 1
    cdef Py_ssize_t sdd = c_ddot.shape[0] > 1, sw = w.shape[0] > 1
    cdef Py_ssize_t s0 = x0.shape[0] > 1, s1 = x1.shape[0] > 1, s2 = x2.shape[0] > 1
    cdef Motion m
    with nogil:
        for i in range(n):
            motion_from(&c[i * sc, 0], &c_dot[i * sd, 0], &c_ddot[i * sdd, 0], &w[i * sw, 0],
                        &m)
            inertial_op(kind, inverse, &m, &x0[i * s0, 0], &x1[i * s1, 0], &x2[i * s2, 0],
                        &out[i, 0])


def gcrs_motion(const double[:, ::1] q, const double[:, ::1] q_dot, const double[::1] era,
                const double[:, ::1] w, double era_rate, double[:, ::1] c, double[:, ::1] c_dot,
                double[:, ::1] c_ddot, double[:, ::1] w_ie):
    """The GCRS motion per state from Q, Q' (N or 1, 9), ERA (N or 1,) and W (N or 1, 9)."""
    cdef Py_ssize_t i, n = c.shape[0], sq = q.shape[0] > 1, se = era.shape[0] > 1
    cdef Py_ssize_t sw = w.shape[0] > 1, sd = q_dot.shape[0] > 1
    cdef Motion m
    with nogil:
        for i in range(n):
            gcrs_motion_1(&q[i * sq, 0], &q_dot[i * sd, 0], era[i * se], &w[i * sw, 0],
                          era_rate, &m)
            copy(m.c, &c[i, 0], 9)
            copy(m.c_dot, &c_dot[i, 0], 9)
            copy(m.c_ddot, &c_ddot[i, 0], 9)
            copy(m.w, &w_ie[i, 0], 3)


def groves_motion(const double[::1] dt, double omega, double[:, ::1] c, double[:, ::1] c_dot,
                  double[:, ::1] c_ddot, double[:, ::1] w):
    cdef Py_ssize_t i, n = c.shape[0]
    cdef Motion m
    with nogil:
        for i in range(n):
            groves_motion_1(dt[i], omega, &m)
            copy(m.c, &c[i, 0], 9)
            copy(m.c_dot, &c_dot[i, 0], 9)
            copy(m.c_ddot, &c_ddot[i, 0], 9)
            copy(m.w, &w[i, 0], 3)


def propagate(const double[:, ::1] j, const double[:, ::1] c, int m, int k,
              double[:, ::1] out):
    """sym(J Sigma J^T) per state, J m x k and Sigma k x k flattened to (N or 1, ...)."""
    cdef Py_ssize_t i, n = out.shape[0], sj = j.shape[0] > 1, sc = c.shape[0] > 1
    cdef double tmp[36]
    if m > 6 or k > 6:
        raise ValueError('propagate: at most 6 x 6')
    with nogil:
        for i in range(n):
            congruence(&j[i * sj, 0], &c[i * sc, 0], m, k, tmp, &out[i, 0])


def all_finite(const double[::1] a):
    """Whether every element of a flat float64 array is finite."""
    cdef bint ok
    with nogil:
        ok = finite_all(&a[0], a.shape[0]) if a.shape[0] else True
    return ok


# --- gravity --------------------------------------------------------------------------------
# The one gravity model (Somigliana with its height and north terms, Groves eqs 2.134, 2.139,
# 2.140), each constant of the ellipsoid given as a double as the loops above take R0 and e2.

def gravity_ned(const double[::1] lat, const double[::1] h, double R0, double e2,
                double omega, double mu, double gamma_e, double k, double[:, ::1] out):
    """g_b^n (m/s^2, NED axes) at geodetic latitude (N or 1,) and height (N or 1,)."""
    cdef Py_ssize_t i, n = out.shape[0], sa = lat.shape[0] > 1, sh = h.shape[0] > 1
    cdef Gravity g
    gravity_model_1(R0, e2, omega, mu, gamma_e, k, &g)
    with nogil:
        for i in range(n):
            gravity_ned_1(&g, lat[i * sa], h[i * sh], &out[i, 0])


def gravity_ecef(const double[:, ::1] r, double R0, double e2, double omega, double mu,
                 double gamma_e, double k, int iterations, double[:, ::1] out):
    """g_b^e (m/s^2, ECEF axes) at r_eb^e (N, 3), its latitude and height by Bowring.

    Returns the indices of the first non-finite point and of the first within 100 km of the
    centre, each -1 if none.
    """
    cdef Py_ssize_t i, n = out.shape[0], bad = -1, centre = -1
    cdef double lat, lon, h
    cdef double c[9]
    cdef double acc = 0.0
    cdef Gravity g
    gravity_model_1(R0, e2, omega, mu, gamma_e, k, &g)
    with nogil:
        for i in range(n):
            acc = acc + nan_sum(&r[i, 0], 3)
            if not ecef2geodetic_1(&r[i, 0], R0, e2, iterations, &lat, &lon, &h):
                if centre < 0:
                    centre = i
                lat = 0.0
                lon = 0.0
                h = 0.0
            ned_dcm_1(lat, lon, c)
            gravity_ecef_1(&g, c, lat, h, &out[i, 0])
        if acc != 0.0:
            bad = first_bad(&r[0, 0], n, 3, 3)
    return bad, centre
