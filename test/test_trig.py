"""The compiled core's branch-free atan2 and sin/cos (_trig.pxd, fdlibm's) against libm's."""

from importlib import import_module

import numpy as np
import pytest

from frame_converter import _core

# Each build of the core that runs here (test_core_builds: the same bits where both do).
BUILDS = ['_core'] + (['_core_avx2'] if _core.has_avx2() else [])


@pytest.fixture(params=BUILDS)
def core(request):
    return import_module(f'frame_converter.{request.param}')


def ulps(a: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(a - ref) / np.spacing(np.abs(ref))


def test_atan2_is_within_one_ulp_of_libm_over_every_octant_and_scale(core):
    rng = np.random.default_rng(3)
    n = 200_000
    for scale in (1e-300, 1e-5, 1.0, 6.4e6, 1e300):
        y = rng.normal(size=n) * scale * np.exp(rng.uniform(-5, 5, n))
        x = rng.normal(size=n) * scale
        out = np.empty(n)
        core.trig_atan2(y, x, out)
        assert ulps(out, np.arctan2(y, x)).max() <= 1.0


def test_atan2_keeps_the_signed_zeros_and_the_axes(core):
    for y in (0.0, -0.0, 2.0, -2.0):
        for x in (0.0, -0.0, 3.0, -3.0):
            out = np.empty(1)
            core.trig_atan2(np.array([y]), np.array([x]), out)
            ref = np.arctan2(y, x)
            assert abs(out[0] - ref) <= np.spacing(abs(ref))
            assert np.signbit(out[0]) == np.signbit(ref)
    out = np.empty(2)
    core.trig_atan2(np.array([np.nan, 1.0]), np.array([1.0, np.inf]), out)
    assert np.isnan(out).all()


def test_sincos_is_within_one_ulp_of_libm_and_libm_beyond_its_range(core):
    rng = np.random.default_rng(4)
    for limit in (1.0, 100.0, 8.2e5, 1e9):
        x = rng.uniform(-limit, limit, 200_000)
        s, c = np.empty_like(x), np.empty_like(x)
        core.trig_sincos(x, s, c)
        assert np.abs(s - np.sin(x)).max() <= 1.2e-16
        assert np.abs(c - np.cos(x)).max() <= 1.2e-16
    x = np.array([0.0, -0.0, np.nan, np.inf])
    s, c = np.empty(4), np.empty(4)
    core.trig_sincos(x, s, c)
    assert s[0] == 0.0 and c[0] == 1.0 and np.signbit(s[1])
    assert np.isnan(s[2:]).all() and np.isnan(c[2:]).all()
