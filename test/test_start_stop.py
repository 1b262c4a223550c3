"""Start and stop as a user types them: bad and unknown parameters, a second stop signal.

A value rclpy refuses at start-up is one line and status 1, an override the node does not
declare one warning naming the closest parameter; a second SIGINT or SIGTERM while the
node stops (a launch's process group gets one, `ros2 launch` forwards another) changes
nothing: status 0, no traceback. In-process (spinning.run in a Python of its own, which
signals itself at chosen moments) and with the installed executable.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.parameter import Parameter
import yaml

from frame_converter.node import FrameConverterNode
from frame_converter.parameters import ParameterError, warn_unknown_overrides
from frame_converter.processes import die_with_parent, run_installed, start_node, stop_node
from frame_converter.spinning import EXECUTORS

ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT = 30.0   # s, to 'spinning with' in the node's log
STOP_TIMEOUT = 15.0    # s, from the first signal to the exit


def node_on(context_args: list[str] | None = None,
            overrides: dict[str, object] | None = None) -> tuple[rclpy.Context, object]:
    """Make the node on a Context of its own; return both (the node or the exception)."""
    context = rclpy.Context()
    rclpy.init(context=context, args=context_args)
    try:
        return context, FrameConverterNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in (overrides or {}).items()])
    except Exception as exc:  # noqa: B902
        return context, exc


def close(context: rclpy.Context, node: object) -> None:
    if isinstance(node, FrameConverterNode):
        node.destroy_node()
    rclpy.try_shutdown(context=context)


# --- values rclpy refuses: one line ----------------------------------------------------------

# (override, value, what the line must say beyond 'name:=value')
REFUSED = {
    'integer for a double': ('latitude', 52, ['is an integer', 'floating-point number',
                                              '-90.0 to 90.0', 'write 52.0']),
    'out of range': ('latitude', 100.0, ['floating-point number from -90.0 to 90.0']),
    'far out of range': ('altitude', 1e9, ['from -10000.0 to 100000000.0']),
    'integer for a string': ('ecef_frame_id', 5, ['is an integer', 'takes a string',
                                                  "quote it, '5'"]),
    'string for a list': ('outputs', 'eci', ['is a string', 'list of strings', 'write [eci]']),
    'string for a double': ('max_odom_age', 'soon', ['is a string', 'floating-point number']),
}
SHOWN = {52: '52', 100.0: '100.0', 1e9: '1000000000.0', 5: '5', 'eci': "'eci'",
         'soon': "'soon'"}


@pytest.mark.parametrize('name, value, words', REFUSED.values(), ids=REFUSED.keys())
def test_a_refused_value_is_one_line_naming_it(name, value, words):
    context, node = node_on(overrides={name: value})
    close(context, node)
    assert isinstance(node, ParameterError), node
    line = str(node)
    assert '\n' not in line and line.startswith(f'{name}:={SHOWN[value]}'), line
    for word in words:
        assert word in line, line


def test_an_accepted_value_is_no_error():
    context, node = node_on(overrides={'latitude': 52.0, 'altitude': -1.0e4})
    try:
        assert isinstance(node, FrameConverterNode), node
        assert node.get_parameter('latitude').value == 52.0
    finally:
        close(context, node)


@pytest.mark.parametrize('how', ['-p', '--params-file'])
@pytest.mark.parametrize('name, value, words', [REFUSED['integer for a double'],
                                                REFUSED['out of range'],
                                                REFUSED['far out of range'],
                                                REFUSED['integer for a string']])
def test_the_executable_says_it_in_one_line_with_status_1(install, tmp_path, how, name, value,
                                                           words):
    if how == '-p':
        args = ['-p', f'{name}:={value}']
    else:
        path = tmp_path / 'params.yaml'
        path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {name: value}}}))
        args = ['--params-file', str(path)]
    result = run_installed(install, 'frame_converter', '--ros-args', *args, timeout=60.0)
    assert result.returncode == 1, result.stderr
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr, result.stderr
    line = result.stderr
    assert line.startswith(f'frame_converter: invalid parameters: {name}:={SHOWN[value]}')
    for word in words:
        assert word in line, line


# --- overrides the node does not declare: one warning each ------------------------------------

def test_an_unknown_override_names_the_closest_parameter():
    context, node = node_on(['--ros-args', '-p', 'lattitude:=45.0', '-p',
                             'qos_overrides./ecef/odm.subscription.depth:=5', '-p',
                             'qos_overrides./ecef/odom.subscription.depth:=5', '-p',
                             'zzz:=1'], overrides={'ned_mde': 'local_level'})
    try:
        assert isinstance(node, FrameConverterNode), node
        warnings = warn_unknown_overrides(node)
        assert node.get_parameter('latitude').value == 0.0   # the default origin
    finally:
        close(context, node)
    assert len(warnings) == 4, warnings
    found = {w.split(':=')[0]: w for w in warnings}
    assert 'did you mean latitude?' in found['ignoring lattitude']
    assert 'did you mean ned_mode?' in found['ignoring ned_mde']
    assert 'did you mean qos_overrides./ecef/odom.subscription.depth?' in \
        found['ignoring qos_overrides./ecef/odm.subscription.depth']
    assert 'did you mean' not in found['ignoring zzz']


def test_a_parameter_file_key_for_this_node_is_checked_too(tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({
        'frame_converter': {'ros__parameters': {'longitude': 10.0, 'longtitude': 11.0}},
        'other_node': {'ros__parameters': {'anything': 1.0}}}))
    context, node = node_on(['--ros-args', '--params-file', str(path)])
    try:
        assert isinstance(node, FrameConverterNode), node
        warnings = warn_unknown_overrides(node)
        assert node.get_parameter('longitude').value == 10.0
    finally:
        close(context, node)
    assert len(warnings) == 1 and warnings[0].startswith('ignoring longtitude:=11.0') \
        and warnings[0].endswith('did you mean longitude?'), warnings


def test_known_overrides_are_not_warned_about():
    context, node = node_on(['--ros-args', '-p', 'use_sim_time:=false', '-p',
                             'qos_overrides./eci/imu.publisher.depth:=20'],
                            overrides={'latitude': 1.0})
    try:
        assert isinstance(node, FrameConverterNode), node
        assert warn_unknown_overrides(node) == []
    finally:
        close(context, node)


def wait_for_line(proc: subprocess.Popen, text: str, timeout: float = START_TIMEOUT) -> str:
    """Read the node's output until a line holding `text`; return what was read."""
    # From the pipe's descriptor, not its buffered reader: readline() may take several lines
    # into the reader's buffer, where select() no longer sees them (the line sought among
    # them, a slow start on a busy machine waited for in vain).
    seen = b''
    deadline = time.monotonic() + timeout
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    while text.encode() not in seen and time.monotonic() < deadline:
        if select.select([fd], [], [], 0.1)[0]:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            seen += chunk
    said = seen.decode(errors='replace')
    assert text in said, said
    return said


def test_the_executable_warns_once_per_unknown_override_and_runs(install):
    proc = start_node(install, '-p', 'lattitude:=45.0', '-p', 'outputs:=[ned]')
    try:
        seen = wait_for_line(proc, 'spinning with')
    finally:
        code, out = stop_node(proc, STOP_TIMEOUT)
    out = seen + out
    assert code == 0, out
    warnings = [line for line in out.splitlines() if 'lattitude' in line]
    assert len(warnings) == 1 and '[WARN]' in warnings[0] \
        and 'did you mean latitude?' in warnings[0], out
    # The first line a user sees says what the node converts, before the executor's.
    (said,) = [line for line in out.splitlines() if 'converting ' in line]
    assert '[INFO]' in said and out.index(said) < out.index('spinning with'), out
    assert said.split('converting ', 1)[1] == (
        '/ecef/odom (Odometry), /ecef/imu (Imu), /gnss/fix (NavSatFix) into /ned/odom, '
        '/ned/imu, /ned/gnss; the NED/ENU origin at latitude 45.0 deg, longitude 45.0 deg, '
        "altitude 0.0 m (fixed axes); no ECI output; a sensor-framed Imu's orientation "
        'relative to ENU, its acceleration auto, its outputs raw')


# --- a second stop signal ----------------------------------------------------------------------

# The node stops itself: SIGINT from a timer once it spins, then the second signal at WHEN.
SELF_STOPPING = """
import os, signal, sys, time
from frame_converter.node import FrameConverterNode
from frame_converter.spinning import run

SECOND, WHEN, EXECUTOR = getattr(signal, sys.argv[1]), sys.argv[2], sys.argv[3]


class SelfStopping(FrameConverterNode):
    def __init__(self):
        super().__init__()
        self.timer = self.create_timer(0.2, self.stop)

    def stop(self):
        self.timer.cancel()
        os.kill(os.getpid(), signal.SIGINT)
        if WHEN == 'spinning':
            os.kill(os.getpid(), SECOND)

    def destroy_node(self):
        if WHEN == 'destroying':
            os.kill(os.getpid(), SECOND)
            time.sleep(0.05)   # the signal is handled in here
        super().destroy_node()


run(SelfStopping, [sys.argv[0], '--ros-args', '-p', f'executor:={EXECUTOR}'])
if WHEN == 'returned':
    os.kill(os.getpid(), SECOND)
    time.sleep(0.05)
print('stopped', flush=True)
"""


@pytest.mark.parametrize('executor', EXECUTORS)
@pytest.mark.parametrize('when', ['spinning', 'destroying', 'returned'])
@pytest.mark.parametrize('second', ['SIGINT', 'SIGTERM'])
def test_run_stops_cleanly_through_a_second_signal(executor, when, second):
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join([str(ROOT), os.environ.get(
        'PYTHONPATH', '')])}
    result = subprocess.run([sys.executable, '-c', SELF_STOPPING, second, when, executor],
                            capture_output=True, text=True, env=env, timeout=60.0,
                            preexec_fn=die_with_parent)
    assert result.returncode == 0, result.stderr
    assert result.stdout == 'stopped\n' and 'Traceback' not in result.stderr, result.stderr


@pytest.mark.parametrize('executor', EXECUTORS)
@pytest.mark.parametrize('second, gap', [(signal.SIGINT, 0.01), (signal.SIGINT, 0.05),
                                         (signal.SIGTERM, 0.01), (signal.SIGTERM, 0.05)])
def test_the_executable_exits_0_after_two_signals(install, executor, second, gap):
    # As from a launch: SIGINT to the node's process group, then one more `gap` s later.
    proc = start_node(install, '-p', f'executor:={executor}', new_session=True)
    try:
        seen = wait_for_line(proc, 'spinning with')
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(gap)
        if proc.poll() is None:
            proc.send_signal(second)
        out, _ = proc.communicate(timeout=STOP_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    out = seen + out
    assert proc.returncode == 0, out
    assert 'Traceback' not in out, out


# --- a stop signal during the start -----------------------------------------------------------

# s after the node's script has run its first line, which blocks SIGINT and SIGTERM (its
# signal mask says so; the block is inherited by the Python the ROS wheels' bootstrapper
# re-executes): from there a signal at any moment waits for the node's handler, through
# site, the re-execution, the imports (0.4 s), rclpy.init and the spin. Before the first
# line is the interpreter's own start (some 10 ms), which no Python code can cover
# (docs/running.md).
START_DELAYS = [0.0, 0.005, 0.01, 0.02, 0.04, 0.07, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5]
STOP_BLOCKED = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))
SCRIPT = b'lib/frame_converter/frame_converter'


def wait_for_the_block(proc: subprocess.Popen[str], at_most: float = 0.3) -> None:
    """Wait until `proc` (a shell that executes the node) has SIGINT and SIGTERM blocked.

    At most `at_most` s after it executed the node's script (a node that never blocks them,
    as before this was fixed, is signalled from then on, within its imports).
    """
    deadline = time.monotonic() + START_TIMEOUT
    executed = None
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            status = Path(f'/proc/{proc.pid}/status').read_text()
            cmdline = Path(f'/proc/{proc.pid}/cmdline').read_bytes()
        except OSError:
            status, cmdline = '', b''
        if executed is None and SCRIPT in cmdline:
            executed = time.monotonic()
        blocked = [int(line.split()[1], 16) for line in status.splitlines()
                   if line.startswith('SigBlk:')]
        if blocked and blocked[0] & STOP_BLOCKED == STOP_BLOCKED:
            return
        if executed is not None and time.monotonic() - executed > at_most:
            return
        time.sleep(0.0005)
    raise AssertionError('the node was never executed')


@pytest.mark.parametrize('delay', START_DELAYS)
def test_a_sigint_while_the_node_starts_stops_it_with_status_0(install, delay):
    proc = start_node(install)
    try:
        wait_for_the_block(proc)
        time.sleep(delay)
        rc, out = stop_node(proc, timeout=STOP_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert (rc, 'Traceback' in out) == (0, False), out


# --- two stop signals, 200 times --------------------------------------------------------------

# A parent that has imported the node forks each run: the node's main in the child, which
# says it spins; the parent, 0-3 ms later (where the EventsExecutor builds its wait set,
# which rclpy's own signal handler used to invalidate), sends SIGINT and another 10 ms on.
DOUBLE_SIGNALS = """
import json, os, random, select, signal, sys, time
from rclpy.type_support import check_for_type_support
from frame_converter import node
from frame_converter.node import FrameConverterNode

RUNS, EXECUTOR = int(sys.argv[1]), sys.argv[2]
# The node's message types loaded once, here, not in each child.
import diagnostic_msgs.msg, nav_msgs.msg, rcl_interfaces.msg, rcl_interfaces.srv
import sensor_msgs.msg, std_srvs.srv, tf2_msgs.msg, type_description_interfaces.srv
import lifecycle_msgs.msg, lifecycle_msgs.srv
from frame_converter import geographic
for t in [nav_msgs.msg.Odometry, sensor_msgs.msg.Imu, sensor_msgs.msg.NavSatFix,
          diagnostic_msgs.msg.DiagnosticArray, std_srvs.srv.Trigger, tf2_msgs.msg.TFMessage,
          rcl_interfaces.msg.ParameterEvent, rcl_interfaces.msg.Log,
          type_description_interfaces.srv.GetTypeDescription,
          lifecycle_msgs.msg.TransitionEvent, lifecycle_msgs.srv.ChangeState,
          lifecycle_msgs.srv.GetState, lifecycle_msgs.srv.GetAvailableStates,
          lifecycle_msgs.srv.GetAvailableTransitions,
          *(getattr(geographic, n) for n in ('FromLL', 'FromLLArray', 'ToLL', 'SetDatum')
            if geographic.UNAVAILABLE is None)]:
    check_for_type_support(t)
# And the source lookup of rclpy's logger (inspect's map of module files, some 500 realpath
# calls on a node's first log line), which the children inherit instead of each redoing it.
import inspect
inspect.getframeinfo(inspect.currentframe())
statuses, said = {}, []
for run in range(RUNS):
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        os.dup2(write, 1)
        os.dup2(write, 2)
        os._exit(node.main(['frame_converter', '--ros-args', '-p', f'executor:={EXECUTOR}']))
    os.close(write)
    out = b''
    deadline = time.monotonic() + 10.0
    while b'spinning with' not in out and time.monotonic() < deadline:
        if select.select([read], [], [], 0.5)[0]:
            chunk = os.read(read, 65536)
            if not chunk:
                break
            out += chunk
    time.sleep(random.uniform(0.0, 0.003))
    os.kill(pid, signal.SIGINT)
    time.sleep(0.01)
    os.kill(pid, signal.SIGINT)
    status = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    while chunk := os.read(read, 65536):
        out += chunk
    os.close(read)
    statuses[status] = statuses.get(status, 0) + 1
    if status != 0 or b'Traceback' in out or b'remaining' in out:
        said.append(out.decode(errors='replace')[-2000:])
print(json.dumps({'statuses': statuses, 'said': said[:3]}))
"""


# The 200 runs in parallel streams, one forking parent each (a run at a time in each): each
# run's signals are timed from its own child's line, as in one stream.
STREAMS = 2


def test_two_sigints_10_ms_apart_200_times_stop_the_node_cleanly():
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join([str(ROOT), os.environ.get(
        'PYTHONPATH', '')])}
    procs = [subprocess.Popen([sys.executable, '-c', DOUBLE_SIGNALS, str(200 // STREAMS),
                               'events'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=env, preexec_fn=die_with_parent)
             for _ in range(STREAMS)]
    try:
        results = [proc.communicate(timeout=120.0) for proc in procs]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    statuses: dict[str, int] = {}
    said: list[str] = []
    for proc, (out, err) in zip(procs, results):
        assert proc.returncode == 0, err
        found = json.loads(out.splitlines()[-1])
        for status, count in found['statuses'].items():
            statuses[status] = statuses.get(status, 0) + count
        said += found['said']
    assert (statuses, said) == ({'0': 200}, []), said
