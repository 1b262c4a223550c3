"""Rotations: elementary rotations, DCM <-> quaternion <-> Euler, invariants, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

import frame_converter as fc

RNG = np.random.default_rng(7)


def assert_proper_orthonormal(c: np.ndarray) -> None:
    eye = np.broadcast_to(np.eye(3), c.shape)
    np.testing.assert_allclose(c @ np.swapaxes(c, -1, -2), eye, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(c), 1.0, rtol=0, atol=1e-14)


def random_quaternions(n: int) -> np.ndarray:
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_skew_is_the_cross_product():
    a, b = RNG.normal(size=(100, 3)), RNG.normal(size=(100, 3))
    np.testing.assert_allclose(np.einsum('nij,nj->ni', fc.skew(a), b), np.cross(a, b),
                               rtol=0, atol=1e-14)
    s = fc.skew(a[0])
    np.testing.assert_array_equal(s, -s.T)


@pytest.mark.parametrize('rot, axis', [(fc.rot1, 0), (fc.rot2, 1), (fc.rot3, 2)])
def test_elementary_rotations(rot, axis):
    angles = RNG.uniform(-4, 4, 50)
    c = rot(angles)
    assert_proper_orthonormal(c)
    # The rotation axis is left alone, and a positive frame turn moves a fixed vector's
    # components negatively: the next axis (cyclic) appears at -angle.
    e = np.eye(3)
    np.testing.assert_allclose(c @ e[axis], np.broadcast_to(e[axis], (50, 3)), atol=1e-15)
    nxt, third = e[(axis + 1) % 3], e[(axis + 2) % 3]
    np.testing.assert_allclose(c[:, :, (axis + 1) % 3] @ nxt, np.cos(angles), atol=1e-15)
    np.testing.assert_allclose(c[:, :, (axis + 1) % 3] @ third, -np.sin(angles), atol=1e-15)


def test_compose_rotations_order():
    a, b = 0.3, -1.1
    np.testing.assert_allclose(fc.compose_rotations([(3, a), (1, b)]),
                               fc.rot1(b) @ fc.rot3(a), atol=1e-16)


def test_quaternion_dcm_round_trip_and_invariants():
    q = random_quaternions(20_000)
    q[:50] = [0.0, 1.0, 0.0, 0.0]              # 180 degree turns, w = 0
    q[50:100] = [1e-9, 0.0, 0.0, 1.0]
    q[50:100] /= np.linalg.norm(q[50:100], axis=1, keepdims=True)
    c = fc.quat2dcm(q)
    assert_proper_orthonormal(c)
    q2 = fc.dcm2quat(c)
    np.testing.assert_allclose(np.linalg.norm(q2, axis=1), 1.0, rtol=0, atol=1e-15)
    # q and -q are the same rotation.
    same = np.minimum(np.abs(q2 - q).max(axis=1), np.abs(q2 + q).max(axis=1))
    assert same.max() < 1e-14


def test_quaternion_is_hamilton():
    # A turn of +90 deg about z takes body x to parent y (C_b^a resolves b vectors in a).
    s = math.sqrt(0.5)
    c = fc.quat2dcm([s, 0.0, 0.0, s])
    np.testing.assert_allclose(c @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    # Composition: q1 * q2 (Hamilton product) has the DCM C1 C2.
    q1, q2 = random_quaternions(2)
    w1, v1, w2, v2 = q1[0], q1[1:], q2[0], q2[1:]
    prod = np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])
    np.testing.assert_allclose(fc.quat2dcm(prod), fc.quat2dcm(q1) @ fc.quat2dcm(q2),
                               atol=1e-15)


def test_euler_round_trip_and_convention():
    n = 5000
    roll = RNG.uniform(-np.pi, np.pi, n)
    pitch = RNG.uniform(-np.pi / 2 + 1e-6, np.pi / 2 - 1e-6, n)
    yaw = RNG.uniform(-np.pi, np.pi, n)
    c = fc.euler2dcm(roll, pitch, yaw)
    assert_proper_orthonormal(c)
    for got, want in zip(fc.dcm2euler(c), (roll, pitch, yaw)):
        np.testing.assert_allclose(np.angle(np.exp(1j * (got - want))), 0.0, atol=1e-9)
    # Yaw of +90 deg points body x North -> East, as Groves' NED heading.
    np.testing.assert_allclose(fc.euler2dcm(0.0, 0.0, math.pi / 2) @ [1, 0, 0], [0, 1, 0],
                               atol=1e-15)
    # Positive pitch raises the nose: body x gets a negative Down component.
    assert (fc.euler2dcm(0.0, 0.1, 0.0) @ [1, 0, 0])[2] < 0


def test_orthonormalize():
    c = fc.quat2dcm(random_quaternions(100))
    noisy = c + RNG.normal(scale=1e-6, size=c.shape)
    fixed = fc.orthonormalize(noisy)
    assert_proper_orthonormal(fixed)
    assert np.abs(fixed - c).max() < 1e-5
    np.testing.assert_allclose(fc.orthonormalize(c), c, atol=1e-15)


@pytest.mark.parametrize('q, tolerance, message', [
    ([0.0, 0.0, 0.0, 0.0], 1e-3, 'tolerance'),
    ([1.0, 0.0, 0.0, 0.1], 1e-3, 'tolerance'),
    ([np.nan, 0.0, 0.0, 1.0], 1e-3, 'finite'),
    ([1.0, 0.0, 0.0], 1e-3, 'shape'),
])
def test_normalize_quaternion_refuses(q, tolerance, message):
    with pytest.raises(ValueError, match=message):
        fc.normalize_quaternion(q, tolerance)


def test_normalize_quaternion_within_tolerance():
    q = fc.normalize_quaternion([1.0005, 0.0, 0.0, 0.0], 1e-3)
    np.testing.assert_array_equal(q, [1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize('call, message', [
    (lambda: fc.orthonormalize(np.zeros((3, 3))), 'singular'),
    (lambda: fc.orthonormalize(np.diag([1.0, 1.0, -1.0])), 'reflection'),
    (lambda: fc.compose_rotations([(4, 0.1)]), 'axis'),
    (lambda: fc.compose_rotations([]), 'at least one'),
    (lambda: fc.dcm2quat(np.eye(4)), 'shape'),
    (lambda: fc.skew([1.0, 2.0]), 'shape'),
    (lambda: fc.rot1(np.zeros((2, 2))), 'shape'),
    (lambda: fc.dcm2euler(np.full((3, 3), np.inf)), 'finite'),
])
def test_rotations_refuse(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# Each of Shepperd's four branches: the rotation's largest quaternion component is w, x, y
# or z in turn, with the sign of w chosen negative on input to check w >= 0 on output.
@pytest.mark.parametrize('q', [
    [-0.9, 0.3, -0.2, 0.1], [0.1, -0.9, 0.3, 0.2], [0.2, 0.1, 0.9, -0.3],
    [-0.1, 0.2, -0.3, 0.9], [0.0, 0.0, 0.0, 1.0], [0.0, 0.6, -0.8, 0.0]])
def test_dcm2quat_each_branch_one_and_batched(q):
    q = np.asarray(q) / np.linalg.norm(q)
    want = q if q[0] >= 0 else -q
    c = fc.quat2dcm(q)
    one = fc.dcm2quat(c)
    assert one[0] >= 0.0
    if q[0] == 0.0:      # q and -q both have w = 0: either is right
        want = want if want @ one > 0 else -want
    np.testing.assert_allclose(one, want, rtol=0, atol=1e-15)
    # A batch mixing this branch with the others gives each state the single answer.
    batch = fc.dcm2quat(np.stack([c, np.eye(3), fc.rot1(3.0), c]))
    np.testing.assert_allclose(batch[0], one, rtol=0, atol=1e-16)
    np.testing.assert_allclose(batch[3], one, rtol=0, atol=1e-16)
    np.testing.assert_allclose(batch[1], [1.0, 0.0, 0.0, 0.0], rtol=0, atol=1e-16)


def test_linear_map_forms_match_the_written_out_formulas():
    # quat2dcm, skew and the elementary rotations are matrix products with fixed bases;
    # compare them with Groves' element-by-element formulas.
    w, x, y, z = np.array([0.3, -0.5, 0.7, 0.4]) / np.linalg.norm([0.3, -0.5, 0.7, 0.4])
    c = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    np.testing.assert_allclose(fc.quat2dcm([w, x, y, z]), c, rtol=0, atol=1e-15)  # a few ulp
    np.testing.assert_array_equal(fc.skew([1.0, 2.0, 3.0]),
                                  [[0.0, -3.0, 2.0], [3.0, 0.0, -1.0], [-2.0, 1.0, 0.0]])
    a = 0.4
    ca, sa = math.cos(a), math.sin(a)
    np.testing.assert_array_equal(fc.rot1(a), [[1, 0, 0], [0, ca, sa], [0, -sa, ca]])
    np.testing.assert_array_equal(fc.rot2(a), [[ca, 0, -sa], [0, 1, 0], [sa, 0, ca]])
    np.testing.assert_array_equal(fc.rot3(a), [[ca, sa, 0], [-sa, ca, 0], [0, 0, 1]])


def test_unskew_inverts_skew_and_takes_the_antisymmetric_part():
    v = np.array([[0.3, -1.2, 2.5], [1e-9, 0.0, -4.0]])
    np.testing.assert_array_equal(fc.unskew(fc.skew(v)), v)
    np.testing.assert_array_equal(fc.unskew(fc.skew(v[0])), v[0])
    # A symmetric perturbation (rounding in a numerical C^T C') does not move the vector.
    sym = np.array([[1.0, 2.0, 3.0], [2.0, 5.0, 6.0], [3.0, 6.0, 9.0]])
    np.testing.assert_allclose(fc.unskew(fc.skew(v[0]) + 1e-3 * sym), v[0], rtol=0,
                               atol=1e-16)
