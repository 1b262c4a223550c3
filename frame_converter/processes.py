"""Processes for the demo, the tests and the benchmark: build, start, stop, spin.

Starting the node the way a user does (a colcon-built workspace, its setup script, the
installed executable with the shipped parameter file), stopping it by signal, keeping ROS
traffic on loopback, and spinning a probe node in a thread of its own.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import IO, Mapping

import rclpy
from rclpy.executors import SingleThreadedExecutor

__all__ = ['PACKAGE_FILES', 'copy_package', 'build_workspace', 'installed_config',
           'die_with_parent', 'start_node', 'stop_node', 'run_installed', 'isolate_ros',
           'processes_using', 'SpinningNode', 'DaskScheduler']

PACKAGE_FILES = ['package.xml', 'setup.py', 'setup.cfg', 'resource', 'scripts',
                 'frame_converter',
                 'config', 'launch', 'README.md']


def copy_package(source: Path, workspace: Path, names: list[str]) -> Path:
    """Copy the files and folders `names` of `source` to workspace/src/frame_converter."""
    src = workspace / 'src' / 'frame_converter'
    if src.exists():
        shutil.rmtree(src)
    src.mkdir(parents=True)
    for name in names:
        path = source / name
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns('__pycache__'))
        elif path.exists():
            shutil.copy2(path, src / name)
    return src


def build_workspace(source: Path, workspace: Path) -> Path:
    """Copy the package into workspace/src, `colcon build` it; return the install prefix."""
    copy_package(source, workspace, PACKAGE_FILES)
    colcon = Path(sys.executable).parent / 'colcon'
    result = subprocess.run([str(colcon), 'build', '--event-handlers', 'console_direct-'],
                            cwd=workspace, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        raise RuntimeError('colcon build failed:\n' + result.stdout + result.stderr)
    return workspace / 'install'


def installed_config(install: Path) -> Path:
    """Return the shipped parameter file as installed."""
    return install / 'frame_converter' / 'share' / 'frame_converter' / 'config' \
        / 'frame_converter.yaml'


def die_with_parent() -> None:
    """Ask Linux for SIGTERM to the calling process when its parent dies (elsewhere: no-op).

    Called in a child before its exec (the flag survives the exec), so that no node
    outlives the program that started it (a killed test run, say).
    """
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def start_node(install: Path, *ros_args: str, new_session: bool = False,
               output: int | IO[str] = subprocess.PIPE) -> subprocess.Popen[str]:
    """Start the installed executable as a user would: sourced workspace, shipped YAML.

    `new_session`: in a session (and process group) of its own, out of reach of the
    terminal's Ctrl-C, for a parent that stops its children itself. `output`: where its
    stdout and stderr go (a pipe, or a log file for a node that runs long).
    """
    command = '. "$1/setup.sh" && shift && exec frame_converter "$@"'
    env = {**os.environ,
           'PATH': f'{install}/frame_converter/lib/frame_converter:' + os.environ['PATH']}
    return subprocess.Popen(
        ['sh', '-c', command, 'sh', str(install), '--ros-args', '--params-file',
         str(installed_config(install)), *ros_args],
        stdout=output, stderr=subprocess.STDOUT, text=True, env=env,
        preexec_fn=die_with_parent, start_new_session=new_session)


def stop_node(proc: subprocess.Popen[str], timeout: float = 15.0,
              sig: int = signal.SIGINT) -> tuple[int, str]:
    """Signal the node and return its exit status and output; kill it if it hangs (-9)."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return -9, out
    return proc.returncode, out


def run_installed(install: Path, executable: str, *args: str,
                  timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    """Run an installed executable of the package to its end, as a user would (sourced)."""
    command = '. "$1/setup.sh" && shift && exec "$0" "$@"'
    env = {**os.environ,
           'PATH': f'{install}/frame_converter/lib/frame_converter:' + os.environ['PATH']}
    return subprocess.run(['sh', '-c', command, executable, str(install), *args],
                          capture_output=True, text=True, env=env, timeout=timeout,
                          preexec_fn=die_with_parent)


def isolate_ros() -> None:
    """Keep the demo's traffic on loopback, in a domain of its own unless one is chosen."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='frame_converter_demo_'))


def processes_using(path: Path) -> list[str]:
    """Return the command lines of live processes that name `path`."""
    found = []
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if (proc / 'stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z':
                continue
            cmdline = (proc / 'cmdline').read_bytes().decode(errors='replace')
        except OSError:
            continue
        if str(path) in cmdline:
            found.append(cmdline.replace('\0', ' '))
    return found


class SpinningNode:
    """A node on a Context of its own, spun by a background thread until close()."""

    def __init__(self, name: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def start(self) -> None:
        """Start spinning, once the node's entities are created."""
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        """Stop the thread, destroy the node and shut the context down."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


class DaskScheduler:
    """`dask scheduler` and `dask worker --nworkers N --nthreads 1` on loopback.

    As a user starts them, for the tests and the benchmark of convert_bag's --scheduler.
    Started in `work` with the environment `env`, killed with this process if it dies;
    `address` is the scheduler's, `workers` the worker processes' pids once they all
    joined; `close()` stops them all. Their output goes to scheduler.log and workers.log
    in `logs` (`work` unless given); if either does not start, a RuntimeError says whether
    it exited (with what status) or ran out of `timeout`, and the last lines it wrote.
    """

    def __init__(self, work: Path, env: Mapping[str, str], workers: int = 2,
                 timeout: float = 60.0, logs: Path | None = None) -> None:
        from distributed import Client   # Dask is imported only where it is used
        # Absolute: the processes run in `work`, where a relative path names another place
        # (make bench's `--output bench_output`: the scheduler, told to write its address
        # to bench_output/fleet_bench/scheduler.json from there, could not, and exited).
        work = work.absolute()
        logs = work if logs is None else logs.absolute()
        logs.mkdir(parents=True, exist_ok=True)
        file = work / 'scheduler.json'
        no_dashboard = ['--no-dashboard', '--dashboard-address', '127.0.0.1:0']
        self.procs: list[subprocess.Popen[bytes]] = []
        try:
            scheduler = self._start(work, env, logs / 'scheduler.log', 'dask_scheduler',
                                    '--host', '127.0.0.1', '--port', '0', *no_dashboard,
                                    '--scheduler-file', str(file))
            deadline = time.monotonic() + timeout
            while True:
                try:
                    self.address: str = json.loads(file.read_text())['address']
                    break
                except (OSError, ValueError, KeyError):   # not there, or not whole yet
                    pass
                if scheduler.poll() is not None or time.monotonic() > deadline:
                    raise _not_started('the Dask scheduler', scheduler,
                                       logs / 'scheduler.log', timeout)
                time.sleep(0.05)
            worker = self._start(work, env, logs / 'workers.log', 'dask_worker', self.address,
                                 '--nworkers', str(workers), '--nthreads', '1',
                                 '--host', '127.0.0.1', *no_dashboard)
            try:
                with Client(self.address, timeout=30) as client:
                    client.wait_for_workers(workers, timeout=timeout)
                    self.workers: list[int] = list(client.run(os.getpid).values())
            except Exception as exc:
                raise _not_started('the Dask workers', worker, logs / 'workers.log',
                                   timeout) from exc
        except BaseException:
            self.close()
            raise

    def _start(self, work: Path, env: Mapping[str, str], log: Path, command: str,
               *args: str) -> subprocess.Popen[bytes]:
        """Start distributed.cli.`command` in `work`, its stdout and stderr to `log`."""
        with log.open('wb') as output:   # the child writes through a copy of its own
            proc = subprocess.Popen(
                [sys.executable, '-m', f'distributed.cli.{command}', *args], cwd=work,
                env=dict(env), stdout=output, stderr=subprocess.STDOUT,
                preexec_fn=die_with_parent)
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        """Stop the workers, then the scheduler (SIGTERM, SIGKILL after 30 s)."""
        for proc in reversed(self.procs):
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _not_started(what: str, proc: subprocess.Popen[bytes], log: Path, timeout: float,
                 lines: int = 20) -> RuntimeError:
    """Say why `what` did not start: its exit status or the timeout, and what it wrote."""
    status = proc.poll()
    why = f'did not start within {timeout:g} s (stopped)' if status is None else \
        f'exited with status {status}'
    try:
        tail = log.read_text(errors='replace').splitlines()[-lines:]
    except OSError:
        tail = []
    return RuntimeError(f'{what} {why}; the last lines of its output ({log}):\n'
                        + ('\n'.join(tail) if tail else '(none)'))
