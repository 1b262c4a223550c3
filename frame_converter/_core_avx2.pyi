# Type stub of the compiled core's AVX2 build (_core_avx2.pyx): the same API as _core's.
from ._core import *  # noqa: F403
