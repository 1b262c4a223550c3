"""In-process harness: the node under test and a probe node on one Context and executor."""

from __future__ import annotations

import time
from typing import Any, Callable

from nav_msgs.msg import Odometry
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import Imu

from frame_converter.node import FrameConverterNode

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
DISCOVERY_TIMEOUT = 10.0   # s
RECEIVE_TIMEOUT = 5.0      # s


class Harness:
    """Own a Context with a FrameConverterNode and a probe that talks to it."""

    def __init__(self, parameters: dict[str, Any] | None = None,
                 cli_args: list[str] | None = None, namespace: str | None = None,
                 probe_namespace: str | None = None) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        overrides = [rclpy.parameter.Parameter(k, value=v) for k, v in (parameters or {}).items()]
        kwargs: dict[str, Any] = {'context': self.context, 'parameter_overrides': overrides}
        if cli_args is not None:
            kwargs['cli_args'] = cli_args
        if namespace is not None:
            kwargs['namespace'] = namespace
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node: FrameConverterNode | None = None
        self.probe = rclpy.create_node('probe', context=self.context,
                                       namespace=probe_namespace or namespace or '')
        try:
            self.node = FrameConverterNode(**kwargs)
        except BaseException:
            self.close()
            raise
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.inbox: dict[str, list[Any]] = {}
        self._waiting: tuple[Future, dict[str, int]] | None = None
        self.odom_pub = self.probe.create_publisher(Odometry, 'ecef/odom', RELIABLE)
        self.imu_pub = self.probe.create_publisher(Imu, 'ecef/imu', RELIABLE)

    def listen(self, topic: str, msg_type: Any, raw: bool = False, depth: int = 100) -> None:
        """Collect every message on `topic` into self.inbox[topic] (raw: its CDR bytes).

        Reliable, keeping the last `depth`.
        """
        self.inbox[topic] = []

        def store(msg: Any) -> None:
            self.inbox[topic].append(msg)
            self._check_waiting()

        self.probe.create_subscription(msg_type, topic, store,
                                       QoSProfile(depth=depth, reliability=RELIABLE.reliability),
                                       raw=raw)

    def _check_waiting(self) -> None:
        if self._waiting is None:
            return
        future, wanted = self._waiting
        if all(len(self.inbox[t]) >= n for t, n in wanted.items()) and not future.done():
            future.set_result(True)

    def wait_connected(self, timeout: float = DISCOVERY_TIMEOUT) -> None:
        """Spin until every publisher and subscription of the probe has its peer."""
        future = Future()

        def poll() -> None:
            pubs_ok = all(p.get_subscription_count() > 0 for p in (self.odom_pub, self.imu_pub))
            subs_ok = all(s.get_publisher_count() > 0 for s in self.probe.subscriptions)
            if pubs_ok and subs_ok and not future.done():
                future.set_result(True)

        timer = self.probe.create_timer(0.01, poll)
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        self.probe.destroy_timer(timer)
        assert future.done(), 'discovery timed out'

    def exchange(self, msgs: list[Any], expect: dict[str, int],
                 timeout: float = RECEIVE_TIMEOUT) -> dict[str, list[Any]]:
        """Publish `msgs` in order and spin until each topic in `expect` got that many more.

        Returns the new messages per topic; raises AssertionError on timeout.
        """
        start = {t: len(self.inbox[t]) for t in self.inbox}
        wanted = {t: start[t] + n for t, n in expect.items()}
        future = Future()
        self._waiting = (future, wanted)
        for msg in msgs:
            (self.odom_pub if isinstance(msg, Odometry) else self.imu_pub).publish(msg)
        if all(n == start[t] for t, n in wanted.items()):
            # Expecting nothing: give the node time to (not) answer.
            self.spin_for(0.3)
        else:
            self._check_waiting()
            self.executor.spin_until_future_complete(future, timeout_sec=timeout)
            assert future.done(), f'timed out waiting for {expect}: got ' + str(
                {t: len(self.inbox[t]) - start[t] for t in self.inbox})
        self._waiting = None
        return {t: self.inbox[t][start[t]:] for t in self.inbox}

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Spin until done() holds or `timeout` seconds pass; return done()."""
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return done()

    def spin_for(self, seconds: float) -> None:
        """Spin the executor for `seconds`."""
        future = Future()
        timer = self.probe.create_timer(seconds, lambda: future.set_result(True))
        self.executor.spin_until_future_complete(future, timeout_sec=seconds + 5.0)
        self.probe.destroy_timer(timer)

    def close(self) -> None:
        """Destroy both nodes and shut the context down."""
        if self.node is not None:
            self.node.destroy_node()
        self.probe.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
