"""Real recordings of public drivers, converted and checked against math that is not ours.

The recordings are test/data/'s (README.md there); the checks pymap3d for a NavSatFix's NED
and ENU, the ENU-to-NED turn written out here for a REP 145 attitude, and physics for the
specific force and the heading.

- robot_localization's Husky drive (ROS 1: an IMU's REP 145 Imu, a GPS's NavSatFix whose
  frame id is `/gps`);
- NovAtel OEM7 on Humble (rosbag2 SQLite without definitions, the driver's own types);
- NovAtel OEM7's INS at rest (ROS 1: REP 145 Imu, INSPVAX), the first two Imus before the
  attitude, all zero;
- a Phidgets IMU's imu/data_raw (ROS 1: every orientation all zero).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from frame_converter import bag, bag_conversion

DATA = Path(__file__).parent / 'data'
JAZZY = get_typestore(Stores.ROS2_JAZZY)
# ENU to NED: x and y swapped, z negated (REP 103's ENU, the aerospace NED).
C_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def dcm(q: Any) -> np.ndarray:
    """C_b^ref of a geometry_msgs Quaternion (x, y, z, w), the textbook formula."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def vec(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


@pytest.fixture(scope='module')
def converted(tmp_path_factory):
    """Convert test/data/NAME with ARGS once per module; return the summary and the output."""
    @cache
    def run(name: str, *args: str) -> tuple[bag_conversion.Summary, Path]:
        out = tmp_path_factory.mktemp('converted') / 'out'
        return bag.run([str(DATA / name), str(out), *args]), out
    return run


def messages(path: Path, *topics: str) -> dict[str, list[tuple[int, Any, bytes]]]:
    """Each topic's (log time, message, bytes), decoded with the bag's own definitions."""
    got: dict[str, list[tuple[int, Any, bytes]]] = {t: [] for t in topics}
    with AnyReader([path], default_typestore=JAZZY) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, t, data in reader.messages(conns):
            got[conn.topic].append((t, reader.deserialize(data, conn.msgtype), bytes(data)))
    return got


# --- NavSatFix: NED and ENU against pymap3d ------------------------------------------------

GNSS = [
    # The Husky's GPS (ROS 1, frame id '/gps'), the origin at its first fix.
    ('robot_localization_husky_gps_60s.bag', '/fix', ['-p', 'origin:=first_fix']),
    # NovAtel on Humble, the origin from the parameters, near the receiver.
    ('novatel_oem7_humble_bestpos', '/novatel/oem7/fix',
     ['-p', 'latitude:=51.15', '-p', 'longitude:=-114.03', '-p', 'altitude:=1000.0']),
]


@pytest.mark.parametrize('name, topic, args', GNSS, ids=['husky', 'novatel'])
def test_a_navsatfix_converts_to_pymap3ds_ned_and_enu(converted, name, topic, args):
    summary, out = converted(name, '-r', f'gnss/fix:={topic}', '-p', 'outputs:=[ned,enu]',
                             *args)
    got = messages(out, topic, '/ned/gnss', '/enu/gnss')
    fixes = got[topic]
    assert len(fixes) > 10 and summary.converted[topic] == len(fixes)
    assert not summary.dropped
    origin = fixes[0][1] if 'origin:=first_fix' in args else None
    lat0, lon0, h0 = (origin.latitude, origin.longitude, origin.altitude) if origin \
        else (51.15, -114.03, 1000.0)
    for (t, fix, _), (t_ned, ned, _), (t_enu, enu, _) in zip(fixes, got['/ned/gnss'],
                                                           got['/enu/gnss']):
        assert t == t_ned == t_enu
        n, e, d = pymap3d.geodetic2ned(fix.latitude, fix.longitude, fix.altitude, lat0, lon0,
                                       h0)
        # m: pymap3d's WGS-84 in double precision, some 1e-9 m apart at these distances.
        np.testing.assert_allclose(vec(ned.pose.pose.position), [n, e, d], rtol=0, atol=1e-6)
        np.testing.assert_allclose(vec(enu.pose.pose.position), [e, n, -d], rtol=0, atol=1e-6)
        # NavSatFix's covariance is about the ENU axes at the fix (sensor_msgs): turned into
        # the origin's NED axes by pymap3d's vector rotations (ENU at the fix to ECEF, ECEF
        # to NED at the origin), and into its ENU axes.
        turn = np.array([pymap3d.ecef2nedv(*pymap3d.enu2uvw(*axis, fix.latitude,
                                                            fix.longitude), lat0, lon0)
                         for axis in np.eye(3)]).T
        cov = np.reshape(fix.position_covariance, (3, 3))
        want = turn @ cov @ turn.T
        # m^2: rounding of products of order 1 with variances of order 1.
        np.testing.assert_allclose(np.reshape(ned.pose.covariance, (6, 6))[:3, :3], want,
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(np.reshape(enu.pose.covariance, (6, 6))[:3, :3],
                                   C_NED_ENU @ want @ C_NED_ENU.T, rtol=1e-12, atol=1e-14)
        assert ned.header.frame_id == 'ned' and ned.child_frame_id == fix.header.frame_id


def test_a_humble_bag_without_definitions_copies_the_drivers_types_byte_for_byte(converted):
    summary, out = converted('novatel_oem7_humble_bestpos', '-r',
                             'gnss/fix:=/novatel/oem7/fix', '-p', 'outputs:=[ned,enu]',
                             '-p', 'latitude:=51.15', '-p', 'longitude:=-114.03')
    custom = ['/novatel/oem7/bestpos', '/novatel/oem7/bestvel', '/novatel/oem7/bestutm',
              '/novatel/oem7/inspva', '/novatel/oem7/gps']
    with AnyReader([DATA / 'novatel_oem7_humble_bestpos'], default_typestore=JAZZY) as src:
        assert not any(c.msgdef.data for c in src.connections)
        recorded = sorted((c.topic, t, bytes(d)) for c, t, d in src.messages())
    with AnyReader([out], default_typestore=JAZZY) as dst:
        copies = sorted((c.topic, t, bytes(d)) for c, t, d in dst.messages()
                        if c.topic.startswith('/novatel/'))
        types = {c.topic: c for c in dst.connections}
    assert copies == recorded and len(recorded) == 55
    # A driver's own type is copied without a definition; a standard one gets Jazzy's.
    for topic in custom:
        assert (types[topic].msgdef.data, types[topic].digest) == ('', '')
    assert types['/novatel/oem7/fix'].digest == JAZZY.hash_rihs01('sensor_msgs/msg/NavSatFix')
    assert summary.warnings == [
        f'topic {t}: no definition of {types[t].msgtype} in the bag or in Jazzy; copied byte '
        'for byte without one' for t in summary.types if t in custom]
    assert len(summary.warnings) == len(custom)


# --- REP 145 Imu: the ENU-to-NED turn, and physics -----------------------------------------

def test_an_ins_attitude_in_enu_turns_into_ned(converted):
    # NovAtel's INS at rest, orientation relative to ENU (REP 145), no fix: the NED output
    # is C_ned^enu C_b^enu, its covariance C Sigma C^T, the rates and forces as measured.
    summary, out = converted('novatel_oem7_ins1.bag', '-r', 'ecef/imu:=/gps/imu',
                             '-p', 'outputs:=[ned]')
    got = messages(out, '/gps/imu', '/ned/imu')
    assert len(got['/gps/imu']) == len(got['/ned/imu']) == 10 and not summary.dropped
    for (_, imu, _), (_, ned, _) in zip(got['/gps/imu'], got['/ned/imu']):
        np.testing.assert_allclose(dcm(ned.orientation), C_NED_ENU @ dcm(imu.orientation),
                                   rtol=0, atol=1e-14)
        cov = np.reshape(imu.orientation_covariance, (3, 3))
        np.testing.assert_allclose(np.reshape(ned.orientation_covariance, (3, 3)),
                                   C_NED_ENU @ cov @ C_NED_ENU.T, rtol=1e-12, atol=1e-15)
        assert vec(ned.angular_velocity).tolist() == vec(imu.angular_velocity).tolist()
        assert ned.header.frame_id == imu.header.frame_id == 'imu_link'


def test_an_ins_heading_in_ned_is_its_own_azimuth_and_its_first_imus_have_none(converted):
    # NovAtel's INS at rest: the driver publishes its first two Imus before the attitude,
    # all zero; the rest converted into NED head where the receiver's INSPVAX says (the
    # azimuth, clockwise from north), which the driver's ENU yaw (90 deg - azimuth) hides.
    summary, out = converted('novatel_oem7_ins2.bag', '-r', 'ecef/imu:=/gps/imu',
                             '-p', 'outputs:=[ned]')
    assert summary.noted['imu_without_orientation'] == 2 and not summary.dropped
    assert summary.converted['/gps/imu'] == 766
    got = messages(out, '/ned/imu', '/novatel/oem7/inspvax')
    imus = got['/ned/imu']
    for _, none, _ in imus[:2]:
        o = none.orientation
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 0.0)
        assert none.orientation_covariance[0] == -1.0
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m, _ in imus])
    for _, ins, _ in got['/novatel/oem7/inspvax']:
        at = ins.header.stamp.sec + 1e-9 * ins.header.stamp.nanosec
        _, ned, _ = imus[int(np.argmin(np.abs(stamps - at)))]
        c = dcm(ned.orientation)
        heading = np.degrees(np.arctan2(c[1, 0], c[0, 0])) % 360.0
        # deg: the azimuth moves 0.013 deg/s here, and the nearest Imu is within 10 ms.
        assert abs(heading - ins.azimuth) < 0.005, (heading, ins.azimuth)


def test_a_drives_specific_force_turned_by_its_attitude_points_up(converted):
    # The Husky at about 1 m/s on level ground: a_ib = f_ib + gamma, and its mean is near
    # zero, so the mean specific force turned into NED by the converted attitude points up,
    # (0, 0, -g), to within the IMU's own tilt (its orientation covariance: 0.035 rad).
    summary, out = converted('robot_localization_husky_gps_60s.bag', '-r',
                             'ecef/imu:=/imu/data', '-r', 'gnss/fix:=/fix',
                             '-p', 'outputs:=[ned]', '-p', 'origin:=first_fix')
    got = messages(out, '/ned/imu')['/ned/imu']
    # All but the Imus before the first fix (the origin, whose NED axes these are).
    assert 1790 < len(got) <= 1801 and not summary.dropped
    f_n = np.array([dcm(m.orientation) @ vec(m.linear_acceleration) for _, m, _ in got])
    mean = f_n.mean(axis=0)
    sigma = np.sqrt(got[0][1].orientation_covariance[0])   # rad
    assert sigma == pytest.approx(0.035)
    tilt = np.arctan2(np.hypot(mean[0], mean[1]), -mean[2])
    assert mean[2] < 0 and tilt < sigma, (mean, tilt)
    assert abs(np.linalg.norm(mean) - 9.80) < 0.1   # m/s^2: g at 42 N, near sea level


def test_a_raw_imus_rates_and_forces_come_through_without_an_orientation(converted):
    # Phidgets imu/data_raw: every orientation all zero (element 0 of its covariance 0, not
    # -1). Nothing dropped; each output the sensor's own rates and specific force, its
    # orientation zero and marked not provided.
    summary, out = converted('imu_tools_phidgets_data_raw.bag', '-r',
                             'ecef/imu:=/imu/data_raw', '-p', 'outputs:=[ned,enu]')
    assert summary.converted['/imu/data_raw'] == 13964 and not summary.dropped
    assert summary.noted == {'imu_without_orientation': 13964}
    got = messages(out, '/imu/data_raw', '/ned/imu', '/enu/imu')
    assert len(got['/ned/imu']) == len(got['/enu/imu']) == 13964
    for k in range(0, 13964, 97):
        raw = got['/imu/data_raw'][k][1]
        assert raw.orientation.w == 0.0 and raw.orientation_covariance[0] != -1.0
        for topic in ('/ned/imu', '/enu/imu'):
            msg = got[topic][k][1]
            assert vec(msg.angular_velocity).tolist() == vec(raw.angular_velocity).tolist()
            assert vec(msg.linear_acceleration).tolist() == \
                vec(raw.linear_acceleration).tolist()
            assert (msg.orientation.x, msg.orientation.y, msg.orientation.z,
                    msg.orientation.w) == (0.0, 0.0, 0.0, 0.0)
            assert msg.orientation_covariance[0] == -1.0
    # Held upside down at the start (test/data/README.md): the specific force is -g along z.
    still = np.array([vec(m.linear_acceleration) for _, m, _ in got['/ned/imu'][:200]])
    assert still.mean(axis=0)[2] == pytest.approx(-9.8, abs=0.15)
