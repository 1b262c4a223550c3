"""The gravity model against WGS-84's published and exact normal gravity; NED vs ECEF; API.

The reference is the exact normal gravity of WGS-84, the gradient of the Somigliana-Pizzetti
normal potential U (gravitation of the level ellipsoid plus the centrifugal potential), in
closed form in ellipsoidal coordinates (u, beta, lambda): NIMA TR8350.2 (2000) eqs 4-1..4-6,
its beta component derived here from U (written out below), checked against a numerical
gradient of U.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import frame_converter as fc
from frame_converter import _core
from frame_converter.gravity import gravity_ecef, gravity_ned, normal_gravity

RNG_SEED = 20261219
W = fc.WGS84
A = W.R0
B = W.R_P
E = math.sqrt(A * A - B * B)            # linear eccentricity, m
GM = W.mu
OMEGA = W.omega_ie

# The published WGS-84 normal gravity on the ellipsoid (NIMA TR8350.2 table 3.4), m/s^2.
GAMMA_EQUATOR = 9.7803253359
GAMMA_POLE = 9.8321849378


# --- the exact normal field (the independent reference) -------------------------------------

def _ellipsoidal(r):
    # (u, beta, lambda) of ECEF points r (N, 3), TR8350.2 eqs 4-1, 4-2.
    x, y, z = r[:, 0], r[:, 1], r[:, 2]
    p2 = x * x + y * y
    d = p2 + z * z - E * E
    u = np.sqrt(0.5 * d * (1.0 + np.sqrt(1.0 + 4.0 * E * E * z * z / (d * d))))
    beta = np.arctan2(z * np.sqrt(u * u + E * E), u * np.sqrt(p2))
    return u, beta, np.arctan2(y, x)


def _q(u):
    # q(u) of the normal potential: 1/2 [(1 + 3 u^2/E^2) atan(E/u) - 3 u/E] (TR8350.2 eq. 4-4).
    return 0.5 * ((1.0 + 3.0 * u * u / (E * E)) * np.arctan(E / u) - 3.0 * u / E)


Q0 = _q(B)


def normal_potential(r):
    """U = GM/E atan(E/u) + w^2 a^2 q / (2 q0) (sin^2 b - 1/3) + w^2 (u^2 + E^2) cos^2 b / 2."""
    u, beta, _ = _ellipsoidal(r)
    return (GM / E * np.arctan(E / u)
            + 0.5 * OMEGA ** 2 * A * A * _q(u) / Q0 * (np.sin(beta) ** 2 - 1.0 / 3.0)
            + 0.5 * OMEGA ** 2 * (u * u + E * E) * np.cos(beta) ** 2)


def exact_gravity_ecef(r):
    """Return grad U, the exact normal gravity (m/s^2) at r (N, 3): TR8350.2 eqs 4-1..4-6.

    gamma_u = (1/w) dU/du and gamma_beta = (1/(w sqrt(u^2 + E^2))) dU/dbeta, the latter
    (1/w) [w^2 a^2 q / (sqrt(u^2 + E^2) q0) - w^2 sqrt(u^2 + E^2)] sin b cos b from U above;
    then the unit vectors of u and beta in ECEF axes (eq. 4-6).
    """
    u, beta, lam = _ellipsoidal(r)
    s_u = np.sqrt(u * u + E * E)
    sb, cb, sl, cl = np.sin(beta), np.cos(beta), np.sin(lam), np.cos(lam)
    w = np.sqrt((u * u + E * E * sb * sb) / (u * u + E * E))
    q_dash = 3.0 * (1.0 + u * u / (E * E)) * (1.0 - u / E * np.arctan(E / u)) - 1.0
    g_u = -(GM / (u * u + E * E)
            + OMEGA ** 2 * A * A * E * q_dash / ((u * u + E * E) * Q0) * (0.5 * sb * sb - 1 / 6)
            - OMEGA ** 2 * u * cb * cb) / w
    g_b = (OMEGA ** 2 * A * A * _q(u) / (s_u * Q0) - OMEGA ** 2 * s_u) * sb * cb / w
    return np.stack([u * cb * cl / (w * s_u) * g_u - sb * cl / w * g_b,
                     u * cb * sl / (w * s_u) * g_u - sb * sl / w * g_b,
                     sb / w * g_u + u * cb / (w * s_u) * g_b], axis=-1)


def j2_gravity_ecef(r):
    """Groves' other candidate: J2 gravitation (eq. 2.142) plus the centrifugal term (2.144)."""
    x, y, z = r[:, 0], r[:, 1], r[:, 2]
    mag = np.linalg.norm(r, axis=1)
    zr = 5.0 * (z / mag) ** 2
    k = 1.5 * W.J2 * A * A / mag ** 2
    gamma = -(GM / mag ** 3)[:, None] * np.stack(
        [(1.0 + k * (1.0 - zr)) * x, (1.0 + k * (1.0 - zr)) * y, (1.0 + k * (3.0 - zr)) * z],
        axis=-1)
    return gamma + OMEGA ** 2 * np.stack([x, y, 0.0 * z], axis=-1)


def to_ned(lat, lon, g_e):
    return np.einsum('nij,nj->ni', fc.ned_dcm(lat, lon), g_e)


def grid(n_lat=721, n_h=85):
    # Latitude -90..90 deg every 0.25 deg, height -1..20 km every 250 m, longitude varied.
    lat, h = np.meshgrid(np.radians(np.linspace(-90.0, 90.0, n_lat)),
                         np.linspace(-1e3, 20e3, n_h), indexing='ij')
    lat, h = lat.ravel(), h.ravel()
    lon = np.linspace(-math.pi, math.pi, lat.size)
    return lat, lon, h


def errors(g, g_ref):
    """Vector (m/s^2), magnitude (m/s^2) and direction (rad) errors per point."""
    n, n_ref = np.linalg.norm(g, axis=1), np.linalg.norm(g_ref, axis=1)
    angle = np.arcsin(np.minimum(np.linalg.norm(np.cross(g, g_ref), axis=1) / (n * n_ref), 1.0))
    return np.linalg.norm(g - g_ref, axis=1), np.abs(n - n_ref), angle


# --- the reference itself --------------------------------------------------------------------

def test_reference_is_the_gradient_of_the_normal_potential():
    lat, lon, h = grid(37, 8)
    r = fc.geodetic2ecef(lat, lon, h)
    step = 100.0    # m: central differences, truncation ~1e-9 m/s^2
    fd = np.stack([(normal_potential(r + step * e) - normal_potential(r - step * e))
                   / (2 * step) for e in np.eye(3)], axis=-1)
    # 1e-7 m/s^2: U's q(u) cancels to 4e-15 of 37 (6e-6 m^2/s^2 in U), over 2 x 100 m.
    np.testing.assert_allclose(exact_gravity_ecef(r), fd, rtol=0, atol=1e-7)


@pytest.mark.parametrize(('lat_deg', 'published'), [
    (0.0, GAMMA_EQUATOR), (90.0, GAMMA_POLE), (-90.0, GAMMA_POLE)])
def test_reference_gives_the_published_values(lat_deg, published):
    r = fc.geodetic2ecef(np.radians([lat_deg]), np.array([0.3]), np.array([0.0]))
    # 1e-10 m/s^2: the published values' last digit.
    assert np.linalg.norm(exact_gravity_ecef(r)) == pytest.approx(published, abs=1e-10)


def test_exact_normal_gravity_is_along_the_normal_on_the_ellipsoid_only():
    lat, lon, _ = grid(181, 1)
    # On the ellipsoid (an equipotential of the normal field) the horizontal components are
    # rounding (1e-12 m/s^2); 1 km below it the north one is not (8e-9 h sin 2L, eq. 2.140).
    surface = to_ned(lat, lon, exact_gravity_ecef(fc.geodetic2ecef(lat, lon, 0.0 * lat)))
    below = to_ned(lat, lon, exact_gravity_ecef(fc.geodetic2ecef(lat, lon, 0.0 * lat - 1e3)))
    assert np.abs(surface[:, :2]).max() < 1e-12     # m/s^2
    assert np.abs(below[:, 0]).max() > 5e-6         # m/s^2
    assert np.abs(below[:, 1]).max() < 1e-12        # m/s^2: never an east component


# --- the model ---------------------------------------------------------------------------------

@pytest.mark.parametrize(('lat', 'published'), [
    (0.0, GAMMA_EQUATOR), (math.pi / 2, GAMMA_POLE), (-math.pi / 2, GAMMA_POLE)])
def test_published_normal_gravity_on_the_ellipsoid(lat, published):
    # 1e-10 m/s^2: the published values' last digit (eq. 2.134 with TR8350.2's k).
    assert normal_gravity(lat, 0.0) == pytest.approx(published, abs=1e-10)
    np.testing.assert_allclose(gravity_ned(lat, 0.0), [0.0, 0.0, published], rtol=0, atol=1e-10)


def test_model_against_the_exact_normal_gravity():
    lat, lon, h = grid()
    r = fc.geodetic2ecef(lat, lon, h)
    g_ref = exact_gravity_ecef(r)
    vector, magnitude, direction = errors(gravity_ecef(r), g_ref)
    # The model's measured error over -90..90 deg x -1..20 km (the module docstring): the
    # height expansion's third order at 20 km (magnitude) and eq. 2.140's rounded
    # coefficient (direction).
    assert vector.max() < 1.6e-6        # m/s^2
    assert magnitude.max() < 1.5e-6     # m/s^2
    assert direction.max() < 1.0e-7     # rad
    # The NED vector is the same model: against the reference in NED axes.
    vector_n, _, _ = errors(gravity_ned(lat, h), to_ned(lat, lon, g_ref))
    assert vector_n.max() < 1.6e-6      # m/s^2


def test_model_is_better_than_j2_and_than_down_only():
    # The choice of the module docstring: J2 + centrifugal (eqs 2.142, 2.144) and the model
    # without its north component (eq. 2.140) each err by more than 1e-4 m/s^2 there.
    lat, lon, h = grid(181, 22)
    r = fc.geodetic2ecef(lat, lon, h)
    g_ref = exact_gravity_ecef(r)
    chosen = errors(gravity_ecef(r), g_ref)[0].max()
    j2 = errors(j2_gravity_ecef(r), g_ref)[0].max()
    down = gravity_ned(lat, h) * [0.0, 0.0, 1.0]
    down_only = errors(down, to_ned(lat, lon, g_ref))[0].max()
    assert chosen < 1.6e-6 and j2 > 1e-4 and down_only > 1e-4   # m/s^2


def test_ecef_is_ned_turned_by_ned_dcm():
    rng = np.random.default_rng(RNG_SEED)
    n = 20_000
    lat = rng.uniform(-math.pi / 2, math.pi / 2, n)
    lon = rng.uniform(-math.pi, math.pi, n)
    h = rng.uniform(-1e3, 20e3, n)
    g_e = gravity_ecef(fc.geodetic2ecef(lat, lon, h))
    # 1e-12 m/s^2: Bowring's latitude and height are good to 1e-13 rad and 1e-7 m there.
    np.testing.assert_allclose(to_ned(lat, lon, g_e), gravity_ned(lat, h), rtol=0, atol=1e-12)


@pytest.mark.parametrize('lat_deg', [-90.0, -45.0, 0.0, 30.0, 90.0])
def test_normal_gravity_is_the_magnitude(lat_deg):
    lat = math.radians(lat_deg)
    g = gravity_ned(lat, 12e3)
    assert normal_gravity(lat, 12e3) == pytest.approx(math.hypot(*g), rel=1e-15)


# --- batches and bad arguments ----------------------------------------------------------------

def test_shapes_and_broadcasting():
    lat = np.radians([-60.0, 0.0, 45.0])
    h = np.array([-500.0, 0.0, 15e3])
    assert gravity_ned(0.5, 10.0).shape == (3,)
    assert np.ndim(normal_gravity(0.5, 10.0)) == 0
    each = np.array([gravity_ned(a, b) for a, b in zip(lat, h)])
    np.testing.assert_array_equal(gravity_ned(lat, h), each)
    np.testing.assert_array_equal(gravity_ned(lat, 100.0),
                                  [gravity_ned(a, 100.0) for a in lat])
    np.testing.assert_array_equal(gravity_ned(0.2, h), [gravity_ned(0.2, b) for b in h])
    np.testing.assert_array_equal(normal_gravity(lat, h), [normal_gravity(a, b)
                                                           for a, b in zip(lat, h)])
    r = fc.geodetic2ecef(lat, 0.1, h)
    assert gravity_ecef(r[0]).shape == (3,)
    np.testing.assert_array_equal(gravity_ecef(r), [gravity_ecef(x) for x in r])
    assert gravity_ecef(r[:1]).shape == (1, 3)
    assert gravity_ned(lat[:0], h[:0]).shape == (0, 3)


@pytest.mark.parametrize(('lat', 'h', 'match'), [
    (math.nan, 0.0, 'lat must be finite'),
    (0.1, math.inf, 'h must be finite'),
    (1.6, 0.0, 'lat must be within'),
    ([[0.1]], 0.0, 'lat must be a scalar'),
    ([0.1, 0.2], [1.0, 2.0, 3.0], 'disagree on N'),
    ('north', 0.0, 'lat must be numeric'),
])
def test_gravity_ned_refuses_bad_arguments(lat, h, match):
    with pytest.raises(ValueError, match=match):
        gravity_ned(lat, h)
    with pytest.raises(ValueError, match=match):
        normal_gravity(lat, h)


@pytest.mark.parametrize(('r', 'match'), [
    ([6378137.0, math.nan, 0.0], 'r_eb_e must be finite'),
    ([[6378137.0, 0.0, 0.0], [0.0, -math.inf, 0.0]], 'r_eb_e must be finite'),
    ([6378137.0, 0.0], 'shape'),
    (np.zeros((2, 2, 3)), 'shape'),
    ([0.0, 0.0, 0.0], 'within 100 km'),
    ([[6378137.0, 0.0, 0.0], [0.0, 0.0, 0.99 * _core.MIN_GEOCENTRIC_RADIUS]], 'within 100 km'),
])
def test_gravity_ecef_refuses_bad_arguments(r, match):
    with pytest.raises(ValueError, match=match):
        gravity_ecef(r)


def test_gravity_ecef_takes_points_just_outside_the_centre():
    r = np.array([0.0, 0.0, 1.01 * _core.MIN_GEOCENTRIC_RADIUS])
    assert np.all(np.isfinite(gravity_ecef(r)))
