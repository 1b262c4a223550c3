"""The shared argument checks: the compiled finite test on small and large arrays."""

from __future__ import annotations

import numpy as np
import pytest

from frame_converter._arrays import all_finite, as_float


@pytest.mark.parametrize('size', [1, 3, 64, 65, 10_000])
@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf])
def test_all_finite_finds_one_bad_element(size, bad):
    arr = np.linspace(-1.0, 1.0, size)
    assert all_finite(arr)
    arr[size // 2] = bad
    assert not all_finite(arr)
    with pytest.raises(ValueError, match='x must be finite'):
        as_float(arr, 'x')


@pytest.mark.parametrize('size', [4, 10_000])
def test_all_finite_when_only_the_sum_overflows(size):
    # Finite elements whose sum would overflow are still finite: the test is per element.
    arr = np.full(size, 1e308)
    assert all_finite(arr)
    arr[0], arr[1] = np.inf, -np.inf      # sum nan
    assert not all_finite(arr)


def test_all_finite_on_shapes():
    assert all_finite(np.zeros((2, 6, 6)))
    assert all_finite(np.asarray(3.0))
    assert not all_finite(np.asarray(np.nan))
