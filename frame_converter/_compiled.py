"""The compiled core for this processor: `_core`, or `_core_avx2` where it runs.

Both are built from _core.pyx, the second for processors with AVX2 (on x86-64 only, see
setup.py): the batch loops then work on 4 doubles at once instead of 2 (ecef2geodetic on
10^6 points: 19 ns a point against 38 on this project's 2-core VM), with the same bits in
every result. The Python math modules call `core`, which is the AVX2 build where the
processor and the operating system support AVX2 and the build exists, else the baseline.
FRAME_CONVERTER_CORE=baseline forces the baseline build.
"""

from __future__ import annotations

import os
from types import ModuleType
from typing import TYPE_CHECKING

from . import _core

__all__ = ['core']


def _choose() -> ModuleType:
    if os.environ.get('FRAME_CONVERTER_CORE') != 'baseline' and _core.has_avx2():
        try:
            from . import _core_avx2
        except ImportError:     # built without it (not x86-64)
            return _core
        return _core_avx2
    return _core


if TYPE_CHECKING:      # the two builds' API is one (_core.pyi)
    from . import _core as core
else:
    core = _choose()
