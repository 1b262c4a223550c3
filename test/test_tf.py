"""TF (publish_tf): the transforms composed as tf2 composes them give back every input.

tf2's convention: the transform parent -> child is (R, t) with R = C_child^parent, the
child's axes in the parent's, and t the child's origin in the parent, so that a point
p_child maps to R p_child + t. An output Odometry's pose in frame F is T_F_body; through
/tf_static's earth -> F (NED, ENU) or /tf's eci -> earth inverted (ECI) it must give the
input's T_earth_body. Written here with no code of the package: the composition, the
inversion, the quaternion's matrix and tf2's slerp.
"""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from tf2_msgs.msg import TFMessage

from frame_converter import bag, conversions
from frame_converter.converter import Settings
from frame_converter.parameters import ParameterError, TF_UNAVAILABLE
from frame_converter.pipeline import Pipeline, Transform
from frame_converter.wgs84 import geodetic2ecef

from messages import assert_same_but_padding, make_odom, tf_message
from node_harness import Harness

POSITION_TOL = 1e-6   # m: the issue's; doubles at 7e6 m give about 1e-9 m
ANGLE_TOL = 1e-9      # rad: the issue's; the composition's rounding is about 1e-15 rad
GCRS_STAMP = 1_735_732_800   # 2025-01-01T12:00:00 UTC, s
ORIGIN = {'latitude': 48.1, 'longitude': 11.6, 'altitude': 520.0}
STATIC = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

# (eci_model, ned_mode, origin): every mode the issue names.
MODES = [('groves', 'fixed', 'parameters'), ('gcrs', 'fixed', 'parameters'),
         ('groves', 'local_level', 'parameters'), ('gcrs', 'local_level', 'parameters'),
         ('groves', 'fixed', 'first_fix'), ('gcrs', 'local_level', 'first_fix')]


# --- tf2's algebra, written out --------------------------------------------------------

def matrix(q: Any) -> np.ndarray:
    """Return the rotation matrix of a geometry_msgs Quaternion (x, y, z, w): C_child^parent."""
    x, y, z, w = q.x, q.y, q.z, q.w
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def compose(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]
            ) -> tuple[np.ndarray, np.ndarray]:
    """T_a_c = T_a_b T_b_c."""
    return a[0] @ b[0], a[0] @ b[1] + a[1]


def invert(a: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    return a[0].T, -a[0].T @ a[1]


def of_transform(t: TransformStamped) -> tuple[np.ndarray, np.ndarray]:
    tr = t.transform.translation
    return matrix(t.transform.rotation), np.array([tr.x, tr.y, tr.z])


def of_pose(odom: Any) -> tuple[np.ndarray, np.ndarray]:
    p = odom.pose.pose.position
    return matrix(odom.pose.pose.orientation), np.array([p.x, p.y, p.z])


def angle(a: np.ndarray, b: np.ndarray) -> float:
    """Return the angle between two rotations, from the skew part (exact near zero)."""
    d = a.T @ b
    return float(np.linalg.norm([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / 2)


def slerp(a: Any, b: Any, f: float) -> np.ndarray:
    """tf2's interpolation of two geometry_msgs Quaternions (tf2::slerp), as a matrix."""
    qa = np.array([a.x, a.y, a.z, a.w])
    qb = np.array([b.x, b.y, b.z, b.w])
    if qa @ qb < 0:
        qb = -qb
    theta = math.acos(min(1.0, float(qa @ qb)))
    if theta < 1e-15:
        q = qa
    else:
        q = (math.sin((1 - f) * theta) * qa + math.sin(f * theta) * qb) / math.sin(theta)
    m = TransformStamped().transform.rotation
    m.x, m.y, m.z, m.w = (float(c) for c in q)
    return matrix(m)


def tf_of(transforms: Any) -> TFMessage:
    """Return the TFMessage the node would publish for pipeline transforms."""
    return deserialize_message(conversions.tf_cdr(transforms), TFMessage)


class Tree:
    """What a tf2 buffer holds: the static transforms and /tf's by stamp."""

    def __init__(self) -> None:
        self.static: dict[tuple[str, str], TransformStamped] = {}
        self.dynamic: dict[tuple[str, str, int, int], TransformStamped] = {}

    def add(self, msg: TFMessage, static: bool) -> None:
        for t in msg.transforms:
            if static:
                self.static[(t.header.frame_id, t.child_frame_id)] = t
            else:
                s = t.header.stamp
                self.dynamic[(t.header.frame_id, t.child_frame_id, s.sec, s.nanosec)] = t

    def earth_body(self, out: Any, ecef: str = 'earth',
                   eci: str = 'eci') -> tuple[np.ndarray, np.ndarray]:
        """Return the output's T_earth_body through the tree, at the output's stamp."""
        frame, s = out.header.frame_id, out.header.stamp
        if frame == eci:
            t_eci_earth = of_transform(self.dynamic[(eci, ecef, s.sec, s.nanosec)])
            return compose(invert(t_eci_earth), of_pose(out))
        return compose(of_transform(self.static[(ecef, frame)]), of_pose(out))


def inputs(rng: np.random.Generator, n: int, sec0: int) -> list[Any]:
    """Odometry within 100 km of ORIGIN, at random attitudes, 0.1 s apart."""
    lat = math.radians(ORIGIN['latitude']) + rng.uniform(-0.01, 0.01, n)
    lon = math.radians(ORIGIN['longitude']) + rng.uniform(-0.01, 0.01, n)
    h = ORIGIN['altitude'] + rng.uniform(-100.0, 10e3, n)
    r = geodetic2ecef(lat, lon, h)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return [make_odom(r[k], v=rng.normal(scale=30.0, size=3), w=rng.normal(scale=0.3, size=3),
                      q_xyzw=q[k], t=(sec0 + k // 10, (k % 10) * 100_000_000 + 1234))
            for k in range(n)]


def sec0(model: str) -> int:
    return GCRS_STAMP if model == 'gcrs' else 1000


def differences(tree: Tree, source: Any, out: Any) -> tuple[float, float]:
    rot, pos = tree.earth_body(out)
    return float(np.linalg.norm(pos - of_pose(source)[1])), angle(rot, of_pose(source)[0])


def ned_axes_at(odom: Any) -> np.ndarray:
    """C_n^e at the body (the local-level NED axes, Groves eq. 2.150 transposed)."""
    from frame_converter.wgs84 import ecef2geodetic
    lat, lon, _ = (float(c) for c in ecef2geodetic(of_pose(odom)[1]))
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]]).T


@pytest.mark.parametrize('parent, child', [
    ('e', 'n'), ('ea', 'ned'), ('ear', 'ned_1'), ('earth', 'ned_12'), ('earth12', 'enu'),
    ('ïñ', 'n')])   # every alignment of the strings, and UTF-8
@pytest.mark.parametrize('n', [0, 1, 2])
def test_tf_cdr_is_the_message_rclpy_writes(parent, child, n):
    transforms = [Transform(parent, child, -5, 7, (1.5, -2.5, 6.4e6), (0.5, 0.1, -0.2, 0.3)),
                  Transform(child, parent + 'x', 3, 999_999_999, (1.0, 2.0, 3.0),
                            (1.0, 0.0, 0.0, 0.0))][:n]
    msg = tf_message(transforms)
    data = conversions.tf_cdr(transforms)
    # rclpy leaves its padding bytes unset: every other byte is compared.
    assert_same_but_padding(data, serialize_message(msg), transforms)
    assert deserialize_message(data, TFMessage) == msg


@pytest.mark.parametrize('model', ['groves', 'gcrs'])
@pytest.mark.parametrize('eci', ['eci', 'i', 'inertial_frame'])   # every alignment
def test_the_streams_tf_is_the_pipelines(model, eci):
    # One builder: the Stream's /tf bytes (the data plane's) are the tf_cdr of the
    # pipeline's Fed.tf (the rclpy path's), and rclpy's serialization of that message
    # but for its unset padding; eci -> earth, the stamp, zero translation, q_e^i.
    settings = Settings(outputs=('ned', 'eci'), eci_model=model, eci_frame_id=eci, **ORIGIN)
    pipeline = Pipeline(settings)
    pipeline.publish_tf = True
    stream = pipeline.direct_stream
    assert stream is not None and stream.tf_out
    for msg in inputs(np.random.default_rng(8), 5, sec0(model)):
        fed = pipeline.odometry(conversions.to_cdr(msg))
        (t,) = fed.tf
        assert (t.parent, t.child, t.sec, t.nanosec, t.translation) == (
            eci, 'earth', msg.header.stamp.sec, msg.header.stamp.nanosec, (0.0, 0.0, 0.0))
        assert stream.tf_bytes() == conversions.tf_cdr(fed.tf)
        assert_same_but_padding(stream.tf_bytes(), serialize_message(tf_message(fed.tf)),
                                fed.tf)
        # The rotation is the one the ECI output was made with: C_e^i C_b^e.
        eci_out = deserialize_message(fed.outputs[1], Odometry)
        rot = matrix(tf_of(fed.tf).transforms[0].transform.rotation)
        assert angle(rot @ of_pose(msg)[0], of_pose(eci_out)[0]) < ANGLE_TOL
    pipeline.publish_tf = False
    assert not stream.tf_out and pipeline.odometry(conversions.to_cdr(msg)).tf == ()


# --- the pipeline -------------------------------------------------------------------------

def pipeline_of(model: str, ned_mode: str, origin: str) -> Pipeline:
    settings = Settings(outputs=('eci', 'ned', 'enu'), eci_model=model, ned_mode=ned_mode,
                        **(ORIGIN if origin == 'parameters' else {}))
    pipeline = Pipeline(settings, origin)
    pipeline.publish_tf = True
    return pipeline


def check(tree: Tree, pairs: list[tuple[Any, Any]], ned_mode: str) -> int:
    """Assert every output composes back onto its input; return the outputs checked."""
    checked = 0
    for source, out in pairs:
        dr, dtheta = differences(tree, source, out)
        assert dr < POSITION_TOL, (out.header.frame_id, dr)
        if ned_mode == 'local_level' and out.header.frame_id != 'eci':
            # The orientation is relative to the local-level axes at the body, not the
            # origin's (the frame TF has): C_b^e = C_n^e(body) C_b^n.
            rot = ned_axes_at(source) @ of_pose(out)[0]
            if out.header.frame_id == 'enu':
                enu_ned = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
                rot = ned_axes_at(source) @ enu_ned @ of_pose(out)[0]
            dtheta = angle(rot, of_pose(source)[0])
        assert dtheta < ANGLE_TOL, (out.header.frame_id, dtheta)
        checked += 1
    return checked


@pytest.mark.parametrize('model, ned_mode, origin', MODES)
def test_the_pipelines_transforms_give_back_every_input(model, ned_mode, origin):
    pipeline = pipeline_of(model, ned_mode, origin)
    tree = Tree()
    if origin == 'parameters':
        tree.add(tf_of(pipeline.static_transforms(1, 0)), True)
    else:
        assert pipeline.static_transforms() == ()   # no origin yet, no static transforms
    pairs = []
    for msg in inputs(np.random.default_rng(21), 40, sec0(model)):
        fed = pipeline.odometry(msg)
        assert len(fed.tf) == 1 and fed.dropped is None
        tree.add(tf_of(fed.tf), False)
        if fed.tf_static:
            assert origin == 'first_fix' and not tree.static
            tree.add(tf_of(fed.tf_static), True)
        pairs += [(msg, out) for out in fed.outputs]
    assert set(tree.static) == {('earth', 'ned'), ('earth', 'enu')}
    assert check(tree, pairs, ned_mode) == 3 * 40


def test_local_level_orientations_are_not_the_static_frames():
    # The check above must be able to tell: through the origin's static axes, a
    # local-level orientation 10 km away is off by the angle between the two verticals.
    pipeline = pipeline_of('groves', 'local_level', 'parameters')
    tree = Tree()
    tree.add(tf_of(pipeline.static_transforms(1, 0)), True)
    lat = math.radians(ORIGIN['latitude']) + 1e4 / 6.37e6
    msg = make_odom(geodetic2ecef(lat, math.radians(ORIGIN['longitude']), 500.0), t=(5, 0))
    fed = pipeline.odometry(msg)
    _, dtheta = differences(tree, msg, fed.outputs[1])
    assert dtheta == pytest.approx(1e4 / 6.37e6, rel=0.01)


def test_publish_tf_off_says_nothing_and_changes_no_output():
    settings = Settings(outputs=('eci', 'ned', 'enu'), **ORIGIN)
    off, on = Pipeline(settings), Pipeline(settings)
    on.publish_tf = True
    for msg in inputs(np.random.default_rng(5), 10, 100):
        data = conversions.to_cdr(msg)
        a, b = off.odometry(data), on.odometry(data)
        assert a.tf == () and a.tf_static == () and b.tf
        assert a.outputs == b.outputs


def test_the_static_transforms_follow_the_origin():
    settings = Settings(outputs=('eci', 'ned'), **ORIGIN)
    pipeline = Pipeline(settings)
    before = pipeline.static_transforms()
    pipeline.configure(Settings(outputs=('eci', 'ned'), latitude=-33.9, longitude=151.2))
    after = pipeline.static_transforms()
    assert before[0].translation != after[0].translation
    x, y, z = geodetic2ecef(math.radians(-33.9), math.radians(151.2), 0.0)
    assert np.allclose(after[0].translation, (x, y, z), rtol=0, atol=1e-9)   # m


def test_each_fix_that_becomes_the_origin_brings_its_static_transforms():
    pipeline = pipeline_of('groves', 'fixed', 'first_fix')
    a, b = inputs(np.random.default_rng(2), 2, 10)
    first = pipeline.odometry(a)
    assert pipeline.odometry(a).tf_static == ()   # the origin is set: nothing new
    assert pipeline.reset_origin()[0]
    assert pipeline.static_transforms() == ()     # waiting again
    second = pipeline.odometry(b)
    for fed, msg in ((first, a), (second, b)):
        assert [(t.parent, t.child) for t in fed.tf_static] == [('earth', 'ned'),
                                                                ('earth', 'enu')]
        assert (fed.tf_static[0].sec, fed.tf_static[0].nanosec) == (
            msg.header.stamp.sec, msg.header.stamp.nanosec)
        # The origin is the fix's geodetic position, back in ECEF.
        assert np.linalg.norm(np.subtract(fed.tf_static[0].translation,
                                          of_pose(msg)[1])) < POSITION_TOL


def test_no_eci_output_no_eci_transform():
    pipeline = Pipeline(Settings(outputs=('ned',), **ORIGIN))
    pipeline.publish_tf = True
    fed = pipeline.odometry(inputs(np.random.default_rng(1), 1, 10)[0])
    assert fed.tf == () and fed.outputs[0] is not None
    assert pipeline.direct_stream is not None and not pipeline.direct_stream.tf_out


# --- tf2's interpolation between /tf stamps ---------------------------------------------

def slerp_error(model: str, dt_ns: int, n: int = 5) -> float:
    """Return the largest angle (rad) between tf2's slerp of /tf's C_e^i and the truth.

    At the midpoint of two stamps dt_ns apart, the truth is the midpoint Odometry's own.
    """
    pipeline = pipeline_of(model, 'fixed', 'parameters')
    t0 = (sec0(model) + 7) * 1_000_000_000 + 123_456_789
    worst = 0.0
    for k in range(n):
        rotations = []
        for t in (t0 + k * dt_ns, t0 + k * dt_ns + dt_ns // 2, t0 + (k + 1) * dt_ns):
            msg = make_odom(geodetic2ecef(0.8, 0.2, 0.0), t=divmod(t, 1_000_000_000))
            fed = pipeline.odometry(msg)
            rotations.append(tf_of(fed.tf).transforms[0].transform.rotation)
        worst = max(worst, angle(slerp(rotations[0], rotations[2], 0.5),
                                 matrix(rotations[1])))
    return worst


@pytest.mark.parametrize('model, dt, bound', [
    # rad: Groves' frame turns about one axis at one rate, so slerp is exact (rounding).
    ('groves', 1.0, 1e-15), ('groves', 3600.0, 1e-14),
    # rad: GCRS's precession-nutation turns its axis: about 6e-17 dt^2 (dt in s), 1e-9 rad
    # at about 4000 s.
    ('gcrs', 1.0, 3e-15), ('gcrs', 60.0, 4e-13), ('gcrs', 3600.0, 1e-9)])
def test_slerp_between_stamps(model, dt, bound):
    """tf2 slerps C_e^i between /tf stamps: within `bound` of the stamp's own."""
    assert slerp_error(model, round(dt * 1e9)) < bound


def test_the_gcrs_slerp_error_grows_as_dt_squared():
    # The quadratic the README states: a tenth of the spacing, a hundredth of the error.
    ratio = slerp_error('gcrs', 600_000_000_000) / slerp_error('gcrs', 60_000_000_000)
    assert 70.0 < ratio < 130.0


# --- the node, through rclpy ---------------------------------------------------------------

def static_listener(h: Harness, tree: Tree) -> list[Any]:
    got: list[Any] = []

    def store(msg: TFMessage) -> None:
        got.append(msg)
        tree.add(msg, True)
    h.probe.create_subscription(TFMessage, '/tf_static', store, STATIC)
    return got


@pytest.mark.parametrize('model, ned_mode, origin', [MODES[1], MODES[5]])
def test_the_node_publishes_the_tree(model, ned_mode, origin):
    params = {'publish_tf': True, 'outputs': ['eci', 'ned', 'enu'], 'eci_model': model,
              'ned_mode': ned_mode, 'origin': origin}
    if origin == 'parameters':
        params.update(ORIGIN)
    h = Harness(params)
    try:
        tree = Tree()
        # Subscribed after the node sent /tf_static: a late joiner, as rviz usually is.
        statics = static_listener(h, tree)
        h.probe.create_subscription(TFMessage, '/tf', lambda m: tree.add(m, False), TF)
        for o in ('eci', 'ned', 'enu'):
            h.listen(f'{o}/odom', Odometry)
        h.wait_connected()
        msgs = inputs(np.random.default_rng(3), 20, sec0(model))
        got = h.exchange(msgs, {f'{o}/odom': 20 for o in ('eci', 'ned', 'enu')})
        assert h.spin_until(lambda: len(tree.dynamic) == 20 and statics, 5.0)
        pairs = [(m, got[f'{o}/odom'][k]) for o in ('eci', 'ned', 'enu')
                 for k, m in enumerate(msgs)]
        assert check(tree, pairs, ned_mode) == 60
        assert len(statics) == 1 and len(statics[0].transforms) == 2
        # A new origin at run time: /tf_static again, with the new one.
        h.node.set_parameters([Parameter('latitude', value=-33.9)])
        assert h.spin_until(lambda: len(statics) == 2, 5.0)
        assert h.node.pipeline.origin == origin
        x, y, z = geodetic2ecef(math.radians(-33.9), math.radians(h.node.pipeline.settings
                                                                  .longitude),
                                h.node.pipeline.settings.altitude)
        t = statics[1].transforms[0].transform.translation
        assert np.allclose((t.x, t.y, t.z), (x, y, z), rtol=0, atol=1e-6)   # m
    finally:
        h.close()


def test_publish_tf_at_run_time():
    h = Harness({**ORIGIN, 'outputs': ['eci', 'ned']})
    try:
        assert h.node.tf_publishers() == (None, None)
        tree = Tree()
        statics = static_listener(h, tree)
        assert h.node.set_parameters([Parameter('publish_tf', value=True)])[0].successful
        assert h.spin_until(lambda: len(statics) == 1, 5.0)
        assert set(tree.static) == {('earth', 'ned'), ('earth', 'enu')}
    finally:
        h.close()


def test_without_tf2_msgs_publish_tf_is_refused(monkeypatch):
    monkeypatch.setattr(conversions, 'TF_MESSAGE', None)
    with pytest.raises(ParameterError, match='publish_tf:=true needs the tf2_msgs package'):
        Harness({'publish_tf': True})
    h = Harness()
    try:
        result = h.node.set_parameters([Parameter('publish_tf', value=True)])[0]
        assert not result.successful and result.reason == TF_UNAVAILABLE
        assert not h.node.pipeline.publish_tf
    finally:
        h.close()


HIDDEN = """
import sys
sys.modules['tf2_msgs'] = None   # as where tf2_msgs is not installed
from frame_converter.node import main
sys.exit(main(['--ros-args', '-p', 'publish_tf:=true']))
"""


def test_the_executable_refuses_in_one_line_with_status_1():
    result = subprocess.run([sys.executable, '-c', HIDDEN], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        f'frame_converter: invalid parameters: {TF_UNAVAILABLE}']


# --- convert_bag ----------------------------------------------------------------------------

@pytest.mark.parametrize('storage, origin', [('mcap', 'parameters'), ('sqlite3', 'first_fix')])
def test_a_converted_bag_holds_the_same_tree(tmp_path, storage, origin):
    from test_bag import read_bag, ros_records, write_bag
    msgs = inputs(np.random.default_rng(8), 12, GCRS_STAMP)
    robot = TFMessage(transforms=[TransformStamped(child_frame_id='base_link')])
    records = ros_records([('/ecef/odom', m) for m in msgs])
    # A robot's own /tf in the input: the node's transforms join it.
    records.insert(3, ('/tf', 'tf2_msgs/msg/TFMessage', conversions.to_cdr(robot)))
    source = write_bag(tmp_path / 'in', storage, records)
    out = tmp_path / 'out'
    params = ['-p', 'publish_tf:=true', '-p', 'outputs:=[eci,ned,enu]', '-p',
              'eci_model:=gcrs', '-p', f'origin:={origin}']
    params += [a for k, v in ORIGIN.items() for a in ('-p', f'{k}:={v}')]
    summary = bag.run([str(source), str(out), *params])
    types, records_out = read_bag(out)
    assert types['/tf'] == types['/tf_static'] == 'tf2_msgs/msg/TFMessage'
    tree = Tree()
    outputs: dict[str, list[Any]] = {'/eci/odom': [], '/ned/odom': [], '/enu/odom': []}
    statics = []
    for topic, log_time, data in records_out:
        if topic in ('/tf', '/tf_static'):
            msg = deserialize_message(data, TFMessage)
            if topic == '/tf_static':
                statics.append(log_time)
            if msg.transforms[0].child_frame_id != 'base_link':
                tree.add(msg, topic == '/tf_static')
        elif topic in outputs:
            outputs[topic].append(deserialize_message(data, Odometry))
    # One /tf_static, at the first Odometry's log time; one /tf per Odometry, and the
    # robot's own message kept.
    first = min(t for topic, t, _ in records_out if topic == '/ecef/odom')
    assert statics == [first]
    assert len(tree.dynamic) == 12 and summary.written['/tf'] == 13
    pairs = [(m, outputs[t][k]) for t in outputs for k, m in enumerate(msgs)]
    assert check(tree, pairs, 'fixed') == 36
