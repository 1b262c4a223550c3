"""The node's QoS: the topics' profiles, what may be overridden, and incompatible-peer advice.

A peer whose QoS cannot match is reported once per topic, with the qos_overrides parameter
that makes this node's side match where there is one (QOS_FIXES), and counted per topic.
"""

from __future__ import annotations

from collections import Counter
import copy
from typing import Any, Callable

from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSPolicyKind, QoSProfile, \
    ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

__all__ = ['OUTPUT_DEPTH', 'INPUT_DEPTH', 'QOS_FIXES', 'reliable_qos', 'imu_input_qos',
           'overriding_options', 'qos_fix', 'incompatible_qos_handler',
           'incompatible_type_handler', 'latched_qos', 'TF_DEPTH',
           'tf_qos']

# Queue depths. Inputs: executor stalls of a few tens of milliseconds overflow a depth of 10
# at 400 messages/s (measured: 20-43 lost in 3,200), 100 lost none.
OUTPUT_DEPTH = 10
INPUT_DEPTH = 100
# The qos_overrides policy, and the value on this node's side, that matches a peer after an
# incompatible-QoS event, per side (a subscription can only ask for less, a publisher offer
# more). Other policies have no override parameter: the peer has to change.
QOS_FIXES = {
    'subscription': {QoSPolicyKind.RELIABILITY: ('reliability', 'best_effort'),
                     QoSPolicyKind.DURABILITY: ('durability', 'volatile')},
    'publisher': {QoSPolicyKind.RELIABILITY: ('reliability', 'reliable'),
                  QoSPolicyKind.DURABILITY: ('durability', 'transient_local')},
}


def reliable_qos(depth: int = OUTPUT_DEPTH) -> QoSProfile:
    """Return a fresh reliable profile: depth 10 for the outputs, 100 for ecef/odom.

    Fresh per topic: rclpy writes qos_overrides into the profile object it is given, so a
    shared one (or the module-level qos_profile_sensor_data) would carry one topic's
    override to the next topic, and to other nodes in the process.
    """
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def imu_input_qos() -> QoSProfile:
    """Return a fresh sensor-data profile (REP 2003: best effort) with depth 100, for ecef/imu."""
    profile = copy.copy(qos_profile_sensor_data)
    profile.depth = INPUT_DEPTH
    return profile


def latched_qos() -> QoSProfile:
    """Return a fresh reliable, transient-local profile of depth 1: `origin`, /tf_static.

    A subscriber that joins later gets the one latest message at once (for /tf_static, as
    tf2_ros's StaticTransformBroadcaster publishes it).
    """
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def overriding_options() -> QoSOverridingOptions:
    """Return the qos_overrides each input and output topic takes: history, depth, and more.

    Durability too, so that every qos_fix() names a parameter that exists.
    """
    return QoSOverridingOptions(policy_kinds=(
        QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY,
        QoSPolicyKind.DURABILITY))


def qos_fix(side: str, topic: str, policy: int) -> str:
    """Return the advice for an incompatible `policy` on `topic` (fully resolved).

    side: 'subscription' or 'publisher'. Names the qos_overrides parameter that makes this
    node's side match, where there is one.
    """
    kind = QoSPolicyKind(policy)
    fix = QOS_FIXES[side].get(kind)
    if fix is None:
        return f'the peer has to change its {kind.name} policy'
    name, value = fix
    return f'start the node with -p qos_overrides.{topic}.{side}.{name}:={value}, ' \
        f'or change the peer'


def incompatible_qos_handler(logger: Any, counter: Counter[str], side: str,
                             topic: str) -> Callable[[Any], None]:
    """Return the incompatible-QoS event callback of this node's `side` of `topic`.

    topic: the resolved name (namespace and remaps applied), the one qos_overrides uses.
    Each event adds its new peers to counter[topic]; the first is warned about on `logger`
    with qos_fix()'s advice.
    """
    def handle(event: Any) -> None:
        if not counter[topic]:
            # Once per topic: a peer that cannot match stays so until it is changed. Said
            # before it is counted: whoever reads the count (the data plane's thread calls
            # this for the inputs) finds the words already there.
            policy = QoSPolicyKind(event.last_policy_kind).name
            peer = 'publisher' if side == 'subscription' else 'subscription'
            logger.warning(
                f'{topic}: a {peer} with incompatible QoS ({policy}) was found; no '
                f'messages flow between them. To match it, '
                f'{qos_fix(side, topic, event.last_policy_kind)}')
        counter[topic] += max(int(event.total_count_change), 1)
    return handle


def incompatible_type_handler(logger: Any, topic: str) -> Callable[[Any], None]:
    """Return the incompatible-type event callback of this node's subscription to `topic`.

    A publisher of another type on the topic is warned about on `logger` at each such
    event, in the words of rclpy's default callback (which the data plane's inputs lack).
    """
    def handle(event: Any) -> None:
        logger.warning(f"Incompatible type on topic '{topic}', no messages will be sent to it.")
    return handle


# tf2_ros's broadcasters' profiles: /tf reliable, depth 100 (DynamicBroadcasterQoS); /tf_static
# reliable, transient local, depth 1 (StaticBroadcasterQoS), so a late joiner gets it.
TF_DEPTH = 100


def tf_qos() -> QoSProfile:
    """Return a fresh profile for /tf, tf2_ros's TransformBroadcaster's."""
    return QoSProfile(depth=TF_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
