"""The node's compiled data plane: what it carries, and that it changes nothing users see.

Every other node test runs on the data plane (the default) with the executor's path as the
fallback; these check that messages really go through it, that the fallback gives the same
bytes, that a message larger than its buffers converts, and that control-plane changes,
reset and destruction in the middle of a burst leave no thread and nothing inconsistent.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from typing import Any, Iterator

from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
import rclpy.executors
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, NavSatFix
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

import frame_converter as fc
from frame_converter.data_plane import unavailable
from frame_converter.node import FrameConverterNode
from frame_converter.pipeline import Transform
from messages import assert_same_but_padding, make_imu, make_odom, stamp, tf_message
from node_harness import Harness, RELIABLE

pytestmark = pytest.mark.skipif(unavailable() is not None,
                                reason=f'no data plane here: {unavailable()}')

OUTPUTS = ['eci', 'ned', 'enu']
TOPICS = [(f'{o}/{k}', t) for o in OUTPUTS for k, t in (('odom', Odometry), ('imu', Imu),
                                                       ('gnss', Odometry))] + \
    [('fix', NavSatFix)]
R = fc.geodetic2ecef(math.radians(45.0), math.radians(45.0), 100.0)
TIMEOUT = 10.0   # s: for a few messages through DDS on loopback
ROOT = Path(__file__).resolve().parents[1]


def navsatfix(t: float) -> NavSatFix:
    msg = NavSatFix()
    stamp(msg, t)
    msg.header.frame_id = 'gps'
    msg.status.status = 0
    msg.latitude, msg.longitude, msg.altitude = 45.0, 45.0, 90.0
    msg.position_covariance = [4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 9.0]
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
    return msg


def stream() -> list[tuple[str, bytes]]:
    """Return a stream through every rule: fast conversions and each kind of slow message."""
    long_child = 'base_link_' + 'x' * 3000   # input and outputs beyond the first 1 kB
    msgs: list[tuple[str, Any]] = [
        ('imu', make_imu(w=[0.0, 0.0, 0.1], t=0.9)),        # no fix yet: ECI skipped
        ('odom', make_odom(R, v=[1.0, 2.0, 0.0], t=1.0, pose_cov=np.eye(6))),
        ('imu', make_imu(w=[0.0, 0.0, 0.1], a=[0.0, 0.0, 9.8], t=1.1)),
        ('odom', make_odom([math.nan, 0.0, 7e6], t=1.2)),    # dropped: non_finite
        ('odom', make_odom(R, v=[1.0, 2.0, 0.5], t=2.0, child_frame_id=long_child)),
        ('gnss', navsatfix(2.1)),
        ('imu', make_imu(q_xyzw=(0.5, 0.0, 0.0, 0.5), t=2.2)),   # dropped: bad_quaternion
        ('imu', make_imu(w=[0.1, 0.0, 0.0], t=2.3)),
        ('odom', make_odom(R, frame_id='map', t=2.4)),       # dropped: wrong_frame_id
        ('odom', make_odom(R, v=[0.0, 0.0, 1.0], t=3.0)),
    ]
    return [(kind, serialize_message(msg)) for kind, msg in msgs]


def run(stream: list[tuple[str, bytes]], **parameters: Any) -> tuple[Harness, dict[str, Any]]:
    """Publish `stream` one message at a time to a node; its outputs' bytes by topic."""
    h = Harness({'outputs': OUTPUTS, 'fix_output': True, 'max_odom_age': 1.0,
                 'latitude': 45.0, 'longitude': 45.0, **parameters})
    tf = bool(parameters.get('publish_tf'))
    try:
        for topic, msg_type in TOPICS + ([('/tf', TFMessage)] if tf else []):
            h.listen(topic, msg_type, raw=True)
        pubs = {'odom': h.odom_pub, 'imu': h.imu_pub,
                'gnss': h.probe.create_publisher(NavSatFix, 'gnss/fix', RELIABLE)}
        h.wait_connected()
        for n, (kind, data) in enumerate(stream, 1):
            pubs[kind].publish(data)
            # One at a time: an Imu's outputs depend on the Odometry before it.
            assert h.spin_until(lambda n=n: sum(h.node.pipeline.received.values()) == n,
                                TIMEOUT)
        pipeline = h.node.pipeline
        # With TF, one /tf message per converted Odometry (eci -> earth).
        made = sum(pipeline.published.values()) + pipeline.fix_published + \
            (pipeline.published['eci/odom'] if tf else 0)
        assert h.spin_until(lambda: sum(map(len, h.inbox.values())) == made, TIMEOUT)
        return h, {t: list(got) for t, got in h.inbox.items()}
    except BaseException:
        h.close()
        raise


def test_the_fallback_converts_the_same_bytes():
    data = stream()
    plane, got = run(data)
    try:
        fast, slow = plane.node.data_plane.messages
        counts = (plane.node.pipeline.received, plane.node.pipeline.published,
                  plane.node.pipeline.dropped, plane.node.pipeline.skipped)
    finally:
        plane.close()
    fallback, expected = run(data, data_plane=False)
    try:
        assert fallback.node.data_plane is None
        assert counts == (fallback.node.pipeline.received, fallback.node.pipeline.published,
                          fallback.node.pipeline.dropped, fallback.node.pipeline.skipped)
    finally:
        fallback.close()
    assert got == expected
    assert counts[2] == {'non_finite': 1, 'bad_quaternion': 1, 'wrong_frame_id': 1}
    # The first Imu (no fix) and the three drops went to Python; the rest did not.
    assert (fast, slow) == (len(data) - 4, 4)
    assert len(got['eci/odom'][1]) > 3000 and len(got['fix']) == 3


def test_control_plane_and_destruction_in_the_middle_of_a_burst():
    h = Harness({'outputs': ['eci', 'ned'], 'origin': 'first_fix', 'max_odom_age': 3600.0})
    sender_context = rclpy.Context()
    rclpy.init(context=sender_context)
    sender = rclpy.create_node('sender', context=sender_context)
    odom_pub = sender.create_publisher(Odometry, 'ecef/odom', RELIABLE)
    imu_pub = sender.create_publisher(Imu, 'ecef/imu', RELIABLE)
    odom = [serialize_message(make_odom(R, v=[1.0, 0.0, 0.0], t=(10 + k, 0)))
            for k in range(50)]
    imu = [serialize_message(make_imu(w=[0.0, 0.0, 0.1], t=(10 + k, 5))) for k in range(50)]
    stop = threading.Event()

    def send() -> None:
        k = 0
        while not stop.is_set():
            odom_pub.publish(odom[k % 50])
            imu_pub.publish(imu[k % 50])
            k += 1
            if k % 200 == 0:
                time.sleep(0.001)

    thread = threading.Thread(target=send)
    client = h.probe.create_client(Trigger, '/frame_converter/reset_origin')
    try:
        assert h.spin_until(lambda: odom_pub.get_subscription_count() > 0
                            and client.service_is_ready(), TIMEOUT)
        thread.start()
        plane = h.node.data_plane
        assert plane is not None
        odom_seen = 0
        for k in range(20):
            result = h.node.set_parameters([
                Parameter('twist_frame', value=('parent', 'child')[k % 2]),
                Parameter('max_odom_age', value=1800.0 + k)])
            assert all(r.successful for r in result)
            future = client.call_async(Trigger.Request())
            h.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
            assert future.result().success
            # Each configuration's Stream carries on the same counts: none goes back.
            values = {kv.key: kv.value for kv in h.node.diagnostic_status().values}
            assert int(values.get('received odom', 0)) >= odom_seen
            odom_seen = int(values.get('received odom', 0))
            h.spin_for(0.02)
        assert h.spin_until(lambda: h.node.pipeline.received['odom'] > 500, TIMEOUT)
        pipeline = h.node.pipeline
        fast, slow = plane.messages
        # Each reset sent the messages to Python until the next Odometry became the origin.
        assert fast > 0 and slow >= 20
        h.node.destroy_node()   # the burst still going
        assert not [t for t in threading.enumerate() if t.name == 'frame_converter data plane']
        after = (fast_after, slow_after) = plane.messages
        received = sum(pipeline.received.values())
        time.sleep(0.2)
        assert plane.messages == after and sum(pipeline.received.values()) == received
        # Every message counted went one way or the other; none was both, none lost.
        assert fast_after + slow_after == received
        assert not pipeline.dropped
        h.node = None
    finally:
        stop.set()
        if thread.is_alive():
            thread.join()
        sender.destroy_node()
        rclpy.try_shutdown(context=sender_context)
        h.close()



# --- under faults ------------------------------------------------------------------------

def plane_thread_alive() -> bool:
    return any(t.name == 'frame_converter data plane' for t in threading.enumerate())


def test_tf_goes_through_the_plane_as_the_rclpy_path_sends_it():
    # publish_tf: /tf written and published in compiled code, the same bytes as the
    # rclpy path's (data_plane false), with nothing more through Python than without TF
    # and every other output as without TF, bit for bit.
    data = stream()
    plane, got = run(data, publish_tf=True)
    try:
        fast, slow = plane.node.data_plane.messages
    finally:
        plane.close()
    fallback, expected = run(data, publish_tf=True, data_plane=False)
    fallback.close()
    without, before = run(data)
    without.close()
    assert got == expected
    assert len(got['/tf']) == 3   # the converted Odometry
    assert (fast, slow) == (len(data) - 4, 4)
    assert {t: v for t, v in got.items() if t != '/tf'} == before
    for k, sent in enumerate(got['/tf']):
        msg = deserialize_message(sent, TFMessage)
        (t,) = msg.transforms
        assert (t.header.frame_id, t.child_frame_id) == ('eci', 'earth')
        odom = deserialize_message(got['eci/odom'][k], Odometry)
        assert t.header.stamp == odom.header.stamp
        transforms = [Transform(
            'eci', 'earth', t.header.stamp.sec, t.header.stamp.nanosec, (0.0, 0.0, 0.0),
            (t.transform.rotation.w, t.transform.rotation.x, t.transform.rotation.y,
             t.transform.rotation.z))]
        # rclpy's serialization of the message, but for the padding it leaves unset.
        assert_same_but_padding(sent, serialize_message(tf_message(transforms)), transforms)


def test_publish_tf_on_and_off_at_run_time_stays_on_the_plane():
    h = Harness({'outputs': ['eci', 'ned'], 'latitude': 45.0, 'longitude': 45.0,
                 'max_odom_age': 3600.0})
    try:
        assert h.node.data_plane is not None
        assert h.node.set_parameters([Parameter('publish_tf', value=True)])[0].successful
        h.listen('/tf', TFMessage, raw=True)
        h.listen('eci/odom', Odometry, raw=True)
        h.wait_connected()
        sent = 0
        for on, n in ((True, 4), (False, 3), (True, 2)):
            if not on or sent:
                assert h.node.set_parameters([Parameter('publish_tf', value=on)])[0] \
                    .successful
            tf_before = len(h.inbox['/tf'])
            got = h.exchange([make_odom(R, v=[1.0, 0.0, 0.0], t=(100 + sent + k, 0))
                              for k in range(n)], {'eci/odom': n})
            sent += n
            if on:
                assert h.spin_until(lambda want=tf_before + n: len(h.inbox['/tf']) == want,
                                    TIMEOUT)
                stamps = [deserialize_message(m, TFMessage).transforms[0].header.stamp.sec
                          for m in h.inbox['/tf'][tf_before:]]
                assert stamps == [deserialize_message(m, Odometry).header.stamp.sec
                                  for m in got['eci/odom']]
            else:
                h.spin_for(0.3)
                assert len(h.inbox['/tf']) == tf_before
        assert h.node.data_plane.messages == (sent, 0)   # not one through Python
    finally:
        h.close()


def sender_on(context: rclpy.Context, n: int) -> tuple[Any, list[bytes]]:
    """Return an Odometry publisher on its own node of `context`, and n messages for it."""
    node = rclpy.create_node('sender', context=context)
    odom = [serialize_message(make_odom(R, v=[1.0, 0.0, 0.0], t=(10 + k, 0)))
            for k in range(n)]
    return node.create_publisher(Odometry, 'ecef/odom', RELIABLE), odom


@pytest.mark.parametrize('data_plane', [True, False])
def test_fix_goes_before_the_frame_outputs(data_plane):
    # One order on both paths: `fix` written before eci/ned/enu odom (the writers' source
    # timestamps tell the order of the publishes, whatever order the probe reads them in).
    h = Harness({'outputs': OUTPUTS, 'fix_output': True, 'latitude': 45.0,
                 'longitude': 45.0, 'max_odom_age': 3600.0, 'data_plane': data_plane})
    written: dict[str, list[int]] = {}
    try:
        for topic in ['fix', *(f'{o}/odom' for o in OUTPUTS)]:
            written[topic] = []
            h.probe.create_subscription(
                NavSatFix if topic == 'fix' else Odometry, topic,
                lambda msg, info, topic=topic: written[topic].append(info['source_timestamp']),
                RELIABLE, raw=True)
        h.wait_connected()
        for k in range(5):
            h.odom_pub.publish(make_odom(R, v=[1.0, 0.0, 0.0], t=(10 + k, 0)))
        assert h.spin_until(lambda: all(len(w) == 5 for w in written.values()), TIMEOUT)
        assert (h.node.data_plane is not None) == data_plane
    finally:
        h.close()
    for k in range(5):
        assert written['fix'][k] < min(written[f'{o}/odom'][k] for o in OUTPUTS)


def test_a_shutdown_without_destroy_node_ends_the_plane_and_counts_nothing_more():
    h = Harness({'outputs': ['eci', 'ned'], 'latitude': 45.0, 'longitude': 45.0,
                 'max_odom_age': 3600.0})
    try:
        pub, odom = sender_on(h.context, 200)
        assert h.spin_until(lambda: pub.get_subscription_count() > 0, TIMEOUT)
        plane = h.node.data_plane
        assert plane is not None and plane.running
        # A backlog queued while the plane is held, then the context shut down under it.
        with plane.held():
            for data in odom:
                pub.publish(data)
            time.sleep(0.3)
            published = dict(h.node.pipeline.published)
            rclpy.try_shutdown(context=h.context)
        deadline = time.monotonic() + 2.0
        while plane.running and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not plane.running and not plane_thread_alive()
        assert dict(h.node.pipeline.published) == published
        assert plane.errors == 0
    finally:
        h.close()


def test_destroying_an_input_stops_the_plane_and_the_others_go_through_rclpy():
    h = Harness({'outputs': ['ned'], 'latitude': 45.0, 'longitude': 45.0,
                 'max_odom_age': 3600.0})
    try:
        h.listen('ned/odom', Odometry)
        h.wait_connected()
        imu = next(s for s in h.node.input_subscriptions if s.topic_name.endswith('/imu'))
        assert h.node.destroy_subscription(imu)
        assert h.node.data_plane is None and not plane_thread_alive()
        got = h.exchange([make_odom(R, t=(10 + k, 0)) for k in range(3)], {'ned/odom': 3})
        assert len(got['ned/odom']) == 3
    finally:
        h.close()


class BlockedMirror(FrameConverterNode):
    """Holds a fix's origin, on its way into the parameters, until `go` is set."""

    def __init__(self, **kwargs: Any) -> None:
        self.mirroring, self.go = threading.Event(), threading.Event()
        super().__init__(**kwargs)

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> Any:
        if threading.current_thread().name == 'frame_converter data plane':
            self.mirroring.set()
            self.go.wait(TIMEOUT)
        return super().set_parameters_atomically(parameter_list)


@contextmanager
def node_of(node_type: type[FrameConverterNode], **parameters: Any) -> Iterator[Any]:
    """Yield a node of `node_type` on a Context of its own, a probe and an Odometry sender."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = node_type(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in parameters.items()])
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    probe = rclpy.create_node('probe', context=context)
    try:
        executor.add_node(probe)
        yield node, probe, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()
        rclpy.try_shutdown(context=context)


def connected(executor: Any, pub: Any) -> None:
    deadline = time.monotonic() + TIMEOUT
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    assert pub.get_subscription_count() > 0


def test_a_users_origin_and_a_fixs_origin_are_set_one_after_the_other():
    with node_of(BlockedMirror, origin='first_fix', max_odom_age=3600.0) as (
            node, probe, executor):
        assert node.data_plane is not None
        origins: list[NavSatFix] = []
        probe.create_subscription(NavSatFix, 'origin', origins.append, RELIABLE)
        pub = probe.create_publisher(Odometry, 'ecef/odom', RELIABLE)
        connected(executor, pub)
        try:
            pub.publish(make_odom(R, t=(10, 0)))      # becomes the origin
            assert node.mirroring.wait(TIMEOUT)
            # The user's latitude, set while the fix's origin is on its way into the
            # parameters; one is set after the other, whole.
            user = threading.Thread(target=node.set_parameters,
                                    args=([Parameter('latitude', value=10.0)],))
            user.start()
            time.sleep(0.3)
        finally:
            node.go.set()
        user.join(TIMEOUT)
        settings = node.pipeline.settings
        parameters = (node.get_parameter('latitude').value,
                      node.get_parameter('longitude').value)
        assert parameters[0] == 10.0
        assert (settings.latitude, settings.longitude) == parameters
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline and len(origins) < 2:
            executor.spin_once(timeout_sec=0.01)
        assert (origins[-1].latitude, origins[-1].longitude) == parameters


class FailingMirror(FrameConverterNode):
    """Its fix's origin fails on its way into the parameters (in the data plane's Python)."""

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> Any:
        if threading.current_thread().name == 'frame_converter data plane':
            raise RuntimeError('the mirror failed')
        return super().set_parameters_atomically(parameter_list)


def test_after_an_exception_in_python_the_next_messages_are_fast_and_it_is_said_once(capfd):
    with node_of(FailingMirror, origin='first_fix', max_odom_age=3600.0) as (
            node, probe, executor):
        plane = node.data_plane
        assert plane is not None
        pub = probe.create_publisher(Odometry, 'ecef/odom', RELIABLE)
        connected(executor, pub)
        for n in (1, 2):
            for k in range(20):
                pub.publish(make_odom(R, t=(10 * n + k, 0)))
            deadline = time.monotonic() + TIMEOUT
            while sum(plane.messages) < 20 * n and time.monotonic() < deadline:
                time.sleep(0.01)
            # The fix that became the origin went to Python, which failed; the Stream of
            # the pipeline's state took the rest.
            assert plane.messages == (19 * n, n)
            with plane.held():
                node.pipeline.reset_origin()   # the next fix fails the same way
    err = capfd.readouterr().err
    assert err.count('Traceback') == 1, err
    assert "RuntimeError('the mirror failed') (again)" in err, err


# A node on the data plane under an rcl fault (test/faults/rcl_faults.c, preloaded):
# 50 Odometry through it, then its counts and the plane's after FAULT_SECONDS.
UNDER_FAULT = """
import json, sys, time
import rclpy
from rclpy.parameter import Parameter
from frame_converter.node import FrameConverterNode
from frame_converter.pipeline import Transform
from messages import make_odom
from nav_msgs.msg import Odometry
from test_data_plane import R, RELIABLE

rclpy.init()
node = FrameConverterNode(parameter_overrides=[
    Parameter('latitude', value=45.0), Parameter('longitude', value=45.0),
    Parameter('max_odom_age', value=3600.0), Parameter('outputs', value=['eci', 'ned', 'enu'])])
sender = rclpy.create_node('sender')
pub = sender.create_publisher(Odometry, 'ecef/odom', RELIABLE)
odom = [make_odom(R, t=(10 + k, 0)) for k in range(50)]
while pub.get_subscription_count() == 0:
    time.sleep(0.01)
start = time.process_time()
for data in odom:
    pub.publish(data)
time.sleep(float(sys.argv[1]))
print(json.dumps({'received': sum(node.pipeline.received.values()),
                  'published': sum(node.pipeline.published.values()),
                  'errors': node.data_plane.errors, 'running': node.data_plane.running,
                  'cpu': time.process_time() - start}), flush=True)
node.destroy_node()
rclpy.shutdown()
"""
FAULT_SECONDS = 2.0


@pytest.fixture(scope='module')
def rcl_faults(tmp_path_factory: pytest.TempPathFactory) -> str:
    """Return the path of the built rcl fault library."""
    library = tmp_path_factory.mktemp('faults') / 'librcl_faults.so'
    subprocess.run(['gcc', '-shared', '-fPIC', '-O1', '-o', str(library),
                    str(ROOT / 'test' / 'faults' / 'rcl_faults.c'), '-ldl'], check=True)
    return str(library)


def under_fault(library: str, failing: str) -> tuple[dict[str, Any], str]:
    env = {**os.environ, 'LD_PRELOAD': library, 'FRAME_CONVERTER_FAIL': failing,
           'PYTHONPATH': os.pathsep.join([str(ROOT), str(ROOT / 'test')])}
    result = subprocess.run([sys.executable, '-c', UNDER_FAULT, str(FAULT_SECONDS)],
                            capture_output=True, text=True, env=env, timeout=60.0)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout), result.stderr


def test_a_failed_take_is_retried_after_a_pause_and_said_once_a_second(rcl_faults):
    counts, log = under_fault(rcl_faults, 'rcl_take_serialized_message')
    said = log.count('data plane: rcl_take_serialized_message failed')
    # Pauses from 1 ms doubling to 256 ms: about 15 tries in 2 s, said at most 3 times.
    assert counts['running'] and counts['received'] == 0
    assert 1 <= said <= FAULT_SECONDS + 1 and 5 <= counts['errors'] <= 30, (counts, said)
    assert counts['cpu'] < 0.5 * FAULT_SECONDS, counts


def test_a_failed_publish_is_said_and_not_counted(rcl_faults):
    counts, log = under_fault(rcl_faults, 'rcl_publish_serialized_message')
    said = log.count('data plane: rcl_publish_serialized_message failed')
    assert counts['running'] and counts['received'] == 50, counts
    assert counts['published'] == 0 and counts['errors'] == 50 * 3, counts
    assert 1 <= said <= FAULT_SECONDS + 1, log
