"""The node's serialized path against its message-object path, on the fuzz corpus.

The node subscribes raw: each message arrives as CDR bytes, is read by the compiled codec,
converted, and written back as CDR bytes. The same node also converts message objects (as
library users and older callers hand it them). Both are fed the same 10,000 valid and
malformed messages, in order, and must publish the same messages, every field bit for bit
(the alignment padding aside: rclpy leaves it unset, the codec writes zeros), and drop every
input for the same reason. Big-endian input must give the same outputs as little-endian.
"""

from __future__ import annotations

from collections import Counter
import dataclasses
from typing import Any

import numpy as np
import pytest
import rclpy
from rclpy.serialization import serialize_message
from rosbags.typesys import get_typestore, Stores

from frame_converter import _cdr, _core
from frame_converter.conversions import serialized_path
from frame_converter.converter import Settings
from frame_converter.node import FrameConverterNode
from test_fuzz import BIG_DEPTH, make_cases, ORIGIN


class Recording(FrameConverterNode):
    """The node with its publishing replaced by a record of (topic, CDR bytes)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.sent: list[tuple[str, bytes]] = []

    def _publish(self, publishers: dict[str, Any], kind: str,
                 messages: list[tuple[str, Any]]) -> None:
        for output, msg in messages:
            self.sent.append((f'{output}/{kind}', msg if isinstance(msg, bytes)
                              else serialize_message(msg)))
            self.published[f'{output}/{kind}'] += 1


@pytest.fixture
def make_node():
    made = []

    def make(**parameters: Any) -> Recording:
        context = rclpy.Context()
        rclpy.init(context=context)
        overrides = [rclpy.parameter.Parameter(k, value=v) for k, v in {
            'latitude': ORIGIN[0], 'longitude': ORIGIN[1], 'altitude': ORIGIN[2],
            'outputs': ['eci', 'ned', 'enu'], 'max_odom_age': 1.0, **BIG_DEPTH,
            **parameters}.items()]
        node = Recording(context=context, parameter_overrides=overrides,
                         start_parameter_services=False, enable_rosout=False)
        made.append((node, context))
        return node

    yield make
    for node, context in made:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def fields(topic: str, data: bytes) -> tuple[Any, ...]:
    """Every field of an output's CDR: stamp, frame ids and the numbers' bits."""
    decoded = (_cdr.decode_odometry if topic.endswith('odom') else _cdr.decode_imu)(data)
    assert decoded[0] == _cdr.OK
    return (topic, *decoded[1:-1], decoded[-1].tobytes())


def feed(node: Recording, cases: list[Any], serialized: bool) -> list[tuple[str, bytes]]:
    for case in cases:
        msg = serialize_message(case.msg) if serialized else case.msg
        if type(case.msg).__name__ == 'Odometry':
            node._on_odom(msg)
        else:
            node._on_imu(msg)
    return node.sent


@pytest.mark.parametrize('parameters', [
    {}, {'ned_mode': 'local_level', 'twist_frame': 'parent'}, {'eci_model': 'gcrs'}])
def test_serialized_path_equals_the_object_path(make_node, parameters):
    cases = make_cases(np.random.default_rng(7))
    raw, objects = make_node(**parameters), make_node(**parameters)
    sent_raw = feed(raw, cases, serialized=True)
    sent_objects = feed(objects, cases, serialized=False)
    assert len(sent_raw) == len(sent_objects) > 1000
    for k, (a, b) in enumerate(zip(sent_raw, sent_objects)):
        assert fields(*a) == fields(*b), k
    assert raw.dropped == objects.dropped and sum(raw.dropped.values()) > 1000
    assert raw.skipped == objects.skipped and raw.received == objects.received


def test_big_endian_input_converts_as_little_endian(make_node):
    # rosbags writes big-endian CDR; rclpy's serialisation is little-endian.
    store = get_typestore(Stores.ROS2_JAZZY)
    cases = [c for c in make_cases(np.random.default_rng(11))[:400] if c.reason is None]
    little, big = make_node(), make_node()
    for case in cases:
        name = type(case.msg).__name__
        typename = 'nav_msgs/msg/Odometry' if name == 'Odometry' else 'sensor_msgs/msg/Imu'
        data = serialize_message(case.msg)
        swapped = store.serialize_cdr(store.deserialize_cdr(data, typename), typename,
                                      little_endian=False)
        assert swapped[1] == 0 and data[1] == 1    # CDR_BE, CDR_LE
        for node, blob in ((little, data), (big, bytes(swapped))):
            (node._on_odom if name == 'Odometry' else node._on_imu)(blob)
    assert len(little.sent) > 200 and big.sent == little.sent   # both written by the codec
    assert not big.dropped and not little.dropped


def test_truncated_bytes_are_a_counted_drop_and_the_next_converts(make_node):
    node = make_node()
    case = next(c for c in make_cases(np.random.default_rng(5))
                if c.reason is None and type(c.msg).__name__ == 'Odometry')
    data = serialize_message(case.msg)
    for cut in (0, 3, 4, 20, len(data) // 2, len(data) - 8):
        node._on_odom(data[:cut])
    node._on_odom(data + b'\\xff' * 64)
    assert node.dropped == Counter(malformed=7)
    node._on_odom(data)
    assert len(node.sent) == 3 and node.dropped == Counter(malformed=7)


class Counted:
    """Stands in for a configuration's one-call path: counts what it converts and refuses."""

    def __init__(self, path: Any) -> None:
        self.path = path
        self.converted: Counter[str] = Counter()
        self.refused: Counter[str] = Counter()

    def _count(self, kind: str, result: Any) -> Any:
        (self.refused if result is None else self.converted)[kind] += 1
        return result

    def odometry(self, data: bytes, latest: Any) -> Any:
        return self._count('odom', self.path.odometry(data, latest))

    def imu(self, data: bytes, latest: Any) -> Any:
        return self._count('imu', self.path.imu(data, latest))


MODES = [{}, {'ned_mode': 'local_level', 'twist_frame': 'parent'}, {'eci_model': 'gcrs'}]


@pytest.mark.parametrize('parameters', MODES)
def test_one_call_converts_every_valid_message_and_refuses_every_drop(make_node, parameters):
    # The compiled path may only hand a message back when the checked path drops it; what
    # it converts must equal the checked path on the same bytes.
    cases = make_cases(np.random.default_rng(13))
    fast, checked = make_node(**parameters), make_node(**parameters)
    counted = Counted(fast.config.serialized)
    fast._config = dataclasses.replace(fast.config, serialized=counted)
    checked._config = dataclasses.replace(checked.config, serialized=None)
    assert feed(fast, cases, serialized=True) == feed(checked, cases, serialized=True)
    assert fast.dropped == checked.dropped and fast.skipped == checked.skipped
    refused = sum(counted.refused.values())
    assert refused == sum(checked.dropped.values()) > 1000
    assert sum(counted.converted.values()) == len(cases) - refused
    assert min(counted.converted.values()) > 1000   # both kinds


# max_odom_age (s) and the largest stamp difference (ns) that still uses the fix: exact in
# nanoseconds, and not (0.1234567891234 s is 123456789.1234 ns).
@pytest.mark.parametrize('age, limit', [(0.25, 250_000_000), (0.1234567891234, 123_456_789)])
def test_a_fix_max_odom_age_old_is_used_and_one_nanosecond_more_is_not(make_node, age, limit):
    case = next(c for c in make_cases(np.random.default_rng(3))
                if c.reason is None and type(c.msg).__name__ == 'Odometry')
    imu = next(c.msg for c in make_cases(np.random.default_rng(3))
               if c.reason is None and type(c.msg).__name__ == 'Imu'
               and c.msg.header.frame_id == 'earth')
    results = []
    for serialized in (True, False):
        node = make_node(max_odom_age=age)
        node._on_odom(serialize_message(case.msg) if serialized else case.msg)
        start = case.msg.header.stamp.sec * 10**9 + case.msg.header.stamp.nanosec
        for late in (limit, limit + 1, -limit, -limit - 1):
            stamp = start + late
            imu.header.stamp.sec, imu.header.stamp.nanosec = divmod(stamp, 10**9)
            node._on_imu(serialize_message(imu) if serialized else imu)
        results.append((node.skipped, node.published))
    assert results[0] == results[1]
    assert results[0][0] == Counter(eci=2)   # the ECI acceleration needs the fix


def test_other_buffers_convert_as_bytes_do(make_node):
    cases = [c for c in make_cases(np.random.default_rng(17))[:300] if c.reason is None]
    path = make_node().config.serialized
    for kind in ('odometry', 'imu'):
        for case in cases:
            if (type(case.msg).__name__ == 'Odometry') != (kind == 'odometry'):
                continue
            data = serialize_message(case.msg)
            want = getattr(path, kind)(data, _core.LatestFix())
            assert want is not None
            for other in (bytearray(data), memoryview(data)):
                assert getattr(path, kind)(other, _core.LatestFix()) == want
            assert getattr(path, kind)(memoryview(data)[::2], _core.LatestFix()) is None


@pytest.mark.parametrize('data', [b'', b'\x00', b'\x00\x01\x00\x00', b'\x01' * 400])
def test_bytes_that_are_no_message_go_the_checked_way(make_node, data):
    path = make_node().config.serialized
    latest = _core.LatestFix()
    assert path.odometry(data, latest) is None and path.imu(data, latest) is None
    assert not latest.valid


def _settings(**kwargs: Any) -> Settings:
    return Settings(**{'outputs': ('eci', 'ned'), **kwargs})


@pytest.mark.parametrize('parameters', MODES)
@pytest.mark.parametrize('sec', [-2**31, -2**31 + 7, -61, -60, -1, 0, 59, 2**31 - 1])
def test_extreme_stamps_convert_as_the_checked_path_converts_them(make_node, parameters, sec):
    # The GCRS minute of sec = -2^31 lies below the int32 range.
    valid = [c.msg for c in make_cases(np.random.default_rng(19))[:200] if c.reason is None]
    fast, checked = make_node(**parameters), make_node(**parameters)
    checked._config = dataclasses.replace(checked.config, serialized=None)
    for msg in valid[:20]:
        msg.header.stamp.sec = sec
        for node in (fast, checked):
            (node._on_odom if type(msg).__name__ == 'Odometry' else node._on_imu)(
                serialize_message(msg))
    assert len(fast.sent) > 10 and fast.sent == checked.sent
    assert fast.dropped == checked.dropped and fast.skipped == checked.skipped


@pytest.mark.parametrize('settings, ecef, frames', [
    (_settings(), 'earth\ud800', {'eci': 'eci', 'ned': 'ned'}),
    (_settings(), 'earth', {'eci': 'eci\udfff', 'ned': 'ned'}),
    (_settings(t0=1e20), 'earth', {'eci': 'eci', 'ned': 'ned'}),
    (_settings(), 'earth\ufffd', {'eci': 'eci', 'ned': 'ned'}),
    (_settings(), 'earth', {'eci': 'e\0ci', 'ned': 'ned'}),
    (_settings(), 'earth', {'eci': 'x' * 70000, 'ned': 'ned'}),
])
def test_a_configuration_the_one_call_cannot_take_has_none(settings, ecef, frames):
    assert serialized_path(settings, ecef, frames) is None
    assert serialized_path(_settings(), 'earth', {'eci': 'eci', 'ned': 'ned'}) is not None


def test_the_one_call_refuses_a_wrong_construction():
    cfg = _settings().core
    args = (0, 0, 0, None, 0.0)
    with pytest.raises(ValueError, match='one frame id per output'):
        _core.Serialized(cfg, b'earth', (b'eci',), (0, 1), *args)
    with pytest.raises(ValueError, match='frame ids are bytes'):
        _core.Serialized(cfg, b'earth', (b'eci', 3), (0, 1), *args)
    with pytest.raises(ValueError, match='not an output'):
        _core.Serialized(cfg, b'earth', (b'eci', b'enu'), (0, 2), *args)
    with pytest.raises(ValueError, match='needs its clock'):
        _core.Serialized(_settings(eci_model='gcrs').core, b'earth', (b'eci',), (0,), *args)
    with pytest.raises(ValueError, match='36 numbers, not 37'):
        _core.LatestFix().store(np.zeros(37), 0, 0)
