"""The boundary between ROS messages and the compiled core: the only module that reads them.

The core decides a message from its serialized CDR bytes (the node subscribes raw), read
and written by the compiled codec (_cdr.pxd) into the core's flat buffers. A message object
(library users, tests) takes the same call: `to_cdr` serializes it as rclpy's publish()
would, and `from_cdr` makes an output object of the output's bytes. ROS quaternions are
(x, y, z, w), the core's (w, x, y, z): the codec's field table converts a message's; the
helpers `quaternion_from_msg` / `quaternion_to_msg` are for code that builds messages
itself (the demo, the benchmarks). `tf_cdr` writes the tf2_msgs/TFMessage of the
pipeline's transforms as CDR bytes; TF_MESSAGE is None where tf2_msgs cannot be imported.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from . import _cdr

try:
    from tf2_msgs.msg import TFMessage
except ImportError:   # tf2_msgs is an exec_depend of publish_tf only
    TF_MESSAGE: Any = None
else:
    TF_MESSAGE = TFMessage

__all__ = ['quaternion_from_msg', 'quaternion_to_msg', 'vector_from_msg', 'vector_to_msg',
           'NOT_PROVIDED', 'RAW', 'MESSAGE_TYPES', 'INPUT_TYPES', 'origin_fix', 'to_cdr',
           'from_cdr', 'TF_MESSAGE', 'tf_cdr']

# nav_msgs / sensor_msgs: a covariance whose element 0 is -1 marks its field as absent.
NOT_PROVIDED = -1.0
# What the core reads as CDR bytes as it is.
RAW = (bytes, bytearray, memoryview)
# By kind: the outputs' types (a NavSatFix gives position-only Odometry, an Odometry `fix`)
# and the inputs'.
MESSAGE_TYPES = {'odom': Odometry, 'imu': Imu, 'gnss': Odometry, 'fix': NavSatFix}
INPUT_TYPES = {'odom': Odometry, 'imu': Imu, 'gnss': NavSatFix}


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
    """Return the message object (kind 'odom', 'imu', 'gnss' or 'fix') of an output's bytes."""
    return None if data is None else deserialize_message(data, MESSAGE_TYPES[kind])


def tf_cdr(transforms: Sequence[Any]) -> bytes:
    """Return the CDR bytes (XCDR1, little endian) of the tf2_msgs/TFMessage of transforms.

    transforms: pipeline.Transform values (rotation (w, x, y, z), written x, y, z, w). The
    compiled writer the data plane's /tf uses (_cdr.pxd's write_tf_message): the same
    message, in as many bytes, as rclpy's serialize_message writes (tested; its padding
    bytes are left unset, these are zero), with no message object.
    """
    return _cdr.encode_tf(transforms)


def origin_fix(settings: Any, stamp: tuple[int, int]) -> NavSatFix:
    """Return the origin of `settings` (converter.Settings) as the `origin` topic's message.

    A NavSatFix framed by the NED frame whose origin it is, status STATUS_FIX, covariance
    UNKNOWN: latitude, longitude (degrees) and altitude (m above the ellipsoid) as the
    parameters hold them.
    """
    msg = NavSatFix()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = settings.ned_frame_id
    msg.status.status = NavSatStatus.STATUS_FIX
    msg.latitude, msg.longitude = settings.latitude, settings.longitude
    msg.altitude = settings.altitude
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    return msg
