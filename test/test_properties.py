"""Property-based tests of the math core over its whole input domain (hypothesis).

Tolerances are in the unit each comment names; the domain edges are drawn on purpose:
heights of -10 km and 40,000 km, latitudes within 1e-9 deg of the poles, longitudes at
+-180 deg, stamps near the int32 (2038) limit and far beyond, t0 after t.
"""

from __future__ import annotations

from fractions import Fraction
import math

from hypothesis import example, given, strategies as st
import numpy as np

import frame_converter as fc
from frame_converter.converter import convert_odometry, OdometryState, Settings
from frame_converter.demo_tracking import tracking2enu
from helpers import geodetic_error_m

DEG = math.pi / 180.0
POLE_EDGE = 1e-9   # deg

latitudes = st.one_of(
    st.floats(-90.0, 90.0),
    st.floats(90.0 - POLE_EDGE, 90.0), st.floats(-90.0, -90.0 + POLE_EDGE),
    st.sampled_from([-90.0, 90.0, 0.0]))
longitudes = st.one_of(
    st.floats(-180.0, 180.0), st.sampled_from([-180.0, 180.0, -179.999999999, 179.999999999]))
heights = st.one_of(st.floats(-10e3, 40000e3), st.sampled_from([-10e3, 0.0, 40000e3]))
unit = st.floats(-1.0, 1.0)
vectors = st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-1e4, 1e4))
quaternions = st.tuples(unit, unit, unit, unit).filter(
    lambda q: math.fsum(x * x for x in q) > 1e-6)
# Whole seconds of a stamp: the int32 field of builtin_interfaces/Time reaches 2**31 - 1
# (January 2038); the core's integer arithmetic goes far beyond.
stamp_seconds = st.one_of(st.integers(0, 2 ** 31 - 1),
                          st.integers(2 ** 31 - 1000, 2 ** 31 - 1),
                          st.integers(-2 ** 31, 0), st.integers(2 ** 31, 2 ** 40))
nanoseconds = st.integers(0, 999_999_999)


def ecef(lat_deg: float, lon_deg: float, h: float) -> np.ndarray:
    return fc.geodetic2ecef(lat_deg * DEG, lon_deg * DEG, h)


@given(latitudes, longitudes, heights)
@example(90.0, 180.0, -10e3).via('the north pole, antimeridian, deepest')
@example(-90.0 + 1e-9, -180.0, 40000e3).via('near the south pole, highest')
def test_geodetic_round_trip(lat, lon, h):
    lat2, lon2, h2 = fc.ecef2geodetic(ecef(lat, lon, h))
    assert geodetic_error_m(lat2, lon2, h2, lat * DEG, lon * DEG, h) < 1e-6   # m


@given(latitudes, longitudes, heights)
def test_geodetic_point_lies_on_its_normal(lat, lon, h):
    # The ECEF point sits h along the ellipsoid normal: its distance from the foot point.
    foot = ecef(lat, lon, 0.0)
    assert abs(np.linalg.norm(ecef(lat, lon, h) - foot) - abs(h)) < 1e-7 * max(1.0, abs(h))


@given(stamp_seconds, nanoseconds, stamp_seconds, nanoseconds)
def test_elapsed_seconds_is_the_exact_difference_rounded_once(sec, ns, sec0, ns0):
    got = fc.elapsed_seconds(sec, ns, sec0, ns0)
    exact = Fraction(sec - sec0) + Fraction(ns - ns0, 10 ** 9)
    # Two roundings (the seconds and the nanoseconds part) and one addition.
    assert abs(Fraction(float(got)) - exact) <= 2 * Fraction(np.spacing(abs(float(exact))
                                                              + 1.0))
    # Python integers (a message's stamp) take a path of their own; numpy integers the
    # array one: the same arithmetic, so the same float.
    assert float(fc.elapsed_seconds(np.int64(sec), np.int64(ns), sec0, ns0)) == float(got)


@given(vectors, vectors, vectors, vectors, quaternions, stamp_seconds, nanoseconds,
       st.floats(-1e6, 1e6))
def test_eci_round_trip_any_time(r, v, a, w, q, sec, ns, t0):
    r = np.asarray(r) * 1e3 + [7e6, 0.0, 0.0]
    t0_sec, t0_ns = fc.split_seconds(t0)
    dt = fc.elapsed_seconds(sec, ns, t0_sec, t0_ns)   # t0 after t gives dt < 0
    c = fc.quat2dcm(np.asarray(q) / np.linalg.norm(q))
    r_i, v_i = fc.ecef2eci(r, dt), fc.ecef2eciv(r, v, dt)
    a_i, w_i = fc.ecef2ecia(r, v, a, dt), fc.ecef2eci_rate(np.asarray(w) * 1e-4, dt)
    scale = np.linalg.norm(r)
    assert np.linalg.norm(fc.eci2ecef(r_i, dt) - r) <= 1e-9 * scale
    assert np.linalg.norm(fc.eci2ecefv(r_i, v_i, dt) - v) <= 1e-9 * (np.linalg.norm(v)
                                                                     + 1e-4 * scale)
    assert np.linalg.norm(fc.eci2ecefa(r_i, v_i, a_i, dt) - a) <= 1e-9 * (
        np.linalg.norm(a) + 1e-4 * np.linalg.norm(v) + 1e-8 * scale)
    assert np.linalg.norm(fc.eci2ecef_rate(w_i, dt) - np.asarray(w) * 1e-4) <= 1e-15
    np.testing.assert_allclose(fc.eci2ecef_attitude(fc.ecef2eci_attitude(c, dt), dt), c,
                               atol=1e-14)
    # |r| is kept, and so is the Earth-relative speed's inertial counterpart's z part.
    assert abs(np.linalg.norm(r_i) - scale) <= 1e-9 * scale
    assert v_i[2] == v[2]


@given(latitudes, longitudes, heights, latitudes, longitudes, heights)
def test_ned_round_trip(lat0, lon0, h0, lat, lon, h):
    r = ecef(lat, lon, h)
    ned = fc.ecef2ned(r, lat0 * DEG, lon0 * DEG, h0)
    back = fc.ned2ecef(ned, lat0 * DEG, lon0 * DEG, h0)
    assert np.linalg.norm(back - r) <= 1e-9 * np.linalg.norm(r)
    # A rotation keeps distances: |NED| is the distance from the origin.
    assert abs(np.linalg.norm(ned) - np.linalg.norm(r - ecef(lat0, lon0, h0))) <= 1e-8 * (
        np.linalg.norm(r) + 1.0)


@given(quaternions)
def test_quaternion_dcm_invariants(q):
    q = np.asarray(q) / np.linalg.norm(q)
    c = fc.quat2dcm(q)
    np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(c) - 1.0) < 1e-14
    q2 = fc.dcm2quat(c)
    assert abs(np.linalg.norm(q2) - 1.0) < 1e-15
    assert min(np.abs(q2 - q).max(), np.abs(q2 + q).max()) < 1e-13


@given(st.floats(-math.pi, math.pi), st.floats(-math.pi / 2 + 1e-6, math.pi / 2 - 1e-6),
       st.floats(-math.pi, math.pi))
def test_euler_round_trip(roll, pitch, yaw):
    got = fc.dcm2euler(fc.euler2dcm(roll, pitch, yaw))
    for g, want in zip(got, (roll, pitch, yaw)):
        assert abs(math.remainder(float(g) - want, 2 * math.pi)) < 1e-8   # rad


@given(st.lists(st.floats(-10.0, 10.0), min_size=36, max_size=36), quaternions, quaternions)
def test_covariance_rotation_keeps_symmetry_and_definiteness(values, q1, q2):
    m = np.asarray(values).reshape(6, 6)
    cov = m @ m.T
    r1 = fc.quat2dcm(np.asarray(q1) / np.linalg.norm(q1))
    r2 = fc.quat2dcm(np.asarray(q2) / np.linalg.norm(q2))
    out = fc.rotate_covariance6(r1, r2, cov.ravel()).reshape(6, 6)
    np.testing.assert_array_equal(out, out.T)
    assert np.linalg.eigvalsh(out).min() >= -1e-12 * max(1.0, np.abs(cov).max())
    np.testing.assert_allclose(np.linalg.eigvalsh(out), np.linalg.eigvalsh(cov),
                               atol=1e-10 * max(1.0, np.abs(cov).max()))


@given(st.lists(st.tuples(latitudes, longitudes, heights), min_size=1, max_size=8))
def test_batch_equals_one_at_a_time(points):
    lat = np.array([p[0] for p in points]) * DEG
    lon = np.array([p[1] for p in points]) * DEG
    h = np.array([p[2] for p in points])
    r = fc.geodetic2ecef(lat, lon, h)
    dt = np.linspace(-5e4, 5e4, len(points))
    batch = fc.ecef2eciv(r, r * 1e-6, dt)
    for k in range(len(points)):
        np.testing.assert_array_equal(batch[k], fc.ecef2eciv(r[k], r[k] * 1e-6, dt[k]))
        np.testing.assert_allclose(fc.ecef2nedv(r, lat, lon)[k],
                                   fc.ecef2nedv(r[k], lat[k], lon[k]), rtol=0,
                                   atol=1e-15 * np.linalg.norm(r[k]))


@given(st.floats(0.0, 1e5), st.floats(0.0, 180.0), st.floats(0.0, 360.0))
def test_tracking_vector_keeps_its_length(d, phi_deg, theta_deg):
    enu = tracking2enu(d, phi_deg * DEG, theta_deg * DEG)
    assert abs(np.linalg.norm(enu) - d) <= 1e-12 * max(d, 1.0)
    assert abs(enu[2] - d * math.cos(phi_deg * DEG)) <= 1e-12 * max(d, 1.0)


@given(latitudes.filter(lambda x: abs(x) < 89.9), longitudes, st.floats(-1e3, 1e4),
       vectors, quaternions, st.sampled_from(['child', 'parent']),
       st.sampled_from(['fixed', 'local_level']), st.floats(-1e9, 1e9))
def test_converter_outputs_are_finite_unit_and_symmetric(lat, lon, h, v, q, twist, mode, dt):
    settings = Settings(latitude=0.0, longitude=0.0, twist_frame=twist, ned_mode=mode,
                        outputs=('eci', 'ned', 'enu'))
    cov = np.diag([1.0, 2.0, 3.0, 1e-3, 2e-3, 3e-3])
    state = OdometryState(r=ecef(lat, lon, h), q=np.asarray(q) / np.linalg.norm(q),
                          v=np.asarray(v), w=np.asarray(v) * 1e-4, pose_cov=cov,
                          twist_cov=cov)
    outputs, _ = convert_odometry(settings, fc.split_seconds(dt), state)
    assert set(outputs) == {'eci', 'ned', 'enu'}
    for out in outputs.values():
        assert abs(np.linalg.norm(out.q) - 1.0) < 1e-15
        for c in (out.pose_cov, out.twist_cov):
            assert c is not None and np.all(np.isfinite(c))
            np.testing.assert_array_equal(c, c.T)
            assert np.linalg.eigvalsh(c).min() > 0.0
