"""GCRS (IAU 2006/2000A through ERFA): against astropy, round trips, the equinox route.

astropy is a test-only reference, kept offline: its Earth orientation table is replaced by
one holding the same dUT1 and polar motion the core is given, so no IERS file is read or
downloaded and both sides use the same parameters.
"""

from __future__ import annotations

import math
import warnings

from astropy import units as u
from astropy.coordinates import CartesianDifferential, CartesianRepresentation, GCRS, ITRS
from astropy.time import Time
from astropy.utils import iers
import erfa
import numpy as np
import pytest

import frame_converter as fc
from frame_converter.converter import Settings
from frame_converter.gcrs import cip_xys, celestial_to_terrestrial_equinox, EarthOrientation, \
    ERA_RATE, gcrs_motion, utc_julian_date

iers.conf.auto_download = False
UNIX_1980, UNIX_2050 = 315532800, 2524608000
EOP = EarthOrientation(dut1=-0.4123, xp=0.1234, yp=0.3456)


def fixed_eop_table(eop: EarthOrientation) -> iers.IERS:
    mjd = np.arange(40000.0, 80001.0, 1000.0)
    table = iers.IERS()
    table['MJD'] = mjd * u.d
    table['UT1_UTC'] = np.full(mjd.shape, eop.dut1) * u.s
    table['PM_x'] = np.full(mjd.shape, eop.xp) * u.arcsec
    table['PM_y'] = np.full(mjd.shape, eop.yp) * u.arcsec
    return table


def astropy_itrs_to_gcrs(sec, ns, r, v, eop):
    with iers.earth_orientation_table.set(fixed_eop_table(eop)), warnings.catch_warnings():
        warnings.simplefilter('ignore', erfa.ErfaWarning)
        t = Time(sec.astype(float), ns * 1e-9, format='unix', scale='utc')
        itrs = ITRS(CartesianRepresentation(r.T * u.m,
                                            differentials=CartesianDifferential(v.T * u.m / u.s)),
                    obstime=t)
        g = itrs.transform_to(GCRS(obstime=t))
        return g.cartesian.xyz.to_value(u.m).T, g.velocity.d_xyz.to_value(u.m / u.s).T


def random_states(rng, n, r_min, r_max):
    sec = rng.integers(UNIX_1980, UNIX_2050, n)
    ns = rng.integers(0, 10 ** 9, n)
    r = rng.normal(size=(n, 3))
    r *= rng.uniform(r_min, r_max, (n, 1)) / np.linalg.norm(r, axis=1, keepdims=True)
    v = rng.normal(scale=3000.0, size=(n, 3))
    return sec, ns, r, v


# Vehicles and low orbits to 10,000 km: 1e-6 m/s. Beyond, to geostationary distance, astropy
# itself is the limit: it differentiates positions over +-0.5 s, |omega x r| (omega 0.5 s)^2
# / 6 = 7e-7 m/s at 42,000 km, plus the rounding of its dates; our derivative is analytic.
@pytest.mark.parametrize('seed, eop, r_min, r_max, v_tol', [
    (1, EarthOrientation(), 6.3e6, 1.0e7, 1e-6),
    (2, EOP, 6.3e6, 1.0e7, 1e-6),
    (3, EarthOrientation(0.9, -0.5, 0.6), 6.3e6, 1.0e7, 1e-6),
    (4, EOP, 1.0e7, 4.3e7, 4e-6),
])
def test_against_astropy(seed, eop, r_min, r_max, v_tol):
    rng = np.random.default_rng(seed)
    sec, ns, r, v = random_states(rng, 300, r_min, r_max)
    pos, vel = astropy_itrs_to_gcrs(sec, ns, r, v, eop)
    motion = gcrs_motion(sec, ns, eop)
    assert np.abs(fc.ecef2eci(r, motion) - pos).max() < 1e-3         # m
    assert np.abs(fc.ecef2eciv(r, v, motion) - vel).max() < v_tol   # m/s


def test_cio_and_equinox_routes_agree():
    rng = np.random.default_rng(9)
    sec, ns, r, _ = random_states(rng, 500, 6.3e6, 4.3e7)
    motion = gcrs_motion(sec, ns, EOP)
    c2t = celestial_to_terrestrial_equinox(sec, ns, EOP)
    r_equinox = np.einsum('nji,nj->ni', c2t, r)   # C^T r
    assert np.abs(fc.ecef2eci(r, motion) - r_equinox).max() < 1e-3   # m


def test_round_trips():
    rng = np.random.default_rng(10)
    sec, ns, r, v = random_states(rng, 400, 6.3e6, 4.3e7)
    a = rng.normal(scale=10.0, size=r.shape)
    w = rng.normal(scale=0.1, size=r.shape)
    q = rng.normal(size=(400, 4))
    c = fc.quat2dcm(q / np.linalg.norm(q, axis=1, keepdims=True))
    m = gcrs_motion(sec, ns, EOP)
    r_i, v_i = fc.ecef2eci(r, m), fc.ecef2eciv(r, v, m)
    assert rel(fc.eci2ecef(r_i, m), r) < 1e-15
    assert np.abs(fc.eci2ecefv(r_i, v_i, m) - v).max() < 1e-9   # m/s
    assert np.abs(fc.eci2ecefa(r_i, v_i, fc.ecef2ecia(r, v, a, m), m) - a).max() < 1e-9
    assert np.abs(fc.eci2ecef_rate(fc.ecef2eci_rate(w, m), m) - w).max() < 1e-15
    np.testing.assert_allclose(fc.eci2ecef_attitude(fc.ecef2eci_attitude(c, m), m), c,
                               atol=1e-14)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float((np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)).max())


@pytest.mark.parametrize('r_min, r_max', [(6.3e6, 7e6), (2e7, 4.3e7)])
def test_round_trip_gcrs_itrs_gcrs(r_min, r_max):
    # 1e-9 m is one ulp of a coordinate at 7,000 km: the round trip is held to a few ulp,
    # 1e-15 relative, which is 7e-9 m there and 4e-8 m at geostationary distance.
    rng = np.random.default_rng(11)
    sec, ns, r, _ = random_states(rng, 400, r_min, r_max)
    m = gcrs_motion(sec, ns, EOP)
    r_i = fc.ecef2eci(r, m)
    assert rel(fc.ecef2eci(fc.eci2ecef(r_i, m), m), r_i) < 1e-15


def test_matrices_are_rotations_and_the_earth_turns_at_the_era_rate():
    rng = np.random.default_rng(12)
    sec, ns, _, _ = random_states(rng, 200, 7e6, 7e6)
    m = gcrs_motion(sec, ns, EOP)
    np.testing.assert_allclose(m.c @ np.swapaxes(m.c, 1, 2), np.broadcast_to(np.eye(3),
                                                                             m.c.shape),
                               atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(m.c), 1.0, atol=1e-15)
    # |omega_ie| is the ERA rate plus precession-nutation (1e-11 rad/s); nearly along z.
    assert np.abs(np.linalg.norm(m.w_ie_e, axis=1) - ERA_RATE).max() < 1e-10
    assert np.abs(m.w_ie_e[:, :2]).max() < 1e-9
    # And omega() is skew: C_i^e C_e^i' = [omega x].
    om = m.omega()
    np.testing.assert_allclose(om, -np.swapaxes(om, 1, 2), atol=1e-16)   # rad/s


def test_stationary_point_accelerates_centripetally():
    sec, ns = np.array([1_700_000_000]), np.array([0])
    r = fc.geodetic2ecef(0.3, 1.0, 0.0)[None]
    m = gcrs_motion(sec, ns, EOP)
    a = fc.ecef2ecia(r, np.zeros_like(r), np.zeros_like(r), m)
    expected = fc.ecef2eci(np.cross(m.w_ie_e, np.cross(m.w_ie_e, r)), m)
    # Beyond the centripetal term only the precession-nutation rate enters, as
    # 2 omega Q' r, about 1e-8 m/s^2 at the surface.
    np.testing.assert_allclose(a, expected, rtol=0, atol=2e-8)   # m/s^2


def test_long_batch_interpolation_matches_one_at_a_time():
    rng = np.random.default_rng(13)
    sec = 1_700_000_000 + np.sort(rng.integers(0, 3 * 86400, 5000))
    ns = rng.integers(0, 10 ** 9, 5000)
    r = fc.geodetic2ecef(0.5, 0.5, 3.6e7)
    batch = gcrs_motion(sec, ns, EOP)
    assert batch.c.shape == (5000, 3, 3)
    for k in (0, 1234, 4999):
        single = gcrs_motion(sec[k:k + 1], ns[k:k + 1], EOP, exact=True)   # the full series
        # 3.6e-15 rad of interpolation error is 1.5e-7 m at geostationary distance.
        np.testing.assert_allclose(batch.c[k] @ r, single.c[0] @ r, atol=1e-6)   # m
        np.testing.assert_allclose(batch.c_dot[k] @ r, single.c_dot[0] @ r, atol=1e-9)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_cached_grid_is_within_1e_12_rad_of_the_series(seed):
    # One stamp at a time, as the node converts: X, Y, s from the grid against the full
    # IAU 2006/2000A series at random instants over two centuries.
    rng = np.random.default_rng(seed)
    days = rng.uniform(-36525.0, 36525.0, 200)
    for d in days:
        grid = np.array(cip_xys(np.array([2451545.0]), np.array([d])))
        series = np.array(erfa.xys06a(2451545.0, d))
        np.testing.assert_allclose(grid[:, 0], series, rtol=0, atol=1e-12)   # rad


def test_one_stamp_motion_matches_the_series():
    single = gcrs_motion(1_700_000_123, 456_000_000, EOP)
    exact = gcrs_motion(1_700_000_123, 456_000_000, EOP, exact=True)
    for a, b in ((single.c, exact.c), (single.c_dot, exact.c_dot), (single.w_ie_e, exact.w_ie_e)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())


def test_stream_of_stamps_from_minute_nodes_is_within_1e_12_rad():
    # The node's per-message path (minute nodes) against gcrs_motion at each stamp, over stamps
    # that cross minute boundaries, at the start, middle and end of minutes.
    motion = Settings(eci_model='gcrs', outputs=('eci',), dut1=EOP.dut1,
                      polar_motion_x=EOP.xp, polar_motion_y=EOP.yp).motion
    rng = np.random.default_rng(3)
    secs = 1_767_270_000 + np.sort(rng.integers(0, 600, 40))
    for sec, ns in zip(secs.tolist(), rng.integers(0, 10 ** 9, 40).tolist()):
        packed = motion.packed(sec, ns)
        exact = gcrs_motion(sec, ns, EOP)
        np.testing.assert_allclose(packed[:9], exact.c.ravel(), rtol=0, atol=1e-12)   # rad
        # Rates to 1e-17 /s (4e-10 m/s at geostationary distance): the rounding of Q'' from
        # a second difference over 60 s (1e-16 / 3600 s^2) times dt is 2e-18 /s.
        np.testing.assert_allclose(packed[9:18], exact.c_dot.ravel(), rtol=0, atol=1e-17)
        np.testing.assert_allclose(packed[18:27], exact.c_ddot.ravel(), rtol=0,
                                   atol=1e-20)   # /s^2: 4e-13 m/s^2 at geostationary distance
        np.testing.assert_allclose(packed[27:], exact.w_ie_e, rtol=0, atol=1e-17)   # rad/s


def test_leap_seconds_as_erfa_has_them():
    # 2016-12-31T23:59:60 was a leap second: one Unix second apart, two in TT.
    before = utc_julian_date(np.array([1483228799]), np.array([0]))   # 23:59:59
    after = utc_julian_date(np.array([1483228800]), np.array([0]))    # 00:00:00
    tt_before = erfa.taitt(*erfa.utctai(*before))
    tt_after = erfa.taitt(*erfa.utctai(*after))
    elapsed = ((tt_after[0] - tt_before[0]) + (tt_after[1] - tt_before[1])) * 86400.0
    assert elapsed[0] == pytest.approx(2.0, abs=1e-6)   # s


@pytest.mark.parametrize('kwargs, message', [
    ({'dut1': math.nan}, 'finite'), ({'dut1': 1.5}, 'dut1'), ({'xp': 3.0}, 'polar'),
])
def test_earth_orientation_refuses(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EarthOrientation(**kwargs)


def test_stamps_must_be_integers():
    with pytest.raises(ValueError, match='integers'):
        utc_julian_date(np.array([1.5]), np.array([0]))
