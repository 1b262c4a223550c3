"""The boundary between ROS messages and the compiled core: the only module that reads them.

The core decides a message from its serialized CDR bytes (the node subscribes raw), read
and written by the compiled codec (_cdr.pxd) into the core's flat buffers. A message object
(library users, tests) takes the same call: `to_cdr` serializes it as rclpy's publish()
would, and `from_cdr` makes an output object of the output's bytes. ROS quaternions are
(x, y, z, w), the core's (w, x, y, z): the codec's field table converts a message's; the
helpers `quaternion_from_msg` / `quaternion_to_msg` are for code that builds messages
itself (the demo, the benchmarks). `tf_message` makes the tf2_msgs/TFMessage of the
pipeline's transforms; TF_MESSAGE is None where tf2_msgs cannot be imported.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu

try:
    from tf2_msgs.msg import TFMessage
    from geometry_msgs.msg import TransformStamped
except ImportError:   # tf2_msgs is an exec_depend of publish_tf only
    TF_MESSAGE: Any = None
else:
    TF_MESSAGE = TFMessage

__all__ = ['quaternion_from_msg', 'quaternion_to_msg', 'vector_from_msg', 'vector_to_msg',
           'NOT_PROVIDED', 'RAW', 'MESSAGE_TYPES', 'to_cdr', 'from_cdr', 'TF_MESSAGE',
           'tf_message']

# nav_msgs / sensor_msgs: a covariance whose element 0 is -1 marks its field as absent.
NOT_PROVIDED = -1.0
# What the core reads as CDR bytes as it is.
RAW = (bytes, bytearray, memoryview)
MESSAGE_TYPES = {'odom': Odometry, 'imu': Imu}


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


def to_cdr(msg: Any) -> Any:
    """Return a message's CDR bytes: bytes-like input as it is, an object serialized."""
    return msg if isinstance(msg, RAW) else serialize_message(msg)


def from_cdr(kind: str, data: bytes | None) -> Any:
    """Return the message object (kind 'odom' or 'imu') of an output's CDR bytes."""
    return None if data is None else deserialize_message(data, MESSAGE_TYPES[kind])


def tf_message(transforms: Sequence[Any]) -> Any:
    """Return the tf2_msgs/TFMessage of pipeline.Transform values (rotation (w, x, y, z)).

    Raises RuntimeError where tf2_msgs cannot be imported.
    """
    if TF_MESSAGE is None:
        raise RuntimeError('tf2_msgs cannot be imported')
    out = []
    for t in transforms:
        msg = TransformStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = t.sec, t.nanosec
        msg.header.frame_id, msg.child_frame_id = t.parent, t.child
        vector_to_msg(t.translation, msg.transform.translation)
        quaternion_to_msg(t.rotation, msg.transform.rotation)
        out.append(msg)
    return TF_MESSAGE(transforms=out)
