"""altitude_reference msl: every geographic height the node reads or writes above EGM96.

The same points given as heights above mean sea level (an MSL origin, MSL NavSatFix) give
the same NED, ENU and ECI outputs as given above the ellipsoid; the `fix` output, a
first-fix origin and the services say heights above mean sea level; a bad word is refused
with the choices; a switch at run time keeps the origin and restates its altitude once.
Against the geoid heights of frame_converter.geoid (NGA's test points in test_geoid.py).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from geographic_msgs.msg import GeoPoint
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from robot_localization.srv import FromLL

import frame_converter as fc
from frame_converter import bag
from frame_converter.geographic import reexpressed_altitude
from frame_converter.pipeline import Pipeline, settings_from
from messages import make_odom, vec
from node_harness import Harness
from test_bag import read_bag, write_bag
from test_geographic import call
from test_gnss import navsatfix

ROOT = Path(__file__).resolve().parents[1]
ORIGIN = (48.1, 11.6, 500.0)   # deg, deg, m above the ellipsoid
POINTS = [(48.2, 11.7, 530.0), (47.9, 11.2, 2900.0), (48.1, 11.6, 480.0)]
VALUES = {'outputs': ['eci', 'ned', 'enu'], 'max_odom_age': 1.0, 'fix_output': True}
# m: H + N and h - N cost an ulp or two of h, and the ECEF position a few of |r|.
POSITION_TOL = 1e-8


def n_at(lat: float, lon: float) -> float:
    """EGM96's geoid height N (m) at latitude, longitude in degrees."""
    return float(fc.geoid_height(math.radians(lat), math.radians(lon)))


def pipeline(reference: str, **values: Any) -> Pipeline:
    lat, lon, h = ORIGIN
    altitude = h - n_at(lat, lon) if reference == 'msl' else h
    return Pipeline.from_values({**VALUES, 'latitude': lat, 'longitude': lon,
                                 'altitude': altitude, 'altitude_reference': reference,
                                 **values})


@pytest.mark.parametrize('lat, lon, h', POINTS)
def test_msl_origin_and_fixes_give_the_outputs_of_the_same_points_above_the_ellipsoid(
        lat, lon, h):
    ellipsoid, msl = pipeline('ellipsoid'), pipeline('msl')
    a = ellipsoid.navsatfix(navsatfix(lat, lon, h))
    b = msl.navsatfix(navsatfix(lat, lon, h - n_at(lat, lon)))
    assert a.dropped is None and b.dropped is None
    for x, y in zip(a.outputs, b.outputs):
        np.testing.assert_allclose(vec(y.pose.pose.position), vec(x.pose.pose.position),
                                   rtol=0, atol=POSITION_TOL)
    # The geoid is tens of metres here: the test could not pass with it left out.
    assert abs(n_at(lat, lon)) > 40.0


def test_the_fix_of_an_odometry_says_its_height_above_mean_sea_level():
    lat, lon, h = POINTS[1]
    r = fc.geodetic2ecef(math.radians(lat), math.radians(lon), h)
    for reference, want in (('ellipsoid', h), ('msl', h - n_at(lat, lon))):
        fix = pipeline(reference).odometry(make_odom(r, t=(7, 5))).fix
        assert (fix.latitude, fix.longitude) == pytest.approx((lat, lon), abs=1e-12)
        assert fix.altitude == pytest.approx(want, abs=POSITION_TOL)


@pytest.mark.parametrize('kind', ['odom', 'gnss'])
def test_a_first_fix_origin_is_said_above_mean_sea_level(kind):
    lat, lon, h = POINTS[0]
    p = pipeline('msl', origin='first_fix')
    if kind == 'odom':
        fed = p.odometry(make_odom(fc.geodetic2ecef(math.radians(lat), math.radians(lon), h),
                                   t=(7, 0)))
    else:
        fed = p.navsatfix(navsatfix(lat, lon, h - n_at(lat, lon)))
    assert fed.origin is not None
    assert fed.origin.altitude == pytest.approx(h - n_at(lat, lon), abs=POSITION_TOL)
    # The origin itself is the point, whatever its altitude is said above.
    np.testing.assert_allclose(vec(fed.outputs[1].pose.pose.position), 0.0, rtol=0,
                               atol=POSITION_TOL)


def test_an_altitude_reference_other_than_the_two_words_is_refused_with_the_choices():
    with pytest.raises(ValueError) as refused:
        settings_from({**VALUES, 'altitude_reference': 'geoid'})
    assert str(refused.value) == ("altitude_reference must be one of ('ellipsoid', 'msl'), "
                                  "got 'geoid'")


@pytest.fixture
def harness():
    made: list[Harness] = []

    def make(**parameters: Any) -> Harness:
        lat, lon, h = ORIGIN
        made.append(Harness({'latitude': lat, 'longitude': lon, 'altitude': h,
                             'outputs': ['eci', 'ned', 'enu'], **parameters}))
        return made[-1]

    yield make
    for h in made:
        h.close()


def test_the_node_refuses_a_bad_word_and_keeps_its_reference(harness):
    h = harness()
    result = h.node.set_parameters([Parameter('altitude_reference', value='geoid')])[0]
    assert not result.successful and "one of ('ellipsoid', 'msl')" in result.reason
    assert h.node.get_parameter('altitude_reference').value == 'ellipsoid'


def test_switching_at_run_time_keeps_the_origin_and_restates_its_altitude_once(harness):
    h = harness()
    lat, lon, alt = ORIGIN
    before = h.node.pipeline.settings.core.origin_ecef
    assert h.node.set_parameters([Parameter('altitude_reference', value='msl')])[0].successful
    assert h.node.get_parameter('altitude').value == pytest.approx(alt - n_at(lat, lon),
                                                                   abs=1e-6)
    np.testing.assert_allclose(h.node.pipeline.settings.core.origin_ecef, before, rtol=0,
                               atol=POSITION_TOL)
    # And back.
    assert h.node.set_parameters(
        [Parameter('altitude_reference', value='ellipsoid')])[0].successful
    assert h.node.get_parameter('altitude').value == pytest.approx(alt, abs=1e-6)


def test_the_services_take_and_give_heights_above_mean_sea_level(harness):
    lat, lon, h = POINTS[1]
    ellipsoid = harness()
    msl = harness(altitude_reference='msl', altitude=ORIGIN[2] - n_at(*ORIGIN[:2]))

    def from_ll(node: Harness, alt: float) -> tuple[float, float, float]:
        p = call(node, FromLL, 'fromLL', FromLL.Request(
            ll_point=GeoPoint(latitude=lat, longitude=lon, altitude=alt))).map_point
        return p.x, p.y, p.z

    np.testing.assert_allclose(from_ll(msl, h - n_at(lat, lon)), from_ll(ellipsoid, h),
                               rtol=0, atol=1e-6)


def test_the_switch_is_said_in_the_words_the_docs_show():
    lat, lon, h = ORIGIN
    before = settings_from({**VALUES, 'latitude': lat, 'longitude': lon, 'altitude': h})
    after = settings_from({**VALUES, 'latitude': lat, 'longitude': lon, 'altitude': h,
                           'altitude_reference': 'msl'})
    altitude, words = reexpressed_altitude(before, after)
    assert altitude == pytest.approx(h - n_at(lat, lon), abs=1e-9)
    assert words in (ROOT / 'docs' / 'heights.md').read_text()


def test_convert_bag_takes_altitude_reference_too(tmp_path):
    # A recording of MSL fixes converted with -p altitude_reference:=msl gives the NED
    # outputs of the same fixes above the ellipsoid converted as they are.
    lat0, lon0, h0 = ORIGIN
    runs = {}
    for reference in ('ellipsoid', 'msl'):
        shift = (lambda lat, lon: n_at(lat, lon)) if reference == 'msl' else \
            (lambda lat, lon: 0.0)
        records = [('/gnss/fix', 'sensor_msgs/msg/NavSatFix', serialize_message(
            navsatfix(lat, lon, h - shift(lat, lon), t=k)))
            for k, (lat, lon, h) in enumerate(POINTS, start=1)]
        source = write_bag(tmp_path / f'in_{reference}', 'mcap', records)
        out = tmp_path / f'out_{reference}'
        bag.run([str(source), str(out), '-p', f'altitude_reference:={reference}',
                 '-p', f'latitude:={lat0}', '-p', f'longitude:={lon0}',
                 '-p', f'altitude:={h0 - shift(lat0, lon0)}', '-p', 'outputs:=[ned]'])
        _, messages = read_bag(out)
        runs[reference] = [vec(deserialize_message(data, Odometry).pose.pose.position)
                           for topic, _, data in messages if topic == '/ned/gnss']
    assert len(runs['msl']) == len(POINTS)
    np.testing.assert_allclose(runs['msl'], runs['ellipsoid'], rtol=0, atol=POSITION_TOL)
