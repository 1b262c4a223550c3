"""The NED/ENU origin from the first fix (origin: first_fix) and ~/reset_origin, in-process."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

import frame_converter as fc
from messages import make_imu, make_odom, vec
from node_harness import Harness

FIRST_FIX = {'origin': 'first_fix', 'outputs': ['eci', 'ned', 'enu']}
LOCAL = [('eci/odom', Odometry), ('ned/odom', Odometry), ('enu/odom', Odometry),
         ('eci/imu', Imu), ('ned/imu', Imu), ('/parameter_events', ParameterEvent)]
SERVICE_TIMEOUT = 10.0   # s


def ecef(lat_deg: float, lon_deg: float, h: float) -> np.ndarray:
    return fc.geodetic2ecef(math.radians(lat_deg), math.radians(lon_deg), h)


# Fixes on the ground, at sea, across the antimeridian, near a pole, in low orbit.
FIXES = [ecef(45.0, 45.0, 100.0), ecef(-33.9, -70.7, 520.3), ecef(12.5, 179.9999, -30.0),
         ecef(89.99, 10.0, 2000.0), ecef(-5.0, 100.0, 400e3)]
# Converted, but no origin: at the Earth's centre; 12.8 km below the ellipsoid (altitude's
# range starts at -10 km).
NO_ORIGIN = [np.array([0.0, 0.0, 1000.0]), np.array([4e6, 2.9e6, 4e6])]


def round_trip_tolerance(r: np.ndarray) -> float:
    """ECEF -> geodetic (Bowring) -> degrees -> ECEF again costs a few ulp of |r|, m."""
    return 8 * float(np.spacing(np.linalg.norm(r)))


@pytest.fixture
def make_harness():
    made = []

    def make(parameters=None, listen=LOCAL):
        h = Harness(parameters)
        made.append(h)
        for topic, msg_type in listen:
            h.listen(topic, msg_type)
        h.wait_connected()
        return h

    yield make
    for h in made:
        h.close()


def origin_parameters(h: Harness) -> tuple[float, float, float]:
    return tuple(h.node.get_parameter(n).value for n in ('latitude', 'longitude', 'altitude'))


def ned_from(r, origin: tuple[float, float, float]) -> np.ndarray:
    lat, lon, alt = origin
    return fc.ecef2ned(r, math.radians(lat), math.radians(lon), alt)


def origin_events(h: Harness) -> list[dict[str, float]]:
    """Return the changes of the origin in the parameter events of the node under test."""
    found = []
    for event in h.inbox['/parameter_events']:
        if event.node != h.node.get_fully_qualified_name():
            continue
        changed = {p.name: p.value.double_value for p in event.changed_parameters}
        if {'latitude', 'longitude', 'altitude'} <= changed.keys():
            found.append(changed)
    return found


def reset_origin(h: Harness) -> Trigger.Response:
    client = h.probe.create_client(Trigger, '/frame_converter/reset_origin')
    assert h.spin_until(client.service_is_ready, SERVICE_TIMEOUT), 'no reset_origin service'
    future = client.call_async(Trigger.Request())
    h.executor.spin_until_future_complete(future, timeout_sec=SERVICE_TIMEOUT)
    assert future.done(), 'reset_origin did not answer'
    h.probe.destroy_client(client)
    return future.result()


@pytest.mark.parametrize('r', FIXES, ids=lambda r: f'{np.linalg.norm(r):.0f}m')
def test_first_fix_is_the_origin_and_the_parameters_report_it(make_harness, r):
    h = make_harness(FIRST_FIX)
    assert h.node.pipeline.origin == 'first_fix'
    got = h.exchange([make_odom(r, t=5.0)], {'ned/odom': 1, 'enu/odom': 1, 'eci/odom': 1})
    # The fix is converted with itself as the origin: NED zero.
    ned = vec(got['ned/odom'][0].pose.pose.position)
    assert np.linalg.norm(ned) <= round_trip_tolerance(r), ned
    assert np.linalg.norm(vec(got['enu/odom'][0].pose.pose.position)) \
        <= round_trip_tolerance(r)
    # The origin in use is the fix's geodetic position, and the node's parameters say so.
    lat, lon, alt = (float(x) for x in fc.ecef2geodetic(r))
    reported = origin_parameters(h)
    assert reported == (math.degrees(lat), math.degrees(lon), alt)
    assert h.node.pipeline.settings.latitude == reported[0]
    # ... as a parameter event, one with all three values.
    assert h.spin_until(lambda: origin_events(h), 5.0), 'no parameter event'
    event = origin_events(h)[0]
    assert (event['latitude'], event['longitude'], event['altitude']) == reported
    # The next fix is converted relative to that origin, which stays.
    r2 = r + fc.ned2ecefv([30.0, -40.0, 5.0], lat, lon)
    later = h.exchange([make_odom(r2, t=6.0)], {'ned/odom': 1})
    np.testing.assert_allclose(vec(later['ned/odom'][0].pose.pose.position),
                               ned_from(r2, reported), rtol=0, atol=round_trip_tolerance(r))
    np.testing.assert_allclose(vec(later['ned/odom'][0].pose.pose.position),
                               [30.0, -40.0, 5.0], rtol=0, atol=1e-6)   # m
    assert origin_parameters(h) == reported
    assert not h.node.pipeline.waiting_for_origin


@pytest.mark.parametrize('no_origin', NO_ORIGIN, ids=['centre', 'below'])
def test_outputs_before_the_first_fix_are_counted_and_an_imu_sets_no_origin(make_harness,
                                                                             no_origin):
    h = make_harness(FIRST_FIX)
    before = origin_parameters(h)
    waited = {'ned/imu': 2, 'enu/imu': 2, 'ned/odom': 1, 'enu/odom': 1}
    sensor_imu = make_imu(w=[0.0, 0.0, 0.1], t=1.0, frame_id='imu_link')
    got = h.exchange([sensor_imu, sensor_imu], {'eci/imu': 2})   # ECI does not wait
    assert not got['ned/imu']
    # A converted Odometry that cannot be an origin: ECI only.
    got = h.exchange([make_odom(no_origin, t=2.0)], {'eci/odom': 1})
    assert not got['ned/odom'] and not got['enu/odom']
    assert h.node.pipeline.waiting_for_origin == waited
    assert origin_parameters(h) == before
    status = h.node.diagnostic_status()
    values = {kv.key: kv.value for kv in status.values}
    assert values['waiting_for_origin ned/imu'] == '2'
    assert values['waiting_for_origin ned/odom'] == '1'
    assert 'waiting' in status.message and status.level == DiagnosticStatus.OK
    # The first valid fix ends the wait; the Imu after it is converted with its origin.
    r = FIXES[0]
    h.exchange([make_odom(r, t=3.0)], {'ned/odom': 1})
    got = h.exchange([sensor_imu], {'ned/imu': 1})
    assert len(got['ned/imu']) == 1
    assert h.node.pipeline.waiting_for_origin == waited
    assert 'waiting' not in h.node.diagnostic_status().message


def nan_position(r: np.ndarray) -> Odometry:
    return make_odom([float('nan'), r[1], r[2]], t=1.0)


@pytest.mark.parametrize('bad, reason', [
    (lambda r: make_odom(r, q_xyzw=(0.0, 0.0, 0.0, 2.0), t=1.0), 'bad_quaternion'),
    (nan_position, 'non_finite'),
    (lambda r: make_odom(r, pose_cov=np.full(36, np.inf), t=1.0), 'non_finite'),
    (lambda r: make_odom(r, frame_id='map', t=1.0), 'wrong_frame_id'),
    (lambda r: make_odom(r, child_frame_id='', t=1.0), 'wrong_frame_id'),
    (lambda r: make_odom(r, t=(1, 1_500_000_000)), 'bad_stamp'),
])
def test_a_malformed_first_message_is_not_the_origin(make_harness, bad, reason):
    h = make_harness(FIRST_FIX)
    r_bad, r_good = FIXES[1], FIXES[0]
    before = origin_parameters(h)
    got = h.exchange([bad(r_bad), make_odom(r_good, t=2.0)], {'ned/odom': 1, 'eci/odom': 1})
    assert h.node.pipeline.dropped == {reason: 1}
    assert len(got['ned/odom']) == 1 and got['ned/odom'][0].header.stamp.sec == 2
    assert np.linalg.norm(vec(got['ned/odom'][0].pose.pose.position)) \
        <= round_trip_tolerance(r_good)
    lat, lon, alt = (float(x) for x in fc.ecef2geodetic(r_good))
    assert origin_parameters(h) == (math.degrees(lat), math.degrees(lon), alt) != before
    assert len(origin_events(h)) <= 1   # one change, by the good fix


def test_reset_makes_the_next_fix_the_origin(make_harness):
    h = make_harness(FIRST_FIX)
    r1, r2 = FIXES[0], FIXES[0] + fc.ned2ecefv([500.0, 0.0, 0.0], math.radians(45.0),
                                                 math.radians(45.0))
    h.exchange([make_odom(r1, t=1.0)], {'ned/odom': 1})
    first = origin_parameters(h)
    answer = reset_origin(h)
    assert answer.success, answer.message
    # Reset: the Imu that comes first does not take the origin, and waits.
    h.exchange([make_imu(t=2.0, frame_id='imu_link')], {'eci/imu': 1})
    assert h.node.pipeline.waiting_for_origin == {'ned/imu': 1, 'enu/imu': 1}
    got = h.exchange([make_odom(r2, t=3.0)], {'ned/odom': 1})
    assert np.linalg.norm(vec(got['ned/odom'][0].pose.pose.position)) \
        <= round_trip_tolerance(r2)
    second = origin_parameters(h)
    lat, lon, alt = (float(x) for x in fc.ecef2geodetic(r2))
    assert second == (math.degrees(lat), math.degrees(lon), alt) != first
    # The fix before the reset is now 500 m south of the origin.
    got = h.exchange([make_odom(r1, t=4.0)], {'ned/odom': 1})
    # To second order in 500 m / R: the new origin's axes are turned by that angle, which
    # makes Down 500^2 / R = 4 cm and shortens North by 1.5 um.
    np.testing.assert_allclose(vec(got['ned/odom'][0].pose.pose.position)[:2],
                               [-500.0, 0.0], rtol=0, atol=3e-6)   # m
    np.testing.assert_allclose(vec(got['ned/odom'][0].pose.pose.position),
                               ned_from(r1, second), rtol=0, atol=round_trip_tolerance(r1))


def test_reset_with_origin_parameters_answers_false_with_the_reason(make_harness):
    h = make_harness({'outputs': ['ned'], 'latitude': 45.0, 'longitude': 45.0},
                     listen=[('ned/odom', Odometry)])
    answer = reset_origin(h)
    assert not answer.success
    assert 'parameters' in answer.message and 'first_fix' in answer.message
    r = FIXES[1]
    got = h.exchange([make_odom(r, t=1.0)], {'ned/odom': 1})
    assert origin_parameters(h) == (45.0, 45.0, 0.0)
    np.testing.assert_allclose(vec(got['ned/odom'][0].pose.pose.position),
                               ned_from(r, (45.0, 45.0, 0.0)), rtol=0, atol=1e-6)


def test_origin_set_by_hand_wins_until_the_next_reset(make_harness):
    h = make_harness(FIRST_FIX)
    # Set by hand while waiting: no wait any more, that origin is used.
    result = h.node.set_parameters_atomically([
        Parameter('latitude', value=10.0), Parameter('longitude', value=20.0),
        Parameter('altitude', value=30.0)])
    assert result.successful, result.reason
    r = FIXES[0]
    got = h.exchange([make_odom(r, t=1.0)], {'ned/odom': 1})
    assert origin_parameters(h) == (10.0, 20.0, 30.0)
    np.testing.assert_allclose(vec(got['ned/odom'][0].pose.pose.position),
                               ned_from(r, (10.0, 20.0, 30.0)), rtol=0, atol=1e-6)
    # After a reset the next fix is the origin again.
    assert reset_origin(h).success
    got = h.exchange([make_odom(r, t=2.0)], {'ned/odom': 1})
    assert np.linalg.norm(vec(got['ned/odom'][0].pose.pose.position)) \
        <= round_trip_tolerance(r)
    assert origin_parameters(h) != (10.0, 20.0, 30.0)
    # And one value set by hand afterwards replaces that part of the origin.
    assert h.node.set_parameters([Parameter('altitude', value=-50.0)])[0].successful
    assert h.node.get_parameter('altitude').value == -50.0
    assert h.node.pipeline.settings.altitude == -50.0


def test_origin_mode_changed_at_run_time(make_harness):
    h = make_harness({'outputs': ['ned']}, listen=[('ned/odom', Odometry)])
    assert h.node.set_parameters([Parameter('origin', value='first_fix')])[0].successful
    r = FIXES[2]
    got = h.exchange([make_odom(r, t=1.0)], {'ned/odom': 1})
    assert np.linalg.norm(vec(got['ned/odom'][0].pose.pose.position)) \
        <= round_trip_tolerance(r)
    refused = h.node.set_parameters([Parameter('origin', value='last_fix')])[0]
    assert not refused.successful and 'origin' in refused.reason
