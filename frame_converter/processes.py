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

PACKAGE_FILES = ['package.xml', 'setup.py', 'setup.cfg', 'resource', 'frame_converter',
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
    joined; `close()` stops them all.
    """

    def __init__(self, work: Path, env: Mapping[str, str], workers: int = 2,
                 timeout: float = 60.0) -> None:
        from distributed import Client   # Dask is imported only where it is used
        file = work / 'scheduler.json'
        self.procs = [subprocess.Popen(
            [sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host', '127.0.0.1',
             '--port', '0', '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
             '--scheduler-file', str(file)], cwd=work, env=dict(env),
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=die_with_parent)]
        try:
            deadline = time.monotonic() + timeout
            while not file.exists():
                if self.procs[0].poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError('the Dask scheduler did not start')
                time.sleep(0.05)
            time.sleep(0.1)   # written whole
            self.address: str = json.loads(file.read_text())['address']
            self.procs.append(subprocess.Popen(
                [sys.executable, '-m', 'distributed.cli.dask_worker', self.address,
                 '--nworkers', str(workers), '--nthreads', '1', '--host', '127.0.0.1',
                 '--no-dashboard', '--dashboard-address', '127.0.0.1:0'], cwd=work,
                env=dict(env), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                preexec_fn=die_with_parent))
            with Client(self.address, timeout=30) as client:
                client.wait_for_workers(workers, timeout=timeout)
                self.workers: list[int] = list(client.run(os.getpid).values())
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Stop the workers, then the scheduler (SIGTERM, SIGKILL after 30 s)."""
        for proc in reversed(self.procs):
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
