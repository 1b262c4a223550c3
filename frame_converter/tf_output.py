"""The node's TF: /tf and /tf_static, made when publish_tf is first on.

tf2_msgs may be missing where publish_tf stays off, so the publishers wait for it; they
are the node's lifecycle publishers, sending only while it is active.
"""

from __future__ import annotations

from typing import Any

from .conversions import tf_cdr, TF_MESSAGE
from .pipeline import Pipeline, Transform
from .qos import latched_qos, tf_qos

__all__ = ['TfOutput']


class TfOutput:
    """The /tf and /tf_static publishers of a lifecycle `node` (None until publish_tf)."""

    def __init__(self, node: Any) -> None:
        self._node = node
        self.tf: Any = None
        self.tf_static: Any = None
        self._static_sent: tuple[Transform, ...] = ()

    def refresh(self, pipeline: Pipeline, again: bool = False) -> None:
        """publish_tf on: the publishers, and /tf_static if the origin changed (or `again`)."""
        if not pipeline.publish_tf:
            return
        if self.tf is None:
            assert TF_MESSAGE is not None   # parameter_values refused publish_tf without it
            node = self._node
            self.tf = node.create_lifecycle_publisher(TF_MESSAGE, '/tf', tf_qos())
            self.tf_static = node.create_lifecycle_publisher(TF_MESSAGE, '/tf_static',
                                                             latched_qos())
            if node.publishing:   # made while active (activating, or a parameter change)
                self.tf.on_activate(None)
                self.tf_static.on_activate(None)
        if again:
            self._static_sent = ()
        # Stamped now (tf2 holds static transforms at every time).
        sec, nanosec = self._node.get_clock().now().seconds_nanoseconds()
        self.send_static(pipeline.static_transforms(sec, nanosec))

    def send(self, transforms: tuple[Transform, ...]) -> None:
        """Publish `transforms` on /tf, in one message."""
        self.tf.publish(tf_cdr(transforms))

    def send_static(self, transforms: tuple[Transform, ...]) -> None:
        """Publish `transforms` on /tf_static unless they are those last sent."""
        # tf2_ros's static broadcaster sends all its transforms in one message; sent when
        # they change (the origin, a frame id), whatever their stamp.
        unstamped = tuple(t._replace(sec=0, nanosec=0) for t in transforms)
        if transforms and unstamped != self._static_sent:
            self._static_sent = unstamped
            self.tf_static.publish(tf_cdr(transforms))
