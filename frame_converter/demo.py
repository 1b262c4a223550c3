"""`make demo`: seed 002's tracked satellite, through the installed node, checked and plotted.

A tracking station at the configured latitude/longitude follows a satellite at range
d = 8000 + 10 t km along the tracking frame's axis b1, with phi(t) = 75 - 1.5 t deg and
theta(t) = 80 + 0.75 t deg, for t from 0 to 60 s. A source node publishes that as ECEF
Odometry and ECEF-framed Imu (simulated stamps, faster than real time), the frame_converter
executable converts it, and a recorder node collects the outputs. The same input is then
recorded to an MCAP bag and converted offline by the installed `convert_bag`. Both NED
outputs must equal the seed's analytic track to 1 mm.

Beside the ECEF-framed Imu, a simulated IMU driver on the tracking frame publishes what a
real one does (REP 145): a sensor-framed Imu (frame_id `imu_link`) whose orientation is
relative to the local ENU axes at the body, whose angular velocity is the gyros' omega_ib^b
and whose linear acceleration is the specific force f_ib^b (Groves eq. 5.36, through the
package's gravity model). The node's enu/imu output of it must be the track's attitude
relative to the origin's ENU axes (ned_mode fixed), C_b^enu0, to 1e-9 rad.

Run: python -m frame_converter.demo [--output DIR]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import shutil
import subprocess
import sys
import time
from typing import Any, Callable

from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
import yaml

from . import frames, gravity, rotations, wgs84
from .demo_tracking import tracking_dcm_enu
from .conversions import quaternion_from_msg, quaternion_to_msg, vector_from_msg, \
    vector_to_msg
from .processes import build_workspace, installed_config, isolate_ros, run_installed, \
    start_node, stop_node

OUTPUT_TOPICS = ['eci/odom', 'ned/odom', 'enu/odom', 'eci/imu', 'ned/imu', 'enu/imu']
# The scenario's NavSatFix, converted: position-only Odometry.
GNSS_TOPIC = 'ned/gnss'
# The NavSatFix's standard deviation per ENU axis, m (a metadata value: the position is
# the track's own).
GNSS_STD = 0.01
TOLERANCE = 1e-3         # m, NED output against the analytic track
STEP = 0.1               # s of simulated time between samples
DURATION = 60.0          # s
TABLE_TIMES = (0.0, 30.0, 60.0)
STEP_TIMEOUT = 10.0      # s of wall time for one sample's outputs
CONNECT_TIMEOUT = 30.0   # s of wall time for discovery
IMU_LOG_DELAY_NS = 1000  # the recorded Imu is logged this long after its Odometry
# The simulated driver's sensor frame (REP 145: the Imu's frame_id is the sensor's).
DRIVER_FRAME = 'imu_link'
ATTITUDE_TOLERANCE = 1e-9   # rad, the driver's enu/imu orientation against C_b^enu0
DEG = math.pi / 180.0


# --- the scenario ---------------------------------------------------------------------------

def seed_track_enu(t: np.ndarray) -> np.ndarray:
    """Return E, N, U (m) of the satellite from seed 002's own b-to-ENU matrix, transcribed.

    Only its first column multiplies r|b = (d, 0, 0): (-cos theta sin phi, sin theta sin
    phi, cos phi) d.
    """
    phi = (75.0 - 1.5 * t) * DEG
    theta = (80.0 + 0.75 * t) * DEG
    d = (8000.0 + 10.0 * t) * 1e3
    return np.stack([-np.cos(theta) * np.sin(phi) * d, np.sin(theta) * np.sin(phi) * d,
                     np.cos(phi) * d], axis=-1)


@dataclass
class Track:
    """The satellite's kinematics relative to the station, ENU axes, SI units, batch of N."""

    t: np.ndarray          # s
    r_enu: np.ndarray      # m
    v_enu: np.ndarray      # m/s
    a_enu: np.ndarray      # m/s^2
    c_b_enu: np.ndarray    # tracking frame b to ENU
    w_b: np.ndarray        # rad/s, the tracking frame's rate relative to ENU, b axes


def tracking_track(t: np.ndarray) -> Track:
    """Differentiate d(t) b1(phi(t), theta(t)) analytically (phi, theta linear in t)."""
    phi, theta = (75.0 - 1.5 * t) * DEG, (80.0 + 0.75 * t) * DEG
    dphi, dtheta = -1.5 * DEG, 0.75 * DEG     # rad/s
    d, dd = (8000.0 + 10.0 * t) * 1e3, 10.0e3  # m, m/s
    c_b_enu = tracking_dcm_enu(phi, theta)
    u = c_b_enu[..., :, 0]
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    du_dphi = np.stack([-ct * cp, st * cp, -sp], axis=-1)
    du_dtheta = np.stack([st * sp, ct * sp, np.zeros_like(t)], axis=-1)
    d2u_dphi_dtheta = np.stack([st * cp, ct * cp, np.zeros_like(t)], axis=-1)
    d2u_dtheta2 = np.stack([ct * sp, -st * sp, np.zeros_like(t)], axis=-1)
    du = du_dphi * dphi + du_dtheta * dtheta
    d2u = -u * dphi ** 2 + 2 * d2u_dphi_dtheta * dphi * dtheta + d2u_dtheta2 * dtheta ** 2
    r = u * d[:, None]
    v = du * d[:, None] + u * dd
    a = d2u * d[:, None] + 2 * du * dd
    # C_b^enu = M(theta) B(phi), B = R3(phi - 90 deg) and M = relabel R2(theta); with
    # d/da R_k(a) = -[e_k x] R_k(a) and dC/dt = C [w_b x], [w_b x] = C^T dC/dt.
    e2, e3 = rotations.skew([0.0, 1.0, 0.0]), rotations.skew([0.0, 0.0, 1.0])
    b = rotations.rot3(phi - math.pi / 2)
    r2 = rotations.rot2(theta)
    m = c_b_enu @ b.mT
    relabel = m @ r2.mT
    dc = relabel @ (-e2) @ r2 @ b * dtheta + m @ (-e3) @ b * dphi
    omega = c_b_enu.mT @ dc
    return Track(t=t, r_enu=r, v_enu=v, a_enu=a, c_b_enu=c_b_enu, w_b=rotations.unskew(omega))


@dataclass
class Station:
    """The tracking station: geodetic origin (deg, deg, m) and its ECEF frame data."""

    latitude: float
    longitude: float
    altitude: float

    @property
    def r_e(self) -> np.ndarray:
        """Return the station's ECEF position, m."""
        return wgs84.geodetic2ecef(self.latitude * DEG, self.longitude * DEG, self.altitude)

    @property
    def c_enu_e(self) -> np.ndarray:
        """Return C_enu^e = C_n^e C_NED_ENU (the relabelling is its own inverse)."""
        return frames.ned_dcm(self.latitude * DEG, self.longitude * DEG).T @ frames.C_NED_ENU


# --- ROS nodes ------------------------------------------------------------------------------

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def ecef_inputs(track: Track, station: Station) -> dict[str, np.ndarray]:
    """Return the track as ECEF kinematics: r_eb^e, v_eb^e, a_eb^e, C_b^e (SI units)."""
    c = station.c_enu_e
    return {'r': station.r_e + track.r_enu @ c.T, 'v': track.v_enu @ c.T,
            'a': track.a_enu @ c.T, 'c_b_e': c @ track.c_b_enu}


class TrackingMessages:
    """The track as ECEF Odometry (twist in the tracking frame) and ECEF-framed Imu messages.

    One generator for both routes of the demo: the source node publishes these, and the
    recorded bag holds the same.
    """

    def __init__(self, track: Track, station: Station) -> None:
        ecef = ecef_inputs(track, station)
        self.r_e, self.v_e, self.a_e = ecef['r'], ecef['v'], ecef['a']
        self.c_b_e = ecef['c_b_e']
        self.q_b_e = rotations.dcm2quat(self.c_b_e)
        self.w_b = track.w_b
        self.t = track.t
        self.c_b_enu0 = track.c_b_enu
        # The driver's orientation reference: the ENU axes at the body (the satellite's own
        # geodetic latitude and longitude, far from the station's).
        lat, lon, _ = wgs84.ecef2geodetic(self.r_e)
        self.c_e_enu = frames.C_NED_ENU @ frames.ned_dcm(lat, lon)
        self.c_b_enu_body = self.c_e_enu @ self.c_b_e
        self.q_b_enu_body = rotations.dcm2quat(self.c_b_enu_body)
        # What the gyros and accelerometers measure: omega_ib^b = omega_eb^b + C_e^b omega_ie^e
        # and f_ib^b = C_e^b (a_eb^e + 2 Omega_ie^e v_eb^e - g^e) (Groves eq. 5.36). The gravity
        # model is for the atmosphere (gravity.py): at the satellite's 5000 to 8500 km height
        # it gives 13 to 36 m/s^2 where the true field is 1 to 3, against a track whose a_eb^e
        # is 7 to 8 km/s^2, so f_ib^b is the model's. Only the orientation is checked
        # (imu_outputs raw passes both vectors through unchanged).
        w_ie_e = np.array([0.0, 0.0, wgs84.WGS84.omega_ie])
        c_e_b = np.swapaxes(self.c_b_e, -1, -2)
        self.w_ib_b = self.w_b + c_e_b @ w_ie_e
        specific = self.a_e + 2.0 * np.cross(w_ie_e, self.v_e) - gravity.gravity_ecef(self.r_e)
        self.f_ib_b = (c_e_b @ specific[..., None])[..., 0]

    def stamp_ns(self, k: int) -> int:
        """Return sample k's stamp, ns (simulated time from 0)."""
        return int(round(self.t[k] * 1e9))

    def _stamp(self, msg: Any, k: int) -> None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.stamp_ns(k),
                                                                1_000_000_000)
        msg.header.frame_id = 'earth'

    def odometry(self, k: int) -> Odometry:
        """Return sample k as ECEF Odometry, twist in the tracking (child) frame axes."""
        msg = Odometry()
        self._stamp(msg, k)
        msg.child_frame_id = 'tracking_frame'
        vector_to_msg(self.r_e[k], msg.pose.pose.position)
        quaternion_to_msg(self.q_b_e[k], msg.pose.pose.orientation)
        vector_to_msg(self.c_b_e[k].T @ self.v_e[k], msg.twist.twist.linear)
        vector_to_msg(self.w_b[k], msg.twist.twist.angular)
        return msg

    def navsatfix(self, k: int) -> NavSatFix:
        """Return sample k as a NavSatFix: its geodetic position (deg, deg, m), KNOWN."""
        msg = NavSatFix()
        self._stamp(msg, k)
        msg.header.frame_id = 'gnss_antenna'
        msg.status.status = NavSatStatus.STATUS_FIX
        lat, lon, h = (float(c) for c in wgs84.ecef2geodetic(self.r_e[k]))
        msg.latitude, msg.longitude, msg.altitude = math.degrees(lat), math.degrees(lon), h
        msg.position_covariance = (GNSS_STD ** 2 * np.eye(3)).ravel()
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
        return msg

    def imu(self, k: int) -> Imu:
        """Return sample k as an ECEF-framed Imu: q_b^e, omega_eb^e, a_eb^e."""
        msg = Imu()
        self._stamp(msg, k)
        quaternion_to_msg(self.q_b_e[k], msg.orientation)
        vector_to_msg(self.c_b_e[k] @ self.w_b[k], msg.angular_velocity)
        vector_to_msg(self.a_e[k], msg.linear_acceleration)
        return msg

    def driver_imu(self, k: int) -> Imu:
        """Return sample k as a REP 145 driver's Imu: q_b^enu at the body, omega_ib^b, f_ib^b."""
        msg = Imu()
        self._stamp(msg, k)
        msg.header.frame_id = DRIVER_FRAME
        quaternion_to_msg(self.q_b_enu_body[k], msg.orientation)
        vector_to_msg(self.w_ib_b[k], msg.angular_velocity)
        vector_to_msg(self.f_ib_b[k], msg.linear_acceleration)
        return msg


class TrackingSource(Node):
    """Publish the track's TrackingMessages on ecef/odom and ecef/imu."""

    def __init__(self, track: Track, station: Station, **kwargs: Any) -> None:
        super().__init__('tracking_source', **kwargs)
        self.odom_pub = self.create_publisher(Odometry, 'ecef/odom', RELIABLE)
        self.imu_pub = self.create_publisher(Imu, 'ecef/imu', RELIABLE)
        self.gnss_pub = self.create_publisher(NavSatFix, 'gnss/fix', RELIABLE)
        self.messages = TrackingMessages(track, station)


class Recorder(Node):
    """Collect every converted message, by topic, in arrival order.

    The driver's Imu outputs (frame_id kept, DRIVER_FRAME) go to `driver`, by topic.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self.inbox: dict[str, list[Any]] = {topic: [] for topic in OUTPUT_TOPICS}
        self.driver: dict[str, list[Imu]] = {topic: [] for topic in OUTPUT_TOPICS[3:]}
        for topic in OUTPUT_TOPICS:
            if topic.endswith('odom'):
                self.create_subscription(Odometry, topic, self.inbox[topic].append, RELIABLE)
            else:
                self.create_subscription(Imu, topic, self._imu_sorter(topic), RELIABLE)
        self.inbox[GNSS_TOPIC] = []
        self.create_subscription(Odometry, GNSS_TOPIC, self.inbox[GNSS_TOPIC].append, RELIABLE)

    def _imu_sorter(self, topic: str) -> Callable[[Imu], None]:
        def sort(msg: Imu) -> None:
            box = self.driver if msg.header.frame_id == DRIVER_FRAME else self.inbox
            box[topic].append(msg)
        return sort

    def count(self) -> int:
        """Return how many messages came in, every topic."""
        return sum(len(v) for v in self.inbox.values()) + \
            sum(len(v) for v in self.driver.values())


# --- the installed node ---------------------------------------------------------------------

# --- the run --------------------------------------------------------------------------------

def _spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool],
                timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def _have(recorder: Recorder, topics: list[str], count: int) -> Callable[[], bool]:
    return lambda: all(len(recorder.inbox[t]) >= count for t in topics)


def _have_driver(recorder: Recorder, count: int) -> Callable[[], bool]:
    return lambda: all(len(v) >= count for v in recorder.driver.values())


def exchange(track: Track, station: Station, proc: subprocess.Popen[str]) -> Recorder:
    """Feed the whole track through the running node, one sample at a time."""
    context = rclpy.Context()
    rclpy.init(context=context)
    source = TrackingSource(track, station, context=context)
    recorder = Recorder(context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(source)
    executor.add_node(recorder)
    try:
        def connected() -> bool:
            return proc.poll() is None and source.odom_pub.get_subscription_count() > 0 \
                and source.imu_pub.get_subscription_count() > 0 \
                and source.gnss_pub.get_subscription_count() > 0 \
                and all(s.get_publisher_count() > 0 for s in recorder.subscriptions)
        if not _spin_until(executor, connected, CONNECT_TIMEOUT):
            raise RuntimeError('the node did not come up (discovery timed out)')
        n = len(track.t)
        for k in range(n):
            # Odometry first and its outputs awaited, so the Imu finds it: its ECI
            # acceleration needs the Odometry's r and v.
            source.odom_pub.publish(source.messages.odometry(k))
            if not _spin_until(executor, _have(recorder, OUTPUT_TOPICS[:3], k + 1),
                               STEP_TIMEOUT):
                raise RuntimeError(f'no Odometry outputs for sample {k}')
            source.imu_pub.publish(source.messages.imu(k))
            source.imu_pub.publish(source.messages.driver_imu(k))
            if not _spin_until(executor, _have(recorder, OUTPUT_TOPICS[3:], k + 1),
                               STEP_TIMEOUT):
                raise RuntimeError(f'no Imu outputs for sample {k}')
            if not _spin_until(executor, _have_driver(recorder, k + 1), STEP_TIMEOUT):
                raise RuntimeError(f"no outputs of the driver's Imu for sample {k}")
            source.gnss_pub.publish(source.messages.navsatfix(k))
            if not _spin_until(executor, _have(recorder, [GNSS_TOPIC], k + 1), STEP_TIMEOUT):
                raise RuntimeError(f'no NavSatFix output for sample {k}')
            if k % 100 == 0 or k == n - 1:
                print(f'  t = {track.t[k]:5.1f} s   {k + 1:4d}/{n} samples converted',
                      flush=True)
        return recorder
    finally:
        source.destroy_node()
        recorder.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


# --- the recorded bag ------------------------------------------------------------------------

def record_bag(path: Path, messages: TrackingMessages) -> None:
    """Write the scenario's input, the messages the source publishes, to an MCAP rosbag2."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores

    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        odom = writer.add_connection('/ecef/odom', 'nav_msgs/msg/Odometry', typestore=typestore)
        imu = writer.add_connection('/ecef/imu', 'sensor_msgs/msg/Imu', typestore=typestore)
        for k in range(len(messages.t)):
            # Logged at the stamp, the Odometry first, as the live run feeds them.
            writer.write(odom, messages.stamp_ns(k), serialize_message(messages.odometry(k)))
            writer.write(imu, messages.stamp_ns(k) + IMU_LOG_DELAY_NS,
                         serialize_message(messages.imu(k)))


def bag_odometry(path: Path, topic: str) -> list[Odometry]:
    """Return the Odometry on `topic` of a rosbag2, in bag order."""
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [deserialize_message(data, Odometry) for _, _, data in reader.messages(conns)]


def convert_recorded(install: Path, messages: TrackingMessages,
                     out_dir: Path) -> tuple[list[Odometry], str]:
    """Record the input to a bag, convert it with the installed convert_bag; return ned/odom.

    Returns the converted NED Odometry and convert_bag's summary; RuntimeError if it fails.
    """
    recorded, converted = out_dir / 'scenario_bag', out_dir / 'scenario_converted'
    shutil.rmtree(recorded, ignore_errors=True)
    record_bag(recorded, messages)
    args = [str(recorded), str(converted), '--params-file', str(installed_config(install)),
            '--overwrite']
    print('  converting it offline: convert_bag ' + ' '.join(args), flush=True)
    result = run_installed(install, 'convert_bag', *args)
    if result.returncode != 0:
        raise RuntimeError(f'convert_bag failed ({result.returncode}): {result.stderr}')
    return bag_odometry(converted, '/ned/odom'), result.stdout


def track_error(ned: np.ndarray, t: np.ndarray) -> float:
    """Return the largest difference of NED positions (N, 3) from the analytic track, m.

    Infinite if the count is not one per sample (a lost or a stray message).
    """
    expected = frames.enu2ned(seed_track_enu(t))
    if ned.shape != expected.shape:
        return math.inf
    return float(np.abs(ned - expected).max())


def rotation_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the rotation angles between DCMs a and b, (N, 3, 3) each, rad, 0 to pi."""
    d = a @ np.swapaxes(b, -1, -2)
    sin = np.linalg.norm(rotations.unskew(d - np.swapaxes(d, -1, -2)), axis=-1) / 2.0
    return np.arctan2(sin, (np.trace(d, axis1=-2, axis2=-1) - 1.0) / 2.0)


def driver_attitude_errors(msgs: list[Imu], c_b_enu0: np.ndarray) -> np.ndarray:
    """Return each enu/imu orientation's angle from the track's C_b^enu0, rad.

    One infinite entry if the count is not one per sample (a lost or a stray message).
    """
    if len(msgs) != len(c_b_enu0):
        return np.array([math.inf])
    got = rotations.quat2dcm([quaternion_from_msg(m.orientation) for m in msgs])
    return rotation_angles(got, c_b_enu0)


def positions(msgs: list[Odometry]) -> np.ndarray:
    """Return the pose positions of a list of Odometry, (N, 3)."""
    return np.array([vector_from_msg(m.pose.pose.position) for m in msgs])


def print_table(track: Track, source_r: np.ndarray, rec: Recorder, station: Station) -> None:
    """Print inputs and converted outputs at a few instants, km."""
    enu = positions(rec.inbox['enu/odom']) / 1e3
    ned = positions(rec.inbox['ned/odom']) / 1e3
    eci = positions(rec.inbox['eci/odom']) / 1e3
    seed = seed_track_enu(track.t) / 1e3
    print('\n   t    input ECEF r (km)                      seed E, N, U (km)'
          '              node ENU (km)                  node NED (km)'
          '                  node ECI r (km)')
    for t in TABLE_TIMES:
        k = int(round(t / STEP))
        cols = [source_r[k] / 1e3, seed[k], enu[k], ned[k], eci[k]]
        print(f'{t:5.1f}  ' + '  '.join(
            '(' + ', '.join(f'{x:9.3f}' for x in c) + ')' for c in cols))
    imu = rec.inbox['eci/imu']
    k = len(imu) // 2
    q = quaternion_from_msg(imu[k].orientation)
    print(f'\n  t = {track.t[k]:.1f} s: ECI Imu linear acceleration '
          f'{np.round(vector_from_msg(imu[k].linear_acceleration), 3)} m/s^2, '
          f'orientation (w, x, y, z) {np.round(q, 6)}')
    print_driver_table(track, TrackingMessages(track, station), rec)


def _row(v: Any, width: int = 9, digits: int = 6) -> str:
    return '(' + ', '.join(f'{x:{width}.{digits}f}' for x in v) + ')'


def print_driver_table(track: Track, messages: TrackingMessages, rec: Recorder) -> None:
    """Print the driver's REP 145 Imu and the node's enu/imu of it at a few instants."""
    print(f"\n  the simulated driver's Imu ({DRIVER_FRAME}, orientation relative to ENU at the "
          "body) and the node's enu/imu of it (relative to ENU at the origin):")
    print('   t    driver q_b^enu(body) (w, x, y, z)           omega_ib^b (mrad/s)'
          '              f_ib^b (m/s^2)                   node enu/imu (w, x, y, z)'
          '              track C_b^enu0 (w, x, y, z)')
    enu = rec.driver['enu/imu']
    for t in TABLE_TIMES:
        k = int(round(t / STEP))
        msg = messages.driver_imu(k)
        cols = [_row(quaternion_from_msg(msg.orientation)),
                _row(np.array(vector_from_msg(msg.angular_velocity)) * 1e3, 8, 4),
                _row(vector_from_msg(msg.linear_acceleration), 9, 4),
                _row(quaternion_from_msg(enu[k].orientation)),
                _row(rotations.dcm2quat(track.c_b_enu[k]))]
        print(f'{t:5.1f}  ' + '  '.join(cols))


def plot(path: Path, track: Track, rec: Recorder, station: Station) -> None:
    """Write the E, N, U and N, E, D components against time next to the ECI track."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    enu = positions(rec.inbox['enu/odom']) / 1e3
    ned = positions(rec.inbox['ned/odom']) / 1e3
    eci = positions(rec.inbox['eci/odom']) / 1e3
    fig = plt.figure(figsize=(21, 5))
    ax = fig.add_subplot(1, 4, 1)
    for i, (name, colour) in enumerate([('E', 'k'), ('N', 'g'), ('U', 'r')]):
        ax.plot(track.t, enu[:, i], colour, label=f'{name} (node, enu/odom)')
    seed = seed_track_enu(track.t) / 1e3
    ax.plot(track.t, seed, color='0.75', ls=':', lw=3, zorder=0)
    ax.plot([], [], color='0.75', ls=':', lw=3, label='seed 002 analytic')
    ax.set(title='E, N, U components of the satellite position', xlabel='t, seconds',
           ylabel='km')
    ax.legend(fontsize=8)
    ax = fig.add_subplot(1, 4, 2)
    for i, (name, colour) in enumerate([('N', 'g'), ('E', 'k'), ('D', 'b')]):
        ax.plot(track.t, ned[:, i], colour, label=f'{name} (node, ned/odom)')
    ax.set(title='N, E, D components', xlabel='t, seconds', ylabel='km')
    ax.legend(fontsize=8)
    ax3 = fig.add_subplot(1, 4, 3, projection='3d')
    ax3.plot(eci[:, 0], eci[:, 1], eci[:, 2], 'm', label='satellite, eci/odom')
    s = station.r_e / 1e3
    ax3.scatter([s[0]], [s[1]], [s[2]], color='k', label='station (ECEF at t0)')
    ax3.scatter([0], [0], [0], color='b', label="Earth's centre")
    ax3.set(title=f'ECI track (t0 = 0, station at {station.latitude:g} N, '
            f'{station.longitude:g} E)', xlabel='x, km', ylabel='y, km', zlabel='z, km')
    ax3.legend(fontsize=8)
    ax = fig.add_subplot(1, 4, 4)
    messages = TrackingMessages(track, station)
    errors = driver_attitude_errors(rec.driver['enu/imu'], track.c_b_enu)
    if len(errors) == len(track.t):
        # Zero (exact) errors drawn at the floor, for the log axis.
        ax.semilogy(track.t, np.maximum(errors, 1e-18), 'b.', ms=3,
                    label='node enu/imu vs track C_b^enu0 (0 drawn at 1e-18)')
    ax.semilogy(track.t, rotation_angles(messages.c_b_enu_body, track.c_b_enu), 'r',
                label="driver's reference (ENU at the body) vs ENU at the origin")
    ax.axhline(ATTITUDE_TOLERANCE, color='k', ls='--', label='tolerance')
    ax.set(title=f"the driver's REP 145 Imu ({DRIVER_FRAME}) through the node",
           xlabel='t, seconds', ylabel='angle, rad')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the demo; 0 if the NED outputs match the track to 1 mm, the driver's attitude too."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--output', type=Path, default=Path('demo_output'),
                        help='folder for the workspace and the plot (default demo_output)')
    parser.add_argument('--source', type=Path, default=Path(__file__).resolve().parents[1],
                        help='package source to build (default: this checkout)')
    parser.add_argument('--install', type=Path, metavar='PREFIX',
                        help="a colcon workspace's install/ folder holding the package, used "
                        'instead of building --source')
    args = parser.parse_args(argv)
    isolate_ros()
    started = time.monotonic()
    out_dir = args.output.resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    print('frame_converter demo: seed 002 Problem 1, a satellite tracked from the ground')
    if args.install is None:
        print('  building the package with colcon ...', flush=True)
        install = build_workspace(args.source.resolve(), out_dir / 'ws')
    else:
        install = args.install.resolve()
        print(f'  the package installed in {install}', flush=True)
    params = yaml.safe_load(installed_config(install).read_text())['/**']['ros__parameters']
    station = Station(params['latitude'], params['longitude'], params['altitude'])
    print(f'  station at {station.latitude} deg N, {station.longitude} deg E, '
          f'{station.altitude} m (from the shipped config/frame_converter.yaml)')
    t = np.round(np.arange(0.0, DURATION + STEP / 2, STEP), 9)
    track = tracking_track(t)
    print('  starting the installed node: frame_converter --ros-args --params-file '
          f'{installed_config(install)}', flush=True)
    proc = start_node(install)
    try:
        recorder = exchange(track, station, proc)
    except RuntimeError as exc:
        code, output = stop_node(proc)
        print(f'demo FAILED: {exc}\n--- node output ---\n{output}')
        return 2
    except BaseException:
        stop_node(proc)   # Ctrl-C or a bug here: never leave the node behind
        raise
    code, output = stop_node(proc)
    if code != 0:
        print(f'demo FAILED: the node exited with status {code}\n{output}')
        return 1

    print_table(track, ecef_inputs(track, station)['r'], recorder, station)
    error = track_error(positions(recorder.inbox['ned/odom']), t)
    gnss_error = track_error(positions(recorder.inbox[GNSS_TOPIC]), t)
    attitude_error = float(driver_attitude_errors(recorder.driver['enu/imu'],
                                                  track.c_b_enu).max())
    print('\n  the same input recorded to a bag, '
          f'{out_dir / "scenario_bag"} (MCAP) ...', flush=True)
    try:
        bag_ned, bag_summary = convert_recorded(install, TrackingMessages(track, station),
                                                out_dir)
    except RuntimeError as exc:
        print(f'demo FAILED: {exc}')
        return 1
    print(bag_summary.rstrip())
    bag_error = track_error(positions(bag_ned), t)
    png = out_dir / 'frame_converter_demo.png'
    plot(png, track, recorder, station)
    print(f'\n  plot written to {png}')
    print(f'  NED output against the analytic track of seed 002: max error {error * 1e3:.2e} mm '
          f'(tolerance {TOLERANCE * 1e3:g} mm)')
    print(f'  {GNSS_TOPIC} (the NavSatFix of the same track) against it: max error '
          f'{gnss_error * 1e3:.2e} mm (tolerance {TOLERANCE * 1e3:g} mm)')
    print(f"  the driver's Imu ({DRIVER_FRAME}, REP 145) through enu/imu against the track's "
          f'C_b^enu0: max attitude error {attitude_error:.2e} rad '
          f'(tolerance {ATTITUDE_TOLERANCE:g} rad)')
    print(f"  {len(t)} Odometry, {2 * len(t)} Imu (ECEF-framed and the driver's) and {len(t)} "
          f'NavSatFix messages in, {recorder.count()} out, '
          f'in {time.monotonic() - started:.1f} s')
    print(f"  convert_bag's NED output against the same track: {len(bag_ned)} messages, max "
          f'error {bag_error * 1e3:.2e} mm (tolerance {TOLERANCE * 1e3:g} mm)')
    if not error <= TOLERANCE:
        print('demo FAILED: the NED output does not follow the analytic track')
        return 1
    if not gnss_error <= TOLERANCE:
        print(f'demo FAILED: the {GNSS_TOPIC} output does not follow the analytic track')
        return 1
    if not attitude_error <= ATTITUDE_TOLERANCE:
        print("demo FAILED: the driver's enu/imu orientation does not follow the track")
        return 1
    if not bag_error <= TOLERANCE:
        print("demo FAILED: the converted bag's NED output does not follow the analytic track")
        return 1
    print('demo passed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
