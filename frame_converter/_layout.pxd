# cython: language_level=3
"""The flat buffers of one message, shared by the core (_core.pyx) and the codec (_cdr.pxd).

The message boundary reads a message into these and writes outputs from them; quaternions
are (w, x, y, z) here, (x, y, z, w) in the message.
"""

cdef enum:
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
