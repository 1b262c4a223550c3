"""tf2_msgs as `make venv` builds it (interfaces/tf2_msgs): through real rclpy and rosbags.

PyPI has no tf2_msgs wheel, so the venv builds TFMessage from its definition. These tests
check that the build is the real type: a static broadcaster's /tf_static reaches a late
joiner (transient-local, depth 1, as tf2_ros sends it), the type hash the publisher
announces and the CDR it writes agree with rosbags' independent Jazzy type store.
"""

from __future__ import annotations

from collections.abc import Iterator
import time

from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from tf2_msgs.msg import TFMessage

TYPE = 'tf2_msgs/msg/TFMessage'
# tf2_ros's StaticTransformBroadcaster QoS: every static transform in one message, kept for
# subscribers that join later.
STATIC = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL,
                    reliability=ReliabilityPolicy.RELIABLE)
LATE_VOLATILE = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                           durability=DurabilityPolicy.VOLATILE,
                           reliability=ReliabilityPolicy.RELIABLE)
RECEIVE_TIMEOUT = 10.0   # s, discovery and delivery on loopback
SILENCE = 1.0            # s, for a subscription that must receive nothing


class Ros:
    """A Context with its executor, and the nodes the test makes on it."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Node] = []

    def node(self, name: str) -> Node:
        node = rclpy.create_node(name, context=self.context)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, done, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return done()

    def close(self) -> None:
        for node in self.nodes:
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros() -> Iterator[Ros]:
    r = Ros()
    try:
        yield r
    finally:
        r.close()


def transform(parent: str, child: str, sec: int, xyz: tuple[float, float, float],
              xyzw: tuple[float, float, float, float]) -> TransformStamped:
    t = TransformStamped(
        child_frame_id=child,
        transform=Transform(translation=Vector3(x=xyz[0], y=xyz[1], z=xyz[2]),
                            rotation=Quaternion(x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3])))
    t.header.frame_id = parent
    t.header.stamp.sec, t.header.stamp.nanosec = sec, 123456789
    return t


def static_message(sec: int) -> TFMessage:
    """Earth -> ned and earth -> enu at a made-up origin (values only need to differ)."""
    return TFMessage(transforms=[
        transform('earth', 'ned', sec, (4e6, 3e6, 3.8e6), (0.1, -0.7, 0.2, 0.677)),
        transform('earth', 'enu', sec, (4e6, 3e6, 3.8e6), (0.3, 0.5, -0.6, 0.548)),
    ])


def fields(msg: TFMessage) -> list[tuple]:
    return [(t.header.frame_id, t.child_frame_id, t.header.stamp.sec, t.header.stamp.nanosec,
             t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
             t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
             t.transform.rotation.w) for t in msg.transforms]


def publish_static(ros: Ros, messages: list[TFMessage]) -> None:
    """Publish `messages` on /tf_static from a broadcaster node, with no subscriber yet."""
    pub = ros.node('static_broadcaster').create_publisher(TFMessage, '/tf_static', STATIC)
    for msg in messages:
        pub.publish(msg)
    assert pub.get_subscription_count() == 0   # whoever subscribes next joins late


def test_a_late_joiner_receives_the_static_transforms(ros):
    first, last = static_message(100), static_message(200)
    publish_static(ros, [first, last])
    got: list[TFMessage] = []
    ros.node('late_listener').create_subscription(TFMessage, '/tf_static', got.append, STATIC)
    assert ros.spin_until(lambda: bool(got), RECEIVE_TIMEOUT), 'no /tf_static for the late joiner'
    ros.spin_until(lambda: len(got) > 1, SILENCE)
    # Depth 1: the latest message only, which is why a broadcaster sends all in one.
    assert [fields(m) for m in got] == [fields(last)]


def test_a_volatile_late_joiner_receives_nothing(ros):
    """The delivery above is the durability's doing, not a message still in flight."""
    publish_static(ros, [static_message(100)])
    got: list[TFMessage] = []
    listener = ros.node('volatile_listener')
    listener.create_subscription(TFMessage, '/tf_static', got.append, LATE_VOLATILE)
    ros.spin_until(lambda: listener.count_publishers('/tf_static') > 0, RECEIVE_TIMEOUT)
    assert listener.count_publishers('/tf_static') == 1
    ros.spin_until(lambda: bool(got), SILENCE)
    assert got == []


def test_the_announced_type_hash_is_the_jazzy_one(ros):
    publish_static(ros, [static_message(100)])
    infos = ros.nodes[0].get_publishers_info_by_topic('/tf_static')
    assert [info.topic_type for info in infos] == [TYPE]
    store = get_typestore(Stores.ROS2_JAZZY)
    # RIHS01 of the type description: a tf2_ros node with another definition would differ.
    assert str(infos[0].topic_type_hash) == store.hash_rihs01(TYPE)


def test_cdr_bytes_equal_rosbags_serialization():
    store = get_typestore(Stores.ROS2_JAZZY)
    assert TYPE in store.types
    msg = static_message(300)
    Rb = store.types   # noqa: N806
    rb_msg = Rb[TYPE](transforms=[
        Rb['geometry_msgs/msg/TransformStamped'](
            header=Rb['std_msgs/msg/Header'](
                stamp=Rb['builtin_interfaces/msg/Time'](sec=t.header.stamp.sec,
                                                        nanosec=t.header.stamp.nanosec),
                frame_id=t.header.frame_id),
            child_frame_id=t.child_frame_id,
            transform=Rb['geometry_msgs/msg/Transform'](
                translation=Rb['geometry_msgs/msg/Vector3'](
                    x=t.transform.translation.x, y=t.transform.translation.y,
                    z=t.transform.translation.z),
                rotation=Rb['geometry_msgs/msg/Quaternion'](
                    x=t.transform.rotation.x, y=t.transform.rotation.y,
                    z=t.transform.rotation.z, w=t.transform.rotation.w)))
        for t in msg.transforms])
    ours, theirs = serialize_message(msg), bytes(store.serialize_cdr(rb_msg, TYPE))
    # Same layout (alignment padding is unspecified: Fast CDR leaves it as it finds it),
    # each side reads the other's bytes back to the same values.
    assert len(ours) == len(theirs)
    assert fields(deserialize_message(theirs, TFMessage)) == fields(msg)
    assert store.deserialize_cdr(ours, TYPE) == rb_msg
