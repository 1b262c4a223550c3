"""Argument checking shared by the math modules: shapes, finiteness, float conversion."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def as_float(value: ArrayLike, name: str) -> FloatArray:
    """Return `value` as a finite float64 array, or raise ValueError naming `name`."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be numeric: {exc}') from None
    if not np.isfinite(arr).all():
        raise ValueError(f'{name} must be finite')
    return arr


def as_vectors(value: ArrayLike, name: str) -> FloatArray:
    """Return one vector (3,) or a batch (N, 3) as a finite float64 array."""
    arr = as_float(value, name)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 3:
        raise ValueError(f'{name} must have shape (3,) or (N, 3), got {arr.shape}')
    return arr


def as_matrices(value: ArrayLike, name: str, size: int = 3) -> FloatArray:
    """Return one matrix (size, size) or a batch (N, size, size) as a finite float64 array."""
    arr = as_float(value, name)
    if arr.ndim not in (2, 3) or arr.shape[-2:] != (size, size):
        raise ValueError(
            f'{name} must have shape ({size}, {size}) or (N, {size}, {size}), got {arr.shape}')
    return arr


def as_scalars(value: ArrayLike, name: str) -> FloatArray:
    """Return a scalar () or a batch (N,) as a finite float64 array."""
    arr = as_float(value, name)
    if arr.ndim > 1:
        raise ValueError(f'{name} must be a scalar or have shape (N,), got {arr.shape}')
    return arr


def check_batch(*arrays: tuple[Any, int]) -> None:
    """Raise ValueError unless all batched arguments agree on N.

    Each entry is (array, core_ndim): the number of trailing dimensions one state uses
    (0 for a scalar, 1 for a vector, 2 for a matrix). Unbatched arguments broadcast.
    """
    sizes = {np.shape(arr)[0] for arr, core in arrays if np.ndim(arr) > core}
    if len(sizes) > 1:
        raise ValueError(f'batched arguments disagree on N: {sorted(sizes)}')


def vectors_from(*components: Any) -> FloatArray:
    """Stack broadcastable components along a new last axis (a lighter np.stack)."""
    shape = np.broadcast_shapes(*(np.shape(c) for c in components))
    out = np.empty(shape + (len(components),))
    for i, c in enumerate(components):
        out[..., i] = c
    return out


def matrices_from(rows: list[list[Any]]) -> FloatArray:
    """Assemble (…, m, n) matrices from m rows of n broadcastable components."""
    shape = np.broadcast_shapes(*(np.shape(c) for row in rows for c in row))
    out = np.empty(shape + (len(rows), len(rows[0])))
    for i, row in enumerate(rows):
        for j, c in enumerate(row):
            out[..., i, j] = c
    return out


def matvec(matrix: FloatArray, vector: FloatArray) -> FloatArray:
    """Apply (…, 3, 3) matrices to (…, 3) vectors, broadcasting one over a batch."""
    out: FloatArray = np.einsum('...ij,...j->...i', matrix, vector)
    return out
