"""The boundary between ROS messages and arrays: the only module that reads or fills them.

A message is read into one flat buffer in the compiled core's layout (`_core.ODOM_*`,
`_core.IMU_*`), converted by one call, and each output row is written back into a message.
ROS quaternions are (x, y, z, w); the core's are (w, x, y, z). `quaternion_from_msg` and
`quaternion_to_msg` are the one place where that order is converted.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import Imu

from . import _core
from ._arrays import FloatArray
from .converter import ConversionError

__all__ = ['quaternion_from_msg', 'quaternion_to_msg', 'vector_from_msg', 'vector_to_msg',
           'stamp_from_msg', 'odometry_to_buffer', 'odometry_from_row', 'imu_to_buffer',
           'imu_from_row', 'NOT_PROVIDED']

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


def stamp_from_msg(stamp: Any) -> tuple[int, int]:
    """Return (sec, nanosec) of a builtin_interfaces Time, refusing nanosec >= 1e9."""
    if not 0 <= stamp.nanosec < _NS:
        raise ConversionError('bad_stamp', f'nanosec {stamp.nanosec} is outside [0, 1e9)')
    return int(stamp.sec), int(stamp.nanosec)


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
    return buf, buf[_P] != NOT_PROVIDED, buf[_T] != NOT_PROVIDED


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
    flags = _core.ECEF_FRAMED if ecef_framed else 0
    if buf[_QC] != NOT_PROVIDED:
        flags |= _core.HAS_Q
    if buf[_WC] != NOT_PROVIDED:
        flags |= _core.HAS_W
    if buf[_AC] != NOT_PROVIDED:
        flags |= _core.HAS_A
    return buf, flags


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
