"""The node's compiled data plane: what it carries, and that it changes nothing users see.

Every other node test runs on the data plane (the default) with the executor's path as the
fallback; these check that messages really go through it, that the fallback gives the same
bytes, that a message larger than its buffers converts, and that control-plane changes,
reset and destruction in the middle of a burst leave no thread and nothing inconsistent.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, NavSatFix
from std_srvs.srv import Trigger

import frame_converter as fc
from frame_converter.data_plane import unavailable
from messages import make_imu, make_odom, stamp
from node_harness import Harness, RELIABLE

pytestmark = pytest.mark.skipif(unavailable() is not None,
                                reason=f'no data plane here: {unavailable()}')

OUTPUTS = ['eci', 'ned', 'enu']
TOPICS = [(f'{o}/{k}', t) for o in OUTPUTS for k, t in (('odom', Odometry), ('imu', Imu),
                                                       ('gnss', Odometry))] + \
    [('fix', NavSatFix)]
R = fc.geodetic2ecef(math.radians(45.0), math.radians(45.0), 100.0)
TIMEOUT = 10.0   # s: for a few messages through DDS on loopback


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
    try:
        for topic, msg_type in TOPICS:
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
        made = sum(pipeline.published.values()) + pipeline.fix_published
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

