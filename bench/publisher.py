"""The benchmark's publisher process: ECEF Odometry or Imu at a paced rate, on command.

Reads lines from stdin: `odom RATE N` or `imu RATE N` publishes N messages at RATE per
second, each stamped with CLOCK_MONOTONIC at its send (the node keeps stamps, so the
subscriber reads the latency off them), and answers `sent N SECONDS`; `quit` ends.
"""

from __future__ import annotations

import sys
import time

from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

import frame_converter as fc
from frame_converter.conversions import quaternion_to_msg, vector_to_msg


def odometry() -> Odometry:
    msg = Odometry()
    msg.header.frame_id = 'earth'
    msg.child_frame_id = 'base_link'
    vector_to_msg(fc.geodetic2ecef(0.8, 0.2, 120.0), msg.pose.pose.position)
    quaternion_to_msg(fc.dcm2quat(fc.euler2dcm(0.1, 0.2, 0.3)), msg.pose.pose.orientation)
    vector_to_msg(np.array([10.0, 0.5, -0.2]), msg.twist.twist.linear)
    vector_to_msg(np.array([0.01, -0.02, 0.1]), msg.twist.twist.angular)
    msg.pose.covariance = np.diag([0.5, 0.5, 1.0, 1e-4, 1e-4, 4e-4]).ravel()
    msg.twist.covariance = np.diag([0.01, 0.01, 0.02, 1e-6, 1e-6, 1e-6]).ravel()
    return msg


def imu() -> Imu:
    msg = Imu()
    msg.header.frame_id = 'earth'
    quaternion_to_msg(fc.dcm2quat(fc.euler2dcm(0.1, 0.2, 0.3)), msg.orientation)
    vector_to_msg(np.array([0.01, -0.02, 0.1]), msg.angular_velocity)
    vector_to_msg(np.array([0.3, -0.1, 0.05]), msg.linear_acceleration)
    msg.orientation_covariance = np.diag([1e-4, 1e-4, 4e-4]).ravel()
    msg.angular_velocity_covariance = np.diag([1e-6] * 3).ravel()
    msg.linear_acceleration_covariance = np.diag([1e-3] * 3).ravel()
    return msg


def stamp_now(msg: Odometry | Imu) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.monotonic_ns(), 10 ** 9)


def main() -> int:
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {'odom': node.create_publisher(Odometry, 'ecef/odom', qos),
            'imu': node.create_publisher(Imu, 'ecef/imu', qos)}
    templates = {'odom': odometry(), 'imu': imu()}
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print('error no subscriber', flush=True)
            return 1
        time.sleep(0.05)
    print('ready', flush=True)
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == 'quit':
            break
        kind, rate, n = words[0], float(words[1]), int(words[2])
        pub, msg = pubs[kind], templates[kind]
        if kind == 'imu':
            # The ECI acceleration needs r and v: one Odometry first, as a GNSS would give.
            stamp_now(templates['odom'])
            pubs['odom'].publish(templates['odom'])
            time.sleep(0.2)
        # Paced in 0.5 ms steps: publish what is due, then sleep, so that the publisher
        # does not spin a core the node and the subscriber need.
        start = time.perf_counter()
        k = 0
        while k < n:
            due = min(n, int((time.perf_counter() - start) * rate) + 1)
            while k < due:
                stamp_now(msg)
                pub.publish(msg)
                k += 1
            time.sleep(0.0005)
        print(f'sent {n} {time.perf_counter() - start:.6f}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
