# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
# cython: cdivision=True
"""What the pipeline's decision reads besides a message: a configuration, the fix, the motion.

`Config` holds a configuration's constants (ConfigC, _message.pxd), `Fix` the latest
Odometry's (or NavSatFix's) state that the Imus borrow, `EciMotion` the motion of ECI at a
stamp, `Counts` what a stream received and published. _pipeline.pyx's Stream reads and
writes them through _state.pxd.
"""

from libc.stdint cimport int64_t, uint32_t

from ._ellipsoid cimport geodetic2ecef_1
from ._gravity cimport gravity_model_1
from ._inertial cimport ClockNode, Motion, clock_motion_1, groves_motion_1, pack_motion
from ._layout cimport *
from ._linalg cimport block_diag, copy, mat3_mul, transpose3
from ._local_level cimport ned_dcm_1, ned_enu_dcm
from ._message cimport ConfigC
from ._rotation cimport dcm2quat_1

import numpy as np


cdef class Config:
    """The per-configuration constants of the message conversion, precomputed once.

    child: twist in child axes; local: local-level NED; gcrs: the motion of ECI is given
    per message, not built from dt; outputs: mask of ECI, NED, ENU; tolerance: of |q|;
    omega: earth rate, rad/s; R0, e2: the ellipsoid; the origin's geodetic latitude,
    longitude (rad) and height (m); imu_reference: what a sensor-framed Imu's orientation
    is relative to (IMU_REF_*); imu_acceleration, imu_outputs: what an Imu's acceleration
    holds (IMU_ACCEL_*) and a sensor-framed one's outputs carry (IMU_OUTPUTS_*); gravity:
    the model's (R0, e2, omega_ie, mu, gamma_e, Somigliana's k), WGS-84's if None.
    """


    def __init__(self, bint child, bint local, bint gcrs, int outputs, double tolerance,
                 double omega, double R0, double e2, double lat0, double lon0, double h0,
                 int imu_reference=R_ECEF, int imu_acceleration=A_AUTO,
                 int imu_outputs=X_RAW, tuple gravity=None):
        if not R_ECEF <= imu_reference <= R_ENU:
            raise ValueError(f'Config: imu_reference {imu_reference} is not an IMU_REF_*')
        if not A_AUTO <= imu_acceleration <= A_KINEMATIC:
            raise ValueError(f'Config: imu_acceleration {imu_acceleration} is not an '
                             f'IMU_ACCEL_*')
        if not X_RAW <= imu_outputs <= X_KINEMATIC:
            raise ValueError(f'Config: imu_outputs {imu_outputs} is not an IMU_OUTPUTS_*')
        self.c.imu_ref, self.c.imu_accel, self.c.imu_out = \
            imu_reference, imu_acceleration, imu_outputs
        if gravity is None:
            from .wgs84 import WGS84
            gravity = (WGS84.R0, WGS84.e2, WGS84.omega_ie, WGS84.mu, WGS84.gamma_e,
                       WGS84.somigliana_k)
        gravity_model_1(gravity[0], gravity[1], gravity[2], gravity[3], gravity[4],
                        gravity[5], &self.c.grav)
        self.c.child, self.c.local, self.c.gcrs, self.c.outputs = child, local, gcrs, outputs
        self.c.tolerance, self.c.omega, self.c.R0, self.c.e2 = tolerance, omega, R0, e2
        self.c.lat0, self.c.lon0, self.c.h0 = lat0, lon0, h0
        geodetic2ecef_1(lat0, lon0, h0, R0, e2, self.c.origin)
        ned_dcm_1(lat0, lon0, self.c.c_e_n0)
        # diag(C_e^n0, C_e^n0) turns a (linear, angular) 6x6 covariance into the fixed
        # frame, diag(C, C) of C_NED_ENU into ENU.
        cdef double c_ned_enu[9]
        ned_enu_dcm(c_ned_enu)
        block_diag(self.c.c_e_n0, self.c.c_e_n0, self.c.t_e_n0)
        block_diag(c_ned_enu, c_ned_enu, self.c.t_enu)

    @property
    def origin_ecef(self):
        """r_e0^e of the origin, m."""
        return [self.c.origin[0], self.c.origin[1], self.c.origin[2]]

    @property
    def ned_quaternion(self):
        """q_n^e (w, x, y, z) of the origin's NED axes: the turn of C_e^n0 (eq. 2.150) that
        the NED outputs use, as the ECEF -> NED transform of TF (the child's axes in the
        parent's).
        """
        cdef double c_n_e[9]
        transpose3(self.c.c_e_n0, c_n_e)
        return quaternion_of(c_n_e)

    @property
    def enu_quaternion(self):
        """q_enu^e (w, x, y, z): C_e^enu = C_ned^enu C_e^n0, the turn the ENU outputs use,
        as the ECEF -> ENU transform of TF.
        """
        cdef double c_ned_enu[9]
        cdef double c_e_enu[9]
        cdef double c_enu_e[9]
        ned_enu_dcm(c_ned_enu)
        mat3_mul(c_ned_enu, self.c.c_e_n0, c_e_enu)
        transpose3(c_e_enu, c_enu_e)
        return quaternion_of(c_enu_e)


cdef tuple quaternion_of(const double* c):
    # (w, x, y, z) of a DCM, as the outputs' orientations are made (dcm2quat_1, w >= 0).
    cdef double q[4]
    dcm2quat_1(c, q)
    return (q[0], q[1], q[2], q[3])



cdef class Fix:
    """The latest converted Odometry, kept for the Imus: r_eb^e, v_eb^e and their covariances.

    The FIX_* buffer: r (m) and v_eb^e (m/s, ECEF axes); their 3x3 covariances and
    cross-covariance (ECEF axes; zero where not provided); with a local-level NED the body's
    geodetic latitude, longitude (rad) and height (m). In child twist axes v_eb^e = C_b^e v^b
    carries the attitude's error too, so the velocity's covariance holds the pose's share.
    Written by `Stream` on each converted Odometry, and by a NavSatFix (no velocity) when no
    Odometry's is within max_odom_age; `valid` is False until the first. A fix made here
    without v_e has no velocity: nothing that needs one takes it for zero.
    """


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
        if v_e is None:
            self.flags |= F_NO_V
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
        """v_eb^e, m/s, ECEF axes; None where the fix has no velocity (a NavSatFix's)."""
        return None if self.flags & F_NO_V else self._part(F_V, 3, 0)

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

    cdef bint fresh(self, int64_t stamp_ns, int64_t max_age_ns) noexcept nogil:
        # Within max_age_ns of the stamp, in integer nanoseconds (max_age_ns: the limit
        # floored), so that no float of the stamps rounds the comparison.
        cdef int64_t age = stamp_ns - self.stamp_ns
        return self.valid and (age if age >= 0 else -age) <= max_age_ns


cdef class Counts:
    """What a stream's messages became, counted in C on every message (Stream).

    received: per input kind (KIND_ODOMETRY, KIND_IMU, KIND_NAVSATFIX, _cdr.pxd);
    published: per kind and output row (0 ECI, 1 NED, 2 ENU); skipped: per row, the Imu
    outputs without a fix; noted: per bit of a converted Imu's notes (V_*); fix_published:
    the NavSatFix `fix` outputs of Odometry. Shared by the streams of successive
    configurations, as the fix is; Python reads them when it reports.
    """


    def __init__(self):
        cdef int k
        for k in range(3):
            self.received[k] = 0
            self.skipped[k] = 0
        for k in range(9):
            self.published[k] = 0
        for k in range(8):
            self.noted[k] = 0
        self.fix_published = 0

    def totals(self):
        """(received per kind, published per kind and row, skipped per row, noted per bit,
        fix_published).
        """
        cdef list published = self.published
        return (tuple(self.received), tuple([tuple(published[3 * k:3 * k + 3])
                                             for k in range(3)]),
                tuple(self.skipped), tuple(self.noted), self.fix_published)


cdef inline int64_t minute_of(int64_t sec) noexcept nogil:
    # The UTC minute of a stamp's second, floored (the minute of a negative sec too).
    return sec - ((sec % 60) + 60) % 60


cdef class EciMotion:
    """The motion of ECI relative to ECEF (C_e^i, C', C'', omega_ie^e) at a message's stamp.

    Groves' frame (eq. 2.145) turns at `omega` from t0 = (t0_sec, t0_nanosec); GCRS
    (gcrs=True) takes Q + Q' dt + Q'' dt^2 / 2 and ERA + ERA' dt from the stamp's whole UTC
    minute, whose terms `clock.node_terms(minute)` (gcrs.GcrsClock) gives when the minute
    changes; `era_rate` is ERA's rate, rad/s.
    """


    def __init__(self, bint gcrs, double omega, int64_t t0_sec, int64_t t0_nanosec,
                 object clock, double era_rate):
        if gcrs and clock is None:
            raise ValueError('EciMotion: GCRS needs its clock')
        self.gcrs, self.omega, self.era_rate = gcrs, omega, era_rate
        self.t0_sec, self.t0_ns = t0_sec, t0_nanosec
        self.clock, self.has_node, self.node_sec = clock, False, 0

    cdef int at(self, int64_t sec, uint32_t nanosec, Motion* m) except -1:
        self.prepare(sec)
        self.at_ready(sec, nanosec, m)
        return 0

    cdef bint ready(self, int64_t sec) noexcept nogil:
        # Whether at_ready may be called for a stamp of this second without the GIL: GCRS
        # has the node of its minute (Groves' frame needs none).
        return not self.gcrs or (self.has_node and minute_of(sec) == self.node_sec)

    cdef int prepare(self, int64_t sec) except -1:
        # GCRS: the terms of the stamp's minute from the clock (Python, ERFA), once a minute.
        cdef int64_t minute
        cdef int k
        if self.ready(sec):
            return 0
        minute = minute_of(sec)
        terms = self.clock.node_terms(minute)
        for k in range(9):
            self.node.q[k] = terms[0][k]
            self.node.q_dot[k] = terms[1][k]
            self.node.q_ddot[k] = terms[2][k]
            self.node.w[k] = terms[4][k]
        self.node.era = terms[3]
        self.node_sec, self.has_node = minute, True
        return 0

    cdef void at_ready(self, int64_t sec, uint32_t nanosec, Motion* m) noexcept nogil:
        # The motion at the stamp, once `ready`: compiled only, for the data plane's thread.
        cdef int64_t minute
        if self.gcrs:
            minute = minute_of(sec)
            clock_motion_1(&self.node, <double>(sec - minute) + nanosec * 1e-9, self.era_rate,
                           m)
        else:
            groves_motion_1(<double>(sec - self.t0_sec)
                            + <double>(<int64_t>nanosec - self.t0_ns) * 1e-9, self.omega, m)

    def packed(self, int64_t sec, uint32_t nanosec):
        """Return the motion at the stamp: C, C', C'' (row-major) and omega_ie^e, 30 numbers."""
        cdef Motion m
        self.at(sec, nanosec, &m)
        out = np.empty(30)
        cdef double[::1] view = out
        pack_motion(&m, &view[0])
        return out
