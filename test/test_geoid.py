"""EGM96 geoid heights (frame_converter.geoid) against NGA's published test points.

NGA's EGM96 distribution (README of the EGM96 interpolation program INTPT.F, its
OUTINTPT.DAT) lists the geoid height at six points; the package's bicubic reading of the
5' grid must give each within 0.06 m. Beside them: the grid's nodes exactly, one turn of
longitude, the poles, the two conversions' round trip, and the refusals.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from frame_converter.geoid import ellipsoid2msl, geoid_height, GRID, msl2ellipsoid

# (latitude deg, longitude deg, N m), NGA's EGM96 test points (OUTINTPT.DAT).
NGA_POINTS = [(38.6281550, 269.7791550, -31.628), (-14.6212170, 305.0211140, -2.969),
              (46.8743190, 102.4487290, -43.575), (-23.6174460, 133.8747120, 15.871),
              (38.6254730, 359.9995000, 50.066), (-0.4667440, 0.0023000, 17.329)]
NGA_TOLERANCE = 0.06   # m, the issue's bound for the interpolation of the 5' grid


@pytest.mark.parametrize('lat, lon, want', NGA_POINTS)
def test_ngas_test_points(lat, lon, want):
    assert abs(float(geoid_height(math.radians(lat), math.radians(lon))) - want) \
        < NGA_TOLERANCE


def test_a_node_of_the_grid_is_its_value():
    with np.load(GRID) as data:
        cm = np.cumsum(np.cumsum(data['undulation_d2'].astype(np.int64), axis=0), axis=1)
        lat, lon = data['latitudes'], data['longitudes']
    rng = np.random.default_rng(7)
    i, j = rng.integers(1, len(lat) - 1, 50), rng.integers(0, len(lon) - 1, 50)
    got = geoid_height(np.radians(lat[i]), np.radians(lon[j]))
    np.testing.assert_allclose(got, cm[i, j] / 100.0, rtol=0, atol=1e-5)   # m (float32)


def test_one_turn_of_longitude_is_the_same_point_and_the_seam_is_continuous():
    lat = np.radians(np.linspace(-89.0, 89.0, 41))
    for lon in (-math.pi, -1.0, 0.0, 2.5):
        np.testing.assert_allclose(geoid_height(lat, lon), geoid_height(lat, lon + 2 * math.pi),
                                   rtol=0, atol=1e-9)   # m: the turn's rounding
    eps = 1e-9   # rad either side of the antimeridian
    np.testing.assert_allclose(geoid_height(lat, math.pi - eps), geoid_height(lat, -math.pi + eps),
                               rtol=0, atol=1e-6)


def test_at_the_poles_every_longitude_gives_the_same_height():
    lon = np.linspace(-math.pi, math.pi, 13)
    north, south = geoid_height(math.pi / 2, lon), geoid_height(-math.pi / 2, lon)
    assert np.ptp(north) < 1e-6 and np.ptp(south) < 1e-6
    # EGM96: 13.61 m at the North Pole, -29.53 m at the South Pole.
    assert abs(north[0] - 13.61) < 0.01 and abs(south[0] + 29.53) < 0.01


def test_msl_and_ellipsoid_heights_differ_by_the_geoid_and_round_trip():
    rng = np.random.default_rng(3)
    lat = np.arcsin(rng.uniform(-1.0, 1.0, 1000))
    lon = rng.uniform(-math.pi, math.pi, 1000)
    h = rng.uniform(-100.0, 9000.0, 1000)
    msl = ellipsoid2msl(lat, lon, h)
    np.testing.assert_allclose(h - msl, geoid_height(lat, lon), rtol=0, atol=1e-9)
    np.testing.assert_allclose(msl2ellipsoid(lat, lon, msl), h, rtol=0, atol=1e-9)
    assert -107.1 < geoid_height(lat, lon).min() and geoid_height(lat, lon).max() < 85.5


@pytest.mark.parametrize('lat, lon', [(1.6, 0.0), (-1.6, 0.0), (math.nan, 0.0),
                                      (0.0, math.inf)], ids=['north', 'south', 'nan', 'inf'])
def test_a_bad_latitude_or_longitude_is_refused(lat, lon):
    with pytest.raises(ValueError):
        geoid_height(lat, lon)


def test_batches_of_different_lengths_are_refused():
    with pytest.raises(ValueError):
        ellipsoid2msl(np.zeros(3), np.zeros(3), np.zeros(4))
