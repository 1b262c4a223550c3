"""The node's geographic services, with robot_localization's types, as navsat_transform's.

`fromLL` (robot_localization/srv/FromLL: a geographic_msgs/GeoPoint to a point in the
node's ENU frame, REP 103's `map` axes fixed at the current origin), `fromLLArray` (the same
for many), `toLL` (ToLL, the inverse) and `datum` (SetDatum: the origin from a GeoPose's
position, set through the latitude/longitude/altitude parameters, which then show it),
so that Nav2's GPS waypoint follower and any navsat_transform client use the node
unchanged. Names are relative: remaps and namespaces apply.

A response cannot carry a refusal: a point that cannot be converted (NaN, a latitude
beyond +-90 deg, an altitude beyond the node's range, an origin still awaited) is answered
with NaN coordinates, and the log says why, in one line per call. The conversions are
`frames.geodetic2enu` / `frames.enu2geodetic`; degrees become radians here, at the
boundary of the messages.

Where robot_localization's or geographic_msgs' interfaces cannot be imported, the node runs
without these services (`UNAVAILABLE` says why; the node says it in one line at start).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from rclpy.parameter import Parameter

from .converter import ALTITUDE_RANGE
from .frames import enu2geodetic, geodetic2enu
from .geoid import msl2ellipsoid
from .pipeline import Pipeline

__all__ = ['GeographicServices', 'geographic_services', 'll_refusal', 'map_refusal',
           'reexpressed_altitude', 'UNAVAILABLE']

try:
    from geographic_msgs.msg import GeoPoint
    from geometry_msgs.msg import Point
    from robot_localization.srv import FromLL, FromLLArray, SetDatum, ToLL
    UNAVAILABLE: str | None = None
except ImportError as exc:
    UNAVAILABLE = (f'no fromLL, toLL or datum services: {exc} (install robot_localization '
                   'and geographic_msgs, or build them with interfaces/install_interfaces.sh)')

NAN3 = (math.nan, math.nan, math.nan)


def ll_refusal(latitude: float, longitude: float, altitude: float) -> str | None:
    """Return why a geographic point (degrees, metres) cannot be converted, or None."""
    if not all(map(math.isfinite, (latitude, longitude, altitude))):
        return 'a coordinate is not finite'
    if abs(latitude) > 90.0:
        return f'latitude {latitude} deg is beyond +-90'
    low, high = ALTITUDE_RANGE
    if not low <= altitude <= high:
        return f"altitude {altitude} m is beyond the node's range [{low:g}, {high:g}] m"
    return None


def map_refusal(x: float, y: float, z: float) -> str | None:
    """Return why an ENU point (metres) cannot be converted, or None."""
    if not all(map(math.isfinite, (x, y, z))):
        return 'a coordinate is not finite'
    return None


def reexpressed_altitude(before: Any, after: Any) -> tuple[float, str]:
    """Return the origin's altitude above `after`'s altitude_reference, as `before` had it.

    before, after: converter.Settings across a change of altitude_reference alone; returns
    the altitude parameter's new value (m) and the words that say the change.
    """
    h = before.ellipsoid_altitude
    altitude = after.geographic_height(before.lat0, before.lon0, h)
    names = {'ellipsoid': 'the WGS-84 ellipsoid', 'msl': 'mean sea level (EGM96)'}
    return altitude, (f'altitude_reference {after.altitude_reference}: the origin stays, its '
                      f'altitude {before.altitude} m above {names[before.altitude_reference]} '
                      f'is {altitude:.3f} m above {names[after.altitude_reference]}')


def geographic_services(node: Any, pipeline: Pipeline) -> GeographicServices | None:
    """Return the services made on `node`, or None where they cannot be (said in one line)."""
    if UNAVAILABLE is not None:
        node.get_logger().info(UNAVAILABLE)
        return None
    return GeographicServices(node, pipeline)


class GeographicServices:
    """fromLL, fromLLArray, toLL and datum on `node`, at the origin of `pipeline`."""

    def __init__(self, node: Any, pipeline: Pipeline) -> None:
        self._node = node
        self._pipeline = pipeline
        node.create_service(FromLL, 'fromLL', self._from_ll)
        node.create_service(FromLLArray, 'fromLLArray', self._from_ll_array)
        node.create_service(ToLL, 'toLL', self._to_ll)
        node.create_service(SetDatum, 'datum', self._datum)

    def _origin(self, service: str) -> tuple[float, float, float] | None:
        # The origin in use (rad, rad, m), or None (said) while it is awaited.
        if self._pipeline.awaiting_origin:
            self._say(service, 'the origin waits for the first fix (origin: first_fix); '
                      'answered NaN')
            return None
        s = self._pipeline.settings
        return s.lat0, s.lon0, s.ellipsoid_altitude

    def _say(self, service: str, words: str) -> None:
        self._node.get_logger().warning(f'{service}: {words}')

    def to_map(self, service: str,
               points: Sequence[tuple[float, float, float]]) -> list[tuple[float, ...]]:
        """ENU points (m) of geographic points (deg, deg, m); NaN where refused (said)."""
        origin = self._origin(service)
        if origin is None:
            return [NAN3] * len(points)
        out: list[tuple[float, ...]] = [NAN3] * len(points)
        good = []
        for k, point in enumerate(points):
            why = ll_refusal(*point)
            if why is None:
                good.append(k)
            else:
                self._say(service, f'point {k} refused, answered NaN: {why}')
        if good:
            ll = np.array([points[k] for k in good], dtype=float)
            lat, lon = np.radians(ll[:, 0]), np.radians(ll[:, 1])
            if self._pipeline.settings.altitude_reference == 'msl':
                ll[:, 2] = msl2ellipsoid(lat, lon, ll[:, 2])
            enu = geodetic2enu(lat, lon, ll[:, 2], *origin)
            for k, row in zip(good, enu.reshape(-1, 3)):
                out[k] = tuple(float(v) for v in row)
        return out

    def _from_ll(self, request: Any, response: Any) -> Any:
        p = request.ll_point
        (x, y, z), = self.to_map('fromLL', [(p.latitude, p.longitude, p.altitude)])
        response.map_point = Point(x=x, y=y, z=z)
        return response

    def _from_ll_array(self, request: Any, response: Any) -> Any:
        points = [(p.latitude, p.longitude, p.altitude) for p in request.ll_points]
        response.map_points = [Point(x=x, y=y, z=z)
                               for x, y, z in self.to_map('fromLLArray', points)]
        return response

    def _to_ll(self, request: Any, response: Any) -> Any:
        p = request.map_point
        lat = lon = alt = math.nan
        origin = self._origin('toLL')
        why = map_refusal(p.x, p.y, p.z)
        if origin is not None and why is not None:
            self._say('toLL', f'point refused, answered NaN: {why}')
        elif origin is not None:
            try:
                la, lo, h = enu2geodetic([p.x, p.y, p.z], *origin)
            except ValueError as exc:   # within 100 km of the Earth's centre
                self._say('toLL', f'point refused, answered NaN: {exc}')
            else:
                lat, lon = math.degrees(float(la)), math.degrees(float(lo))
                alt = self._pipeline.settings.geographic_height(float(la), float(lo), float(h))
        response.ll_point = GeoPoint(latitude=lat, longitude=lon, altitude=alt)
        return response

    def _datum(self, request: Any, response: Any) -> Any:
        p = request.geo_pose.position
        why = ll_refusal(p.latitude, p.longitude, p.altitude)
        if why is None and abs(p.longitude) > 180.0:
            why = f'longitude {p.longitude} deg is beyond +-180'
        if why is None:
            # As the parameters set it (they then show it): one event, checked as theirs.
            result = self._node.set_parameters_atomically([
                Parameter('latitude', value=float(p.latitude)),
                Parameter('longitude', value=float(p.longitude)),
                Parameter('altitude', value=float(p.altitude))])
            why = None if result.successful else str(result.reason)
        if why is not None:
            self._say('datum', f'refused, the origin unchanged: {why}')
        return response
