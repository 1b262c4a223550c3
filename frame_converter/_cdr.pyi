# Type stub of the XCDR1 codec (_cdr.pyx, _cdr.pxd); the docstrings there say what each does.
from typing import Any, Sequence

from numpy.typing import NDArray
import numpy as np

_F = NDArray[np.float64]

OK: int
TRUNCATED: int
BAD_ENCAPSULATION: int
BAD_STRING: int
OVERSIZED: int
STRING_LIMIT: int
PADDING_LIMIT: int
LAYOUT: dict[str, int]
NAVSATFIX_LAYOUT: dict[str, int]


def decode_odometry(data: bytes | bytearray | memoryview) -> tuple[int, int, int, bytes, bytes,
                                                                   _F]: ...
def decode_imu(data: bytes | bytearray | memoryview) -> tuple[int, int, int, bytes, _F]: ...
def decode_navsatfix(data: bytes | bytearray | memoryview) -> tuple[int, int, int, bytes,
                                                                    _F]: ...
def encode_odometry(sec: int, nanosec: int, frame_id: bytes, child_frame_id: bytes,
                    row: _F) -> bytes: ...
def encode_imu(sec: int, nanosec: int, frame_id: bytes, row: _F) -> bytes: ...
def encode_navsatfix(sec: int, nanosec: int, frame_id: bytes, row: _F) -> bytes: ...
def encode_tf(transforms: Sequence[Any]) -> bytes: ...
