"""QoS in-process: bursts over the default input depths, and incompatible peers explained."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

from frame_converter.qos import INPUT_DEPTH, OUTPUT_DEPTH
from messages import make_imu, make_odom
from node_harness import Harness

EVENT_TIMEOUT = 10.0   # s, for discovery to find the incompatible peer
R = [4.0e6, 2.9e6, 4.3e6]
BURST = 60   # > the old depth of 10, within the new 100 and the probe's depth


@pytest.fixture
def harness():
    made = []

    def make(parameters, **kwargs):
        h = Harness(parameters, **kwargs)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def test_a_burst_larger_than_10_arrives_whole(harness):
    assert OUTPUT_DEPTH < BURST <= INPUT_DEPTH
    # The outputs' depth raised so that only the inputs' is under test.
    h = harness({'outputs': ['ned'],
                 'qos_overrides./ned/odom.publisher.depth': INPUT_DEPTH,
                 'qos_overrides./ned/imu.publisher.depth': INPUT_DEPTH})
    h.listen('ned/odom', Odometry)
    h.listen('ned/imu', Imu)
    h.wait_connected()
    odoms = [make_odom(R, t=float(i)) for i in range(BURST)]
    imus = [make_imu(w=[0.0, 0.0, 0.1], t=float(i), frame_id='imu_link') for i in range(BURST)]
    # All published before the executor takes the first one: the queues hold the burst.
    got = h.exchange(odoms + imus, {'ned/odom': BURST, 'ned/imu': BURST})
    for topic in ('ned/odom', 'ned/imu'):
        assert [m.header.stamp.sec for m in got[topic]] == list(range(BURST))
    assert h.node.pipeline.received == {'odom': BURST, 'imu': BURST}


def best_effort() -> QoSProfile:
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def transient_local() -> QoSProfile:
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


# (node parameters, how the probe's peer is made, resolved topic, policy, the fix)
CASES = {
    'best-effort driver': (
        {}, lambda probe: probe.create_publisher(Odometry, 'ecef/odom', best_effort()),
        '/ecef/odom', 'RELIABILITY', 'qos_overrides./ecef/odom.subscription.reliability:='
        'best_effort'),
    'reliable subscriber, output made best effort': (
        {'qos_overrides./eci/odom.publisher.reliability': 'best_effort'},
        lambda probe: probe.create_subscription(Odometry, 'eci/odom', lambda _: None, 10),
        '/eci/odom', 'RELIABILITY', 'qos_overrides./eci/odom.publisher.reliability:=reliable'),
    'transient-local subscriber': (
        {}, lambda probe: probe.create_subscription(Imu, 'eci/imu', lambda _: None,
                                                    transient_local()),
        '/eci/imu', 'DURABILITY', 'qos_overrides./eci/imu.publisher.durability:='
        'transient_local'),
}


@pytest.mark.parametrize('case', CASES.values(), ids=CASES.keys())
@pytest.mark.parametrize('namespace', ['', '/robot'])
def test_incompatible_qos_is_warned_once_with_its_fix_and_counted(harness, capfd, case,
                                                                 namespace):
    parameters, make_peer, topic, policy, fix = case
    topic, fix = namespace + topic, fix.replace('./', f'.{namespace}/')
    # The node's own namespace prefixes the override parameter's topic, as rclpy reads it.
    h = harness({'outputs': ['eci'], **{k.replace('./', f'.{namespace}/'): v
                                        for k, v in parameters.items()}},
                namespace=namespace or None)
    make_peer(h.probe)
    make_peer(h.probe)   # a second one: counted, not warned again
    assert h.spin_until(lambda: h.node.incompatible_qos[topic] >= 2, EVENT_TIMEOUT), \
        dict(h.node.incompatible_qos)
    assert set(h.node.incompatible_qos) == {topic}
    err = capfd.readouterr().err
    ours = [line for line in err.splitlines() if 'frame_converter]' in line]
    warnings = [line for line in ours if 'incompatible QoS' in line]
    assert len(warnings) == 1, ours
    assert topic in warnings[0] and policy in warnings[0] and fix in warnings[0]
    status = h.node.diagnostic_status()
    assert status.level == DiagnosticStatus.WARN and topic in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values[f'incompatible qos {topic}'] == '2'


def test_the_named_fix_lets_a_best_effort_driver_through(harness):
    h = harness({'outputs': ['eci'],
                 'qos_overrides./ecef/odom.subscription.reliability': 'best_effort'})
    h.odom_pub = h.probe.create_publisher(Odometry, 'ecef/odom', best_effort())
    h.listen('eci/odom', Odometry)
    h.wait_connected()
    got = h.exchange([make_odom(R, t=1.0)], {'eci/odom': 1})
    assert len(got['eci/odom']) == 1
    assert not h.node.incompatible_qos
    assert h.node.diagnostic_status().level == DiagnosticStatus.OK
