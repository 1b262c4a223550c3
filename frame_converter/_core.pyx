# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
# cython: cdivision=True
"""The compiled core: every equation of frame_converter, coded once, per state.

Groves, Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems, 2nd
ed.: the WGS-84 model (eqs 2.105, 2.106, 2.112), rotations and quaternions (section 2.2),
ECEF <-> ECI (eqs 2.145-2.149, for any model of the inertial frame through its C_e^i and
derivatives), ECEF <-> NED (eqs 2.150-2.153) and the transport rate (eq. 5.44).

Three layers, one coding: `cdef inline` kernels on one state (pointers to 3-vectors and
row-major 3x3 / 6x6 matrices, nogil); `def` batch loops over the same kernels, which the
Python modules call once their arguments are checked (each batched array has a leading axis
of N or 1, a length-1 axis broadcasting over the batch); and one fused call per message
(`odometry`, `imu`), and `Serialized`, the same call from a message's CDR bytes to its
outputs' CDR bytes (through the codec, _cdr.pxd), for the node. Units are SI, angles
radians.
"""

from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_FromStringAndSize, PyBytes_GET_SIZE
from cpython.ref cimport Py_INCREF
from cpython.tuple cimport PyTuple_New, PyTuple_SET_ITEM
from libc.math cimport atan2, cos, fabs, sin, sqrt, tan, asin, M_PI
from libc.stdint cimport int32_t, int64_t, uint32_t
from libc.string cimport memcmp

from ._cdr cimport CDR_OK, Header, KIND_IMU, KIND_ODOMETRY, message_size, read_message, \
    write_message
from ._layout cimport I_A, I_A_COV, I_Q, I_Q_COV, I_SIZE, I_W, I_W_COV, O_POSE, O_Q, O_R, \
    O_SIZE, O_TWIST, O_V, O_W
from ._linalg cimport add3, block_diag, congruence, copy, dot3, eye3, finite_all, \
    get_block, mat3_mul, mat3_mult, mat3_vec, mat3t_mul, mat3t_vec, set_block, skew3, \
    sub3, transpose3

import numpy as np

# Below this geocentric radius the geodetic latitude is not unique (the ellipsoid's evolute
# reaches about 43 km from the centre).
MIN_GEOCENTRIC_RADIUS = 100e3
cdef double _MIN_R2 = 100e3 * 100e3

# (E, N, U) = (N_2, N_1, -N_3): ENU (REP 103) as a turn of NED axes, its own inverse.
cdef double[9] C_NED_ENU_ = [0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0]


ctypedef struct Motion:
    # C_e^i, its first and second time derivatives (1/s, 1/s^2) and omega_ie^e (rad/s).
    double c[9]
    double c_dot[9]
    double c_ddot[9]
    double w[3]


# --- WGS-84 ---------------------------------------------------------------------------------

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
    cdef double sl = sin(lat)
    cdef double cl = cos(lat)
    cdef double r_e = R0 / sqrt(1.0 - e2 * sl * sl)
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


cdef inline bint ecef2geodetic_1(const double* r, double R0, double e2, int iterations,
                                 double* lat, double* lon, double* h) noexcept nogil:
    # Geodetic latitude, longitude and height of r_eb^e by bowring_1; False within 100 km
    # of the centre, where the latitude is not unique.
    cdef double num, den
    if r[0] * r[0] + r[1] * r[1] + r[2] * r[2] < _MIN_R2:
        return False
    cdef double one_f = sqrt(1.0 - e2)
    bowring_1(r, R0, e2, one_f, e2 / (1.0 - e2) * R0 * one_f, iterations, &num, &den, h)
    lat[0] = atan2(num, den)
    lon[0] = atan2(r[1], r[0])
    return True


# --- rotations ------------------------------------------------------------------------------

cdef inline void elementary_1(double angle, int axis, double* out) noexcept nogil:
    # Frame rotation about axis 1, 2 or 3: C_old^new of the frame turned by `angle`,
    # R1 = [[1, 0, 0], [0, c, s], [0, -s, c]] and likewise (Groves section 2.2.1).
    cdef double c = cos(angle), s = sin(angle)
    # (i, j): the two axes the rotation mixes, in right-handed order after `axis`.
    cdef int i = axis % 3, j = (axis + 1) % 3
    eye3(out)
    out[3 * i + i] = c
    out[3 * j + j] = c
    out[3 * i + j] = s
    out[3 * j + i] = -s


cdef inline void quat2dcm_1(const double* q, double* out) noexcept nogil:
    # C_b^a of the unit Hamilton quaternion q_b^a = (w, x, y, z), Groves section 2.2.3.
    cdef double w = q[0], x = q[1], y = q[2], z = q[3]
    out[0] = w * w + x * x - y * y - z * z
    out[1] = 2.0 * (x * y - w * z)
    out[2] = 2.0 * (x * z + w * y)
    out[3] = 2.0 * (x * y + w * z)
    out[4] = w * w - x * x + y * y - z * z
    out[5] = 2.0 * (y * z - w * x)
    out[6] = 2.0 * (x * z - w * y)
    out[7] = 2.0 * (y * z + w * x)
    out[8] = w * w - x * x - y * y + z * z


cdef inline void dcm2quat_1(const double* c, double* q) noexcept nogil:
    # Shepperd's form of Groves section 2.2.3: the component of largest magnitude comes
    # from the diagonal (4 q_k^2 = 1 +- traces), the others from the off-diagonal pairs,
    # which keeps full precision near 180 degrees, where w -> 0. Row k of 4 q q^T is
    # 4 q_k q; normalising it gives q, and the sign makes w >= 0.
    cdef double t[4]
    cdef double row[4]
    cdef double d32 = c[7] - c[5], d13 = c[2] - c[6], d21 = c[3] - c[1]
    cdef double s21 = c[3] + c[1], s13 = c[2] + c[6], s32 = c[7] + c[5]
    cdef int k, best = 0
    t[0] = 1.0 + c[0] + c[4] + c[8]
    t[1] = 1.0 + c[0] - c[4] - c[8]
    t[2] = 1.0 - c[0] + c[4] - c[8]
    t[3] = 1.0 - c[0] - c[4] + c[8]
    for k in range(1, 4):
        if t[k] > t[best]:
            best = k
    if best == 0:
        row[0] = t[0]; row[1] = d32; row[2] = d13; row[3] = d21
    elif best == 1:
        row[0] = d32; row[1] = t[1]; row[2] = s21; row[3] = s13
    elif best == 2:
        row[0] = d13; row[1] = s21; row[2] = t[2]; row[3] = s32
    else:
        row[0] = d21; row[1] = s13; row[2] = s32; row[3] = t[3]
    cdef double scale = 1.0 / sqrt(row[0] * row[0] + row[1] * row[1] + row[2] * row[2]
                                   + row[3] * row[3])
    if row[0] < 0.0:
        scale = -scale
    for k in range(4):
        q[k] = row[k] * scale


cdef inline double normalize_1(double* q) noexcept nogil:
    # q / |q| in place; returns | |q| - 1 |, which the callers hold against a tolerance.
    cdef double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    cdef int k
    if n > 0.0:
        for k in range(4):
            q[k] = q[k] / n
    return fabs(n - 1.0)


# --- ECEF <-> inertial ----------------------------------------------------------------------

cdef inline void groves_motion_1(double dt, double omega, Motion* m) noexcept nogil:
    # Groves' ECI: C_e^i = R3(-omega_ie dt) (eq. 2.145), C' = C Omega_ie, C'' = C Omega_ie^2,
    # omega_ie^e = (0, 0, omega_ie); with C = [[c, s, 0], [-s, c, 0], [0, 0, 1]] (c, s of
    # -omega_ie dt) the products are written out: every element is +-omega^k c or s.
    cdef int i
    cdef double w2 = omega * omega
    elementary_1(-omega * dt, 3, m.c)
    cdef double c = m.c[0], s = m.c[1]
    for i in range(9):
        m.c_dot[i] = 0.0
        m.c_ddot[i] = 0.0
    m.c_dot[0] = s * omega
    m.c_dot[1] = -c * omega
    m.c_dot[3] = c * omega
    m.c_dot[4] = s * omega
    m.c_ddot[0] = -w2 * c
    m.c_ddot[1] = -w2 * s
    m.c_ddot[3] = w2 * s
    m.c_ddot[4] = -w2 * c
    m.w[0] = 0.0
    m.w[1] = 0.0
    m.w[2] = omega


cdef inline void motion_from(const double* c, const double* c_dot, const double* c_ddot,
                             const double* w, Motion* m) noexcept nogil:
    copy(c, m.c, 9)
    copy(c_dot, m.c_dot, 9)
    copy(c_ddot, m.c_ddot, 9)
    copy(w, m.w, 3)


cdef inline void gcrs_motion_1(const double* q, const double* q_dot, double era,
                               const double* w, double era_rate, Motion* m) noexcept nogil:
    # C_ITRS^GCRS = (W R3(ERA) Q)^T, Q the precession-nutation (bias included), ERA the Earth
    # rotation angle, W the polar motion (IERS Conventions 2010, ch. 5). d/dt R3(ERA) =
    # -[e3 x] R3(ERA) ERA'; the second derivative keeps the rotation term and its cross term
    # with Q' (Q'' is below 1e-16 rad/s^2). omega_ie^e is read off C_i^e C_e^i' = [w x].
    cdef double r3[9]
    cdef double e3[9]
    cdef double rq[9]
    cdef double rqd[9]
    cdef double a[9]
    cdef double b[9]
    cdef double t[9]
    cdef double z[3]
    cdef int i
    z[0] = 0.0
    z[1] = 0.0
    z[2] = 1.0
    skew3(z, e3)
    elementary_1(era, 3, r3)
    mat3_mul(r3, q, rq)
    mat3_mul(r3, q_dot, rqd)
    mat3_mul(e3, rq, a)                       # [e3 x] R3 Q
    for i in range(9):
        b[i] = rqd[i] - era_rate * a[i]
    mat3_mul(w, b, t)
    transpose3(t, m.c_dot)
    mat3_mul(e3, a, b)                        # [e3 x]^2 R3 Q
    mat3_mul(e3, rqd, a)                      # [e3 x] R3 Q'
    for i in range(9):
        b[i] = era_rate * era_rate * b[i] - 2.0 * era_rate * a[i]
    mat3_mul(w, b, t)
    transpose3(t, m.c_ddot)
    mat3_mul(w, rq, t)
    transpose3(t, m.c)
    mat3_mul(t, m.c_dot, a)                   # C_i^e C_e^i'
    m.w[0] = 0.5 * (a[7] - a[5])
    m.w[1] = 0.5 * (a[2] - a[6])
    m.w[2] = 0.5 * (a[3] - a[1])


ctypedef struct ClockNode:
    # gcrs.GcrsClock's minute node: Q, Q', Q'' (row-major, 1/s, 1/s^2), ERA (rad) and W.
    double q[9]
    double q_dot[9]
    double q_ddot[9]
    double w[9]
    double era


cdef inline void clock_motion_1(const ClockNode* n, double dt, double era_rate,
                                Motion* m) noexcept nogil:
    # The GCRS motion dt seconds (< 60) after a minute node: Q + Q' dt + Q'' dt^2 / 2,
    # Q' + Q'' dt and ERA + ERA' dt (ERA is linear in UT1, IERS Conventions 2010 eq. 5.15).
    cdef double q[9]
    cdef double q_dot[9]
    cdef int i
    for i in range(9):
        q[i] = n.q[i] + (n.q_dot[i] + 0.5 * dt * n.q_ddot[i]) * dt
        q_dot[i] = n.q_dot[i] + n.q_ddot[i] * dt
    gcrs_motion_1(q, q_dot, n.era + era_rate * dt, n.w, era_rate, m)


cdef inline void pack_motion(const Motion* m, double* out) noexcept nogil:
    # C, C', C'' (row-major) and omega_ie^e: the 30 numbers `odometry` and `imu` take.
    copy(m.c, out, 9)
    copy(m.c_dot, out + 9, 9)
    copy(m.c_ddot, out + 18, 9)
    copy(m.w, out + 27, 3)


cdef inline void inertial_r_1(const Motion* m, const double* r, double* out) noexcept nogil:
    # r_ib^i = C_e^i r_eb^e (eq. 2.146).
    mat3_vec(m.c, r, out)


cdef inline void inertial_v_1(const Motion* m, const double* r, const double* v,
                              double* out) noexcept nogil:
    # v_ib^i = C_e^i v_eb^e + C_e^i' r_eb^e (eq. 2.147: C' r = C Omega_ie r).
    cdef double a[3]
    cdef double b[3]
    mat3_vec(m.c, v, a)
    mat3_vec(m.c_dot, r, b)
    add3(a, b, out)


cdef inline void inertial_a_1(const Motion* m, const double* r, const double* v,
                              const double* acc, double* out) noexcept nogil:
    # a_ib^i = C_e^i a_eb^e + 2 C_e^i' v_eb^e + C_e^i'' r_eb^e (eq. 2.148).
    cdef double a[3]
    cdef double b[3]
    cdef double c[3]
    cdef int k
    mat3_vec(m.c, acc, a)
    mat3_vec(m.c_dot, v, b)
    mat3_vec(m.c_ddot, r, c)
    for k in range(3):
        out[k] = a[k] + 2.0 * b[k] + c[k]


cdef inline void inertial_rate_1(const Motion* m, const double* w, double* out) noexcept nogil:
    # omega_ib^i = C_e^i (omega_eb^e + omega_ie^e) (eq. 2.149).
    cdef double s[3]
    add3(w, m.w, s)
    mat3_vec(m.c, s, out)


cdef inline void inertial_attitude_1(const Motion* m, const double* c_b_e,
                                     double* out) noexcept nogil:
    # C_b^i = C_e^i C_b^e (section 2.5.1).
    mat3_mul(m.c, c_b_e, out)


cdef inline void inertial2ecef_r_1(const Motion* m, const double* r, double* out) noexcept nogil:
    # r_eb^e = C_i^e r_ib^i (eq. 2.146).
    mat3t_vec(m.c, r, out)


cdef inline void inertial2ecef_v_1(const Motion* m, const double* r, const double* v,
                                   double* out) noexcept nogil:
    # v_eb^e = C_i^e (v_ib^i - C_e^i' r_eb^e) (eq. 2.147).
    cdef double r_e[3]
    cdef double b[3]
    mat3t_vec(m.c, r, r_e)
    mat3_vec(m.c_dot, r_e, b)
    sub3(v, b, b)
    mat3t_vec(m.c, b, out)


cdef inline void inertial2ecef_a_1(const Motion* m, const double* r, const double* v,
                                   const double* acc, double* out) noexcept nogil:
    # a_eb^e = C_i^e (a_ib^i - 2 C_e^i' v_eb^e - C_e^i'' r_eb^e) (eq. 2.148).
    cdef double r_e[3]
    cdef double v_e[3]
    cdef double b[3]
    cdef double c[3]
    cdef int k
    mat3t_vec(m.c, r, r_e)
    inertial2ecef_v_1(m, r, v, v_e)
    mat3_vec(m.c_dot, v_e, b)
    mat3_vec(m.c_ddot, r_e, c)
    for k in range(3):
        b[k] = acc[k] - 2.0 * b[k] - c[k]
    mat3t_vec(m.c, b, out)


cdef inline void inertial2ecef_rate_1(const Motion* m, const double* w,
                                      double* out) noexcept nogil:
    # omega_eb^e = C_i^e omega_ib^i - omega_ie^e (eq. 2.149).
    mat3t_vec(m.c, w, out)
    sub3(out, m.w, out)


cdef inline void inertial2ecef_attitude_1(const Motion* m, const double* c_b_i,
                                          double* out) noexcept nogil:
    # C_b^e = C_i^e C_b^i.
    mat3t_mul(m.c, c_b_i, out)


# --- ECEF <-> NED ---------------------------------------------------------------------------

cdef inline void ned_dcm_1(double lat, double lon, double* out) noexcept nogil:
    # C_e^n at geodetic latitude and longitude, eq. 2.150.
    cdef double sl = sin(lat), cl = cos(lat), so = sin(lon), co = cos(lon)
    out[0] = -sl * co
    out[1] = -sl * so
    out[2] = cl
    out[3] = -so
    out[4] = co
    out[5] = 0.0
    out[6] = -cl * co
    out[7] = -cl * so
    out[8] = -sl


cdef inline void transport_rate_1(const double* v_n, double lat, double h, double R0,
                                  double e2, double* out) noexcept nogil:
    # omega_en^n = (v_E / (R_E + h), -v_N / (R_N + h), -v_E tan L / (R_E + h)), eq. 5.44.
    cdef double r_n, r_e
    radii_1(lat, R0, e2, &r_n, &r_e)
    cdef double east = v_n[1] / (r_e + h)
    out[0] = east
    out[1] = -v_n[0] / (r_n + h)
    out[2] = -east * tan(lat)


cdef inline void transport_jacobian_1(double lat, double h, double R0, double e2,
                                      double* out) noexcept nogil:
    # K with omega_en^n = K v_eb^n: eq. 5.44 is linear in the velocity, so K's columns are
    # the rates of the three unit velocities.
    cdef double unit[3]
    cdef double col[3]
    cdef int j, i
    for j in range(3):
        unit[0] = 0.0
        unit[1] = 0.0
        unit[2] = 0.0
        unit[j] = 1.0
        transport_rate_1(unit, lat, h, R0, e2, col)
        for i in range(3):
            out[3 * i + j] = col[i]


cdef inline void transport_rate_dr_1(const double* v_n, double lat, double h, double R0,
                                     double e2, double* out) noexcept nogil:
    # D = d omega_en^n / d r^n at a fixed v_eb^n: eq. 5.44 differentiated along north
    # (dL = dr_N / (R_N + h), through tan L and the radii of eqs 2.105/2.106) and down
    # (dh = -dr_D); a move east changes only the longitude, which eq. 5.44 does not hold.
    cdef double s = sin(lat), c = cos(lat)
    cdef double den = 1.0 - e2 * s * s
    cdef double r_e = R0 / sqrt(den)
    cdef double r_n = R0 * (1.0 - e2) / (den * sqrt(den))
    cdef double dr_e = R0 * e2 * s * c / (den * sqrt(den))        # dR_E / dL
    cdef double dr_n = 3.0 * r_n * e2 * s * c / den               # dR_N / dL
    cdef double ge = r_e + h, gn = r_n + h
    cdef double v_north = v_n[0], v_east = v_n[1], t = tan(lat)
    cdef double d_lat[3]
    cdef double d_h[3]
    cdef int i
    d_lat[0] = -v_east * dr_e / (ge * ge)
    d_lat[1] = v_north * dr_n / (gn * gn)
    d_lat[2] = -v_east / (c * c * ge) + v_east * t * dr_e / (ge * ge)
    d_h[0] = -v_east / (ge * ge)
    d_h[1] = v_north / (gn * gn)
    d_h[2] = v_east * t / (ge * ge)
    for i in range(3):
        out[3 * i] = d_lat[i] / gn
        out[3 * i + 1] = 0.0
        out[3 * i + 2] = -d_h[i]


cdef inline void local_level_turn_1(const double* c_e_n, double lat, double h, double R0,
                                    double e2, double* k, double* kc) noexcept nogil:
    # K of eq. 5.44 at the body (omega_en^n = K v_eb^n) and K C_e^n: a position error dr^e
    # turns the local-level axes by dtheta^n = K C_e^n dr^e, as a velocity turns them at
    # the transport rate, so C_e^n(r + dr) = (I - [dtheta x]) C_e^n.
    transport_jacobian_1(lat, h, R0, e2, k)
    mat3_mul(k, c_e_n, kc)


cdef inline void local_rate_dr_1(const double* k, const double* kc, const double* c_e_n,
                                 const double* w_n, const double* v_n, double lat, double h,
                                 double R0, double e2, double* out) noexcept nogil:
    # d omega_nb^n / d r^e of omega_nb^n = C_e^n omega_eb^e - omega_en^n(C_e^n v_eb^e, L, h)
    # with omega_eb^e and v_eb^e in ECEF axes held: ([w x] - K [v x]) K C_e^n - D C_e^n,
    # w = C_e^n omega_eb^e and v = C_e^n v_eb^e (eq. 2.153 with eq. 5.44).
    cdef double a9[9]
    cdef double b9[9]
    cdef double d9[9]
    cdef int i
    local_rate_turn_1(k, w_n, v_n, a9)
    mat3_mul(a9, kc, out)
    transport_rate_dr_1(v_n, lat, h, R0, e2, d9)
    mat3_mul(d9, c_e_n, b9)
    for i in range(9):
        out[i] = out[i] - b9[i]


cdef inline void local_rate_turn_1(const double* k, const double* w, const double* v,
                                   double* out) noexcept nogil:
    # [w x] - K [v x]: how C_e^n omega - K C_e^n v changes when the axes turn by dtheta,
    # ([w x] - K [v x]) dtheta.
    cdef double sw[9]
    cdef double sv[9]
    cdef double ksv[9]
    cdef int i
    skew3(w, sw)
    skew3(v, sv)
    mat3_mul(k, sv, ksv)
    for i in range(9):
        out[i] = sw[i] - ksv[i]


cdef inline void ned_rate_1(const double* c_e_n, const double* w_eb_e, const double* w_en_n,
                            double* out) noexcept nogil:
    # omega_nb^n = C_e^n omega_eb^e - omega_en^n (eq. 2.153); w_en_n zero for a NED frame
    # fixed to the Earth. out must not alias w_eb_e.
    mat3_vec(c_e_n, w_eb_e, out)
    sub3(out, w_en_n, out)


cdef inline void ned2ecef_rate_1(const double* c_e_n, const double* w_nb_n,
                                 const double* w_en_n, double* out) noexcept nogil:
    # omega_eb^e = C_n^e (omega_nb^n + omega_en^n) (eq. 2.153).
    cdef double s[3]
    add3(w_nb_n, w_en_n, s)
    mat3t_vec(c_e_n, s, out)


cdef inline double nan_sum(const double* a, Py_ssize_t n) noexcept nogil:
    # sum of (x - x): 0 for finite x, NaN once any x is NaN or infinite. Accumulated over a
    # whole batch without a branch, it checks the batch in the same pass as the kernel.
    cdef Py_ssize_t i
    cdef double s = 0.0
    for i in range(n):
        s = s + (a[i] - a[i])
    return s


cdef Py_ssize_t first_bad(const double* a, Py_ssize_t n, Py_ssize_t width,
                          Py_ssize_t stride) noexcept nogil:
    # The failure path: the first state (of n, `width` numbers every `stride`) not finite.
    cdef Py_ssize_t i
    for i in range(n):
        if not finite_all(a + i * stride, width):
            return i
    return -1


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


cdef inline void inertial_op(int kind, bint inverse, const Motion* m, const double* x0,
                             const double* x1, const double* x2, double* out) noexcept nogil:
    # One state of one conversion: x0 is r (or omega, or C_b), x1 v, x2 a.
    if kind == 0:
        if inverse:
            inertial2ecef_r_1(m, x0, out)
        else:
            inertial_r_1(m, x0, out)
    elif kind == 1:
        if inverse:
            inertial2ecef_v_1(m, x0, x1, out)
        else:
            inertial_v_1(m, x0, x1, out)
    elif kind == 2:
        if inverse:
            inertial2ecef_a_1(m, x0, x1, x2, out)
        else:
            inertial_a_1(m, x0, x1, x2, out)
    elif kind == 3:
        if inverse:
            inertial2ecef_rate_1(m, x0, out)
        else:
            inertial_rate_1(m, x0, out)
    else:
        if inverse:
            inertial2ecef_attitude_1(m, x0, out)
        else:
            inertial_attitude_1(m, x0, out)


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


# --- gravity (issue 19): batch loops over _gravity.pxd --------------------------------------
# The one gravity model (Somigliana with its height and north terms, Groves eqs 2.134, 2.139,
# 2.140), each constant of the ellipsoid given as a double as the loops above take R0 and e2.

from ._gravity cimport Gravity, gravity_ecef_1, gravity_model_1, gravity_ned_1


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
# --- end of gravity -------------------------------------------------------------------------


# --- one message ----------------------------------------------------------------------------
# Layout of the flat buffers the node's boundary fills (conversions.py) and reads back.
cdef enum:
    # The Odometry kept for the Imu: r, v_eb^e, their covariances and cross-covariance
    # (ECEF axes, 3x3 each, zero where not provided), lat, lon, h.
    F_R = 0
    F_V = 3
    F_R_COV = 6
    F_V_COV = 15
    F_RV_COV = 24
    F_GEO = 33
    F_SIZE = 36
    # Flags of a fix (which parts it holds) and of an Imu (which fields are provided,
    # i.e. their covariance is not marked -1, and whether it is ECEF-framed).
    F_HAS_R_COV = 1
    F_HAS_V_COV = 2
    F_HAS_GEO = 4
    I_HAS_Q = 1
    I_HAS_W = 2
    I_HAS_A = 4
    I_ECEF = 8
    # Outputs, as bits of a mask, in the order of the output rows.
    B_ECI = 1
    B_NED = 2
    B_ENU = 4
    # Why a message is dropped.
    C_OK = 0
    C_NON_FINITE = 1
    C_BAD_QUATERNION = 2
    C_DEGENERATE_CENTRE = 3
    C_DEGENERATE_POLE = 4
    C_NON_FINITE_RESULT = 5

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


ctypedef struct ConfigC:
    bint child, local, gcrs
    int outputs
    double tolerance, omega, R0, e2, lat0, lon0, h0
    double origin[3]
    double c_e_n0[9]
    double t_e_n0[36]
    double t_enu[36]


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


cdef int odometry_1(const ConfigC* cfg, const double* inp, bint has_pose, bint has_twist,
                    const Motion* m, double* out, double* fix, int* fix_flags,
                    double* detail) noexcept nogil:
    cdef double q[4]
    cdef double c_b_e[9]
    cdef double v_e[3]
    cdef double w_e[3]
    cdef double lat = 0.0, lon = 0.0, h = 0.0
    cdef double c_b_out[9]
    cdef double c_e_out[9]
    cdef double omega[9]
    cdef double t6[36]
    cdef double jac[36]
    cdef double acc36[36]
    cdef double tmp36[36]
    cdef double a9[9]
    cdef double b9[9]
    cdef double u[3]
    cdef double c_e_n[9]
    cdef double c_b_n[9]
    cdef double k9[9]
    cdef double kc9[9]
    cdef double d9[9]
    cdef double x3[3]
    cdef double w_en[3]
    cdef double w_nb[3]
    cdef double* row
    cdef double* ned
    cdef int i
    cdef bint child = cfg.child

    if not finite_all(inp, O_SIZE):
        return C_NON_FINITE
    copy(inp + O_Q, q, 4)
    detail[0] = normalize_1(q)
    if not detail[0] <= cfg.tolerance:
        return C_BAD_QUATERNION
    quat2dcm_1(q, c_b_e)
    if child:
        mat3_vec(c_b_e, inp + O_V, v_e)
        mat3_vec(c_b_e, inp + O_W, w_e)
    else:
        copy(inp + O_V, v_e, 3)
        copy(inp + O_W, w_e, 3)
    if cfg.local:
        if not ecef2geodetic_1(inp, cfg.R0, cfg.e2, 2, &lat, &lon, &h):
            return C_DEGENERATE_CENTRE
        if fabs(lat) >= M_PI / 2:
            return C_DEGENERATE_POLE

    if cfg.outputs & B_ECI:
        row = out
        copy(inp, row, O_SIZE)
        inertial_r_1(m, inp, row + O_R)
        inertial_attitude_1(m, c_b_e, c_b_out)
        dcm2quat_1(c_b_out, row + O_Q)
        inertial_v_1(m, inp, v_e, row + O_V)
        inertial_rate_1(m, w_e, row + O_W)
        if child:
            # Back into the body axes: C_i^b v_ib^i, C_i^b omega_ib^i.
            copy(row + O_V, u, 3)
            mat3t_vec(c_b_out, u, row + O_V)
            copy(row + O_W, u, 3)
            mat3t_vec(c_b_out, u, row + O_W)
            mat3t_mul(c_b_out, m.c, c_e_out)
        else:
            copy(m.c, c_e_out, 9)
        block_diag(m.c, m.c, t6)
        if has_pose:
            congruence(t6, inp + O_POSE, 6, 6, tmp36, row + O_POSE)
        if has_twist:
            if child:
                # The child-axes twist is v_eb^b + C_e^b (omega_ie x r): the identity in
                # the twist's own errors.
                eye3(a9)
                block_diag(a9, a9, jac)
            else:
                copy(t6, jac, 36)
            congruence(jac, inp + O_TWIST, 6, 6, tmp36, row + O_TWIST)
            if has_pose:
                # How pose errors enter the inertial twist: the position through
                # C_e^out [omega_ie x] r (C_i^e C_e^i' = [omega_ie x]), and in child axes,
                # where C_e^out = C_e^b, an attitude error psi about ECEF axes as
                # C_e^b [u x] psi for each ECEF-resolved term u.
                mat3t_mul(m.c, m.c_dot, omega)
                for i in range(36):
                    jac[i] = 0.0
                mat3_mul(c_e_out, omega, a9)
                set_block(jac, 0, 0, a9)
                if child:
                    mat3_vec(omega, inp, u)
                    skew3(u, b9)
                    mat3_mul(c_e_out, b9, a9)
                    set_block(jac, 0, 3, a9)
                    skew3(m.w, b9)
                    mat3_mul(c_e_out, b9, a9)
                    set_block(jac, 3, 3, a9)
                congruence(jac, inp + O_POSE, 6, 6, tmp36, acc36)
                for i in range(36):
                    row[O_TWIST + i] = row[O_TWIST + i] + acc36[i]

    if cfg.outputs & (B_NED | B_ENU):
        ned = out + O_SIZE
        copy(inp, ned, O_SIZE)
        if cfg.local:
            ned_dcm_1(lat, lon, c_e_n)
        else:
            copy(cfg.c_e_n0, c_e_n, 9)
        # The position is the displacement from the origin in the origin's axes.
        sub3(inp, cfg.origin, u)
        mat3_vec(cfg.c_e_n0, u, ned + O_R)
        mat3_mul(c_e_n, c_b_e, c_b_n)
        dcm2quat_1(c_b_n, ned + O_Q)
        if cfg.local:
            local_level_turn_1(c_e_n, lat, h, cfg.R0, cfg.e2, k9, kc9)
        if has_pose:
            if cfg.local:
                # The attitude is relative to the axes at the body, which a position error
                # turns by K C_e^n dr: psi^n = C_e^n psi^e - K C_e^n dr^e.
                block_diag(cfg.c_e_n0, c_e_n, t6)
                for i in range(9):
                    a9[i] = -kc9[i]
                set_block(t6, 3, 0, a9)
                congruence(t6, inp + O_POSE, 6, 6, tmp36, ned + O_POSE)
            else:
                congruence(cfg.t_e_n0, inp + O_POSE, 6, 6, tmp36, ned + O_POSE)
        # Eqs 2.152 / 2.153: child-axes twists need no turn in a frame fixed to the Earth.
        if child:
            eye3(a9)
            block_diag(a9, a9, jac)
        else:
            block_diag(c_e_n, c_e_n, jac)
            mat3_vec(c_e_n, v_e, ned + O_V)
            mat3_vec(c_e_n, w_e, ned + O_W)
        if cfg.local:
            # omega_nb^n = C_e^n omega_eb^e - omega_en^n, the transport rate of eq. 5.44
            # linear in v_eb^n: its Jacobian K enters the angular rate's covariance as
            # -C_n^out K C_in^n against the velocity.
            mat3_vec(c_e_n, v_e, u)
            transport_rate_1(u, lat, h, cfg.R0, cfg.e2, w_en)
            ned_rate_1(c_e_n, w_e, w_en, w_nb)
            if child:
                mat3t_vec(c_b_n, w_nb, ned + O_W)
                mat3_mul(k9, c_b_n, a9)
                mat3t_mul(c_b_n, a9, b9)
            else:
                copy(w_nb, ned + O_W, 3)
                mat3_mul(k9, c_e_n, b9)
            for i in range(9):
                b9[i] = -b9[i]
            set_block(jac, 3, 0, b9)
        if has_twist:
            congruence(jac, inp + O_TWIST, 6, 6, tmp36, ned + O_TWIST)
            if cfg.local and has_pose:
                # The pose's errors reach the local-level twist through the axes (turned by
                # K C_e^n dr) and the transport rate's dependence on L, h and, in child
                # axes, on v_eb^n = C_b^n v^b (eqs 2.152, 2.153, 5.44).
                for i in range(36):
                    jac[i] = 0.0
                if child:
                    # omega_nb^b = omega_eb^b - C_n^b omega_en^n: with psi_n = C_e^n psi^e
                    # - K C_e^n dr and A = [omega_en x] - K [v^n x], d omega = -C_n^b (A psi_n
                    # + D C_e^n dr).
                    local_rate_turn_1(k9, w_en, u, a9)
                    mat3_mul(a9, c_e_n, b9)
                    mat3t_mul(c_b_n, b9, d9)
                    for i in range(9):
                        d9[i] = -d9[i]
                    set_block(jac, 3, 3, d9)             # d omega / d psi
                    mat3_mul(a9, kc9, b9)                # A K C_e^n
                    transport_rate_dr_1(u, lat, h, cfg.R0, cfg.e2, d9)
                    mat3_mul(d9, c_e_n, a9)              # D C_e^n
                    for i in range(9):
                        b9[i] = b9[i] - a9[i]
                    mat3t_mul(c_b_n, b9, d9)
                    set_block(jac, 3, 0, d9)             # d omega / d r
                else:
                    skew3(u, a9)                         # v^n = C_e^n v^e turns with the axes
                    mat3_mul(a9, kc9, b9)
                    set_block(jac, 0, 0, b9)
                    mat3_vec(c_e_n, w_e, x3)             # C_e^n omega_eb^e
                    local_rate_dr_1(k9, kc9, c_e_n, x3, u, lat, h, cfg.R0, cfg.e2, b9)
                    set_block(jac, 3, 0, b9)
                congruence(jac, inp + O_POSE, 6, 6, tmp36, acc36)
                for i in range(36):
                    ned[O_TWIST + i] = ned[O_TWIST + i] + acc36[i]

        if cfg.outputs & B_ENU:
            row = out + 2 * O_SIZE
            copy(ned, row, O_SIZE)
            mat3_vec(C_NED_ENU_, ned + O_R, row + O_R)
            mat3_mul(C_NED_ENU_, c_b_n, c_b_out)
            dcm2quat_1(c_b_out, row + O_Q)
            if not child:
                mat3_vec(C_NED_ENU_, ned + O_V, row + O_V)
                mat3_vec(C_NED_ENU_, ned + O_W, row + O_W)
                if has_twist:
                    congruence(cfg.t_enu, ned + O_TWIST, 6, 6, tmp36,
                               row + O_TWIST)
            if has_pose:
                congruence(cfg.t_enu, ned + O_POSE, 6, 6, tmp36, row + O_POSE)

    for i in range(3):
        if cfg.outputs & (1 << i) and not finite_all(out + i * O_SIZE, O_SIZE):
            return C_NON_FINITE_RESULT

    # The fix the Imu conversion borrows: r, v_eb^e and their covariances in ECEF axes.
    copy(inp, fix + F_R, 3)
    copy(v_e, fix + F_V, 3)
    fix_flags[0] = 0
    for i in range(F_R_COV, F_GEO):
        fix[i] = 0.0
    if has_pose:
        get_block(inp + O_POSE, 0, 0, fix + F_R_COV)
        fix_flags[0] |= F_HAS_R_COV
    if has_twist:
        get_block(inp + O_TWIST, 0, 0, a9)
        if child:
            congruence(c_b_e, a9, 3, 3, tmp36, fix + F_V_COV)
            if has_pose:
                # v_eb^e = C_b^e v^b carries the attitude error: dv = -[v_eb^e x] psi, which
                # adds to the velocity's covariance and correlates it with the position.
                skew3(v_e, b9)
                for i in range(9):
                    b9[i] = -b9[i]
                get_block(inp + O_POSE, 3, 3, a9)
                congruence(b9, a9, 3, 3, tmp36, d9)
                for i in range(9):
                    fix[F_V_COV + i] = fix[F_V_COV + i] + d9[i]
                get_block(inp + O_POSE, 0, 3, a9)        # Sigma_r,psi
                mat3_mult(a9, b9, fix + F_RV_COV)        # Sigma_r,psi (-[v x])^T
        else:
            copy(a9, fix + F_V_COV, 9)
        fix_flags[0] |= F_HAS_V_COV
    if cfg.local:
        fix[F_GEO] = lat
        fix[F_GEO + 1] = lon
        fix[F_GEO + 2] = h
        fix_flags[0] |= F_HAS_GEO
    return C_OK


cdef inline void set_cols(double* j18, int col, const double* b) noexcept nogil:
    # The 3x3 block of a 3x6 matrix at column `col`.
    cdef int i, k
    for i in range(3):
        for k in range(3):
            j18[6 * i + col + k] = b[3 * i + k]


cdef inline void add_congruence(const double* j18, const double* s6, double* tmp,
                                double* cov) noexcept nogil:
    # cov += sym(J Sigma J^T) for a 3x6 J and a 6x6 Sigma.
    cdef double add[9]
    cdef int i
    congruence(j18, s6, 3, 6, tmp, add)
    for i in range(9):
        cov[i] = cov[i] + add[i]


cdef int imu_1(const ConfigC* cfg, const double* inp, int flags, const Motion* m,
               const double* fix, int fix_flags, bint has_fix, double* out,
               int* missing, double* detail) noexcept nogil:
    cdef double q[4]
    cdef double c_b_e[9]
    cdef double c_b_n[9]
    cdef double c_att[9]
    cdef double c_e_n[9]
    cdef double a9[9]
    cdef double b9[9]
    cdef double tmp[36]
    cdef double u[3]
    cdef double w_en[3]
    cdef double k9[9]
    cdef double kc9[9]
    cdef double zero9[9]
    cdef double x3[3]
    cdef double j18[18]
    cdef double s6[36]
    cdef double lat, lon, h
    cdef double* row
    cdef double* ned
    cdef int i
    cdef bint has_q = flags & I_HAS_Q
    cdef bint ecef = flags & I_ECEF
    cdef bint w_e = ecef and (flags & I_HAS_W)
    cdef bint a_e = ecef and (flags & I_HAS_A)
    cdef bint local = cfg.local
    cdef bint geo = has_fix and (fix_flags & F_HAS_GEO)

    missing[0] = 0
    if not finite_all(inp, I_SIZE):
        return C_NON_FINITE
    # The fix's joint (r, v_eb^e) covariance, 6x6, zero where not provided.
    for i in range(36):
        s6[i] = 0.0
    if has_fix:
        set_block(s6, 0, 0, fix + F_R_COV)
        set_block(s6, 3, 3, fix + F_V_COV)
        set_block(s6, 0, 3, fix + F_RV_COV)
        transpose3(fix + F_RV_COV, a9)
        set_block(s6, 3, 0, a9)
    if has_q:
        copy(inp + I_Q, q, 4)
        detail[0] = normalize_1(q)
        if not detail[0] <= cfg.tolerance:
            return C_BAD_QUATERNION
        quat2dcm_1(q, c_b_e)

    if cfg.outputs & B_ECI:
        if a_e and not has_fix:
            missing[0] |= B_ECI
        else:
            row = out
            copy(inp, row, I_SIZE)
            if has_q:
                inertial_attitude_1(m, c_b_e, c_att)
                dcm2quat_1(c_att, row + I_Q)
                congruence(m.c, inp + I_Q_COV, 3, 3, tmp, row + I_Q_COV)
            if w_e:
                inertial_rate_1(m, inp + I_W, row + I_W)
                congruence(m.c, inp + I_W_COV, 3, 3, tmp, row + I_W_COV)
            if a_e:
                # a_ib^i = C a + 2 C' v + C'' r (eq. 2.148): the Odometry's r and v
                # errors enter the covariance too.
                inertial_a_1(m, fix + F_R, fix + F_V, inp + I_A, row + I_A)
                congruence(m.c, inp + I_A_COV, 3, 3, tmp, row + I_A_COV)
                # The fix's (r, v) covariance through [C'' 2 C'].
                for i in range(9):
                    b9[i] = 2.0 * m.c_dot[i]
                set_cols(j18, 0, m.c_ddot)
                set_cols(j18, 3, b9)
                add_congruence(j18, s6, tmp, row + I_A_COV)

    if cfg.outputs & (B_NED | B_ENU):
        if local and (has_q or w_e or a_e) and not geo:
            missing[0] |= cfg.outputs & (B_NED | B_ENU)
        else:
            if local and geo:
                lat = fix[F_GEO]
                lon = fix[F_GEO + 1]
                h = fix[F_GEO + 2]
                ned_dcm_1(lat, lon, c_e_n)
            else:
                lat, lon, h = cfg.lat0, cfg.lon0, cfg.h0
                copy(cfg.c_e_n0, c_e_n, 9)
            ned = out + I_SIZE
            copy(inp, ned, I_SIZE)
            if local:
                # The axes at the fix turn with its position error by K C_e^n dr (eq. 5.44).
                local_level_turn_1(c_e_n, lat, h, cfg.R0, cfg.e2, k9, kc9)
                for i in range(9):
                    zero9[i] = 0.0
                    a9[i] = -kc9[i]
                set_cols(j18, 3, zero9)
            if has_q:
                mat3_mul(c_e_n, c_b_e, c_b_n)
                dcm2quat_1(c_b_n, ned + I_Q)
                congruence(c_e_n, inp + I_Q_COV, 3, 3, tmp, ned + I_Q_COV)
                if local:
                    set_cols(j18, 0, a9)
                    add_congruence(j18, s6, tmp, ned + I_Q_COV)
            if w_e:
                # omega_nb^n = C_e^n omega_eb^e - omega_en^n, the transport rate from the
                # fix's velocity when local-level.
                w_en[0] = 0.0
                w_en[1] = 0.0
                w_en[2] = 0.0
                if local:
                    mat3_vec(c_e_n, fix + F_V, u)
                    transport_rate_1(u, lat, h, cfg.R0, cfg.e2, w_en)
                ned_rate_1(c_e_n, inp + I_W, w_en, ned + I_W)
                congruence(c_e_n, inp + I_W_COV, 3, 3, tmp, ned + I_W_COV)
                if local:
                    # The fix's errors through the axes and the transport rate:
                    # d omega / d r from local_rate_dr_1, d omega / d v = -K C_e^n.
                    mat3_vec(c_e_n, inp + I_W, x3)
                    local_rate_dr_1(k9, kc9, c_e_n, x3, u, lat, h, cfg.R0, cfg.e2, b9)
                    set_cols(j18, 0, b9)
                    for i in range(9):
                        b9[i] = -kc9[i]
                    set_cols(j18, 3, b9)
                    add_congruence(j18, s6, tmp, ned + I_W_COV)
            if a_e:
                mat3_vec(c_e_n, inp + I_A, ned + I_A)
                congruence(c_e_n, inp + I_A_COV, 3, 3, tmp, ned + I_A_COV)
                if local:
                    skew3(ned + I_A, b9)            # a^n turns with the axes
                    mat3_mul(b9, kc9, a9)
                    set_cols(j18, 0, a9)
                    set_cols(j18, 3, zero9)
                    add_congruence(j18, s6, tmp, ned + I_A_COV)
            if cfg.outputs & B_ENU:
                row = out + 2 * I_SIZE
                copy(ned, row, I_SIZE)
                if has_q:
                    mat3_mul(C_NED_ENU_, c_b_n, c_att)
                    dcm2quat_1(c_att, row + I_Q)
                    congruence(C_NED_ENU_, ned + I_Q_COV, 3, 3, tmp, row + I_Q_COV)
                if w_e:
                    mat3_vec(C_NED_ENU_, ned + I_W, row + I_W)
                    congruence(C_NED_ENU_, ned + I_W_COV, 3, 3, tmp, row + I_W_COV)
                if a_e:
                    mat3_vec(C_NED_ENU_, ned + I_A, row + I_A)
                    congruence(C_NED_ENU_, ned + I_A_COV, 3, 3, tmp, row + I_A_COV)

    for i in range(3):
        if cfg.outputs & (1 << i) and not (missing[0] & (1 << i)) \
                and not finite_all(out + i * I_SIZE, I_SIZE):
            return C_NON_FINITE_RESULT
    return C_OK


# --- the decision per message ---------------------------------------------------------------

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
