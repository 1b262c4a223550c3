"""Frame transformations: round trips, invariants, physics checks, pymap3d, time, bad input."""

from __future__ import annotations

import math

from helpers import random_geodetic, random_states
import numpy as np
import pymap3d
import pytest

import frame_converter as fc
from frame_converter.demo_tracking import tracking2enu, tracking_dcm_enu

N = 20_000


@pytest.fixture(scope='module')
def states():
    return random_states(np.random.default_rng(99), N)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.linalg.norm(b, axis=-1), 1e-300)
    return float((np.linalg.norm(a - b, axis=-1) / scale).max())


def test_eci_round_trip(states):
    r, v, a, w, c, dt = (states[k] for k in ('r', 'v', 'a', 'w', 'c', 'dt'))
    r_i = fc.ecef2eci(r, dt)
    v_i = fc.ecef2eciv(r, v, dt)
    a_i = fc.ecef2ecia(r, v, a, dt)
    w_i = fc.ecef2eci_rate(w, dt)
    c_i = fc.ecef2eci_attitude(c, dt)
    assert rel_err(fc.eci2ecef(r_i, dt), r) < 1e-9
    assert rel_err(fc.eci2ecefv(r_i, v_i, dt), v) < 1e-9
    assert rel_err(fc.eci2ecefa(r_i, v_i, a_i, dt), a) < 1e-9
    assert rel_err(fc.eci2ecef_rate(w_i, dt), w) < 1e-9
    np.testing.assert_allclose(fc.eci2ecef_attitude(c_i, dt), c, rtol=0, atol=1e-9)


def test_eci_matches_the_matrix_form(states):
    # Equations 2.146-2.149 written with C_e^i and Omega_ie as matrices, against the
    # component-wise fast path.
    r, v, a, w, dt = (states[k][:500] for k in ('r', 'v', 'a', 'w', 'dt'))
    c = fc.eci_dcm(dt)
    om = fc.skew([0.0, 0.0, fc.WGS84.omega_ie])
    mv = lambda m, x: np.einsum('...ij,...j->...i', m, x)   # noqa: E731
    np.testing.assert_allclose(fc.ecef2eci(r, dt), mv(c, r), rtol=1e-14, atol=1e-7)
    np.testing.assert_allclose(fc.ecef2eciv(r, v, dt), mv(c, v + r @ om.T), rtol=1e-13,
                               atol=1e-9)
    np.testing.assert_allclose(fc.ecef2ecia(r, v, a, dt),
                               mv(c, a + 2 * v @ om.T + r @ (om @ om).T), rtol=1e-13,
                               atol=1e-11)
    np.testing.assert_allclose(fc.ecef2eci_rate(w, dt),
                               mv(c, w + [0, 0, fc.WGS84.omega_ie]), rtol=1e-14, atol=1e-15)


def test_stationary_point_moves_at_earth_rate_in_eci(states):
    r, dt = states['r'], states['dt']
    v_i = fc.ecef2eciv(r, np.zeros_like(r), dt)
    expected = np.cross([0.0, 0.0, fc.WGS84.omega_ie], fc.ecef2eci(r, dt))
    assert rel_err(v_i, expected) < 1e-12
    # ... and accelerates centripetally, omega x (omega x r).
    a_i = fc.ecef2ecia(r, np.zeros_like(r), np.zeros_like(r), dt)
    w = np.array([0.0, 0.0, fc.WGS84.omega_ie])
    assert rel_err(a_i, np.cross(w, np.cross(w, fc.ecef2eci(r, dt)))) < 1e-12


def test_eci_coincides_at_t0_and_turns_at_earth_rate():
    np.testing.assert_array_equal(fc.eci_dcm(0.0), np.eye(3))
    day = 2 * math.pi / fc.WGS84.omega_ie   # one sidereal rotation, s
    np.testing.assert_allclose(fc.eci_dcm(day), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(fc.eci_dcm(day / 4) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_dcms_are_proper_orthonormal(states):
    for c in (fc.eci_dcm(states['dt']), fc.ned_dcm(states['lat'], states['lon']),
              tracking_dcm_enu(states['lat'], states['lon'])):
        np.testing.assert_allclose(c @ np.swapaxes(c, -1, -2),
                                   np.broadcast_to(np.eye(3), c.shape), atol=1e-14)
        np.testing.assert_allclose(np.linalg.det(c), 1.0, atol=1e-14)
    # Both frames are right-handed: the relabelling is a proper rotation (180 deg about N+E).
    np.testing.assert_allclose(np.linalg.det(fc.C_NED_ENU), 1.0)


@pytest.mark.parametrize('origin', [(45.0, 45.0, 0.0), (89.9999999, -179.9999999, 100.0),
                                    (-90.0, 180.0, -10e3), (0.0, -180.0, 40000e3),
                                    (-33.9, 151.2, 58.0)])
def test_ned_round_trip_and_pymap3d(states, origin):
    lat0, lon0, h0 = math.radians(origin[0]), math.radians(origin[1]), origin[2]
    r = states['r']
    ned = fc.ecef2ned(r, lat0, lon0, h0)
    assert rel_err(fc.ned2ecef(ned, lat0, lon0, h0), r) < 1e-9
    ell = pymap3d.Ellipsoid.from_name('wgs84')
    n, e, d = pymap3d.ecef2ned(r[:, 0], r[:, 1], r[:, 2], lat0, lon0, h0, ell=ell, deg=False)
    np.testing.assert_allclose(ned, np.stack([n, e, d], axis=1), rtol=0, atol=1e-6)   # m
    v = states['v']
    n, e, d = pymap3d.ecef2nedv(v[:, 0], v[:, 1], v[:, 2], lat0, lon0, deg=False)
    np.testing.assert_allclose(fc.ecef2nedv(v, lat0, lon0), np.stack([n, e, d], axis=1),
                               rtol=0, atol=1e-9)   # m/s
    assert rel_err(fc.ned2ecefv(fc.ecef2nedv(v, lat0, lon0), lat0, lon0), v) < 1e-12


def test_local_level_ned_round_trip(states):
    # NED axes at each body's own position, as ned_mode local_level does.
    lat, lon, h = fc.ecef2geodetic(states['r'])
    keep = np.abs(lat) < math.radians(89.999)
    v, w = states['v'][keep], states['w'][keep]
    lat, lon, h = lat[keep], lon[keep], h[keep]
    v_n = fc.ecef2nedv(v, lat, lon)
    w_en = fc.transport_rate(v_n, lat, h)
    w_nb = fc.ecef2ned_rate(w, lat, lon, w_en)
    assert rel_err(fc.ned2ecef_rate(w_nb, lat, lon, w_en), w) < 1e-9
    c_b_n = fc.ecef2ned_attitude(states['c'][keep], lat, lon)
    np.testing.assert_allclose(fc.ned_dcm(lat, lon).transpose(0, 2, 1) @ c_b_n,
                               states['c'][keep], atol=1e-12)


def test_ned_origin_maps_to_zero_and_down_is_down():
    lat0, lon0 = math.radians(52.0), math.radians(-1.5)
    np.testing.assert_allclose(fc.ecef2ned(fc.geodetic2ecef(lat0, lon0, 250.0), lat0, lon0,
                                           250.0), 0.0, atol=1e-9)
    below = fc.ecef2ned(fc.geodetic2ecef(lat0, lon0, 150.0), lat0, lon0, 250.0)
    np.testing.assert_allclose(below, [0.0, 0.0, 100.0], atol=1e-8)   # m


def test_transport_rate_follows_the_meridian():
    # Travelling North at v along a meridian turns the NED frame about East at -v / (R_N + h).
    lat, h = math.radians(30.0), 1000.0
    r_n, _ = fc.radii_of_curvature(lat)
    w = fc.transport_rate([10.0, 0.0, 0.0], lat, h)
    np.testing.assert_allclose(w, [0.0, -10.0 / (r_n + h), 0.0], rtol=1e-15)


def test_enu_is_ned_reordered():
    v = np.random.default_rng(3).normal(size=(10, 3))
    np.testing.assert_array_equal(fc.ned2enu(v), np.stack([v[:, 1], v[:, 0], -v[:, 2]], 1))
    np.testing.assert_array_equal(fc.enu2ned(fc.ned2enu(v)), v)
    np.testing.assert_allclose(fc.ned2enu(v), v @ fc.C_NED_ENU.T, atol=0)


def test_tracking_frame_is_a_proper_rotation_pointing_b1_along_the_line_of_sight():
    phi = math.radians(30.0)    # zenith angle
    theta = math.radians(90.0)  # from West towards North: due North
    c = tracking_dcm_enu(phi, theta)
    np.testing.assert_allclose(c[:, 0], [0.0, math.sin(phi), math.cos(phi)], atol=1e-15)


def test_batch_equals_single(states):
    r, v, dt, lat, lon = (states[k][:20] for k in ('r', 'v', 'dt', 'lat', 'lon'))
    batch_i = fc.ecef2eciv(r, v, dt)
    batch_n = fc.ecef2nedv(v, lat, lon)
    for k in range(20):
        np.testing.assert_array_equal(batch_i[k], fc.ecef2eciv(r[k], v[k], dt[k]))
        np.testing.assert_allclose(batch_n[k], fc.ecef2nedv(v[k], lat[k], lon[k]),
                                   rtol=0, atol=1e-13)


def test_one_origin_broadcasts_over_a_batch(states):
    r = states['r'][:10]
    batch = fc.ecef2ned(r, 0.3, 0.2, 10.0)
    np.testing.assert_allclose(batch[4], fc.ecef2ned(r[4], 0.3, 0.2, 10.0), atol=1e-9)


def test_elapsed_seconds_keeps_nanoseconds_on_unix_stamps():
    t0_sec, t0_ns = fc.split_seconds(1_700_000_000.25)
    assert (t0_sec, t0_ns) == (1_700_000_000, 250_000_000)
    dt = fc.elapsed_seconds(1_700_000_000, 250_000_123, t0_sec, t0_ns)
    assert dt == pytest.approx(123e-9, abs=1e-15)
    # A float of the stamp itself would lose it: 1.7e9 s has a resolution of 0.24 us.
    assert (1_700_000_000 + 250_000_123e-9) - 1_700_000_000.25 != pytest.approx(123e-9,
                                                                                abs=1e-9)
    secs = np.array([2 ** 31 - 1, 2 ** 31, 4_102_444_800])   # 2038 and the year 2100
    dts = fc.elapsed_seconds(secs, np.array([999_999_999, 1, 500]), 2 ** 31, 0)
    np.testing.assert_allclose(dts, [-1e-9, 1e-9, 4_102_444_800 - 2 ** 31 + 5e-7],
                               rtol=0, atol=1e-9)


def test_elapsed_seconds_refuses_floats():
    with pytest.raises(ValueError, match='integers'):
        fc.elapsed_seconds(1.5, 0)


@pytest.mark.parametrize('call, message', [
    (lambda: fc.ecef2eci([1.0, 2.0, np.nan], 0.0), 'finite'),
    (lambda: fc.ecef2eci(np.zeros((4, 3)), np.zeros(5)), 'disagree'),
    (lambda: fc.ecef2eciv(np.zeros((4, 3)), np.zeros((3, 3)), 0.0), 'disagree'),
    (lambda: fc.ecef2eci_rate(np.zeros(4), 0.0), 'shape'),
    (lambda: fc.eci_dcm(np.zeros((2, 2))), 'shape'),
    (lambda: fc.ned_dcm(2.0, 0.0), 'lat'),
    (lambda: fc.ecef2ned([7e6, 0, 0], 0.0, np.inf, 0.0), 'finite'),
    (lambda: fc.transport_rate([1.0, 1.0, 0.0], math.pi / 2, 0.0), 'poles'),
    (lambda: fc.ecef2ned_attitude(np.eye(3)[None].repeat(2, 0), np.zeros(3), np.zeros(3)),
     'disagree'),
    (lambda: tracking2enu(np.ones(3), np.ones(2), np.ones(2)), 'disagree'),
    (lambda: fc.split_seconds(float('nan')), 'finite'),
])
def test_frames_refuse(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_random_geodetic_helper_reaches_the_edges():
    lat, lon, h = random_geodetic(np.random.default_rng(1), 600)
    assert np.abs(lat).max() == math.pi / 2
    assert np.abs(lon).max() == math.pi
    assert h.min() < 0 and h.max() > 1e7


def test_whole_state_in_one_pass_equals_the_five_conversions():
    rng = np.random.default_rng(21)
    n = 1000
    r = fc.geodetic2ecef(rng.uniform(-1.5, 1.5, n), rng.uniform(-3, 3, n), rng.uniform(0, 1e5, n))
    v, a, w = (rng.normal(size=(n, 3)) * s for s in (100.0, 10.0, 0.1))
    c = fc.euler2dcm(*rng.uniform(-3, 3, (3, n)))
    dt = rng.uniform(-1e5, 1e5, n)
    got = fc.ecef2eci_kinematics(r, v, a, w, c, dt)
    want = (fc.ecef2eci(r, dt), fc.ecef2eciv(r, v, dt), fc.ecef2ecia(r, v, a, dt),
            fc.ecef2eci_rate(w, dt), fc.ecef2eci_attitude(c, dt))
    for g, e in zip(got, want):
        np.testing.assert_array_equal(g, e)   # the same kernels, the same bits
    one = fc.ecef2eci_kinematics(r[0], v[0], a[0], w[0], c[0], dt[0])
    assert one[0].shape == (3,) and one[4].shape == (3, 3)
    np.testing.assert_array_equal(one[1], got[1][0])


@pytest.mark.parametrize('bad', ['r', 'dt', 'c'])
def test_a_non_finite_state_in_a_batch_is_refused_by_name(bad):
    n = 50
    args = {'r': np.full((n, 3), 7e6), 'v': np.zeros((n, 3)), 'a': np.zeros((n, 3)),
            'w': np.zeros((n, 3)), 'c': np.tile(np.eye(3), (n, 1, 1)), 'dt': np.zeros(n)}
    args[bad][17] = np.nan
    name = {'r': 'r_eb_e', 'dt': 'dt', 'c': 'c_b_e'}[bad]
    with pytest.raises(ValueError, match=f'{name} must be finite'):
        fc.ecef2eci_kinematics(*(args[k] for k in ('r', 'v', 'a', 'w', 'c', 'dt')))
    if bad != 'c':
        with pytest.raises(ValueError, match=f'{name} must be finite'):
            fc.ecef2eci(args['r'], args['dt'])
    if bad == 'r':
        with pytest.raises(ValueError, match='r_eb_e must be finite'):
            fc.ecef2ned(args['r'], 0.5, 0.5, 0.0)
        with pytest.raises(ValueError, match='r_eb_e must be finite'):
            fc.ecef2geodetic(args['r'])


def test_motion_fields_broadcast_each_on_its_own():
    # A batched C with a single omega_ie^e, and the reverse: each field's leading axis is
    # its own (a shared one read past the single field's end).
    c = fc.eci_dcm(np.array([0.0, 10.0, 20.0, 30.0]))
    w = np.array([0.0, 0.0, 7.292115e-5])
    one = fc.FrameMotion(c=c, c_dot=np.zeros((4, 3, 3)), c_ddot=np.zeros((4, 3, 3)), w_ie_e=w)
    got = fc.ecef2eci_rate(np.zeros(3), one)
    np.testing.assert_allclose(got, np.einsum('nij,j->ni', c, w), rtol=0, atol=1e-20)
    many = fc.FrameMotion(c=np.eye(3), c_dot=np.zeros((3, 3)), c_ddot=np.zeros((3, 3)),
                          w_ie_e=np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]))
    np.testing.assert_array_equal(fc.ecef2eci_rate(np.zeros(3), many),
                                  [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])


def test_a_dt_and_its_groves_motion_are_the_same_frame(states):
    # Either way the core runs the same kernels on the same C_e^i, C', C'': the same bits.
    r, v, a, w, c, dt = (states[k][:500] for k in ('r', 'v', 'a', 'w', 'c', 'dt'))
    m = fc.groves_motion(dt)
    np.testing.assert_array_equal(m.c, fc.eci_dcm(dt))
    om = fc.skew([0.0, 0.0, fc.WGS84.omega_ie])
    np.testing.assert_allclose(m.omega(), np.broadcast_to(om, (500, 3, 3)), rtol=0,
                               atol=1e-19)   # rad/s, a few ulp of omega_ie

    def there_and_back(t):
        r_i, v_i, a_i, w_i, c_i = fc.ecef2eci_kinematics(r, v, a, w, c, t)
        return (r_i, v_i, a_i, w_i, c_i, fc.eci2ecef(r_i, t), fc.eci2ecefv(r_i, v_i, t),
                fc.eci2ecefa(r_i, v_i, a_i, t), fc.eci2ecef_rate(w_i, t),
                fc.eci2ecef_attitude(c_i, t))

    for got, want in zip(there_and_back(m), there_and_back(dt)):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(fc.ecef2eci(r, 5.0, 1e-4),
                                  fc.ecef2eci(r, fc.groves_motion(5.0, 1e-4)))


@pytest.mark.parametrize('call, message', [
    (lambda m: fc.ecef2eci(np.zeros(3), m, fc.WGS84.omega_ie), 'omega_ie'),
    (lambda m: fc.ecef2eci_kinematics(*np.zeros((4, 3)), np.eye(3), m, 1e-4), 'omega_ie'),
    (lambda m: fc.ecef2eciv([7e6, 0, 0], [np.inf, 0, 0], m), 'v_eb_e must be finite'),
    (lambda m: fc.eci2ecef_attitude(np.full((3, 3), np.nan), m), 'c_b_i must be finite'),
    (lambda m: fc.ecef2eci(np.zeros((3, 3)), fc.groves_motion(np.zeros(2))), 'disagree'),
    (lambda m: fc.ecef2eci_kinematics(*np.zeros((4, 2, 3)), np.eye(3)[None].repeat(3, 0), m),
     'disagree'),
    (lambda m: fc.FrameMotion(m.c[:2], m.c_dot, m.c_ddot, m.w_ie_e), 'shape'),
    (lambda m: fc.FrameMotion(m.c, m.c_dot, m.c_ddot, np.full(3, np.nan)), 'w_ie_e must be'),
    (lambda m: fc.FrameMotion(m.c[None].repeat(2, 0), m.c_dot, m.c_ddot,
                              np.zeros((3, 3))), 'disagree'),
])
def test_a_frame_motion_is_refused_with_what_it_does_not_fit(call, message):
    with pytest.raises(ValueError, match=message):
        call(fc.groves_motion(10.0))


def test_ned_displacement_refuses_an_origin_of_the_wrong_shape():
    with pytest.raises(ValueError, match='one point'):
        fc.frames.ned_displacement(np.zeros((5, 3)), np.zeros((2, 3)), np.eye(3))
