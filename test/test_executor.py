"""What spins the node: rclpy's EventsExecutor by default, rclpy.spin on request.

In-process: spin_until_shutdown on a thread of its own, a probe on another Context talking
to it, then the node's Context shut down from outside, as a signal does. The installed
executable with either executor is in test_robustness.py (bursts, SIGINT, SIGTERM).
"""

from __future__ import annotations

import threading
import time
from typing import Any

from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from frame_converter import spinning
from frame_converter.node import FrameConverterNode
from node_harness import Harness
from frame_converter.parameters import PARAMETERS
from frame_converter.spinning import EXECUTORS, spin_until_shutdown
from frame_converter.processes import SpinningNode
from messages import make_odom

N = 200
# Every queue as deep as the burst: it must not outrun a probe that shares this process's
# GIL with the node.
RELIABLE = QoSProfile(depth=N, reliability=ReliabilityPolicy.RELIABLE)
TIMEOUT = 20.0   # s, discovery and delivery
R = [4000000.0, 2900000.0, 4000000.0]


def test_this_rclpy_has_the_events_executor():
    # The pinned Jazzy rclpy (7.1.5) has it: the fallback to rclpy.spin must not be what
    # every other test silently runs.
    assert spinning.EventsExecutor is not None
    assert PARAMETERS['executor'][0] == 'events' and EXECUTORS == ('events', 'single_threaded')


def _wait(done: Any, timeout: float = TIMEOUT) -> bool:
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        time.sleep(0.01)
    return bool(done())


@pytest.mark.parametrize('events', [True, False])
def test_spin_until_shutdown_converts_then_stops_when_the_context_shuts_down(events):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = FrameConverterNode(context=context, parameter_overrides=[
        rclpy.parameter.Parameter('outputs', value=['ned']),
        rclpy.parameter.Parameter('qos_overrides./ecef/odom.subscription.depth', value=N),
        rclpy.parameter.Parameter('qos_overrides./ned/odom.publisher.depth', value=N)])
    probe = SpinningNode('executor_probe')
    received: list[Odometry] = []
    sub = probe.node.create_subscription(Odometry, '/ned/odom', received.append, RELIABLE)
    pub = probe.node.create_publisher(Odometry, '/ecef/odom', RELIABLE)
    probe.start()
    spinner = threading.Thread(target=spin_until_shutdown, args=(node, events), daemon=True)
    spinner.start()
    try:
        assert _wait(lambda: pub.get_subscription_count() > 0
                     and sub.get_publisher_count() > 0), 'discovery timed out'
        # One message through first: the reliable handshake can lose a burst's first ones.
        assert _wait(lambda: pub.publish(make_odom(R, t=(99, 0))) or bool(received))
        for k in range(N):
            pub.publish(make_odom(R, t=(100, k)))

        def burst() -> list[int]:
            return [m.header.stamp.nanosec for m in received if m.header.stamp.sec == 100]
        assert _wait(lambda: len(burst()) >= N)
        assert burst() == list(range(N)) and not node.pipeline.dropped
    finally:
        rclpy.try_shutdown(context=context)
        spinner.join(timeout=spinning.SPIN_SLICE + 5.0)
        probe.close()
        node.destroy_node()
    assert not spinner.is_alive(), 'spin_until_shutdown did not return after the shutdown'


def test_an_unknown_executor_is_refused():
    with pytest.raises(ValueError, match="executor:='multi'; executor takes a string"):
        Harness({'executor': 'multi'})
