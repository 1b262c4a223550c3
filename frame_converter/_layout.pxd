# cython: language_level=3
"""The flat buffers of one message, shared by the core (_pipeline.pyx, _message.pxd) and the
codec (_cdr.pxd), with the flags and codes that go with them.

The message boundary reads a message into these and writes outputs from them; quaternions
are (w, x, y, z) here, (x, y, z, w) in the message. Python reads each constant under the
name _pipeline.pyx exports it by (ODOM_*, IMU_*, FIX_*, HAS_*, ECI, NED, ENU, OK and the
reasons), a line there per group.
"""

cdef enum:
    # Nanoseconds in a second, for stamps (sec, nanosec).
    NS = 1000000000
    # Odometry, input and each output row: r (3), q (w, x, y, z), v, w, pose and twist
    # covariances (36 each, row-major), as the message holds them.
    O_R = 0
    O_Q = 3
    O_V = 7
    O_W = 10
    O_POSE = 13
    O_TWIST = 49
    O_SIZE = 85
    # Imu: q (w, x, y, z), angular velocity, linear acceleration, their 3x3 covariances.
    I_Q = 0
    I_W = 4
    I_A = 7
    I_Q_COV = 10
    I_W_COV = 19
    I_A_COV = 28
    I_SIZE = 37
    # NavSatFix, in the message's order: status.status (int8), status.service (uint16),
    # latitude, longitude (degrees), altitude (metres above the WGS-84 ellipsoid),
    # position_covariance (3x3 row-major, ENU, square metres), position_covariance_type
    # (uint8). The three integers are doubles here (exact: every int8, uint16 and uint8 is
    # one), so that a row is the whole message but its stamp and frame id, the core computes
    # an output's status and covariance type into the row as it does every other number, and
    # one writer signature serves every kind.
    N_STATUS = 0
    N_SERVICE = 1
    N_LAT = 2
    N_LON = 3
    N_ALT = 4
    N_COV = 5
    N_COV_TYPE = 14
    N_SIZE = 15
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
    # A fix with no velocity (a NavSatFix's): v_eb^e is zero and no measurement, so that
    # what needs one (the ECI acceleration, the local-level transport rate) goes without.
    F_NO_V = 8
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
    # ... and, by the pipeline's own rules (the kernels return 0-5, the codec CDR_* 16-19).
    C_WRONG_FRAME_ID = 6
    C_BAD_STAMP = 7
    # ... and of a NavSatFix (_gnss.pxd): status NO_FIX, a latitude, longitude or height
    # out of range, a covariance type or covariance that is none.
    C_NO_FIX = 8
    C_OUT_OF_RANGE = 9
    C_BAD_COVARIANCE = 10
    # The field a wrong_frame_id concerns.
    FIELD_FRAME_ID = 0
    FIELD_CHILD_FRAME_ID = 1
    # What a sensor-framed Imu's orientation is relative to (imu_orientation_reference):
    # ECEF (as an ECEF-framed one), or the local-level NED or ENU axes at the body.
    R_ECEF = 0
    R_NED = 1
    R_ENU = 2
    # Notes on a converted Imu (Stream.notes), counted, never dropped: its local-level
    # reference axes are the origin's, no fix being within max_odom_age; its orientation
    # is all zero, which raw IMUs (imu/data_raw) and INSs before alignment publish for
    # "none", and element 0 of its covariance is not the -1 that says so (sensor_msgs/Imu):
    # read as if it were.
    V_ORIGIN_VERTICAL = 1
    V_NO_ORIENTATION = 2
    # What an Imu's linear_acceleration holds (imu_acceleration): by its frame (AUTO: an
    # ECEF-framed one a_eb^e, a sensor-framed one f_ib^b, REP 145), the specific force, or
    # a kinematic acceleration.
    A_AUTO = 0
    A_SPECIFIC_FORCE = 1
    A_KINEMATIC = 2
    # What a sensor-framed Imu's outputs carry as angular velocity and acceleration
    # (imu_outputs): the sensor's own (RAW), or the body's relative to each output's frame.
    X_RAW = 0
    X_KINEMATIC = 1
    # Kinematic outputs of a sensor-framed Imu without its orientation (gravity and the
    # Earth's rate cannot be turned into its axes).
    C_NO_ORIENTATION = 11
