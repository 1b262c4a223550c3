"""The conversion of a stream of messages, with no rclpy in it: what the node and the bag run.

A `Pipeline` holds what a stream needs: the settings (built from the node's validated
parameter values), the latest fix, the origin's state (`origin: first_fix` waits for a
converted Odometry and after each `reset_origin`) and the counters. `odometry` and `imu`
take a message, as CDR bytes or an object, make the one compiled decision
(`_pipeline.Stream`, which also counts what was received and published) and return a `Fed`:
what to publish, per output, or why the message was dropped, which outputs wait for the
origin or lack a fix, and an origin taken from this message. The node publishes what it
says; `convert_bag` writes it.
"""

from __future__ import annotations

from collections import Counter
import dataclasses
import math
from typing import Any, Mapping, NamedTuple

from . import _pipeline
from ._pipeline import Fed
from ._state import Counts
from .conversions import from_cdr, INPUT_TYPES, RAW, to_cdr
from .converter import ConversionError, Fix, INTERNAL_ERROR, OUTPUT_ROWS, refusal, Settings
from .frames import ned_dcm
from .wgs84 import ecef2geodetic

__all__ = ['ORIGINS', 'LOCAL_OUTPUTS', 'ORIGIN_KEYS', 'Fed', 'Pipeline', 'settings_from',
           'horizontal_std', 'Transform']

ORIGINS = ('parameters', 'first_fix')
# The outputs whose origin first_fix mode waits for; ECI has none.
LOCAL_OUTPUTS = ('ned', 'enu')
ORIGIN_KEYS = ('latitude', 'longitude', 'altitude')
_FLOATS = ('latitude', 'longitude', 'altitude', 't0', 'earth_rate', 'max_odom_age',
           'quaternion_tolerance', 'dut1', 'polar_motion_x', 'polar_motion_y')
_WORDS = ('twist_frame', 'ned_mode', 'eci_model', 'ecef_frame_id', 'eci_frame_id',
          'ned_frame_id', 'enu_frame_id', 'imu_orientation_reference', 'imu_acceleration',
          'imu_outputs', 'altitude_reference')
# The notes of a converted Imu (Stream.notes), counted under their names in `noted`.
NOTES = {_pipeline.ORIGIN_VERTICAL: 'imu_at_origin_vertical',
         _pipeline.NO_ORIENTATION_NOTE: 'imu_without_orientation'}
# The kinds of message, as the counters name them and as the Stream counts them.
KINDS = {'odom': _pipeline.ODOMETRY, 'imu': _pipeline.IMU, 'gnss': _pipeline.NAVSATFIX}
# The Stream's decision of each kind.
_DECISIONS = {'odom': 'odometry', 'imu': 'imu', 'gnss': 'navsatfix'}
# The outputs in the order of the Stream's rows.
_ROW_OUTPUTS = sorted(OUTPUT_ROWS, key=OUTPUT_ROWS.__getitem__)


def settings_from(values: Mapping[str, Any]) -> Settings:
    """Return the Settings of parameter values (the node's names); ValueError if they don't fit.

    Also checks `origin`, the pipeline's own word.
    """
    if values.get('origin', ORIGINS[0]) not in ORIGINS:
        raise ValueError(f'origin must be one of {ORIGINS}, got {values["origin"]!r}')
    kwargs: dict[str, Any] = {k: float(values[k]) for k in _FLOATS if k in values}
    kwargs.update((k, str(values[k])) for k in _WORDS if k in values)
    if 'fix_output' in values:
        kwargs['fix_output'] = bool(values['fix_output'])
    return Settings(outputs=tuple(values['outputs']), **kwargs)


class Transform(NamedTuple):
    """One TF transform, parent -> child at a stamp (sec, nanosec), as tf2 means it.

    The child frame's origin (translation, m) and axes (rotation q_child^parent, (w, x, y, z)
    as the core orders it) expressed in the parent frame.
    """

    parent: str
    child: str
    sec: int
    nanosec: int
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


class Pipeline:
    """Settings, latest fix, origin and counters of one stream of Odometry and Imu messages.

    settings: the conversion's; origin: 'parameters' (the settings' latitude, longitude and
    altitude) or 'first_fix' (the first converted Odometry, and the next after each
    reset_origin), guarded by origin_max_std (m; 0 takes any fix). Counters, by key:
    received (odom, imu, gnss), published (eci/odom, ...; fix_published apart), dropped
    (reason), skipped (output, an Imu without a fix), waiting_for_origin (ned/odom, ...),
    noted (NOTES: an Imu converted with the origin's local-level axes for its orientation's
    reference, no fix being within max_odom_age; one whose all-zero orientation was read
    as none); the compiled Stream counts all but dropped
    and waiting_for_origin, and these properties read its counts. publish_tf (the node's
    parameter, settable): whether each Fed says its TF (Fed.tf, Fed.tf_static);
    `static_transforms` gives /tf_static's at any time.
    """

    def __init__(self, settings: Settings, origin: str = 'parameters',
                 origin_max_std: float = 0.0) -> None:
        if origin not in ORIGINS:
            raise ValueError(f'origin must be one of {ORIGINS}, got {origin!r}')
        self.origin_max_std = origin_max_std
        self._fix = Fix()
        self._counts = Counts()
        self._origin = origin
        self._awaiting = origin == 'first_fix'
        self._publish_tf = False
        self._use(settings)
        self.dropped: Counter[str] = Counter()
        self.waiting_for_origin: Counter[str] = Counter()

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> Pipeline:
        """Return the pipeline of parameter values (the node's names)."""
        pipeline = cls(settings_from(values), str(values.get('origin', ORIGINS[0])),
                       float(values.get('origin_max_std', 0.0)))
        pipeline.publish_tf = bool(values.get('publish_tf', False))
        return pipeline

    def _use(self, settings: Settings) -> None:
        # One assignment of everything a message reads: it sees the old settings or the new.
        self._settings = settings
        stream = settings.stream(self._fix, self._counts)
        stream.tf(self._publish_tf)
        self._stream = stream
        self._outputs = settings.outputs

    @property
    def publish_tf(self) -> bool:
        """Whether each Fed says its TF (Fed.tf, Fed.tf_static); settable at any time.

        The Stream builds /tf's eci -> earth of each converted Odometry (Stream.tf,
        Stream.eci_transform: where ECI is an output), the data plane's and this one's.
        """
        return self._publish_tf

    @publish_tf.setter
    def publish_tf(self, value: bool) -> None:
        self._publish_tf = bool(value)
        self._stream.tf(self._publish_tf)

    @property
    def settings(self) -> Settings:
        """The settings the next message is converted with."""
        return self._settings

    @property
    def outputs(self) -> tuple[str, ...]:
        """The output frames, in the order of Fed.outputs."""
        return self._outputs

    @property
    def origin(self) -> str:
        """'parameters' or 'first_fix'."""
        return self._origin

    @property
    def awaiting_origin(self) -> bool:
        """True while the NED/ENU outputs wait for a converted Odometry to be the origin."""
        return self._awaiting

    @property
    def direct_stream(self) -> _pipeline.Stream | None:
        """The compiled Stream that alone decides the next message's CDR bytes, or None.

        While no origin is awaited, its `odometry`, `imu` and `navsatfix` return (and
        count) what this pipeline's return for CDR bytes, drops and TF apart (the drops'
        words and counters are the pipeline's; with `tf_out` its `tf_bytes` are /tf's
        message of each converted Odometry, Fed.tf's); otherwise None: the pipeline itself
        has to see each message. The node's data plane decides by it.
        """
        return None if self._awaiting else self._stream

    @property
    def fix(self) -> Fix:
        """The latest converted Odometry's fix (valid once there is one)."""
        return self._fix

    @property
    def received(self) -> Counter[str]:
        """Messages received, by kind (odom, imu, gnss)."""
        return Counter({kind: n for kind, n in zip(KINDS, self._counts.totals()[0]) if n})

    @property
    def published(self) -> Counter[str]:
        """Messages published, by output and kind (eci/odom, ...; fix_published apart)."""
        return Counter({f'{o}/{kind}': n for kind, row in zip(KINDS, self._counts.totals()[1])
                        for o, n in zip(_ROW_OUTPUTS, row) if n})

    @property
    def skipped(self) -> Counter[str]:
        """Imu outputs skipped, by output, for want of a fix within max_odom_age."""
        return Counter({o: n for o, n in zip(_ROW_OUTPUTS, self._counts.totals()[2]) if n})

    @property
    def noted(self) -> Counter[str]:
        """Imus converted with a note (NOTES), by the note's name."""
        noted = self._counts.totals()[3]
        return Counter({name: noted[bit.bit_length() - 1] for bit, name in NOTES.items()
                        if noted[bit.bit_length() - 1]})

    @property
    def fix_published(self) -> int:
        """NavSatFix `fix` outputs made, apart from `published` (the frames' outputs)."""
        return self._counts.fix_published

    def static_transforms(self, sec: int = 0, nanosec: int = 0) -> tuple[Transform, ...]:
        """Return /tf_static's transforms stamped (sec, nanosec): earth -> ned and -> enu.

        The origin r_e0^e and the axes the NED and ENU outputs use (q_n^e, q_enu^e), for
        every origin mode; none while the origin waits for a fix.
        """
        if self._awaiting:
            return ()
        s = self._settings
        x, y, z = s.core.origin_ecef
        return (Transform(s.ecef_frame_id, s.ned_frame_id, sec, nanosec, (x, y, z),
                          s.core.ned_quaternion),
                Transform(s.ecef_frame_id, s.enu_frame_id, sec, nanosec, (x, y, z),
                          s.core.enu_quaternion))

    def configure(self, settings: Settings, origin: str | None = None,
                  origin_set: bool = False) -> None:
        """Convert the next messages with `settings`.

        origin: a new origin mode (first_fix waits for the next Odometry); origin_set: the
        origin was set by hand, which ends a wait until the next reset.
        """
        if origin is not None and origin not in ORIGINS:
            raise ValueError(f'origin must be one of {ORIGINS}, got {origin!r}')
        self._use(settings)
        if origin_set:
            self._awaiting = False
        if origin is not None and origin != self._origin:
            self._origin = origin
            self._awaiting = origin == 'first_fix'

    def reset_origin(self) -> tuple[bool, str]:
        """Make the next converted Odometry the origin; (done, what happens or why not)."""
        if self._origin != 'first_fix':
            return False, ("origin is 'parameters': the NED/ENU origin is latitude, "
                           'longitude and altitude; start with origin:=first_fix to take it '
                           'from a fix')
        self._awaiting = True
        return True, 'the next valid Odometry becomes the NED/ENU origin'

    # --- messages -----------------------------------------------------------------------

    def feed(self, msg: Any, kind: str | None = None) -> Fed:
        """Decide one message of kind 'odom', 'imu' or 'gnss' (an object's type says which).

        Odometry, Imu and NavSatFix; CDR bytes name their kind.
        """
        if kind is None:
            if isinstance(msg, RAW):
                raise ValueError("feed: CDR bytes need their kind, 'odom', 'imu' or 'gnss'")
            kind = next((k for k, t in INPUT_TYPES.items() if isinstance(msg, t)), None)
        feeds = {'odom': self.odometry, 'imu': self.imu, 'gnss': self.navsatfix}
        if kind not in feeds:
            raise ValueError(f"feed: kind 'odom', 'imu' or 'gnss', not {kind!r} "
                             f'({type(msg).__name__})')
        return feeds[kind](msg)

    def odometry(self, msg: Any) -> Fed:
        """Decide one ECEF Odometry (CDR bytes or nav_msgs/Odometry)."""
        return self._decide('odom', self._stream.odometry, msg)

    def imu(self, msg: Any) -> Fed:
        """Decide one Imu (CDR bytes or sensor_msgs/Imu), ECEF-framed or REP 145."""
        return self._decide('imu', self._stream.imu, msg)

    def navsatfix(self, msg: Any) -> Fed:
        """Decide one NavSatFix (CDR bytes or sensor_msgs/NavSatFix).

        Its position becomes the fix, and position-only Odometry per output (kind 'gnss').
        """
        return self._decide('gnss', self._stream.navsatfix, msg)

    def _decide(self, kind: str, decide: Any, msg: Any) -> Fed:
        # CDR bytes, no origin awaited: the Stream's Fed (it has counted it) as it is.
        if not self._awaiting and type(msg) is bytes:
            try:
                fed = decide(msg)
            except Exception as exc:  # noqa: B902
                self._stream.count(KINDS[kind])
                return self._failed(exc)
            if type(fed) is not Fed:
                return self._refused(kind, fed)
            return self._with_tf(kind, fed) if self.publish_tf else fed
        return self._decided(kind, msg)

    def _decided(self, kind: str, msg: Any) -> Fed:
        # An object, or the origin awaited: decided uncounted, counted once its Fed is final.
        obj = not isinstance(msg, RAW)
        try:
            data = to_cdr(msg) if obj else msg
            fed = getattr(self._stream, _DECISIONS[kind])(data, False)
            if isinstance(fed, int):
                self._stream.count(KINDS[kind])
                return self._refused(kind, fed)
            if self._awaiting:   # an Imu never sets the origin
                fed = self._hold(kind, fed) if kind == 'imu' else \
                    self._first_fix(kind, data, fed)
        except Exception as exc:  # noqa: B902
            self._stream.count(KINDS[kind])
            return self._failed(exc)
        self._stream.count(KINDS[kind], fed)
        if obj:
            fed.outputs = tuple(from_cdr(kind, o) for o in fed.outputs)
            fed.fix = from_cdr('fix', fed.fix)
        return self._with_tf(kind, fed) if self.publish_tf else fed

    def _refused(self, kind: str, code: int) -> Fed:
        return self._dropped(refusal(code, self._stream, self._settings, kind == 'odom',
                                     navsatfix=kind == 'gnss'))

    def _dropped(self, exc: ConversionError) -> Fed:
        self.dropped[exc.reason] += 1
        return Fed(dropped=exc)

    def _failed(self, exc: Exception) -> Fed:
        # A conversion must never raise out of a callback: an exception is a counted drop.
        return self._dropped(ConversionError(INTERNAL_ERROR, repr(exc)))

    def _hold(self, kind: str, fed: Fed) -> Fed:
        # Waiting for the origin: NED/ENU outputs are not published, only counted.
        fed.waiting = tuple(o for o, out in zip(self._outputs, fed.outputs)
                            if o in LOCAL_OUTPUTS and out is not None)
        for o in fed.waiting:
            self.waiting_for_origin[f'{o}/{kind}'] += 1
        fed.outputs = tuple(None if o in fed.waiting else out
                            for o, out in zip(self._outputs, fed.outputs))
        return fed

    def _first_fix(self, kind: str, data: Any, fed: Fed) -> Fed:
        # The converted Odometry's (or NavSatFix's) position becomes the origin, in the
        # degrees the node's parameters hold, and the message is converted again with it
        # (NED zero).
        try:
            self._check_origin_fix(kind)
            if kind == 'gnss':   # the receiver's own numbers, not a round trip through ECEF
                lat_deg, lon_deg, h = self._stream.navsatfix_position()
            else:
                lat, lon, h = (float(c) for c in ecef2geodetic(self._fix.r))
                lat_deg, lon_deg = math.degrees(lat), math.degrees(lon)
                h = self._settings.geographic_height(lat, lon, h)
            candidate = dataclasses.replace(self._settings, latitude=lat_deg,
                                            longitude=lon_deg, altitude=h)
        except ValueError as exc:   # near the Earth's centre, or out of the origin's range
            fed = self._hold(kind, fed)
            fed.refused_origin = str(exc)
            return fed
        self._use(candidate)
        self._awaiting = False
        again = getattr(self._stream, _DECISIONS[kind])(data, False)
        assert type(again) is Fed   # it converted with the origin it gave
        again.origin = candidate
        return again

    def _with_tf(self, kind: str, fed: Fed) -> Fed:
        # A converted Odometry's eci -> earth, at its stamp, with the C_e^i its ECI output
        # used; and, when an Odometry or NavSatFix became the origin, the static transforms
        # of that origin.
        # The Stream builds the eci -> earth (Stream.eci_transform), as the data plane's.
        if kind == 'odom' and self._stream.tf_out:
            fed.tf = (Transform(*self._stream.eci_transform()),)
        if fed.origin is not None:
            fed.tf_static = self.static_transforms(
                *divmod(self._fix.stamp_ns, 1_000_000_000))
        return fed

    # --- GNSS -----------------------------------------------------------------------------

    @property
    def origin_max_std(self) -> float:
        """The largest horizontal standard deviation (m) a fix that becomes the origin has.

        0 takes any fix; otherwise a fix without a position covariance is refused too.
        """
        return self._origin_max_std

    @origin_max_std.setter
    def origin_max_std(self, value: float) -> None:
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'origin_max_std must be finite and not negative, got {value}')
        self._origin_max_std = float(value)

    def _check_origin_fix(self, kind: str) -> None:
        # The guarded origin: a NavSatFix of status FIX or better, and a fix whose
        # horizontal standard deviation is within origin_max_std. ValueError says why not.
        if kind == 'gnss' and self._stream.gnss_status < NAVSATFIX_STATUS_FIX:
            raise ValueError(f'a NavSatFix of status {self._stream.gnss_status} (below '
                             f'STATUS_FIX) is no origin')
        if not self._origin_max_std:
            return
        fix = self._stream.gnss_fix if kind == 'gnss' else self._fix
        r_cov = fix.r_cov
        if r_cov is None:
            raise ValueError('a fix without a position covariance is no origin while '
                             f'origin_max_std is {self._origin_max_std:g} m')
        std = horizontal_std(fix.r, r_cov)
        if not std <= self._origin_max_std:
            raise ValueError(f"the fix's horizontal standard deviation {std:.3g} m exceeds "
                             f'origin_max_std {self._origin_max_std:g} m')


# sensor_msgs/NavSatStatus.STATUS_FIX: a fix's status from which it may be the origin.
NAVSATFIX_STATUS_FIX = 0


def horizontal_std(r_eb_e: Any, r_cov: Any) -> float:
    """Return a position's horizontal standard deviation, m.

    The square root of the larger eigenvalue of its covariance's north-east 2x2 block: the
    worst horizontal direction. r_eb_e: ECEF position, m; r_cov: its 3x3 covariance in
    ECEF axes, m^2.
    """
    lat, lon, _ = ecef2geodetic(r_eb_e)
    c_e_n = ned_dcm(float(lat), float(lon))
    s = c_e_n @ r_cov @ c_e_n.T
    a, b, d = s[0, 0], 0.5 * (s[0, 1] + s[1, 0]), s[1, 1]
    return math.sqrt(max(0.5 * (a + d) + math.hypot(0.5 * (a - d), b), 0.0))
