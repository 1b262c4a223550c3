"""The node's lifecycle: a managed node (REP 2002-style states) whose steps say what failed.

`ManagedNode` turns rclpy's transition callbacks into four steps a subclass writes:
configure() makes its entities (a ValueError refuses the transition with its reason, the
node stays unconfigured), activate() and deactivate() start and stop the outputs, and
teardown() forgets what configure() remembered. The entities configure() made
(publishers, services, timers) and the inputs are destroyed by the cleanup, whatever made
them; the inputs are carried only while active (`data_plane.PlaneNode`). Any other
exception in a step is said in one line and ends in on_error, back to unconfigured.
"""

from __future__ import annotations

from typing import Any, Callable

from lifecycle_msgs.msg import State
from rclpy.lifecycle import LifecyclePublisher, LifecycleState, TransitionCallbackReturn

from .data_plane import PlaneNode

__all__ = ['ManagedNode']

SUCCESS, FAILURE, ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                           TransitionCallbackReturn.ERROR)


class ManagedNode(PlaneNode):
    """A lifecycle node: configure, activate, deactivate and teardown are the subclass's.

    start(autostart) ends the subclass's __init__: with autostart the node configures and
    activates itself (a refused configuration raises ValueError, as a plain node's would);
    without, it waits unconfigured for `ros2 lifecycle set` or a lifecycle manager.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.refusal = ''   # why the last configure was refused
        self._starting = False
        self._made: tuple[set[Any], ...] = ()
        # Whether the lifecycle publishers send: from activating to deactivating.
        self.publishing = False

    def configure(self) -> None:
        """Make the entities and check the configuration (ValueError: refused, and why)."""

    def activate(self) -> None:
        """Start publishing (the lifecycle publishers are enabled, the inputs carried)."""

    def deactivate(self) -> None:
        """Stop publishing (called with the inputs no longer carried)."""

    def teardown(self) -> None:
        """Forget what configure() remembered (its entities are destroyed after)."""

    def start(self, autostart: bool) -> None:
        """Configure and activate at once with `autostart` (ValueError: refused, and why)."""
        if not autostart:
            self.get_logger().info('unconfigured (autostart false): waiting for configure')
            return
        self._starting = True
        try:
            if self.trigger_configure() != SUCCESS:
                raise ValueError(self.refusal)
        finally:
            self._starting = False
        if self.trigger_activate() != SUCCESS:
            raise RuntimeError(f'activate failed: {self.refusal}')

    @property
    def lifecycle_state(self) -> str:
        """The lifecycle state's label: unconfigured, inactive, active, finalized, ..."""
        return str(self._state_machine.current_state[1])

    def _entities(self) -> tuple[set[Any], ...]:
        return set(self.publishers), set(self.services), set(self.timers), set(self.clients)

    def _step(self, name: str, work: Callable[[], Any]) -> TransitionCallbackReturn:
        # One transition's work; a failure said in one line (rclpy says none).
        try:
            work()
        except Exception as exc:  # noqa: B902 (any error of a step goes to on_error)
            return self._failed(name, exc)
        return SUCCESS

    def _failed(self, name: str, exc: Exception) -> TransitionCallbackReturn:
        self.refusal = f'{type(exc).__name__}: {exc}'
        self.get_logger().error(f'{name} failed, back to unconfigured: {self.refusal}')
        return ERROR

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Make the entities; a refused configuration leaves the node unconfigured."""
        self._made = self._entities()
        try:
            self.configure()
        except ValueError as exc:
            self.refusal = str(exc)
            self._tear_down()
            if not self._starting:   # else raised, and said, by start()'s caller
                self.get_logger().error(f'configure refused: {exc}')
            return FAILURE
        except Exception as exc:  # noqa: B902 (any other error goes to on_error)
            return self._failed('configure', exc)
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Enable the lifecycle publishers, the subclass's activate, then carry the inputs."""
        self.publishing = True
        result = super().on_activate(state)
        if result != SUCCESS:
            return result
        return self._step('activate', self._activate)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop carrying the inputs (the plane's thread ends), then disable the publishers."""
        result = self._step('deactivate', self._deactivate)
        return result if result != SUCCESS else super().on_deactivate(state)

    def _activate(self) -> None:
        # The outputs the subclass makes at activation (the /tf publisher, say) exist
        # before the data plane's thread starts, which asks for their handles as it starts.
        self.activate()
        self.start_carrying()

    def _deactivate(self) -> None:
        self.publishing = False
        self.stop_carrying()
        self.deactivate()

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Destroy what configure made; back to unconfigured."""
        result = self._step('cleanup', self._tear_down)
        return result if result != SUCCESS else super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """From any state: stop, and destroy what configure made."""
        if state.state_id == State.PRIMARY_STATE_ACTIVE:
            self.publishing = False
            super().on_deactivate(state)
        result = self._step('shutdown', self._tear_down)
        return result if result != SUCCESS else super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """After a failed step (said by it): stop, destroy what configure made, unconfigured."""
        self.publishing = False
        super().on_deactivate(state)
        try:
            self._tear_down()
        except Exception as exc:  # noqa: B902
            self.get_logger().error(f'cleanup after the error failed, finalized: {exc}')
            return FAILURE
        return SUCCESS

    def _tear_down(self) -> None:
        # The inputs first (the plane's thread ends before their handles), then everything
        # configure() made, whatever made it.
        self.destroy_inputs()
        self.teardown()
        if not self._made:
            return
        publishers, services, timers, clients = self._made
        for publisher in set(self.publishers) - publishers:
            if isinstance(publisher, LifecyclePublisher):
                self.destroy_lifecycle_publisher(publisher)
            else:
                self.destroy_publisher(publisher)
        for service in set(self.services) - services:
            self.destroy_service(service)
        for timer in set(self.timers) - timers:
            self.destroy_timer(timer)
        for client in set(self.clients) - clients:
            self.destroy_client(client)
        self._made = ()
