# Type stub of the compiled pipeline (_pipeline.pyx); the docstrings there say what each does.
from numpy.typing import NDArray
import numpy as np

from typing import Any

from ._state import Config, Counts, EciMotion, Fix

_F = NDArray[np.float64]

ODOM_R: int
ODOM_Q: int
ODOM_V: int
ODOM_W: int
ODOM_POSE_COV: int
ODOM_TWIST_COV: int
ODOM_SIZE: int
IMU_Q: int
IMU_W: int
IMU_A: int
IMU_Q_COV: int
IMU_W_COV: int
IMU_A_COV: int
IMU_SIZE: int
FIX_R: int
FIX_V: int
FIX_R_COV: int
FIX_V_COV: int
FIX_RV_COV: int
FIX_GEODETIC: int
FIX_SIZE: int
HAS_R_COV: int
HAS_V_COV: int
HAS_GEODETIC: int
HAS_Q: int
HAS_W: int
HAS_A: int
ECEF_FRAMED: int
ECI: int
NED: int
ENU: int
OK: int
NON_FINITE: int
BAD_QUATERNION: int
DEGENERATE_CENTRE: int
DEGENERATE_POLE: int
NON_FINITE_RESULT: int
WRONG_FRAME_ID: int
BAD_STAMP: int
FRAME_ID: int
CHILD_FRAME_ID: int
NO_FIX: int
OUT_OF_RANGE: int
BAD_COVARIANCE: int
NO_VELOCITY: int
NAVSATFIX_STATUS: int
NAVSATFIX_SERVICE: int
NAVSATFIX_LAT: int
NAVSATFIX_LON: int
NAVSATFIX_ALT: int
NAVSATFIX_COV: int
NAVSATFIX_COV_TYPE: int
NAVSATFIX_SIZE: int
IMU_REF_ECEF: int
IMU_REF_NED: int
IMU_REF_ENU: int
ORIGIN_VERTICAL: int
NO_ORIENTATION_NOTE: int
IMU_ACCEL_AUTO: int
IMU_ACCEL_SPECIFIC_FORCE: int
IMU_ACCEL_KINEMATIC: int
IMU_OUTPUTS_RAW: int
IMU_OUTPUTS_KINEMATIC: int
NO_ORIENTATION: int
ODOMETRY: int
IMU: int
NAVSATFIX: int


class Fed:
    outputs: tuple[Any, ...]
    dropped: Any
    skipped: tuple[str, ...]
    waiting: tuple[str, ...]
    origin: Any
    refused_origin: str | None
    fix: Any
    tf: tuple[Any, ...]
    tf_static: tuple[Any, ...]
    def __init__(self, outputs: tuple[Any, ...] = ..., dropped: Any = ...,
                 skipped: tuple[str, ...] = ..., waiting: tuple[str, ...] = ...,
                 origin: Any = ..., refused_origin: str | None = ...) -> None: ...
    @property
    def plain(self) -> bool: ...


class Stream:
    fix: Fix
    counts: Counts
    gnss_fix: Fix
    missing: int
    notes: int
    drop_field: int
    drop_value: float
    drop_text: bytes
    def __init__(self, cfg: Config, ecef_frame_id: bytes, names: tuple[str, ...],
                 frame_ids: tuple[bytes, ...], rows: tuple[int, ...], max_age_ns: int,
                 motion: EciMotion, fix: Fix, counts: Counts | None = ...) -> None: ...
    def count(self, kind: int, fed: Fed | None = ...) -> None: ...
    tf_out: bool
    def tf(self, on: bool) -> None: ...
    def eci_transform(self) -> tuple[str, str, int, int, tuple[float, float, float],
                                     tuple[float, float, float, float]]: ...
    def tf_bytes(self) -> bytes: ...
    def odometry_numbers(self, sec: int, nanosec: int, frame_id: bytes,
                         child_frame_id: bytes, numbers: _F, out: _F) -> int: ...
    def imu_numbers(self, sec: int, nanosec: int, frame_id: bytes, numbers: _F,
                    out: _F) -> int: ...
    def odometry(self, data: object, counted: bool = ...) -> Fed | int: ...
    def imu(self, data: object, counted: bool = ...) -> Fed | int: ...
    navsatfix_out: bytes | None
    gnss_status: int
    def gnss(self, h_min: float, h_max: float, fix_out: bool,
             geoid: tuple[Any, float, float, float] | None = None) -> None: ...
    def navsatfix_position(self) -> tuple[float, float, float]: ...
    def navsatfix(self, data: object, counted: bool = ...) -> Fed | int: ...
