"""The message boundary: quaternion order, -1 markers, and refilled output messages."""

from __future__ import annotations

import numpy as np

from frame_converter.conversions import imu_from_row, imu_to_buffer, odometry_from_row, \
    odometry_to_buffer, quaternion_from_msg, quaternion_to_msg
from messages import make_imu, make_odom, quat_wxyz


def test_quaternion_order_is_converted_once_each_way():
    msg = make_odom([7e6, 0, 0], q_xyzw=(0.1, 0.2, 0.3, 0.9))
    q = quaternion_from_msg(msg.pose.pose.orientation)
    np.testing.assert_array_equal(q, [0.9, 0.1, 0.2, 0.3])   # (w, x, y, z) inside
    quaternion_to_msg(q, msg.pose.pose.orientation)
    o = msg.pose.pose.orientation
    assert (o.x, o.y, o.z, o.w) == (0.1, 0.2, 0.3, 0.9)


def test_a_refilled_output_never_aliases_an_input():
    marker = np.zeros(9)
    marker[0] = -1.0
    first = make_imu(q_xyzw=(0.0, 0.0, 0.0, 0.0), w=[1.0, 2.0, 3.0], t=1.0, q_cov=marker)
    second = make_imu(q_xyzw=(0.0, 0.0, 0.6, 0.8), w=[4.0, 5.0, 6.0], t=2.0)
    out = imu_from_row(first, imu_to_buffer(first, False)[0], 'x')
    assert quat_wxyz(out.orientation).tolist() == [0.0, 0.0, 0.0, 0.0]   # absent: copied
    imu_from_row(second, imu_to_buffer(second, False)[0], 'x', out)
    assert quat_wxyz(out.orientation).tolist() == [0.8, 0.0, 0.0, 0.6]
    assert quat_wxyz(first.orientation).tolist() == [0.0, 0.0, 0.0, 0.0]   # untouched
    assert out.header.stamp.sec == 2 and first.header.stamp.sec == 1


def test_odometry_refill_writes_every_field():
    a = make_odom([7e6, 1.0, 2.0], v=[1.0, 0.0, 0.0], t=5.0, child_frame_id='a',
                  pose_cov=np.eye(6))
    b = make_odom([6e6, 3.0, 4.0], v=[0.0, 2.0, 0.0], t=6.0, child_frame_id='b')
    out = odometry_from_row(a, odometry_to_buffer(a)[0], 'eci')
    odometry_from_row(b, odometry_to_buffer(b)[0], 'eci', out)
    assert out.child_frame_id == 'b' and out.header.stamp.sec == 6
    assert out.pose.pose.position.x == 6e6 and out.twist.twist.linear.y == 2.0
    np.testing.assert_array_equal(out.pose.covariance, np.zeros(36))
