"""Argument checking shared by the math modules: shapes, finiteness, float conversion.

The math modules check their arguments here, once, then make one call into the compiled
core (`frame_converter._core`), whose batch loops take every batched argument with a
leading axis of N or 1 (broadcast) and C-contiguous.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._compiled import core as _core

FloatArray = NDArray[np.float64]


def as_float(value: ArrayLike, name: str, check: bool = True) -> FloatArray:
    """Return `value` as a finite float64 array, or raise ValueError naming `name`.

    With check False the finiteness is left to the core's loop, which tests each state as
    it reads it (one pass over a large batch instead of two); the caller then reports a
    state it refuses with `refuse_non_finite`.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be numeric: {exc}') from None
    if check and not all_finite(arr):
        raise ValueError(f'{name} must be finite')
    return arr


def refuse_non_finite(bad: int, *named: tuple[str, FloatArray]) -> None:
    """Raise ValueError naming the non-finite argument if the core refused state `bad` >= 0."""
    if bad < 0:
        return
    for name, arr in named:
        if not all_finite(arr):
            raise ValueError(f'{name} must be finite')
    raise ValueError('the arguments must be finite')


def all_finite(*arrays: FloatArray | None) -> bool:
    """Return whether every element of the float arrays given (None skipped) is finite."""
    return all(arr is None or _core.all_finite(np.ascontiguousarray(arr).reshape(-1))
               for arr in arrays)


def as_vectors(value: ArrayLike, name: str, check: bool = True) -> FloatArray:
    """Return one vector (3,) or a batch (N, 3) as a finite float64 array."""
    arr = as_float(value, name, check)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 3:
        raise ValueError(f'{name} must have shape (3,) or (N, 3), got {arr.shape}')
    return arr


def as_matrices(value: ArrayLike, name: str, size: int = 3, check: bool = True) -> FloatArray:
    """Return one matrix (size, size) or a batch (N, size, size) as a finite float64 array."""
    arr = as_float(value, name, check)
    if arr.ndim not in (2, 3) or arr.shape[-2:] != (size, size):
        raise ValueError(
            f'{name} must have shape ({size}, {size}) or (N, {size}, {size}), got {arr.shape}')
    return arr


def as_scalars(value: ArrayLike, name: str, check: bool = True) -> FloatArray:
    """Return a scalar () or a batch (N,) as a finite float64 array."""
    arr = as_float(value, name, check)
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


def batch(*items: tuple[FloatArray, int]) -> tuple[int, bool, list[FloatArray]]:
    """Give checked arrays a leading batch axis for the core's loops.

    Each item is (array, core_ndim), core_ndim the dimensions of one state (0 scalar, 1
    vector, 2 matrix). Returns N, whether any argument is batched, and the arrays as
    C-contiguous (1 or N,) + core shape. Raises ValueError when batched arguments disagree.
    """
    check_batch(*items)
    n = 1
    batched = False
    out = []
    for arr, core in items:
        if arr.ndim > core:
            n = arr.shape[0]
            batched = True
        else:
            arr = arr.reshape((1,) + arr.shape)
        out.append(np.ascontiguousarray(arr, dtype=np.float64))
    return n, batched, out


def unbatch(out: FloatArray, batched: bool) -> FloatArray:
    """Return the core's (N, ...) result, or its one state when no argument was batched."""
    result: FloatArray = out if batched else out[0]
    return result
