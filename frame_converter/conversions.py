"""The boundary between ROS messages and arrays: the only module that reads or fills them.

A message arrives as its serialized CDR bytes (the node subscribes raw) or as a message
object (library users, tests). Bytes take one compiled call from input to outputs
(`serialized_path`: `_core.Serialized`) when the message converts without a word to say.
Any other message, and every object, goes the checked way: it is read once into an
`Incoming` (its stamp, frame ids and one flat buffer of numbers in the compiled core's
layout, `_core.ODOM_*`, `_core.IMU_*`), the core converts the buffer in one call, which
says why a message is refused, and each output row is written back the way the input came:
CDR bytes by the compiled codec (`_cdr`), or a message object.
ROS quaternions are (x, y, z, w); the core's are (w, x, y, z): converted by
`quaternion_from_msg` / `quaternion_to_msg` for objects and by the codec's field table for
bytes, nowhere else.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import Imu

from . import _cdr, _core
from ._arrays import FloatArray
from ._core import LatestFix
from .converter import ConversionError, OUTPUT_ROWS, Settings
from .gcrs import ERA_RATE

__all__ = ['quaternion_from_msg', 'quaternion_to_msg', 'vector_from_msg', 'vector_to_msg',
           'odometry_to_buffer', 'odometry_from_row', 'imu_to_buffer',
           'imu_from_row', 'NOT_PROVIDED', 'Incoming', 'read_odometry', 'read_imu',
           'write_odometry', 'write_imu', 'serialized_path', 'LatestFix']

# nav_msgs / sensor_msgs: a covariance whose element 0 is -1 marks its field as absent.
NOT_PROVIDED = -1.0
_NS = 1_000_000_000
_P, _T = _core.ODOM_POSE_COV, _core.ODOM_TWIST_COV
_QC, _WC, _AC = _core.IMU_Q_COV, _core.IMU_W_COV, _core.IMU_A_COV


def quaternion_from_msg(q: Any) -> tuple[float, float, float, float]:
    """Return the core's (w, x, y, z) of a geometry_msgs Quaternion (x, y, z, w)."""
    return q.w, q.x, q.y, q.z


def quaternion_to_msg(q: Sequence[float], out: Any) -> None:
    """Write the core's (w, x, y, z) into a geometry_msgs Quaternion's x, y, z, w."""
    out.w, out.x, out.y, out.z = q


def vector_from_msg(v: Any) -> tuple[float, float, float]:
    """Return (x, y, z) of a Vector3 or Point."""
    return v.x, v.y, v.z


def vector_to_msg(v: Sequence[float], out: Any) -> None:
    """Write (x, y, z) into a Vector3 or Point."""
    out.x, out.y, out.z = v


def _copy_stamp(source: Any, out: Any) -> None:
    # The Time object is shared, not copied: neither message is changed before publish()
    # has serialised `out`, and the node never writes into a received message.
    out.header.stamp = source.header.stamp


def odometry_to_buffer(msg: Odometry) -> tuple[FloatArray, bool, bool]:
    """Return an Odometry's numbers (ODOM_* layout) and whether each covariance is provided.

    Every number is read, marked covariances included: the core checks them all.
    """
    pose, twist = msg.pose, msg.twist
    buf = np.empty(_core.ODOM_SIZE)
    buf[:_P] = (*vector_from_msg(pose.pose.position),
                *quaternion_from_msg(pose.pose.orientation),
                *vector_from_msg(twist.twist.linear), *vector_from_msg(twist.twist.angular))
    buf[_P:_T] = pose.covariance
    buf[_T:] = twist.covariance
    flags = _odometry_flags(buf)
    return buf, bool(flags & 1), bool(flags & 2)


def odometry_from_row(source: Odometry, row: FloatArray, frame_id: str,
                      out: Odometry | None = None) -> Odometry:
    """Fill `out` (or a new Odometry) with `source`'s stamp and child frame, `row` in frame_id.

    `row` is one output of the core (ODOM_* layout), a covariance not provided passed
    through as the core copies it. Every field is written by value, so one `out` can be
    filled again for the next message (publish() serialises at once): the node keeps one
    per output and saves the message construction.
    """
    out = Odometry() if out is None else out
    _copy_stamp(source, out)
    out.header.frame_id = frame_id
    out.child_frame_id = source.child_frame_id
    values = row[:_P].tolist()
    pose, twist = out.pose, out.twist
    vector_to_msg(values[_core.ODOM_R:_core.ODOM_Q], pose.pose.position)
    quaternion_to_msg(values[_core.ODOM_Q:_core.ODOM_V], pose.pose.orientation)
    vector_to_msg(values[_core.ODOM_V:_core.ODOM_W], twist.twist.linear)
    vector_to_msg(values[_core.ODOM_W:_P], twist.twist.angular)
    pose.covariance = row[_P:_T]
    twist.covariance = row[_T:]
    return out


def imu_to_buffer(msg: Imu, ecef_framed: bool) -> tuple[FloatArray, int]:
    """Return an Imu's numbers (IMU_* layout) and its flags for the core.

    HAS_Q, HAS_W, HAS_A for each field whose covariance is not marked absent (an absent one
    passes through), ECEF_FRAMED as given.
    """
    buf = np.empty(_core.IMU_SIZE)
    buf[:_QC] = (*quaternion_from_msg(msg.orientation), *vector_from_msg(msg.angular_velocity),
                 *vector_from_msg(msg.linear_acceleration))
    buf[_QC:_WC] = msg.orientation_covariance
    buf[_WC:_AC] = msg.angular_velocity_covariance
    buf[_AC:] = msg.linear_acceleration_covariance
    return buf, _imu_flags(buf) | (_core.ECEF_FRAMED if ecef_framed else 0)


def imu_from_row(source: Imu, row: FloatArray, frame_id: str, out: Imu | None = None) -> Imu:
    """Fill `out` (or a new Imu) with `source`'s stamp and `row` (IMU_* layout) in frame_id.

    Written by value, like odometry_from_row, so that `out` can be reused.
    """
    out = Imu() if out is None else out
    _copy_stamp(source, out)
    out.header.frame_id = frame_id
    values = row[:_QC].tolist()
    quaternion_to_msg(values[_core.IMU_Q:_core.IMU_W], out.orientation)
    vector_to_msg(values[_core.IMU_W:_core.IMU_A], out.angular_velocity)
    vector_to_msg(values[_core.IMU_A:_QC], out.linear_acceleration)
    out.orientation_covariance = row[_QC:_WC]
    out.angular_velocity_covariance = row[_WC:_AC]
    out.linear_acceleration_covariance = row[_AC:]
    return out


# Why CDR bytes are no message, for the 'malformed' drop's detail.
_CDR_ERRORS = {
    _cdr.TRUNCATED: 'the bytes end inside the message (truncated)',
    _cdr.BAD_ENCAPSULATION: 'the encapsulation is neither CDR_LE nor CDR_BE',
    _cdr.BAD_STRING: 'a frame id string is corrupted (length or terminator)',
    _cdr.OVERSIZED: 'bytes follow the message beyond its alignment padding',
}


class Incoming:
    """One received Odometry or Imu, read once: stamp, frame ids, numbers and flags.

    `source` is the message object, or None when it came as CDR bytes; `raw_frame_id` and
    `raw_child_frame_id` are then the strings' bytes, written back unchanged. `numbers`
    is the core's ODOM_* or IMU_* buffer; `flags` says which covariances are provided
    (Odometry: bit 1 pose, bit 2 twist; Imu: the core's HAS_Q, HAS_W, HAS_A).
    """

    __slots__ = ('source', 'sec', 'nanosec', 'frame_id', 'child_frame_id', 'raw_frame_id',
                 'raw_child_frame_id', 'numbers', 'flags')

    def __init__(self, source: Any, sec: int, nanosec: int, frame_id: str,
                 child_frame_id: str, raw_frame_id: bytes, raw_child_frame_id: bytes,
                 numbers: FloatArray, flags: int) -> None:
        self.source = source
        self.sec, self.nanosec = sec, nanosec
        self.frame_id, self.child_frame_id = frame_id, child_frame_id
        self.raw_frame_id, self.raw_child_frame_id = raw_frame_id, raw_child_frame_id
        self.numbers, self.flags = numbers, flags

    @property
    def stamp_ns(self) -> int:
        """The header stamp in integer nanoseconds."""
        return self.sec * _NS + self.nanosec


_RAW = (bytes, bytearray, memoryview)
# The stamps' seconds the compiled path takes in 64-bit integers with t0 subtracted.
_T0_LIMIT = 2 ** 62


def _cdr_string(text: str) -> bool:
    # A frame id the codec writes as it is (conversions.write_* refuse any other).
    try:
        raw = text.encode()
    except UnicodeEncodeError:   # a lone surrogate
        return False
    return b'\0' not in raw and len(raw) + 1 <= _cdr.STRING_LIMIT


def serialized_path(settings: Settings, ecef_frame_id: str,
                    frame_ids: dict[str, str]) -> _core.Serialized | None:
    """Return the one-call conversion of CDR bytes for this configuration, or None.

    None where the checked path must see every message: a frame id the codec cannot write,
    an ECEF frame id holding U+FFFD (which undecodable bytes also read as), or a t0 beyond
    64-bit nanosecond arithmetic.
    """
    outputs = settings.outputs
    t0_sec, t0_nanosec = settings.t0_split
    if not all(_cdr_string(frame_ids[o]) for o in outputs) or not _cdr_string(
            ecef_frame_id) or '\ufffd' in ecef_frame_id or abs(t0_sec) > _T0_LIMIT:
        return None
    return _core.Serialized(
        settings.core, ecef_frame_id.encode(), tuple(frame_ids[o].encode() for o in outputs),
        tuple(OUTPUT_ROWS[o] for o in outputs), t0_sec, t0_nanosec,
        math.floor(settings.max_odom_age * 1e9), settings.gcrs_clock, ERA_RATE)


def _text(raw: bytes) -> str:
    return raw.decode('utf-8', 'replace')


def read_odometry(msg: Odometry | bytes) -> Incoming:
    """Read an Odometry, object or CDR bytes; ConversionError('malformed') for bad bytes."""
    if isinstance(msg, _RAW):
        code, sec, nanosec, frame_id, child, numbers = _cdr.decode_odometry(msg)
        if code:
            raise ConversionError('malformed', _CDR_ERRORS.get(code, f'code {code}'))
        return Incoming(None, sec, nanosec, _text(frame_id), _text(child), frame_id, child,
                        numbers, _odometry_flags(numbers))
    numbers, has_pose, has_twist = odometry_to_buffer(msg)
    stamp = msg.header.stamp
    return Incoming(msg, stamp.sec, stamp.nanosec, msg.header.frame_id, msg.child_frame_id,
                    b'', b'', numbers, int(has_pose) | 2 * int(has_twist))


def _odometry_flags(numbers: FloatArray) -> int:
    return int(numbers[_P] != NOT_PROVIDED) | 2 * int(numbers[_T] != NOT_PROVIDED)


def read_imu(msg: Imu | bytes) -> Incoming:
    """Read an Imu, object or CDR bytes; ConversionError('malformed') for bad bytes."""
    if isinstance(msg, _RAW):
        code, sec, nanosec, frame_id, numbers = _cdr.decode_imu(msg)
        if code:
            raise ConversionError('malformed', _CDR_ERRORS.get(code, f'code {code}'))
        return Incoming(None, sec, nanosec, _text(frame_id), '', frame_id, b'', numbers,
                        _imu_flags(numbers))
    numbers, flags = imu_to_buffer(msg, False)
    stamp = msg.header.stamp
    return Incoming(msg, stamp.sec, stamp.nanosec, msg.header.frame_id, '', b'', b'',
                    numbers, flags)


def _imu_flags(numbers: FloatArray) -> int:
    flags = 0
    for start, bit in ((_QC, _core.HAS_Q), (_WC, _core.HAS_W), (_AC, _core.HAS_A)):
        if numbers[start] != NOT_PROVIDED:
            flags |= bit
    return flags


def write_odometry(incoming: Incoming, row: FloatArray, frame_id: str,
                   out: Odometry | None = None) -> Odometry | bytes:
    """Return the output of `row` in frame_id, the way `incoming` came (bytes or object)."""
    if incoming.source is None:
        return _cdr.encode_odometry(incoming.sec, incoming.nanosec, frame_id.encode(),
                                    incoming.raw_child_frame_id, row)
    return odometry_from_row(incoming.source, row, frame_id, out)


def write_imu(incoming: Incoming, row: FloatArray, frame_id: str,
              out: Imu | None = None) -> Imu | bytes:
    """Return the output of `row` in frame_id, the way `incoming` came (bytes or object)."""
    if incoming.source is None:
        # A kept frame id (a sensor frame) goes back as the bytes that came, undecoded.
        raw = incoming.raw_frame_id if frame_id == incoming.frame_id else frame_id.encode()
        return _cdr.encode_imu(incoming.sec, incoming.nanosec, raw, row)
    return imu_from_row(incoming.source, row, frame_id, out)
