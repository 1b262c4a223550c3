"""The boundary between ROS messages and arrays: the only module that reads or fills them.

ROS quaternions are (x, y, z, w); the core's are (w, x, y, z). `quaternion_from_msg` and
`quaternion_to_msg` are the one place where that order is converted.
"""

from __future__ import annotations

from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import Imu

from ._arrays import all_finite, FloatArray
from .converter import ConversionError, ImuState, OdometryState

__all__ = ['quaternion_from_msg', 'quaternion_to_msg', 'vector_from_msg', 'vector_to_msg',
           'covariance_from_msg', 'stamp_from_msg', 'odometry_to_state',
           'odometry_from_state', 'imu_to_state', 'imu_from_state', 'NOT_PROVIDED']

# nav_msgs / sensor_msgs: a covariance whose element 0 is -1 marks its field as absent.
NOT_PROVIDED = -1.0
_NS = 1_000_000_000


def quaternion_from_msg(q: Any) -> FloatArray:
    """Return the core's (w, x, y, z) of a geometry_msgs Quaternion (x, y, z, w)."""
    return np.array([q.w, q.x, q.y, q.z], dtype=np.float64)


def quaternion_to_msg(q: FloatArray, out: Any) -> None:
    """Write the core's (w, x, y, z) into a geometry_msgs Quaternion's x, y, z, w."""
    out.w, out.x, out.y, out.z = q.tolist()


def vector_from_msg(v: Any) -> FloatArray:
    """Return (x, y, z) of a Vector3 or Point."""
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def vector_to_msg(v: FloatArray, out: Any) -> None:
    """Write (x, y, z) into a Vector3 or Point."""
    out.x, out.y, out.z = v.tolist()


def covariance_from_msg(values: Any, size: int, name: str) -> FloatArray | None:
    """Return a row-major covariance as (size, size), or None if marked not provided.

    A marked covariance is passed through to the outputs as it is, so it is checked here
    (ConversionError if not finite); one that is converted is checked by the converter.
    """
    arr = np.asarray(values, dtype=np.float64)
    if arr[0] == NOT_PROVIDED:
        _check_passed_through(arr, name)
        return None
    return arr.reshape(size, size)


def _check_passed_through(value: FloatArray, name: str) -> None:
    if not all_finite(value):
        raise ConversionError('non_finite', f'{name} is not finite')


def _covariance_to_msg(cov: FloatArray | None, original: Any) -> Any:
    return original if cov is None else cov.ravel()


def stamp_from_msg(stamp: Any) -> tuple[int, int]:
    """Return (sec, nanosec) of a builtin_interfaces Time, refusing nanosec >= 1e9."""
    if not 0 <= stamp.nanosec < _NS:
        raise ConversionError('bad_stamp', f'nanosec {stamp.nanosec} is outside [0, 1e9)')
    return int(stamp.sec), int(stamp.nanosec)


def odometry_to_state(msg: Odometry) -> OdometryState:
    """Return the arrays of an Odometry: pose r, q; twist v, w; 6x6 covariances or None."""
    pose, twist = msg.pose, msg.twist
    return OdometryState(
        r=vector_from_msg(pose.pose.position), q=quaternion_from_msg(pose.pose.orientation),
        v=vector_from_msg(twist.twist.linear), w=vector_from_msg(twist.twist.angular),
        pose_cov=covariance_from_msg(pose.covariance, 6, 'pose covariance'),
        twist_cov=covariance_from_msg(twist.covariance, 6, 'twist covariance'))


def _copy_stamp(source: Any, out: Any) -> None:
    # The Time object is shared, not copied: neither message is changed before publish()
    # has serialised `out`, and the node never writes into a received message.
    out.header.stamp = source.header.stamp


def odometry_from_state(source: Odometry, state: OdometryState, frame_id: str,
                        out: Odometry | None = None) -> Odometry:
    """Fill `out` (or a new Odometry) with `source`'s stamp and child frame, `state` in frame_id.

    Every field is written by value, so one `out` can be filled again for the next message
    (publish() serialises at once): the node keeps one per output and saves the message
    construction (15 us an Odometry on the benchmark machine).
    """
    out = Odometry() if out is None else out
    _copy_stamp(source, out)
    out.header.frame_id = frame_id
    out.child_frame_id = source.child_frame_id
    vector_to_msg(state.r, out.pose.pose.position)
    quaternion_to_msg(state.q, out.pose.pose.orientation)
    vector_to_msg(state.v, out.twist.twist.linear)
    vector_to_msg(state.w, out.twist.twist.angular)
    out.pose.covariance = _covariance_to_msg(state.pose_cov, source.pose.covariance)
    out.twist.covariance = _covariance_to_msg(state.twist_cov, source.twist.covariance)
    return out


def imu_to_state(msg: Imu) -> ImuState:
    """Return the arrays of an Imu; a field whose covariance is marked absent is None.

    Absent fields are passed through to the outputs as they are, so their numbers are
    checked here (ConversionError); the converter checks the ones it converts.
    """
    q_cov = covariance_from_msg(msg.orientation_covariance, 3, 'orientation covariance')
    w_cov = covariance_from_msg(msg.angular_velocity_covariance, 3,
                                'angular velocity covariance')
    a_cov = covariance_from_msg(msg.linear_acceleration_covariance, 3,
                                'linear acceleration covariance')
    q = quaternion_from_msg(msg.orientation)
    w = vector_from_msg(msg.angular_velocity)
    a = vector_from_msg(msg.linear_acceleration)
    for name, value, cov in (('orientation', q, q_cov), ('angular velocity', w, w_cov),
                             ('linear acceleration', a, a_cov)):
        if cov is None:
            _check_passed_through(value, name)
    return ImuState(q=None if q_cov is None else q, w=None if w_cov is None else w,
                    a=None if a_cov is None else a, q_cov=q_cov, w_cov=w_cov, a_cov=a_cov)


def imu_from_state(source: Imu, state: ImuState, frame_id: str, out: Imu | None = None) -> Imu:
    """Fill `out` (or a new Imu) with `source`'s stamp and `state`; absent fields copied.

    Written by value, like odometry_from_state, so that `out` can be reused.
    """
    out = Imu() if out is None else out
    _copy_stamp(source, out)
    out.header.frame_id = frame_id
    quaternion_to_msg(quaternion_from_msg(source.orientation) if state.q is None else state.q,
                      out.orientation)
    vector_to_msg(vector_from_msg(source.angular_velocity) if state.w is None else state.w,
                  out.angular_velocity)
    vector_to_msg(vector_from_msg(source.linear_acceleration) if state.a is None
                  else state.a, out.linear_acceleration)
    out.orientation_covariance = _covariance_to_msg(state.q_cov, source.orientation_covariance)
    out.angular_velocity_covariance = _covariance_to_msg(
        state.w_cov, source.angular_velocity_covariance)
    out.linear_acceleration_covariance = _covariance_to_msg(
        state.a_cov, source.linear_acceleration_covariance)
    return out
