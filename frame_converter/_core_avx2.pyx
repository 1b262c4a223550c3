# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
# cython: cdivision=True
"""The compiled core (_core.pyx) built again for processors with AVX2.

The same source, included whole: setup.py compiles this module with -mavx2 (4 doubles a
vector where the baseline x86-64 build has 2) and -ffp-contract=off, so that no multiply
and add is fused: every operation is the baseline's, each result the same bits
(test/test_core_builds.py). frame_converter._compiled imports it where the processor and
its operating system support AVX2.
"""

include "_core.pyx"
