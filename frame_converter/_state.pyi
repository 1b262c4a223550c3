# Type stub of _state.pyx; the docstrings there say what each does.
from numpy.typing import NDArray
import numpy as np

_F = NDArray[np.float64]


class Config:
    def __init__(self, child: bool, local: bool, gcrs: bool, outputs: int, tolerance: float,
                 omega: float, R0: float, e2: float, lat0: float, lon0: float,
                 h0: float, imu_reference: int = ..., imu_acceleration: int = ...,
                 imu_outputs: int = ...,
                 gravity: tuple[float, float, float, float, float, float] | None = ...
                 ) -> None: ...
    @property
    def origin_ecef(self) -> list[float]: ...
    @property
    def ned_quaternion(self) -> tuple[float, float, float, float]: ...
    @property
    def enu_quaternion(self) -> tuple[float, float, float, float]: ...


class Fix:
    flags: int
    valid: bool
    stamp_ns: int
    def __init__(self, r: object = None, v_e: object = None, r_cov: object = None,
                 v_cov: object = None, rv_cov: object = None, geodetic: object = None,
                 stamp_ns: int = 0) -> None: ...
    @property
    def r(self) -> _F: ...
    @property
    def v_e(self) -> _F: ...
    @property
    def r_cov(self) -> _F | None: ...
    @property
    def v_cov(self) -> _F | None: ...
    @property
    def rv_cov(self) -> _F | None: ...
    @property
    def geodetic(self) -> tuple[float, float, float] | None: ...


class Counts:
    fix_published: int
    def __init__(self) -> None: ...
    def totals(self) -> tuple[tuple[int, ...], tuple[tuple[int, ...], ...], tuple[int, ...],
                              tuple[int, ...], int]: ...


class EciMotion:
    def __init__(self, gcrs: bool, omega: float, t0_sec: int, t0_nanosec: int,
                 clock: object, era_rate: float) -> None: ...
    def packed(self, sec: int, nanosec: int) -> _F: ...
