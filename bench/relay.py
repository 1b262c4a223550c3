"""The benchmark's baselines: pass-through relays with the node's topics, QoS and publishers.

It subscribes to ecef/odom and ecef/imu exactly as frame_converter does (the same QoS,
the same qos_overrides parameters) and republishes each message unchanged on as many output
topics as the node publishes, so that the difference between the two is frame_converter's
own work. `--raw`: the floor, a relay that never builds message objects (subscribes with
raw=True and publishes the received serialized bytes). `--executor`: what spins it, as the
node's `executor` parameter chooses (frame_converter.spinning's own spin): `single_threaded`
(rclpy.spin, the default: the baseline users know) or `events` (rclpy's EventsExecutor, what
the node spins on; with --raw, the floor of any rclpy node spun as the node is).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from nav_msgs.msg import Odometry
import rclpy
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu

from frame_converter.qos import imu_input_qos, INPUT_DEPTH, reliable_qos
from frame_converter.spinning import EXECUTORS, spin_until_shutdown


class Relay(Node):
    """Republish ecef/odom and ecef/imu unchanged on <output>/odom and <output>/imu."""

    def __init__(self, outputs: list[str], raw: bool = False) -> None:
        super().__init__('raw_relay' if raw else 'relay')
        overrides = QoSOverridingOptions.with_default_policies()
        self.odom_pubs = [self.create_publisher(Odometry, f'{o}/odom', reliable_qos(),
                                                qos_overriding_options=overrides)
                          for o in outputs]
        self.imu_pubs = [self.create_publisher(Imu, f'{o}/imu', reliable_qos(),
                                               qos_overriding_options=overrides)
                         for o in outputs]
        self.create_subscription(Odometry, 'ecef/odom', self.on_odom,
                                 reliable_qos(INPUT_DEPTH),
                                 qos_overriding_options=overrides, raw=raw)
        self.create_subscription(Imu, 'ecef/imu', self.on_imu, imu_input_qos(),
                                 qos_overriding_options=overrides, raw=raw)

    def on_odom(self, msg: Any) -> None:
        for pub in self.odom_pubs:
            pub.publish(msg)

    def on_imu(self, msg: Any) -> None:
        for pub in self.imu_pubs:
            pub.publish(msg)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--outputs', default='eci,ned')
    parser.add_argument('--raw', action='store_true', help='pass serialized bytes through')
    parser.add_argument('--executor', choices=EXECUTORS, default='single_threaded',
                        help='what spins the relay (default: rclpy.spin)')
    args, ros_args = parser.parse_known_args()
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = Relay(args.outputs.split(','), args.raw)
    try:
        spin_until_shutdown(node, events=args.executor == 'events')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
