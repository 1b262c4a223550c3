"""Numbers as a worked example prints them, with the tolerance that printing implies."""

from __future__ import annotations

from decimal import Decimal

import numpy as np


def printed(text: str) -> tuple[float, float]:
    """Return (value, half a unit of the last printed digit) of a number like '7.29212E-05'."""
    dec = Decimal(text)
    exponent = dec.as_tuple().exponent
    assert isinstance(exponent, int)
    return float(dec), 0.5 * 10.0 ** exponent


def assert_printed(actual: np.ndarray, texts: list[str], extra: float = 0.0) -> None:
    """Assert each component rounds to the printed text (within half its last digit).

    `extra` widens the bound only where the example itself computed from rounded inputs;
    callers say why.
    """
    actual = np.asarray(actual, dtype=float).ravel()
    assert actual.shape == (len(texts),)
    for i, (value, text) in enumerate(zip(actual, texts)):
        expected, tol = printed(text)
        assert abs(value - expected) <= tol + extra + 1e-12 * abs(expected), (
            f'component {i}: {value!r} does not print as {text} (tolerance {tol + extra:g})')
