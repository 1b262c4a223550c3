# cython: language_level=3, cdivision=True
"""A GNSS fix (sensor_msgs/NavSatFix, _layout.pxd's N_* row) to and from the core's buffers.

`navsatfix_1` checks a fix and turns it into a position-only ECEF Odometry row (O_*) and the
pipeline's fix (F_*): r_eb^e from the geodetic position (Groves eq. 2.112), its covariance
from ENU into ECEF axes. `odometry_navsatfix_1` is the way back, from an Odometry row's r_eb^e
and pose covariance to a NavSatFix row. Latitude and longitude are degrees in the message,
radians here; heights are metres above the WGS-84 ellipsoid; covariances square metres.
"""

from libc.math cimport fabs, M_PI

from ._ellipsoid cimport ecef2geodetic_1, geodetic2ecef_1
from ._geoid cimport Geoid, geoid_at
from ._layout cimport C_BAD_COVARIANCE, C_NO_FIX, C_NON_FINITE, C_OK, C_OUT_OF_RANGE, \
    F_GEO, F_HAS_GEO, F_HAS_R_COV, F_NO_V, F_R, F_R_COV, F_SIZE, N_ALT, N_COV, N_COV_TYPE, \
    N_LAT, N_LON, N_SERVICE, N_SIZE, N_STATUS, O_POSE, O_Q, O_SIZE, O_TWIST
from ._linalg cimport congruence, copy, finite_all, get_block, mat3_mul, mat3t_mul, set_block
from ._local_level cimport ned_dcm_1, ned_enu_dcm

cdef enum:
    # sensor_msgs/NavSatStatus and NavSatFix constants.
    STATUS_NO_FIX = -1
    STATUS_FIX = 0
    COV_UNKNOWN = 0
    COV_APPROXIMATED = 1
    COV_DIAGONAL_KNOWN = 2
    COV_KNOWN = 3
    # The pose covariance's orientation variances (rows 3-5 of the 6x6).
    POSE_ROLL = 21
    POSE_PITCH = 28
    POSE_YAW = 35



cdef inline double symmetry_tolerance() noexcept nogil:
    # How far a KNOWN covariance may be from symmetric, relative to its largest variance:
    # the rounding of a driver's rotation of a symmetric matrix, far below any asymmetry
    # a real covariance has.
    return 1e-9


cdef inline int navsatfix_1(const double* nav, double h_min, double h_max, double R0,
                            double e2, const Geoid* geoid, double* odom, double* fix,
                            int* fix_flags, int* field, double* detail) noexcept nogil:
    # nav (N_*) into a position-only Odometry row (O_*: r, q identity, no twist; the pose
    # covariance's position block in ECEF axes, element 0 -1 for a covariance of type
    # UNKNOWN, twist element 0 -1) and the fix (F_*: r, its ECEF covariance, the geodetic
    # position, F_NO_V: no velocity). On a refusal `field` is the N_* index at fault and
    # `detail` its value. geoid: the grid its altitude is above (mean sea level), or NULL
    # (the ellipsoid); the range is the altitude's, as the receiver gave it.
    cdef double lat, lon, h, scale
    cdef double s_enu[9]
    cdef double s_e[9]
    cdef double c_e_n[9]
    cdef double c_ned_enu[9]
    cdef double j[9]                 # C_enu^e = C_n^e C_enu^ned
    cdef double tmp[9]
    cdef int i, k, kind
    field[0] = -1
    detail[0] = 0.0
    # A receiver without a fix sends NaN positions often: the status says more.
    if nav[N_STATUS] == STATUS_NO_FIX:
        field[0], detail[0] = N_STATUS, nav[N_STATUS]
        return C_NO_FIX
    if not finite_all(nav, N_SIZE):
        return C_NON_FINITE
    if not -90.0 <= nav[N_LAT] <= 90.0:
        field[0], detail[0] = N_LAT, nav[N_LAT]
        return C_OUT_OF_RANGE
    if not -180.0 <= nav[N_LON] <= 180.0:
        field[0], detail[0] = N_LON, nav[N_LON]
        return C_OUT_OF_RANGE
    if not h_min <= nav[N_ALT] <= h_max:
        field[0], detail[0] = N_ALT, nav[N_ALT]
        return C_OUT_OF_RANGE
    kind = <int>nav[N_COV_TYPE]
    if kind != nav[N_COV_TYPE] or not COV_UNKNOWN <= kind <= COV_KNOWN:
        field[0], detail[0] = N_COV_TYPE, nav[N_COV_TYPE]
        return C_BAD_COVARIANCE
    for i in range(9):
        s_enu[i] = nav[N_COV + i]
    if kind != COV_UNKNOWN:
        scale = 0.0
        for i in range(3):
            if s_enu[4 * i] < 0.0:
                field[0], detail[0] = N_COV + 4 * i, s_enu[4 * i]
                return C_BAD_COVARIANCE
            if s_enu[4 * i] > scale:
                scale = s_enu[4 * i]
        if kind == COV_KNOWN:
            for i in range(3):
                for k in range(i + 1, 3):
                    if fabs(s_enu[3 * i + k] - s_enu[3 * k + i]) > symmetry_tolerance() * scale:
                        field[0] = N_COV + 3 * i + k
                        detail[0] = s_enu[3 * i + k] - s_enu[3 * k + i]
                        return C_BAD_COVARIANCE
        elif kind == COV_DIAGONAL_KNOWN:
            # Only the variances are known: the rest is no correlation.
            for i in range(9):
                if i % 4:
                    s_enu[i] = 0.0

    lat, lon = nav[N_LAT] * (M_PI / 180.0), nav[N_LON] * (M_PI / 180.0)
    h = nav[N_ALT] + geoid_at(geoid, lat, lon)     # h = H + N above mean sea level
    for i in range(O_SIZE):
        odom[i] = 0.0
    for i in range(F_SIZE):
        fix[i] = 0.0
    geodetic2ecef_1(lat, lon, h, R0, e2, odom)
    odom[O_Q] = 1.0
    odom[O_TWIST] = -1.0
    copy(odom, fix + F_R, 3)
    fix[F_GEO] = lat
    fix[F_GEO + 1] = lon
    fix[F_GEO + 2] = h
    fix_flags[0] = F_HAS_GEO | F_NO_V
    if kind == COV_UNKNOWN:
        odom[O_POSE] = -1.0
    else:
        # Sigma^e = C_enu^e Sigma^enu C_e^enu, C_enu^e = (C_e^n)^T C_ned^enu (C_ned^enu is
        # its own inverse and transpose), at the fix's own latitude and longitude.
        ned_dcm_1(lat, lon, c_e_n)
        ned_enu_dcm(c_ned_enu)
        mat3t_mul(c_e_n, c_ned_enu, j)
        congruence(j, s_enu, 3, 3, tmp, s_e)
        set_block(odom + O_POSE, 0, 0, s_e)
        copy(s_e, fix + F_R_COV, 9)
        fix_flags[0] |= F_HAS_R_COV
    return C_OK


cdef inline void not_provided_1(double* row) noexcept nogil:
    # A converted position-only row: orientation identity, its variances -1 (not provided)
    # and no correlation with the position; twist zero, its covariance element 0 -1 (the
    # conversion fills in the frame's own motion, which is no measurement of the body's).
    cdef int i, k
    row[O_Q] = 1.0
    for i in range(1, 10):
        row[O_Q + i] = 0.0           # q's x, y, z, then v and w
    if row[O_POSE] != -1.0:
        for i in range(6):
            for k in range(6):
                if i >= 3 or k >= 3:
                    row[O_POSE + 6 * i + k] = 0.0
        row[O_POSE + POSE_ROLL] = -1.0
        row[O_POSE + POSE_PITCH] = -1.0
        row[O_POSE + POSE_YAW] = -1.0
    for i in range(36):
        row[O_TWIST + i] = 0.0
    row[O_TWIST] = -1.0


cdef inline bint odometry_navsatfix_1(const double* odom, bint has_pose, double R0, double e2,
                                      const Geoid* geoid, double* nav) noexcept nogil:
    # An ECEF Odometry row's r_eb^e and position covariance into a NavSatFix row: status
    # FIX, service 0 (unknown), the geodetic position in degrees, the covariance in ENU
    # axes at the position (KNOWN), or zero and UNKNOWN without a pose covariance. False
    # near the Earth's centre, where the latitude is not unique. geoid: the altitude is given
    # above it (mean sea level, H = h - N), or NULL (above the ellipsoid).
    cdef double lat, lon, h
    cdef double s_e[9]
    cdef double c_e_n[9]
    cdef double c_ned_enu[9]
    cdef double j[9]                 # C_e^enu = C_ned^enu C_e^n
    cdef double tmp[9]
    cdef int i
    if not ecef2geodetic_1(odom, R0, e2, 2, &lat, &lon, &h):
        return False
    nav[N_STATUS] = STATUS_FIX
    nav[N_SERVICE] = 0.0
    nav[N_LAT] = lat * (180.0 / M_PI)
    nav[N_LON] = lon * (180.0 / M_PI)
    nav[N_ALT] = h - geoid_at(geoid, lat, lon)
    for i in range(9):
        nav[N_COV + i] = 0.0
    nav[N_COV_TYPE] = COV_UNKNOWN
    if has_pose:
        get_block(odom + O_POSE, 0, 0, s_e)
        ned_dcm_1(lat, lon, c_e_n)
        ned_enu_dcm(c_ned_enu)
        mat3_mul(c_ned_enu, c_e_n, j)
        congruence(j, s_e, 3, 3, tmp, nav + N_COV)
        nav[N_COV_TYPE] = COV_KNOWN
    return True
