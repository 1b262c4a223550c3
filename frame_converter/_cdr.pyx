# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""Python entry points of the XCDR1 codec (_cdr.pxd) for tests and Python callers.

The node's boundary (conversions.py) calls these: bytes in, (stamp, frame ids, the core's
buffer) out, and back; the inline readers and writers of _cdr.pxd are there for a compiled
caller too.
"""

from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_FromStringAndSize
from cpython.mem cimport PyMem_Free, PyMem_Malloc
from libc.stdint cimport int32_t, uint32_t

from ._layout cimport I_A, I_A_COV, I_Q, I_Q_COV, I_SIZE, I_W, I_W_COV, N_ALT, N_COV, \
    N_COV_TYPE, N_LAT, N_LON, N_SERVICE, N_SIZE, N_STATUS, O_POSE, O_Q, O_R, O_SIZE, O_TWIST, \
    O_V, O_W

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
# NavSatFix's row (_layout.pxd N_*): degrees, metres, square metres; status, service and
# covariance type as doubles. Apart from LAYOUT until the core exports the same names.
NAVSATFIX_LAYOUT = {'NAVSATFIX_STATUS': N_STATUS, 'NAVSATFIX_SERVICE': N_SERVICE,
                    'NAVSATFIX_LAT': N_LAT, 'NAVSATFIX_LON': N_LON, 'NAVSATFIX_ALT': N_ALT,
                    'NAVSATFIX_COV': N_COV, 'NAVSATFIX_COV_TYPE': N_COV_TYPE,
                    'NAVSATFIX_SIZE': N_SIZE}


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


def decode_navsatfix(const unsigned char[::1] data not None):
    """Read a serialized sensor_msgs/NavSatFix: (code, sec, nanosec, frame_id, numbers).

    The numbers in the NAVSATFIX_* layout: status.status, status.service and
    position_covariance_type as doubles of their integer values.
    """
    code, sec, nanosec, frame_id, _, out = _decode(KIND_NAVSATFIX, data, N_SIZE)
    return code, sec, nanosec, frame_id, out


cdef Py_ssize_t _checked(bytes s) except -1:
    # A string the reader accepts back: no NUL inside, length field within MAX_STRING.
    if len(s) + 1 > MAX_STRING or b'\0' in s:
        raise ValueError(f'a CDR frame id holds no NUL and is under {MAX_STRING} bytes')
    return len(s)


cdef bytes _encode(str caller, int kind, int32_t sec, uint32_t nanosec, bytes frame_id,
                   bytes child_frame_id, const double[::1] row, Py_ssize_t n_doubles):
    # The stamp, frame ids and row may come from a message of another kind: the writer
    # reads nothing of the input message.
    if row.shape[0] != n_doubles:
        raise ValueError(f'{caller}: {n_doubles} numbers, not {row.shape[0]}')
    cdef Py_ssize_t nf = _checked(frame_id), nc = _checked(child_frame_id)
    cdef const char* f = frame_id
    cdef const char* c = child_frame_id
    cdef int unrepresentable
    out = PyBytes_FromStringAndSize(NULL, message_size(kind, nf, nc))
    cdef unsigned char* o = <unsigned char*>PyBytes_AS_STRING(out)
    with nogil:
        unrepresentable = write_message(kind, o, sec, nanosec, f, nf, c, nc, &row[0])
    if unrepresentable:
        raise ValueError(f'{caller}: {unrepresentable} integer field(s) out of their type '
                         '(status int8, service uint16, covariance type uint8), fractional '
                         'or NaN')
    return out


def encode_odometry(int32_t sec, uint32_t nanosec, bytes frame_id not None,
                    bytes child_frame_id not None, const double[::1] row not None):
    """Serialize an Odometry (CDR_LE) of a stamp, frame ids and numbers (ODOM_* layout).

    The bytes equal rclpy.serialization.serialize_message of the same message.
    """
    return _encode('encode_odometry', KIND_ODOMETRY, sec, nanosec, frame_id, child_frame_id,
                   row, O_SIZE)


def encode_imu(int32_t sec, uint32_t nanosec, bytes frame_id not None,
               const double[::1] row not None):
    """Serialize an Imu (CDR_LE) of a stamp, a frame id and numbers (IMU_* layout)."""
    return _encode('encode_imu', KIND_IMU, sec, nanosec, frame_id, b'', row, I_SIZE)


def encode_navsatfix(int32_t sec, uint32_t nanosec, bytes frame_id not None,
                     const double[::1] row not None):
    """Serialize a NavSatFix (CDR_LE) of a stamp, a frame id and numbers (NAVSATFIX_*).

    Raises ValueError unless status, service and covariance type are integers their fields
    hold (int8, uint16, uint8).
    """
    return _encode('encode_navsatfix', KIND_NAVSATFIX, sec, nanosec, frame_id, b'', row,
                   N_SIZE)


def encode_tf(transforms not None):
    """Serialize the tf2_msgs/TFMessage (CDR_LE) of a sequence of transforms.

    Each with parent, child (str, UTF-8, NUL-free), sec, nanosec, translation (x, y, z)
    and rotation (the core's (w, x, y, z)), as pipeline.Transform: write_tf_message's
    bytes, the node's data plane's. The same message, in as many bytes, as rclpy's
    serialize_message writes (its padding bytes are left unset; these are zero).
    """
    cdef Py_ssize_t n = len(transforms), k
    cdef TransformC* ts = <TransformC*>PyMem_Malloc(max(n, 1) * sizeof(TransformC))
    cdef bytes parent, child
    if ts == NULL:
        raise MemoryError()
    keep = []   # the frame ids' bytes, alive while ts points into them
    try:
        for k in range(n):
            t = transforms[k]
            parent, child = t.parent.encode(), t.child.encode()
            keep += [parent, child]
            ts[k].parent, ts[k].parent_len = parent, _checked(parent)
            ts[k].child, ts[k].child_len = child, _checked(child)
            ts[k].sec, ts[k].nanosec = t.sec, t.nanosec
            ts[k].t[0], ts[k].t[1], ts[k].t[2] = t.translation
            ts[k].q[0], ts[k].q[1], ts[k].q[2], ts[k].q[3] = t.rotation
        out = PyBytes_FromStringAndSize(NULL, tf_message_size(ts, n))
        write_tf_message(<unsigned char*>PyBytes_AS_STRING(out), ts, n)
    finally:
        PyMem_Free(ts)
    return out
