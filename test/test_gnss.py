"""GNSS fixes: NavSatFix in and out, the guarded origin and `origin` for late joiners.

NavSatFix in: gnss/fix -> */gnss and the pipeline's fix; `fix` out of every Odometry; the
guarded origin (origin_max_std, STATUS_FIX or better). Pipeline tests drive its public
API as the node does; node tests run in-process (node_harness). Each class of bad
NavSatFix is a named, counted drop and never an origin.
"""

from __future__ import annotations

import math
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

import frame_converter as fc
from frame_converter.frames import C_NED_ENU
from frame_converter.pipeline import horizontal_std, Pipeline
from messages import make_imu, make_odom, stamp, vec
from node_harness import Harness, RELIABLE

ORIGIN = (48.1, 11.6, 500.0)   # deg, deg, m
VALUES = {'latitude': ORIGIN[0], 'longitude': ORIGIN[1], 'altitude': ORIGIN[2],
          'outputs': ['eci', 'ned', 'enu'], 'max_odom_age': 1.0, 'fix_output': True}
FIX_AT = (48.2, 11.7, 530.0)
ENU_COV = np.array([[4.0, 0.5, 0.1], [0.5, 9.0, 0.2], [0.1, 0.2, 25.0]])   # m^2
# ECEF round trips of a position cost a few ulp of |r| ~ 6.4e6 m (1e-9 m each); the
# covariances' rotations a few ulp of their largest element (25 m^2: 4e-15 each).
POSITION_TOL = 1e-8   # m
COV_TOL = 1e-12       # m^2
DEG_TOL = 1e-12       # deg, 0.1 um on the ground


def make(**values: Any) -> Pipeline:
    return Pipeline.from_values({**VALUES, **values})


def navsatfix(lat: float = FIX_AT[0], lon: float = FIX_AT[1], h: float = FIX_AT[2],
              cov: Any = ENU_COV, cov_type: int = NavSatFix.COVARIANCE_TYPE_KNOWN,
              status: int = NavSatStatus.STATUS_FIX, t: float = 10.0,
              frame_id: str = 'gps') -> NavSatFix:
    msg = NavSatFix()
    stamp(msg, t)
    msg.header.frame_id = frame_id
    msg.status.status = status
    msg.latitude, msg.longitude, msg.altitude = lat, lon, h
    msg.position_covariance = np.asarray(cov, dtype=float).ravel()
    msg.position_covariance_type = cov_type
    return msg


def ecef(lat: float, lon: float, h: float) -> np.ndarray:
    return fc.geodetic2ecef(math.radians(lat), math.radians(lon), h)


def c_enu_e(lat: float, lon: float) -> np.ndarray:
    return fc.ned_dcm(math.radians(lat), math.radians(lon)).T @ C_NED_ENU


def pose_cov(msg: Odometry) -> np.ndarray:
    return np.asarray(msg.pose.covariance).reshape(6, 6)


# --- NavSatFix in ----------------------------------------------------------------------------

@pytest.mark.parametrize('values', [{}, {'ned_mode': 'local_level'}, {'eci_model': 'gcrs'}])
def test_a_fix_gives_position_only_odometry_in_every_frame(values):
    pipeline = make(**values)
    fed = pipeline.navsatfix(navsatfix())
    assert fed.dropped is None and pipeline.published == {
        'eci/gnss': 1, 'ned/gnss': 1, 'enu/gnss': 1}
    eci, ned, enu = fed.outputs
    r = ecef(*FIX_AT)
    s_e = c_enu_e(*FIX_AT[:2]) @ ENU_COV @ c_enu_e(*FIX_AT[:2]).T
    # NED: the displacement from the origin in the origin's axes; ENU its reordering.
    c0 = fc.ned_dcm(math.radians(ORIGIN[0]), math.radians(ORIGIN[1]))
    expected_ned = c0 @ (r - ecef(*ORIGIN))
    np.testing.assert_allclose(vec(ned.pose.pose.position), expected_ned, rtol=0,
                               atol=POSITION_TOL)
    np.testing.assert_allclose(vec(enu.pose.pose.position), C_NED_ENU @ expected_ned,
                               rtol=0, atol=POSITION_TOL)
    np.testing.assert_allclose(pose_cov(ned)[:3, :3], c0 @ s_e @ c0.T, rtol=0, atol=COV_TOL)
    assert np.linalg.norm(vec(eci.pose.pose.position)) == pytest.approx(
        np.linalg.norm(r), abs=POSITION_TOL)   # ECI turns ECEF about the polar axis
    for out, frame in zip(fed.outputs, ('eci', 'ned', 'enu')):
        assert out.header.frame_id == frame and out.child_frame_id == 'gps'
        assert (out.header.stamp.sec, out.header.stamp.nanosec) == (10, 0)
        # Orientation and twist not provided: identity with variances -1, twist zero with
        # its covariance's element 0 -1.
        q = out.pose.pose.orientation
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
        cov = pose_cov(out)
        np.testing.assert_array_equal(np.diag(cov)[3:], [-1.0, -1.0, -1.0])
        assert not cov[:3, 3:].any() and not cov[3:, :3].any()
        assert not vec(out.twist.twist.linear).any() and not vec(out.twist.twist.angular).any()
        assert out.twist.covariance[0] == -1.0 and not np.asarray(out.twist.covariance)[1:].any()


def test_a_fix_becomes_the_pipeline_fix_without_velocity():
    pipeline = make()
    pipeline.navsatfix(navsatfix())
    fix = pipeline.fix
    np.testing.assert_allclose(fix.r, ecef(*FIX_AT), rtol=0, atol=POSITION_TOL)
    c = c_enu_e(*FIX_AT[:2])
    np.testing.assert_allclose(fix.r_cov, c @ ENU_COV @ c.T, rtol=0, atol=COV_TOL)
    assert fix.v_cov is None and fix.v_e is None   # no velocity
    assert fix.geodetic == pytest.approx((math.radians(FIX_AT[0]), math.radians(FIX_AT[1]),
                                          FIX_AT[2]), abs=0.0)
    assert fix.stamp_ns == 10 * 10**9


def test_diagonal_known_takes_the_variances_and_unknown_no_covariance():
    diagonal = make().navsatfix(navsatfix(cov_type=NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN))
    enu = diagonal.outputs[2]
    # Into ECEF at the fix, then into the origin's ENU axes (11 km away, turned).
    turn = c_enu_e(*ORIGIN[:2]).T @ c_enu_e(*FIX_AT[:2])
    np.testing.assert_allclose(pose_cov(enu)[:3, :3], turn @ np.diag(np.diag(ENU_COV)) @ turn.T,
                               rtol=0, atol=COV_TOL)
    pipeline = make()
    unknown = pipeline.navsatfix(navsatfix(cov_type=NavSatFix.COVARIANCE_TYPE_UNKNOWN))
    assert all(out.pose.covariance[0] == -1.0 for out in unknown.outputs)
    assert pipeline.fix.r_cov is None


def test_the_imu_takes_no_made_up_velocity_from_a_fix():
    # An ECEF-framed Imu's ECI acceleration needs v_eb^e: a NavSatFix has none, so that
    # output waits for an Odometry; the NED/ENU outputs (fixed axes) need no fix.
    pipeline = make(outputs=['eci', 'ned'])
    pipeline.navsatfix(navsatfix())
    imu = make_imu(a=(0.1, 0.2, 9.8), t=10.0, frame_id='earth')
    fed = pipeline.imu(imu)
    assert fed.skipped == ('eci',) and fed.outputs[1] is not None
    pipeline.odometry(make_odom(ecef(*FIX_AT), t=10.0))
    assert pipeline.imu(imu).skipped == ()


def test_a_fix_serves_the_local_level_axes_of_a_sensor_framed_imu():
    pipeline = make(ned_mode='local_level', outputs=['ned'])
    imu = make_imu(t=10.0, frame_id='imu_link')
    assert pipeline.imu(imu).skipped == ('ned',)
    pipeline.navsatfix(navsatfix())
    assert pipeline.imu(imu).skipped == ()


# One per class of bad input: the message, its reason, words of its detail.
BAD = {
    'nan': (navsatfix(lat=math.nan), 'non_finite', 'latitude'),
    'inf_covariance': (navsatfix(cov=np.full(9, math.inf)), 'non_finite',
                       'position_covariance'),
    'latitude_above_90': (navsatfix(lat=90.5), 'out_of_range', 'latitude 90.5'),
    'longitude_beyond_180': (navsatfix(lon=-180.25), 'out_of_range', 'longitude -180.25'),
    'height_below_range': (navsatfix(h=-1.5e4), 'out_of_range', 'altitude -15000'),
    'height_above_range': (navsatfix(h=2e8), 'out_of_range', 'altitude 2e+08'),
    'negative_variance': (navsatfix(cov=np.diag([4.0, -1.0, 9.0])), 'bad_covariance',
                          'variance 1 is negative'),
    'non_symmetric_known': (navsatfix(cov=[[4.0, 0.5, 0], [0.4, 9.0, 0], [0, 0, 25.0]]),
                            'bad_covariance', 'not symmetric'),
    'no_fix': (navsatfix(status=NavSatStatus.STATUS_NO_FIX, lat=math.nan), 'no_fix',
               'STATUS_NO_FIX'),
    'bad_stamp': (None, 'bad_stamp', 'nanosec'),
    'empty_frame_id': (navsatfix(frame_id=''), 'wrong_frame_id', 'empty'),
    'malformed': (b'\x00\x01\x00\x00\x05', 'malformed', 'truncated'),
}


@pytest.mark.parametrize('case', BAD)
def test_a_bad_fix_is_a_named_counted_drop_and_never_an_origin(case):
    msg, reason, words = BAD[case]
    if msg is None:
        msg = navsatfix()
        msg.header.stamp.nanosec = 10**9
    pipeline = make(origin='first_fix')
    fed = pipeline.navsatfix(msg)
    assert fed.dropped is not None and fed.dropped.reason == reason
    assert words in fed.dropped.detail
    assert pipeline.dropped == {reason: 1} and pipeline.received == {'gnss': 1}
    assert fed.outputs == () and fed.origin is None and pipeline.awaiting_origin
    assert not pipeline.fix.valid


def test_a_non_symmetric_approximated_covariance_is_taken():
    # Only a KNOWN covariance must be symmetric; an APPROXIMATED one is symmetrised.
    fed = make().navsatfix(navsatfix(cov=[[4.0, 0.5, 0], [0.4, 9.0, 0], [0, 0, 25.0]],
                                     cov_type=NavSatFix.COVARIANCE_TYPE_APPROXIMATED))
    assert fed.dropped is None
    cov = pose_cov(fed.outputs[1])
    np.testing.assert_array_equal(cov, cov.T)


# --- fix out ---------------------------------------------------------------------------------

@pytest.mark.parametrize('at', [FIX_AT, (-33.9, 151.2, 10700.0), (12.5, -179.99, -30.0)])
def test_every_odometry_gives_its_geodetic_fix(at):
    pipeline = make()
    c = c_enu_e(*at[:2])
    cov6 = np.zeros((6, 6))
    cov6[:3, :3] = c @ ENU_COV @ c.T
    cov6[3:, 3:] = 1e-4 * np.eye(3)
    fed = pipeline.odometry(make_odom(ecef(*at), t=(7, 5), pose_cov=cov6))
    fix = fed.fix
    assert isinstance(fix, NavSatFix) and pipeline.fix_published == 1
    assert fix.header.frame_id == 'base_link' and fix.header.stamp.nanosec == 5
    assert fix.status.status == NavSatStatus.STATUS_FIX
    assert (fix.latitude, fix.longitude) == pytest.approx(at[:2], abs=DEG_TOL)
    assert fix.altitude == pytest.approx(at[2], abs=POSITION_TOL)
    assert fix.position_covariance_type == NavSatFix.COVARIANCE_TYPE_KNOWN
    np.testing.assert_allclose(np.asarray(fix.position_covariance).reshape(3, 3), ENU_COV,
                               rtol=0, atol=COV_TOL)


def test_a_fix_out_of_an_odometry_without_pose_covariance_is_unknown():
    fed = make().odometry(make_odom(ecef(*FIX_AT), pose_cov=np.r_[-1.0, np.zeros(35)]))
    assert fed.fix.position_covariance_type == NavSatFix.COVARIANCE_TYPE_UNKNOWN
    assert not np.asarray(fed.fix.position_covariance).any()


def test_fix_output_off_makes_none():
    pipeline = Pipeline.from_values({**VALUES, 'fix_output': False})
    assert not Pipeline.from_values({'outputs': ['eci']}).settings.fix_output   # default
    assert pipeline.odometry(make_odom(ecef(*FIX_AT))).fix is None
    assert pipeline.fix_published == 0


def test_navsatfix_in_and_fix_out_round_trip():
    # A NavSatFix's fix fed back as an ECEF Odometry gives the NavSatFix again.
    pipeline = make()
    pipeline.navsatfix(navsatfix())
    cov6 = np.zeros((6, 6))
    cov6[:3, :3] = pipeline.fix.r_cov
    fix = pipeline.odometry(make_odom(pipeline.fix.r, pose_cov=cov6)).fix
    assert (fix.latitude, fix.longitude) == pytest.approx(FIX_AT[:2], abs=DEG_TOL)
    assert fix.altitude == pytest.approx(FIX_AT[2], abs=POSITION_TOL)
    np.testing.assert_allclose(np.asarray(fix.position_covariance).reshape(3, 3), ENU_COV,
                               rtol=0, atol=COV_TOL)


# --- the guarded origin ----------------------------------------------------------------------

@pytest.mark.parametrize('theta', [0.0, 0.4, 1.2])
def test_horizontal_std_is_the_larger_horizontal_axis(theta):
    # A horizontal ellipse of axes 3 m and 1 m turned by theta, with a vertical 10 m.
    rot = np.array([[math.cos(theta), -math.sin(theta), 0], [math.sin(theta),
                                                             math.cos(theta), 0], [0, 0, 1]])
    enu = rot @ np.diag([9.0, 1.0, 100.0]) @ rot.T
    c = c_enu_e(*FIX_AT[:2])
    assert horizontal_std(ecef(*FIX_AT), c @ enu @ c.T) == pytest.approx(3.0, rel=1e-12)


def test_first_fix_takes_a_navsatfix_within_origin_max_std():
    pipeline = make(origin='first_fix', origin_max_std=2.5)
    # sqrt of the larger eigenvalue of [[4, .5], [.5, 9]]: 3.05 m > 2.5 m.
    fed = pipeline.navsatfix(navsatfix())
    assert fed.origin is None and 'exceeds origin_max_std' in fed.refused_origin
    assert pipeline.awaiting_origin and pipeline.waiting_for_origin == {
        'ned/gnss': 1, 'enu/gnss': 1}
    assert fed.outputs[0] is not None and fed.outputs[1:] == (None, None)
    fed = pipeline.navsatfix(navsatfix(cov=ENU_COV / 4, lat=48.3))
    assert fed.origin is not None and not pipeline.awaiting_origin
    assert (fed.origin.latitude, fed.origin.longitude) == pytest.approx((48.3, FIX_AT[1]),
                                                                        abs=DEG_TOL)
    assert fed.origin.altitude == pytest.approx(FIX_AT[2], abs=POSITION_TOL)
    assert np.abs(vec(fed.outputs[1].pose.pose.position)).max() < POSITION_TOL


@pytest.mark.parametrize('status', [NavSatStatus.STATUS_UNKNOWN])
def test_a_navsatfix_below_status_fix_is_no_origin(status):
    pipeline = make(origin='first_fix')
    fed = pipeline.navsatfix(navsatfix(status=status))
    assert fed.dropped is None and fed.origin is None and 'STATUS_FIX' in fed.refused_origin
    assert pipeline.navsatfix(navsatfix(status=NavSatStatus.STATUS_SBAS_FIX)).origin


def test_origin_max_std_refuses_an_odometry_without_covariance_and_reset_obeys_it():
    pipeline = make(origin='first_fix', origin_max_std=5.0)
    fed = pipeline.odometry(make_odom(ecef(*FIX_AT), pose_cov=np.r_[-1.0, np.zeros(35)]))
    assert fed.origin is None and 'covariance' in fed.refused_origin
    cov6 = np.eye(6)   # 1 m
    assert pipeline.odometry(make_odom(ecef(*FIX_AT), pose_cov=cov6)).origin is not None
    assert pipeline.reset_origin()[0]
    assert pipeline.odometry(make_odom(ecef(*FIX_AT), pose_cov=100 * cov6)).origin is None
    assert pipeline.odometry(make_odom(ecef(*FIX_AT), pose_cov=cov6)).origin is not None


def test_default_origin_takes_any_odometry():
    pipeline = make(origin='first_fix')
    assert pipeline.odometry(make_odom(ecef(*FIX_AT))).origin is not None


# --- the node ---------------------------------------------------------------------------------

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def harness():
    made = []

    def make_harness(parameters):
        h = Harness(parameters)
        made.append(h)
        return h

    yield make_harness
    for h in made:
        h.close()


def late_origin(h: Harness) -> list[NavSatFix]:
    got: list[NavSatFix] = []
    h.probe.create_subscription(NavSatFix, 'origin', got.append, LATCHED)
    return got


def test_node_converts_gnss_fix_and_publishes_fix(harness):
    h = harness({**VALUES})
    for topic, msg_type in (('ned/gnss', Odometry), ('enu/gnss', Odometry),
                            ('eci/gnss', Odometry), ('fix', NavSatFix), ('ned/imu', Imu)):
        h.listen(topic, msg_type)
    gnss_pub = h.probe.create_publisher(NavSatFix, 'gnss/fix', RELIABLE)
    h.wait_connected()
    assert h.spin_until(lambda: gnss_pub.get_subscription_count() > 0, 10.0)
    gnss_pub.publish(navsatfix())
    assert h.spin_until(lambda: all(h.inbox[t] for t in ('ned/gnss', 'enu/gnss', 'eci/gnss')),
                        5.0)
    assert h.inbox['ned/gnss'][0].child_frame_id == 'gps'
    got = h.exchange([make_odom(ecef(*FIX_AT), child_frame_id='antenna')], {'fix': 1})
    assert got['fix'][0].header.frame_id == 'antenna'
    assert got['fix'][0].latitude == pytest.approx(FIX_AT[0], abs=DEG_TOL)
    bad = navsatfix(lat=95.0)
    gnss_pub.publish(bad)
    assert h.spin_until(lambda: h.node.pipeline.dropped['out_of_range'] == 1, 5.0)


def test_a_late_subscriber_gets_the_parameters_origin_at_once(harness):
    h = harness({**VALUES})
    h.spin_for(0.2)
    got = late_origin(h)
    assert h.spin_until(lambda: bool(got), 5.0)
    assert (got[0].latitude, got[0].longitude, got[0].altitude) == ORIGIN
    assert got[0].header.frame_id == 'ned' and got[0].status.status == 0


def test_the_origin_of_a_first_fix_is_published_and_latched(harness):
    h = harness({**VALUES, 'origin': 'first_fix', 'origin_max_std': 10.0})
    gnss_pub = h.probe.create_publisher(NavSatFix, 'gnss/fix', RELIABLE)
    assert h.spin_until(lambda: gnss_pub.get_subscription_count() > 0, 10.0)
    early = late_origin(h)
    h.spin_for(0.3)
    assert not early   # first_fix: no origin yet
    gnss_pub.publish(navsatfix(status=NavSatStatus.STATUS_NO_FIX))
    gnss_pub.publish(navsatfix())
    assert h.spin_until(lambda: bool(early), 5.0)
    late = late_origin(h)
    assert h.spin_until(lambda: bool(late), 5.0)
    for got in (early[-1], late[0]):
        assert (got.latitude, got.longitude) == pytest.approx(FIX_AT[:2], abs=DEG_TOL)
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == (10, 0)
    assert h.node.get_parameter('latitude').value == pytest.approx(FIX_AT[0], abs=DEG_TOL)
    assert h.node.pipeline.dropped['no_fix'] == 1


def test_a_parameter_change_of_the_origin_is_published_again(harness):
    h = harness({**VALUES})
    got = late_origin(h)
    assert h.spin_until(lambda: bool(got), 5.0)
    assert h.node.set_parameters([Parameter('latitude', value=-12.5)])[0].successful
    assert h.spin_until(lambda: len(got) == 2, 5.0)
    assert (got[1].latitude, got[1].longitude) == (-12.5, ORIGIN[1])
    late = late_origin(h)   # the latched one is the new origin
    assert h.spin_until(lambda: bool(late), 5.0) and late[0].latitude == -12.5
