"""Robustness: bursts, parameter abuse, shutdown under load, two nodes, a memory soak.

Bursts and signals go to the installed executable in its own process; parameters go
through the node's services, as `ros2 param set` sends them.
"""

from __future__ import annotations

import math
from pathlib import Path
import signal
import threading
import time
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

import frame_converter as fc
from frame_converter.processes import processes_using, SpinningNode, start_node, stop_node
from frame_converter.node import FrameConverterNode
from frame_converter.spinning import EXECUTORS
from messages import all_finite, make_imu, make_odom, vec
from node_harness import Harness

BURST = 10_000
SOAK = 100_000
SOAK_WARM_UP = 10_000
RSS_GROWTH_BOUND = 8 * 1024   # kB over the 90,000 messages after warm-up
DEPTH = BURST   # the depth the README recommends for a burst: all of it
CONNECT_TIMEOUT = 30.0   # s
DELIVERY_TIMEOUT = 120.0   # s
R = [4000000.0, 2900000.0, 4000000.0]


def burst_qos_args(*topics: str) -> list[str]:
    args = []
    for topic, kind in topics:
        args += ['-p', f'qos_overrides./{topic}.{kind}.reliability:=reliable',
                 '-p', f'qos_overrides./{topic}.{kind}.depth:={DEPTH}']
    return args


class ExternalProbe(SpinningNode):
    """A probe in this process, spun by a thread, talking to a node in another process."""

    def __init__(self, out_topic: str, msg_type: Any, in_topic: str) -> None:
        super().__init__('burst_probe')
        qos = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.received: list[Any] = []
        self.sub = self.node.create_subscription(msg_type, out_topic, self.received.append, qos)
        self.pub = self.node.create_publisher(
            Imu if in_topic.endswith('imu') else Odometry, in_topic, qos)
        self.start()

    def wait(self, done: Any, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            time.sleep(0.01)
        return bool(done())

    def wait_connected(self, proc: Any) -> None:
        assert self.wait(lambda: proc.poll() is None and self.pub.get_subscription_count() > 0
                         and self.sub.get_publisher_count() > 0, CONNECT_TIMEOUT), \
            'discovery timed out'


def node_rss_kb(pid: int) -> int:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    raise AssertionError('no VmRSS')


def imu_stream(n: int, start: int = 0) -> list[Imu]:
    # ECEF-framed Imu, one stamp each (nanoseconds carry the sequence number).
    return [make_imu(w=[0.0, 0.0, 1e-3], a=[0.1, 0.2, 0.3], t=(100, 10 * (start + k)))
            for k in range(n)]


@pytest.mark.parametrize('executor', EXECUTORS)
@pytest.mark.parametrize('kind', ['imu', 'odom'])
def test_burst_of_10000_is_delivered_complete(install, kind, executor, capsys):
    topic_in = f'ecef/{kind}'
    proc = start_node(install, '-p', 'outputs:=[ned]', '-p', f'executor:={executor}',
                      *burst_qos_args((topic_in, 'subscription'), (f'ned/{kind}', 'publisher')))
    probe = ExternalProbe(f'/ned/{kind}', Imu if kind == 'imu' else Odometry, f'/{topic_in}')
    try:
        probe.wait_connected(proc)
        msgs = imu_stream(BURST) if kind == 'imu' else \
            [make_odom(R, t=(100, 10 * k)) for k in range(BURST)]
        start = time.monotonic()
        for msg in msgs:
            probe.pub.publish(msg)
        published = time.monotonic() - start
        probe.wait(lambda: len(probe.received) >= BURST, DELIVERY_TIMEOUT)
        took = time.monotonic() - start
        got = len(probe.received)
        with capsys.disabled():
            print(f'\n  burst of {BURST} {kind} ({executor}): published in {published:.2f} s '
                  f'({BURST / published:.0f}/s), {got} arrived in {took:.2f} s '
                  f'({got / took:.0f}/s), reliable, depth {DEPTH}')
        assert got == BURST
        assert [m.header.stamp.nanosec // 10 for m in probe.received] == list(range(BURST))
        assert all(all_finite(m) for m in probe.received[::97])
    finally:
        probe.close()
        code, out = stop_node(proc)
    assert code == 0, out
    assert ('spinning with the EventsExecutor' if executor == 'events'
            else 'spinning with rclpy.spin') in out


@pytest.mark.parametrize('executor', EXECUTORS)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_during_a_burst_exits_0_and_leaves_nothing(install, sig, executor):
    proc = start_node(install, '-p', 'outputs:=[eci, ned]', '-p', f'executor:={executor}',
                      *burst_qos_args(('ecef/imu', 'subscription')))
    probe = ExternalProbe('/ned/imu', Imu, '/ecef/imu')
    stop = threading.Event()

    def flood() -> None:
        k = 0
        while not stop.is_set() and k < 200_000:
            probe.pub.publish(make_imu(a=[1.0, 0.0, 0.0], t=(1, k)))
            k += 1

    flooder = threading.Thread(target=flood, daemon=True)
    try:
        probe.wait_connected(proc)
        flooder.start()
        assert probe.wait(lambda: len(probe.received) > 500, DELIVERY_TIMEOUT)
        code, out = stop_node(proc, sig=sig)   # mid-burst
    finally:
        stop.set()
        flooder.join(timeout=10.0)
        probe.close()
        if proc.poll() is None:
            proc.kill()
    assert code == 0, out
    assert not Path(f'/proc/{proc.pid}').exists() or proc.returncode is not None
    assert processes_using(install) == []
    assert 'Traceback' not in out


def test_soak_100000_messages_bounded_memory(install, capsys):
    proc = start_node(install, '-p', 'outputs:=[ned]',
                      *burst_qos_args(('ecef/imu', 'subscription')))
    probe = ExternalProbe('/ned/imu', Imu, '/ecef/imu')
    window = 500
    rss = {}
    try:
        probe.wait_connected(proc)
        template = imu_stream(1)[0]
        sent = 0
        start = time.monotonic()
        while sent < SOAK:
            while sent - len(probe.received) < window and sent < SOAK:
                template.header.stamp.nanosec = sent
                probe.pub.publish(template)
                sent += 1
            probe.wait(lambda n=sent: n - len(probe.received) < window // 2
                       or n == SOAK and len(probe.received) >= SOAK, 30.0)
            if SOAK_WARM_UP not in rss and len(probe.received) >= SOAK_WARM_UP:
                rss[SOAK_WARM_UP] = node_rss_kb(proc.pid)
        assert probe.wait(lambda: len(probe.received) >= SOAK, DELIVERY_TIMEOUT)
        rss[SOAK] = node_rss_kb(proc.pid)
        took = time.monotonic() - start
        with capsys.disabled():
            print(f'\n  soak: {SOAK} Imu in {took:.1f} s ({SOAK / took:.0f}/s); node RSS '
                  f'{rss[SOAK_WARM_UP]} kB after {SOAK_WARM_UP}, {rss[SOAK]} kB after {SOAK} '
                  f'(growth {rss[SOAK] - rss[SOAK_WARM_UP]} kB, bound {RSS_GROWTH_BOUND} kB)')
        assert len(probe.received) == SOAK
        assert rss[SOAK] - rss[SOAK_WARM_UP] <= RSS_GROWTH_BOUND
    finally:
        probe.close()
        code, out = stop_node(proc)
    assert code == 0, out


def test_two_nodes_in_one_process():
    h = Harness({'outputs': ['ned'], 'latitude': 10.0}, namespace='/a')
    try:
        second = FrameConverterNode(context=h.context, namespace='/b', parameter_overrides=[
            Parameter('outputs', value=['ned']), Parameter('latitude', value=-10.0)])
        h.executor.add_node(second)
        pub_b = h.probe.create_publisher(Odometry, '/b/ecef/odom', 10)
        h.listen('/a/ned/odom', Odometry)
        h.listen('/b/ned/odom', Odometry)
        h.imu_pub = h.probe.create_publisher(Imu, '/b/ecef/imu', 10)
        h.wait_connected()
        r = fc.geodetic2ecef(0.0, 0.0, 0.0)
        h.odom_pub.publish(make_odom(r))
        pub_b.publish(make_odom(r))
        assert h.spin_until(lambda: len(h.inbox['/a/ned/odom']) == 1
                            and len(h.inbox['/b/ned/odom']) == 1, timeout=5.0)
        a = vec(h.inbox['/a/ned/odom'][0].pose.pose.position)
        b = vec(h.inbox['/b/ned/odom'][0].pose.pose.position)
        np.testing.assert_allclose(a, fc.ecef2ned(r, math.radians(10.0), 0.0, 0.0), atol=1e-6)
        np.testing.assert_allclose(b, fc.ecef2ned(r, math.radians(-10.0), 0.0, 0.0), atol=1e-6)
        assert a[0] < 0 < b[0]   # the origin north of the point sees it south, and back
        second.destroy_node()
    finally:
        h.close()


# --- parameters through the services, as `ros2 param set` sends them ---------------------

@pytest.fixture
def served():
    # The burst below is 200 messages: the README's advice, a depth that holds it, on
    # every hop (the output's depth of 10 lost up to 23 of them on a loaded machine: a
    # keep-last writer's history overwritten before a slow reader acknowledged them).
    h = Harness({'outputs': ['ned'], 'latitude': 20.0, 'longitude': 30.0,
                 'qos_overrides./ecef/odom.subscription.depth': 200,
                 'qos_overrides./ned/odom.publisher.depth': 200})
    h.listen('ned/odom', Odometry, depth=200)
    h.wait_connected()
    client = AsyncParameterClient(h.probe, 'frame_converter')
    assert client.wait_for_services(timeout_sec=10.0)
    yield h, client
    h.close()


def call(h: Harness, future: Any) -> Any:
    h.executor.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done()
    return future.result()


def converted_position(h: Harness, r: Any) -> np.ndarray:
    got = h.exchange([make_odom(r)], {'ned/odom': 1})
    return vec(got['ned/odom'][0].pose.pose.position)


REFERENCE = fc.geodetic2ecef(math.radians(20.5), math.radians(30.5), 100.0)


@pytest.mark.parametrize('params, atomic, reason', [
    ([Parameter('latitude', value='north')], False, 'type'),
    ([Parameter('latitude', value=45)], False, 'type'),
    ([Parameter('latitude', value=91.0)], False, 'range'),
    ([Parameter('altitude', value=float('nan'))], False, ''),
    ([Parameter('twist_frame', value='sideways')], False, 'twist_frame'),
    ([Parameter('outputs', value=['eci'])], False, 'read-only'),
    ([Parameter('no_such_parameter', value=1.0)], False, ''),
    ([Parameter('latitude', value=21.0), Parameter('longitude', value=190.0)], True, ''),
    ([Parameter('latitude', value=21.0), Parameter('no_such_parameter', value=1.0)], True, ''),
    ([Parameter('latitude', value=21.0), Parameter('ned_mode', value='spinning')], True,
     'ned_mode'),
])
def test_refused_parameters_change_nothing(served, params, atomic, reason):
    h, client = served
    before_config = h.node.pipeline.settings
    before = converted_position(h, REFERENCE)
    if atomic:
        result = call(h, client.set_parameters_atomically(params)).result
        results = [result]
    else:
        results = call(h, client.set_parameters(params)).results
    assert not any(r.successful for r in results)
    assert all(r.reason for r in results)   # a reason is always given
    assert reason in ' '.join(r.reason.lower() for r in results)
    assert h.node.pipeline.settings is before_config
    assert h.node.get_parameter('latitude').value == 20.0
    np.testing.assert_array_equal(converted_position(h, REFERENCE), before)


def test_origin_change_during_a_burst_is_never_half_applied(served):
    h, client = served
    origins = [(20.0, 30.0, 0.0), (21.0, 31.0, 50.0)]
    answers = [fc.ecef2ned(REFERENCE, math.radians(a), math.radians(b), c)
               for a, b, c in origins]
    futures = []
    for k in range(40):
        for _ in range(5):
            h.odom_pub.publish(make_odom(REFERENCE, t=(1, k)))
        lat, lon, alt = origins[(k + 1) % 2]
        futures.append(client.set_parameters_atomically([
            Parameter('latitude', value=lat), Parameter('longitude', value=lon),
            Parameter('altitude', value=alt)]))
        h.spin_until(lambda: False, timeout=0.005)
    h.spin_until(lambda: all(f.done() for f in futures)
                 and len(h.inbox['ned/odom']) == 200, timeout=20.0)
    assert sum(f.done() for f in futures) == len(futures)
    assert len(h.inbox['ned/odom']) == 200, (h.node.pipeline.received, h.node.pipeline.dropped)
    assert all(f.result().result.successful for f in futures)
    seen = set()
    for msg in h.inbox['ned/odom']:
        pos = vec(msg.pose.pose.position)
        match = [i for i, a in enumerate(answers) if np.abs(pos - a).max() < 1e-6]
        assert match, f'{pos} is the answer of neither origin'
        seen.add(match[0])
    assert seen == {0, 1}
