# cython: language_level=3, cdivision=True
"""One ECEF Odometry's conversion on its flat buffers (_layout.pxd) into the rows ECI, NED
and ENU, covariances included, in one call per message; and the per-configuration
constants every message's conversion reads (ConfigC).

The kernels of _ellipsoid, _rotation, _inertial and _local_level composed per message, with
no allocation and no Python; _pipeline's Stream calls them (_imu.pxd the Imu's). A reason
of _layout.pxd (C_*) says whether the outputs hold a conversion or why not.
"""

from libc.math cimport fabs, M_PI

from ._ellipsoid cimport ecef2geodetic_1
from ._gravity cimport Gravity
from ._inertial cimport Motion, inertial_attitude_1, inertial_r_1, inertial_rate_1, \
    inertial_v_1
from ._layout cimport B_ECI, B_ENU, B_NED, C_BAD_QUATERNION, C_DEGENERATE_CENTRE, \
    C_DEGENERATE_POLE, C_NON_FINITE, C_NON_FINITE_RESULT, C_OK, F_GEO, F_HAS_GEO, F_HAS_R_COV, \
    F_HAS_V_COV, F_R, F_RV_COV, F_R_COV, F_V, F_V_COV, O_POSE, O_Q, O_R, O_SIZE, O_TWIST, O_V, \
    O_W, R_ECEF, R_ENU
from ._linalg cimport block_diag, congruence, copy, eye3, finite_all, get_block, mat3_mul, \
    mat3_mult, mat3_vec, mat3t_mul, mat3t_vec, set_block, skew3, sub3
from ._local_level cimport local_level_turn_1, local_rate_dr_1, local_rate_turn_1, ned_dcm_1, \
    ned_enu_dcm, ned_rate_1, transport_rate_1
from ._rotation cimport dcm2quat_1, normalize_1, quat2dcm_1


ctypedef struct ConfigC:
    # _core.Config's constants: see its docstring. origin is r_e0^e (m), c_e_n0 the
    # origin's C_e^n, t_e_n0 diag(C_e^n0, C_e^n0) and t_enu diag(C_ned^enu, C_ned^enu),
    # the turns of a (linear, angular) 6x6 covariance.
    bint child, local, gcrs
    int outputs
    double tolerance, omega, R0, e2, lat0, lon0, h0
    double origin[3]
    double c_e_n0[9]
    double t_e_n0[36]
    double t_enu[36]
    # What a sensor-framed Imu's orientation is relative to: R_ECEF, R_NED or R_ENU.
    int imu_ref
    # What an Imu's acceleration holds (A_*), what a sensor-framed one's outputs carry
    # (X_*), and the gravity model of every output (_gravity.pxd).
    int imu_accel
    int imu_out
    Gravity grav


cdef inline int odometry_1(const ConfigC* cfg, const double* inp, bint has_pose,
                           bint has_twist, const Motion* m, double* out, double* fix,
                           int* fix_flags, double* detail) noexcept nogil:
    # inp (O_* layout) into the rows of out (3 x O_SIZE) that cfg.outputs asks for, and the
    # fix (F_* layout) the Imus borrow; see _core.odometry.
    cdef double q[4]
    cdef double c_b_e[9]
    cdef double v_e[3]               # v_eb^e
    cdef double w_e[3]               # omega_eb^e
    cdef double lat = 0.0, lon = 0.0, h = 0.0
    cdef double c_b_i[9]
    cdef double c_e_out[9]           # C_e^out: C_e^b in child axes, else C_e^i
    cdef double vec_i[3]             # a twist vector in inertial axes, before C_i^b
    cdef double w_ie_skew[9]         # [omega_ie^e x] = C_i^e C_e^i'
    cdef double w_ie_r[3]            # omega_ie^e x r_eb^e
    cdef double skew_w_ie_r[9]
    cdef double skew_w_ie[9]
    cdef double i3[9]
    cdef double c_e_n[9]
    cdef double c_b_n[9]
    cdef double c_ned_enu[9]
    cdef double c_b_enu[9]
    cdef double r_rel[3]             # r_eb^e - r_e0^e
    cdef double v_n[3]               # v_eb^n = C_e^n v_eb^e
    cdef double w_n[3]               # C_e^n omega_eb^e
    cdef double w_en[3]              # omega_en^n, eq. 5.44
    cdef double w_nb[3]              # omega_nb^n, eq. 2.153
    cdef double k_rate[9]            # K: omega_en^n = K v_eb^n
    cdef double k_c_e_n[9]           # K C_e^n: the turn of the axes per dr^e
    cdef double k_c_b_n[9]
    cdef double turn[9]              # [omega_en^n x] - K [v^n x]
    cdef double turn_e[9]            # turn C_e^n
    cdef double skew_v_n[9]
    cdef double j_psi_r[9]           # d psi^n / d r^e
    cdef double j_v_r[9]             # d v / d r
    cdef double j_v_psi[9]           # d v / d psi
    cdef double j_w_r[9]             # d omega / d r
    cdef double j_wn_r[9]            # d omega_nb^n / d r^e
    cdef double j_w_psi[9]           # d omega / d psi
    cdef double j_w_v[9]             # d omega / d v
    cdef double t_pose[36]           # the pose's 6x6 Jacobian
    cdef double j_twist[36]          # the twist's 6x6 Jacobian in its own errors
    cdef double j_pose_twist[36]     # the twist's 6x6 Jacobian in the pose's errors
    cdef double s_twist_pose[36]     # the pose errors' share of the twist covariance
    cdef double s_v[9]               # Sigma_v of the input twist
    cdef double s_psi[9]             # Sigma_psi of the input pose
    cdef double s_r_psi[9]           # Sigma_r,psi of the input pose
    cdef double s_v_psi[9]           # the attitude errors' share of Sigma_v
    cdef double tmp[36]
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
        inertial_attitude_1(m, c_b_e, c_b_i)
        dcm2quat_1(c_b_i, row + O_Q)
        inertial_v_1(m, inp, v_e, row + O_V)
        inertial_rate_1(m, w_e, row + O_W)
        if child:
            # Back into the body axes: C_i^b v_ib^i, C_i^b omega_ib^i.
            copy(row + O_V, vec_i, 3)
            mat3t_vec(c_b_i, vec_i, row + O_V)
            copy(row + O_W, vec_i, 3)
            mat3t_vec(c_b_i, vec_i, row + O_W)
            mat3t_mul(c_b_i, m.c, c_e_out)
        else:
            copy(m.c, c_e_out, 9)
        block_diag(m.c, m.c, t_pose)
        if has_pose:
            congruence(t_pose, inp + O_POSE, 6, 6, tmp, row + O_POSE)
        if has_twist:
            if child:
                # The child-axes twist is v_eb^b + C_e^b (omega_ie x r): the identity in
                # the twist's own errors.
                eye3(i3)
                block_diag(i3, i3, j_twist)
            else:
                copy(t_pose, j_twist, 36)
            congruence(j_twist, inp + O_TWIST, 6, 6, tmp, row + O_TWIST)
            if has_pose:
                # How pose errors enter the inertial twist: the position through
                # C_e^out [omega_ie x] r (C_i^e C_e^i' = [omega_ie x]), and in child axes,
                # where C_e^out = C_e^b, an attitude error psi about ECEF axes as
                # C_e^b [u x] psi for each ECEF-resolved term u.
                mat3t_mul(m.c, m.c_dot, w_ie_skew)
                for i in range(36):
                    j_pose_twist[i] = 0.0
                mat3_mul(c_e_out, w_ie_skew, j_v_r)
                set_block(j_pose_twist, 0, 0, j_v_r)
                if child:
                    mat3_vec(w_ie_skew, inp, w_ie_r)
                    skew3(w_ie_r, skew_w_ie_r)
                    mat3_mul(c_e_out, skew_w_ie_r, j_v_psi)
                    set_block(j_pose_twist, 0, 3, j_v_psi)
                    skew3(m.w, skew_w_ie)
                    mat3_mul(c_e_out, skew_w_ie, j_w_psi)
                    set_block(j_pose_twist, 3, 3, j_w_psi)
                congruence(j_pose_twist, inp + O_POSE, 6, 6, tmp, s_twist_pose)
                for i in range(36):
                    row[O_TWIST + i] = row[O_TWIST + i] + s_twist_pose[i]

    if cfg.outputs & (B_NED | B_ENU):
        ned = out + O_SIZE
        copy(inp, ned, O_SIZE)
        if cfg.local:
            ned_dcm_1(lat, lon, c_e_n)
        else:
            copy(cfg.c_e_n0, c_e_n, 9)
        # The position is the displacement from the origin in the origin's axes.
        sub3(inp, cfg.origin, r_rel)
        mat3_vec(cfg.c_e_n0, r_rel, ned + O_R)
        mat3_mul(c_e_n, c_b_e, c_b_n)
        dcm2quat_1(c_b_n, ned + O_Q)
        if cfg.local:
            local_level_turn_1(c_e_n, lat, h, cfg.R0, cfg.e2, k_rate, k_c_e_n)
        if has_pose:
            if cfg.local:
                # The attitude is relative to the axes at the body, which a position error
                # turns by K C_e^n dr: psi^n = C_e^n psi^e - K C_e^n dr^e.
                block_diag(cfg.c_e_n0, c_e_n, t_pose)
                for i in range(9):
                    j_psi_r[i] = -k_c_e_n[i]
                set_block(t_pose, 3, 0, j_psi_r)
                congruence(t_pose, inp + O_POSE, 6, 6, tmp, ned + O_POSE)
            else:
                congruence(cfg.t_e_n0, inp + O_POSE, 6, 6, tmp, ned + O_POSE)
        # Eqs 2.152 / 2.153: child-axes twists need no turn in a frame fixed to the Earth.
        if child:
            eye3(i3)
            block_diag(i3, i3, j_twist)
        else:
            block_diag(c_e_n, c_e_n, j_twist)
            mat3_vec(c_e_n, v_e, ned + O_V)
            mat3_vec(c_e_n, w_e, ned + O_W)
        if cfg.local:
            # omega_nb^n = C_e^n omega_eb^e - omega_en^n, the transport rate of eq. 5.44
            # linear in v_eb^n: its Jacobian K enters the angular rate's covariance as
            # -C_n^out K C_in^n against the velocity.
            mat3_vec(c_e_n, v_e, v_n)
            transport_rate_1(v_n, lat, h, cfg.R0, cfg.e2, w_en)
            ned_rate_1(c_e_n, w_e, w_en, w_nb)
            if child:
                mat3t_vec(c_b_n, w_nb, ned + O_W)
                mat3_mul(k_rate, c_b_n, k_c_b_n)
                mat3t_mul(c_b_n, k_c_b_n, j_w_v)
            else:
                copy(w_nb, ned + O_W, 3)
                mat3_mul(k_rate, c_e_n, j_w_v)
            for i in range(9):
                j_w_v[i] = -j_w_v[i]
            set_block(j_twist, 3, 0, j_w_v)
        if has_twist:
            congruence(j_twist, inp + O_TWIST, 6, 6, tmp, ned + O_TWIST)
            if cfg.local and has_pose:
                # The pose's errors reach the local-level twist through the axes (turned by
                # K C_e^n dr) and the transport rate's dependence on L, h and, in child
                # axes, on v_eb^n = C_b^n v^b (eqs 2.152, 2.153, 5.44).
                for i in range(36):
                    j_pose_twist[i] = 0.0
                if child:
                    # omega_nb^b = omega_eb^b - C_n^b omega_en^n: with psi_n = C_e^n psi^e
                    # - K C_e^n dr and A = [omega_en x] - K [v^n x], d omega = -C_n^b (A psi_n
                    # + D C_e^n dr), A K C_e^n - D C_e^n being local_rate_dr_1's with
                    # w = omega_en^n.
                    local_rate_turn_1(k_rate, w_en, v_n, turn)
                    mat3_mul(turn, c_e_n, turn_e)
                    mat3t_mul(c_b_n, turn_e, j_w_psi)
                    for i in range(9):
                        j_w_psi[i] = -j_w_psi[i]
                    set_block(j_pose_twist, 3, 3, j_w_psi)
                    local_rate_dr_1(k_rate, k_c_e_n, c_e_n, w_en, v_n, lat, h, cfg.R0,
                                    cfg.e2, j_wn_r)
                    mat3t_mul(c_b_n, j_wn_r, j_w_r)
                    set_block(j_pose_twist, 3, 0, j_w_r)
                else:
                    skew3(v_n, skew_v_n)                 # v^n = C_e^n v^e turns with the axes
                    mat3_mul(skew_v_n, k_c_e_n, j_v_r)
                    set_block(j_pose_twist, 0, 0, j_v_r)
                    mat3_vec(c_e_n, w_e, w_n)
                    local_rate_dr_1(k_rate, k_c_e_n, c_e_n, w_n, v_n, lat, h, cfg.R0, cfg.e2,
                                    j_w_r)
                    set_block(j_pose_twist, 3, 0, j_w_r)
                congruence(j_pose_twist, inp + O_POSE, 6, 6, tmp, s_twist_pose)
                for i in range(36):
                    ned[O_TWIST + i] = ned[O_TWIST + i] + s_twist_pose[i]

        if cfg.outputs & B_ENU:
            row = out + 2 * O_SIZE
            copy(ned, row, O_SIZE)
            ned_enu_dcm(c_ned_enu)
            mat3_vec(c_ned_enu, ned + O_R, row + O_R)
            mat3_mul(c_ned_enu, c_b_n, c_b_enu)
            dcm2quat_1(c_b_enu, row + O_Q)
            if not child:
                mat3_vec(c_ned_enu, ned + O_V, row + O_V)
                mat3_vec(c_ned_enu, ned + O_W, row + O_W)
                if has_twist:
                    congruence(cfg.t_enu, ned + O_TWIST, 6, 6, tmp, row + O_TWIST)
            if has_pose:
                congruence(cfg.t_enu, ned + O_POSE, 6, 6, tmp, row + O_POSE)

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
        get_block(inp + O_TWIST, 0, 0, s_v)
        if child:
            congruence(c_b_e, s_v, 3, 3, tmp, fix + F_V_COV)
            if has_pose:
                # v_eb^e = C_b^e v^b carries the attitude error: dv = -[v_eb^e x] psi, which
                # adds to the velocity's covariance and correlates it with the position.
                skew3(v_e, j_v_psi)
                for i in range(9):
                    j_v_psi[i] = -j_v_psi[i]
                get_block(inp + O_POSE, 3, 3, s_psi)
                congruence(j_v_psi, s_psi, 3, 3, tmp, s_v_psi)
                for i in range(9):
                    fix[F_V_COV + i] = fix[F_V_COV + i] + s_v_psi[i]
                get_block(inp + O_POSE, 0, 3, s_r_psi)
                mat3_mult(s_r_psi, j_v_psi, fix + F_RV_COV)    # Sigma_r,psi (-[v x])^T
        else:
            copy(s_v, fix + F_V_COV, 9)
        fix_flags[0] |= F_HAS_V_COV
    if cfg.local:
        fix[F_GEO] = lat
        fix[F_GEO + 1] = lon
        fix[F_GEO + 2] = h
        fix_flags[0] |= F_HAS_GEO
    return C_OK
