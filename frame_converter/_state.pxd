# cython: language_level=3
"""The declarations of _state.pyx's types, for the pipeline (_pipeline.pyx) to read."""

from libc.stdint cimport int64_t, uint32_t

from ._inertial cimport ClockNode, Motion
from ._layout cimport F_SIZE
from ._message cimport ConfigC


cdef class Config:
    cdef ConfigC c


cdef class Fix:
    cdef double buf[F_SIZE]
    cdef readonly int flags
    cdef readonly bint valid
    cdef readonly int64_t stamp_ns
    cdef object _part(self, int start, int size, int bit)
    cdef bint fresh(self, int64_t stamp_ns, int64_t max_age_ns) noexcept nogil


cdef class Counts:
    cdef int64_t received[3]
    # [kind * 3 + row]
    cdef int64_t published[9]
    cdef int64_t skipped[3]
    cdef int64_t noted[8]
    cdef readonly int64_t fix_published


cdef class EciMotion:
    cdef bint gcrs
    cdef double omega, era_rate
    cdef int64_t t0_sec, t0_ns
    cdef object clock
    cdef ClockNode node
    cdef int64_t node_sec
    cdef bint has_node
    cdef int at(self, int64_t sec, uint32_t nanosec, Motion* m) except -1
    cdef int prepare(self, int64_t sec) except -1
    cdef bint ready(self, int64_t sec) noexcept nogil
    cdef void at_ready(self, int64_t sec, uint32_t nanosec, Motion* m) noexcept nogil


cdef tuple quaternion_of(const double* c)
