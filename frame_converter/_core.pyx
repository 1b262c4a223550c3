# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
# cython: cdivision=True
"""The compiled core's Python face: the batch loops and the per-message calls.

Groves, Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems, 2nd
ed. Every equation is coded once, per state, as an inline nogil kernel in a header-only
.pxd, by the math: _ellipsoid (the WGS-84 model, eqs 2.105, 2.106, 2.112), _rotation
(section 2.2), _inertial (ECEF <-> ECI, eqs 2.145-2.149, for any model of the inertial frame
through its C_e^i and derivatives), _local_level (ECEF <-> NED, eqs 2.150-2.153, and the
transport rate, eq. 5.44), _linalg (3x3 / 6x6 algebra) and _message (one message's
conversion on the buffers of _layout).

Here: `def` batch loops over those kernels, which the Python modules call once their
arguments are checked (each batched array has a leading axis of N or 1, a length-1 axis
broadcasting over the batch); and one fused call per message (`odometry`, `imu`), and
`Serialized`, the same call from a message's CDR bytes to its outputs' CDR bytes (through
the codec, _cdr.pxd), for the node. Units are SI, angles radians.
"""

from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_FromStringAndSize, PyBytes_GET_SIZE
from cpython.ref cimport Py_INCREF
from cpython.tuple cimport PyTuple_New, PyTuple_SET_ITEM
from libc.math cimport asin, atan2, sqrt
from libc.stdint cimport int32_t, int64_t, uint32_t
from libc.string cimport memcmp

from ._cdr cimport CDR_OK, Header, KIND_IMU, KIND_ODOMETRY, message_size, read_message, \
    write_message
from ._ellipsoid cimport bowring_1, ecef2geodetic_1, geodetic2ecef_1, min_geocentric_radius, \
    radii_1
from ._gravity cimport Gravity, gravity_ecef_1, gravity_model_1, gravity_ned_1
from ._inertial cimport ClockNode, Motion, clock_motion_1, gcrs_motion_1, groves_motion_1, \
    inertial_a_1, inertial_attitude_1, inertial_op, inertial_r_1, inertial_rate_1, \
    inertial_v_1, motion_from, pack_motion
from ._layout cimport B_ECI, B_ENU, B_NED, C_BAD_QUATERNION, C_DEGENERATE_CENTRE, \
    C_DEGENERATE_POLE, C_NON_FINITE, C_NON_FINITE_RESULT, C_OK, F_GEO, F_HAS_GEO, \
    F_HAS_R_COV, F_HAS_V_COV, F_R, F_R_COV, F_RV_COV, F_SIZE, F_V, F_V_COV, I_A, I_A_COV, \
    I_ECEF, I_HAS_A, I_HAS_Q, I_HAS_W, I_Q, I_Q_COV, I_SIZE, I_W, I_W_COV, O_POSE, O_Q, O_R, \
    O_SIZE, O_TWIST, O_V, O_W
from ._linalg cimport add3, block_diag, congruence, copy, dot3, finite_all, first_bad, \
    mat3_mul, mat3_mult, mat3_vec, mat3t_vec, nan_sum, skew3, sub3, transpose3
from ._local_level cimport ned2ecef_rate_1, ned_dcm_1, ned_enu_dcm, ned_rate_1, \
    transport_rate_1
from ._message cimport ConfigC, imu_1, odometry_1
from ._rotation cimport dcm2quat_1, elementary_1, normalize_1, quat2dcm_1

import numpy as np

MIN_GEOCENTRIC_RADIUS = min_geocentric_radius()
cdef double _MIN_R2 = MIN_GEOCENTRIC_RADIUS * MIN_GEOCENTRIC_RADIUS

# C_ned^enu, for Config's covariance turn.
cdef double C_NED_ENU_[9]
ned_enu_dcm(C_NED_ENU_)


# --- batch loops ----------------------------------------------------------------------------
# Each loop runs over N = out.shape[0]; an input whose leading axis is 1 is broadcast
# (its stride along the batch is taken as 0).

def radii_of_curvature(const double[::1] lat, double R0, double e2, double[::1] r_n,
                       double[::1] r_e):
    cdef Py_ssize_t i, n = r_n.shape[0], sl = lat.shape[0] > 1
    with nogil:
        for i in range(n):
            radii_1(lat[i * sl], R0, e2, &r_n[i], &r_e[i])


def geodetic2ecef(const double[::1] lat, const double[::1] lon, const double[::1] h,
                  double R0, double e2, double[:, ::1] out):
    cdef Py_ssize_t i, n = out.shape[0]
    cdef Py_ssize_t sa = lat.shape[0] > 1, so = lon.shape[0] > 1, sh = h.shape[0] > 1
    with nogil:
        for i in range(n):
            geodetic2ecef_1(lat[i * sa], lon[i * so], h[i * sh], R0, e2, &out[i, 0])


def ecef2geodetic(const double[:, ::1] r, double R0, double e2, int iterations,
                  double[::1] lat, double[::1] lon, double[::1] h):
    """Return the indices of the first non-finite point and of the first within 100 km of
    the centre, each -1 if none."""
    cdef Py_ssize_t i, n = lat.shape[0], bad = -1, centre = -1
    cdef double acc = 0.0
    cdef double one_f = sqrt(1.0 - e2)
    cdef double ep2_b = e2 / (1.0 - e2) * R0 * one_f
    with nogil:
        # Bowring's arithmetic for the whole batch first (it vectorises), the latitude's
        # tangent parked in lat and lon, then the two atan2 per point.
        for i in range(n):
            acc = acc + nan_sum(&r[i, 0], 3)
            bowring_1(&r[i, 0], R0, e2, one_f, ep2_b, iterations, &lat[i], &lon[i], &h[i])
        for i in range(n):
            lat[i] = atan2(lat[i], lon[i])
            lon[i] = atan2(r[i, 1], r[i, 0])
            if centre < 0 and dot3(&r[i, 0], &r[i, 0]) < _MIN_R2:
                centre = i
        if acc != 0.0:
            bad = first_bad(&r[0, 0], n, 3, 3)
    return bad, centre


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


def groves_kinematics(const double[::1] dt, double omega, const double[:, ::1] r,
                      const double[:, ::1] v, const double[:, ::1] a,
                      const double[:, ::1] w, const double[:, ::1] c,
                      double[:, ::1] r_i, double[:, ::1] v_i, double[:, ::1] a_i,
                      double[:, ::1] w_i, double[:, ::1] c_i):
    """A whole state ECEF -> Groves' ECI in one pass: eqs 2.145-2.149, the motion once.

    Returns -1, or >= 0 if an input is not finite.
    """
    cdef Py_ssize_t i, n = r_i.shape[0], st = dt.shape[0] > 1, bad = -1
    cdef Py_ssize_t sr = r.shape[0] > 1, sv = v.shape[0] > 1, sa = a.shape[0] > 1
    cdef Py_ssize_t sw = w.shape[0] > 1, sc = c.shape[0] > 1
    cdef Motion m
    cdef double acc = 0.0
    with nogil:
        for i in range(n):
            acc = acc + (nan_sum(&dt[i * st], 1) + nan_sum(&r[i * sr, 0], 3)
                         + nan_sum(&v[i * sv, 0], 3) + nan_sum(&a[i * sa, 0], 3)
                         + nan_sum(&w[i * sw, 0], 3) + nan_sum(&c[i * sc, 0], 9))
            groves_motion_1(dt[i * st], omega, &m)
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


def clock_motion(const double[::1] q, const double[::1] q_dot, const double[::1] q_ddot,
                 double era, const double[::1] w, double era_rate, double dt,
                 double[::1] out):
    """The GCRS motion dt s after a minute node (Q, Q', Q'', W: 9 each), packed into 30."""
    cdef ClockNode n
    if q.shape[0] != 9 or q_dot.shape[0] != 9 or q_ddot.shape[0] != 9 or w.shape[0] != 9 \
            or out.shape[0] != 30:
        raise ValueError('clock_motion: buffers of the wrong size')
    cdef Motion m
    copy(&q[0], n.q, 9)
    copy(&q_dot[0], n.q_dot, 9)
    copy(&q_ddot[0], n.q_ddot, 9)
    copy(&w[0], n.w, 9)
    n.era = era
    clock_motion_1(&n, dt, era_rate, &m)
    pack_motion(&m, &out[0])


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


# --- one message ----------------------------------------------------------------------------
# The names Python reads the layout of _layout.pxd by.
ODOM_R, ODOM_Q, ODOM_V, ODOM_W, ODOM_POSE_COV, ODOM_TWIST_COV, ODOM_SIZE = \
    O_R, O_Q, O_V, O_W, O_POSE, O_TWIST, O_SIZE
IMU_Q, IMU_W, IMU_A, IMU_Q_COV, IMU_W_COV, IMU_A_COV, IMU_SIZE = \
    I_Q, I_W, I_A, I_Q_COV, I_W_COV, I_A_COV, I_SIZE
FIX_R, FIX_V, FIX_R_COV, FIX_V_COV, FIX_RV_COV, FIX_GEODETIC, FIX_SIZE = \
    F_R, F_V, F_R_COV, F_V_COV, F_RV_COV, F_GEO, F_SIZE
HAS_R_COV, HAS_V_COV, HAS_GEODETIC = F_HAS_R_COV, F_HAS_V_COV, F_HAS_GEO
HAS_Q, HAS_W, HAS_A, ECEF_FRAMED = I_HAS_Q, I_HAS_W, I_HAS_A, I_ECEF
ECI, NED, ENU = B_ECI, B_NED, B_ENU
OK, NON_FINITE, BAD_QUATERNION, DEGENERATE_CENTRE, DEGENERATE_POLE, NON_FINITE_RESULT = \
    C_OK, C_NON_FINITE, C_BAD_QUATERNION, C_DEGENERATE_CENTRE, C_DEGENERATE_POLE, \
    C_NON_FINITE_RESULT


cdef class Config:
    """The per-configuration constants of the message conversion, precomputed once.

    child: twist in child axes; local: local-level NED; gcrs: the motion of ECI is given
    per message, not built from dt; outputs: mask of ECI, NED, ENU; tolerance: of |q|;
    omega: earth rate, rad/s; R0, e2: the ellipsoid; the origin's geodetic latitude,
    longitude (rad) and height (m).
    """

    cdef ConfigC c

    def __init__(self, bint child, bint local, bint gcrs, int outputs, double tolerance,
                 double omega, double R0, double e2, double lat0, double lon0, double h0):
        self.c.child, self.c.local, self.c.gcrs, self.c.outputs = child, local, gcrs, outputs
        self.c.tolerance, self.c.omega, self.c.R0, self.c.e2 = tolerance, omega, R0, e2
        self.c.lat0, self.c.lon0, self.c.h0 = lat0, lon0, h0
        geodetic2ecef_1(lat0, lon0, h0, R0, e2, self.c.origin)
        ned_dcm_1(lat0, lon0, self.c.c_e_n0)
        # diag(C_e^n0, C_e^n0) turns a (linear, angular) 6x6 covariance into the fixed
        # frame, diag(C, C) of C_NED_ENU into ENU.
        block_diag(self.c.c_e_n0, self.c.c_e_n0, self.c.t_e_n0)
        block_diag(C_NED_ENU_, C_NED_ENU_, self.c.t_enu)

    @property
    def origin_ecef(self):
        """r_e0^e of the origin, m."""
        return [self.c.origin[0], self.c.origin[1], self.c.origin[2]]



cdef int64_t _NS = 1000000000

cdef enum:
    # Why a message is dropped, beyond the kernels' C_* (0-5) and the codec's CDR_* (16-19,
    # bytes that are no message).
    C_WRONG_FRAME_ID = 6
    C_BAD_STAMP = 7
    # The field a wrong_frame_id concerns.
    FIELD_FRAME_ID = 0
    FIELD_CHILD_FRAME_ID = 1

WRONG_FRAME_ID, BAD_STAMP = C_WRONG_FRAME_ID, C_BAD_STAMP
FRAME_ID, CHILD_FRAME_ID = FIELD_FRAME_ID, FIELD_CHILD_FRAME_ID


cdef class Fix:
    """The latest converted Odometry, kept for the Imus: r_eb^e, v_eb^e and their covariances.

    The FIX_* buffer: r (m) and v_eb^e (m/s, ECEF axes); their 3x3 covariances and
    cross-covariance (ECEF axes; zero where not provided); with a local-level NED the body's
    geodetic latitude, longitude (rad) and height (m). In child twist axes v_eb^e = C_b^e v^b
    carries the attitude's error too, so the velocity's covariance holds the pose's share.
    Written by `Stream` on each converted Odometry; `valid` is False until the first.
    """

    cdef double buf[F_SIZE]
    cdef readonly int flags
    cdef readonly bint valid
    cdef readonly int64_t stamp_ns

    def __init__(self, r=None, v_e=None, r_cov=None, v_cov=None, rv_cov=None, geodetic=None,
                 int64_t stamp_ns=0):
        """An empty fix, or one of its parts (m, m/s, ECEF axes; geodetic rad, rad, m)."""
        cdef int k
        for k in range(F_SIZE):
            self.buf[k] = 0.0
        self.flags, self.valid, self.stamp_ns = 0, False, stamp_ns
        if r is None:
            return
        parts = ((F_R, r, 3, 0), (F_V, v_e, 3, 0), (F_R_COV, r_cov, 9, F_HAS_R_COV),
                 (F_V_COV, v_cov, 9, F_HAS_V_COV), (F_RV_COV, rv_cov, 9, 0),
                 (F_GEO, geodetic, 3, F_HAS_GEO))
        for start, value, size, bit in parts:
            if value is None:
                continue
            flat = np.ascontiguousarray(value, dtype=float).reshape(-1)
            if flat.shape[0] != size:
                raise ValueError(f'Fix: {size} numbers where {flat.shape[0]} were given')
            for k in range(size):
                self.buf[start + k] = flat[k]
            self.flags |= bit
        self.valid = True

    cdef object _part(self, int start, int size, int bit):
        if bit and not self.flags & bit:
            return None
        out = np.empty(size)
        cdef double[::1] view = out
        copy(self.buf + start, &view[0], size)
        return out if size == 3 else out.reshape(3, 3)

    @property
    def r(self):
        """r_eb^e, m."""
        return self._part(F_R, 3, 0)

    @property
    def v_e(self):
        """v_eb^e, m/s, ECEF axes."""
        return self._part(F_V, 3, 0)

    @property
    def r_cov(self):
        """The position's covariance (3, 3), m^2, ECEF axes; None if not provided."""
        return self._part(F_R_COV, 9, F_HAS_R_COV)

    @property
    def v_cov(self):
        """The velocity's covariance (3, 3), (m/s)^2, ECEF axes; None if not provided."""
        return self._part(F_V_COV, 9, F_HAS_V_COV)

    @property
    def rv_cov(self):
        """The position-velocity cross-covariance (3, 3); None unless both are provided."""
        if not (self.flags & F_HAS_R_COV and self.flags & F_HAS_V_COV):
            return None
        return self._part(F_RV_COV, 9, 0)

    @property
    def geodetic(self):
        """(latitude, longitude, height) of r (rad, rad, m), kept for a local-level NED."""
        if not self.flags & F_HAS_GEO:
            return None
        return (self.buf[F_GEO], self.buf[F_GEO + 1], self.buf[F_GEO + 2])

    cdef bint fresh(self, int64_t stamp_ns, int64_t max_age_ns) noexcept:
        # Within max_age_ns of the stamp, in integer nanoseconds (max_age_ns: the limit
        # floored), so that no float of the stamps rounds the comparison.
        cdef int64_t age = stamp_ns - self.stamp_ns
        return self.valid and (age if age >= 0 else -age) <= max_age_ns


cdef class EciMotion:
    """The motion of ECI relative to ECEF (C_e^i, C', C'', omega_ie^e) at a message's stamp.

    Groves' frame (eq. 2.145) turns at `omega` from t0 = (t0_sec, t0_nanosec); GCRS
    (gcrs=True) takes Q + Q' dt + Q'' dt^2 / 2 and ERA + ERA' dt from the stamp's whole UTC
    minute, whose terms `clock.node_terms(minute)` (gcrs.GcrsClock) gives when the minute
    changes; `era_rate` is ERA's rate, rad/s.
    """

    cdef bint gcrs
    cdef double omega, era_rate
    cdef int64_t t0_sec, t0_ns
    cdef object clock
    cdef ClockNode node
    cdef int64_t node_sec
    cdef bint has_node

    def __init__(self, bint gcrs, double omega, int64_t t0_sec, int64_t t0_nanosec,
                 object clock, double era_rate):
        if gcrs and clock is None:
            raise ValueError('EciMotion: GCRS needs its clock')
        self.gcrs, self.omega, self.era_rate = gcrs, omega, era_rate
        self.t0_sec, self.t0_ns = t0_sec, t0_nanosec
        self.clock, self.has_node, self.node_sec = clock, False, 0

    cdef int at(self, int64_t sec, uint32_t nanosec, Motion* m) except -1:
        cdef int64_t minute
        cdef int k
        if self.gcrs:
            minute = sec - ((sec % 60) + 60) % 60     # floored: the minute of a negative sec
            if not self.has_node or minute != self.node_sec:
                terms = self.clock.node_terms(minute)
                for k in range(9):
                    self.node.q[k] = terms[0][k]
                    self.node.q_dot[k] = terms[1][k]
                    self.node.q_ddot[k] = terms[2][k]
                    self.node.w[k] = terms[4][k]
                self.node.era = terms[3]
                self.node_sec, self.has_node = minute, True
            clock_motion_1(&self.node, <double>(sec - minute) + nanosec * 1e-9, self.era_rate,
                           m)
        else:
            groves_motion_1(<double>(sec - self.t0_sec)
                            + <double>(<int64_t>nanosec - self.t0_ns) * 1e-9, self.omega, m)
        return 0

    def packed(self, int64_t sec, uint32_t nanosec):
        """Return the motion at the stamp: C, C', C'' (row-major) and omega_ie^e, 30 numbers."""
        cdef Motion m
        self.at(sec, nanosec, &m)
        out = np.empty(30)
        cdef double[::1] view = out
        pack_motion(&m, &view[0])
        return out


cdef class Stream:
    """One configuration's decision per message: converted, or dropped with a reason code.

    The one coding of every message rule, for CDR bytes (`odometry`, `imu`) and for a
    message object's numbers (`odometry_numbers`, `imu_numbers`) alike: the frame ids
    (an Odometry's header.frame_id is the ECEF frame id and its child_frame_id names a
    body other than it; an Imu's frame id is the ECEF one or a sensor frame, REP 145), the
    stamp (nanosec < 1e9), which covariances are provided (element 0 not -1), the fix's age
    (integer nanoseconds), the motion of ECI at the stamp, and the conversion (odometry_1,
    imu_1). On a drop the call returns the code and sets `drop_field` (the number's index in
    the input buffer, or FRAME_ID / CHILD_FRAME_ID), `drop_value` (| |q| - 1 |, or the
    nanosec) and `drop_text` (the refused frame id); Python only puts these into words.

    cfg: the core's configuration; ecef_frame_id: the inputs' frame id; frame_ids and rows:
    per output, its frame id (UTF-8, NUL-free) and its row in the core's buffers (0 ECI, 1
    NED, 2 ENU); max_age_ns: max_odom_age floored to nanoseconds; motion: the motion of ECI
    at a stamp; fix: the latest Odometry's fix, written by each converted Odometry and read
    by each Imu (shared by the streams of successive configurations).
    """

    cdef ConfigC c
    cdef bytes ecef
    cdef tuple frames
    cdef const char* frame_p[3]
    cdef Py_ssize_t frame_n[3]
    cdef int rows[3]
    cdef int n_out
    cdef int64_t max_age_ns
    cdef EciMotion motion
    cdef readonly Fix fix
    cdef double inp[O_SIZE]
    cdef double out[3 * O_SIZE]
    cdef double no_fix[F_SIZE]
    cdef readonly int missing
    cdef readonly int drop_field
    cdef readonly double drop_value
    cdef readonly bytes drop_text

    def __init__(self, Config cfg not None, bytes ecef_frame_id not None,
                 tuple frame_ids not None, tuple rows not None, int64_t max_age_ns,
                 EciMotion motion not None, Fix fix not None):
        cdef int k
        if len(frame_ids) != len(rows) or not 0 < len(rows) <= 3:
            raise ValueError('Stream: one frame id per output row, 1 to 3 of them')
        if not all(type(f) is bytes for f in frame_ids):
            raise ValueError('Stream: frame ids are bytes')
        self.c = cfg.c
        self.ecef, self.frames, self.n_out = ecef_frame_id, frame_ids, len(rows)
        for k in range(self.n_out):
            self.rows[k] = rows[k]
            if not 0 <= self.rows[k] < 3 or not cfg.c.outputs & (1 << self.rows[k]):
                raise ValueError(f'Stream: row {rows[k]} is not an output')
            self.frame_p[k] = PyBytes_AS_STRING(self.frames[k])
            self.frame_n[k] = PyBytes_GET_SIZE(self.frames[k])
        self.max_age_ns, self.motion, self.fix = max_age_ns, motion, fix
        for k in range(F_SIZE):
            self.no_fix[k] = 0.0
        self.missing, self.drop_field, self.drop_value, self.drop_text = 0, -1, 0.0, b''

    cdef int refuse(self, int code, int field, const char* text, Py_ssize_t n):
        self.drop_field = field
        self.drop_text = PyBytes_FromStringAndSize(text, n) if text != NULL else b''
        return code

    cdef int number_refused(self, int code, int size, double detail):
        # The failure path: the first number that is not finite names the field.
        cdef int k
        self.drop_field, self.drop_value, self.drop_text = -1, detail, b''
        if code == C_NON_FINITE:
            for k in range(size):
                if not finite_all(self.inp + k, 1):
                    self.drop_field = k
                    break
        return code

    cdef bint is_ecef(self, const char* frame, Py_ssize_t n) noexcept:
        return n == PyBytes_GET_SIZE(self.ecef) and memcmp(
            frame, PyBytes_AS_STRING(self.ecef), n) == 0

    cdef int stamp_refused(self, uint32_t nanosec):
        if nanosec < _NS:
            return C_OK
        self.drop_field, self.drop_value, self.drop_text = -1, nanosec, b''
        return C_BAD_STAMP

    cdef int decide_odometry(self, int32_t sec, uint32_t nanosec, const char* frame,
                             Py_ssize_t nf, const char* child, Py_ssize_t nc) except -1:
        # self.inp holds the numbers (ODOM_* layout); on C_OK self.out the rows, self.fix
        # the fix.
        cdef Motion m
        cdef double fix[F_SIZE]
        cdef double detail = 0.0
        cdef int code, flags = 0
        if not self.is_ecef(frame, nf):
            return self.refuse(C_WRONG_FRAME_ID, FIELD_FRAME_ID, frame, nf)
        if nc == 0 or (nc == nf and memcmp(child, frame, nc) == 0):
            return self.refuse(C_WRONG_FRAME_ID, FIELD_CHILD_FRAME_ID, child, nc)
        code = self.stamp_refused(nanosec)
        if code:
            return code
        self.motion.at(sec, nanosec, &m)
        # A covariance whose element 0 is -1 marks its field as not provided (nav_msgs).
        code = odometry_1(&self.c, self.inp, self.inp[O_POSE] != -1.0,
                          self.inp[O_TWIST] != -1.0, &m, self.out, fix, &flags, &detail)
        if code:
            return self.number_refused(code, O_SIZE, detail)
        copy(fix, self.fix.buf, F_SIZE)
        self.fix.flags, self.fix.valid = flags, True
        self.fix.stamp_ns = <int64_t>sec * _NS + nanosec
        return C_OK

    cdef int decide_imu(self, int32_t sec, uint32_t nanosec, const char* frame,
                        Py_ssize_t nf) except -1:
        # self.inp holds the numbers (IMU_* layout); on C_OK self.out the rows and
        # self.missing the outputs that need a fix and have none.
        cdef Motion m
        cdef double detail = 0.0
        cdef int code, flags = 0, missing = 0
        cdef bint has_fix
        cdef const double* fix
        self.missing = 0
        if nf == 0:
            return self.refuse(C_WRONG_FRAME_ID, FIELD_FRAME_ID, frame, 0)
        code = self.stamp_refused(nanosec)
        if code:
            return code
        # A covariance whose element 0 is -1 marks its field as not provided (sensor_msgs).
        if self.inp[I_Q_COV] != -1.0:
            flags |= I_HAS_Q
        if self.inp[I_W_COV] != -1.0:
            flags |= I_HAS_W
        if self.inp[I_A_COV] != -1.0:
            flags |= I_HAS_A
        if self.is_ecef(frame, nf):
            flags |= I_ECEF
        self.motion.at(sec, nanosec, &m)
        has_fix = self.fix.fresh(<int64_t>sec * _NS + nanosec, self.max_age_ns)
        fix = &self.fix.buf[0] if has_fix else &self.no_fix[0]
        code = imu_1(&self.c, self.inp, flags, &m, fix, self.fix.flags if has_fix else 0,
                     has_fix, self.out, &missing, &detail)
        if code:
            return self.number_refused(code, I_SIZE, detail)
        self.missing = missing
        return C_OK

    cdef int rows_out(self, int size, double[:, ::1] out) except -1:
        cdef int k
        if out.shape[0] != 3 or out.shape[1] != size:
            raise ValueError(f'Stream: the output rows are (3, {size})')
        for k in range(3):
            copy(self.out + k * size, &out[k, 0], size)
        return 0

    def odometry_numbers(self, int32_t sec, uint32_t nanosec, bytes frame_id not None,
                         bytes child_frame_id not None, const double[::1] numbers not None,
                         double[:, ::1] out not None):
        """Decide one Odometry given as its stamp, frame ids and numbers (ODOM_* layout).

        Returns 0 (converted: the (3, ODOM_SIZE) rows ECI, NED, ENU in `out`, the fix kept)
        or the reason code.
        """
        if numbers.shape[0] != O_SIZE:
            raise ValueError(f'Stream: {O_SIZE} Odometry numbers, not {numbers.shape[0]}')
        copy(&numbers[0], self.inp, O_SIZE)
        code = self.decide_odometry(sec, nanosec, frame_id, len(frame_id), child_frame_id,
                                    len(child_frame_id))
        if code == C_OK:
            self.rows_out(O_SIZE, out)
        return code

    def imu_numbers(self, int32_t sec, uint32_t nanosec, bytes frame_id not None,
                    const double[::1] numbers not None, double[:, ::1] out not None):
        """Decide one Imu given as its stamp, frame id and numbers (IMU_* layout).

        Returns 0 (converted: the (3, IMU_SIZE) rows in `out`, and `missing` the mask of
        the outputs that need a fix within max_odom_age and have none) or the reason code.
        """
        if numbers.shape[0] != I_SIZE:
            raise ValueError(f'Stream: {I_SIZE} Imu numbers, not {numbers.shape[0]}')
        copy(&numbers[0], self.inp, I_SIZE)
        code = self.decide_imu(sec, nanosec, frame_id, len(frame_id))
        if code == C_OK:
            self.rows_out(I_SIZE, out)
        return code

    def odometry(self, data):
        """Decide one serialized Odometry: a tuple of the outputs' CDR bytes, or the code."""
        cdef const unsigned char[::1] view
        cdef const unsigned char* p
        cdef Py_ssize_t size
        cdef Header hdr
        cdef int k, code
        if type(data) is bytes:
            p = <const unsigned char*>PyBytes_AS_STRING(data)
            size = PyBytes_GET_SIZE(data)
        else:
            view = data
            size = view.shape[0]
            p = &view[0] if size else NULL
        code = read_message(KIND_ODOMETRY, p, size, self.inp, &hdr)
        if code != CDR_OK:
            return self.refuse(code, -1, NULL, 0)
        code = self.decide_odometry(hdr.sec, hdr.nanosec, <const char*>p + hdr.frame_id,
                                    hdr.frame_id_len, <const char*>p + hdr.child, hdr.child_len)
        if code:
            return code
        result = PyTuple_New(self.n_out)
        for k in range(self.n_out):
            item = PyBytes_FromStringAndSize(
                NULL, message_size(KIND_ODOMETRY, self.frame_n[k], hdr.child_len))
            write_message(KIND_ODOMETRY, <unsigned char*>PyBytes_AS_STRING(item), hdr.sec,
                          hdr.nanosec, self.frame_p[k], self.frame_n[k],
                          <const char*>p + hdr.child, hdr.child_len,
                          self.out + self.rows[k] * O_SIZE)
            Py_INCREF(item)
            PyTuple_SET_ITEM(result, k, item)
        return result

    def imu(self, data):
        """Decide one serialized Imu: per output its CDR bytes, or None where it needs a
        fix and has none within max_odom_age; or the reason code.
        """
        cdef const unsigned char[::1] view
        cdef const unsigned char* p
        cdef const char* frame
        cdef Py_ssize_t size, frame_n
        cdef Header hdr
        cdef int k, code
        cdef bint ecef
        if type(data) is bytes:
            p = <const unsigned char*>PyBytes_AS_STRING(data)
            size = PyBytes_GET_SIZE(data)
        else:
            view = data
            size = view.shape[0]
            p = &view[0] if size else NULL
        code = read_message(KIND_IMU, p, size, self.inp, &hdr)
        if code != CDR_OK:
            return self.refuse(code, -1, NULL, 0)
        code = self.decide_imu(hdr.sec, hdr.nanosec, <const char*>p + hdr.frame_id,
                               hdr.frame_id_len)
        if code:
            return code
        ecef = self.is_ecef(<const char*>p + hdr.frame_id, hdr.frame_id_len)
        result = PyTuple_New(self.n_out)
        for k in range(self.n_out):
            if self.missing & (1 << self.rows[k]):
                item = None
            else:
                # A sensor frame (REP 145) is kept as the bytes that came.
                frame = self.frame_p[k] if ecef else <const char*>p + hdr.frame_id
                frame_n = self.frame_n[k] if ecef else hdr.frame_id_len
                item = PyBytes_FromStringAndSize(NULL, message_size(KIND_IMU, frame_n, 0))
                write_message(KIND_IMU, <unsigned char*>PyBytes_AS_STRING(item), hdr.sec,
                              hdr.nanosec, frame, frame_n, NULL, 0,
                              self.out + self.rows[k] * I_SIZE)
            Py_INCREF(item)
            PyTuple_SET_ITEM(result, k, item)
        return result
