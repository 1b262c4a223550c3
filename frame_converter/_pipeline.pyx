# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
# cython: cdivision=True
"""The compiled pipeline: one decision per message, from its CDR bytes or its numbers.

`Stream` decides each Odometry, Imu and NavSatFix: the frame ids, the stamp, which
covariances are provided, the fix's age, the motion of ECI at the stamp (_state's
`EciMotion`), and the conversion (_message.pxd's odometry_1, _imu.pxd's imu_1, _gnss.pxd's
navsatfix_1), then writes every output's CDR bytes (_cdr.pxd) into a `Fed` and counts the
message (_state's `Counts`). Python (converter.py, pipeline.py) only builds these and puts
reason codes into words.
"""

from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_FromStringAndSize, PyBytes_GET_SIZE
from cpython.ref cimport Py_INCREF
from cpython.tuple cimport PyTuple_New, PyTuple_SET_ITEM
from libc.stdint cimport int32_t, int64_t, uint32_t
from libc.string cimport memcmp

from ._cdr cimport CDR_OK, Header, KIND_IMU, KIND_NAVSATFIX, KIND_ODOMETRY, message_size, \
    read_message, TransformC, tf_message_size, write_message, write_tf_message
from ._gnss cimport navsatfix_1, not_provided_1, odometry_navsatfix_1
from ._ellipsoid cimport geodetic2ecef_1
from ._inertial cimport ClockNode, Motion, clock_motion_1, groves_motion_1, pack_motion
from ._layout cimport *
from ._linalg cimport block_diag, copy, finite_all
from ._local_level cimport ned_dcm_1, ned_enu_dcm
from ._imu cimport imu_1
from ._message cimport ConfigC, odometry_1
from ._state cimport Config, Counts, EciMotion, Fix
from ._linalg cimport mat3_mul, transpose3
from ._rotation cimport dcm2quat_1
from ._gravity cimport gravity_model_1

import numpy as np


# --- the layout, as Python reads it ---------------------------------------------------------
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
# imu_orientation_reference's codes and the notes of a converted Imu.
IMU_REF_ECEF, IMU_REF_NED, IMU_REF_ENU = R_ECEF, R_NED, R_ENU
ORIGIN_VERTICAL, NO_ORIENTATION_NOTE = V_ORIGIN_VERTICAL, V_NO_ORIENTATION
# imu_acceleration's and imu_outputs' codes, and the drop of kinematic outputs without an
# orientation.
IMU_ACCEL_AUTO, IMU_ACCEL_SPECIFIC_FORCE, IMU_ACCEL_KINEMATIC = \
    A_AUTO, A_SPECIFIC_FORCE, A_KINEMATIC
IMU_OUTPUTS_RAW, IMU_OUTPUTS_KINEMATIC = X_RAW, X_KINEMATIC
NO_ORIENTATION = C_NO_ORIENTATION


# A NavSatFix status that is not a number (the fix is dropped as non_finite then).
cdef int STATUS_UNKNOWN_VALUE = -128

WRONG_FRAME_ID, BAD_STAMP = C_WRONG_FRAME_ID, C_BAD_STAMP
NO_FIX, OUT_OF_RANGE, BAD_COVARIANCE = C_NO_FIX, C_OUT_OF_RANGE, C_BAD_COVARIANCE
NO_VELOCITY = F_NO_V
NAVSATFIX_STATUS, NAVSATFIX_SERVICE, NAVSATFIX_LAT, NAVSATFIX_LON, NAVSATFIX_ALT, \
    NAVSATFIX_COV, NAVSATFIX_COV_TYPE, NAVSATFIX_SIZE = \
    N_STATUS, N_SERVICE, N_LAT, N_LON, N_ALT, N_COV, N_COV_TYPE, N_SIZE
FRAME_ID, CHILD_FRAME_ID = FIELD_FRAME_ID, FIELD_CHILD_FRAME_ID
# The kinds of input, as Counts counts them.
ODOMETRY, IMU, NAVSATFIX = KIND_ODOMETRY, KIND_IMU, KIND_NAVSATFIX


cdef class Fed:
    """What one message became.

    outputs: per output of the stream (Pipeline.outputs), the message to publish (CDR
    bytes, or an object for an object fed) or None; dropped: why the message was refused,
    or None; skipped: Imu outputs without a fix within max_odom_age; waiting: outputs held
    until the origin is set; origin: the settings whose origin this Odometry became;
    refused_origin: why this Odometry could not become the origin; fix: the NavSatFix of a
    converted Odometry (output `fix`), or None. With publish_tf: tf, the transforms of this
    message for /tf (eci -> earth at a converted Odometry's stamp); tf_static, the static
    transforms for /tf_static when this message changed them (its origin).
    """

    def __init__(self, tuple outputs=(), dropped=None, tuple skipped=(), tuple waiting=(),
                 origin=None, refused_origin=None):
        self.outputs, self.dropped, self.skipped, self.waiting = \
            outputs, dropped, skipped, waiting
        self.origin, self.refused_origin = origin, refused_origin
        self.fix, self.tf, self.tf_static = None, (), ()

    @property
    def plain(self):
        """True when the outputs are all there is: nothing to report, no fix, TF or origin."""
        return (self.dropped is None and not self.skipped and not self.waiting
                and self.origin is None and self.refused_origin is None and self.fix is None
                and not self.tf and not self.tf_static)


cdef Fed converted(tuple outputs, object fix):
    # A converted message's Fed, made without the constructor's Python call.
    cdef Fed fed = Fed.__new__(Fed)
    fed.outputs, fed.skipped, fed.waiting, fed.fix, fed.tf, fed.tf_static = \
        outputs, (), (), fix, (), ()
    return fed


cdef bytes _raw(data):
    # CDR bytes as bytes: rclpy hands bytes; any other contiguous buffer is copied once.
    if type(data) is bytes:
        return data
    view = memoryview(data)
    if not view.c_contiguous:
        raise ValueError('CDR bytes must be one contiguous buffer')
    return view.tobytes()


cdef class Stream:
    """One configuration's decision per message: converted, or dropped with a reason code.

    The one coding of every message rule, for CDR bytes (`odometry`, `imu`) and for a
    message object's numbers (`odometry_numbers`, `imu_numbers`) alike: the frame ids
    (an Odometry's header.frame_id is the ECEF frame id and its child_frame_id names a
    body other than it; an Imu's frame id is the ECEF one or a sensor frame, REP 145), the
    stamp (nanosec < 1e9), which covariances are provided (element 0 not -1), the fix's age
    (integer nanoseconds), the motion of ECI at the stamp, and the conversion (odometry_1,
    imu_1). `odometry`, `imu` and `navsatfix` return the message's `Fed` and count it in
    `counts` (`counted`, or later with `count`). On a drop the call returns the code and
    sets `drop_field` (the number's index in the input buffer, or FRAME_ID /
    CHILD_FRAME_ID), `drop_value` (| |q| - 1 |, or the nanosec) and `drop_text` (the refused
    frame id); Python only puts these into words. The decision itself is compiled without
    the interpreter (_pipeline.pxd), which the node's data plane calls with the GIL released.

    cfg: the core's configuration; ecef_frame_id: the inputs' frame id; names, frame_ids and
    rows: per output, its name (Fed.skipped's), its frame id (UTF-8, NUL-free) and its row
    in the core's buffers (0 ECI, 1 NED, 2 ENU); max_age_ns: max_odom_age floored to
    nanoseconds; motion: the motion of ECI at a stamp; fix: the latest Odometry's fix,
    written by each converted Odometry and read by each Imu; counts: what was received and
    published (fix and counts shared by the streams of successive configurations; new ones
    if None).
    """

    def __init__(self, Config cfg not None, bytes ecef_frame_id not None,
                 tuple names not None, tuple frame_ids not None, tuple rows not None,
                 int64_t max_age_ns,
                 EciMotion motion not None, Fix fix not None, Counts counts=None):
        cdef int k
        if not len(names) == len(frame_ids) == len(rows) or not 0 < len(rows) <= 3:
            raise ValueError('Stream: one name, frame id and row per output, 1 to 3 of them')
        if not all(type(f) is bytes for f in frame_ids):
            raise ValueError('Stream: frame ids are bytes')
        self.c = cfg.c
        self.ecef, self.names, self.frames, self.n_out = \
            ecef_frame_id, names, frame_ids, len(rows)
        self.ecef_p, self.ecef_n = PyBytes_AS_STRING(self.ecef), PyBytes_GET_SIZE(self.ecef)
        for k in range(self.n_out):
            self.rows[k] = rows[k]
            if not 0 <= self.rows[k] < 3 or not cfg.c.outputs & (1 << self.rows[k]):
                raise ValueError(f'Stream: row {rows[k]} is not an output')
            self.frame_p[k] = PyBytes_AS_STRING(self.frames[k])
            self.frame_n[k] = PyBytes_GET_SIZE(self.frames[k])
        self.max_age_ns, self.motion, self.fix = max_age_ns, motion, fix
        self.counts = Counts() if counts is None else counts
        self.gnss_fix = Fix()
        for k in range(F_SIZE):
            self.no_fix[k] = 0.0
        for k in range(9):
            self.c_e_i[k] = 1.0 if k % 4 == 0 else 0.0
        self.tf_out, self.tf_sec, self.tf_nanosec, self.eci_k = False, 0, 0, -1
        for k in range(self.n_out):
            if (1 << self.rows[k]) == B_ECI:   # the ECI row (B_* are the rows' bits)
                self.eci_k = k
        self.missing, self.drop_field, self.drop_value, self.drop_text = 0, -1, 0.0, b''
        self.drop_p, self.drop_n = NULL, 0
        # Until gnss() says otherwise: no NavSatFix height is in range, no NavSatFix out.
        self.h_min, self.h_max, self.fix_out = 1.0, -1.0, False
        self.geoid, self.geoid_grid = NULL, None
        self.navsatfix_out, self.gnss_status = None, 0
        self.notes = 0

    # --- the decision, compiled without the interpreter -----------------------------------

    cdef int refuse(self, int code, int field, const char* text, Py_ssize_t n) noexcept nogil:
        self.drop_field, self.drop_p = field, text
        self.drop_n = n if text != NULL else 0
        return code

    cdef int number_refused(self, int code, int size, double detail) noexcept nogil:
        # The failure path: the first number that is not finite names the field.
        cdef int k
        self.drop_field, self.drop_value, self.drop_p, self.drop_n = -1, detail, NULL, 0
        if code == C_NON_FINITE:
            for k in range(size):
                if not finite_all(self.inp + k, 1):
                    self.drop_field = k
                    break
        return code

    cdef bint is_ecef(self, const char* frame, Py_ssize_t n) noexcept nogil:
        return n == self.ecef_n and memcmp(frame, self.ecef_p, n) == 0

    cdef int stamp_refused(self, int32_t sec, uint32_t nanosec) noexcept nogil:
        # The stamp's refusal; or C_NEEDS_MOTION while the motion of ECI at it is not known
        # (a GCRS minute's node, made with the GIL).
        if nanosec >= NS:
            self.drop_field, self.drop_value, self.drop_p, self.drop_n = -1, nanosec, NULL, 0
            return C_BAD_STAMP
        return C_OK if self.motion.ready(sec) else C_NEEDS_MOTION

    cdef int decide_odometry(self, int32_t sec, uint32_t nanosec, const char* frame,
                             Py_ssize_t nf, const char* child, Py_ssize_t nc) noexcept nogil:
        # self.inp holds the numbers (ODOM_* layout); on C_OK self.out the rows, self.fix
        # the fix. Nothing is written before the motion is known (C_NEEDS_MOTION decides
        # again).
        cdef Motion m
        cdef double fix[F_SIZE]
        cdef double detail = 0.0
        cdef int code, flags = 0
        if not self.is_ecef(frame, nf):
            return self.refuse(C_WRONG_FRAME_ID, FIELD_FRAME_ID, frame, nf)
        if nc == 0 or (nc == nf and memcmp(child, frame, nc) == 0):
            return self.refuse(C_WRONG_FRAME_ID, FIELD_CHILD_FRAME_ID, child, nc)
        code = self.stamp_refused(sec, nanosec)
        if code:
            return code
        self.motion.at_ready(sec, nanosec, &m)
        # The C_e^i this Odometry's ECI output uses, for TF's eci -> earth at its stamp.
        copy(m.c, self.c_e_i, 9)
        self.tf_sec, self.tf_nanosec = sec, nanosec
        # A covariance whose element 0 is -1 marks its field as not provided (nav_msgs).
        code = odometry_1(&self.c, self.inp, self.inp[O_POSE] != -1.0,
                          self.inp[O_TWIST] != -1.0, &m, self.out, fix, &flags, &detail)
        if code:
            return self.number_refused(code, O_SIZE, detail)
        copy(fix, self.fix.buf, F_SIZE)
        self.fix.flags, self.fix.valid = flags, True
        self.fix.stamp_ns = <int64_t>sec * NS + nanosec
        return C_OK

    cdef int decide_imu(self, int32_t sec, uint32_t nanosec, const char* frame,
                        Py_ssize_t nf) noexcept nogil:
        # self.inp holds the numbers (IMU_* layout); on C_OK self.out the rows,
        # self.missing the outputs that need a fix and have none and self.notes the V_*.
        cdef Motion m
        cdef double detail = 0.0
        cdef int code, flags = 0, missing = 0, notes = 0, zero_q = 0
        cdef bint has_fix
        cdef const double* fix
        self.missing = 0
        self.notes = 0
        if nf == 0:
            return self.refuse(C_WRONG_FRAME_ID, FIELD_FRAME_ID, frame, 0)
        code = self.stamp_refused(sec, nanosec)
        if code:
            return code
        # An all-zero orientation is none: its covariance's element 0 made -1, so that
        # every output says so as sensor_msgs does, and the Imu noted (unless that -1 is
        # already there: then nothing was read otherwise than it says).
        if self.inp[I_Q] == 0.0 and self.inp[I_Q + 1] == 0.0 and self.inp[I_Q + 2] == 0.0 \
                and self.inp[I_Q + 3] == 0.0 and self.inp[I_Q_COV] != -1.0:
            self.inp[I_Q_COV] = -1.0
            zero_q = V_NO_ORIENTATION
        # A covariance whose element 0 is -1 marks its field as not provided (sensor_msgs).
        if self.inp[I_Q_COV] != -1.0:
            flags |= I_HAS_Q
        if self.inp[I_W_COV] != -1.0:
            flags |= I_HAS_W
        if self.inp[I_A_COV] != -1.0:
            flags |= I_HAS_A
        if self.is_ecef(frame, nf):
            flags |= I_ECEF
        self.motion.at_ready(sec, nanosec, &m)
        has_fix = self.fix.fresh(<int64_t>sec * NS + nanosec, self.max_age_ns)
        fix = &self.fix.buf[0] if has_fix else &self.no_fix[0]
        code = imu_1(&self.c, self.inp, flags, &m, fix, self.fix.flags if has_fix else 0,
                     has_fix, self.out, &missing, &detail, &notes)
        if code:
            return self.number_refused(code, I_SIZE, detail)
        self.missing = missing
        self.notes = notes | zero_q
        return C_OK

    cdef int decide_navsatfix(self, int32_t sec, uint32_t nanosec,
                              Py_ssize_t nf) noexcept nogil:
        # self.nav holds the numbers (NAVSATFIX_* layout); on C_OK self.out the rows of the
        # position-only Odometry, self.fix the fix (no velocity, F_NO_V).
        cdef Motion m
        cdef double fix[F_SIZE]
        cdef double ignored[F_SIZE]
        cdef double detail = 0.0
        cdef int code, k, flags = 0, ignored_flags = 0, field = -1
        cdef int64_t stamp_ns
        if nf == 0:
            return self.refuse(C_WRONG_FRAME_ID, FIELD_FRAME_ID, NULL, 0)
        code = self.stamp_refused(sec, nanosec)
        if code:
            return code
        self.gnss_status = <int>self.nav[N_STATUS] if finite_all(self.nav + N_STATUS, 1) \
            else STATUS_UNKNOWN_VALUE
        code = navsatfix_1(self.nav, self.h_min, self.h_max, self.c.R0, self.c.e2,
                           self.geoid, self.inp, fix, &flags, &field, &detail)
        if code == C_NON_FINITE:
            for k in range(N_SIZE):
                if not finite_all(self.nav + k, 1):
                    field = k
                    break
        if code:
            self.drop_field, self.drop_value, self.drop_p, self.drop_n = field, detail, NULL, 0
            return code
        self.motion.at_ready(sec, nanosec, &m)
        code = odometry_1(&self.c, self.inp, self.inp[O_POSE] != -1.0, False, &m, self.out,
                          ignored, &ignored_flags, &detail)
        if code:
            return self.number_refused(code, O_SIZE, detail)
        for k in range(3):
            not_provided_1(self.out + k * O_SIZE)
        stamp_ns = <int64_t>sec * NS + nanosec
        copy(fix, self.gnss_fix.buf, F_SIZE)
        self.gnss_fix.flags, self.gnss_fix.valid, self.gnss_fix.stamp_ns = flags, True, stamp_ns
        # An Odometry's fix within max_odom_age keeps its place: it has the velocity (and
        # the attitude's share of its covariance) that a NavSatFix has not.
        if not (self.fix.valid and not self.fix.flags & F_NO_V
                and self.fix.fresh(stamp_ns, self.max_age_ns)):
            copy(fix, self.fix.buf, F_SIZE)
            self.fix.flags, self.fix.valid, self.fix.stamp_ns = flags, True, stamp_ns
        return C_OK

    cdef int decide_any(self, int kind, int32_t sec, uint32_t nanosec, const char* frame,
                        Py_ssize_t nf, const char* child, Py_ssize_t nc) noexcept nogil:
        if kind == KIND_ODOMETRY:
            return self.decide_odometry(sec, nanosec, frame, nf, child, nc)
        if kind == KIND_IMU:
            return self.decide_imu(sec, nanosec, frame, nf)
        return self.decide_navsatfix(sec, nanosec, nf)

    cdef int decide_cdr(self, int kind, const unsigned char* p, Py_ssize_t n,
                        Header* hdr) noexcept nogil:
        # One message's CDR bytes read (its numbers, its stamp and strings into hdr) and
        # decided: C_OK, a reason code, or C_NEEDS_MOTION.
        cdef double* numbers = &self.nav[0] if kind == KIND_NAVSATFIX else &self.inp[0]
        cdef int code = read_message(kind, p, n, numbers, hdr)
        if code != CDR_OK:
            return self.refuse(code, -1, NULL, 0)
        return self.decide_any(kind, hdr.sec, hdr.nanosec, <const char*>p + hdr.frame_id,
                               hdr.frame_id_len, <const char*>p + hdr.child, hdr.child_len)

    cdef int settle(self, int code, int kind, int32_t sec, uint32_t nanosec,
                    const char* frame, Py_ssize_t nf, const char* child,
                    Py_ssize_t nc) except -1:
        # With the GIL: a decision that needed the GCRS node of a new minute made again
        # once the clock gave it, and a refused frame id kept as drop_text.
        if code == C_NEEDS_MOTION:
            self.motion.prepare(sec)
            code = self.decide_any(kind, sec, nanosec, frame, nf, child, nc)
        if code:
            self.drop_text = PyBytes_FromStringAndSize(self.drop_p, self.drop_n) \
                if self.drop_n else b''
        return code

    cdef int decide_raw(self, int kind, bytes raw, Header* hdr) except -1:
        cdef const unsigned char* p = <const unsigned char*>PyBytes_AS_STRING(raw)
        # Two statements: hdr is read once decide_cdr has written it.
        cdef int code = self.decide_cdr(kind, p, PyBytes_GET_SIZE(raw), hdr)
        return self.settle(code, kind, hdr.sec, hdr.nanosec, <const char*>p + hdr.frame_id,
                           hdr.frame_id_len, <const char*>p + hdr.child, hdr.child_len)

    # --- the outputs' bytes, and the counts -----------------------------------------------

    cdef bint has_output(self, int kind, int k) noexcept nogil:
        # Output k of the last converted message exists (an Imu's may lack a fix).
        return kind != KIND_IMU or not self.missing & (1 << self.rows[k])

    cdef Py_ssize_t output_size(self, int kind, int k, const unsigned char* p,
                                const Header* hdr) noexcept nogil:
        if kind == KIND_ODOMETRY:
            return message_size(KIND_ODOMETRY, self.frame_n[k], hdr.child_len)
        if kind == KIND_NAVSATFIX:   # position-only Odometry whose child is the receiver
            return message_size(KIND_ODOMETRY, self.frame_n[k], hdr.frame_id_len)
        # A sensor frame (REP 145) is kept as the bytes that came.
        return message_size(KIND_IMU, self.frame_n[k] if self.is_ecef(
            <const char*>p + hdr.frame_id, hdr.frame_id_len) else hdr.frame_id_len, 0)

    cdef void write_output(self, int kind, int k, const unsigned char* p, const Header* hdr,
                           unsigned char* buf) noexcept nogil:
        # Output k of the last converted message, output_size bytes, with the input's stamp.
        cdef const char* frame = self.frame_p[k]
        cdef Py_ssize_t frame_n = self.frame_n[k]
        if kind == KIND_IMU:
            if not self.is_ecef(<const char*>p + hdr.frame_id, hdr.frame_id_len):
                frame, frame_n = <const char*>p + hdr.frame_id, hdr.frame_id_len
            write_message(KIND_IMU, buf, hdr.sec, hdr.nanosec, frame, frame_n, NULL, 0,
                          self.out + self.rows[k] * I_SIZE)
        elif kind == KIND_ODOMETRY:
            write_message(KIND_ODOMETRY, buf, hdr.sec, hdr.nanosec, frame, frame_n,
                          <const char*>p + hdr.child, hdr.child_len,
                          self.out + self.rows[k] * O_SIZE)
        else:
            write_message(KIND_ODOMETRY, buf, hdr.sec, hdr.nanosec, frame, frame_n,
                          <const char*>p + hdr.frame_id, hdr.frame_id_len,
                          self.out + self.rows[k] * O_SIZE)

    cdef Py_ssize_t fix_size(self, const unsigned char* p, const Header* hdr) noexcept nogil:
        # The converted Odometry (self.inp, ECEF) as a NavSatFix framed by its child frame:
        # made, and its size; 0 where r has no geodetic position.
        if not odometry_navsatfix_1(self.inp, self.inp[O_POSE] != -1.0, self.c.R0, self.c.e2,
                                    self.geoid, self.nav):
            return 0
        return message_size(KIND_NAVSATFIX, hdr.child_len, 0)

    cdef void write_fix(self, const unsigned char* p, const Header* hdr,
                        unsigned char* buf) noexcept nogil:
        write_message(KIND_NAVSATFIX, buf, hdr.sec, hdr.nanosec, <const char*>p + hdr.child,
                      hdr.child_len, NULL, 0, self.nav)

    cdef void tally(self, int kind, int published, bint fix) noexcept nogil:
        # One message of `kind` received; published: the mask of its outputs published (by
        # output index; -1 dropped), fix: its NavSatFix `fix` too. An Imu's outputs skipped
        # and its notes are the last decision's.
        cdef int k
        cdef int64_t* received = self.counts.received
        cdef int64_t* published_n = self.counts.published
        cdef int64_t* skipped = self.counts.skipped
        cdef int64_t* noted = self.counts.noted
        received[kind] += 1
        if published < 0:
            return
        for k in range(self.n_out):
            if published & (1 << k):
                published_n[kind * 3 + self.rows[k]] += 1
        if fix:
            self.counts.fix_published = self.counts.fix_published + 1
        if kind == KIND_IMU:
            for k in range(3):
                if self.missing & (1 << k):
                    skipped[k] += 1
            for k in range(8):
                if self.notes & (1 << k):
                    noted[k] += 1

    # --- the Python face -----------------------------------------------------------------

    # --- TF: eci -> earth of each converted Odometry --------------------------------------

    cdef void fill_transform(self, TransformC* t) noexcept nogil:
        # TF's eci -> earth at the last decided Odometry's stamp: the ECI output's frame id
        # the parent, the ECEF frame id the child, zero translation, the rotation q_e^i of
        # the C_e^i its ECI output used (dcm2quat_1, w >= 0, as the outputs' orientations
        # are made; the identity before any Odometry). Only where ECI is an output.
        cdef double q[4]
        t.sec, t.nanosec = self.tf_sec, self.tf_nanosec
        t.parent, t.parent_len = self.frame_p[self.eci_k], self.frame_n[self.eci_k]
        t.child, t.child_len = self.ecef_p, self.ecef_n
        t.t[0], t.t[1], t.t[2] = 0.0, 0.0, 0.0
        dcm2quat_1(self.c_e_i, q)
        t.q[0], t.q[1], t.q[2], t.q[3] = q[0], q[1], q[2], q[3]

    cdef Py_ssize_t tf_size(self) noexcept nogil:
        # The bytes of /tf's TFMessage of the last Odometry (tf_out only).
        cdef TransformC t
        self.fill_transform(&t)
        return tf_message_size(&t, 1)

    cdef void write_tf(self, unsigned char* buf) noexcept nogil:
        cdef TransformC t
        self.fill_transform(&t)
        write_tf_message(buf, &t, 1)

    def tf(self, bint on):
        """With `on` (publish_tf), each converted Odometry has TF's eci -> earth: `tf_out`,
        where ECI is an output (no ECI output, no eci -> earth).
        """
        self.tf_out = on and self.eci_k >= 0

    def eci_transform(self):
        """The last decided Odometry's eci -> earth as (parent, child, sec, nanosec,
        translation, rotation (w, x, y, z)), as pipeline.Transform holds it: the values the
        data plane writes to /tf. ValueError without an ECI output.
        """
        cdef TransformC t
        if self.eci_k < 0:
            raise ValueError('Stream.eci_transform: ECI is not an output')
        self.fill_transform(&t)
        return (PyBytes_FromStringAndSize(t.parent, t.parent_len).decode(),
                PyBytes_FromStringAndSize(t.child, t.child_len).decode(), t.sec, t.nanosec,
                (t.t[0], t.t[1], t.t[2]), (t.q[0], t.q[1], t.q[2], t.q[3]))

    def tf_bytes(self):
        """The CDR bytes of /tf's TFMessage of the last decided Odometry, as the data plane
        writes them (tf_out only; ValueError otherwise).
        """
        if not self.tf_out:
            raise ValueError('Stream.tf_bytes: no TF (tf(True), with an ECI output)')
        out = PyBytes_FromStringAndSize(NULL, self.tf_size())
        self.write_tf(<unsigned char*>PyBytes_AS_STRING(out))
        return out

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
        code = self.settle(self.decide_odometry(sec, nanosec, frame_id, len(frame_id),
                                                child_frame_id, len(child_frame_id)),
                           KIND_ODOMETRY, sec, nanosec, frame_id, len(frame_id),
                           child_frame_id, len(child_frame_id))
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
        code = self.settle(self.decide_imu(sec, nanosec, frame_id, len(frame_id)), KIND_IMU,
                           sec, nanosec, frame_id, len(frame_id), NULL, 0)
        if code == C_OK:
            self.rows_out(I_SIZE, out)
        return code

    cdef tuple outputs_of(self, int kind, bytes raw, const Header* hdr):
        # Each output's CDR bytes (None where an Imu's lacks a fix), as the data plane
        # writes them.
        cdef const unsigned char* p = <const unsigned char*>PyBytes_AS_STRING(raw)
        cdef int k
        result = PyTuple_New(self.n_out)
        for k in range(self.n_out):
            if self.has_output(kind, k):
                item = PyBytes_FromStringAndSize(NULL, self.output_size(kind, k, p, hdr))
                self.write_output(kind, k, p, hdr, <unsigned char*>PyBytes_AS_STRING(item))
            else:
                item = None
            Py_INCREF(item)
            PyTuple_SET_ITEM(result, k, item)
        return result

    cdef int add(self, int kind, Fed fed) except -1:
        # One message of `kind` received; of its Fed (None: dropped) the outputs and fix
        # published.
        cdef int k, published = 0
        if fed is None:
            self.tally(kind, -1, False)
            return 0
        for k in range(min(self.n_out, len(fed.outputs))):
            if fed.outputs[k] is not None:
                published |= 1 << k
        self.tally(kind, published, fed.fix is not None)
        return 0

    def count(self, int kind, Fed fed=None):
        """Count this stream's last message, of `kind` (ODOMETRY, IMU, NAVSATFIX), decided
        with counted=False: received, and what its Fed (None: dropped) publishes.
        """
        if not KIND_ODOMETRY <= kind <= KIND_NAVSATFIX:
            raise ValueError(f'Stream.count: kind {kind} is not ODOMETRY, IMU or NAVSATFIX')
        self.add(kind, fed)

    cdef object decided(self, int kind, object result, object fix, bint counted):
        # A decision's Fed (or its code), counted if asked; an Imu's outputs without a fix
        # are its `skipped`.
        cdef Fed fed = None if type(result) is int else converted(<tuple>result, fix)
        cdef int k
        if fed is not None and kind == KIND_IMU and self.missing:
            fed.skipped = tuple([self.names[k] for k in range(self.n_out)
                                 if self.missing & (1 << self.rows[k])])
        if counted:
            self.add(kind, fed)
        return result if fed is None else fed

    cdef object bytes_of(self, int kind, data):
        # The message's outputs (a tuple), or its reason code.
        cdef bytes raw = _raw(data)
        cdef const unsigned char* p = <const unsigned char*>PyBytes_AS_STRING(raw)
        cdef Header hdr
        cdef Py_ssize_t size
        cdef int code = self.decide_raw(kind, raw, &hdr)
        if code:
            return code
        if kind == KIND_ODOMETRY and self.fix_out:
            size = self.fix_size(p, &hdr)
            if size:
                self.navsatfix_out = PyBytes_FromStringAndSize(NULL, size)
                self.write_fix(p, &hdr, <unsigned char*>PyBytes_AS_STRING(self.navsatfix_out))
            else:
                self.navsatfix_out = None
        return self.outputs_of(kind, raw, &hdr)

    def odometry(self, data, bint counted=True):
        """Decide one serialized Odometry: its Fed (the outputs' CDR bytes, and the fix's
        with fix output on), or the reason code.
        """
        result = self.bytes_of(KIND_ODOMETRY, data)
        return self.decided(KIND_ODOMETRY, result, self.navsatfix_out if self.fix_out
                            and type(result) is not int else None, counted)

    def imu(self, data, bint counted=True):
        """Decide one serialized Imu: its Fed (per output its CDR bytes, or None where it
        needs a fix and has none within max_odom_age: `missing`), or the reason code.
        """
        return self.decided(KIND_IMU, self.bytes_of(KIND_IMU, data), None, counted)

    # --- GNSS: NavSatFix in and out ------------------------------------------------------

    def gnss(self, double h_min, double h_max, bint fix_out, geoid=None):
        """Configure the NavSatFix rules: the height range (m) and the Odometry's NavSatFix.

        geoid: None (NavSatFix altitudes above the ellipsoid), or (grid, lat0, lon0, step),
        the grid (float32, C-contiguous, metres) of the geoid they are above (mean sea
        level), as _geoid.geoid_height_1 reads it.
        """
        cdef const float[:, ::1] grid
        if not h_min <= h_max:
            raise ValueError('Stream.gnss: the height range is empty')
        self.h_min, self.h_max, self.fix_out = h_min, h_max, fix_out
        self.navsatfix_out = None
        self.geoid, self.geoid_grid = NULL, None
        if geoid is not None:
            grid = geoid[0]
            self.geoid_grid = geoid[0]
            self.geo.grid = &grid[0, 0]
            self.geo.nlat, self.geo.nlon = grid.shape[0], grid.shape[1]
            self.geo.lat0, self.geo.lon0, self.geo.step = geoid[1], geoid[2], geoid[3]
            self.geoid = &self.geo

    def navsatfix_position(self):
        """(latitude, longitude, altitude) of the last decided NavSatFix, as it held them
        (degrees, degrees, metres above the ellipsoid, or mean sea level with a geoid).
        """
        return self.nav[N_LAT], self.nav[N_LON], self.nav[N_ALT]

    def navsatfix(self, data, bint counted=True):
        """Decide one serialized NavSatFix: its Fed (the outputs' position-only Odometry CDR
        bytes, child_frame_id the fix's frame id), or the reason code.
        """
        return self.decided(KIND_NAVSATFIX, self.bytes_of(KIND_NAVSATFIX, data), None,
                            counted)
