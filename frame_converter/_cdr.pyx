# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""Python entry points of the XCDR1 codec (_cdr.pxd) for tests and Python callers.

The node's boundary (conversions.py) calls these: bytes in, (stamp, frame ids, the core's
buffer) out, and back; the inline readers and writers of _cdr.pxd are there for a compiled
caller too.
"""

from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_FromStringAndSize

import numpy as np

# Reader results.
OK, TRUNCATED, BAD_ENCAPSULATION, BAD_STRING, OVERSIZED = \
    CDR_OK, CDR_TRUNCATED, CDR_BAD_ENCAPSULATION, CDR_BAD_STRING, CDR_OVERSIZED
# Limits of the reader: the longest string length field (NUL included), the bytes allowed
# after the last field.
STRING_LIMIT, PADDING_LIMIT = MAX_STRING, MAX_PADDING
# The buffer layout the codec uses (_layout.pxd, shared with the core; test_cdr.py checks).
LAYOUT = {'ODOM_R': O_R, 'ODOM_Q': O_Q, 'ODOM_V': O_V, 'ODOM_W': O_W,
          'ODOM_POSE_COV': O_POSE, 'ODOM_TWIST_COV': O_TWIST, 'ODOM_SIZE': O_SIZE,
          'IMU_Q': I_Q, 'IMU_W': I_W, 'IMU_A': I_A, 'IMU_Q_COV': I_Q_COV,
          'IMU_W_COV': I_W_COV, 'IMU_A_COV': I_A_COV, 'IMU_SIZE': I_SIZE}


cdef tuple _decode(int kind, const unsigned char[::1] data, Py_ssize_t n_doubles):
    cdef Header hdr
    cdef int code
    cdef Py_ssize_t size = data.shape[0]
    cdef const unsigned char* p = &data[0] if size else NULL
    out = np.full(n_doubles, np.nan)
    cdef double[::1] buf = out
    with nogil:
        code = read_message(kind, p, size, &buf[0], &hdr)
    if code != CDR_OK:
        return code, 0, 0, b'', b'', out
    frame_id = PyBytes_FromStringAndSize(<const char*>p + hdr.frame_id, hdr.frame_id_len)
    child = PyBytes_FromStringAndSize(<const char*>p + hdr.child, hdr.child_len)
    return code, hdr.sec, hdr.nanosec, frame_id, child, out


def decode_odometry(const unsigned char[::1] data not None):
    """Read a serialized nav_msgs/Odometry (CDR, either byte order).

    Returns (code, sec, nanosec, frame_id, child_frame_id, numbers): code OK or why the
    bytes are refused (then the rest is zero, empty and NaN); the numbers in the core's
    ODOM_* layout (quaternion (w, x, y, z)), frame ids as bytes.
    """
    return _decode(KIND_ODOMETRY, data, O_SIZE)


def decode_imu(const unsigned char[::1] data not None):
    """Read a serialized sensor_msgs/Imu: (code, sec, nanosec, frame_id, numbers (IMU_*))."""
    code, sec, nanosec, frame_id, _, out = _decode(KIND_IMU, data, I_SIZE)
    return code, sec, nanosec, frame_id, out


cdef Py_ssize_t _checked(bytes s) except -1:
    # A string the reader accepts back: no NUL inside, length field within MAX_STRING.
    if len(s) + 1 > MAX_STRING or b'\0' in s:
        raise ValueError(f'a CDR frame id holds no NUL and is under {MAX_STRING} bytes')
    return len(s)


def encode_odometry(int32_t sec, uint32_t nanosec, bytes frame_id not None,
                    bytes child_frame_id not None, const double[::1] row not None):
    """Serialize an Odometry (CDR_LE) of a stamp, frame ids and numbers (ODOM_* layout).

    The bytes equal rclpy.serialization.serialize_message of the same message.
    """
    if row.shape[0] != O_SIZE:
        raise ValueError(f'encode_odometry: {O_SIZE} numbers, not {row.shape[0]}')
    cdef Py_ssize_t nf = _checked(frame_id), nc = _checked(child_frame_id)
    cdef const char* f = frame_id
    cdef const char* c = child_frame_id
    out = PyBytes_FromStringAndSize(NULL, odometry_size(nf, nc))
    cdef unsigned char* o = <unsigned char*>PyBytes_AS_STRING(out)
    with nogil:
        write_odometry(o, sec, nanosec, f, nf, c, nc, &row[0])
    return out


def encode_imu(int32_t sec, uint32_t nanosec, bytes frame_id not None,
               const double[::1] row not None):
    """Serialize an Imu (CDR_LE) of a stamp, a frame id and numbers (IMU_* layout)."""
    if row.shape[0] != I_SIZE:
        raise ValueError(f'encode_imu: {I_SIZE} numbers, not {row.shape[0]}')
    cdef Py_ssize_t nf = _checked(frame_id)
    cdef const char* f = frame_id
    out = PyBytes_FromStringAndSize(NULL, imu_size(nf))
    cdef unsigned char* o = <unsigned char*>PyBytes_AS_STRING(out)
    with nogil:
        write_imu(o, sec, nanosec, f, nf, &row[0])
    return out
