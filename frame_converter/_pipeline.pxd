# cython: language_level=3
"""The declarations of _pipeline.pyx's Stream and Fed, for the node's data plane (_plane.pyx).

The decision of a message's CDR bytes is compiled and needs no interpreter (`decide_cdr`,
`write_output`, `write_fix`, `tally`): the data plane calls it with the GIL released, and
the Python face (`Stream.odometry`, `imu`, `navsatfix`) calls the same code with it held.
"""

from libc.stdint cimport int32_t, int64_t, uint32_t

from ._cdr cimport Header, TransformC
from ._geoid cimport Geoid
from ._layout cimport F_SIZE, N_SIZE, O_SIZE
from ._message cimport ConfigC
from ._state cimport Counts, EciMotion, Fix


cdef enum:
    # Not a reason: the decision needs the GCRS node of a new minute, which the clock
    # (Python) computes; the caller prepares the motion with the GIL and decides again.
    C_NEEDS_MOTION = 64


cdef class Fed:
    cdef public tuple outputs
    cdef public object dropped
    cdef public tuple skipped
    cdef public tuple waiting
    cdef public object origin
    cdef public object refused_origin
    cdef public object fix
    cdef public tuple tf
    cdef public tuple tf_static


cdef class Stream:
    cdef ConfigC c
    cdef bytes ecef
    cdef const char* ecef_p
    cdef Py_ssize_t ecef_n
    cdef tuple frames
    cdef tuple names
    cdef const char* frame_p[3]
    cdef Py_ssize_t frame_n[3]
    cdef int rows[3]
    cdef readonly int n_out
    cdef int64_t max_age_ns
    cdef EciMotion motion
    cdef readonly Fix fix
    cdef readonly Counts counts
    # The last NavSatFix's own fix, whether or not it took the shared fix's place.
    cdef readonly Fix gnss_fix
    cdef double inp[O_SIZE]
    cdef double out[3 * O_SIZE]
    cdef double no_fix[F_SIZE]
    cdef readonly int missing
    cdef readonly int notes
    cdef readonly int drop_field
    cdef readonly double drop_value
    cdef readonly bytes drop_text
    # Where the refused frame id is while the message is (drop_text is made of it).
    cdef const char* drop_p
    cdef Py_ssize_t drop_n
    # GNSS (gnss()): the NavSatFix height range, m; whether each Odometry gives a NavSatFix
    # (`navsatfix_out`, its bytes, None where r has no geodetic position); the last
    # NavSatFix's status.status.
    cdef double h_min, h_max
    # With altitude_reference msl: the geoid the NavSatFix altitudes are above (`geo`,
    # over the grid `geoid_grid` holds), else NULL.
    cdef Geoid geo
    cdef const Geoid* geoid
    cdef object geoid_grid
    cdef readonly bint fix_out
    cdef readonly object navsatfix_out
    cdef readonly int gnss_status
    cdef double nav[N_SIZE]
    cdef double c_e_i[9]
    # TF (tf()): whether each converted Odometry has its eci -> earth (publish_tf, with
    # ECI an output: eci_k its index), and the last decided Odometry's stamp.
    cdef readonly bint tf_out
    cdef int eci_k
    cdef int32_t tf_sec
    cdef uint32_t tf_nanosec

    cdef int refuse(self, int code, int field, const char* text, Py_ssize_t n) noexcept nogil
    cdef int number_refused(self, int code, int size, double detail) noexcept nogil
    cdef bint is_ecef(self, const char* frame, Py_ssize_t n) noexcept nogil
    cdef int stamp_refused(self, int32_t sec, uint32_t nanosec) noexcept nogil
    cdef int decide_odometry(self, int32_t sec, uint32_t nanosec, const char* frame,
                             Py_ssize_t nf, const char* child, Py_ssize_t nc) noexcept nogil
    cdef int decide_imu(self, int32_t sec, uint32_t nanosec, const char* frame,
                        Py_ssize_t nf) noexcept nogil
    cdef int decide_navsatfix(self, int32_t sec, uint32_t nanosec,
                              Py_ssize_t nf) noexcept nogil
    cdef int decide_any(self, int kind, int32_t sec, uint32_t nanosec, const char* frame,
                        Py_ssize_t nf, const char* child, Py_ssize_t nc) noexcept nogil
    cdef int decide_cdr(self, int kind, const unsigned char* p, Py_ssize_t n,
                        Header* hdr) noexcept nogil
    cdef int settle(self, int code, int kind, int32_t sec, uint32_t nanosec,
                    const char* frame, Py_ssize_t nf, const char* child,
                    Py_ssize_t nc) except -1
    cdef int decide_raw(self, int kind, bytes raw, Header* hdr) except -1
    cdef bint has_output(self, int kind, int k) noexcept nogil
    cdef Py_ssize_t output_size(self, int kind, int k, const unsigned char* p,
                                const Header* hdr) noexcept nogil
    cdef void write_output(self, int kind, int k, const unsigned char* p, const Header* hdr,
                           unsigned char* buf) noexcept nogil
    cdef Py_ssize_t fix_size(self, const unsigned char* p, const Header* hdr) noexcept nogil
    cdef void write_fix(self, const unsigned char* p, const Header* hdr,
                        unsigned char* buf) noexcept nogil
    cdef void tally(self, int kind, int published, bint fix) noexcept nogil
    cdef void fill_transform(self, TransformC* t) noexcept nogil
    cdef Py_ssize_t tf_size(self) noexcept nogil
    cdef void write_tf(self, unsigned char* buf) noexcept nogil
    cdef int rows_out(self, int size, double[:, ::1] out) except -1
    cdef tuple outputs_of(self, int kind, bytes raw, const Header* hdr)
    cdef int add(self, int kind, Fed fed) except -1
    cdef object decided(self, int kind, object result, object fix, bint counted)
    cdef object bytes_of(self, int kind, data)
