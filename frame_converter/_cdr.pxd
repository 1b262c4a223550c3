# cython: language_level=3
"""XCDR1 (plain CDR) of nav_msgs/Odometry, sensor_msgs/Imu and sensor_msgs/NavSatFix.

Straight to and from the core's buffers. The serialized form rmw_fastrtps (and
rclpy.serialization) uses: a 4-byte encapsulation header (0x00 0x00 CDR big-endian or
0x00 0x01 CDR little-endian, then 2 option bytes), then the fields in message order, each
aligned to its own size relative to the payload start (byte 4): int8 / uint8 to 1, uint16
to 2, int32 / uint32 to 4, float64 to 8; a string is its uint32 length, NUL included, then
its bytes and the NUL (OMG DDS-XTypes 1.3 section 7.4.3, XCDR version 1).

Every helper is inline, nogil and noexcept, and none allocates. A reader never reads a byte
at or past `size`, and writes `inp` only once the whole message is known to be valid; a
writer writes exactly message_size(...) bytes, little-endian, padding zero. What is
specific to a kind is its strings (Odometry's child_frame_id) and its row of fields in
`fields`, one table for measuring, reading and writing.

The buffers are the compiled core's, laid out in _layout.pxd, which both cimport.
"""

from libc.stdint cimport int8_t, int32_t, uint16_t, uint32_t, uint64_t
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
    uint16_t bswap16 "__builtin_bswap16"(uint16_t v) noexcept nogil
    uint32_t bswap32 "__builtin_bswap32"(uint32_t v) noexcept nogil
    uint64_t bswap64 "__builtin_bswap64"(uint64_t v) noexcept nogil


from ._layout cimport I_A, I_A_COV, I_Q, I_Q_COV, I_W, I_W_COV, N_ALT, N_COV, N_COV_TYPE, \
    N_LAT, N_LON, N_SERVICE, N_STATUS, O_POSE, O_Q, O_R, O_TWIST, O_V, O_W


cdef enum:
    # Which message.
    KIND_ODOMETRY = 0
    KIND_IMU = 1
    KIND_NAVSATFIX = 2

    # The encapsulation header's length; alignment is relative to the payload after it.
    PAYLOAD = 4
    # A string length (NUL included) above this is corrupt, not a frame id.
    MAX_STRING = 65536
    # Bytes a writer may append after the last field: rmw_fastrtps and rosbags append none,
    # but CycloneDDS pads the serialized size to 4 (a NavSatFix ends on a uint8) and
    # DDS-XTypes lets a writer pad further (the options' low bits count them): a few are
    # tolerated, more is a wrong message.
    MAX_PADDING = 7

    # What `fields` does with a kind's row: only find where it ends, or also move it.
    MEASURE = 0
    READ = 1
    WRITE = 2

    # A field's type on the wire; each aligns to its width.
    WIRE_F64 = 0
    WIRE_I8 = 1
    WIRE_U8 = 2
    WIRE_U16 = 3

    # What a reader returns. Distinct from the core's reasons (_layout C_*, 0-5; _core adds 6-7), so that a
    # fused call can return either.
    CDR_OK = 0
    CDR_TRUNCATED = 16           # a field would end past the buffer
    CDR_BAD_ENCAPSULATION = 17   # not 0x00 0x00 (CDR_BE) or 0x00 0x01 (CDR_LE)
    CDR_BAD_STRING = 18          # length 0 or > MAX_STRING, no NUL at the end, or a NUL inside
    CDR_OVERSIZED = 19           # more than MAX_PADDING bytes after the last field


ctypedef struct Header:
    # std_msgs/Header's stamp, and where the strings are in the input: the offset of the
    # first character and the length without the NUL. child: Odometry's child_frame_id
    # (0, 0 for the other kinds).
    int32_t sec
    uint32_t nanosec
    Py_ssize_t frame_id
    Py_ssize_t frame_id_len
    Py_ssize_t child
    Py_ssize_t child_len


# --- bytes ----------------------------------------------------------------------------------

cdef inline uint16_t load_u16(const unsigned char* p, bint swap) noexcept nogil:
    cdef uint16_t v
    memcpy(&v, p, 2)
    return bswap16(v) if swap else v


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


cdef inline Py_ssize_t align(Py_ssize_t pos, Py_ssize_t a) noexcept nogil:
    # The first offset >= pos that is a multiple of a (a power of 2) from the payload start.
    return pos + ((PAYLOAD - pos) & (a - 1))


cdef inline void pad(unsigned char* out, Py_ssize_t pos, Py_ssize_t to) noexcept nogil:
    if to > pos:
        memset(out + pos, 0, to - pos)


ctypedef struct Cursor:
    # Where `fields` is in a message (wire + pos, pos from the message's first byte), the
    # alignment pos is known to have (the last field's width: a run of doubles needs no
    # alignment after the first), what it does (MEASURE, READ or WRITE), whether the
    # message's byte order is not the host's, the row it reads into or writes from, and
    # (WRITE) the integer fields whose row value their type cannot hold.
    int mode
    bint swap
    unsigned char* wire
    Py_ssize_t pos
    int aligned
    double* row
    int unrepresentable


cdef inline void integer(Cursor* c, Py_ssize_t p, int at, int wire_type) noexcept nogil:
    # One integer field between the message and a double of the row: exact both ways for a
    # value the type holds; a value it does not hold (fractional, out of range, NaN) is
    # written as the type's minimum and counted. For NavSatFix's fields that minimum is the
    # safe reading: status -128 is below STATUS_NO_FIX, service 0 none, covariance type 0
    # COVARIANCE_TYPE_UNKNOWN.
    cdef double v, lo, hi
    cdef uint16_t u
    if c.mode == READ:
        if wire_type == WIRE_I8:
            c.row[at] = <int8_t>c.wire[p]
        elif wire_type == WIRE_U8:
            c.row[at] = c.wire[p]
        else:
            c.row[at] = load_u16(c.wire + p, c.swap)
        return
    lo = -128.0 if wire_type == WIRE_I8 else 0.0
    hi = 127.0 if wire_type == WIRE_I8 else (255.0 if wire_type == WIRE_U8 else 65535.0)
    v = c.row[at]
    if not (lo <= v <= hi and v == <double><int>v):
        v = lo
        c.unrepresentable += 1
    if wire_type == WIRE_U16:
        u = <uint16_t><int>v
        u = bswap16(u) if c.swap else u
        memcpy(c.wire + p, &u, 2)
    else:
        c.wire[p] = <unsigned char><int8_t><int>v if wire_type == WIRE_I8 else \
            <unsigned char><int>v


cdef inline void field(Cursor* c, int at, int n, int wire_type) noexcept nogil:
    # n fields of one type at c.pos, aligned (padding written zero), to or from row[at...];
    # c.pos moves past them. n is a constant at each call site, so the copies compile to
    # moves; the row and the wire are only touched when not measuring.
    cdef int width = 8 if wire_type == WIRE_F64 else (2 if wire_type == WIRE_U16 else 1)
    # c.aligned is a constant once inlined, so known alignments compile away.
    cdef Py_ssize_t p = align(c.pos, width) if width > c.aligned else c.pos
    cdef int k
    c.aligned = width
    if c.mode == WRITE:
        pad(c.wire, c.pos, p)
    c.pos = p + width * n
    if c.mode == MEASURE:
        return
    if wire_type == WIRE_F64:
        if c.mode == READ:
            copy_f64(c.row + at, c.wire + p, n, c.swap)
        else:
            copy_f64(c.wire + p, c.row + at, n, c.swap)
        return
    for k in range(n):
        integer(c, p + width * k, at + k, wire_type)


cdef inline Py_ssize_t fields(int kind, int mode, bint swap, unsigned char* wire,
                              Py_ssize_t pos, double* row, int* unrepresentable) noexcept nogil:
    # A kind's fields after its strings (from pos), in the message's order, to or from the
    # core's row: the order, types and alignment are defined here once, for measuring,
    # reading and writing (a reader's wire is const; it is only written when WRITE). Returns
    # where the fields end. ROS quaternions are (x, y, z, w) and the core's (w, x, y, z):
    # conversions.py's quaternion_from_msg / quaternion_to_msg are the one other place where
    # that order is converted.
    cdef Cursor c
    c.mode = mode
    c.swap = swap
    c.wire = wire
    c.pos = pos
    c.aligned = 1
    c.row = row
    c.unrepresentable = 0
    if kind == KIND_ODOMETRY:
        field(&c, O_R, 3, WIRE_F64)              # pose.pose.position
        field(&c, O_Q + 1, 3, WIRE_F64)          # pose.pose.orientation x, y, z
        field(&c, O_Q, 1, WIRE_F64)              # pose.pose.orientation w
        field(&c, O_POSE, 36, WIRE_F64)          # pose.covariance
        field(&c, O_V, 3, WIRE_F64)              # twist.twist.linear
        field(&c, O_W, 3, WIRE_F64)              # twist.twist.angular
        field(&c, O_TWIST, 36, WIRE_F64)         # twist.covariance
    elif kind == KIND_IMU:
        field(&c, I_Q + 1, 3, WIRE_F64)          # orientation x, y, z
        field(&c, I_Q, 1, WIRE_F64)              # orientation w
        field(&c, I_Q_COV, 9, WIRE_F64)          # orientation_covariance
        field(&c, I_W, 3, WIRE_F64)              # angular_velocity
        field(&c, I_W_COV, 9, WIRE_F64)          # angular_velocity_covariance
        field(&c, I_A, 3, WIRE_F64)              # linear_acceleration
        field(&c, I_A_COV, 9, WIRE_F64)          # linear_acceleration_covariance
    else:
        field(&c, N_STATUS, 1, WIRE_I8)          # status.status
        field(&c, N_SERVICE, 1, WIRE_U16)        # status.service
        field(&c, N_LAT, 1, WIRE_F64)            # latitude
        field(&c, N_LON, 1, WIRE_F64)            # longitude
        field(&c, N_ALT, 1, WIRE_F64)            # altitude
        field(&c, N_COV, 9, WIRE_F64)            # position_covariance
        field(&c, N_COV_TYPE, 1, WIRE_U8)        # position_covariance_type
    if unrepresentable != NULL:
        unrepresentable[0] = c.unrepresentable
    return c.pos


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
    cdef Py_ssize_t pos, end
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
    end = fields(kind, MEASURE, swap, NULL, pos, NULL, NULL)
    if size < end:
        return CDR_TRUNCATED
    if size - end > MAX_PADDING:
        return CDR_OVERSIZED
    fields(kind, READ, swap, <unsigned char*>data, pos, inp, NULL)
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


cdef inline int read_navsatfix(const unsigned char* data, Py_ssize_t size, double* inp,
                               Header* hdr) noexcept nogil:
    """Read a serialized sensor_msgs/NavSatFix into inp (N_SIZE doubles); CDR_OK or why not."""
    return read_message(KIND_NAVSATFIX, data, size, inp, hdr)


# --- writing --------------------------------------------------------------------------------

cdef inline Py_ssize_t string_end(Py_ssize_t pos, Py_ssize_t length) noexcept nogil:
    # Where a string of `length` characters written at or after pos ends.
    return align(pos, 4) + 4 + length + 1


cdef inline Py_ssize_t message_size(int kind, Py_ssize_t frame_id_len,
                                    Py_ssize_t child_len) noexcept nogil:
    # The bytes write_message writes for a kind and these strings (child_len: Odometry's).
    cdef Py_ssize_t pos = string_end(PAYLOAD + 8, frame_id_len)
    if kind == KIND_ODOMETRY:
        pos = string_end(pos, child_len)
    return fields(kind, MEASURE, False, NULL, pos, NULL, NULL)


cdef inline Py_ssize_t odometry_size(Py_ssize_t frame_id_len, Py_ssize_t child_len) noexcept nogil:
    """The bytes write_odometry writes (and serialize_message gives) for these strings."""
    return message_size(KIND_ODOMETRY, frame_id_len, child_len)


cdef inline Py_ssize_t imu_size(Py_ssize_t frame_id_len) noexcept nogil:
    """The bytes write_imu writes (and serialize_message gives)."""
    return message_size(KIND_IMU, frame_id_len, 0)


cdef inline Py_ssize_t navsatfix_size(Py_ssize_t frame_id_len) noexcept nogil:
    """The bytes write_navsatfix writes (and serialize_message gives)."""
    return message_size(KIND_NAVSATFIX, frame_id_len, 0)


cdef inline Py_ssize_t write_string(unsigned char* out, Py_ssize_t pos, const char* s,
                                    Py_ssize_t length) noexcept nogil:
    cdef Py_ssize_t p = align(pos, 4)
    pad(out, pos, p)
    store_u32(out + p, <uint32_t>(length + 1))
    if length > 0:
        memcpy(out + p + 4, s, length)
    out[p + 4 + length] = 0
    return p + 5 + length


cdef inline int write_message(int kind, unsigned char* out, int32_t sec, uint32_t nanosec,
                              const char* frame_id, Py_ssize_t frame_id_len,
                              const char* child, Py_ssize_t child_len,
                              const double* row) noexcept nogil:
    # A message of `kind` from a stamp, frame ids and a row, whatever kind they were read
    # from (a NavSatFix's stamp and frame id into an Odometry, and back). child is only
    # written for an Odometry. Returns the count of row values an integer field could not
    # hold (each written as its type's minimum; see `integer`): 0 for Odometry and Imu.
    cdef Py_ssize_t pos
    cdef int unrepresentable
    out[0] = 0
    out[1] = 1                       # CDR_LE
    out[2] = 0
    out[3] = 0
    store_u32(out + PAYLOAD, <uint32_t>sec)
    store_u32(out + PAYLOAD + 4, nanosec)
    pos = write_string(out, PAYLOAD + 8, frame_id, frame_id_len)
    if kind == KIND_ODOMETRY:
        pos = write_string(out, pos, child, child_len)
    fields(kind, WRITE, HOST_BIG_ENDIAN, out, pos, <double*>row, &unrepresentable)
    return unrepresentable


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


cdef inline int write_navsatfix(unsigned char* out, int32_t sec, uint32_t nanosec,
                                const char* frame_id, Py_ssize_t frame_id_len,
                                const double* row) noexcept nogil:
    """Serialize a NavSatFix (row: N_SIZE doubles) into navsatfix_size(frame_id_len) bytes.

    Returns how many of row's status, service and covariance type their integer type could
    not hold (fractional, out of range or NaN); each of those is written as the type's
    minimum (status -128, service 0, COVARIANCE_TYPE_UNKNOWN).
    """
    return write_message(KIND_NAVSATFIX, out, sec, nanosec, frame_id, frame_id_len, NULL, 0,
                         row)


# --- tf2_msgs/TFMessage ---------------------------------------------------------------------

ctypedef struct TransformC:
    # One geometry_msgs/TransformStamped, parent -> child at a stamp as tf2 means it: the
    # child's origin (t, m) and axes (q = q_child^parent, the core's (w, x, y, z); written
    # x, y, z, w) in the parent. The frame ids are characters without a NUL (not owned).
    int32_t sec
    uint32_t nanosec
    const char* parent
    Py_ssize_t parent_len
    const char* child
    Py_ssize_t child_len
    double t[3]
    double q[4]


cdef inline Py_ssize_t tf_message_size(const TransformC* ts, Py_ssize_t n) noexcept nogil:
    # The bytes write_tf_message writes (and serialize_message gives) for n transforms: the
    # sequence length, then per TransformStamped its stamp, frame_id, child_frame_id and
    # seven float64 (translation, rotation x, y, z, w), aligned as `field` aligns them.
    cdef Py_ssize_t pos = PAYLOAD + 4, k
    for k in range(n):
        pos = align(pos, 4) + 8
        pos = string_end(pos, ts[k].parent_len)
        pos = string_end(pos, ts[k].child_len)
        pos = align(pos, 8) + 56
    return pos


cdef inline void write_tf_message(unsigned char* out, const TransformC* ts,
                                  Py_ssize_t n) noexcept nogil:
    # A TFMessage of n transforms into tf_message_size(ts, n) bytes at out (CDR_LE, padding
    # zero): the one coding of /tf's and /tf_static's bytes, the node's and the bag's.
    cdef Py_ssize_t pos, p, k
    cdef double xyzw[7]
    out[0] = 0
    out[1] = 1                       # CDR_LE
    out[2] = 0
    out[3] = 0
    store_u32(out + PAYLOAD, <uint32_t>n)
    pos = PAYLOAD + 4
    for k in range(n):
        p = align(pos, 4)
        pad(out, pos, p)
        store_u32(out + p, <uint32_t>ts[k].sec)
        store_u32(out + p + 4, ts[k].nanosec)
        pos = write_string(out, p + 8, ts[k].parent, ts[k].parent_len)
        pos = write_string(out, pos, ts[k].child, ts[k].child_len)
        p = align(pos, 8)
        pad(out, pos, p)
        xyzw[0], xyzw[1], xyzw[2] = ts[k].t[0], ts[k].t[1], ts[k].t[2]
        xyzw[3], xyzw[4], xyzw[5], xyzw[6] = ts[k].q[1], ts[k].q[2], ts[k].q[3], ts[k].q[0]
        copy_f64(out + p, xyzw, 7, HOST_BIG_ENDIAN)
        pos = p + 56
