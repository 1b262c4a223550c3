# cython: language_level=3, cdivision=True
"""One Imu's conversion on its flat buffers (_layout.pxd) into the rows ECI, NED and ENU.

ECEF-framed (q_b^e, omega_eb^e, a_eb^e, or the specific force f_ib^e) or sensor-framed as
REP 145 drivers publish it (the orientation relative to the local ENU or NED axes at the
body, omega_ib^b, f_ib^b), raw or kinematic, covariances included, in one call per message,
with no allocation and no Python. A reason of _layout.pxd (C_*) says whether the outputs
hold a conversion or why not.
"""

from libc.math cimport fabs, M_PI

from ._ellipsoid cimport ecef2geodetic_1
from ._gravity cimport gravity_ecef_1
from ._inertial cimport Motion, inertial_a_1, inertial_attitude_1, inertial_rate_1
from ._layout cimport A_SPECIFIC_FORCE, B_ECI, B_ENU, B_NED, C_BAD_QUATERNION, \
    C_DEGENERATE_CENTRE, C_DEGENERATE_POLE, C_NON_FINITE, C_NON_FINITE_RESULT, \
    C_NO_ORIENTATION, C_OK, F_GEO, F_HAS_GEO, F_NO_V, F_R, F_RV_COV, F_R_COV, F_V, F_V_COV, \
    I_A, I_A_COV, I_ECEF, I_HAS_A, I_HAS_Q, I_HAS_W, I_Q, I_Q_COV, I_SIZE, I_W, I_W_COV, \
    R_ECEF, R_ENU, V_ORIGIN_VERTICAL, X_KINEMATIC
from ._linalg cimport congruence, copy, eye3, finite_all, mat3_mul, mat3_vec, mat3t_mul, \
    mat3t_vec, mul_3xn, set_block, skew3, transpose3
from ._local_level cimport local_level_turn_1, local_rate_dr_1, ned_dcm_1, ned_enu_dcm, \
    ned_rate_1, transport_rate_1
from ._rotation cimport dcm2quat_1, normalize_1, quat2dcm_1


from ._message cimport ConfigC


cdef inline void set_cols(double* j_3x6, int col, const double* b) noexcept nogil:
    # The 3x3 block of a 3x6 matrix at column `col`.
    cdef int i, k
    for i in range(3):
        for k in range(3):
            j_3x6[6 * i + col + k] = b[3 * i + k]


cdef inline void add_congruence(const double* j_3x6, const double* s6, double* tmp,
                                double* cov) noexcept nogil:
    # cov += sym(J Sigma J^T) for a 3x6 J and a 6x6 Sigma.
    cdef double add[9]
    cdef int i
    congruence(j_3x6, s6, 3, 6, tmp, add)
    for i in range(9):
        cov[i] = cov[i] + add[i]


cdef inline int imu_reference_1(const ConfigC* cfg, const double* fix, int fix_flags,
                                bint has_fix, double* c_b_e, const double* q_cov,
                                double* q_cov_e, double* j_q_e, int* notes) noexcept nogil:
    # A sensor-framed Imu's C_b^ref, relative to the local-level NED or ENU axes at the
    # body (REP 145), into C_b^e = C_n^e C_ref^n C_b^ref in place, C_e^n of eq. 2.150 at the
    # fix's geodetic position; its covariance q_cov (about the reference axes) into
    # q_cov_e, about ECEF axes; j_q_e (3x6) the ECEF attitude error's Jacobian in the fix's
    # (r, v) errors: the axes at the fix turn by K C_e^n dr (eq. 5.44, local_level_turn_1),
    # so psi^e = C_ref^e psi^ref + C_n^e K C_e^n dr^e. Without a fix the origin's axes,
    # noted in `notes` (the error is the angle between the two verticals).
    cdef double lat, lon, h
    cdef double c_e_n[9]
    cdef double c_ref_n[9]           # C_ref^n: the identity, or C_enu^n = C_ned^enu
    cdef double c_ref_e[9]
    cdef double c_b_ref[9]
    cdef double k_rate[9]
    cdef double k_c_e_n[9]
    cdef double j_r[9]               # C_n^e K C_e^n
    cdef double tmp[9]
    cdef int i
    for i in range(18):
        j_q_e[i] = 0.0
    if has_fix:
        if fix_flags & F_HAS_GEO:
            lat, lon, h = fix[F_GEO], fix[F_GEO + 1], fix[F_GEO + 2]
        elif not ecef2geodetic_1(fix + F_R, cfg.R0, cfg.e2, 2, &lat, &lon, &h):
            return C_DEGENERATE_CENTRE
        if fabs(lat) >= M_PI / 2:
            return C_DEGENERATE_POLE
        ned_dcm_1(lat, lon, c_e_n)
        local_level_turn_1(c_e_n, lat, h, cfg.R0, cfg.e2, k_rate, k_c_e_n)
        mat3t_mul(c_e_n, k_c_e_n, j_r)
        set_cols(j_q_e, 0, j_r)
    else:
        copy(cfg.c_e_n0, c_e_n, 9)
        notes[0] |= V_ORIGIN_VERTICAL
    if cfg.imu_ref == R_ENU:
        ned_enu_dcm(c_ref_n)             # its own inverse
    else:
        eye3(c_ref_n)
    mat3t_mul(c_e_n, c_ref_n, c_ref_e)
    copy(c_b_e, c_b_ref, 9)
    mat3_mul(c_ref_e, c_b_ref, c_b_e)
    congruence(c_ref_e, q_cov, 3, 3, tmp, q_cov_e)
    return C_OK


cdef inline int earth_terms_1(const ConfigC* cfg, const Motion* m, const double* r,
                              const double* v, double* out) noexcept nogil:
    # The terms that gravity and the Earth's rotation add at r_eb^e (m), v_eb^e (m/s), in
    # ECEF axes, out (9): [0:3] the gravitation gamma_ib^e = g_b^e + Omega_ie Omega_ie r
    # (eq. 2.133), a_ib = f_ib + gamma_ib; [3:6] g_b^e - 2 Omega_ie v_eb^e, a_eb^e = f_ib^e
    # + that (eq. 5.36); [6:9] -omega_ie^e - C_n^e omega_en^n (local-level, eq. 5.44) or
    # -omega_ie^e, omega_nb = omega_ib - that's negative (eq. 5.38). g_b^e from the model of
    # _gravity.pxd at the geodetic position, omega_ie^e the motion's.
    cdef double lat, lon, h
    cdef double c_e_n[9]
    cdef double w_skew[9]
    cdef double g[3]
    cdef double wr[3]
    cdef double wwr[3]
    cdef double wv[3]
    cdef double v_n[3]
    cdef double w_en[3]
    cdef double w_en_e[3]
    cdef int k
    if not ecef2geodetic_1(r, cfg.R0, cfg.e2, 2, &lat, &lon, &h):
        return C_DEGENERATE_CENTRE
    if cfg.local and fabs(lat) >= M_PI / 2:
        return C_DEGENERATE_POLE
    ned_dcm_1(lat, lon, c_e_n)
    gravity_ecef_1(&cfg.grav, c_e_n, lat, h, g)
    skew3(m.w, w_skew)
    mat3_vec(w_skew, r, wr)
    mat3_vec(w_skew, wr, wwr)
    mat3_vec(w_skew, v, wv)
    for k in range(3):
        out[k] = g[k] + wwr[k]
        out[3 + k] = g[k] - 2.0 * wv[k]
        out[6 + k] = -m.w[k]
    if cfg.local:
        mat3_vec(c_e_n, v, v_n)
        transport_rate_1(v_n, lat, h, cfg.R0, cfg.e2, w_en)
        mat3t_vec(c_e_n, w_en, w_en_e)
        for k in range(3):
            out[6 + k] = out[6 + k] - w_en_e[k]
    return C_OK


cdef inline int earth_terms_jacobian_1(const ConfigC* cfg, const Motion* m, const double* r,
                                       const double* v, double* out,
                                       double* jac) noexcept nogil:
    # earth_terms_1 and its 9x6 Jacobian in (r, v) (row-major), by central differences of
    # 10 m and 10 m/s: the terms vary with r on the Earth's scale R (truncation (10 / R)^2
    # / 6 = 4e-13 of the gravity gradient) and are linear in v (no truncation); rounding,
    # eps 9.8 / 20 m against the gradient's 3e-6 s^-2, is 4e-11 of it.
    cdef double x[6]
    cdef double plus[9]
    cdef double minus[9]
    cdef double step
    cdef int code, i, k
    code = earth_terms_1(cfg, m, r, v, out)
    if code:
        return code
    for k in range(6):
        step = 10.0
        for i in range(3):
            x[i] = r[i]
            x[3 + i] = v[i]
        x[k] = x[k] + step
        code = earth_terms_1(cfg, m, x, x + 3, plus)
        if code:
            return code
        x[k] = x[k] - 2.0 * step
        code = earth_terms_1(cfg, m, x, x + 3, minus)
        if code:
            return code
        for i in range(9):
            jac[6 * i + k] = (plus[i] - minus[i]) / (2.0 * step)
    return C_OK


cdef inline void kinematic_field_1(const double* c_b_e, const double* d, const double* j_d,
                                   const double* q_cov_e, const double* j_q_e, bint q_fix,
                                   const double* s_fix, const double* inp, const double* cov,
                                   double* out, double* out_cov) noexcept nogil:
    # A sensor-axes field plus an ECEF term d turned into the sensor axes: out = inp
    # + C_e^b d (d of earth_terms_1), with its covariance to first order: the input's,
    # the attitude's through d(C_e^b d) = C_e^b [d x] psi^e (psi^e about ECEF axes, as
    # q_cov_e), and the fix's (r, v) through C_e^b (J_d + [d x] j_q_e) (j_d: d's 3x6
    # Jacobian, j_q_e: the attitude's own dependence on the fix when q_fix).
    cdef double c_e_b_d[3]
    cdef double skew_d[9]
    cdef double j_psi[9]             # C_e^b [d x]
    cdef double j_fix[18]
    cdef double j_turn[18]
    cdef double c_e_b[9]
    cdef double add[9]
    cdef double tmp[36]
    cdef int i
    mat3t_vec(c_b_e, d, c_e_b_d)
    for i in range(3):
        out[i] = inp[i] + c_e_b_d[i]
    skew3(d, skew_d)
    mat3t_mul(c_b_e, skew_d, j_psi)
    transpose3(c_b_e, c_e_b)
    mul_3xn(c_e_b, j_d, 6, j_fix)
    if q_fix:
        mul_3xn(j_psi, j_q_e, 6, j_turn)
        for i in range(18):
            j_fix[i] = j_fix[i] + j_turn[i]
    congruence(j_psi, q_cov_e, 3, 3, tmp, add)
    for i in range(9):
        out_cov[i] = cov[i] + add[i]
    add_congruence(j_fix, s_fix, tmp, out_cov)


cdef inline int imu_1(const ConfigC* cfg, const double* inp, int flags, const Motion* m,
                      const double* fix, int fix_flags, bint has_fix, double* out,
                      int* missing, double* detail, int* notes) noexcept nogil:
    # inp (I_* layout) into the rows of out (3 x I_SIZE) that cfg.outputs asks for, with
    # the fix (F_* layout) when has_fix; `missing` gets the outputs that need one and lack
    # it, `notes` the V_* of the conversion. A sensor-framed orientation is relative to
    # cfg.imu_ref (imu_reference_1). See _core.imu.
    cdef double q[4]
    cdef double c_b_e[9]
    cdef double c_b_i[9]
    cdef double c_e_n[9]
    cdef double c_b_n[9]
    cdef double c_ned_enu[9]
    cdef double c_b_enu[9]
    cdef double s_fix[36]            # the fix's joint (r, v_eb^e) covariance
    cdef double s_v_r[9]             # its Sigma_v,r = Sigma_r,v^T
    cdef double j_fix[18]            # a 3x6 Jacobian in the fix's (r, v) errors
    cdef double two_c_dot[9]         # 2 C_e^i'
    cdef double v_n[3]               # the fix's v_eb^n
    cdef double w_n[3]               # C_e^n omega_eb^e
    cdef double w_en[3]              # omega_en^n, eq. 5.44
    cdef double k_rate[9]            # K: omega_en^n = K v_eb^n
    cdef double k_c_e_n[9]           # K C_e^n: the turn of the axes per dr^e
    cdef double minus_k_c_e_n[9]     # d psi^n / d r^e, and d omega / d v
    cdef double j_w_r[9]             # d omega / d r
    cdef double skew_a_n[9]
    cdef double j_a_r[9]             # d a^n / d r
    cdef double zero[9]
    cdef double tmp[36]
    cdef double q_cov_e[9]           # the orientation's covariance about ECEF axes
    cdef double j_q_e[18]            # the ECEF attitude error's Jacobian in the fix's (r, v)
    cdef double j_q_fix[18]
    cdef double lat, lon, h
    cdef int code
    cdef double* row
    cdef double* ned
    cdef int i, k
    cdef bint has_q = flags & I_HAS_Q
    cdef bint ecef = flags & I_ECEF
    cdef bint w_e = ecef and (flags & I_HAS_W)
    cdef bint a_e = ecef and (flags & I_HAS_A)
    cdef bint local = cfg.local
    cdef bint geo = has_fix and (fix_flags & F_HAS_GEO)
    # A NavSatFix's fix has no velocity: nothing that needs one is made up from zero.
    cdef bint has_v = has_fix and not (fix_flags & F_NO_V)
    cdef bint q_fix = False          # the attitude depends on the fix (j_q_e)
    cdef double terms[9]             # earth_terms_1 at the fix
    cdef double j_terms[54]          # their 9x6 Jacobian in the fix's (r, v)
    cdef double a_eb_e[3]            # an ECEF-framed specific force's a_eb^e
    cdef double a_cov_e[9]
    cdef double j_a_fix[18]
    cdef const double* acc = inp + I_A
    cdef const double* acc_cov = inp + I_A_COV
    # An ECEF-framed specific force f_ib^e, made a_eb^e by the model (eq. 5.36).
    cdef bint a_fix = a_e and cfg.imu_accel == A_SPECIFIC_FORCE
    # A sensor-framed Imu's rate and specific force made the body's, relative to each
    # output's frame.
    cdef bint kin = (not ecef) and cfg.imu_out == X_KINEMATIC \
        and (flags & (I_HAS_W | I_HAS_A))

    missing[0] = 0
    notes[0] = 0
    if not finite_all(inp, I_SIZE):
        return C_NON_FINITE
    if kin and not has_q:
        return C_NO_ORIENTATION
    # Both take the fix's velocity (Coriolis): a NavSatFix's fix has none.
    if (a_fix or kin) and not has_v:
        missing[0] = cfg.outputs
        return C_OK
    # The fix's joint (r, v_eb^e) covariance, 6x6, zero where not provided.
    for i in range(36):
        s_fix[i] = 0.0
    if has_fix:
        set_block(s_fix, 0, 0, fix + F_R_COV)
        set_block(s_fix, 3, 3, fix + F_V_COV)
        set_block(s_fix, 0, 3, fix + F_RV_COV)
        transpose3(fix + F_RV_COV, s_v_r)
        set_block(s_fix, 3, 0, s_v_r)
    if has_q:
        copy(inp + I_Q, q, 4)
        detail[0] = normalize_1(q)
        if not detail[0] <= cfg.tolerance:
            return C_BAD_QUATERNION
        quat2dcm_1(q, c_b_e)
        copy(inp + I_Q_COV, q_cov_e, 9)
        if not ecef and cfg.imu_ref != R_ECEF:
            code = imu_reference_1(cfg, fix, fix_flags, has_fix, c_b_e, inp + I_Q_COV,
                                   q_cov_e, j_q_e, notes)
            if code:
                return code
            q_fix = has_fix
    if a_fix or kin:
        code = earth_terms_jacobian_1(cfg, m, fix + F_R, fix + F_V, terms, j_terms)
        if code:
            return code
    if a_fix:
        for i in range(3):
            a_eb_e[i] = inp[I_A + i] + terms[3 + i]
        for i in range(9):
            a_cov_e[i] = inp[I_A_COV + i]
        acc, acc_cov = a_eb_e, a_cov_e

    if cfg.outputs & B_ECI:
        if a_e and not has_v:
            missing[0] |= B_ECI
        else:
            row = out
            copy(inp, row, I_SIZE)
            if has_q:
                inertial_attitude_1(m, c_b_e, c_b_i)
                dcm2quat_1(c_b_i, row + I_Q)
                congruence(m.c, q_cov_e, 3, 3, tmp, row + I_Q_COV)
                if q_fix:
                    mul_3xn(m.c, j_q_e, 6, j_q_fix)
                    add_congruence(j_q_fix, s_fix, tmp, row + I_Q_COV)
            if w_e:
                inertial_rate_1(m, inp + I_W, row + I_W)
                congruence(m.c, inp + I_W_COV, 3, 3, tmp, row + I_W_COV)
            if a_e:
                # a_ib^i = C a + 2 C' v + C'' r (eq. 2.148): the Odometry's r and v
                # errors enter the covariance too.
                inertial_a_1(m, fix + F_R, fix + F_V, acc, row + I_A)
                congruence(m.c, acc_cov, 3, 3, tmp, row + I_A_COV)
                # The fix's (r, v) covariance through [C'' 2 C'].
                for i in range(9):
                    two_c_dot[i] = 2.0 * m.c_dot[i]
                set_cols(j_fix, 0, m.c_ddot)
                set_cols(j_fix, 3, two_c_dot)
                if a_fix:
                    # and through the model's terms of a_eb^e.
                    mul_3xn(m.c, j_terms + 18, 6, j_a_fix)
                    for i in range(18):
                        j_fix[i] = j_fix[i] + j_a_fix[i]
                add_congruence(j_fix, s_fix, tmp, row + I_A_COV)
            if kin:
                # omega_ib^b as measured; a_ib^b = f_ib^b + C_e^b gamma_ib^e.
                if flags & I_HAS_A:
                    kinematic_field_1(c_b_e, terms, j_terms, q_cov_e, j_q_e, q_fix, s_fix,
                                      inp + I_A, inp + I_A_COV, row + I_A, row + I_A_COV)

    if cfg.outputs & (B_NED | B_ENU):
        if local and ((has_q or w_e or a_e) and not geo or w_e and not has_v):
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
                local_level_turn_1(c_e_n, lat, h, cfg.R0, cfg.e2, k_rate, k_c_e_n)
                for i in range(9):
                    zero[i] = 0.0
                    minus_k_c_e_n[i] = -k_c_e_n[i]
                set_cols(j_fix, 3, zero)
            if has_q:
                mat3_mul(c_e_n, c_b_e, c_b_n)
                dcm2quat_1(c_b_n, ned + I_Q)
                congruence(c_e_n, q_cov_e, 3, 3, tmp, ned + I_Q_COV)
                if q_fix:
                    # The reference's turn with the fix, and with it the output axes'
                    # (which cancel where both are the axes at the fix).
                    mul_3xn(c_e_n, j_q_e, 6, j_q_fix)
                    if local:
                        for i in range(3):
                            for k in range(3):
                                j_q_fix[6 * i + k] = j_q_fix[6 * i + k] \
                                    + minus_k_c_e_n[3 * i + k]
                    add_congruence(j_q_fix, s_fix, tmp, ned + I_Q_COV)
                elif local:
                    set_cols(j_fix, 0, minus_k_c_e_n)
                    add_congruence(j_fix, s_fix, tmp, ned + I_Q_COV)
            if w_e:
                # omega_nb^n = C_e^n omega_eb^e - omega_en^n, the transport rate from the
                # fix's velocity when local-level.
                w_en[0] = 0.0
                w_en[1] = 0.0
                w_en[2] = 0.0
                if local:
                    mat3_vec(c_e_n, fix + F_V, v_n)
                    transport_rate_1(v_n, lat, h, cfg.R0, cfg.e2, w_en)
                ned_rate_1(c_e_n, inp + I_W, w_en, ned + I_W)
                congruence(c_e_n, inp + I_W_COV, 3, 3, tmp, ned + I_W_COV)
                if local:
                    # The fix's errors through the axes and the transport rate:
                    # d omega / d r from local_rate_dr_1, d omega / d v = -K C_e^n.
                    mat3_vec(c_e_n, inp + I_W, w_n)
                    local_rate_dr_1(k_rate, k_c_e_n, c_e_n, w_n, v_n, lat, h, cfg.R0, cfg.e2,
                                    j_w_r)
                    set_cols(j_fix, 0, j_w_r)
                    set_cols(j_fix, 3, minus_k_c_e_n)
                    add_congruence(j_fix, s_fix, tmp, ned + I_W_COV)
            if a_e:
                mat3_vec(c_e_n, acc, ned + I_A)
                congruence(c_e_n, acc_cov, 3, 3, tmp, ned + I_A_COV)
                if local:
                    skew3(ned + I_A, skew_a_n)          # a^n turns with the axes
                    mat3_mul(skew_a_n, k_c_e_n, j_a_r)
                    set_cols(j_fix, 0, j_a_r)
                    set_cols(j_fix, 3, zero)
                    if a_fix:
                        mul_3xn(c_e_n, j_terms + 18, 6, j_a_fix)
                        for i in range(18):
                            j_fix[i] = j_fix[i] + j_a_fix[i]
                    add_congruence(j_fix, s_fix, tmp, ned + I_A_COV)
                elif a_fix:
                    mul_3xn(c_e_n, j_terms + 18, 6, j_a_fix)
                    add_congruence(j_a_fix, s_fix, tmp, ned + I_A_COV)
            if kin:
                # Relative to the Earth (and the local-level axes' turn), in sensor axes, the
                # ENU row's too: omega_nb^b = omega_ib^b - C_e^b (omega_ie^e + omega_en^e),
                # a_eb^b = f_ib^b + C_e^b (g^e - 2 Omega_ie v_eb^e).
                if flags & I_HAS_W:
                    kinematic_field_1(c_b_e, terms + 6, j_terms + 36, q_cov_e, j_q_e, q_fix,
                                      s_fix, inp + I_W, inp + I_W_COV, ned + I_W,
                                      ned + I_W_COV)
                if flags & I_HAS_A:
                    kinematic_field_1(c_b_e, terms + 3, j_terms + 18, q_cov_e, j_q_e, q_fix,
                                      s_fix, inp + I_A, inp + I_A_COV, ned + I_A,
                                      ned + I_A_COV)
            if cfg.outputs & B_ENU:
                row = out + 2 * I_SIZE
                copy(ned, row, I_SIZE)
                ned_enu_dcm(c_ned_enu)
                if has_q:
                    mat3_mul(c_ned_enu, c_b_n, c_b_enu)
                    dcm2quat_1(c_b_enu, row + I_Q)
                    congruence(c_ned_enu, ned + I_Q_COV, 3, 3, tmp, row + I_Q_COV)
                if w_e:
                    mat3_vec(c_ned_enu, ned + I_W, row + I_W)
                    congruence(c_ned_enu, ned + I_W_COV, 3, 3, tmp, row + I_W_COV)
                if a_e:
                    mat3_vec(c_ned_enu, ned + I_A, row + I_A)
                    congruence(c_ned_enu, ned + I_A_COV, 3, 3, tmp, row + I_A_COV)

    for i in range(3):
        if cfg.outputs & (1 << i) and not (missing[0] & (1 << i)) \
                and not finite_all(out + i * I_SIZE, I_SIZE):
            return C_NON_FINITE_RESULT
    return C_OK
