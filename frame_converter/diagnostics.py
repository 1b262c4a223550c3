"""What the node says about its stream: throttled warnings and the /diagnostics status.

The counts are the Pipeline's; this module only puts them, and what one message became (a
`pipeline.Fed`), into words: a warning per reason at most every WARN_PERIOD seconds (rclpy's
own throttling is per call site), and one DiagnosticStatus, WARN while messages are dropped
or a peer's QoS cannot match.
"""

from __future__ import annotations

from collections import Counter
import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from .converter import INTERNAL_ERROR, REASONS
from .pipeline import Fed, Pipeline

__all__ = ['WARN_PERIOD', 'WAITING_FOR_ORIGIN', 'Reporter', 'describe', 'lifecycle_status']

# A dropped message is warned about at most this often per reason, seconds.
WARN_PERIOD = 5.0
WAITING_FOR_ORIGIN = 'waiting_for_origin'


class Reporter:
    """The node's words about its pipeline: `logger` is the node's, `pipeline` its stream.

    incompatible_qos counts the peers whose QoS cannot match, per resolved topic (the QoS
    event handlers write it).
    """

    def __init__(self, logger: Any, pipeline: Pipeline) -> None:
        self.logger = logger
        self.pipeline = pipeline
        self.incompatible_qos: Counter[str] = Counter()
        self._last_warning: dict[str, float] = {}
        self._drops_since_status = 0

    def warn_throttled(self, key: str, message: str) -> None:
        """Log `message` unless one of the same key was logged within WARN_PERIOD."""
        now = time.monotonic()
        if now - self._last_warning.get(key, -math.inf) >= WARN_PERIOD:
            self._last_warning[key] = now
            self.logger.warning(message)

    def report(self, kind: str, fed: Fed) -> None:
        """Say what one message of `kind` (Odometry, Imu, NavSatFix) became, if anything."""
        pipeline = self.pipeline
        if fed.dropped is not None:
            reason = fed.dropped.reason
            if reason == INTERNAL_ERROR:
                self.logger.error(f'{kind} conversion failed: {fed.dropped.detail}')
            self._drops_since_status += 1
            article = 'a' if kind == 'NavSatFix' else 'an'
            self.warn_throttled(reason, f'dropped {article} {kind} message ({fed.dropped}); '
                                f'{pipeline.dropped[reason]} dropped for this reason so far')
        for output in fed.skipped:
            self.warn_throttled(
                f'skipped:{output}', f'no {output}/imu output: no Odometry within '
                f'max_odom_age of the Imu stamp ({pipeline.skipped[output]} so far)')
        if fed.refused_origin is not None:
            self.warn_throttled('origin', f'this {kind} cannot be the origin: '
                                f'{fed.refused_origin}')

    def status(self, name: str, hardware_id: str, reported: bool = False,
               state: str = 'active', inactive: Counter[str] | None = None
               ) -> DiagnosticStatus:
        """Return the counters as one DiagnosticStatus.

        reported: it is published, so that the next one is WARN only for new drops; state:
        the node's lifecycle state; inactive: the messages received while not active, per
        type.
        """
        pipeline = self.pipeline
        status = lifecycle_status(name, hardware_id, state, inactive or Counter())
        problems = []
        if self._drops_since_status:
            problems.append('dropping messages: ' + ', '.join(
                f'{reason} ({count})' for reason, count in sorted(pipeline.dropped.items())))
        if self.incompatible_qos:
            problems.append('incompatible QoS on ' + ', '.join(sorted(self.incompatible_qos)))
        if problems:
            status.level = DiagnosticStatus.WARN
            status.message = '; '.join([status.message, *problems] if status.message
                                       else problems)
        elif state == 'active':
            status.message = 'converting'
        if pipeline.awaiting_origin:
            status.message += '; NED/ENU waiting for the first valid Odometry (origin)'
        values: list[tuple[str, Any]] = [
            (f'received {k}', v) for k, v in sorted(pipeline.received.items())]
        values += [(f'published {k}', v) for k, v in sorted(pipeline.published.items())]
        if pipeline.fix_published:
            values.append(('published fix', pipeline.fix_published))
        values += [(f'dropped {k}', pipeline.dropped[k]) for k in [*REASONS, INTERNAL_ERROR]]
        values += [(f'imu without odometry {k}', v)
                   for k, v in sorted(pipeline.skipped.items())]
        values += [(f'{WAITING_FOR_ORIGIN} {k}', v)
                   for k, v in sorted(pipeline.waiting_for_origin.items())]
        values += [(f'incompatible qos {k}', v) for k, v in sorted(self.incompatible_qos.items())]
        # An Imu whose orientation's local-level reference took the origin's axes.
        values += [(k.replace('_', ' '), v) for k, v in sorted(pipeline.noted.items())]
        status.values += [KeyValue(key=k, value=str(v)) for k, v in values]
        if reported:
            self._drops_since_status = 0
        return status


def lifecycle_status(name: str, hardware_id: str, state: str,
                     inactive: Counter[str]) -> DiagnosticStatus:
    """Return the DiagnosticStatus of a node in lifecycle `state`, OK, saying the state.

    inactive: the messages received while not active (counted, not converted), per type.
    """
    status = DiagnosticStatus(name=f'{name}: conversion', hardware_id=hardware_id,
                              level=DiagnosticStatus.OK)
    if state != 'active':
        status.message = f'{state}: not converting'
    status.values = [KeyValue(key='state', value=state)] + [
        KeyValue(key=f'received while inactive {k}', value=str(v))
        for k, v in sorted(inactive.items())]
    return status


def describe(node: Any) -> str:
    """Return the node's line at start, as its pipeline is configured.

    Its inputs and outputs (resolved names), the origin and what its height is above, ECI
    and the Imu's handling.
    """
    pipeline: Pipeline = node.pipeline
    inputs = [f'{node.input_topic(kind)} ({name})' for kind, name in (
        ('odom', 'Odometry'), ('imu', 'Imu'), ('gnss', 'NavSatFix'))]
    publishers = [p for kind in ('odom', 'imu', 'gnss') for p in node.output_publishers(kind)]
    if node.fix_publisher is not None:
        publishers.append(node.fix_publisher)
    outputs = [p.topic_name for p in publishers]
    settings = pipeline.settings
    said = ', '.join(outputs) + (' and /tf, /tf_static' if pipeline.publish_tf else '')
    if pipeline.awaiting_origin:
        origin = 'the NED/ENU origin waits for the first fix'
    else:
        origin = (f'the NED/ENU origin at latitude {settings.latitude} deg, longitude '
                  f'{settings.longitude} deg, altitude {settings.altitude} m' +
                  (' above mean sea level' if settings.altitude_reference == 'msl' else ''))
    origin += f' ({settings.ned_mode} axes)'
    if 'eci' not in settings.outputs:
        eci = 'no ECI output'
    elif settings.eci_model == 'gcrs':
        eci = f'ECI: GCRS (IAU 2006/2000A, stamps UTC, dut1 {settings.dut1} s)'
    else:
        eci = (f'ECI: Groves eq. 2.145 from t0 {settings.t0} s at {settings.earth_rate} '
               'rad/s')
    imu = (f"a sensor-framed Imu's orientation relative to "
           f'{settings.imu_orientation_reference.upper()}, its acceleration '
           f'{settings.imu_acceleration}, its outputs {settings.imu_outputs}')
    return f"converting {', '.join(inputs)} into {said}; {origin}; {eci}; {imu}"
