"""convert_bag under faults: it talks to nobody, says every damage of its input, names inputs.

A live robot beside a conversion (the environment asking for discovery) never hears from
it and is never heard; a bag damaged in any of the ways a disk or a killed recorder damages
one converts what can be read and says, per file, what is wrong, where and how many messages
are lost, with its own exit status; a bag without the node's inputs is refused naming all
three and the bag's topics, with the remap that would convert it.
"""

from __future__ import annotations

import threading
import time

from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from sensor_msgs.msg import NavSatFix

from frame_converter import bag
from messages import make_imu, make_odom
from node_harness import RELIABLE
from test_bag import assert_refused, EPOCH, read_bag, ros_records, string_msg, write_bag

PLANE_THREAD = 'frame_converter data plane'
ROBOT_WAIT = 4.0    # s the first batch waits for the robot to be heard (discovery: < 1 s)


def drive(n: int) -> list[tuple[str, str, bytes]]:
    """Return n Odometry and n Imu of a vehicle moving east, 10 ms apart, as CDR records."""
    msgs: list[tuple[str, object]] = []
    for k in range(n):
        t = (EPOCH + k // 100, (k % 100) * 10_000_000)
        r = [4.0e6 + 0.1 * k, 2.9e6 - 0.2 * k, 4.0e6]
        msgs += [('/ecef/odom', make_odom(r, v=[10.0, -20.0, 0.0], t=t, pose_cov=np.eye(6))),
                 ('/ecef/imu', make_imu(w=[0.0, 0.0, 0.1], t=t))]
    return ros_records(msgs)


class Robot:
    """A live robot on its own Context: ECEF Odometry on /ecef/odom, listening on /ned/odom."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('robot', context=self.context)
        self.heard: list[Odometry] = []
        self.node.create_subscription(Odometry, '/ned/odom', self.heard.append, RELIABLE)
        self.pub = self.node.create_publisher(Odometry, '/ecef/odom', RELIABLE)
        self.msg = make_odom([4.1e6, 2.8e6, 4.0e6], v=[1.0, 2.0, 3.0], t=(EPOCH + 7, 0))
        self.node.create_timer(0.005, lambda: self.pub.publish(self.msg))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(10.0)


@pytest.mark.parametrize('env', [
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
    # Deprecated, and honoured by rcl over ROS_AUTOMATIC_DISCOVERY_RANGE when set.
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF', 'ROS_LOCALHOST_ONLY': '1'},
], ids=['localhost', 'localhost_only'])
def test_a_conversion_beside_a_live_robot_talks_to_nobody(tmp_path, monkeypatch, env):
    source = write_bag(tmp_path / 'in', 'mcap', drive(3000))
    alone = tmp_path / 'alone'
    bag.run([str(source), str(alone)])
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    robot = Robot()
    nodes: list = []
    threads: set[str] = set()
    make_node, batches = bag._make_node, bag._batches

    def recording_node(*args, **kwargs):
        nodes.append(make_node(*args, **kwargs))
        return nodes[-1]

    def waiting_batches(*args, **kwargs):
        # The first batch waits until the robot hears the conversion, a while at most.
        first = True
        for batch in batches(*args, **kwargs):
            deadline = time.monotonic() + (ROBOT_WAIT if first else 0.0)
            while True:
                threads.update(t.name for t in threading.enumerate())
                if robot.heard or time.monotonic() > deadline:
                    break
                time.sleep(0.05)
            first = False
            yield batch

    monkeypatch.setattr(bag, '_make_node', recording_node)
    monkeypatch.setattr(bag, '_batches', waiting_batches)
    try:
        bag.run([str(source), str(tmp_path / 'beside'), '-p', 'data_plane:=true'])
        time.sleep(0.5)    # what the conversion published, were it so, has arrived
    finally:
        robot.close()
    assert robot.heard == []
    assert PLANE_THREAD not in threads
    assert [n.data_plane for n in nodes] == [None]
    assert read_bag(tmp_path / 'beside') == read_bag(alone)
    # The process's environment is the caller's again.
    for name, value in env.items():
        assert bag.os.environ[name] == value


# --- a bag without the inputs ------------------------------------------------------------------

def navsatfix_record(topic: str) -> tuple[str, str, bytes]:
    fix = NavSatFix(latitude=45.0, longitude=9.0, altitude=120.0)
    fix.header.frame_id = 'gnss'
    return topic, 'sensor_msgs/msg/NavSatFix', serialize_message(fix)


@pytest.mark.parametrize('namespace', ['', '/vehicle'])
def test_a_bag_without_the_inputs_is_refused_naming_them_and_the_remaps(tmp_path, capsys,
                                                                         namespace):
    records = [*ros_records([('/odometry/gps', make_odom([4.0e6, 2.9e6, 4.0e6])),
                             ('/imu/data', make_imu()), ('/odometry/filtered', make_odom(
                                 [4.0e6, 2.9e6, 4.0e6]))]),
               navsatfix_record('/fix'), string_msg('hello')]
    source = write_bag(tmp_path / 'in', 'mcap', records)
    argv = [str(source), str(tmp_path / 'out')] + (['--namespace', namespace] if namespace
                                                   else [])
    odom, imu, fix = (f'{namespace}/{name}' for name in ('ecef/odom', 'ecef/imu', 'gnss/fix'))
    assert_refused(tmp_path, capsys, argv, (
        f'input {source} has none of the inputs {odom} (Odometry), {imu} (Imu), {fix} '
        '(NavSatFix); its topics: /chatter (std_msgs/msg/String), /fix '
        '(sensor_msgs/msg/NavSatFix), /imu/data (sensor_msgs/msg/Imu), /odometry/filtered '
        '(nav_msgs/msg/Odometry), /odometry/gps (nav_msgs/msg/Odometry); remap with '
        f'-r {odom}:=/odometry/filtered -r {imu}:=/imu/data -r {fix}:=/fix\n'))


def test_a_bag_of_a_drivers_own_types_only_is_refused_saying_so(tmp_path, capsys):
    source = write_bag(tmp_path / 'in', 'sqlite3', [string_msg('hello')])
    assert_refused(tmp_path, capsys, [str(source), str(tmp_path / 'out')], (
        f'input {source} has none of the inputs /ecef/odom (Odometry), /ecef/imu (Imu), '
        '/gnss/fix (NavSatFix); its topics: /chatter (std_msgs/msg/String); none of them is '
        'an Odometry, Imu or NavSatFix to remap\n'))
