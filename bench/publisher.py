"""The benchmark's publisher process: ECEF Odometry or Imu at a paced rate, or a burst.

One publisher per target namespace (`--namespaces relay,node,...`: /<ns>/ecef/odom and
/<ns>/ecef/imu), reliable, `--depth` deep. The messages are serialized once; each send
writes CLOCK_MONOTONIC into the header stamp of the bytes and publishes them raw, so the
publisher costs little of the CPU the target and the subscriber need, and the subscriber
reads the latency off the stamp (the node and the relays keep stamps).

Commands on stdin, one answer line each on stdout:
  `send NS KIND RATE N`  N messages to /NS/ecef/KIND at RATE per second (0: as fast as
                         possible); answers `sent N SECONDS`. An Imu send is preceded by
                         one Odometry (the node needs r and v for the ECI acceleration).
  `matched`              `matched {topic: subscription count, ...}` (JSON)
  `quit`
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time

from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu

import frame_converter as fc
from frame_converter.conversions import quaternion_to_msg, vector_to_msg

STAMP_OFFSET = 4    # CDR: the 4-byte encapsulation header, then header.stamp (int32, uint32)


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


class Template:
    """A serialized message whose stamp is rewritten in place for each send."""

    def __init__(self, msg: Odometry | Imu) -> None:
        self.buffer = bytearray(serialize_message(msg))
        if self.buffer[1] != 1:
            raise RuntimeError('expected little-endian CDR from serialize_message')

    def stamped(self) -> bytes:
        sec, nanosec = divmod(time.monotonic_ns(), 10 ** 9)
        struct.pack_into('<iI', self.buffer, STAMP_OFFSET, sec, nanosec)
        return bytes(self.buffer)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--namespaces', default='node')
    parser.add_argument('--depth', type=int, default=10)
    args, ros_args = parser.parse_known_args()
    # No rclpy signal handlers: SIGTERM or SIGINT from the harness ends the process.
    rclpy.init(args=[sys.argv[0], *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('bench_publisher')
    pubs = {}
    for ns in args.namespaces.split(','):
        for kind, msg_type in (('odom', Odometry), ('imu', Imu)):
            qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
            pubs[ns, kind] = node.create_publisher(msg_type, f'/{ns}/ecef/{kind}', qos)
    templates = {'odom': Template(odometry()), 'imu': Template(imu())}
    print('ready', flush=True)
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == 'quit':
            break
        if words[0] == 'matched':
            counts = {p.topic_name: p.get_subscription_count() for p in pubs.values()}
            print('matched ' + json.dumps(counts), flush=True)
            continue
        ns, kind, rate, n = words[1], words[2], float(words[3]), int(words[4])
        pub, template = pubs[ns, kind], templates[kind]
        if kind == 'imu':
            # The ECI acceleration needs r and v: one Odometry first, as a GNSS would give.
            pubs[ns, 'odom'].publish(templates['odom'].stamped())
            time.sleep(0.2)
        start = time.perf_counter()
        if rate <= 0:
            for _ in range(n):
                pub.publish(template.stamped())
        else:
            # Paced in 0.5 ms steps: publish what is due, then sleep, so that the
            # publisher does not spin a core the target and the subscriber need.
            k = 0
            while k < n:
                due = min(n, int((time.perf_counter() - start) * rate) + 1)
                while k < due:
                    pub.publish(template.stamped())
                    k += 1
                time.sleep(0.0005)
        print(f'sent {n} {time.perf_counter() - start:.6f}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
