# cython: language_level=3
"""XCDR1 (plain CDR) of nav_msgs/Odometry and sensor_msgs/Imu, straight to and from the core.

The serialized form rmw_fastrtps (and rclpy.serialization) uses: a 4-byte encapsulation
header (0x00 0x00 CDR big-endian or 0x00 0x01 CDR little-endian, then 2 option bytes), then
the fields in message order, each aligned to its own size relative to the payload start
(byte 4): int32 / uint32 to 4, float64 to 8; a string is its uint32 length, NUL included,
then its bytes and the NUL (OMG DDS-XTypes 1.3 section 7.4.3, XCDR version 1).

Every helper is inline, nogil and noexcept, and none allocates. A reader never reads a byte
at or past `size`, and writes `inp` only once the whole message is known to be valid; a
writer writes exactly odometry_size / imu_size bytes, little-endian, padding zero.

The buffers are the compiled core's, laid out in _layout.pxd, which both cimport.
"""

from libc.stdint cimport int32_t, uint32_t, uint64_t
from libc.string cimport memchr, memcpy, memset

cdef extern from *:
    """
    /* Static check of the host's byte order (GCC and Clang predefine these macros): the
       codec byte-swaps whatever differs from the host, and doubles must share the integers'
       order (true of every IEEE 754 platform ROS 2 supports; not of old mixed-endian ARM). */
    #if !defined(__BYTE_ORDER__) || !defined(__ORDER_LITTLE_ENDIAN__) \
        || (__BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__ && __BYTE_ORDER__ != __ORDER_BIG_ENDIAN__)
    #error "frame_converter._cdr: unknown host byte order"
    #endif
    #if defined(__FLOAT_WORD_ORDER__) && __FLOAT_WORD_ORDER__ != __BYTE_ORDER__
    #error "frame_converter._cdr: doubles and integers differ in byte order on this host"
    #endif
    #define FC_CDR_HOST_BIG_ENDIAN (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__)
    """
    const bint HOST_BIG_ENDIAN "FC_CDR_HOST_BIG_ENDIAN"
    uint32_t bswap32 "__builtin_bswap32"(uint32_t v) noexcept nogil
    uint64_t bswap64 "__builtin_bswap64"(uint64_t v) noexcept nogil


from ._layout cimport I_A, I_A_COV, I_Q, I_Q_COV, I_SIZE, I_W, I_W_COV, O_POSE, O_Q, O_R, \
    O_SIZE, O_TWIST, O_V, O_W


cdef enum:
    # Which message.
    KIND_ODOMETRY = 0
    KIND_IMU = 1

    # The encapsulation header's length; alignment is relative to the payload after it.
    PAYLOAD = 4
    # A string length (NUL included) above this is corrupt, not a frame id.
    MAX_STRING = 65536
    # Bytes a writer may append after the last field: rmw_fastrtps and rosbags append none
    # (both messages end on a float64, 4 mod 8 into the buffer), but CycloneDDS pads the
    # serialized size to 4 and DDS-XTypes lets a writer pad further (the options' low bits
    # count them): a few are tolerated, more is a wrong message.
    MAX_PADDING = 7

    # What a reader returns. Distinct from the core's reasons (_layout C_*, 0-5), so that a
    # fused call can return either.
    CDR_OK = 0
    CDR_TRUNCATED = 16           # a field would end past the buffer
    CDR_BAD_ENCAPSULATION = 17   # not 0x00 0x00 (CDR_BE) or 0x00 0x01 (CDR_LE)
    CDR_BAD_STRING = 18          # length 0 or > MAX_STRING, no NUL at the end, or a NUL inside
    CDR_OVERSIZED = 19           # more than MAX_PADDING bytes after the last field


ctypedef struct Header:
    # std_msgs/Header's stamp, and where the strings are in the input: the offset of the
    # first character and the length without the NUL. child: Odometry's child_frame_id
    # (0, 0 for an Imu).
    int32_t sec
    uint32_t nanosec
    Py_ssize_t frame_id
    Py_ssize_t frame_id_len
    Py_ssize_t child
    Py_ssize_t child_len


# --- bytes ----------------------------------------------------------------------------------

cdef inline uint32_t load_u32(const unsigned char* p, bint swap) noexcept nogil:
    cdef uint32_t v
    memcpy(&v, p, 4)
    return bswap32(v) if swap else v


cdef inline void copy_f64(void* dst, const void* src, int n, bint swap) noexcept nogil:
    # n doubles, each byte-swapped if asked, bit for bit (NaN payloads included): the bytes
    # move as integers, never as doubles.
    cdef uint64_t v
    cdef int k
    if not swap:
        memcpy(dst, src, 8 * n)
        return
    for k in range(n):
        memcpy(&v, <const unsigned char*>src + 8 * k, 8)
        v = bswap64(v)
        memcpy(<unsigned char*>dst + 8 * k, &v, 8)


cdef inline void store_u32(unsigned char* p, uint32_t v) noexcept nogil:
    if HOST_BIG_ENDIAN:
        v = bswap32(v)
    memcpy(p, &v, 4)


cdef inline unsigned char* move(bint read, bint swap, unsigned char* wire, double* buf,
                                int n) noexcept nogil:
    # n doubles between the message and the buffer (read: into buf), swapped if the
    # message's byte order is not the host's; returns the next message position. n is a
    # constant at each call site, so the copies compile to moves.
    if read:
        copy_f64(buf, wire, n, swap)
    else:
        copy_f64(wire, buf, n, swap)
    return wire + 8 * n


cdef inline void numbers(int kind, bint read, bint swap, unsigned char* wire,
                         double* buf) noexcept nogil:
    # The message's doubles, in the message's order, to or from the core's buffer: the
    # order is defined here once, for reading and writing (a reader's wire is const; it is
    # only written when not read). ROS quaternions are (x, y, z, w) and the core's
    # (w, x, y, z): conversions.py's quaternion_from_msg / quaternion_to_msg are the one
    # other place where that order is converted.
    if kind == KIND_ODOMETRY:
        wire = move(read, swap, wire, buf + O_R, 3)          # pose.pose.position
        wire = move(read, swap, wire, buf + O_Q + 1, 3)      # pose.pose.orientation x, y, z
        wire = move(read, swap, wire, buf + O_Q, 1)          # pose.pose.orientation w
        wire = move(read, swap, wire, buf + O_POSE, 36)      # pose.covariance
        wire = move(read, swap, wire, buf + O_V, 3)          # twist.twist.linear
        wire = move(read, swap, wire, buf + O_W, 3)          # twist.twist.angular
        move(read, swap, wire, buf + O_TWIST, 36)            # twist.covariance
    else:
        wire = move(read, swap, wire, buf + I_Q + 1, 3)      # orientation x, y, z
        wire = move(read, swap, wire, buf + I_Q, 1)          # orientation w
        wire = move(read, swap, wire, buf + I_Q_COV, 9)      # orientation_covariance
        wire = move(read, swap, wire, buf + I_W, 3)          # angular_velocity
        wire = move(read, swap, wire, buf + I_W_COV, 9)      # angular_velocity_covariance
        wire = move(read, swap, wire, buf + I_A, 3)          # linear_acceleration
        move(read, swap, wire, buf + I_A_COV, 9)             # linear_acceleration_covariance


cdef inline Py_ssize_t align(Py_ssize_t pos, Py_ssize_t a) noexcept nogil:
    # The first offset >= pos that is a multiple of a (a power of 2) from the payload start.
    return pos + ((PAYLOAD - pos) & (a - 1))


# --- reading --------------------------------------------------------------------------------

cdef inline int read_string(const unsigned char* data, Py_ssize_t size, bint swap,
                            Py_ssize_t* pos, Py_ssize_t* start,
                            Py_ssize_t* length) noexcept nogil:
    # A string at or after pos[0]: its characters' offset and count (without the NUL);
    # pos[0] moves past it. A length beyond the buffer but below MAX_STRING is a truncated
    # message (every prefix of a valid one gives that), one above MAX_STRING corrupt.
    cdef Py_ssize_t p = align(pos[0], 4)
    cdef Py_ssize_t n
    if size - p < 4:
        return CDR_TRUNCATED
    n = load_u32(data + p, swap)
    p += 4
    if n == 0 or n > MAX_STRING:
        return CDR_BAD_STRING
    if n > size - p:
        return CDR_TRUNCATED
    if data[p + n - 1] != 0 or memchr(data + p, 0, n - 1) != NULL:
        return CDR_BAD_STRING
    start[0] = p
    length[0] = n - 1
    pos[0] = p + n
    return CDR_OK


cdef inline int read_message(int kind, const unsigned char* data, Py_ssize_t size,
                             double* inp, Header* hdr) noexcept nogil:
    # The header, the strings, then the numbers (checked to be all there first); an input
    # shorter than 4 bytes is truncated unless its bytes already say it is not CDR.
    cdef Py_ssize_t pos, count
    cdef bint swap
    cdef int code
    if (size >= 1 and data[0] != 0) or (size >= 2 and data[1] > 1):
        return CDR_BAD_ENCAPSULATION
    if size < PAYLOAD + 8:
        return CDR_TRUNCATED
    # data[1]: 0 big-endian, 1 little-endian.
    swap = (data[1] == 0) != HOST_BIG_ENDIAN
    hdr.sec = <int32_t>load_u32(data + PAYLOAD, swap)
    hdr.nanosec = load_u32(data + PAYLOAD + 4, swap)
    pos = PAYLOAD + 8
    code = read_string(data, size, swap, &pos, &hdr.frame_id, &hdr.frame_id_len)
    if code != CDR_OK:
        return code
    hdr.child = 0
    hdr.child_len = 0
    if kind == KIND_ODOMETRY:
        code = read_string(data, size, swap, &pos, &hdr.child, &hdr.child_len)
        if code != CDR_OK:
            return code
    pos = align(pos, 8)
    count = 8 * (O_SIZE if kind == KIND_ODOMETRY else I_SIZE)
    if size - pos < count:
        return CDR_TRUNCATED
    if size - pos - count > MAX_PADDING:
        return CDR_OVERSIZED
    numbers(kind, True, swap, <unsigned char*>data + pos, inp)
    return CDR_OK


cdef inline int read_odometry(const unsigned char* data, Py_ssize_t size, double* inp,
                              Header* hdr) noexcept nogil:
    """Read a serialized nav_msgs/Odometry into inp (O_SIZE doubles); CDR_OK or why not.

    inp and hdr are unspecified unless CDR_OK; the strings are hdr's offsets into data.
    """
    return read_message(KIND_ODOMETRY, data, size, inp, hdr)


cdef inline int read_imu(const unsigned char* data, Py_ssize_t size, double* inp,
                         Header* hdr) noexcept nogil:
    """Read a serialized sensor_msgs/Imu into inp (I_SIZE doubles); CDR_OK or why not."""
    return read_message(KIND_IMU, data, size, inp, hdr)


# --- writing --------------------------------------------------------------------------------

cdef inline Py_ssize_t string_end(Py_ssize_t pos, Py_ssize_t length) noexcept nogil:
    # Where a string of `length` characters written at or after pos ends.
    return align(pos, 4) + 4 + length + 1


cdef inline Py_ssize_t message_size(int kind, Py_ssize_t frame_id_len,
                                    Py_ssize_t child_len) noexcept nogil:
    cdef Py_ssize_t pos = string_end(PAYLOAD + 8, frame_id_len)
    if kind == KIND_ODOMETRY:
        pos = string_end(pos, child_len)
        return align(pos, 8) + 8 * O_SIZE
    return align(pos, 8) + 8 * I_SIZE


cdef inline Py_ssize_t odometry_size(Py_ssize_t frame_id_len, Py_ssize_t child_len) noexcept nogil:
    """The bytes write_odometry writes (and serialize_message gives) for these strings."""
    return message_size(KIND_ODOMETRY, frame_id_len, child_len)


cdef inline Py_ssize_t imu_size(Py_ssize_t frame_id_len) noexcept nogil:
    """The bytes write_imu writes (and serialize_message gives)."""
    return message_size(KIND_IMU, frame_id_len, 0)


cdef inline void pad(unsigned char* out, Py_ssize_t pos, Py_ssize_t to) noexcept nogil:
    if to > pos:
        memset(out + pos, 0, to - pos)


cdef inline Py_ssize_t write_string(unsigned char* out, Py_ssize_t pos, const char* s,
                                    Py_ssize_t length) noexcept nogil:
    cdef Py_ssize_t p = align(pos, 4)
    pad(out, pos, p)
    store_u32(out + p, <uint32_t>(length + 1))
    if length > 0:
        memcpy(out + p + 4, s, length)
    out[p + 4 + length] = 0
    return p + 5 + length


cdef inline void write_message(int kind, unsigned char* out, int32_t sec, uint32_t nanosec,
                               const char* frame_id, Py_ssize_t frame_id_len,
                               const char* child, Py_ssize_t child_len,
                               const double* row) noexcept nogil:
    cdef Py_ssize_t pos, p
    out[0] = 0
    out[1] = 1                       # CDR_LE
    out[2] = 0
    out[3] = 0
    store_u32(out + PAYLOAD, <uint32_t>sec)
    store_u32(out + PAYLOAD + 4, nanosec)
    pos = write_string(out, PAYLOAD + 8, frame_id, frame_id_len)
    if kind == KIND_ODOMETRY:
        pos = write_string(out, pos, child, child_len)
    p = align(pos, 8)
    pad(out, pos, p)
    numbers(kind, False, HOST_BIG_ENDIAN, out + p, <double*>row)


cdef inline void write_odometry(unsigned char* out, int32_t sec, uint32_t nanosec,
                                const char* frame_id, Py_ssize_t frame_id_len,
                                const char* child, Py_ssize_t child_len,
                                const double* row) noexcept nogil:
    """Serialize an Odometry (row: O_SIZE doubles) into odometry_size(...) bytes at out.

    The strings are the characters without a NUL; neither may hold one, and each must be
    shorter than MAX_STRING for read_odometry to accept the result.
    """
    write_message(KIND_ODOMETRY, out, sec, nanosec, frame_id, frame_id_len, child, child_len,
                  row)


cdef inline void write_imu(unsigned char* out, int32_t sec, uint32_t nanosec,
                           const char* frame_id, Py_ssize_t frame_id_len,
                           const double* row) noexcept nogil:
    """Serialize an Imu (row: I_SIZE doubles) into imu_size(frame_id_len) bytes at out."""
    write_message(KIND_IMU, out, sec, nanosec, frame_id, frame_id_len, NULL, 0, row)
