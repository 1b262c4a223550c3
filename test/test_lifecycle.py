"""The node as a managed node: lifecycle services, each transition and refusal, autostart.

Driven as `ros2 lifecycle set` and Nav2's lifecycle manager drive it: a client of the
node's ~/change_state and ~/get_state (lifecycle_msgs), in process, on one executor.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Iterator

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, \
    GetState
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import NavSatFix

import frame_converter as fc
from frame_converter.data_plane import unavailable
from frame_converter.node import FrameConverterNode
from frame_converter.spinning import spin_until_shutdown, SPIN_SLICE
from messages import make_odom
from node_harness import Harness, RELIABLE

R = fc.geodetic2ecef(math.radians(45.0), math.radians(45.0), 100.0)
ORIGIN = {'latitude': 45.0, 'longitude': 45.0, 'altitude': 0.0}
SERVICE_TIMEOUT = 10.0   # s
OUTPUTS = ('eci/odom', 'ned/odom')
PLANE = [pytest.param(True, marks=pytest.mark.skipif(
    unavailable() is not None, reason=f'no data plane here: {unavailable()}')), False]


class Lifecycle:
    """The probe's clients of the node's lifecycle services, as a lifecycle manager has."""

    def __init__(self, h: Harness, name: str = '/frame_converter') -> None:
        self.h = h
        self.change = h.probe.create_client(ChangeState, f'{name}/change_state')
        self.get = h.probe.create_client(GetState, f'{name}/get_state')
        self.states = h.probe.create_client(GetAvailableStates, f'{name}/get_available_states')
        self.transitions = h.probe.create_client(GetAvailableTransitions,
                                                 f'{name}/get_available_transitions')
        self.events: list[TransitionEvent] = []
        h.probe.create_subscription(TransitionEvent, f'{name}/transition_event',
                                    self.events.append, 10)
        for client in (self.change, self.get, self.states, self.transitions):
            assert h.spin_until(client.service_is_ready, SERVICE_TIMEOUT), client.srv_name

    def call(self, client: Any, request: Any) -> Any:
        future = client.call_async(request)
        assert self.h.spin_until(future.done, SERVICE_TIMEOUT), client.srv_name
        return future.result()

    def set(self, label: str) -> bool:
        """`ros2 lifecycle set <node> <label>`: whether the transition succeeded."""
        return bool(self.call(self.change, ChangeState.Request(
            transition=Transition(label=label))).success)

    def state(self) -> str:
        return str(self.call(self.get, GetState.Request()).current_state.label)


@pytest.fixture
def managed() -> Iterator[Any]:
    made: list[Harness] = []

    def make(parameters: dict[str, Any] | None = None) -> tuple[Harness, Lifecycle]:
        h = Harness({'autostart': False, **ORIGIN, **(parameters or {})})
        made.append(h)
        for topic in (*OUTPUTS, 'origin'):
            h.listen(topic, NavSatFix if topic == 'origin' else Odometry, raw=True)
        return h, Lifecycle(h)

    yield make
    for h in made:
        h.close()


def burst(h: Harness, n: int, t0: float) -> list[Odometry]:
    return [make_odom(R, v=[1.0, 2.0, 0.5], t=t0 + k * 0.01) for k in range(n)]


def publishers_of(h: Harness, topic: str) -> int:
    return int(h.probe.count_publishers(topic))


def test_the_lifecycle_services_and_topic(managed):
    h, life = managed()
    assert life.state() == 'unconfigured'
    states = {s.label for s in life.call(life.states, GetAvailableStates.Request())
              .available_states}
    assert {'unconfigured', 'inactive', 'active', 'finalized'} <= states
    labels = {t.transition.label for t in life.call(
        life.transitions, GetAvailableTransitions.Request()).available_transitions}
    assert labels == {'configure', 'shutdown'}
    assert life.set('configure')
    assert h.spin_until(lambda: len(life.events) == 2, SERVICE_TIMEOUT)
    assert [(e.start_state.label, e.goal_state.label) for e in life.events] == [
        ('unconfigured', 'configuring'), ('configuring', 'inactive')]


def test_unconfigured_has_no_topics_and_converts_nothing(managed):
    h, life = managed()
    assert publishers_of(h, '/eci/odom') == 0 and not h.node.input_subscriptions
    assert h.node.data_plane is None


@pytest.mark.parametrize('data_plane', PLANE)
def test_every_transition_with_nothing_lost_or_doubled_while_active(managed, data_plane):
    h, life = managed({'data_plane': data_plane})
    assert life.set('configure') and life.state() == 'inactive'
    assert h.spin_until(lambda: publishers_of(h, '/eci/odom') == 1, SERVICE_TIMEOUT)
    h.wait_connected()
    # Inactive: nothing on any output, every message counted.
    got = h.exchange(burst(h, 20, 1.0), {})
    assert all(not got[t] for t in OUTPUTS) and not got['origin']
    assert h.spin_until(lambda: h.node.received_while_inactive['Odometry'] == 20, 5.0)
    assert life.set('activate') and life.state() == 'active'
    assert (h.node.data_plane is not None) == data_plane
    assert h.spin_until(lambda: len(h.inbox['origin']) == 1, 5.0)   # the origin in use
    got = h.exchange(burst(h, 30, 2.0), dict.fromkeys(OUTPUTS, 30))
    assert life.set('deactivate') and life.state() == 'inactive'
    assert h.node.data_plane is None
    assert not any(t.name == 'frame_converter data plane' for t in threading.enumerate())
    got = h.exchange(burst(h, 25, 3.0), {})
    assert all(not got[t] for t in OUTPUTS)
    assert h.spin_until(lambda: h.node.received_while_inactive['Odometry'] == 45, 5.0)
    assert life.set('activate')
    got = h.exchange(burst(h, 30, 4.0), dict.fromkeys(OUTPUTS, 30))
    h.spin_for(0.3)
    # Exactly the active bursts, each message once, in order.
    assert [len(h.inbox[t]) for t in OUTPUTS] == [60, 60]
    assert h.node.pipeline.received['odom'] == 60
    assert h.node.received_while_inactive['Odometry'] == 45
    assert life.set('deactivate') and life.set('cleanup') and life.state() == 'unconfigured'
    assert h.spin_until(lambda: publishers_of(h, '/eci/odom') == 0, SERVICE_TIMEOUT)
    assert not h.node.input_subscriptions
    assert life.set('shutdown') and life.state() == 'finalized'


def test_the_active_outputs_are_those_of_an_autostarted_node(managed):
    h, life = managed()
    assert life.set('configure') and life.set('activate')
    h.wait_connected()
    msgs = burst(h, 10, 1.0)
    managed_out = h.exchange(msgs, dict.fromkeys(OUTPUTS, 10))
    auto = Harness(ORIGIN)
    try:
        for topic in OUTPUTS:
            auto.listen(topic, Odometry, raw=True)
        auto.wait_connected()
        auto_out = auto.exchange(msgs, dict.fromkeys(OUTPUTS, 10))
        assert auto.node.lifecycle_state == 'active'
    finally:
        auto.close()
    for topic in OUTPUTS:
        assert managed_out[topic] == auto_out[topic]


def test_the_origin_and_latest_fix_are_kept_while_inactive_and_cleanup_forgets_a_first_fix(
        managed):
    h, life = managed({'origin': 'first_fix'})
    assert life.set('configure') and life.set('activate')
    h.wait_connected()
    h.exchange(burst(h, 3, 1.0), dict.fromkeys(OUTPUTS, 3))
    origin = h.node.pipeline.settings
    assert not h.node.pipeline.awaiting_origin
    assert life.set('deactivate') and life.set('activate')
    assert h.node.pipeline.settings == origin and not h.node.pipeline.awaiting_origin
    assert life.set('deactivate') and life.set('cleanup') and life.set('configure')
    assert h.node.pipeline.awaiting_origin


@pytest.mark.parametrize('state', ['unconfigured', 'inactive', 'active'])
def test_shutdown_from_any_state(managed, state):
    h, life = managed()
    for label in {'unconfigured': [], 'inactive': ['configure'],
                  'active': ['configure', 'activate']}[state]:
        assert life.set(label)
    assert life.set('shutdown') and life.state() == 'finalized'
    assert h.node.data_plane is None and not h.node.input_subscriptions
    assert h.spin_until(lambda: publishers_of(h, '/eci/odom') == 0, SERVICE_TIMEOUT)


@pytest.mark.parametrize('state, label', [
    ('unconfigured', 'activate'), ('unconfigured', 'deactivate'), ('unconfigured', 'cleanup'),
    ('inactive', 'configure'), ('inactive', 'deactivate'), ('active', 'configure'),
    ('active', 'cleanup'), ('active', 'activate')])
def test_a_transition_from_the_wrong_state_is_refused_and_changes_nothing(managed, state,
                                                                         label):
    h, life = managed()
    for step in {'unconfigured': [], 'inactive': ['configure'],
                 'active': ['configure', 'activate']}[state]:
        assert life.set(step)
    before = (publishers_of(h, '/eci/odom'), h.node.data_plane is None)
    assert not life.set(label)
    assert life.state() == state
    assert (publishers_of(h, '/eci/odom'), h.node.data_plane is None) == before


def test_a_bad_configuration_refuses_configure_with_its_reason(managed, capfd):
    # Each value within its range; together they do not fit (frame ids must differ).
    h, life = managed({'ned_frame_id': 'earth'})
    assert not life.set('configure')
    assert life.state() == 'unconfigured'
    assert publishers_of(h, '/eci/odom') == 0 and not h.node.input_subscriptions
    said = [line for line in capfd.readouterr().err.splitlines()
            if 'configure refused' in line]
    assert len(said) == 1 and 'earth' in said[0], said
    # The parameters are the user's to change while unconfigured; then it configures.
    assert h.node.set_parameters([Parameter('ned_frame_id', value='ned')])[0].successful
    assert life.set('configure') and life.state() == 'inactive'


class FailingActivate(FrameConverterNode):
    """A node whose activate() step raises, as a broken resource would."""

    def activate(self) -> None:
        super().activate()
        raise RuntimeError('the resource went away')


def test_an_error_in_a_transition_goes_to_on_error_and_back_to_unconfigured(capfd):
    h = Harness({'autostart': False, **ORIGIN})
    try:
        node = FailingActivate('failing', context=h.context,
                               parameter_overrides=[Parameter('autostart', value=False)])
        h.executor.add_node(node)
        life = Lifecycle(h, '/failing')
        assert life.set('configure')
        assert not life.set('activate')
        assert life.state() == 'unconfigured'
        assert node.data_plane is None and not node.input_subscriptions
        said = [line for line in capfd.readouterr().err.splitlines() if '[failing]' in line
                and 'failed' in line]
        assert len(said) == 1 and 'the resource went away' in said[0], said
        assert life.set('configure') and life.state() == 'inactive'   # usable again
        node.destroy_node()
    finally:
        h.close()


def test_diagnostics_say_the_state_and_what_came_while_inactive(managed):
    h, life = managed()
    statuses: list[Any] = []
    h.probe.create_subscription(DiagnosticArray, '/diagnostics',
                                lambda m: statuses.extend(m.status), 10)

    def said() -> dict[str, str]:
        return {v.key: v.value for v in h.node.diagnostic_status().values}

    assert said()['state'] == 'unconfigured'
    assert h.spin_until(lambda: statuses, 5.0)
    assert statuses[-1].message == 'unconfigured: not converting'
    assert life.set('configure')
    h.wait_connected()
    h.exchange(burst(h, 5, 1.0), {})
    assert h.spin_until(lambda: said().get('received while inactive Odometry') == '5', 5.0)
    assert h.node.diagnostic_status().message.startswith('inactive: not converting')
    assert life.set('activate')
    assert said()['state'] == 'active'
    assert h.node.diagnostic_status().message == 'converting'


def test_autostart_is_read_only():
    h = Harness(ORIGIN)
    try:
        assert h.node.lifecycle_state == 'active'
        result = h.node.set_parameters([Parameter('autostart', value=False)])[0]
        assert not result.successful
    finally:
        h.close()


def test_a_parameter_change_while_inactive_is_in_use_at_activate(managed):
    h, life = managed()
    assert life.set('configure')
    assert h.node.set_parameters([Parameter('latitude', value=10.0)])[0].successful
    assert life.set('activate')
    assert h.spin_until(lambda: h.inbox['origin'], 5.0)
    assert deserialize_message(h.inbox['origin'][-1], NavSatFix).latitude == 10.0


def test_a_nav2_style_manager_brings_it_up_and_down_by_transition_id(managed):
    # As nav2_lifecycle_manager does: transitions by id, get_state polled until active
    # (BasicNavigator.waitUntilNav2Active), then its shutdown order.
    h, life = managed()

    def by_id(transition: int) -> bool:
        return bool(life.call(life.change, ChangeState.Request(
            transition=Transition(id=transition))).success)

    assert by_id(Transition.TRANSITION_CONFIGURE) and by_id(Transition.TRANSITION_ACTIVATE)
    assert h.spin_until(lambda: life.state() == 'active', SERVICE_TIMEOUT)
    h.wait_connected()
    assert len(h.exchange(burst(h, 5, 1.0), dict.fromkeys(OUTPUTS, 5))['eci/odom']) == 5
    for transition in (Transition.TRANSITION_DEACTIVATE, Transition.TRANSITION_CLEANUP,
                       Transition.TRANSITION_UNCONFIGURED_SHUTDOWN):
        assert by_id(transition)
    assert life.state() == 'finalized'


@pytest.mark.parametrize('events', [True, False], ids=['events', 'single_threaded'])
def test_transitions_on_the_executor_the_executable_spins(events):
    # The node spun as the executable spins it (spin_until_shutdown: the EventsExecutor by
    # default, rclpy.spin otherwise), in a thread: its inputs change hands between the data
    # plane and that executor at activate and deactivate, and back. The probe is on the
    # node's context (one DDS participant, whose endpoints match at once; on a context of
    # its own a change_state request sent as the service turned ready was lost now and
    # then), spun here on an executor of its own.
    context = rclpy.Context()
    rclpy.init(context=context)
    node = FrameConverterNode(context=context, parameter_overrides=[
        Parameter('autostart', value=False), Parameter('outputs', value=['ned']),
        *(Parameter(k, value=v) for k, v in ORIGIN.items())])
    probe = rclpy.create_node('lifecycle_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    received: list[Odometry] = []
    sub = probe.create_subscription(Odometry, '/ned/odom', received.append, RELIABLE)
    pub = probe.create_publisher(Odometry, '/ecef/odom', RELIABLE)
    change = probe.create_client(ChangeState, '/frame_converter/change_state')
    spinner = threading.Thread(target=spin_until_shutdown, args=(node, events), daemon=True)
    spinner.start()

    def wait(done: Any) -> bool:
        deadline = time.monotonic() + SERVICE_TIMEOUT
        while not done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        return bool(done())

    def set_state(label: str) -> bool:
        future = change.call_async(ChangeState.Request(transition=Transition(label=label)))
        assert wait(future.done), f'{label}: no answer in {SERVICE_TIMEOUT} s'
        return bool(future.result().success)

    def send(sec: int, n: int) -> None:
        for k in range(n):
            pub.publish(make_odom(R, t=(sec, k)))

    def stamps(sec: int) -> list[int]:
        return [m.header.stamp.nanosec for m in received if m.header.stamp.sec == sec]

    try:
        assert wait(change.service_is_ready)
        assert set_state('configure') and set_state('activate')
        assert wait(lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0)
        send(100, 20)
        assert wait(lambda: len(stamps(100)) == 20)
        assert set_state('deactivate')
        send(101, 20)
        assert wait(lambda: node.received_while_inactive['Odometry'] == 20)
        assert set_state('activate')
        send(102, 20)
        assert wait(lambda: len(stamps(102)) == 20)
        assert stamps(100) == stamps(102) == list(range(20)) and stamps(101) == []
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=context)
        spinner.join(timeout=SPIN_SLICE + 5.0)
        node.destroy_node()
    assert not spinner.is_alive()
