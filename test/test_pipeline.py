"""The Pipeline: one decision per message, for CDR bytes and message objects alike.

Driven through its public API, as the node and convert_bag drive it. The fuzz corpus
(10,000 valid and malformed messages) through bytes and through objects must give the same
outputs, every field bit for bit (the alignment padding aside: rclpy leaves it unset, the
codec writes zeros), and the same drops and counts; big-endian input the same outputs as
little-endian; each class of bad input its reason and detail.
"""

from __future__ import annotations

from collections import Counter
import dataclasses
import functools
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu

from frame_converter import _cdr, _pipeline, _state
from frame_converter.converter import Fix, Settings
from frame_converter.pipeline import Pipeline
from messages import make_imu, make_odom
from test_fuzz import make_cases, ORIGIN

# imu_orientation_reference ecef: the corpus' drops are its messages' own (below, the
# REP 145 reading, where a sensor-framed Imu also needs the local-level axes at its fix).
VALUES = {'latitude': ORIGIN[0], 'longitude': ORIGIN[1], 'altitude': ORIGIN[2],
          'outputs': ['eci', 'ned', 'enu'], 'max_odom_age': 1.0,
          'imu_orientation_reference': 'ecef'}
MODES = [{}, {'ned_mode': 'local_level', 'twist_frame': 'parent'}, {'eci_model': 'gcrs'},
         {'imu_orientation_reference': 'enu'}, {'imu_orientation_reference': 'ned'}]
R = [4_000_000.0, 3_000_000.0, 4_000_000.0]   # m, r_eb^e of a valid Odometry


def make(**values: Any) -> Pipeline:
    return Pipeline.from_values({**VALUES, **values})


def fields(topic: str, msg: Any) -> tuple[Any, ...]:
    """Every field of an output: stamp, frame ids and the numbers' bits."""
    data = msg if isinstance(msg, bytes) else serialize_message(msg)
    decoded = (_cdr.decode_odometry if topic.endswith('odom') else _cdr.decode_imu)(data)
    assert decoded[0] == _cdr.OK
    return (topic, *decoded[1:-1], decoded[-1].tobytes())


def feed(pipeline: Pipeline, messages: list[Any]) -> list[tuple[Any, ...]]:
    sent = []
    for msg in messages:
        odometry = isinstance(msg, Odometry) or (not isinstance(msg, Imu) and msg[1:2] and
                                                 _cdr.decode_odometry(msg)[0] == _cdr.OK)
        kind = 'odom' if odometry else 'imu'
        fed = (pipeline.odometry if odometry else pipeline.imu)(msg)
        sent += [fields(f'{o}/{kind}', out) for o, out in zip(pipeline.outputs, fed.outputs)
                 if out is not None]
    return sent


def counters(pipeline: Pipeline) -> tuple[Any, ...]:
    return (pipeline.received, pipeline.published, pipeline.dropped, pipeline.skipped,
            pipeline.waiting_for_origin, pipeline.noted, pipeline.fix_published)


@pytest.mark.parametrize('values', MODES)
def test_bytes_and_objects_take_the_same_decision(values):
    cases = make_cases(np.random.default_rng(7))
    raw, objects = make(**values), make(**values)
    sent_raw = feed(raw, [serialize_message(c.msg) for c in cases])
    sent_objects = feed(objects, [c.msg for c in cases])
    assert len(sent_raw) == len(sent_objects) > 1000
    for k, (a, b) in enumerate(zip(sent_raw, sent_objects)):
        assert a == b, k
    assert counters(raw) == counters(objects) and sum(raw.dropped.values()) > 1000
    # Every drop the corpus means, under its reason (a polar position only in local level).
    want = Counter(c.reason for c in cases if c.reason is not None)
    if values.get('ned_mode') != 'local_level':
        del want['degenerate_position']
    if values.get('imu_orientation_reference', 'ecef') != 'ecef':
        # The Imus after a fix near the Earth's centre, whose local-level axes are undefined.
        assert raw.dropped['degenerate_position'] > 0
        del raw.dropped['degenerate_position']
    assert raw.dropped == want


def test_objects_give_objects_and_bytes_give_bytes():
    pipeline = make()
    odom = make_odom(R, t=1.0)
    assert all(isinstance(o, Odometry) for o in pipeline.odometry(odom).outputs)
    assert all(isinstance(o, bytes)
               for o in pipeline.odometry(serialize_message(odom)).outputs)
    assert pipeline.published == Counter({'eci/odom': 2, 'ned/odom': 2, 'enu/odom': 2})


def test_big_endian_input_converts_as_little_endian():
    # rosbags writes big-endian CDR; rclpy's serialisation is little-endian.
    store = get_typestore(Stores.ROS2_JAZZY)
    cases = [c for c in make_cases(np.random.default_rng(11))[:400] if c.reason is None]
    little, big = make(), make()
    for case in cases:
        typename = 'nav_msgs/msg/Odometry' if isinstance(case.msg, Odometry) \
            else 'sensor_msgs/msg/Imu'
        data = serialize_message(case.msg)
        swapped = bytes(store.serialize_cdr(store.deserialize_cdr(data, typename), typename,
                                            little_endian=False))
        assert swapped[1] == 0 and data[1] == 1    # CDR_BE, CDR_LE
        assert feed(big, [swapped]) == feed(little, [data])
    assert sum(little.published.values()) > 200 and counters(big) == counters(little)
    assert not big.dropped


def test_truncated_bytes_are_a_counted_drop_and_the_next_converts():
    pipeline = make()
    data = serialize_message(make_odom(R, t=1.0))
    for cut in (0, 3, 4, 20, len(data) // 2, len(data) - 8):
        fed = pipeline.odometry(data[:cut])
        assert fed.dropped is not None and fed.dropped.reason == 'malformed'
        assert fed.outputs == ()
    assert pipeline.odometry(data + b'\xff' * 64).dropped.detail == \
        'bytes follow the message beyond its alignment padding'
    assert pipeline.dropped == Counter(malformed=7) and not pipeline.fix.valid
    assert len(pipeline.odometry(data).outputs) == 3 and pipeline.fix.valid


@pytest.mark.parametrize('data', [b'', b'\x00', b'\x00\x01\x00\x00', b'\x01' * 400])
def test_bytes_that_are_no_message_are_malformed(data):
    pipeline = make()
    assert pipeline.odometry(data).dropped.reason == 'malformed'
    assert pipeline.imu(data).dropped.reason == 'malformed'
    assert not pipeline.fix.valid


def test_other_buffers_convert_as_bytes_do():
    data = serialize_message(make_odom(R, t=1.0))
    want = make().odometry(data).outputs
    for other in (bytearray(data), memoryview(data)):
        assert make().odometry(other).outputs == want
    # A buffer that is not contiguous is no message: counted, never raised.
    pipeline = make()
    assert pipeline.odometry(memoryview(data)[::2]).dropped.reason == 'internal_error'


# max_odom_age (s) and the largest stamp difference (ns) that still uses the fix: exact in
# nanoseconds, and not (0.1234567891234 s is 123456789.1234 ns).
@pytest.mark.parametrize('age, limit', [(0.25, 250_000_000), (0.1234567891234, 123_456_789)])
@pytest.mark.parametrize('serialized', [True, False])
def test_a_fix_max_odom_age_old_is_used_and_one_nanosecond_more_is_not(age, limit,
                                                                      serialized):
    pipeline = make(max_odom_age=age)
    odom = make_odom(R, t=(100, 5))
    pipeline.odometry(serialize_message(odom) if serialized else odom)
    start = 100 * 10**9 + 5
    for late in (limit, limit + 1, -limit, -limit - 1):
        imu = make_imu(a=[0.1, 0.2, 0.3], t=divmod(start + late, 10**9))
        pipeline.imu(serialize_message(imu) if serialized else imu)
    assert pipeline.skipped == Counter(eci=2)   # the ECI acceleration needs the fix
    assert pipeline.published['eci/imu'] == 2 and pipeline.published['ned/imu'] == 4


@functools.cache
def _valid_messages() -> tuple[tuple[type, bytes], ...]:
    # 20 valid messages of the corpus, as (type, CDR) to make fresh objects of per test.
    valid = [c.msg for c in make_cases(np.random.default_rng(19))[:200] if c.reason is None]
    return tuple((type(m), serialize_message(m)) for m in valid[:20])


@pytest.mark.parametrize('values', MODES)
@pytest.mark.parametrize('sec', [-2**31, -2**31 + 7, -61, -60, -1, 0, 59, 2**31 - 1])
def test_extreme_stamps_convert_alike_from_bytes_and_objects(values, sec):
    # The GCRS minute of sec = -2^31 lies below the int32 range.
    valid = [deserialize_message(data, t) for t, data in _valid_messages()]
    for msg in valid:
        msg.header.stamp.sec = sec
    raw, objects = make(**values), make(**values)
    sent = feed(raw, [serialize_message(m) for m in valid])
    assert len(sent) > 10 and sent == feed(objects, valid)
    assert counters(raw) == counters(objects) and not raw.dropped


# One test per class of bad input: the reason and the words that say it.
BAD = [
    ('odom', {'frame_id': 'map'}, 'wrong_frame_id', "header.frame_id 'map' is not 'earth'"),
    ('odom', {'child_frame_id': ''}, 'wrong_frame_id', "child_frame_id '' names no body"),
    ('odom', {'child_frame_id': 'earth'}, 'wrong_frame_id',
     "child_frame_id 'earth' names no body"),
    ('odom', {'nanosec': 10**9}, 'bad_stamp', 'nanosec 1000000000 is outside [0, 1e9)'),
    ('odom', {'r': [np.nan, 0.0, 0.0]}, 'non_finite', 'r is not finite'),
    ('odom', {'pose_cov': np.full(36, np.inf)}, 'non_finite', 'pose covariance is not finite'),
    ('odom', {'q_xyzw': [0.0, 0.0, 0.0, 0.0]}, 'bad_quaternion',
     'quaternion norm 1 away from 1 exceeds the tolerance 0.001'),
    ('odom', {'r': [10.0, 0.0, 0.0], 'local': True}, 'degenerate_position',
     'r_eb_e is within 100 km of the Earth centre: latitude is undefined'),
    ('odom', {'r': [0.0, 0.0, 6.4e6], 'local': True}, 'degenerate_position',
     'on the polar axis the NED axes are undefined'),
    # ECI axes turned by 45 degrees (t = pi/4 / omega_ie), where v_x + v_y overflows.
    ('odom', {'r': [6.4e6, 0.0, 0.0], 'v': [1.7e308, 1.7e308, 0.0], 't': 10_770.0},
     'non_finite_result', 'the conversion overflows'),
    ('imu', {'frame_id': ''}, 'wrong_frame_id', 'header.frame_id is empty'),
    ('imu', {'nanosec': 2**32 - 1}, 'bad_stamp', 'nanosec 4294967295 is outside [0, 1e9)'),
    ('imu', {'a': [0.0, np.inf, 0.0]}, 'non_finite', 'linear acceleration is not finite'),
    ('imu', {'q_xyzw': [0.0, 0.0, 0.0, 2.0]}, 'bad_quaternion',
     'quaternion norm 1 away from 1 exceeds the tolerance 0.001'),
]


def _bad(kind: str, change: dict[str, Any]) -> Any:
    change = dict(change)
    change.pop('local', None)
    frame_id = change.pop('frame_id', 'earth')
    child = change.pop('child_frame_id', 'base_link')
    nanosec = change.pop('nanosec', None)
    if kind == 'odom':
        msg = make_odom(change.pop('r', R), **change)
        msg.child_frame_id = child
    else:
        msg = make_imu(**{'a': [0.1, 0.2, 0.3], **change})
    msg.header.frame_id = frame_id
    if nanosec is not None:
        msg.header.stamp.nanosec = nanosec
    return msg


@pytest.mark.parametrize('serialized', [True, False])
@pytest.mark.parametrize('kind, change, reason, detail', BAD,
                         ids=[f'{k}-{r}-{i}' for i, (k, _, r, _) in enumerate(BAD)])
def test_each_bad_input_is_dropped_with_its_reason(kind, change, reason, detail, serialized):
    pipeline = make(ned_mode='local_level' if change.get('local') else 'fixed')
    msg = _bad(kind, change)
    fed = (pipeline.odometry if kind == 'odom' else pipeline.imu)(
        serialize_message(msg) if serialized else msg)
    assert fed.dropped is not None and fed.outputs == ()
    assert (fed.dropped.reason, fed.dropped.detail) == (reason, detail)
    assert pipeline.dropped == Counter({reason: 1}) and not pipeline.fix.valid


def test_first_fix_becomes_the_origin_and_reset_waits_again():
    pipeline = make(origin='first_fix', outputs=['eci', 'ned'])
    assert pipeline.awaiting_origin
    imu = pipeline.imu(make_imu(w=[0.0, 0.0, 0.1], t=1.0, frame_id='imu_link'))
    assert imu.waiting == ('ned',) and imu.outputs[1] is None and imu.outputs[0] is not None
    fed = pipeline.odometry(make_odom(R, t=2.0))
    assert fed.origin is pipeline.settings and not pipeline.awaiting_origin
    ned = fed.outputs[1].pose.pose.position
    assert abs(ned.x) + abs(ned.y) + abs(ned.z) < 1e-8   # m: the fix is its own origin
    assert pipeline.reset_origin() == (
        True, 'the next valid Odometry becomes the NED/ENU origin')
    assert pipeline.awaiting_origin
    assert pipeline.waiting_for_origin == Counter({'ned/imu': 1})


@pytest.mark.parametrize('serialized', [False, True])
def test_what_waits_for_the_origin_is_counted_once(serialized):
    # The origin awaited takes the Python path, which counts each message once its Fed is
    # final: held outputs as waiting, the others and the refeed after the origin published.
    pipeline = make(origin='first_fix', outputs=['eci', 'ned'], fix_output=True)
    wrap = serialize_message if serialized else (lambda m: m)
    pipeline.imu(wrap(make_imu(w=[0.0, 0.0, 0.1], t=1.0, frame_id='imu_link')))
    bad = make_odom(R, t=1.5)
    bad.header.frame_id = 'map'
    assert pipeline.odometry(wrap(bad)).dropped.reason == 'wrong_frame_id'
    fed = pipeline.odometry(wrap(make_odom(R, t=2.0)))
    assert fed.origin is not None and fed.fix is not None and not fed.plain
    assert pipeline.received == Counter(odom=2, imu=1)
    assert pipeline.published == Counter({'eci/imu': 1, 'eci/odom': 1, 'ned/odom': 1})
    assert pipeline.waiting_for_origin == Counter({'ned/imu': 1})
    assert pipeline.fix_published == 1 and pipeline.dropped == Counter(wrong_frame_id=1)


def test_the_counts_carry_on_across_configurations():
    pipeline = make(outputs=['eci', 'ned'])
    odom = serialize_message(make_odom(R, t=1.0))
    fed = pipeline.odometry(odom)
    assert fed.plain and fed.dropped is None and len(fed.outputs) == 2
    pipeline.configure(dataclasses.replace(pipeline.settings, outputs=('ned', 'enu')))
    pipeline.odometry(odom)
    pipeline.imu(serialize_message(make_imu(w=[0.0, 0.0, 0.1], t=1.0)))
    assert pipeline.received == Counter(odom=2, imu=1)
    assert pipeline.published == Counter({'eci/odom': 1, 'ned/odom': 2, 'enu/odom': 1,
                                          'ned/imu': 1, 'enu/imu': 1})


def test_a_drop_and_a_skip_are_not_plain():
    pipeline = make(outputs=['eci', 'ned'])
    imu = pipeline.imu(serialize_message(make_imu(a=[0.1, 0.2, 0.3], t=1.0)))
    assert imu.skipped == ('eci',) and not imu.plain   # ECI's acceleration needs a fix
    assert pipeline.skipped == Counter(eci=1) and pipeline.published == Counter({'ned/imu': 1})
    bad = make_odom(R, t=1.0)
    bad.header.stamp.nanosec = 10 ** 9 - 1
    bad.pose.pose.orientation.w = 2.0
    fed = pipeline.odometry(serialize_message(bad))
    assert fed.dropped.reason == 'bad_quaternion' and not fed.plain and fed.outputs == ()


def test_reset_origin_in_parameters_mode_is_refused():
    done, why = make().reset_origin()
    assert not done and "origin is 'parameters'" in why


@pytest.mark.parametrize('values, match', [
    ({'ecef_frame_id': 'earth\ud800'}, 'not UTF-8'),
    ({'eci_frame_id': 'e\0ci'}, 'NUL'),
    ({'ned_frame_id': 'x' * 70000}, 'NUL or is 65536 bytes'),
    ({'t0': 1e20}, 'beyond'),
    ({'enu_frame_id': 'eci'}, 'distinct'),
    ({'eci_frame_id': ''}, 'empty'),
    ({'origin': 'gps'}, 'origin must be one of'),
    ({'altitude': -2e4}, r'altitude -20000.0 is outside \[-10000, 1e\+08\]'),
])
def test_settings_the_decision_cannot_take_are_refused(values, match):
    with pytest.raises(ValueError, match=match):
        make(**values)


def test_a_frame_id_holding_the_replacement_character_converts():
    pipeline = make(ecef_frame_id='earth\ufffd')
    msg = make_odom(R, t=1.0)
    msg.header.frame_id = 'earth\ufffd'
    assert pipeline.odometry(serialize_message(msg)).dropped is None
    assert pipeline.odometry(msg).dropped is None


def test_the_decision_refuses_a_wrong_construction():
    settings = Settings(outputs=('eci', 'ned'))
    cfg, motion = settings.core, settings.motion
    names = ('eci', 'ned')
    with pytest.raises(ValueError, match='one name, frame id and row per output'):
        _pipeline.Stream(cfg, b'earth', names, (b'eci',), (0, 1), 0, motion, Fix())
    with pytest.raises(ValueError, match='one name, frame id and row per output'):
        _pipeline.Stream(cfg, b'earth', ('eci',), (b'eci', b'ned'), (0, 1), 0, motion, Fix())
    with pytest.raises(ValueError, match='frame ids are bytes'):
        _pipeline.Stream(cfg, b'earth', names, (b'eci', 3), (0, 1), 0, motion, Fix())
    with pytest.raises(ValueError, match='not an output'):
        _pipeline.Stream(cfg, b'earth', names, (b'eci', b'enu'), (0, 2), 0, motion, Fix())
    stream = settings.stream(Fix())
    with pytest.raises(ValueError, match='kind 3 is not'):
        stream.count(3)
    with pytest.raises(ValueError, match='needs its clock'):
        _state.EciMotion(True, 0.0, 0, 0, None, 0.0)
    with pytest.raises(ValueError, match='9 numbers where 8'):
        Fix(r=np.zeros(3), v_e=np.zeros(3), r_cov=np.zeros(8))


def test_feed_takes_either_kind_and_refuses_what_it_cannot_tell():
    pipeline = make()
    odom, imu = make_odom(R, t=1.0), make_imu(a=[0.1, 0.2, 0.3], t=1.0)
    assert len(pipeline.feed(odom).outputs) == 3 and len(pipeline.feed(imu).outputs) == 3
    assert pipeline.feed(serialize_message(imu), 'imu').dropped is None
    with pytest.raises(ValueError, match='need their kind'):
        pipeline.feed(serialize_message(odom))
    from sensor_msgs.msg import NavSatFix
    assert pipeline.feed(NavSatFix()).dropped.reason == 'wrong_frame_id'   # a frame-less fix
    with pytest.raises(ValueError, match="not 'gps'"):
        pipeline.feed(serialize_message(odom), 'gps')
    with pytest.raises(ValueError, match='str'):
        pipeline.feed('odom')
    assert pipeline.received == Counter(odom=1, imu=2, gnss=1)


def test_a_navsatfix_leaves_a_fresh_odometry_its_velocity():
    from sensor_msgs.msg import NavSatFix
    pipeline = make()
    pipeline.odometry(make_odom(R, v=[1.0, 2.0, 3.0], t=1.0))
    imu = make_imu(a=[0.1, 0.2, 0.3], t=1.1)   # ECEF-framed: its ECI output needs v
    assert pipeline.imu(imu).skipped == ()
    fix = NavSatFix()
    fix.header.frame_id, fix.header.stamp.sec, fix.latitude, fix.longitude = 'gps', 1, 35.0, 139.0
    assert pipeline.navsatfix(fix).dropped is None
    assert pipeline.imu(imu).skipped == ()              # the Odometry's fix is still the fix
    np.testing.assert_array_equal(pipeline.fix.v_e, [1.0, 2.0, 3.0])
    fix.header.stamp.sec = 5                            # no Odometry within max_odom_age
    assert pipeline.navsatfix(fix).dropped is None
    assert pipeline.fix.v_e is None and pipeline.imu(make_imu(a=[0.1, 0.2, 0.3], t=5.0)).skipped


@pytest.mark.parametrize('serialized', [True, False])
@pytest.mark.parametrize('frame_id, values', [
    ('imu_link', {'imu_orientation_reference': 'enu'}),    # a raw IMU's imu/data_raw
    ('imu_link', {'imu_orientation_reference': 'enu', 'ned_mode': 'local_level'}),
    ('earth', {}),                                         # ECEF-framed
])
def test_an_all_zero_orientation_is_none_and_noted(serialized, frame_id, values):
    # Converted as the same Imu whose covariance's element 0 says "none" (-1): every output
    # bit for bit, its orientation zero and element 0 of its covariance -1; noted once.
    wrap = serialize_message if serialized else (lambda m: m)
    q_cov = np.diag([0.01, 0.02, 0.03])
    odom = make_odom(R, v=[1.0, 2.0, 3.0], t=1.0, pose_cov=np.eye(6), twist_cov=np.eye(6))

    def imu(cov0: float) -> Imu:
        msg = make_imu(q_xyzw=(0.0, 0.0, 0.0, 0.0), w=[0.01, 0.02, 0.3], a=[0.1, 0.2, 9.8],
                       t=1.1, frame_id=frame_id, q_cov=q_cov, w_cov=np.eye(3) * 1e-6,
                       a_cov=np.eye(3) * 1e-4)
        msg.orientation_covariance[0] = cov0
        return msg

    zero, none = make(**values), make(**values)
    for pipeline in (zero, none):
        pipeline.odometry(wrap(odom))
    got = zero.imu(wrap(imu(q_cov[0, 0])))
    want = none.imu(wrap(imu(-1.0)))
    assert got.dropped is None and len(got.outputs) == 3 and None not in got.outputs
    assert [fields(f'{o}/imu', x) for o, x in zip(zero.outputs, got.outputs)] == \
        [fields(f'{o}/imu', x) for o, x in zip(none.outputs, want.outputs)]
    for out in got.outputs:
        msg = out if isinstance(out, Imu) else deserialize_message(out, Imu)
        o = msg.orientation
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 0.0)
        assert msg.orientation_covariance[0] == -1.0
        assert list(msg.orientation_covariance[1:]) == list(q_cov.ravel()[1:])
    assert zero.noted == Counter(imu_without_orientation=1) and none.noted == Counter()
    assert zero.dropped == none.dropped == Counter()


def test_an_all_zero_orientation_under_kinematic_outputs_is_no_orientation():
    # What needs an orientation follows the rule for an Imu without one; any other
    # non-unit quaternion stays bad_quaternion.
    pipeline = make(imu_orientation_reference='enu', imu_outputs='kinematic')
    pipeline.odometry(make_odom(R, t=1.0))
    zero = pipeline.imu(make_imu(q_xyzw=(0.0, 0.0, 0.0, 0.0), a=[0.0, 0.0, 9.8], t=1.1,
                                 frame_id='imu_link'))
    assert zero.dropped.reason == 'no_orientation'
    tiny = pipeline.imu(make_imu(q_xyzw=(0.0, 0.0, 0.0, 1e-9), a=[0.0, 0.0, 9.8], t=1.1,
                                 frame_id='imu_link'))
    assert tiny.dropped.reason == 'bad_quaternion'
    assert pipeline.noted == Counter()
