"""Build input messages and read outputs back as arrays, for the node tests."""

from __future__ import annotations

from typing import Any, Sequence

from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import Imu

from frame_converter import _pipeline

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


# The core's flat buffers (ODOM_*, IMU_* layouts) read from a message and written back,
# independently of the codec: the reference the codec is checked against.
def odometry_to_buffer(msg: Odometry) -> np.ndarray:
    p, t = msg.pose, msg.twist
    buf = np.empty(_pipeline.ODOM_SIZE)
    buf[:_pipeline.ODOM_POSE_COV] = (*vec(p.pose.position), *quat_wxyz(p.pose.orientation),
                                 *vec(t.twist.linear), *vec(t.twist.angular))
    buf[_pipeline.ODOM_POSE_COV:_pipeline.ODOM_TWIST_COV] = p.covariance
    buf[_pipeline.ODOM_TWIST_COV:] = t.covariance
    return buf


def odometry_from_row(source: Odometry, row: np.ndarray, frame_id: str) -> Odometry:
    out = Odometry()
    out.header.stamp = source.header.stamp
    out.header.frame_id, out.child_frame_id = frame_id, source.child_frame_id
    p, t = out.pose.pose, out.twist.twist
    p.position.x, p.position.y, p.position.z = row[0:3].tolist()
    p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z = row[3:7].tolist()
    t.linear.x, t.linear.y, t.linear.z = row[7:10].tolist()
    t.angular.x, t.angular.y, t.angular.z = row[10:13].tolist()
    out.pose.covariance = row[_pipeline.ODOM_POSE_COV:_pipeline.ODOM_TWIST_COV]
    out.twist.covariance = row[_pipeline.ODOM_TWIST_COV:]
    return out


def imu_to_buffer(msg: Imu) -> np.ndarray:
    buf = np.empty(_pipeline.IMU_SIZE)
    buf[:_pipeline.IMU_Q_COV] = (*quat_wxyz(msg.orientation), *vec(msg.angular_velocity),
                             *vec(msg.linear_acceleration))
    buf[_pipeline.IMU_Q_COV:_pipeline.IMU_W_COV] = msg.orientation_covariance
    buf[_pipeline.IMU_W_COV:_pipeline.IMU_A_COV] = msg.angular_velocity_covariance
    buf[_pipeline.IMU_A_COV:] = msg.linear_acceleration_covariance
    return buf


def imu_from_row(source: Imu, row: np.ndarray, frame_id: str) -> Imu:
    out = Imu()
    out.header.stamp = source.header.stamp
    out.header.frame_id = frame_id
    o = out.orientation
    o.w, o.x, o.y, o.z = row[0:4].tolist()
    v, a = out.angular_velocity, out.linear_acceleration
    v.x, v.y, v.z = row[4:7].tolist()
    a.x, a.y, a.z = row[7:10].tolist()
    out.orientation_covariance = row[_pipeline.IMU_Q_COV:_pipeline.IMU_W_COV]
    out.angular_velocity_covariance = row[_pipeline.IMU_W_COV:_pipeline.IMU_A_COV]
    out.linear_acceleration_covariance = row[_pipeline.IMU_A_COV:]
    return out


# --- tf2_msgs/TFMessage ---------------------------------------------------------------

def padding(transforms: Any) -> set[int]:
    """Return the offsets of a TFMessage's padding bytes (XCDR1), from its frame ids."""
    def align(pos: int, a: int) -> int:   # alignment counts from the payload (byte 4)
        return pos + (-(pos - 4) % a)
    found: set[int] = set()
    pos = 8   # the encapsulation and the sequence's length
    for t in transforms:
        pos += 8   # the stamp: aligned, after the length or the float64s before it
        for name, a in ((t.parent, 4), (t.child, 8)):
            pos += 4 + len(name.encode()) + 1
            found.update(range(pos, align(pos, a)))   # to the next length, the float64s
            pos = align(pos, a)
        pos += 56
    return found


def assert_same_but_padding(ours: bytes, rclpys: bytes, transforms: Any) -> None:
    """Assert two TFMessages' bytes are equal but for padding, which ours has zero."""
    assert len(ours) == len(rclpys)
    pads = padding(transforms)
    assert [k for k in range(len(ours)) if k not in pads and ours[k] != rclpys[k]] == []
    assert all(ours[k] == 0 for k in pads)


def tf_message(transforms: Any) -> Any:
    """Return the TFMessage object of pipeline transforms, as rclpy's users build it."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
    msg = TFMessage()
    for t in transforms:
        out = TransformStamped()
        out.header.stamp.sec, out.header.stamp.nanosec = t.sec, t.nanosec
        out.header.frame_id, out.child_frame_id = t.parent, t.child
        v, q = out.transform.translation, out.transform.rotation
        v.x, v.y, v.z = t.translation
        q.w, q.x, q.y, q.z = t.rotation
        msg.transforms.append(out)
    return msg
