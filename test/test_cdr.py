"""The XCDR1 codec against rclpy's own serialization (and rosbags' for big-endian input).

Odometry, Imu and NavSatFix: every codec test runs on each kind.
"""

from __future__ import annotations

from collections.abc import Iterator
import ctypes
from dataclasses import dataclass
import mmap
import struct
from typing import Any, Callable

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from frame_converter import _cdr, _pipeline
from messages import imu_from_row, imu_to_buffer, make_imu, make_odom, odometry_from_row, \
    odometry_to_buffer

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
LENGTHS = range(65)   # frame id lengths: every alignment of what follows, several times over
U64 = np.uint64
PROT_NONE = 0   # <sys/mman.h>; the mmap module names only PROT_READ and PROT_WRITE

# Bit patterns a codec could lose by moving doubles through arithmetic or the x87 FPU:
# negative zero, the smallest subnormal, a subnormal, the largest finite, infinities, quiet
# NaNs with payloads and a signalling NaN.
SPECIAL_BITS = [0x8000000000000000, 0x0000000000000001, 0x000FFFFFFFFFFFFF,
                0x7FEFFFFFFFFFFFFF, 0xFFEFFFFFFFFFFFFF, 0x7FF0000000000000, 0xFFF0000000000000,
                0x7FF8000000000001, 0xFFF8DEADBEEF0001, 0x7FF0000000000001]


def numbers(rng: np.random.Generator, n: int) -> np.ndarray:
    """Return n distinct doubles over the whole exponent range, the special patterns among them."""
    x = rng.standard_normal(n) * 10.0 ** rng.uniform(-300, 300, n)
    special = np.array(SPECIAL_BITS, dtype=U64).view(np.float64)
    where = rng.choice(n, size=min(n, special.size), replace=False)
    x[where] = special[:where.size]
    return x


def same_bits(a: Any, b: Any) -> bool:
    return bool(np.array_equal(np.asarray(a, dtype=np.float64).view(U64),
                               np.asarray(b, dtype=np.float64).view(U64)))


def name(rng: np.random.Generator, n: int) -> str:
    return ''.join(rng.choice(list('abcdefghijklmnopqrstuvwxyz_/0123456789'), n))


# NavSatFix's row, read from the message independently of the codec (the reference the
# codec is checked against).
NAV = _cdr.NAVSATFIX_LAYOUT
N_STATUS, N_SERVICE, N_COV_TYPE = (NAV[f'NAVSATFIX_{k}'] for k in ('STATUS', 'SERVICE',
                                                                    'COV_TYPE'))
N_LLH = [NAV['NAVSATFIX_LAT'], NAV['NAVSATFIX_LON'], NAV['NAVSATFIX_ALT']]
N_COV = slice(NAV['NAVSATFIX_COV'], NAV['NAVSATFIX_COV'] + 9)
# Each integer slot with its wire type's range.
N_INTEGERS = ((N_STATUS, -2**7, 2**7 - 1), (N_SERVICE, 0, 2**16 - 1), (N_COV_TYPE, 0, 2**8 - 1))


def navsatfix_to_buffer(msg: NavSatFix) -> np.ndarray:
    row = np.full(NAV['NAVSATFIX_SIZE'], np.nan)
    row[N_STATUS], row[N_SERVICE] = msg.status.status, msg.status.service
    row[N_LLH] = msg.latitude, msg.longitude, msg.altitude
    row[N_COV] = msg.position_covariance
    row[N_COV_TYPE] = msg.position_covariance_type
    return row


def navsatfix_from_row(source: NavSatFix, row: np.ndarray, frame_id: str) -> NavSatFix:
    source.header.frame_id = frame_id
    source.status.status, source.status.service = int(row[N_STATUS]), int(row[N_SERVICE])
    source.latitude, source.longitude, source.altitude = row[N_LLH].tolist()
    source.position_covariance = row[N_COV]
    source.position_covariance_type = int(row[N_COV_TYPE])
    return source


@dataclass(frozen=True)
class Kind:
    """One message type and its paths: rclpy's message, the package's boundary, the codec."""

    typename: str
    size: int
    child: bool
    blank: Callable[[str], Any]   # a message of the kind, given a child frame id
    to_buffer: Callable[[Any], np.ndarray]
    from_row: Callable[[Any, np.ndarray, str], Any]
    decode: Callable[[bytes], tuple[Any, ...]]
    encode: Callable[..., bytes]
    # After the strings, each field run's (alignment, bytes), in the message's order.
    tail: tuple[tuple[int, int], ...]
    # The row's integer slots and their types' ranges.
    integers: tuple[tuple[int, int, int], ...] = ()

    def row(self, rng: np.random.Generator) -> np.ndarray:
        """Return random numbers for every slot, integers within their types for those."""
        row = numbers(rng, self.size)
        for slot, lo, hi in self.integers:
            row[slot] = rng.integers(lo, hi, endpoint=True)
        return row

    def message(self, rng: np.random.Generator, frame_id: str, child: str = '') -> Any:
        """Return a message of the kind, random numbers in every field, stamp and frame ids."""
        msg = self.from_row(self.blank(child), self.row(rng), frame_id)
        msg.header.stamp.sec = int(rng.integers(-2**31, 2**31))
        msg.header.stamp.nanosec = int(rng.integers(0, 2**32))
        return msg

    def decoded(self, data: bytes) -> tuple[int, int, int, bytes, bytes, np.ndarray]:
        """Return (code, sec, nanosec, frame_id, child_frame_id, numbers) for either kind."""
        if self.child:
            return self.decode(data)   # type: ignore[return-value]
        code, sec, nanosec, frame_id, row = self.decode(data)
        return code, sec, nanosec, frame_id, b'', row

    def encoded(self, msg: Any) -> bytes:
        """Return the codec's bytes of a message, from the package's buffer of it."""
        stamp = msg.header.stamp
        strings = [msg.header.frame_id.encode()]
        if self.child:
            strings.append(msg.child_frame_id.encode())
        return self.encode(stamp.sec, stamp.nanosec, *strings, self.to_buffer(msg))

    def padding(self, frame_id_len: int, child_len: int) -> set[int]:
        """Return the alignment padding's byte offsets, by XCDR1's rules (payload at byte 4)."""
        pads: set[int] = set()
        pos = 12
        for length in [frame_id_len] + ([child_len] if self.child else []):
            end = pos + (-(pos - 4) % 4)
            pads.update(range(pos, end))
            pos = end + 4 + length + 1
        for align, size in self.tail:
            end = pos + (-(pos - 4) % align)
            pads.update(range(pos, end))
            pos = end + size
        return pads


ODOMETRY = Kind('nav_msgs/msg/Odometry', _pipeline.ODOM_SIZE, True,
                lambda child: make_odom([0.0] * 3, child_frame_id=child),
                odometry_to_buffer, odometry_from_row,
                _cdr.decode_odometry, _cdr.encode_odometry, ((8, 8 * _pipeline.ODOM_SIZE),))
IMU = Kind('sensor_msgs/msg/Imu', _pipeline.IMU_SIZE, False, lambda child: make_imu(),
           imu_to_buffer, imu_from_row, _cdr.decode_imu, _cdr.encode_imu,
           ((8, 8 * _pipeline.IMU_SIZE),))
# status.status int8, status.service uint16, 12 float64, position_covariance_type uint8.
NAVSATFIX = Kind('sensor_msgs/msg/NavSatFix', NAV['NAVSATFIX_SIZE'], False,
                 lambda child: NavSatFix(), navsatfix_to_buffer, navsatfix_from_row,
                 _cdr.decode_navsatfix, _cdr.encode_navsatfix,
                 ((1, 1), (2, 2), (8, 8 * 12), (1, 1)), N_INTEGERS)
ALL_KINDS = [ODOMETRY, IMU, NAVSATFIX]
KINDS = pytest.mark.parametrize('kind', ALL_KINDS, ids=['odometry', 'imu', 'navsatfix'])


def rclpy_type(kind: Kind) -> type:
    return {ODOMETRY: Odometry, IMU: Imu, NAVSATFIX: NavSatFix}[kind]


def check_decoded(kind: Kind, data: bytes, msg: Any) -> None:
    code, sec, nanosec, frame_id, child, row = kind.decoded(data)
    assert code == _cdr.OK
    assert (sec, nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert frame_id == msg.header.frame_id.encode()
    if kind.child:
        assert child == msg.child_frame_id.encode()
    assert same_bits(row, kind.to_buffer(msg))


def test_the_codec_and_the_core_share_one_buffer_layout():
    assert _cdr.LAYOUT == {key: getattr(_pipeline, key) for key in _cdr.LAYOUT}
    assert len(_cdr.LAYOUT) == 14


@pytest.mark.parametrize('kind', [ODOMETRY, IMU], ids=['odometry', 'imu'])
def test_quaternion_order_is_swapped_both_ways(kind):
    # ROS's (x, y, z, w) in the bytes, the core's (w, x, y, z) in the buffer.
    q = (0.125, 0.25, 0.5, 0.75)
    msg = make_odom([1.0, 2.0, 3.0], q_xyzw=q) if kind.child else make_imu(q_xyzw=q)
    offset = _pipeline.ODOM_Q if kind.child else _pipeline.IMU_Q
    row = kind.decoded(serialize_message(msg))[5]
    assert row[offset:offset + 4].tolist() == [0.75, 0.125, 0.25, 0.5]
    out = deserialize_message(kind.encoded(msg), rclpy_type(kind))
    o = out.pose.pose.orientation if kind.child else out.orientation
    assert (o.x, o.y, o.z, o.w) == q


@KINDS
@pytest.mark.parametrize('seed', range(20))
def test_every_field_round_trips_bit_for_bit(kind, seed):
    rng = np.random.default_rng(seed)
    msg = kind.message(rng, name(rng, 5), name(rng, 9))
    data = serialize_message(msg)
    check_decoded(kind, data, msg)
    code, sec, nanosec, frame_id, child, row = kind.decoded(data)
    args = (frame_id, child) if kind.child else (frame_id,)
    back = deserialize_message(kind.encode(sec, nanosec, *args, row), rclpy_type(kind))
    assert same_bits(kind.to_buffer(back), kind.to_buffer(msg))
    assert back.header == msg.header
    assert not kind.child or back.child_frame_id == msg.child_frame_id


@KINDS
@pytest.mark.parametrize('frame_id_len', LENGTHS)
def test_frame_ids_of_every_length_match_rclpy(kind, frame_id_len):
    # Every child length too: the doubles' 8-alignment depends on both strings.
    rng = np.random.default_rng(frame_id_len)
    for child_len in LENGTHS if kind.child else [0]:
        msg = kind.message(rng, name(rng, frame_id_len), name(rng, child_len))
        reference = serialize_message(msg)
        check_decoded(kind, reference, msg)
        ours = kind.encoded(msg)
        # rclpy leaves the alignment padding uninitialised (its values vary from call to
        # call); the codec zeroes it. Every other byte is rclpy's.
        assert len(ours) == len(reference)
        pads = kind.padding(frame_id_len, child_len)
        assert {i for i in range(len(ours)) if ours[i] != reference[i]} <= pads
        assert all(ours[i] == 0 for i in pads)
        # rosbags zeroes the padding as well: equal byte for byte.
        decoded = TYPESTORE.deserialize_cdr(reference, kind.typename)
        assert ours == bytes(TYPESTORE.serialize_cdr(decoded, kind.typename))


@KINDS
def test_multibyte_utf8_frame_ids_count_bytes(kind):
    rng = np.random.default_rng(3)
    msg = kind.message(rng, 'érde_ß', 'ä' * 3)
    check_decoded(kind, serialize_message(msg), msg)
    assert kind.encoded(msg) == bytes(TYPESTORE.serialize_cdr(
        TYPESTORE.deserialize_cdr(serialize_message(msg), kind.typename), kind.typename))


@KINDS
@pytest.mark.parametrize('frame_id_len', range(9))
def test_big_endian_input_reads_the_same_numbers(kind, frame_id_len):
    rng = np.random.default_rng(100 + frame_id_len)
    msg = kind.message(rng, name(rng, frame_id_len), name(rng, 8 - frame_id_len))
    little = serialize_message(msg)
    big = bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(little, kind.typename),
                                        kind.typename, little_endian=False))
    assert big[:2] == b'\x00\x00' and big != little
    check_decoded(kind, big, msg)
    # Spot check of rosbags' byte order: the stamp's seconds, big-endian, after the header.
    assert struct.unpack('>i', big[4:8])[0] == msg.header.stamp.sec


@pytest.fixture
def at_page_end() -> Iterator[Callable[[bytes], memoryview]]:
    """Place bytes so that they end where an inaccessible page begins.

    A read one byte past the end of the input is then a segmentation fault, not a silent
    read of whatever follows.
    """
    page = mmap.PAGESIZE
    area = mmap.mmap(-1, 2 * page)
    base = ctypes.addressof(ctypes.c_char.from_buffer(area))
    libc = ctypes.CDLL(None, use_errno=True)
    libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    assert libc.mprotect(base + page, page, PROT_NONE) == 0, ctypes.get_errno()

    def place(data: bytes) -> memoryview:
        area[page - len(data):page] = data
        return memoryview(area)[page - len(data):page]

    yield place
    assert libc.mprotect(base + page, page, mmap.PROT_READ | mmap.PROT_WRITE) == 0


def valid(kind: Kind, frame_id_len: int, child_len: int, big: bool = False) -> tuple[Any, bytes]:
    rng = np.random.default_rng(1000 + frame_id_len * 100 + child_len)
    msg = kind.message(rng, name(rng, frame_id_len), name(rng, child_len))
    data = kind.encoded(msg)
    if big:
        data = bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(data, kind.typename),
                                             kind.typename, little_endian=False))
    return msg, data


@KINDS
@pytest.mark.parametrize('big', [False, True], ids=['le', 'be'])
@pytest.mark.parametrize('frame_id_len,child_len', [(0, 0), (1, 6), (3, 4), (4, 0), (7, 1)])
def test_every_prefix_is_truncated(kind, big, frame_id_len, child_len, at_page_end):
    msg, data = valid(kind, frame_id_len, child_len, big)
    check_decoded(kind, at_page_end(data), msg)
    for n in range(len(data)):
        code, sec, nanosec, frame_id, child, row = kind.decoded(at_page_end(data[:n]))
        assert code == _cdr.TRUNCATED, n
        assert (sec, nanosec, frame_id, child) == (0, 0, b'', b'') and np.isnan(row).all()


@KINDS
def test_padding_after_the_message_is_tolerated_more_is_oversized(kind):
    msg, data = valid(kind, 2, 3)
    for extra in range(1, _cdr.PADDING_LIMIT + 1):
        check_decoded(kind, data + b'\xa5' * extra, msg)
    for extra in (_cdr.PADDING_LIMIT + 1, 8, 9, 64, len(data)):
        assert kind.decoded(data + b'\x00' * extra)[0] == _cdr.OVERSIZED
    assert kind.decoded(data + data)[0] == _cdr.OVERSIZED


def with_length(data: bytes, offset: int, length: int, big: bool) -> bytes:
    return data[:offset] + struct.pack('>I' if big else '<I', length) + data[offset + 4:]


@pytest.mark.parametrize('big', [False, True], ids=['le', 'be'])
@pytest.mark.parametrize('kind,which', [(ODOMETRY, 'frame_id'), (ODOMETRY, 'child_frame_id'),
                                        (IMU, 'frame_id'), (NAVSATFIX, 'frame_id')],
                         ids=['odometry', 'child', 'imu', 'navsatfix'])
def test_corrupt_string_lengths_are_refused(kind, big, which, at_page_end):
    frame_id_len, child_len = 5, 3
    _, data = valid(kind, frame_id_len, child_len, big)
    # Where the length field is: the frame id's after the stamp; the child's after the
    # frame id, 4-aligned from the payload start at byte 4.
    offset = 12 if which == 'frame_id' else 12 + (4 + frame_id_len + 1 + 3) // 4 * 4
    length = frame_id_len if which == 'frame_id' else child_len
    assert struct.unpack('>I' if big else '<I', data[offset:offset + 4])[0] == length + 1
    remaining = len(data) - offset - 4
    cases = {0: _cdr.BAD_STRING,                         # no room for the NUL
             2**32 - 1: _cdr.BAD_STRING,                 # absurd
             _cdr.STRING_LIMIT + 1: _cdr.BAD_STRING,
             length: _cdr.BAD_STRING,                    # its last byte is not a NUL
             length + 2: _cdr.BAD_STRING,                # the NUL inside, then a non-NUL
             remaining: _cdr.BAD_STRING,                 # to the end: not NUL-terminated
             remaining + 1: _cdr.TRUNCATED,              # past the end
             min(remaining + 1000, _cdr.STRING_LIMIT): _cdr.TRUNCATED}
    for value, expected in cases.items():
        corrupt = at_page_end(with_length(data, offset, value, big))
        assert kind.decoded(corrupt)[0] == expected, value
    start = offset + 4
    no_nul = data[:start + length] + b'x' + data[start + length + 1:]
    assert kind.decoded(no_nul)[0] == _cdr.BAD_STRING
    nul_inside = data[:start + 1] + b'\x00' + data[start + 2:]
    assert kind.decoded(nul_inside)[0] == _cdr.BAD_STRING


@KINDS
@pytest.mark.parametrize('header', [b'\x00\x02', b'\x00\x03', b'\x00\x06', b'\x00\x07',
                                    b'\x00\x0a', b'\x00\x0b', b'\x01\x00', b'\x01\x01',
                                    b'\xff\xff'])
def test_unknown_encapsulations_are_refused(kind, header):
    # PL_CDR, CDR2 (whose doubles align to 4, not 8), D_CDR2, PL_CDR2 and garbage.
    _, data = valid(kind, 4, 4)
    assert kind.decoded(header + data[2:])[0] == _cdr.BAD_ENCAPSULATION
    assert kind.decoded(header[:1])[0] in (_cdr.BAD_ENCAPSULATION, _cdr.TRUNCATED)
    assert kind.decoded(header)[0] == _cdr.BAD_ENCAPSULATION


@KINDS
def test_option_bytes_do_not_change_the_reading(kind):
    msg, data = valid(kind, 6, 2)
    for options in (b'\x00\x03', b'\xff\xff'):
        check_decoded(kind, data[:2] + options + data[4:], msg)


@KINDS
@pytest.mark.parametrize('data', [b'', b'\x00', b'\x00\x01', b'\x00\x01\x00\x00',
                                  b'\x00\x01\x00\x00' + b'\x00' * 8])
def test_short_inputs_are_truncated(kind, data):
    assert kind.decoded(data)[0] == _cdr.TRUNCATED


@KINDS
def test_any_bytes_like_input_reads(kind):
    msg, data = valid(kind, 3, 3)
    for view in (bytearray(data), memoryview(data), np.frombuffer(data, np.uint8)):
        check_decoded(kind, view, msg)


@KINDS
def test_encode_refuses_what_the_decoder_would(kind):
    row = np.zeros(kind.size)
    strings = [b'ok', b'ok'] if kind.child else [b'ok']
    for bad in (b'a\x00b', b'x' * _cdr.STRING_LIMIT):
        with pytest.raises(ValueError, match='NUL'):
            kind.encode(0, 0, bad, *strings[1:], row)
    with pytest.raises(ValueError, match='numbers'):
        kind.encode(0, 0, *strings, np.zeros(kind.size + 1))
    for sec, nanosec in ((2**31, 0), (-2**31 - 1, 0), (0, 2**32), (0, -1)):
        with pytest.raises(OverflowError):
            kind.encode(sec, nanosec, *strings, row)
    longest = b'x' * (_cdr.STRING_LIMIT - 1)
    assert kind.decoded(kind.encode(0, 0, longest, *strings[1:], row))[3] == longest


# --- NavSatFix ------------------------------------------------------------------------------

def test_the_navsatfix_layout_holds_every_field_once():
    slots = [N_STATUS, N_SERVICE, *N_LLH, *range(N_COV.start, N_COV.stop), N_COV_TYPE]
    assert sorted(slots) == list(range(NAV['NAVSATFIX_SIZE']))
    assert len(NAV) == 8


def fix(status: int = NavSatStatus.STATUS_FIX, service: int = NavSatStatus.SERVICE_GPS,
        llh: tuple[float, float, float] = (48.1, 11.5, 520.0), cov_type: int = 2,
        frame_id: str = 'gnss') -> NavSatFix:
    msg = NavSatFix()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000, 123_456_789
    msg.header.frame_id = frame_id
    msg.status.status, msg.status.service = status, service
    msg.latitude, msg.longitude, msg.altitude = llh
    msg.position_covariance = np.arange(1.0, 10.0)
    msg.position_covariance_type = cov_type
    return msg


def check_navsatfix_both_ways(msg: NavSatFix) -> None:
    """Decode rclpy's bytes (and rosbags' big-endian ones); encode and compare with both."""
    data = serialize_message(msg)
    check_decoded(NAVSATFIX, data, msg)
    big = bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(data, NAVSATFIX.typename),
                                        NAVSATFIX.typename, little_endian=False))
    check_decoded(NAVSATFIX, big, msg)
    ours = NAVSATFIX.encoded(msg)
    back = deserialize_message(ours, NavSatFix)
    assert back.header == msg.header and back.status == msg.status
    assert back.position_covariance_type == msg.position_covariance_type
    assert same_bits(navsatfix_to_buffer(back), navsatfix_to_buffer(msg))
    assert ours == bytes(TYPESTORE.serialize_cdr(
        TYPESTORE.deserialize_cdr(data, NAVSATFIX.typename), NAVSATFIX.typename))


@pytest.mark.parametrize('status', [-128, NavSatStatus.STATUS_UNKNOWN, NavSatStatus.STATUS_NO_FIX,
                                    NavSatStatus.STATUS_FIX, NavSatStatus.STATUS_SBAS_FIX,
                                    NavSatStatus.STATUS_GBAS_FIX, 127])
@pytest.mark.parametrize('service,cov_type', [(0, 0), (NavSatStatus.SERVICE_GALILEO, 3),
                                              (0xFFFF, 255), (0x0100, 1), (0x00FF, 2)])
def test_navsatfix_status_service_and_covariance_type_keep_their_values(status, service,
                                                                         cov_type):
    # A negative int8 (STATUS_NO_FIX = -1) must not come back as 255, and a uint16 whose
    # bytes differ (0x0100, 0x00FF) must not be read in the wrong order.
    msg = fix(status, service, cov_type=cov_type)
    check_navsatfix_both_ways(msg)
    row = NAVSATFIX.decoded(serialize_message(msg))[5]
    assert (row[N_STATUS], row[N_SERVICE], row[N_COV_TYPE]) == (status, service, cov_type)


@pytest.mark.parametrize('bits', SPECIAL_BITS)
def test_navsatfix_special_numbers_keep_their_bits(bits):
    value = float(np.array([bits], dtype=U64).view(np.float64)[0])
    for where in range(3):
        llh = [47.0, 8.0, 400.0]
        llh[where] = value
        msg = fix(NavSatStatus.STATUS_NO_FIX, llh=(llh[0], llh[1], llh[2]))
        msg.position_covariance[where * 4] = value
        check_navsatfix_both_ways(msg)


@pytest.mark.parametrize('slot,values', [
    (N_STATUS, [128.0, -129.0, 0.5, np.nan, np.inf]),
    (N_SERVICE, [-1.0, 65536.0, 1.25, np.nan, -np.inf]),
    (N_COV_TYPE, [-1.0, 256.0, 2.5, np.nan, 1e300])])
def test_encode_navsatfix_refuses_integers_their_fields_cannot_hold(slot, values):
    good = navsatfix_to_buffer(fix())
    for value in values:
        row = good.copy()
        row[slot] = value
        with pytest.raises(ValueError, match='1 integer field'):
            _cdr.encode_navsatfix(0, 0, b'gnss', row)
    row = good.copy()
    row[[N_STATUS, N_SERVICE, N_COV_TYPE]] = -1000.0
    with pytest.raises(ValueError, match='3 integer field'):
        _cdr.encode_navsatfix(0, 0, b'gnss', row)
    # Each type's own limits are held.
    for lo_hi in zip(*[(lo, hi) for _, lo, hi in N_INTEGERS]):
        row = good.copy()
        row[[N_STATUS, N_SERVICE, N_COV_TYPE]] = lo_hi
        back = deserialize_message(_cdr.encode_navsatfix(0, 0, b'gnss', row), NavSatFix)
        assert (back.status.status, back.status.service, back.position_covariance_type) == lo_hi


def test_a_stamp_and_frame_id_read_from_one_kind_write_another():
    # Issue 20: Odometry on */gnss from a NavSatFix (the fix's frame as child_frame_id), and
    # NavSatFix `fix` from an Odometry: the writer takes a stamp, frame ids and a row only.
    rng = np.random.default_rng(20)
    for frame_id_len in range(9):
        msg = NAVSATFIX.message(rng, name(rng, frame_id_len))
        code, sec, nanosec, frame_id, row = _cdr.decode_navsatfix(serialize_message(msg))
        assert code == _cdr.OK
        odometry_row = ODOMETRY.row(rng)
        odom = deserialize_message(
            _cdr.encode_odometry(sec, nanosec, b'earth', frame_id, odometry_row), Odometry)
        assert odom.header.stamp == msg.header.stamp
        assert (odom.header.frame_id, odom.child_frame_id) == ('earth', msg.header.frame_id)
        assert same_bits(ODOMETRY.to_buffer(odom), odometry_row)

        code, sec, nanosec, frame_id, child, _ = _cdr.decode_odometry(serialize_message(odom))
        assert code == _cdr.OK
        back = deserialize_message(_cdr.encode_navsatfix(sec, nanosec, child, row), NavSatFix)
        assert back.header == msg.header
        assert same_bits(navsatfix_to_buffer(back), navsatfix_to_buffer(msg))
