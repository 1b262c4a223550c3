"""Build input messages and read outputs back as arrays, for the node tests."""

from __future__ import annotations

from typing import Any, Sequence

from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import Imu

IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)


def stamp(msg: Any, t: float | tuple[int, int]) -> None:
    if isinstance(t, tuple):
        msg.header.stamp.sec, msg.header.stamp.nanosec = t
    else:
        sec = int(np.floor(t))
        msg.header.stamp.sec = sec
        msg.header.stamp.nanosec = int(round((t - sec) * 1e9))


def make_odom(r: Sequence[float], v: Sequence[float] = (0.0, 0.0, 0.0),
              w: Sequence[float] = (0.0, 0.0, 0.0), q_xyzw: Sequence[float] = IDENTITY_XYZW,
              t: float | tuple[int, int] = 0.0, frame_id: str = 'earth',
              child_frame_id: str = 'base_link', pose_cov: Any = None,
              twist_cov: Any = None) -> Odometry:
    msg = Odometry()
    stamp(msg, t)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = (float(x) for x in r)
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = \
        (float(x) for x in q_xyzw)
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = (float(x) for x in v)
    tw.angular.x, tw.angular.y, tw.angular.z = (float(x) for x in w)
    if pose_cov is not None:
        msg.pose.covariance = np.asarray(pose_cov, dtype=float).ravel()
    if twist_cov is not None:
        msg.twist.covariance = np.asarray(twist_cov, dtype=float).ravel()
    return msg


def make_imu(q_xyzw: Sequence[float] = IDENTITY_XYZW, w: Sequence[float] = (0.0, 0.0, 0.0),
             a: Sequence[float] = (0.0, 0.0, 0.0), t: float | tuple[int, int] = 0.0,
             frame_id: str = 'earth', q_cov: Any = None, w_cov: Any = None,
             a_cov: Any = None) -> Imu:
    msg = Imu()
    stamp(msg, t)
    msg.header.frame_id = frame_id
    o = msg.orientation
    o.x, o.y, o.z, o.w = (float(x) for x in q_xyzw)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = \
        (float(x) for x in w)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = \
        (float(x) for x in a)
    for field, cov in (('orientation_covariance', q_cov), ('angular_velocity_covariance', w_cov),
                       ('linear_acceleration_covariance', a_cov)):
        if cov is not None:
            setattr(msg, field, np.asarray(cov, dtype=float).ravel())
    return msg


def vec(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def quat_wxyz(q: Any) -> np.ndarray:
    return np.array([q.w, q.x, q.y, q.z])


def wxyz_to_xyzw(q: Sequence[float]) -> tuple[float, float, float, float]:
    return (float(q[1]), float(q[2]), float(q[3]), float(q[0]))


def odom_arrays(msg: Odometry) -> dict[str, np.ndarray]:
    return {'r': vec(msg.pose.pose.position), 'q': quat_wxyz(msg.pose.pose.orientation),
            'v': vec(msg.twist.twist.linear), 'w': vec(msg.twist.twist.angular),
            'pose_cov': np.asarray(msg.pose.covariance).reshape(6, 6),
            'twist_cov': np.asarray(msg.twist.covariance).reshape(6, 6)}


def all_finite(msg: Any) -> bool:
    if isinstance(msg, Odometry):
        a = odom_arrays(msg)
        return all(np.all(np.isfinite(x)) for x in a.values())
    values = [quat_wxyz(msg.orientation), vec(msg.angular_velocity),
              vec(msg.linear_acceleration), msg.orientation_covariance,
              msg.angular_velocity_covariance, msg.linear_acceleration_covariance]
    return all(np.all(np.isfinite(np.asarray(x))) for x in values)
