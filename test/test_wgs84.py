"""WGS-84 model: constants, radii, geodetic <-> ECEF, against pymap3d and round trips."""

from __future__ import annotations

import math

from helpers import geodetic_error_m, random_geodetic
import numpy as np
import pymap3d
import pytest

import frame_converter as fc

RNG_SEED = 20261213


def test_constants_are_wgs84():
    assert fc.WGS84.R0 == 6378137.0
    assert fc.WGS84.e == 0.0818191908425
    assert fc.WGS84.omega_ie == 7.292115e-5
    # The polar radius and flattening that follow from R0 and e (WGS-84: b = 6356752.3142 m,
    # 1/f = 298.257223563).
    assert fc.WGS84.R_P == pytest.approx(6356752.3142, abs=1e-4)   # m
    assert 1.0 / fc.WGS84.flattening == pytest.approx(298.257223563, abs=1e-6)


def test_radii_at_equator_and_pole():
    r_n, r_e = fc.radii_of_curvature(np.array([0.0, math.pi / 2]))
    a, e2 = fc.WGS84.R0, fc.WGS84.e2
    np.testing.assert_allclose(r_e, [a, a / math.sqrt(1 - e2)], rtol=1e-15)
    np.testing.assert_allclose(r_n, [a * (1 - e2), a / math.sqrt(1 - e2)], rtol=1e-15)


def test_geodetic_round_trip_to_a_micrometre_everywhere():
    rng = np.random.default_rng(RNG_SEED)
    lat, lon, h = random_geodetic(rng, 200_000)
    lat2, lon2, h2 = fc.ecef2geodetic(fc.geodetic2ecef(lat, lon, h))
    err = geodetic_error_m(lat2, lon2, h2, lat, lon, h)
    assert err.max() < 1e-6   # m


@pytest.mark.parametrize('h', [-10e3, 0.0, 1e3, 20200e3, 35786e3, 40000e3])   # m
@pytest.mark.parametrize('lat_deg', [-90.0, -90.0 + 1e-9, -45.0, 0.0, 1e-9, 60.0, 90.0])
@pytest.mark.parametrize('lon_deg', [-180.0, -179.999999999, 0.0, 179.999999999, 180.0])
def test_geodetic_round_trip_at_the_edges(lat_deg, lon_deg, h):
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat2, lon2, h2 = fc.ecef2geodetic(fc.geodetic2ecef(lat, lon, h))
    assert geodetic_error_m(lat2, lon2, h2, lat, lon, h) < 1e-6   # m


def test_geodetic_relative_round_trip_1e_9():
    rng = np.random.default_rng(RNG_SEED + 1)
    lat, lon, h = random_geodetic(rng, 50_000)
    r = fc.geodetic2ecef(lat, lon, h)
    r2 = fc.geodetic2ecef(*fc.ecef2geodetic(r))
    rel = np.linalg.norm(r2 - r, axis=1) / np.linalg.norm(r, axis=1)
    assert rel.max() < 1e-9


def test_against_pymap3d():
    rng = np.random.default_rng(RNG_SEED + 2)
    lat, lon, h = random_geodetic(rng, 20_000)
    ell = pymap3d.Ellipsoid.from_name('wgs84')
    x, y, z = pymap3d.geodetic2ecef(lat, lon, h, ell=ell, deg=False)
    np.testing.assert_allclose(fc.geodetic2ecef(lat, lon, h), np.stack([x, y, z], axis=1),
                               rtol=0, atol=1e-6)   # m
    lat_p, lon_p, h_p = pymap3d.ecef2geodetic(x, y, z, ell=ell, deg=False)
    lat_f, lon_f, h_f = fc.ecef2geodetic(np.stack([x, y, z], axis=1))
    # Both invert the same forward map: compare each against the truth and each other.
    err_p = geodetic_error_m(lat_p, lon_p, h_p, lat, lon, h)
    err_f = geodetic_error_m(lat_f, lon_f, h_f, lat, lon, h)
    assert err_f.max() <= max(err_p.max(), 1e-6)   # m
    assert geodetic_error_m(lat_f, lon_f, h_f, lat_p, lon_p, h_p).max() < 1e-3 + err_p.max()


def test_batch_equals_single():
    rng = np.random.default_rng(RNG_SEED + 3)
    lat, lon, h = random_geodetic(rng, 30)
    batch = fc.geodetic2ecef(lat, lon, h)
    for i in range(30):
        np.testing.assert_array_equal(batch[i], fc.geodetic2ecef(lat[i], lon[i], h[i]))
        single = fc.ecef2geodetic(batch[i])
        np.testing.assert_allclose(list(single),
                                   [b[i] for b in fc.ecef2geodetic(batch)], rtol=0,
                                   atol=1e-15 * (1 + abs(h[i])))


@pytest.mark.parametrize('args, message', [
    ((float('nan'), 0.0, 0.0), 'finite'),
    ((0.0, float('inf'), 0.0), 'finite'),
    ((2.0, 0.0, 0.0), 'lat'),
    ((np.zeros(2), np.zeros(3), 0.0), 'disagree'),
    (([[0.0]], 0.0, 0.0), 'shape'),
    (('north', 0.0, 0.0), 'numeric'),
])
def test_geodetic2ecef_refuses(args, message):
    with pytest.raises(ValueError, match=message):
        fc.geodetic2ecef(*args)


@pytest.mark.parametrize('r, message', [
    ([0.0, 0.0, 0.0], 'centre'),
    ([1e3, -2e3, 5e4], 'centre'),
    ([1.0, 2.0], 'shape'),
    ([np.nan, 0.0, 7e6], 'finite'),
])
def test_ecef2geodetic_refuses(r, message):
    with pytest.raises(ValueError, match=message):
        fc.ecef2geodetic(r)
