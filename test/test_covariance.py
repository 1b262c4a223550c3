"""Covariance rotation: R Sigma R^T, blockwise 6x6 in ROS row-major order, exact symmetry."""

from __future__ import annotations

import numpy as np
import pytest

import frame_converter as fc

RNG = np.random.default_rng(11)


def random_cov(n: int, k: int) -> np.ndarray:
    a = RNG.normal(size=(n, k, k))
    return a @ a.transpose(0, 2, 1) + 1e-3 * np.eye(k)


def random_rotations(n: int) -> np.ndarray:
    q = RNG.normal(size=(n, 4))
    return fc.quat2dcm(q / np.linalg.norm(q, axis=1, keepdims=True))


def test_rotate_covariance_3x3():
    r, c = random_rotations(500), random_cov(500, 3)
    out = fc.rotate_covariance(r, c)
    np.testing.assert_array_equal(out, out.transpose(0, 2, 1))   # exactly symmetric
    np.testing.assert_allclose(out, r @ c @ r.transpose(0, 2, 1), rtol=1e-13, atol=1e-13)
    # Rotation keeps eigenvalues (and so the trace).
    np.testing.assert_allclose(np.trace(out, axis1=1, axis2=2), np.trace(c, axis1=1, axis2=2),
                               rtol=1e-12)
    back = fc.rotate_covariance(r.transpose(0, 2, 1), out)
    np.testing.assert_allclose(back, c, rtol=1e-12, atol=1e-12)


def test_rotate_covariance6_row_major_blocks():
    r_l, r_a = random_rotations(1)[0], random_rotations(1)[0]
    cov = random_cov(1, 6)[0]
    flat = fc.rotate_covariance6(r_l, r_a, cov.ravel())
    assert flat.shape == (36,)
    m = flat.reshape(6, 6)
    np.testing.assert_array_equal(m, m.T)
    np.testing.assert_allclose(m[:3, :3], r_l @ cov[:3, :3] @ r_l.T, atol=1e-12)
    np.testing.assert_allclose(m[3:, 3:], r_a @ cov[3:, 3:] @ r_a.T, atol=1e-12)
    np.testing.assert_allclose(m[:3, 3:], r_l @ cov[:3, 3:] @ r_a.T, atol=1e-12)
    np.testing.assert_allclose(fc.rotate_covariance6(r_l, r_a, cov), m, atol=0)


def test_rotate_covariance6_batch():
    r = random_rotations(50)
    cov = random_cov(50, 6).reshape(50, 36)
    out = fc.rotate_covariance6(r, r, cov)
    assert out.shape == (50, 36)
    for k in (0, 17, 49):
        np.testing.assert_allclose(out[k], fc.rotate_covariance6(r[k], r[k], cov[k]),
                                   atol=1e-12)


def test_propagate_covariance_general_jacobian():
    j = RNG.normal(size=(3, 3))
    c = random_cov(1, 3)[0]
    out = fc.propagate_covariance(j, c)
    np.testing.assert_array_equal(out, out.T)
    np.testing.assert_allclose(out, j @ c @ j.T, rtol=1e-13)


@pytest.mark.parametrize('call, message', [
    (lambda: fc.rotate_covariance6(np.eye(3), np.eye(3), np.zeros(35)), '36'),
    (lambda: fc.rotate_covariance(np.eye(3), np.full((3, 3), np.nan)), 'finite'),
    (lambda: fc.propagate_covariance(np.eye(2), np.eye(3)), 'propagate'),
    (lambda: fc.rotate_covariance(np.eye(3)[None].repeat(2, 0), np.eye(3)[None].repeat(3, 0)),
     'disagree'),
])
def test_covariance_refuses(call, message):
    with pytest.raises(ValueError, match=message):
        call()
