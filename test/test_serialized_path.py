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
from typing import Any

import numpy as np
import pytest
import rclpy
from rclpy.serialization import serialize_message
from rosbags.typesys import get_typestore, Stores

from frame_converter import _cdr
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
