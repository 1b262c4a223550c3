"""The message boundary: quaternion order, and objects through the same decision as bytes."""

from __future__ import annotations

from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import serialize_message

from frame_converter.conversions import from_cdr, quaternion_from_msg, quaternion_to_msg, \
    to_cdr
from messages import make_odom


def test_quaternion_order_is_converted_once_each_way():
    msg = make_odom([7e6, 0, 0], q_xyzw=(0.1, 0.2, 0.3, 0.9))
    q = quaternion_from_msg(msg.pose.pose.orientation)
    np.testing.assert_array_equal(q, [0.9, 0.1, 0.2, 0.3])   # (w, x, y, z) inside
    quaternion_to_msg(q, msg.pose.pose.orientation)
    o = msg.pose.pose.orientation
    assert (o.x, o.y, o.z, o.w) == (0.1, 0.2, 0.3, 0.9)


def test_an_object_is_its_serialized_bytes_and_back():
    msg = make_odom([7e6, 1.0, 2.0], v=[1.0, 0.0, 0.0], t=5.0, child_frame_id='a',
                    pose_cov=np.eye(6))
    data = to_cdr(msg)
    assert data == serialize_message(msg) and to_cdr(data) is data
    back = from_cdr('odom', data)
    assert isinstance(back, Odometry) and back == msg
    assert from_cdr('imu', None) is None
