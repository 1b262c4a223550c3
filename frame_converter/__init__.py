"""frame_converter: Earth-frame conversions (ECEF, ECI, NED, ENU) for ROS 2 navigation.

The math modules (`wgs84`, `rotations`, `frames`, `covariance`, `gravity`, `geoid`) use
numpy only, `gcrs` (the GCRS motion the ECEF <-> ECI conversions take) ERFA too; the ROS
node lives in `frame_converter.node` and the message boundary in
`frame_converter.conversions`.

The names below are imported on first use (PEP 562): importing the package, as every
executable's entry point does, costs nothing, so that `frame_converter.executable` can
install its stop-signal handler before numpy and the compiled core are loaded.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .covariance import propagate_covariance, rotate_covariance, rotate_covariance6
    from .frames import (
        C_NED_ENU,
        ecef2eci,
        ecef2eci_attitude,
        ecef2eci_kinematics,
        ecef2eci_rate,
        ecef2ecia,
        ecef2eciv,
        ecef2ned,
        ecef2ned_attitude,
        ecef2ned_rate,
        ecef2nedv,
        eci2ecef,
        eci2ecef_attitude,
        eci2ecef_rate,
        eci2ecefa,
        eci2ecefv,
        eci_dcm,
        EciTime,
        elapsed_seconds,
        enu2geodetic,
        enu2ned,
        FrameMotion,
        geodetic2enu,
        groves_motion,
        ned2ecef,
        ned2ecef_rate,
        ned2ecefv,
        ned2enu,
        ned_dcm,
        split_seconds,
        transport_rate,
    )
    from .geoid import ellipsoid2msl, geoid_height, msl2ellipsoid
    from .gravity import gravity_ecef, gravity_ned, normal_gravity
    from .rotations import (
        compose_rotations,
        dcm2euler,
        dcm2quat,
        euler2dcm,
        normalize_quaternion,
        orthonormalize,
        quat2dcm,
        rot1,
        rot2,
        rot3,
        skew,
        unskew,
    )
    from .wgs84 import ecef2geodetic, Ellipsoid, geodetic2ecef, radii_of_curvature, WGS84

__all__ = [
    'C_NED_ENU', 'compose_rotations', 'dcm2euler', 'dcm2quat', 'ecef2eci', 'ecef2eci_attitude',
    'ecef2eci_kinematics',
    'ecef2eci_rate', 'ecef2ecia', 'ecef2eciv', 'ecef2geodetic', 'ecef2ned', 'ecef2ned_attitude',
    'ecef2ned_rate', 'ecef2nedv', 'eci2ecef', 'eci2ecef_attitude', 'eci2ecef_rate', 'eci2ecefa',
    'eci2ecefv', 'eci_dcm', 'EciTime', 'elapsed_seconds', 'ellipsoid2msl', 'Ellipsoid',
    'enu2geodetic', 'enu2ned', 'euler2dcm', 'FrameMotion', 'geodetic2ecef', 'geodetic2enu',
    'geoid_height', 'gravity_ecef', 'gravity_ned', 'groves_motion', 'msl2ellipsoid', 'ned2ecef',
    'ned2ecef_rate', 'ned2ecefv', 'ned2enu', 'ned_dcm', 'normal_gravity',
    'normalize_quaternion', 'orthonormalize', 'propagate_covariance',
    'quat2dcm', 'radii_of_curvature', 'rot1', 'rot2', 'rot3', 'rotate_covariance',
    'rotate_covariance6', 'skew', 'split_seconds', 'transport_rate', 'unskew', 'WGS84',
]


# Where the names above live, searched in this order on first use.
_MODULES = ('covariance', 'frames', 'geoid', 'gravity', 'rotations', 'wgs84')


def __getattr__(name: str) -> object:
    if name in __all__:
        for module in _MODULES:
            home = import_module(f'.{module}', __name__)
            if hasattr(home, name):
                value = getattr(home, name)
                globals()[name] = value
                return value
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
