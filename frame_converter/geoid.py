"""Heights above mean sea level: EGM96's geoid, the model GNSS receivers and mavros use.

`geoid_height(lat, lon)` is the geoid undulation N (m), the height of the EGM96 geoid above
the WGS-84 ellipsoid, from -107 m (south of India) to +85 m (New Guinea); a height above
mean sea level H and a height above the ellipsoid h differ by it: h = H + N
(`msl2ellipsoid`), H = h - N (`ellipsoid2msl`). NavSatFix.altitude, Groves' h and every
height of the other modules are above the ellipsoid.

The grid is GeographicLib's egm96-5 (EGM96 to degree 360 at every 5 arc-minutes), kept as
`frame_converter/data/egm96_5.npz` (made by tools/make_egm96_grid.py, with its provenance),
loaded on first use (0.3 s, 37 MB), and read by bicubic interpolation (`_geoid.pxd`):
within 6 mm of GeographicLib's exact heights, 0.06 m of NGA's published test points.
Angles are radians, heights metres; scalars give a 0-d result, arrays of shape (N,) give
(N,).
"""

from __future__ import annotations

from functools import cache
import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ._compiled import core as _core
from ._arrays import as_scalars, batch, check_batch, FloatArray, unbatch

__all__ = ['GRID', 'grid', 'geoid_height', 'msl2ellipsoid', 'ellipsoid2msl']

GRID = Path(__file__).resolve().parent / 'data' / 'egm96_5.npz'


@cache
def grid() -> tuple[np.ndarray, float, float, float]:
    """Return the grid in metres (float32), its first latitude, longitude and step, rad."""
    with np.load(GRID) as data:
        # Stored as second differences of int16 centimetres (along longitude, then
        # latitude): two sums give the centimetres back, exactly.
        cm = np.cumsum(data['undulation_d2'].astype(np.int32), axis=0)
        np.cumsum(cm, axis=1, out=cm)
        lat, lon = data['latitudes'], data['longitudes']
    step = math.radians(float(lat[1] - lat[0]))
    return ((cm / 100.0).astype(np.float32), math.radians(float(lat[0])),
            math.radians(float(lon[0])), step)


def geoid_height(lat: ArrayLike, lon: ArrayLike) -> FloatArray:
    """EGM96 geoid height N (m) above the WGS-84 ellipsoid at latitude, longitude (rad).

    Raises ValueError for a latitude beyond +-pi/2 or a non-finite argument.
    """
    n, batched, (lat_, lon_) = batch((as_scalars(lat, 'lat'), 0), (as_scalars(lon, 'lon'), 0))
    if np.any(np.abs(lat_) > math.pi / 2):
        raise ValueError('lat must be within [-pi/2, pi/2] rad')
    values, lat0, lon0, step = grid()
    out = np.empty(n)
    _core.geoid_height(values, lat0, lon0, step, lat_, lon_, out)
    return unbatch(out, batched)


def msl2ellipsoid(lat: ArrayLike, lon: ArrayLike, height_msl: ArrayLike) -> FloatArray:
    """Height above the WGS-84 ellipsoid (m) of a height above mean sea level (m): H + N."""
    height = as_scalars(height_msl, 'height_msl')
    check_batch((height, 0), (as_scalars(lat, 'lat'), 0))
    return height + geoid_height(lat, lon)


def ellipsoid2msl(lat: ArrayLike, lon: ArrayLike, height: ArrayLike) -> FloatArray:
    """Height above mean sea level (m) of a height above the WGS-84 ellipsoid (m): h - N."""
    h = as_scalars(height, 'height')
    check_batch((h, 0), (as_scalars(lat, 'lat'), 0))
    return h - geoid_height(lat, lon)
