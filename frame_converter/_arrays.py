"""Argument checking shared by the math modules: shapes, finiteness, float conversion."""

from __future__ import annotations

from collections.abc import Callable
import functools
import inspect
import math
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
F = TypeVar('F', bound=Callable[..., Any])

# States per chunk of a large batch: the temporaries of one chunk stay in the CPU caches,
# where a whole million-state batch would spill every intermediate array to memory.
CHUNK = 1 << 14
_SMALL = 64


def as_float(value: ArrayLike, name: str) -> FloatArray:
    """Return `value` as a finite float64 array, or raise ValueError naming `name`."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be numeric: {exc}') from None
    if not all_finite(arr):
        raise ValueError(f'{name} must be finite')
    return arr


def all_finite(*arrays: FloatArray | None) -> bool:
    """Return whether every element of the float arrays given (None skipped) is finite."""
    # The sum is finite when every element is, barring an overflow of the sum itself, which
    # the exact test then settles: one pass and no temporary in the usual case, where
    # isfinite(arr).all() writes a mask of arr's size. A small array is summed as Python
    # floats, which costs a quarter of a numpy reduction's call overhead.
    total = 0.0
    for arr in arrays:
        if arr is None:
            continue
        if arr.size <= _SMALL:
            total += sum(arr.ravel().tolist())
        else:
            with np.errstate(over='ignore', invalid='ignore'):   # an overflow is no error
                total += float(arr.sum())
    return math.isfinite(total) or all(
        arr is None or bool(np.isfinite(arr).all()) for arr in arrays)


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


def _batch_shape(components: Any) -> tuple[int, ...]:
    # The callers build every component from the same batch, so the shape of the
    # highest-dimensional one is the broadcast shape; np.broadcast_shapes would cost more
    # than the assembly itself for one state.
    shape: tuple[int, ...] = ()
    for c in components:
        if isinstance(c, np.ndarray) and c.ndim > len(shape):
            shape = c.shape
    return shape


def vectors_from(*components: Any) -> FloatArray:
    """Stack components of one batch shape (or scalars) along a new last axis."""
    out = np.empty(_batch_shape(components) + (len(components),))
    for i, c in enumerate(components):
        out[..., i] = c
    return out


def matrices_from(rows: list[list[Any]]) -> FloatArray:
    """Assemble (…, m, n) matrices from m rows of n components of one batch shape."""
    out = np.empty(_batch_shape(c for row in rows for c in row) + (len(rows), len(rows[0])))
    for i, row in enumerate(rows):
        for j, c in enumerate(row):
            out[..., i, j] = c
    return out


def matvec(matrix: FloatArray, vector: FloatArray) -> FloatArray:
    """Apply (…, 3, 3) matrices to (…, 3) vectors, broadcasting one over a batch."""
    if matrix.ndim == 2:
        # One matrix for the whole batch: a single BLAS product, far faster than einsum.
        # Computed as (C v^T)^T, the result's columns are contiguous (a Fortran-ordered
        # (N, 3)), so that per-component follow-ups run over contiguous memory.
        product: FloatArray = (matrix @ vector.T).T
        return product
    out: FloatArray = np.einsum('...ij,...j->...i', matrix, vector)
    return out


def batched(**core_ndims: int) -> Callable[[F], F]:
    """Run a batch function chunk by chunk along N when N exceeds CHUNK.

    `core_ndims` names the batchable parameters with the number of dimensions one state
    has in each (0 scalar, 1 vector, 2 matrix). Results (an array or a tuple of arrays with
    a leading N) are written into arrays allocated once. Small inputs, one state included,
    go straight through.
    """
    def decorate(func: F) -> F:
        signature = inspect.signature(func)

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if not any(isinstance(a, np.ndarray) and a.ndim and a.shape[0] > CHUNK
                       for a in (*args, *kwargs.values())):
                return func(*args, **kwargs)
            bound = signature.bind(*args, **kwargs)
            values = dict(bound.arguments)
            batch = {name for name, core in core_ndims.items()
                     if name in values and np.ndim(values[name]) > core}
            sizes = {np.shape(values[name])[0] for name in batch}
            if len(sizes) != 1:
                return func(*args, **kwargs)   # let the function report the mismatch
            n = sizes.pop()
            out: Any = None
            for start in range(0, n, CHUNK):
                part = {k: (v[start:start + CHUNK] if k in batch else v)
                        for k, v in values.items()}
                result = func(**part)
                items = result if isinstance(result, tuple) else (result,)
                if out is None:
                    out = tuple(np.empty((n,) + np.shape(r)[1:]) for r in items)
                for target, r in zip(out, items):
                    target[start:start + CHUNK] = r
            return out if isinstance(result, tuple) else out[0]
        return cast(F, wrapper)
    return decorate
