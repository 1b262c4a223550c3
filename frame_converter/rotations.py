"""Rotations: skew matrices, elementary frame rotations, DCMs, quaternions and Euler angles.

A coordinate transformation matrix (DCM) C_b^a resolves a vector's b-frame components in
frame a: x^a = C_b^a x^b (Groves section 2.2.2). Quaternions are Hamilton, scalar first inside
this package, q = (w, x, y, z), and q_b^a has the DCM C_b^a; the ROS scalar-last order is
produced only by `frame_converter.conversions`. Every function takes one item or a batch
with a leading N axis. The functions with a leading underscore are unchecked kernels of the
public ones, for callers inside the package whose arrays are already checked.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import as_float, as_matrices, as_scalars, as_vectors, FloatArray, \
    vectors_from

__all__ = [
    'skew', 'unskew', 'rot1', 'rot2', 'rot3', 'compose_rotations', 'quat2dcm', 'dcm2quat',
    'normalize_quaternion', 'euler2dcm', 'dcm2euler', 'orthonormalize',
]


def skew(v: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix [v x] of a vector (3,) or batch (N, 3) (Groves section 2.3.1)."""
    return _skew(as_vectors(v, 'v'))


def _skew(v: FloatArray) -> FloatArray:
    return _linear_matrices(v, _SKEW)


def unskew(m: ArrayLike) -> FloatArray:
    """Vector v of a skew-symmetric matrix [v x] (3, 3) or batch (N, 3, 3): skew's inverse.

    Taken from the antisymmetric part, (M - M^T) / 2, so that a matrix skew only to rounding
    (C^T C' from a numerical derivative, say) gives its nearest axial vector.
    """
    a = as_matrices(m, 'm')
    return 0.5 * vectors_from(a[..., 2, 1] - a[..., 1, 2], a[..., 0, 2] - a[..., 2, 0],
                              a[..., 1, 0] - a[..., 0, 1])


def _linear_matrices(coefficients: FloatArray, basis: FloatArray) -> FloatArray:
    """(…, k) coefficients times a (k, 9) basis of matrices, as (…, 3, 3): one product.

    One matrix product serves one state and a batch alike; assembling nine components one
    by one costs more than the arithmetic for a single state.
    """
    out: FloatArray = (coefficients @ basis).reshape(coefficients.shape[:-1] + (3, 3))
    return out


# [v x] = x E_x + y E_y + z E_z, each row one generator, flattened row-major.
_SKEW = np.array([[0, 0, 0, 0, 0, -1, 0, 1, 0],
                  [0, 0, 1, 0, 0, 0, -1, 0, 0],
                  [0, -1, 0, 1, 0, 0, 0, 0, 0]], dtype=np.float64)
_SKEW.setflags(write=False)


def _elementary(a: FloatArray, axis: int) -> FloatArray:
    return _linear_matrices(vectors_from(np.cos(a), np.sin(a), 1.0), _ELEMENTARY[axis])


def _elementary_basis(axis: int) -> FloatArray:
    # The rotation about `axis` is linear in (cos, sin, 1): R1 = [[1, 0, 0], [0, c, s],
    # [0, -s, c]] and likewise R2, R3 (Groves section 2.2.1).
    i, j = [k for k in range(3) if k != axis - 1]
    if axis == 2:
        i, j = j, i
    basis = np.zeros((3, 3, 3))
    basis[0, i, i] = basis[0, j, j] = 1.0
    basis[1, i, j], basis[1, j, i] = 1.0, -1.0
    basis[2, axis - 1, axis - 1] = 1.0
    flat = basis.reshape(3, 9)
    flat.setflags(write=False)
    return flat


_ELEMENTARY = {axis: _elementary_basis(axis) for axis in (1, 2, 3)}


def rot1(angle: ArrayLike) -> FloatArray:
    """Frame rotation by `angle` (rad) about axis 1: C_old^new of the rotated frame.

    Right-handed: the new frame is the old one turned positively about x, so a fixed
    vector's components turn the other way (Groves section 2.2.1, roll).
    """
    return _elementary(as_scalars(angle, 'angle'), 1)


def rot2(angle: ArrayLike) -> FloatArray:
    """Frame rotation by `angle` (rad) about axis 2: C_old^new (Groves section 2.2.1, pitch)."""
    return _elementary(as_scalars(angle, 'angle'), 2)


def rot3(angle: ArrayLike) -> FloatArray:
    """Frame rotation by `angle` (rad) about axis 3: C_old^new (Groves section 2.2.1, yaw)."""
    return _elementary(as_scalars(angle, 'angle'), 3)


def compose_rotations(sequence: Sequence[tuple[int, ArrayLike]]) -> FloatArray:
    """C_start^end of successive frame rotations [(axis, angle), ...], first one first.

    The frame reached by turning about `axis` (1, 2 or 3) by `angle` (rad), then about an
    axis of that new frame, and so on, is C = R_k ... R_2 R_1 (Groves section 2.2.1).
    """
    if not sequence:
        raise ValueError('sequence must hold at least one (axis, angle) pair')
    result: FloatArray | None = None
    for axis, angle in sequence:
        if axis not in (1, 2, 3):
            raise ValueError(f'axis must be 1, 2 or 3, got {axis!r}')
        step = _elementary(as_scalars(angle, 'angle'), axis)
        result = step if result is None else step @ result
    assert result is not None
    return result


def normalize_quaternion(q: ArrayLike, tolerance: float) -> FloatArray:
    """Return q / |q| for quaternions (4,) or (N, 4) whose norm is within 1 +- `tolerance`.

    Raises ValueError for a zero, non-finite or further from unit quaternion, so that a
    corrupted attitude is refused rather than silently rescaled.
    """
    q_ = as_float(q, 'q')
    if q_.ndim not in (1, 2) or q_.shape[-1] != 4:
        raise ValueError(f'q must have shape (4,) or (N, 4), got {q_.shape}')
    return _normalize(q_, tolerance)


def _normalize(q_: FloatArray, tolerance: float) -> FloatArray:
    norm = np.sqrt((q_ * q_).sum(axis=-1, keepdims=True))
    off = float(np.abs(norm - 1.0).max())
    if off > tolerance:
        raise ValueError(f'quaternion norm {off:.3g} away from 1 '
                         f'exceeds the tolerance {tolerance:g}')
    unit: FloatArray = q_ / norm
    return unit


def quat2dcm(q: ArrayLike) -> FloatArray:
    """DCM C_b^a of a unit Hamilton quaternion q_b^a = (w, x, y, z) (Groves section 2.2.3).

    Every element is a quadratic form in q, e.g. C_11 = w^2 + x^2 - y^2 - z^2 and
    C_12 = 2 (x y - w z), so C is the products q_i q_j times a fixed (16, 9) matrix.
    """
    return _quat2dcm(normalize_quaternion(q, 1e-6))


def _quat2dcm(q_: FloatArray) -> FloatArray:
    products = (q_[..., :, None] * q_[..., None, :]).reshape(q_.shape[:-1] + (16,))
    return _linear_matrices(products, _QUAT_PRODUCTS)


def _quat_products() -> FloatArray:
    w, x, y, z = range(4)
    terms = {  # (row, column): [(sign, i, j), ...] of q_i q_j
        (0, 0): [(1, w, w), (1, x, x), (-1, y, y), (-1, z, z)],
        (0, 1): [(2, x, y), (-2, w, z)], (0, 2): [(2, x, z), (2, w, y)],
        (1, 0): [(2, x, y), (2, w, z)],
        (1, 1): [(1, w, w), (-1, x, x), (1, y, y), (-1, z, z)],
        (1, 2): [(2, y, z), (-2, w, x)], (2, 0): [(2, x, z), (-2, w, y)],
        (2, 1): [(2, y, z), (2, w, x)],
        (2, 2): [(1, w, w), (-1, x, x), (-1, y, y), (1, z, z)]}
    m = np.zeros((16, 9))
    for (row, col), entries in terms.items():
        for sign, i, j in entries:
            m[4 * i + j, 3 * row + col] += sign
    m.setflags(write=False)
    return m


_QUAT_PRODUCTS = _quat_products()


def dcm2quat(dcm: ArrayLike) -> FloatArray:
    """Return the unit Hamilton quaternion (w, x, y, z) of an orthonormal DCM, w >= 0.

    Groves section 2.2.3, in Shepperd's form: the component of largest magnitude is taken
    from the diagonal and the others from the off-diagonal terms, which keeps full precision
    for rotations near 180 degrees where w -> 0. All ten sums the four candidate rows need
    (1 + each of the four signed traces, the three antisymmetric and three symmetric
    off-diagonal pairs) are one linear map of C.
    """
    return _dcm2quat(as_matrices(dcm, 'dcm'))


def _dcm2quat(c: FloatArray) -> FloatArray:
    sums = c.reshape(c.shape[:-2] + (9,)) @ _SHEPPERD_SUMS + _SHEPPERD_ONES
    pick = np.argmax(sums[..., 6:], axis=-1)
    rows = np.take_along_axis(sums, _SHEPPERD_ROWS[pick], axis=-1)
    # Row k is 4 q_k q (4 q_k^2 >= 1 on its diagonal), so normalising it gives q; the sign
    # then makes w >= 0.
    sign = np.where(rows[..., :1] < 0.0, -1.0, 1.0)
    q: FloatArray = rows * (sign / np.sqrt((rows * rows).sum(axis=-1, keepdims=True)))
    return q


def _shepperd_sums() -> tuple[FloatArray, FloatArray, FloatArray]:
    c = {(i, j): 3 * i + j for i in range(3) for j in range(3)}
    sums = np.zeros((9, 10))
    for col, (sign, a, b) in enumerate([(-1, (1, 2), (2, 1)), (-1, (2, 0), (0, 2)),
                                        (-1, (0, 1), (1, 0)), (1, (1, 0), (0, 1)),
                                        (1, (0, 2), (2, 0)), (1, (2, 1), (1, 2))]):
        sums[c[a], col] += sign
        sums[c[b], col] += 1.0
    for col, signs in enumerate([(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)], start=6):
        for k, sign in enumerate(signs):
            sums[c[k, k], col] = sign
    ones = np.array([0.0] * 6 + [1.0] * 4)
    # Row k of the 4 q q^T matrix, as indices into the sums: 6 + k is 4 q_k^2, the rest
    # 4 q_k q_m from the (d32, d13, d21, s21, s13, s32) pairs.
    rows = np.array([[6, 0, 1, 2], [0, 7, 3, 4], [1, 3, 8, 5], [2, 4, 5, 9]])
    for arr in (sums, ones, rows):
        arr.setflags(write=False)
    return sums, ones, rows


_SHEPPERD_SUMS, _SHEPPERD_ONES, _SHEPPERD_ROWS = _shepperd_sums()


def euler2dcm(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """C_b^n of Euler angles (rad): yaw about z, then pitch about y, then roll about x.

    Groves section 2.2.1: C_n^b = R1(roll) R2(pitch) R3(yaw), and C_b^n is its transpose.
    """
    c_n_b = compose_rotations([(3, yaw), (2, pitch), (1, roll)])
    return c_n_b.mT


def dcm2euler(c_b_n: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Roll, pitch, yaw (rad) of C_b^n (Groves section 2.2.2); pitch in [-pi/2, pi/2]."""
    c = as_matrices(c_b_n, 'c_b_n')
    roll = np.arctan2(c[..., 2, 1], c[..., 2, 2])
    pitch = -np.arcsin(np.clip(c[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(c[..., 1, 0], c[..., 0, 0])
    return roll, pitch, yaw


def orthonormalize(dcm: ArrayLike) -> FloatArray:
    """Return the nearest proper orthonormal matrix to `dcm` (Frobenius norm), via SVD.

    Raises ValueError when `dcm` is singular or a reflection (no proper rotation is near).
    """
    c = as_matrices(dcm, 'dcm')
    u, s, vt = np.linalg.svd(c)
    if np.any(s[..., -1] <= 1e-12 * s[..., 0]):
        raise ValueError('dcm is singular: no rotation is near it')
    if np.any(np.linalg.det(c) <= 0.0):
        raise ValueError('dcm is a reflection: determinant is not positive')
    nearest: FloatArray = u @ vt
    return nearest
