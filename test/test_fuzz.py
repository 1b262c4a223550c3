"""Fuzz: 10,000 valid and malformed messages through the running node, in-process.

Afterwards the node is alive; every valid message produced exactly its outputs, in order,
each equal to the math core's answer (computed here from the core's functions, not from the
node's converter); every malformed one is counted under its reason in /diagnostics; no
callback raised; nothing published holds a non-finite number.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from sensor_msgs.msg import Imu

import frame_converter as fc
from messages import all_finite, make_imu, make_odom, quat_wxyz, vec
from node_harness import Harness

N_MESSAGES = 10_000
N_IMU_FIRST = 20           # Imu messages before any Odometry
CHUNK = 10                 # messages of one type published before waiting for the node
ORIGIN = (35.0, 139.0, 40.0)   # deg, deg, m
DEG = math.pi / 180.0
T0 = 1_700_000_000.5   # s
T0_SPLIT = fc.split_seconds(T0)

TOPICS = [('eci/odom', Odometry), ('ned/odom', Odometry), ('enu/odom', Odometry),
          ('eci/imu', Imu), ('ned/imu', Imu), ('enu/imu', Imu), ('/diagnostics', DiagnosticArray)]
BIG_DEPTH = {f'qos_overrides./{t}.{kind}.depth': 200 for t, kind in
             [('ecef/odom', 'subscription'), ('ecef/imu', 'subscription')]
             + [(f'{o}/{m}', 'publisher') for o in ('eci', 'ned', 'enu')
                for m in ('odom', 'imu')]}


@dataclass
class Case:
    msg: Any
    reason: str | None = None          # None: valid
    index: int = 0
    expected: dict[str, Any] = field(default_factory=dict)


def rand_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    # Some within the renormalisation tolerance (1e-3) of unit norm.
    return q * (1.0 + rng.uniform(-5e-4, 5e-4)) if rng.random() < 0.3 else q


def rand_cov(rng: np.random.Generator, k: int) -> np.ndarray:
    choice = rng.random()
    if choice < 0.2:
        cov = np.zeros(k * k)
        cov[0] = -1.0     # "not provided"
        return cov
    if choice < 0.3:
        return np.zeros(k * k)
    if choice < 0.35:
        return np.full(k * k, 1e-310)   # subnormal
    m = rng.normal(size=(k, k))
    return (m @ m.T).ravel()


MAX_ODOM_AGE = 1.0   # s


def stamp_for(rng: np.random.Generator, index: int, near: int | None = None) -> tuple[int, int]:
    # Negative, non-monotonic, up to the int32 limit; the nanoseconds carry the index. An
    # Imu is mostly stamped near the last Odometry, so that it can borrow its r and v.
    if near is not None and rng.random() < 0.7:
        return near + int(rng.integers(-1, 2)), index * 10
    sec = int(rng.choice([rng.integers(-100_000, 0), rng.integers(0, 2 ** 31 - 1),
                          rng.integers(1_700_000_000 - 10 ** 6, 1_700_000_000 + 10 ** 6)]))
    return sec, index * 10


def decode(msg: Any) -> int:
    return msg.header.stamp.nanosec // 10


def xyzw(q: np.ndarray) -> tuple[float, float, float, float]:
    return (float(q[1]), float(q[2]), float(q[3]), float(q[0]))


def valid_odom(rng: np.random.Generator, index: int) -> Odometry:
    lat = math.asin(rng.uniform(-0.999, 0.999))
    r = fc.geodetic2ecef(lat, rng.uniform(-math.pi, math.pi), rng.uniform(-1e3, 1e6))
    v = rng.normal(scale=100.0, size=3)
    if rng.random() < 0.05:
        v[0] = 5e-324   # subnormal
    return make_odom(r, v=v, w=rng.normal(scale=0.1, size=3), q_xyzw=xyzw(rand_quat(rng)),
                     t=stamp_for(rng, index), child_frame_id='base_link',
                     pose_cov=rand_cov(rng, 6), twist_cov=rand_cov(rng, 6))


def valid_imu(rng: np.random.Generator, index: int, near: int | None) -> Imu:
    frame = 'earth' if rng.random() < 0.6 else 'imu_link'
    return make_imu(q_xyzw=xyzw(rand_quat(rng)), w=rng.normal(scale=0.1, size=3),
                    a=rng.normal(scale=5.0, size=3), t=stamp_for(rng, index, near),
                    frame_id=frame,
                    q_cov=rand_cov(rng, 3), w_cov=rand_cov(rng, 3), a_cov=rand_cov(rng, 3))


def corrupt_odom(rng: np.random.Generator, msg: Odometry) -> tuple[Odometry, str]:
    kind = int(rng.integers(0, 12))
    p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    if kind == 0:
        p.x = float('nan')
    elif kind == 1:
        tw.linear.y = float('inf') * rng.choice([-1.0, 1.0])
    elif kind == 2:
        o.x = o.y = o.z = o.w = 0.0
        return msg, 'bad_quaternion'
    elif kind == 3:
        o.x, o.y, o.z, o.w = (1.5 * c for c in (o.x, o.y, o.z, o.w))
        return msg, 'bad_quaternion'
    elif kind == 4:
        o.z = float('nan')
    elif kind == 5:
        msg.header.frame_id = 'map'
        return msg, 'wrong_frame_id'
    elif kind == 6:
        msg.header.frame_id = ''
        return msg, 'wrong_frame_id'
    elif kind == 7:
        msg.child_frame_id = ''
        return msg, 'wrong_frame_id'
    elif kind == 8:
        cov = np.array(msg.pose.covariance)
        cov[int(rng.integers(0, 36))] = float('nan')
        msg.pose.covariance = cov
    elif kind == 9:
        p.x, p.y, p.z = 0.0, 0.0, float(rng.uniform(-1e4, 1e4))
        return msg, 'degenerate_position'
    elif kind == 10:
        msg.header.stamp.nanosec = 1_000_000_000 + int(rng.integers(0, 10 ** 9))
        return msg, 'bad_stamp'
    else:
        tw.linear.x = tw.linear.y = 1.7e308
        p.x, p.y, p.z = 6.4e6, 0.0, 0.0
        o.x, o.y, o.z, o.w = 0.0, 0.0, 0.0, 1.0
        msg.header.stamp.sec = T0_SPLIT[0] + 10_000   # a turn where the sum overflows
        return msg, 'non_finite_result'
    return msg, 'non_finite'


def corrupt_imu(rng: np.random.Generator, msg: Imu) -> tuple[Imu, str]:
    kind = int(rng.integers(0, 8))
    if kind == 0:
        msg.linear_acceleration.x = float('nan')
    elif kind == 1:
        msg.angular_velocity.z = float('-inf')
    elif kind == 2:
        # Next to zero but not zero (an all-zero orientation is none, and converts).
        msg.orientation.x = msg.orientation.y = msg.orientation.z = 0.0
        msg.orientation.w = 1e-9
        msg.orientation_covariance = np.zeros(9)
        return msg, 'bad_quaternion'
    elif kind == 3:
        msg.orientation.x, msg.orientation.w = 0.5, 0.5
        msg.orientation.y = msg.orientation.z = 0.0
        msg.orientation_covariance = np.zeros(9)
        return msg, 'bad_quaternion'
    elif kind == 4:
        msg.orientation.y = float('nan')
    elif kind == 5:
        msg.header.frame_id = ''
        return msg, 'wrong_frame_id'
    elif kind == 6:
        cov = np.array(msg.linear_acceleration_covariance)
        cov[4] = float('inf')
        msg.linear_acceleration_covariance = cov
    else:
        msg.header.stamp.nanosec = 4_000_000_000
        return msg, 'bad_stamp'
    return msg, 'non_finite'


def dcm(q_xyzw_msg: Any) -> np.ndarray:
    q = quat_wxyz(q_xyzw_msg)
    return fc.quat2dcm(q / np.linalg.norm(q))


def elapsed(msg: Any) -> float:
    return float(fc.elapsed_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec,
                                    *T0_SPLIT))


class Model:
    """What the node should publish, from the core's functions (local_level, child twist)."""

    def __init__(self) -> None:
        self.lat0, self.lon0, self.h0 = ORIGIN[0] * DEG, ORIGIN[1] * DEG, ORIGIN[2]
        self.fix: tuple[np.ndarray, np.ndarray, tuple[float, float, float]] | None = None
        self.fix_ns = 0

    def fresh_fix(self, msg: Imu) -> tuple[np.ndarray, np.ndarray,
                                           tuple[float, float, float]] | None:
        ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        if self.fix is None or abs(ns - self.fix_ns) > MAX_ODOM_AGE * 1e9:
            return None
        return self.fix

    def odom(self, msg: Odometry) -> dict[str, dict[str, np.ndarray]]:
        dt = elapsed(msg)
        r = vec(msg.pose.pose.position)
        c_b_e = dcm(msg.pose.pose.orientation)
        v_b, w_b = vec(msg.twist.twist.linear), vec(msg.twist.twist.angular)
        c_b_i = fc.ecef2eci_attitude(c_b_e, dt)
        lat, lon, h = (float(x) for x in fc.ecef2geodetic(r))
        c_e_n = fc.ned_dcm(lat, lon)
        c_b_n = c_e_n @ c_b_e
        w_en = fc.transport_rate(c_e_n @ c_b_e @ v_b, lat, h)
        ned_r = fc.ecef2ned(r, self.lat0, self.lon0, self.h0)
        self.fix = (r, c_b_e @ v_b, (lat, lon, h))
        self.fix_ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        return {
            'eci/odom': {'r': fc.ecef2eci(r, dt), 'c': c_b_i,
                         'v': c_b_i.T @ fc.ecef2eciv(r, c_b_e @ v_b, dt),
                         'w': c_b_i.T @ fc.ecef2eci_rate(c_b_e @ w_b, dt)},
            'ned/odom': {'r': ned_r, 'c': c_b_n, 'v': v_b, 'w': w_b - c_b_n.T @ w_en},
            'enu/odom': {'r': fc.ned2enu(ned_r), 'c': fc.C_NED_ENU @ c_b_n, 'v': v_b,
                         'w': w_b - c_b_n.T @ w_en}}

    def imu(self, msg: Imu) -> dict[str, dict[str, np.ndarray]]:
        dt = elapsed(msg)
        ecef_framed = msg.header.frame_id == 'earth'
        has = [msg.orientation_covariance[0] != -1, msg.angular_velocity_covariance[0] != -1,
               msg.linear_acceleration_covariance[0] != -1]
        q_in, w_in, a_in = msg.orientation, vec(msg.angular_velocity), \
            vec(msg.linear_acceleration)
        out: dict[str, dict[str, np.ndarray]] = {}
        fix = self.fresh_fix(msg)
        c_e_i = fc.eci_dcm(dt)
        if not (ecef_framed and has[2] and fix is None):
            e: dict[str, np.ndarray] = {'w': w_in, 'a': a_in}
            if has[0]:
                e['c'] = c_e_i @ dcm(q_in)
            if ecef_framed and has[1]:
                e['w'] = fc.ecef2eci_rate(w_in, dt)
            if ecef_framed and has[2]:
                assert fix is not None
                e['a'] = fc.ecef2ecia(fix[0], fix[1], a_in, dt)
            out['eci/imu'] = e
        touches = has[0] or (ecef_framed and (has[1] or has[2]))
        if not touches or fix is not None:
            n: dict[str, np.ndarray] = {'w': w_in, 'a': a_in}
            if touches:
                assert fix is not None
                lat, lon, h = fix[2]
                c_e_n = fc.ned_dcm(lat, lon)
                if has[0]:
                    n['c'] = c_e_n @ dcm(q_in)
                if ecef_framed and has[1]:
                    n['w'] = fc.ecef2ned_rate(w_in, lat, lon,
                                              fc.transport_rate(c_e_n @ fix[1], lat, h))
                if ecef_framed and has[2]:
                    n['a'] = c_e_n @ a_in
            out['ned/imu'] = n
            enu = {'w': n['w'], 'a': n['a']}
            if touches and ecef_framed:
                enu = {'w': fc.C_NED_ENU @ n['w'] if has[1] else n['w'],
                       'a': fc.C_NED_ENU @ n['a'] if has[2] else n['a']}
            if 'c' in n:
                enu['c'] = fc.C_NED_ENU @ n['c']
            out['enu/imu'] = enu
        return out


def make_cases(rng: np.random.Generator) -> list[Case]:
    cases = []
    near = None
    for i in range(N_MESSAGES):
        is_imu = i < N_IMU_FIRST or rng.random() < 0.5
        msg = valid_imu(rng, i, near) if is_imu else valid_odom(rng, i)
        if not is_imu:
            near = msg.header.stamp.sec
        reason = None
        if i >= N_IMU_FIRST and rng.random() < 0.35:
            msg, reason = (corrupt_imu if is_imu else corrupt_odom)(rng, msg)
        cases.append(Case(msg=msg, reason=reason, index=i))
    return cases


@pytest.fixture
def harness():
    params = {'outputs': ['eci', 'ned', 'enu'], 'ned_mode': 'local_level',
              'imu_orientation_reference': 'ecef',   # the reading the reference model codes
              'latitude': ORIGIN[0], 'longitude': ORIGIN[1], 'altitude': ORIGIN[2],
              't0': T0, 'max_odom_age': MAX_ODOM_AGE,
              'qos_overrides./ecef/imu.subscription.reliability': 'reliable', **BIG_DEPTH}
    h = Harness(params)
    for topic, msg_type in TOPICS:
        h.listen(topic, msg_type)
    h.wait_connected()
    yield h
    h.close()


def assert_close(topic: str, got: Any, want: dict[str, np.ndarray], index: int) -> None:
    where = f'{topic} of message {index}'
    if isinstance(got, Odometry):
        fields = {'r': vec(got.pose.pose.position), 'v': vec(got.twist.twist.linear),
                  'w': vec(got.twist.twist.angular), 'c': dcm(got.pose.pose.orientation)}
        tol = {'r': 1e-6, 'v': 1e-9, 'w': 1e-12, 'c': 1e-12}   # m, m/s, rad/s, -
    else:
        fields = {'w': vec(got.angular_velocity), 'a': vec(got.linear_acceleration),
                  'c': dcm(got.orientation)}
        tol = {'w': 1e-12, 'a': 1e-9, 'c': 1e-12}   # rad/s, m/s^2, -
    for key, value in want.items():
        scale = max(1.0, float(np.abs(value).max()))
        assert np.abs(fields[key] - value).max() <= tol[key] * scale, (where, key)


def test_fuzz_10000_messages(harness):
    rng = np.random.default_rng(20261213)
    cases = make_cases(rng)
    node = harness.node
    sent = Counter()
    k = 0
    while k < len(cases):
        kind = type(cases[k].msg)
        chunk = list(cases[k:k + CHUNK])
        chunk = chunk[:next((j for j, c in enumerate(chunk) if type(c.msg) is not kind),
                            len(chunk))]
        for case in chunk:
            (harness.odom_pub if kind is Odometry else harness.imu_pub).publish(case.msg)
        key = 'odom' if kind is Odometry else 'imu'
        sent[key] += len(chunk)
        harness.spin_until(lambda key=key: node.pipeline.received[key] >= sent[key], timeout=10.0)
        assert node.pipeline.received[key] == sent[key], f'the node missed {key} messages'
        k += len(chunk)

    # The model, fed in the same order, says what each valid message must produce.
    model = Model()
    expected: dict[str, list[tuple[int, dict[str, np.ndarray]]]] = {
        t: [] for t, _ in TOPICS[:6]}
    reasons = Counter()
    for case in cases:
        if case.reason is not None:
            reasons[case.reason] += 1
            continue
        produced = model.odom(case.msg) if isinstance(case.msg, Odometry) \
            else model.imu(case.msg)
        for topic, want in produced.items():
            expected[topic].append((case.index, want))

    harness.spin_until(lambda: all(len(harness.inbox[t]) >= len(expected[t])
                                   for t in expected), timeout=30.0)
    harness.spin_for(0.3)
    assert dict(node.pipeline.dropped) == dict(reasons)
    for topic, wants in expected.items():
        got = harness.inbox[topic]
        assert [decode(m) for m in got] == [i for i, _ in wants], topic   # exactly, in order
        for msg, (index, want) in zip(got, wants):
            assert all_finite(msg), (topic, index)
            assert_close(topic, msg, want, index)
    # The -1 markers came through untouched, and covariances stayed symmetric.
    for msg in harness.inbox['eci/odom']:
        cov = np.asarray(msg.pose.covariance).reshape(6, 6)
        assert cov[0, 0] == -1.0 or np.array_equal(cov, cov.T)

    # /diagnostics, after the run, counts every malformed message under its reason.
    before = len(harness.inbox['/diagnostics'])
    harness.spin_until(lambda: len(harness.inbox['/diagnostics']) > before + 1, timeout=5.0)
    status = harness.inbox['/diagnostics'][-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    for reason, count in reasons.items():
        assert values[f'dropped {reason}'] == str(count), reason
    assert values['dropped internal_error'] == '0'
    assert values['received odom'] == str(sent['odom'])
    assert values['received imu'] == str(sent['imu'])
    assert len(reasons) >= 6 and sum(reasons.values()) > 2000
    # The Imus before any Odometry.
    assert node.pipeline.skipped['eci'] > 0 and node.pipeline.skipped['ned'] > 0
