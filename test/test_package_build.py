"""The package as a ROS user gets it: colcon build, the install layout, the executable."""

from __future__ import annotations

import math
import os
import platform
from pathlib import Path
import signal
import subprocess
import sys
import time

from catkin_pkg.package import parse_package
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

import frame_converter as fc
from frame_converter.processes import start_node, stop_node
from messages import make_odom, vec

ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT = 30.0   # s, to the first converted message
STOP_TIMEOUT = 15.0    # s, from the signal to the exit


def test_package_xml_is_valid_for_catkin_pkg():
    pkg = parse_package(str(ROOT / 'package.xml'))
    pkg.validate()   # raises on an invalid maintainer e-mail, which would make colcon
    assert pkg.package_format == 3   # treat the package as plain Python
    assert pkg.get_build_type() == 'ament_python'
    assert {d.name for d in pkg.exec_depends} >= {'rclpy', 'nav_msgs', 'sensor_msgs',
                                                  'diagnostic_msgs'}
    assert 'python3-pytest' in {d.name for d in pkg.test_depends}


def test_colcon_build_installs_the_ros_layout(install):
    prefix = install / 'frame_converter'
    assert (prefix / 'share/ament_index/resource_index/packages/frame_converter').is_file()
    assert (prefix / 'share/frame_converter/package.xml').is_file()
    assert (prefix / 'share/frame_converter/config/frame_converter.yaml').is_file()
    exe = prefix / 'lib/frame_converter/frame_converter'
    assert exe.is_file() and os.access(exe, os.X_OK)
    # colcon-ros adds this hook to ament_python packages only: proof it saw one.
    assert (prefix / 'share/frame_converter/hook/ament_prefix_path.dsv').is_file()
    # The interpreter colcon ran with (the same file, whichever symlink names it).
    interpreter, *flags = exe.read_text().splitlines()[0][2:].split()
    assert os.path.samefile(interpreter, sys.executable) and flags == ['-S']
    # The compiled core's builds, both: the AVX2 one wherever gcc targets x86-64.
    built = {p.name.split('.')[0] for p in prefix.rglob('frame_converter/_*.so')}
    assert built == {'_core', '_state', '_pipeline', '_cdr', '_plane'} | (
        {'_core_avx2'} if platform.machine() == 'x86_64' else set())


def first_conversion(topic_in: str, topic_out: str, proc: subprocess.Popen) -> Odometry:
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('executable_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    got: list[Odometry] = []
    pub = node.create_publisher(Odometry, topic_in, qos)
    node.create_subscription(Odometry, topic_out, got.append, qos)
    msg = make_odom([4e6, 2.9e6, 4e6], t=10000.0)
    deadline = time.monotonic() + START_TIMEOUT
    try:
        while not got and time.monotonic() < deadline and proc.poll() is None:
            pub.publish(msg)
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    assert got, 'no conversion from the executable'
    return got[0]


def stop(proc: subprocess.Popen, sig: int) -> tuple[int, str]:
    code, out = stop_node(proc, STOP_TIMEOUT, sig)
    assert code != -9, 'the node did not stop: ' + out
    return code, out


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_installed_executable_converts_and_exits_0(install, sig):
    proc = start_node(install, '-r', 'ecef/odom:=/gnss/odom_ecef', '-r', '__ns:=/vehicle',
                      '-p', 'latitude:=10.0')
    try:
        out = first_conversion('/gnss/odom_ecef', '/vehicle/eci/odom', proc)
    except BaseException:
        proc.kill()
        print(proc.communicate()[0])
        raise
    code, text = stop(proc, sig)
    assert code == 0, text
    np.testing.assert_allclose(vec(out.pose.pose.position),
                               fc.ecef2eci([4e6, 2.9e6, 4e6], 10000.0), atol=1e-6)   # m
    assert out.header.frame_id == 'eci'
    assert math.isfinite(out.twist.twist.linear.x)


def test_executable_refuses_an_invalid_configuration(install):
    proc = start_node(install, '-p', 'twist_frame:=sideways')
    out, _ = proc.communicate(timeout=STOP_TIMEOUT + START_TIMEOUT)
    assert proc.returncode == 1
    assert 'twist_frame' in out


def test_a_machine_without_a_compiler_gets_one_clear_error(tmp_path):
    from frame_converter.processes import copy_package, PACKAGE_FILES
    src = copy_package(ROOT, tmp_path, PACKAGE_FILES)
    for built in src.glob('frame_converter/*.so'):
        built.unlink()
    env = {**os.environ, 'CC': str(tmp_path / 'no-such-compiler')}
    result = subprocess.run([sys.executable, 'setup.py', 'build_ext', '--inplace'], cwd=src,
                            env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode != 0
    assert 'needs a C compiler' in result.stderr and 'Traceback' not in result.stderr
