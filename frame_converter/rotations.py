"""Rotations: skew matrices, elementary frame rotations, DCMs, quaternions and Euler angles.

A coordinate transformation matrix (DCM) C_b^a resolves a vector's b-frame components in
frame a: x^a = C_b^a x^b (Groves section 2.2.2). Quaternions are Hamilton, scalar first inside
this package, q = (w, x, y, z), and q_b^a has the DCM C_b^a; the ROS scalar-last order is
produced only by `frame_converter.conversions`. Every function takes one item or a batch
with a leading N axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import as_float, as_matrices, as_scalars, as_vectors, FloatArray, \
    matrices_from, vectors_from

__all__ = [
    'skew', 'rot1', 'rot2', 'rot3', 'compose_rotations', 'quat2dcm', 'dcm2quat',
    'normalize_quaternion', 'euler2dcm', 'dcm2euler', 'orthonormalize',
]


def skew(v: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix [v x] of a vector (3,) or batch (N, 3) (Groves section 2.3.1)."""
    v_ = as_vectors(v, 'v')
    x, y, z = v_[..., 0], v_[..., 1], v_[..., 2]
    return matrices_from([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _elementary(angle: ArrayLike, axis: int) -> FloatArray:
    a = as_scalars(angle, 'angle')
    c, s = np.cos(a), np.sin(a)
    rows: list[list[Any]]
    if axis == 1:
        rows = [[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]
    elif axis == 2:
        rows = [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
    else:
        rows = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
    return matrices_from(rows)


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
    norm = np.linalg.norm(q_, axis=-1)
    if np.any(np.abs(norm - 1.0) > tolerance):
        raise ValueError(f'quaternion norm {np.max(np.abs(norm - 1.0)):.3g} away from 1 '
                         f'exceeds the tolerance {tolerance:g}')
    unit: FloatArray = q_ / norm[..., None]
    return unit


def quat2dcm(q: ArrayLike) -> FloatArray:
    """DCM C_b^a of a unit Hamilton quaternion q_b^a = (w, x, y, z) (Groves section 2.2.3)."""
    q_ = normalize_quaternion(q, 1e-6)
    w, x, y, z = q_[..., 0], q_[..., 1], q_[..., 2], q_[..., 3]
    return matrices_from([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def dcm2quat(dcm: ArrayLike) -> FloatArray:
    """Return the unit Hamilton quaternion (w, x, y, z) of an orthonormal DCM, w >= 0.

    Groves section 2.2.3, in Shepperd's form: the component of largest magnitude is taken
    from the diagonal and the others from the off-diagonal terms, which keeps full precision
    for rotations near 180 degrees where w -> 0.
    """
    c = as_matrices(dcm, 'dcm')
    c11, c22, c33 = c[..., 0, 0], c[..., 1, 1], c[..., 2, 2]
    d32, d13, d21 = c[..., 2, 1] - c[..., 1, 2], c[..., 0, 2] - c[..., 2, 0], \
        c[..., 1, 0] - c[..., 0, 1]
    s21, s13, s32 = c[..., 1, 0] + c[..., 0, 1], c[..., 0, 2] + c[..., 2, 0], \
        c[..., 2, 1] + c[..., 1, 2]
    traces = vectors_from(c11 + c22 + c33, c11 - c22 - c33, c22 - c11 - c33, c33 - c11 - c22)
    pick = np.argmax(traces, axis=-1)
    big = 0.5 * np.sqrt(np.maximum(1.0 + np.take_along_axis(
        traces, pick[..., None], axis=-1)[..., 0], 0.0))
    k = 0.25 / big
    candidates = matrices_from([
        [big, d32 * k, d13 * k, d21 * k],
        [d32 * k, big, s21 * k, s13 * k],
        [d13 * k, s21 * k, big, s32 * k],
        [d21 * k, s13 * k, s32 * k, big]])
    q = np.take_along_axis(candidates, pick[..., None, None], axis=-2)[..., 0, :]
    q = np.where(q[..., :1] < 0.0, -q, q)
    unit: FloatArray = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return unit


def euler2dcm(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """C_b^n of Euler angles (rad): yaw about z, then pitch about y, then roll about x.

    Groves section 2.2.1: C_n^b = R1(roll) R2(pitch) R3(yaw), and C_b^n is its transpose.
    """
    c_n_b = compose_rotations([(3, yaw), (2, pitch), (1, roll)])
    return np.swapaxes(c_n_b, -1, -2)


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
