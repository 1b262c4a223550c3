"""Test-run isolation: every run gets its own ROS domain, loopback discovery and a log dir."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
import random
import tempfile

import pytest

# Set before any test imports rclpy, and inherited by the subprocesses tests start, so that
# concurrent runs on one machine never see each other and nothing leaves loopback.


def _claim_domain() -> str:
    """Return a ROS domain id no other test run on this machine holds, and hold it.

    Runs claim ids with an exclusive lock on a file per id (released when the process
    ends), so concurrent runs (CI jobs, developers) never see each other's messages; a
    random pick alone collides one time in a hundred per pair of runs.
    """
    ids = list(range(1, 102))
    random.SystemRandom().shuffle(ids)
    for domain in ids:
        fd = os.open(os.path.join(tempfile.gettempdir(), f'frame_converter_domain_{domain}.lock'),
                     os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _HELD.append(fd)
        return str(domain)
    raise RuntimeError('every ROS domain id 1-101 is held by another test run')


_HELD: list[int] = []
if 'FRAME_CONVERTER_TEST_DOMAIN' not in os.environ:
    os.environ['FRAME_CONVERTER_TEST_DOMAIN'] = _claim_domain()
os.environ['ROS_DOMAIN_ID'] = os.environ['FRAME_CONVERTER_TEST_DOMAIN']
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='frame_converter_roslog_')
os.environ.pop('ROS_STATIC_PEERS', None)

# Property tests: derandomized so CI runs the same examples every time, bounded in count.
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile('frame_converter', derandomize=True, max_examples=150,
                          deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'frame_converter'))


@pytest.fixture(scope='session')
def install(request, tmp_path_factory):
    """Return the install prefix of a colcon workspace holding this checkout's package."""
    from frame_converter.processes import build_workspace
    # The README route's build (test_readme_route), when this run has it, started now: it
    # compiles beside this one instead of after it.
    if any('readme_build' in item.fixturenames for item in request.session.items):
        request.getfixturevalue('readme_build')
    root = Path(__file__).resolve().parents[1]
    return build_workspace(root, tmp_path_factory.mktemp('ws'))


@pytest.fixture(scope='session')
def readme_build(tmp_path_factory):
    """Start the README's build line in a fresh HOME (test_readme_route.ReadmeBuild)."""
    from test_readme_route import ReadmeBuild
    build = ReadmeBuild(tmp_path_factory.mktemp('home'))
    yield build
    build.stop()


def _processes_of_this_run() -> list[tuple[int, str]]:
    """Return (pid, command) of live processes started by this test run (its log dir)."""
    marker = f"ROS_LOG_DIR={os.environ['ROS_LOG_DIR']}".encode()
    found = []
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if marker not in (proc / 'environ').read_bytes().split(b'\0'):
                continue
            if (proc / 'stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z':
                continue
            found.append((int(proc.name), (proc / 'cmdline').read_bytes().decode(
                errors='replace').replace('\0', ' ')))
        except OSError:
            continue
    return found


def pytest_sessionfinish(session, exitstatus):
    """Fail the run if a test left a process behind (and stop it)."""
    import signal
    left = _processes_of_this_run()
    for pid, _ in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    if left:
        print('\nprocesses left behind by the tests:\n' + '\n'.join(c for _, c in left))
        session.exitstatus = 1
