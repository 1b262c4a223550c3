# cython: language_level=3, cdivision=True
"""ECEF <-> inertial kernels, per state (Groves eqs 2.145-2.149), for any model of the
inertial frame through its motion: C_e^i, its first two time derivatives and omega_ie^e.

Two models build a Motion: Groves' ECI, a turn about the z axis at the Earth rate
(groves_motion_1), and the GCRS of the IERS Conventions 2010 (gcrs_motion_1, clock_motion_1
from gcrs.GcrsClock's minute node). Vectors are 3-vectors, matrices row-major 3x3; SI units.
"""

from ._linalg cimport add3, copy, mat3_mul, mat3_vec, mat3t_mul, mat3t_vec, skew3, sub3, \
    transpose3
from ._rotation cimport elementary_1, elementary_cs
from ._trig cimport sincos_1


ctypedef struct Motion:
    # C_e^i, its first and second time derivatives (1/s, 1/s^2) and omega_ie^e (rad/s).
    double c[9]
    double c_dot[9]
    double c_ddot[9]
    double w[3]


cdef inline void groves_motion_1(double dt, double omega, Motion* m) noexcept nogil:
    # Groves' ECI dt seconds after the frames coincided: groves_motion_cs of the cosine and
    # sine of -omega_ie dt (_trig's, which a batch loop computes for a block at a time).
    cdef double s, c
    sincos_1(-omega * dt, &s, &c)
    groves_motion_cs(c, s, omega, m)


cdef inline void groves_motion_cs(double c, double s, double omega, Motion* m) noexcept nogil:
    # Groves' ECI: C_e^i = R3(-omega_ie dt) (eq. 2.145), C' = C Omega_ie, C'' = C Omega_ie^2,
    # omega_ie^e = (0, 0, omega_ie); with C = [[c, s, 0], [-s, c, 0], [0, 0, 1]] (c, s of
    # -omega_ie dt) the products are written out: every element is +-omega^k c or s.
    cdef int i
    cdef double w2 = omega * omega
    elementary_cs(c, s, 3, m.c)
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


cdef inline void inertial_op(int kind, bint inverse, const Motion* m, const double* x0,
                             const double* x1, const double* x2, double* out) noexcept nogil:
    # One state of one conversion, of the kind _core.R, V, A, RATE or ATTITUDE (0-4):
    # x0 is r (or omega, or C_b), x1 v, x2 a.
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
