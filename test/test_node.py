"""The node in-process: Groves' examples through ROS messages, conventions, parameters."""

from __future__ import annotations

from collections import Counter
import math
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

import frame_converter as fc
from messages import make_imu, make_odom, odom_arrays, quat_wxyz, vec, wxyz_to_xyzw
from node_harness import Harness
from printed import assert_printed

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'frame_converter.yaml'
TOPICS = [('eci/odom', Odometry), ('ned/odom', Odometry), ('enu/odom', Odometry),
          ('eci/imu', Imu), ('ned/imu', Imu), ('enu/imu', Imu)]


@pytest.fixture
def make_harness():
    made = []

    def make(parameters=None, listen=TOPICS, connect=True, **kwargs):
        h = Harness(parameters, **kwargs)
        made.append(h)
        for topic, msg_type in listen:
            h.listen(topic, msg_type)
        if connect:
            h.wait_connected()
        return h

    yield make
    for h in made:
        h.close()


ALL_OUTPUTS = {'outputs': ['eci', 'ned', 'enu']}
R_24 = [4000000.0, 2900000.0, 4000000.0]


def test_example_2_4_through_the_node(make_harness):
    h = make_harness({'twist_frame': 'parent', 'outputs': ['eci']},
                     listen=[('eci/odom', Odometry), ('eci/imu', Imu)])
    odom = make_odom(R_24, v=[5.0, 5.0, 5.0], w=[0.001, 0.0, 0.0], t=10000.0)
    imu = make_imu(w=[0.001, 0.0, 0.0], a=[5.0, 0.0, 0.0], t=10000.0)
    got = h.exchange([odom, imu], {'eci/odom': 1, 'eci/imu': 1})
    out = got['eci/odom'][0]
    assert out.header.frame_id == 'eci' and out.child_frame_id == 'base_link'
    assert out.header.stamp == odom.header.stamp
    assert_printed(vec(out.pose.pose.position), ['1050582.602', '4827657.423', '4000000'])
    assert_printed(vec(out.twist.twist.linear), ['-351.64124', '83.66960078', '5'])
    assert_printed(vec(out.twist.twist.angular), ['0.0007457', '0.000666282', '7.29212E-05'])
    # The body's attitude relative to ECI is the Earth's turn since t0: C_b^i = C_e^i.
    np.testing.assert_allclose(fc.quat2dcm(quat_wxyz(out.pose.pose.orientation)),
                               fc.eci_dcm(10000.0), atol=1e-15)
    imu_out = got['eci/imu'][0]
    assert imu_out.header.frame_id == 'eci'
    assert_printed(vec(imu_out.linear_acceleration), ['3.721883887', '3.305796161', '0'])
    assert_printed(vec(imu_out.angular_velocity), ['0.0007457', '0.000666282', '7.29212E-05'])


LAT45 = math.radians(45.0)
R_25 = fc.geodetic2ecef(LAT45, LAT45, 0.0)


def example_2_5_ecef():
    w_en = fc.transport_rate([5.0, 5.0, 5.0], LAT45, 0.0)
    return (fc.ned2ecefv([5.0, 5.0, 5.0], LAT45, LAT45),
            fc.ned2ecefv([5.0, 0.0, 0.0], LAT45, LAT45),
            fc.ned2ecef_rate([0.001, 0.0, 0.0], LAT45, LAT45, w_en))


def test_example_2_5_through_the_node(make_harness):
    h = make_harness({'twist_frame': 'parent', 'ned_mode': 'local_level',
                      'latitude': 45.0, 'longitude': 45.0, 'outputs': ['ned', 'enu']},
                     listen=[('ned/odom', Odometry), ('ned/imu', Imu), ('enu/imu', Imu)])
    v_e, a_e, w_e = example_2_5_ecef()
    assert_printed(v_e[:2], ['-8.53553391', '-1.46446609'])
    assert_printed(w_e, ['-0.00049944', '-0.00050056', '0.000708214'])
    odom = make_odom(R_25, v=v_e, w=w_e, t=5.0)
    imu = make_imu(w=w_e, a=a_e, t=5.0)
    got = h.exchange([odom, imu], {'ned/odom': 1, 'ned/imu': 1, 'enu/imu': 1})
    out = got['ned/odom'][0]
    assert out.header.frame_id == 'ned'
    np.testing.assert_allclose(vec(out.pose.pose.position), 0.0, atol=1e-8)   # m
    assert_printed(vec(out.twist.twist.linear), ['5', '5', '5'])
    w_nb = vec(out.twist.twist.angular)
    assert_printed(w_nb[:1], ['0.001'])
    assert np.all(np.abs(w_nb[1:]) <= 8 * np.spacing(1e-3))   # rad/s; printed ~1e-20
    imu_out = got['ned/imu'][0]
    assert_printed(vec(imu_out.linear_acceleration), ['5', '0', '0'])
    assert_printed(vec(imu_out.angular_velocity)[:1], ['0.001'])
    assert np.all(np.abs(vec(imu_out.angular_velocity)[1:]) <= 8 * np.spacing(1e-3))
    # ENU is NED relabelled (REP 103): (E, N, U) = (N_2, N_1, -N_3).
    enu = got['enu/imu'][0]
    assert enu.header.frame_id == 'enu'
    np.testing.assert_allclose(vec(enu.linear_acceleration), [0.0, 5.0, 0.0], atol=1e-12)


def test_child_frame_twist(make_harness):
    h = make_harness(ALL_OUTPUTS, listen=TOPICS[:3])
    c_b_e = fc.euler2dcm(0.3, -0.4, 2.0)
    q = fc.dcm2quat(c_b_e)
    v_b, w_b = np.array([10.0, -1.0, 0.5]), np.array([0.01, 0.02, -0.03])
    r = fc.geodetic2ecef(math.radians(10.0), math.radians(-170.0), 500.0)
    t = 3600.0
    got = h.exchange([make_odom(r, v=v_b, w=w_b, q_xyzw=wxyz_to_xyzw(q), t=t)],
                     {'eci/odom': 1, 'ned/odom': 1, 'enu/odom': 1})
    eci = odom_arrays(got['eci/odom'][0])
    c_b_i = fc.ecef2eci_attitude(c_b_e, t)
    np.testing.assert_allclose(fc.quat2dcm(eci['q']), c_b_i, atol=1e-14)
    # Twist stays in body axes: v_ib^b = C_i^b v_ib^i, omega_ib^b = C_i^b omega_ib^i.
    np.testing.assert_allclose(eci['v'], c_b_i.T @ fc.ecef2eciv(r, c_b_e @ v_b, t),
                               atol=1e-9)   # m/s
    np.testing.assert_allclose(eci['w'], w_b + c_b_e.T @ [0, 0, fc.WGS84.omega_ie],
                               atol=1e-15)   # rad/s
    # Relative to the Earth-fixed NED frame the body-axes twist is unchanged.
    ned = odom_arrays(got['ned/odom'][0])
    np.testing.assert_array_equal(ned['v'], v_b)
    np.testing.assert_array_equal(ned['w'], w_b)
    enu = odom_arrays(got['enu/odom'][0])
    np.testing.assert_array_equal(enu['v'], v_b)
    np.testing.assert_allclose(enu['r'], fc.ned2enu(ned['r']), atol=0)
    np.testing.assert_allclose(fc.quat2dcm(enu['q']), fc.C_NED_ENU @ fc.quat2dcm(ned['q']),
                               atol=1e-15)


def test_parent_and_child_twist_agree(make_harness):
    # The same motion given both ways gives the same inertial velocity.
    c_b_e = fc.euler2dcm(0.1, 0.2, 0.3)
    q = wxyz_to_xyzw(fc.dcm2quat(c_b_e))
    v_b, w_b = np.array([3.0, 2.0, 1.0]), np.array([0.1, 0.0, -0.1])
    child = make_harness({'outputs': ['eci']}, listen=[('eci/odom', Odometry)])
    a = child.exchange([make_odom(R_24, v=v_b, w=w_b, q_xyzw=q, t=100.0)], {'eci/odom': 1})
    child.close()
    parent = make_harness({'outputs': ['eci'], 'twist_frame': 'parent'},
                          listen=[('eci/odom', Odometry)])
    b = parent.exchange([make_odom(R_24, v=c_b_e @ v_b, w=c_b_e @ w_b, q_xyzw=q, t=100.0)],
                        {'eci/odom': 1})
    out_a, out_b = odom_arrays(a['eci/odom'][0]), odom_arrays(b['eci/odom'][0])
    c_b_i = fc.quat2dcm(out_a['q'])
    np.testing.assert_allclose(c_b_i @ out_a['v'], out_b['v'], atol=1e-9)
    np.testing.assert_allclose(c_b_i @ out_a['w'], out_b['w'], atol=1e-15)


def test_local_level_child_twist_is_relative_to_the_moving_frame(make_harness):
    h = make_harness({'ned_mode': 'local_level', 'latitude': 45.0, 'longitude': 45.0,
                      'outputs': ['ned']}, listen=[('ned/odom', Odometry)])
    v_e, _, w_e = example_2_5_ecef()
    c_b_e = fc.euler2dcm(0.2, 0.1, -0.5)
    got = h.exchange([make_odom(R_25, v=c_b_e.T @ v_e, w=c_b_e.T @ w_e,
                                q_xyzw=wxyz_to_xyzw(fc.dcm2quat(c_b_e)), t=1.0)],
                     {'ned/odom': 1})
    out = odom_arrays(got['ned/odom'][0])
    c_b_n = fc.quat2dcm(out['q'])
    np.testing.assert_allclose(c_b_n @ out['v'], [5.0, 5.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(c_b_n @ out['w'], [0.001, 0.0, 0.0], atol=1e-17)


def test_ned_position_is_the_displacement_from_the_origin(make_harness):
    h = make_harness({'latitude': 52.0, 'longitude': 4.5, 'altitude': 10.0,
                      'outputs': ['ned', 'enu']}, listen=TOPICS[1:3])
    lat0, lon0 = math.radians(52.0), math.radians(4.5)
    r = fc.ned2ecef([100.0, -20.0, 5.0], lat0, lon0, 10.0)
    got = h.exchange([make_odom(r)], {'ned/odom': 1, 'enu/odom': 1})
    np.testing.assert_allclose(vec(got['ned/odom'][0].pose.pose.position), [100.0, -20.0, 5.0],
                               atol=1e-8)   # m
    np.testing.assert_allclose(vec(got['enu/odom'][0].pose.pose.position), [-20.0, 100.0, -5.0],
                               atol=1e-8)   # m


# imu_orientation_reference: C_e^ref, the reference axes of a sensor-framed orientation
# (without an Odometry the local-level axes are the origin's, at 0 N 0 E here).
_C_E_REF = {'ecef': np.eye(3), 'ned': fc.ned_dcm(0.0, 0.0),
            'enu': fc.C_NED_ENU @ fc.ned_dcm(0.0, 0.0)}


@pytest.mark.parametrize('reference', [None, 'enu', 'ned', 'ecef'])
def test_sensor_framed_imu(make_harness, reference):
    params = {**ALL_OUTPUTS} if reference is None \
        else {**ALL_OUTPUTS, 'imu_orientation_reference': reference}
    h = make_harness(params, listen=TOPICS[3:])
    c_e_ref = _C_E_REF[reference or 'enu']   # enu by default (REP 103)
    c_b_e = fc.euler2dcm(0.5, 0.2, -1.0)
    c_b_ref = c_e_ref @ c_b_e
    w, a = [0.1, -0.2, 0.3], [0.5, 0.1, 9.8]
    imu = make_imu(q_xyzw=wxyz_to_xyzw(fc.dcm2quat(c_b_ref)), w=w, a=a, t=500.0,
                   frame_id='imu_link', q_cov=c_e_ref @ np.diag([1e-4, 2e-4, 3e-4]) @ c_e_ref.T)
    got = h.exchange([imu], {'eci/imu': 1, 'ned/imu': 1, 'enu/imu': 1})
    noted = 0 if reference == 'ecef' else 1
    assert h.node.pipeline.noted == Counter({'imu_at_origin_vertical': noted} if noted else {})
    values = {kv.key: kv.value for kv in h.node.diagnostic_status().values}
    assert values.get('imu at origin vertical', '0') == str(noted)
    for topic, c_e_x in (('eci/imu', fc.eci_dcm(500.0)),
                         ('ned/imu', fc.ned_dcm(0.0, 0.0)),
                         ('enu/imu', fc.C_NED_ENU @ fc.ned_dcm(0.0, 0.0))):
        out = got[topic][0]
        assert out.header.frame_id == 'imu_link'   # REP 145: still the sensor's frame
        np.testing.assert_array_equal(vec(out.angular_velocity), w)
        np.testing.assert_array_equal(vec(out.linear_acceleration), a)
        np.testing.assert_allclose(fc.quat2dcm(quat_wxyz(out.orientation)), c_e_x @ c_b_e,
                                   atol=1e-14)
        cov = np.asarray(out.orientation_covariance).reshape(3, 3)
        np.testing.assert_allclose(cov, c_e_x @ np.diag([1e-4, 2e-4, 3e-4]) @ c_e_x.T,
                                   atol=1e-19)
        np.testing.assert_array_equal(cov, cov.T)


def test_a_raw_imu_without_orientation_converts_and_is_noted(make_harness):
    # imu/data_raw: the orientation all zero, its covariance's element 0 not -1. Its rate
    # and specific force come through; the orientation stays zero, marked not provided.
    h = make_harness(ALL_OUTPUTS, listen=TOPICS[3:])
    raw = make_imu(q_xyzw=(0.0, 0.0, 0.0, 0.0), w=[0.1, -0.2, 0.3], a=[0.5, 0.1, 9.8],
                   t=10.1, frame_id='imu_link')
    got = h.exchange([make_odom(R_24, t=10.0), raw], {'eci/imu': 1, 'ned/imu': 1, 'enu/imu': 1})
    for topic in ('eci/imu', 'ned/imu', 'enu/imu'):
        (out,) = got[topic]
        assert list(vec(out.angular_velocity)) == [0.1, -0.2, 0.3]   # raw: the sensor's own
        assert list(vec(out.linear_acceleration)) == [0.5, 0.1, 9.8]
        o = out.orientation
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 0.0)
        assert out.orientation_covariance[0] == -1.0
    assert h.node.pipeline.dropped == {}
    assert h.node.pipeline.noted == Counter({'imu_without_orientation': 1})
    values = {kv.key: kv.value for kv in h.node.diagnostic_status().values}
    assert values['imu without orientation'] == '1' and values['dropped bad_quaternion'] == '0'


def test_ecef_imu_without_odometry_skips_eci_only(make_harness):
    h = make_harness(ALL_OUTPUTS, listen=TOPICS[3:])
    got = h.exchange([make_imu(w=[0.0, 0.0, 0.1], a=[1.0, 0.0, 0.0], t=10.0)],
                     {'ned/imu': 1, 'enu/imu': 1})
    h.spin_for(0.2)
    assert got['eci/imu'] == [] and h.inbox['eci/imu'] == []
    assert h.node.pipeline.skipped['eci'] == 1
    # An Odometry too old for the Imu does not count either (max_odom_age = 0.5 s).
    h.exchange([make_odom(R_24, t=10.0)], {})
    h.exchange([make_imu(a=[1.0, 0.0, 0.0], t=10.6)], {'ned/imu': 1})
    assert h.node.pipeline.skipped['eci'] == 2
    got = h.exchange([make_imu(a=[1.0, 0.0, 0.0], t=10.4)], {'eci/imu': 1})
    np.testing.assert_allclose(vec(got['eci/imu'][0].linear_acceleration),
                               fc.ecef2ecia(R_24, [0, 0, 0], [1.0, 0, 0], 10.4), atol=1e-12)


def test_covariances(make_harness):
    h = make_harness({'outputs': ['eci', 'ned'], 'latitude': 30.0, 'longitude': 60.0},
                     listen=[('eci/odom', Odometry), ('ned/odom', Odometry),
                             ('eci/imu', Imu)])
    rng = np.random.default_rng(5)
    m = rng.normal(size=(6, 6))
    pose_cov = m @ m.T
    twist_cov = np.diag([0.01, 0.02, 0.03, 1e-4, 2e-4, 3e-4])
    c_b_e = fc.euler2dcm(0.1, 0.2, 0.3)
    t = 2000.0
    odom = make_odom(R_24, v=[1.0, 2.0, 3.0], q_xyzw=wxyz_to_xyzw(fc.dcm2quat(c_b_e)), t=t,
                     pose_cov=pose_cov, twist_cov=twist_cov)
    got = h.exchange([odom], {'eci/odom': 1, 'ned/odom': 1})
    eci = odom_arrays(got['eci/odom'][0])
    c_e_i = fc.eci_dcm(t)
    t6 = np.kron(np.eye(2), c_e_i)
    np.testing.assert_allclose(eci['pose_cov'], t6 @ pose_cov @ t6.T, rtol=1e-12, atol=1e-12)
    for cov in (eci['pose_cov'], eci['twist_cov']):
        np.testing.assert_array_equal(cov, cov.T)
    # Child-axes inertial twist: v_ib^b = v_eb^b + C_e^b (omega_ie x r), so position and
    # attitude errors add; check against a numerical Jacobian of the core's own answer.
    def v_ib_b(x):
        dr, dpsi = x[:3], x[3:]
        c = (np.eye(3) + fc.skew(dpsi)) @ c_b_e
        r = np.asarray(R_24) + dr
        v_i = fc.ecef2eciv(r, c @ [1.0, 2.0, 3.0], t)
        return np.concatenate([(c_e_i @ c).T @ v_i,
                               (c_e_i @ c).T @ fc.ecef2eci_rate(np.zeros(3), t)])
    eps = 1e-3
    jac = np.stack([(v_ib_b(eps * e) - v_ib_b(-eps * e)) / (2 * eps) for e in np.eye(6)],
                   axis=1)
    # The input twist itself enters with the identity (it stays in body axes).
    expected = twist_cov + jac @ pose_cov @ jac.T
    np.testing.assert_allclose(eci['twist_cov'], expected, rtol=1e-6, atol=1e-14)
    ned = odom_arrays(got['ned/odom'][0])
    c_e_n = fc.ned_dcm(math.radians(30.0), math.radians(60.0))
    t6 = np.kron(np.eye(2), c_e_n)
    np.testing.assert_allclose(ned['pose_cov'], t6 @ pose_cov @ t6.T, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(ned['twist_cov'], twist_cov)   # body axes, Earth-relative

    # An Imu with one field marked "not provided" (-1): that field and its covariance
    # pass through untouched.
    marker = np.zeros(9)
    marker[0] = -1.0
    imu = make_imu(q_xyzw=(0.0, 0.0, 0.0, 0.0), w=[0.0, 0.0, 0.1], a=[1.0, 0.0, 0.0], t=t,
                   q_cov=marker, w_cov=np.eye(3) * 1e-6, a_cov=np.eye(3) * 1e-2)
    got = h.exchange([imu], {'eci/imu': 1})
    out = got['eci/imu'][0]
    np.testing.assert_array_equal(out.orientation_covariance, marker)
    assert quat_wxyz(out.orientation).tolist() == [0.0, 0.0, 0.0, 0.0]
    w_cov = np.asarray(out.angular_velocity_covariance).reshape(3, 3)
    np.testing.assert_allclose(w_cov, 1e-6 * np.eye(3), atol=1e-21)   # isotropic: unchanged
    a_cov = np.asarray(out.linear_acceleration_covariance).reshape(3, 3)
    om = fc.skew([0.0, 0.0, fc.WGS84.omega_ie])
    # a_ib^i = C a + 2 C Omega v_e + C Omega^2 r with the Odometry's r and v_e = C_b^e v^b,
    # whose errors are (dr, -[v_e x] psi + C_b^e dv^b): (r, v_e) correlated through the pose.
    v_e = c_b_e @ [1.0, 2.0, 3.0]
    j_fix = np.zeros((6, 12))
    j_fix[:3, :3] = np.eye(3)
    j_fix[3:, 3:6] = -fc.skew(v_e)
    j_fix[3:, 6:9] = c_b_e
    sigma = np.zeros((12, 12))
    sigma[:6, :6], sigma[6:, 6:] = pose_cov, twist_cov
    j_a = np.hstack([c_e_i @ om @ om, 2 * c_e_i @ om]) @ j_fix
    np.testing.assert_allclose(a_cov, 1e-2 * np.eye(3) + j_a @ sigma @ j_a.T,
                               rtol=1e-12, atol=1e-18)


def test_shipped_yaml_with_params_file(make_harness):
    h = make_harness(cli_args=['--ros-args', '--params-file', str(CONFIG)], listen=[])
    node = h.node
    assert node.get_parameter('latitude').value == 45.0
    assert node.get_parameter('longitude').value == 45.0
    assert node.get_parameter('ecef_frame_id').value == 'earth'
    assert list(node.get_parameter('outputs').value) == ['eci', 'ned', 'enu']
    assert node.pipeline.settings.outputs == ('eci', 'ned', 'enu')
    # Every declared parameter is in the file, so the file documents them all.
    text = CONFIG.read_text()
    for name in node.get_parameters_by_prefix(''):
        if not name.startswith(('qos_overrides', 'use_sim_time', 'start_type_description')):
            assert f'{name}:' in text, name


def test_namespace_and_remap_as_cli_args(make_harness):
    h = make_harness(
        {'outputs': ['eci']},
        cli_args=['--ros-args', '-r', '__ns:=/robot1', '-r', 'ecef/odom:=/gnss/odom_ecef'],
        listen=[], connect=False)
    h.odom_pub = h.probe.create_publisher(Odometry, '/gnss/odom_ecef', 10)
    h.imu_pub = h.probe.create_publisher(Imu, '/robot1/ecef/imu', 10)
    h.listen('/robot1/eci/odom', Odometry)
    h.wait_connected()
    got = h.exchange([make_odom(R_24, t=1.0)], {'/robot1/eci/odom': 1})
    assert got['/robot1/eci/odom'][0].header.frame_id == 'eci'
    assert h.node.get_namespace() == '/robot1'


def test_parameter_change_accepted_from_the_next_message(make_harness):
    h = make_harness({'outputs': ['ned']}, listen=[('ned/odom', Odometry)])
    lat, lon = math.radians(10.0), math.radians(20.0)
    r = fc.geodetic2ecef(lat, lon, 30.0)
    result = h.node.set_parameters_atomically([
        Parameter('latitude', value=10.0), Parameter('longitude', value=20.0),
        Parameter('altitude', value=30.0)])
    assert result.successful, result.reason
    got = h.exchange([make_odom(r)], {'ned/odom': 1})
    np.testing.assert_allclose(vec(got['ned/odom'][0].pose.pose.position), 0.0, atol=1e-8)


@pytest.mark.parametrize('params, reason', [
    ([Parameter('latitude', value=95.0)], 'latitude'),
    ([Parameter('latitude', value=45)], 'type'),
    ([Parameter('twist_frame', value='sideways')], 'twist_frame'),
    ([Parameter('ned_mode', value='rotating')], 'ned_mode'),
    ([Parameter('eci_frame_id', value='earth')], 'distinct'),
    ([Parameter('ned_frame_id', value='')], 'empty'),
    ([Parameter('outputs', value=['eci'])], 'read-only'),
    ([Parameter('latitude', value=10.0), Parameter('longitude', value=500.0)], 'longitude'),
])
def test_parameter_change_refused(make_harness, params, reason):
    h = make_harness({'outputs': ['ned']}, listen=[])
    before = h.node.pipeline.settings
    result = h.node.set_parameters_atomically(params)
    assert not result.successful
    assert reason in result.reason.lower() or reason in result.reason
    assert h.node.pipeline.settings is before
    assert h.node.get_parameter('latitude').value == 0.0


def valid_odom() -> Odometry:
    return make_odom(R_24, v=[1.0, 0.0, 0.0], t=7.0)


def nan_position() -> Odometry:
    return make_odom([float('nan'), 0.0, 7e6])


def inf_covariance() -> Odometry:
    return make_odom(R_24, pose_cov=np.diag([np.inf] * 6))


def marked_nan_covariance() -> Odometry:
    cov = np.zeros(36)
    cov[0], cov[7] = -1.0, np.nan
    return make_odom(R_24, twist_cov=cov)


@pytest.mark.parametrize('bad, reason', [
    (nan_position, 'non_finite'),
    (inf_covariance, 'non_finite'),
    (marked_nan_covariance, 'non_finite'),
    (lambda: make_odom(R_24, q_xyzw=(0.0, 0.0, 0.0, 0.0)), 'bad_quaternion'),
    (lambda: make_odom(R_24, q_xyzw=(0.0, 0.0, 0.0, 1.1)), 'bad_quaternion'),
    (lambda: make_odom(R_24, frame_id='map'), 'wrong_frame_id'),
    (lambda: make_odom(R_24, frame_id=''), 'wrong_frame_id'),
    (lambda: make_odom(R_24, child_frame_id=''), 'wrong_frame_id'),
    (lambda: make_odom(R_24, t=(5, 2_000_000_000)), 'bad_stamp'),
    (lambda: make_odom(R_24, v=[1.7e308, 1.7e308, 0.0], t=10000.0), 'non_finite_result'),
    # Found by the fuzz test: the child-to-ECEF rotation of the twist itself overflows.
    (lambda: make_odom(R_24, v=[1.7e308, 1.7e308, 0.0], t=1.0,
                       q_xyzw=(0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8))),
     'non_finite_result'),
])
def test_bad_odometry_is_dropped_and_the_next_converts(make_harness, bad, reason):
    h = make_harness(ALL_OUTPUTS, listen=TOPICS[:3])
    got = h.exchange([bad(), valid_odom()], {'eci/odom': 1, 'ned/odom': 1, 'enu/odom': 1})
    for topic in ('eci/odom', 'ned/odom', 'enu/odom'):
        assert len(got[topic]) == 1
        np.testing.assert_array_equal(got[topic][0].header.stamp.sec, 7)
    assert h.node.pipeline.dropped == {reason: 1}
    status = h.node.diagnostic_status()
    assert status.level == DiagnosticStatus.WARN and reason in status.message


def test_quaternion_within_tolerance_is_renormalised(make_harness):
    h = make_harness({'outputs': ['eci']}, listen=[('eci/odom', Odometry)])
    got = h.exchange([make_odom(R_24, q_xyzw=(0.0, 0.0, 0.0, 1.0009), t=0.0)],
                     {'eci/odom': 1})
    assert quat_wxyz(got['eci/odom'][0].pose.pose.orientation).tolist() == [1.0, 0, 0, 0]
    assert not h.node.pipeline.dropped


def test_body_at_earth_centre_in_local_level_is_dropped(make_harness):
    h = make_harness({'ned_mode': 'local_level', 'outputs': ['ned']},
                     listen=[('ned/odom', Odometry)])
    got = h.exchange([make_odom([0.0, 0.0, 0.0]), make_odom([0.0, 0.0, 6.4e6]),
                      valid_odom()], {'ned/odom': 1})
    assert len(got['ned/odom']) == 1
    assert h.node.pipeline.dropped == {'degenerate_position': 2}


@pytest.mark.parametrize('bad, reason', [
    (lambda: make_imu(a=[np.nan, 0.0, 0.0]), 'non_finite'),
    (lambda: make_imu(q_xyzw=(np.nan, 0.0, 0.0, 1.0)), 'non_finite'),
    (lambda: make_imu(q_xyzw=(0.0, 0.0, 0.0, 1e-9)), 'bad_quaternion'),
    (lambda: make_imu(q_xyzw=(0.5, 0.0, 0.0, 0.5)), 'bad_quaternion'),
    (lambda: make_imu(frame_id=''), 'wrong_frame_id'),
    (lambda: make_imu(t=(1, 1_000_000_000)), 'bad_stamp'),
    (lambda: make_imu(w_cov=np.full(9, np.inf)), 'non_finite'),
])
def test_bad_imu_is_dropped_and_the_next_converts(make_harness, bad, reason):
    h = make_harness({'outputs': ['ned']}, listen=[('ned/imu', Imu)])
    got = h.exchange([bad(), make_imu(w=[0.0, 0.0, 0.5], t=3.0)], {'ned/imu': 1})
    assert len(got['ned/imu']) == 1 and got['ned/imu'][0].header.stamp.sec == 3
    assert h.node.pipeline.dropped == {reason: 1}


def test_diagnostics_topic(make_harness):
    h = make_harness({'outputs': ['eci']}, listen=[('/diagnostics', DiagnosticArray)])
    h.exchange([nan_position()], {'/diagnostics': 1}, timeout=5.0)
    got = h.exchange([], {'/diagnostics': 1}, timeout=5.0)
    # Whichever report came first, one of the two after the drop is WARN and counts it.
    reports = h.inbox['/diagnostics']
    warn = [r.status[0] for r in reports if r.status[0].level == DiagnosticStatus.WARN]
    assert warn, [r.status[0].message for r in reports]
    values = {kv.key: kv.value for kv in warn[-1].values}
    assert values['dropped non_finite'] == '1' and values['received odom'] == '1'
    assert got['/diagnostics'][-1].status[0].level == DiagnosticStatus.OK


def test_outputs_are_reliable_depth_10_and_inputs_depth_100(make_harness):
    h = make_harness({'outputs': ['eci']}, listen=[])
    from rclpy.qos import ReliabilityPolicy
    for pub in [*h.node.output_publishers('odom'), *h.node.output_publishers('imu')]:
        assert pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        # Depth is not part of discovery: read it off the node's own publisher.
        assert pub.qos_profile.depth == 10
    # The node's own subscriptions: the graph may still list other tests' nodes.
    subs = {s.topic_name: s.qos_profile for s in h.node.input_subscriptions}
    assert subs['/ecef/odom'].reliability == ReliabilityPolicy.RELIABLE
    assert subs['/ecef/odom'].depth == 100
    # The sensor-data profile (best effort, volatile), deeper than its own 5.
    assert subs['/ecef/imu'].reliability == ReliabilityPolicy.BEST_EFFORT
    assert subs['/ecef/imu'].durability == qos_profile_sensor_data.durability
    assert subs['/ecef/imu'].depth == 100


def test_qos_override_parameter(make_harness):
    h = make_harness({'outputs': ['eci'],
                      'qos_overrides./ecef/imu.subscription.reliability': 'reliable'},
                     listen=[])
    from rclpy.qos import ReliabilityPolicy
    imu_sub = next(s for s in h.node.input_subscriptions if s.topic_name == '/ecef/imu')
    assert imu_sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE


def test_invalid_startup_parameters_raise(make_harness):
    with pytest.raises(ValueError, match='outputs'):
        make_harness({'outputs': ['eci', 'ecef']}, listen=[])


def test_qos_override_stays_with_its_topic_and_node(make_harness):
    # rclpy writes overrides into the profile it is handed: they must not leak to other
    # topics of the node, nor to the next node in the process.
    first = make_harness({'outputs': ['eci'],
                          'qos_overrides./ecef/imu.subscription.reliability': 'reliable',
                          'qos_overrides./ecef/odom.subscription.depth': 50}, listen=[])
    assert first.node.output_publishers('odom')[0].qos_profile.depth == 10
    second = make_harness({'outputs': ['eci']}, listen=[], namespace='/second')
    from rclpy.qos import ReliabilityPolicy
    imu_sub = next(s for s in second.node.input_subscriptions
                   if s.topic_name == '/second/ecef/imu')
    assert imu_sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    odom_sub = next(s for s in second.node.input_subscriptions
                    if s.topic_name == '/second/ecef/odom')
    assert odom_sub.qos_profile.depth == 100


def test_gcrs_model_through_the_node(make_harness):
    from frame_converter.gcrs import EarthOrientation, gcrs_motion
    h = make_harness({'outputs': ['eci'], 'eci_model': 'gcrs', 'twist_frame': 'parent',
                      'dut1': -0.2, 'polar_motion_x': 0.1, 'polar_motion_y': 0.3},
                     listen=[('eci/odom', Odometry), ('eci/imu', Imu)])
    stamp = (1_765_000_000, 123_456_789)   # read as UTC
    v = [10.0, -20.0, 5.0]
    got = h.exchange([make_odom(R_24, v=v, t=stamp), make_imu(a=[1.0, 2.0, 3.0], t=stamp)],
                     {'eci/odom': 1, 'eci/imu': 1})
    motion = gcrs_motion(stamp[0], stamp[1], EarthOrientation(-0.2, 0.1, 0.3))
    out = odom_arrays(got['eci/odom'][0])
    np.testing.assert_allclose(out['r'], fc.ecef2eci(R_24, motion), atol=1e-6)      # m
    np.testing.assert_allclose(out['v'], fc.ecef2eciv(R_24, v, motion), atol=1e-9)  # m/s
    np.testing.assert_allclose(vec(got['eci/imu'][0].linear_acceleration),
                               fc.ecef2ecia(R_24, v, [1.0, 2.0, 3.0], motion), atol=1e-12)
    # It is not Groves' frame: the Earth has turned since J2000, not since t0 = 0.
    assert np.abs(out['r'] - fc.ecef2eci(R_24, float(stamp[0]))).max() > 1e3
    # dUT1 changes at run time; a value beyond the leap-second bound is refused.
    assert h.node.set_parameters_atomically([Parameter('dut1', value=0.3)]).successful
    moved = h.exchange([make_odom(R_24, v=v, t=stamp)], {'eci/odom': 1})
    shift = np.linalg.norm(vec(moved['eci/odom'][0].pose.pose.position) - out['r'])
    assert shift == pytest.approx(0.5 * 7.292115e-5 * np.hypot(R_24[0], R_24[1]), rel=1e-3)
    assert not h.node.set_parameters_atomically([Parameter('dut1', value=3.0)]).successful
    assert not h.node.set_parameters_atomically(
        [Parameter('eci_model', value='j2000')]).successful
