"""Covariance transformation: R Sigma R^T for 3x3 blocks and ROS row-major 6x6 matrices.

A covariance of a vector x maps to that of y = J x as J Sigma J^T. Every result is made
exactly symmetric, (A + A^T) / 2, since a later Cholesky factorisation or a consumer's
symmetry check would otherwise trip on rounding.

Each function checks its arguments, then makes one call into the compiled core.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._compiled import core as _core
from ._arrays import as_float, as_matrices, batch, FloatArray, unbatch

__all__ = ['propagate_covariance', 'rotate_covariance', 'rotate_covariance6',
           'block_diag2']


def propagate_covariance(jacobian: ArrayLike, cov: ArrayLike) -> FloatArray:
    """J Sigma J^T for square matrices (k, k) or batches (N, k, k)."""
    j = as_float(jacobian, 'jacobian')
    c = as_float(cov, 'cov')
    if j.ndim not in (2, 3) or c.ndim not in (2, 3) or j.shape[-1] != c.shape[-1] \
            or c.shape[-1] != c.shape[-2]:
        raise ValueError(f'cannot propagate a {c.shape} covariance through {j.shape}')
    m, k = j.shape[-2], c.shape[-1]
    if m > 6 or k > 6:
        raise ValueError(f'covariances up to 6x6 are supported, got {c.shape}, {j.shape}')
    n, batched, (j_, c_) = batch((j, 2), (c, 2))
    out = np.empty((n, m * m))
    _core.propagate(j_.reshape(j_.shape[0], -1), c_.reshape(c_.shape[0], -1), m, k, out)
    return unbatch(out.reshape(n, m, m), batched)


def rotate_covariance(rotation: ArrayLike, cov: ArrayLike) -> FloatArray:
    """R Sigma R^T for 3x3 rotations and covariances, one (3, 3) or a batch (N, 3, 3)."""
    r = as_matrices(rotation, 'rotation')
    c = as_matrices(cov, 'cov')
    return propagate_covariance(r, c)


def block_diag2(upper: FloatArray, lower: FloatArray) -> FloatArray:
    """Return the 6x6 block-diagonal matrix diag(upper, lower) of two (…, 3, 3) blocks."""
    shape = upper.shape[:-2] if upper.ndim == lower.ndim == 2 \
        else np.broadcast_shapes(upper.shape[:-2], lower.shape[:-2])
    out = np.zeros(shape + (6, 6))
    out[..., :3, :3] = upper
    out[..., 3:, 3:] = lower
    return out


def rotate_covariance6(r_linear: ArrayLike, r_angular: ArrayLike,
                       cov: ArrayLike) -> FloatArray:
    """Rotate a 6x6 covariance of (linear, angular) blocks: T Sigma T^T, T = diag(R_l, R_a).

    `cov` is a ROS row-major array of 36 (or (N, 36)), or (6, 6) / (N, 6, 6); the result has
    the same layout. The cross blocks turn with R_l on the left and R_a on the right.
    """
    c = as_float(cov, 'cov')
    flat = c.shape[-1] == 36 and c.ndim in (1, 2)
    if flat:
        c = c.reshape(c.shape[:-1] + (6, 6))
    elif c.ndim not in (2, 3) or c.shape[-2:] != (6, 6):
        raise ValueError(f'cov must have 36 elements or shape (6, 6), got {c.shape}')
    r_l = as_matrices(r_linear, 'r_linear')
    r_a = as_matrices(r_angular, 'r_angular')
    out = propagate_covariance(block_diag2(r_l, r_a), c)
    return out.reshape(out.shape[:-2] + (36,)) if flat else out
