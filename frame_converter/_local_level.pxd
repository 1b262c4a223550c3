# cython: language_level=3, cdivision=True
"""ECEF <-> local-level (NED) kernels, per state: the frame's axes (Groves eq. 2.150), its
angular rate (eq. 2.153), the transport rate (eq. 5.44) and their Jacobians, for the
covariances of a local-level frame at the body; and the turn from NED to ENU axes.

Matrices are row-major 3x3; latitude and longitude in radians, height in metres, velocities
in m/s, rates in rad/s.
"""

from libc.math cimport cos, sin, sqrt, tan

from ._ellipsoid cimport radii_1
from ._linalg cimport add3, mat3_mul, mat3_vec, mat3t_vec, skew3, sub3


cdef inline void ned_enu_dcm(double* out) noexcept nogil:
    # C_ned^enu: (E, N, U) = (N_2, N_1, -N_3), ENU (REP 103) as a turn of NED axes, its
    # own inverse.
    cdef int i
    for i in range(9):
        out[i] = 0.0
    out[1] = 1.0
    out[3] = 1.0
    out[8] = -1.0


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
    cdef double r_n, r_e
    cdef double s = sin(lat), c = cos(lat)
    cdef double den = 1.0 - e2 * s * s
    radii_1(lat, R0, e2, &r_n, &r_e)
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


cdef inline void local_rate_dr_1(const double* k, const double* kc, const double* c_e_n,
                                 const double* w_n, const double* v_n, double lat, double h,
                                 double R0, double e2, double* out) noexcept nogil:
    # d omega_nb^n / d r^e of omega_nb^n = C_e^n omega_eb^e - omega_en^n(C_e^n v_eb^e, L, h)
    # with omega_eb^e and v_eb^e in ECEF axes held: ([w x] - K [v x]) K C_e^n - D C_e^n,
    # w = C_e^n omega_eb^e and v = C_e^n v_eb^e (eq. 2.153 with eq. 5.44).
    cdef double turn[9]
    cdef double rate_dr[9]
    cdef double rate_dr_e[9]
    cdef int i
    local_rate_turn_1(k, w_n, v_n, turn)
    mat3_mul(turn, kc, out)
    transport_rate_dr_1(v_n, lat, h, R0, e2, rate_dr)
    mat3_mul(rate_dr, c_e_n, rate_dr_e)
    for i in range(9):
        out[i] = out[i] - rate_dr_e[i]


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
