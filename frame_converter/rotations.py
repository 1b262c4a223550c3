"""Rotations: skew matrices, elementary frame rotations, DCMs, quaternions and Euler angles.

A coordinate transformation matrix (DCM) C_b^a resolves a vector's b-frame components in
frame a: x^a = C_b^a x^b (Groves section 2.2.2). Quaternions are Hamilton, scalar first inside
this package, q = (w, x, y, z), and q_b^a has the DCM C_b^a; the ROS scalar-last order is
produced only by `frame_converter.conversions`. Every function takes one item or a batch
with a leading N axis; each checks its arguments, then makes one call into the compiled
core (`frame_converter._core`), where the equations are coded.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ._compiled import core as _core
from ._arrays import as_float, as_matrices, as_scalars, as_vectors, batch, FloatArray, \
    unbatch

__all__ = [
    'skew', 'unskew', 'rot1', 'rot2', 'rot3', 'matmul', 'compose_rotations', 'quat2dcm',
    'dcm2quat',
    'normalize_quaternion', 'euler2dcm', 'dcm2euler', 'orthonormalize',
]


def skew(v: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix [v x] of a vector (3,) or batch (N, 3) (Groves section 2.3.1)."""
    n, batched, (v_,) = batch((as_vectors(v, 'v'), 1))
    out = np.empty((n, 3, 3))
    _core.skew(v_, out)
    return unbatch(out, batched)


def unskew(m: ArrayLike) -> FloatArray:
    """Vector v of a skew-symmetric matrix [v x] (3, 3) or batch (N, 3, 3): skew's inverse.

    Taken from the antisymmetric part, (M - M^T) / 2, so that a matrix skew only to rounding
    (C^T C' from a numerical derivative, say) gives its nearest axial vector.
    """
    n, batched, (m_,) = batch((as_matrices(m, 'm'), 2))
    out = np.empty((n, 3))
    _core.unskew(m_, out)
    return unbatch(out, batched)


def _elementary(angle: ArrayLike, axis: int) -> FloatArray:
    n, batched, (a,) = batch((as_scalars(angle, 'angle'), 0))
    out = np.empty((n, 3, 3))
    _core.elementary(a, axis, out)
    return unbatch(out, batched)


def rot1(angle: ArrayLike) -> FloatArray:
    """Frame rotation by `angle` (rad) about axis 1: C_old^new of the rotated frame.

    Right-handed: the new frame is the old one turned positively about x, so a fixed
    vector's components turn the other way (Groves section 2.2.1, roll).
    """
    return _elementary(angle, 1)


def rot2(angle: ArrayLike) -> FloatArray:
    """Frame rotation by `angle` (rad) about axis 2: C_old^new (Groves section 2.2.1, pitch)."""
    return _elementary(angle, 2)


def rot3(angle: ArrayLike) -> FloatArray:
    """Frame rotation by `angle` (rad) about axis 3: C_old^new (Groves section 2.2.1, yaw)."""
    return _elementary(angle, 3)


def matmul(a: ArrayLike, b: ArrayLike, a_t: bool = False, b_t: bool = False) -> FloatArray:
    """op(A) op(B) for 3x3 matrices (3, 3) or batches (N, 3, 3), op the transpose if asked."""
    n, batched, (a_, b_) = batch((as_matrices(a, 'a'), 2), (as_matrices(b, 'b'), 2))
    out = np.empty((n, 3, 3))
    _core.matmul3(a_, b_, a_t, b_t, out)
    return unbatch(out, batched)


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
        step = _elementary(angle, axis)
        result = step if result is None else matmul(step, result)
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
    n, batched, (unit,) = batch((q_.copy(), 1))
    off = _core.normalize_quaternions(unit)
    if not off <= tolerance:
        raise ValueError(f'quaternion norm {off:.3g} away from 1 '
                         f'exceeds the tolerance {tolerance:g}')
    return unbatch(unit, batched)


def quat2dcm(q: ArrayLike) -> FloatArray:
    """DCM C_b^a of a unit Hamilton quaternion q_b^a = (w, x, y, z) (Groves section 2.2.3).

    C_11 = w^2 + x^2 - y^2 - z^2, C_12 = 2 (x y - w z), and so on (`_core.quat2dcm_1`).
    """
    n, batched, (q_,) = batch((normalize_quaternion(q, 1e-6), 1))
    out = np.empty((n, 3, 3))
    _core.quat2dcm(q_, out)
    return unbatch(out, batched)


def dcm2quat(dcm: ArrayLike) -> FloatArray:
    """Return the unit Hamilton quaternion (w, x, y, z) of an orthonormal DCM, w >= 0.

    Groves section 2.2.3, in Shepperd's form: the component of largest magnitude is taken
    from the diagonal and the others from the off-diagonal terms, which keeps full precision
    for rotations near 180 degrees where w -> 0.
    """
    n, batched, (c,) = batch((as_matrices(dcm, 'dcm'), 2))
    out = np.empty((n, 4))
    _core.dcm2quat(c, out)
    return unbatch(out, batched)


def euler2dcm(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """C_b^n of Euler angles (rad): yaw about z, then pitch about y, then roll about x.

    Groves section 2.2.1: C_n^b = R1(roll) R2(pitch) R3(yaw), and C_b^n is its transpose.
    """
    c_n_b = compose_rotations([(3, yaw), (2, pitch), (1, roll)])
    return c_n_b.mT


def dcm2euler(c_b_n: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Roll, pitch, yaw (rad) of C_b^n (Groves section 2.2.2); pitch in [-pi/2, pi/2]."""
    n, batched, (c,) = batch((as_matrices(c_b_n, 'c_b_n'), 2))
    roll, pitch, yaw = np.empty(n), np.empty(n), np.empty(n)
    _core.dcm2euler(c, roll, pitch, yaw)
    return unbatch(roll, batched), unbatch(pitch, batched), unbatch(yaw, batched)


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
