"""The geographic services (fromLL, fromLLArray, toLL, datum) and their library functions.

Against pymap3d's geodetic2enu / enu2geodetic (not our math): round trips within 1e-9 deg
and 1e-6 m, through in-process clients of robot_localization's types, as Nav2's GPS
waypoint follower calls them; every refusal answered NaN with the node unaffected; datum
moving the origin exactly as the parameters do.
"""

from __future__ import annotations

import math
from pathlib import Path
import re
from typing import Any

from geographic_msgs.msg import GeoPoint, GeoPose
from geometry_msgs.msg import Point
import numpy as np
import pymap3d
import pytest
from robot_localization.srv import FromLL, FromLLArray, SetDatum, ToLL
from sensor_msgs.msg import NavSatFix

from frame_converter import enu2geodetic, geodetic2enu
from frame_converter.converter import ALTITUDE_RANGE
from node_harness import Harness

ORIGIN = {'latitude': 45.07, 'longitude': 7.68, 'altitude': 239.0}   # deg, deg, m
CALL_TIMEOUT = 10.0   # s
# Waypoints as a GPS waypoint follower sends them (deg, deg, m): near, 5 km, 100 km away,
# far south-west, below the ellipsoid, and near the pole.
POINTS = [(45.0701, 7.6802, 240.0), (45.11, 7.72, 300.0), (45.9, 8.9, 1500.0),
          (-33.9, 151.2, 50.0), (45.07, 7.68, -80.0), (89.9, -40.0, 10.0)]
DEG = 1e-9    # deg, the round trips' tolerance on latitude and longitude
METRE = 1e-6  # m, on heights and ENU coordinates


@pytest.mark.parametrize('lat, lon, h', POINTS)
def test_geodetic2enu_is_pymap3ds_and_enu2geodetic_takes_it_back(lat, lon, h):
    lat0, lon0, h0 = ORIGIN.values()
    enu = geodetic2enu(math.radians(lat), math.radians(lon), h, math.radians(lat0),
                       math.radians(lon0), h0)
    # pymap3d in float64: the same WGS-84, another coding (its own ECEF and rotation).
    want = pymap3d.geodetic2enu(lat, lon, h, lat0, lon0, h0)
    np.testing.assert_allclose(enu, want, rtol=0, atol=METRE)
    back = enu2geodetic(enu, math.radians(lat0), math.radians(lon0), h0)
    assert abs(math.degrees(float(back[0])) - lat) < DEG
    assert abs(math.degrees(float(back[1])) - lon) < DEG
    assert abs(float(back[2]) - h) < METRE


def test_the_library_takes_arrays():
    ll = np.array(POINTS)
    lat0, lon0, h0 = (math.radians(ORIGIN['latitude']), math.radians(ORIGIN['longitude']),
                      ORIGIN['altitude'])
    enu = geodetic2enu(np.radians(ll[:, 0]), np.radians(ll[:, 1]), ll[:, 2], lat0, lon0, h0)
    assert enu.shape == (len(POINTS), 3)
    lat, lon, h = enu2geodetic(enu, lat0, lon0, h0)
    np.testing.assert_allclose(np.degrees(lat), ll[:, 0], rtol=0, atol=DEG)
    np.testing.assert_allclose(h, ll[:, 2], rtol=0, atol=METRE)


# --- the services ------------------------------------------------------------------------------

@pytest.fixture
def harness():
    made: list[Harness] = []

    def make(parameters: dict[str, Any] | None = None, **kwargs: Any) -> Harness:
        made.append(Harness({**ORIGIN, **(parameters or {})}, **kwargs))
        return made[-1]

    yield make
    for h in made:
        h.close()


def call(h: Harness, srv: Any, name: str, request: Any) -> Any:
    """Call the node's service `name` from the probe; return the response."""
    client = h.probe.create_client(srv, name)
    try:
        assert client.wait_for_service(timeout_sec=CALL_TIMEOUT), name
        future = client.call_async(request)
        h.executor.spin_until_future_complete(future, timeout_sec=CALL_TIMEOUT)
        assert future.done(), name
        return future.result()
    finally:
        h.probe.destroy_client(client)


def from_ll(h: Harness, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
    p = call(h, FromLL, 'fromLL', FromLL.Request(
        ll_point=GeoPoint(latitude=lat, longitude=lon, altitude=alt))).map_point
    return p.x, p.y, p.z


def to_ll(h: Harness, x: float, y: float, z: float) -> tuple[float, float, float]:
    p = call(h, ToLL, 'toLL', ToLL.Request(map_point=Point(x=x, y=y, z=z))).ll_point
    return p.latitude, p.longitude, p.altitude


def test_from_ll_and_to_ll_round_trip_against_pymap3d(harness):
    h = harness()
    lat0, lon0, h0 = ORIGIN.values()
    for lat, lon, alt in POINTS:
        got = from_ll(h, lat, lon, alt)
        want = pymap3d.geodetic2enu(lat, lon, alt, lat0, lon0, h0)
        np.testing.assert_allclose(got, want, rtol=0, atol=METRE)
        back = to_ll(h, *got)
        want_ll = pymap3d.enu2geodetic(*got, lat0, lon0, h0)
        assert abs(back[0] - lat) < DEG and abs(back[1] - lon) < DEG
        assert abs(back[2] - alt) < METRE
        assert abs(back[0] - want_ll[0]) < DEG and abs(back[2] - want_ll[2]) < METRE


def test_from_ll_array_answers_each_point_and_nan_for_a_bad_one(harness):
    h = harness()
    points = [POINTS[0], (math.nan, 7.0, 0.0), POINTS[1]]
    response = call(h, FromLLArray, 'fromLLArray', FromLLArray.Request(ll_points=[
        GeoPoint(latitude=a, longitude=b, altitude=c) for a, b, c in points]))
    got = [(p.x, p.y, p.z) for p in response.map_points]
    assert len(got) == 3 and all(math.isnan(v) for v in got[1])
    for k in (0, 2):
        assert got[k] == from_ll(h, *points[k])


@pytest.mark.parametrize('lat, lon, alt', [
    (math.nan, 7.6, 0.0), (91.0, 7.6, 0.0), (-90.5, 7.6, 0.0), (45.0, math.inf, 0.0),
    (45.0, 7.6, ALTITUDE_RANGE[1] * 2), (45.0, 7.6, ALTITUDE_RANGE[0] * 2)],
    ids=['nan', 'north_of_90', 'south_of_90', 'inf', 'too_high', 'too_low'])
def test_a_bad_point_is_answered_nan_and_the_node_goes_on(harness, lat, lon, alt):
    h = harness()
    assert all(math.isnan(v) for v in from_ll(h, lat, lon, alt))
    assert from_ll(h, ORIGIN['latitude'], ORIGIN['longitude'], ORIGIN['altitude']) == (
        0.0, 0.0, 0.0)


def test_to_ll_of_a_non_finite_point_is_nan(harness):
    h = harness()
    assert all(math.isnan(v) for v in to_ll(h, 1.0, math.nan, 0.0))
    assert to_ll(h, 0.0, 0.0, 0.0) == pytest.approx(tuple(ORIGIN.values()), abs=DEG)


def test_an_origin_still_awaited_answers_nan(harness):
    h = harness({'origin': 'first_fix'})
    assert all(math.isnan(v) for v in from_ll(h, *POINTS[0]))
    assert all(math.isnan(v) for v in to_ll(h, 1.0, 2.0, 3.0))


def datum(h: Harness, lat: float, lon: float, alt: float) -> None:
    call(h, SetDatum, 'datum', SetDatum.Request(geo_pose=GeoPose(
        position=GeoPoint(latitude=lat, longitude=lon, altitude=alt))))


def test_datum_moves_the_origin_as_the_parameters_do(harness):
    h = harness({'origin': 'first_fix'})
    h.listen('origin', NavSatFix)
    datum(h, 52.2, 0.12, 15.0)
    assert [h.node.get_parameter(k).value for k in ORIGIN] == [52.2, 0.12, 15.0]
    assert from_ll(h, 52.2, 0.12, 15.0) == (0.0, 0.0, 0.0)
    # The origin topic says it, as after `ros2 param set`.
    assert h.spin_until(lambda: any(m.latitude == 52.2 for m in h.inbox['origin']), 5.0)
    fix = [m for m in h.inbox['origin'] if m.latitude == 52.2][-1]
    assert (fix.longitude, fix.altitude) == (0.12, 15.0)
    # The same point through the parameters gives the same answer.
    other = harness({'latitude': 52.2, 'longitude': 0.12, 'altitude': 15.0})
    assert from_ll(h, *POINTS[1]) == from_ll(other, *POINTS[1])


@pytest.mark.parametrize('lat, lon, alt', [(math.nan, 0.0, 0.0), (45.0, 181.0, 0.0),
                                           (95.0, 0.0, 0.0)], ids=['nan', 'lon', 'lat'])
def test_a_bad_datum_is_refused_and_the_origin_unchanged(harness, lat, lon, alt):
    h = harness()
    datum(h, lat, lon, alt)
    assert [h.node.get_parameter(k).value for k in ORIGIN] == list(ORIGIN.values())
    assert not h.node.pipeline.awaiting_origin


def test_the_names_are_relative(harness):
    h = harness(namespace='/vehicle')
    names = {name for name, _ in h.node.get_service_names_and_types_by_node(
        h.node.get_name(), h.node.get_namespace())}
    assert {'/vehicle/fromLL', '/vehicle/fromLLArray', '/vehicle/toLL',
            '/vehicle/datum'} <= names


def test_the_docs_client_example_runs(harness):
    # docs/geographic.md's block, with the probe as its `node`.
    h = harness()
    text = (Path(__file__).resolve().parents[1] / 'docs' / 'geographic.md').read_text()
    block, = re.findall(r'```python\n(.*?)```', text, flags=re.S)
    namespace: dict[str, Any] = {'node': h.probe}
    exec(compile(block, 'docs/geographic.md', 'exec'), namespace)   # noqa: S102
    future = namespace['future']
    h.executor.spin_until_future_complete(future, timeout_sec=CALL_TIMEOUT)
    p = future.result().map_point
    want = pymap3d.geodetic2enu(45.0701, 7.6802, 240.0, *ORIGIN.values())
    np.testing.assert_allclose((p.x, p.y, p.z), want, rtol=0, atol=METRE)
