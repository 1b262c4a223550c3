"""The README's route without a ROS install, its commands run as written.

A new workspace in a fresh HOME gets the repository's tracked files in ~/ws/src (what the
README's `git clone` gives, with this checkout's working copy of each file); then the
README's own build line runs in a shell whose PATH starts with this venv's bin (an activated
venv, as the README sets up), and the README's start command runs the installed node. Each
command is read from README.md, so a change there is a change here.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from frame_converter.processes import copy_package
from test_package_build import first_conversion, stop

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()
BIN = Path(sys.executable).parent
BUILD_TIMEOUT = 300.0   # s


def readme_commands() -> list[str]:
    """Return the logical lines (continuations joined) of the README's sh blocks."""
    lines = []
    for block in re.findall(r'```sh\n(.*?)```', README, flags=re.S):
        lines += [line.strip() for line in block.replace('\\\n', ' ').splitlines()]
    return [re.sub(r'\s+', ' ', line) for line in lines if line and not line.startswith('#')]


def readme_command(pattern: str) -> str:
    found = [line for line in readme_commands() if re.search(pattern, line)]
    assert len(found) == 1, f'{pattern!r} in the README: {found}'
    return found[0]


def tracked_files() -> list[str]:
    if shutil.which('git') is None or not (ROOT / '.git').exists():
        pytest.skip('not a git checkout')
    out = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    return [name for name in out.split('\0') if name and (ROOT / name).is_file()]


class ReadmeBuild:
    """The README's route up to its build line, the build started in a shell of its own.

    In a fresh HOME: the tracked files in ~/ws/src, then the README's build line in a shell
    whose PATH starts with this venv's bin (an activated venv: colcon among it,
    VIRTUAL_ENV set). Started by the session's `readme_build` fixture (conftest), beside
    the session's own colcon build when the run has both; `workspace()` waits for it.
    """

    def __init__(self, home: Path) -> None:
        self.home = home
        self.env = {**os.environ, 'HOME': str(home), 'VIRTUAL_ENV': str(BIN.parent),
                    'PATH': f'{BIN}:{os.environ["PATH"]}'}
        self.proc: subprocess.Popen[bytes] | None = None
        self.error: BaseException | None = None   # raised by workspace(), in the tests
        self.stdout, self.stderr = home / 'build.stdout', home / 'build.stderr'
        try:
            clone = readme_command(r'git clone .* frame_converter$')
            assert clone.startswith('mkdir -p ~/ws/src && cd ~/ws/src && git clone ')
            copy_package(ROOT, home / 'ws', tracked_files())
            build = readme_command(r'colcon build')
            assert '--packages-select frame_converter' in build
            # The README's line, then what its `. install/setup.sh` left in the environment.
            # Its output to files: a pipe nobody reads while it runs could fill and stop it.
            with self.stdout.open('wb') as out, self.stderr.open('wb') as err:
                self.proc = subprocess.Popen(
                    ['sh', '-c', f'set -e\n{build}\nprintf "\\n%s" "$AMENT_PREFIX_PATH"'],
                    cwd=home, env=self.env, stdout=out, stderr=err, start_new_session=True)
            self.deadline = time.monotonic() + BUILD_TIMEOUT
        except (Exception, pytest.skip.Exception) as exc:   # noqa: B902
            self.error = exc

    def workspace(self) -> Path:
        """Wait for the build; return ~/ws, or fail as the build did."""
        if self.error is not None:
            raise self.error
        assert self.proc is not None
        try:
            self.proc.wait(timeout=max(0.0, self.deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.stop()
            raise
        stdout = self.stdout.read_text(errors='replace')
        assert self.proc.returncode == 0, stdout + self.stderr.read_text(errors='replace')
        ws = self.home / 'ws'
        prefixes = stdout.rsplit('\n', 1)[-1].split(':')
        assert str(ws / 'install' / 'frame_converter') in prefixes, stdout
        return ws

    def stop(self) -> None:
        """Kill the build if it still runs (its process group: the shell, colcon, the compiler)."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)   # the shell and colcon under it
            self.proc.wait()


@pytest.fixture(scope='module')
def home(readme_build) -> Path:
    return readme_build.home


@pytest.fixture(scope='module')
def shell_env(readme_build) -> dict[str, str]:
    return readme_build.env


@pytest.fixture(scope='module')
def workspace(readme_build) -> Path:
    return readme_build.workspace()


def test_readme_build_line_builds_the_package(workspace):
    prefix = workspace / 'install' / 'frame_converter'
    exe = prefix / 'lib' / 'frame_converter' / 'frame_converter'
    assert exe.is_file() and os.access(exe, os.X_OK)
    # The venv's Python runs it (the same file, whichever symlink names it).
    interpreter, *flags = exe.read_text().splitlines()[0][2:].split()
    assert os.path.samefile(interpreter, sys.executable) and flags == ['-S']
    share = prefix / 'share' / 'frame_converter'
    for path in ('package.xml', 'config/frame_converter.yaml',
                 'launch/frame_converter.launch.xml'):
        assert (share / path).is_file(), path


def test_readme_venv_lines_name_the_requirements():
    venv = readme_command(r'-m venv ')
    pip = readme_command(r'pip install -r ')
    assert 'requirements.txt' in pip and '~/ws/src/frame_converter/' in pip
    activate = re.search(r'\. (\S+)/bin/activate', venv)
    assert activate and '/ws/' not in activate.group(1) + '/'   # colcon would crawl it


def test_readme_start_command_runs_the_installed_node(workspace, shell_env):
    start = readme_command(r'^install/frame_converter/lib/frame_converter/frame_converter ')
    assert ' --ros-args ' in start
    odom_in = re.search(r'-r ecef/odom:=(\S+)', start).group(1)
    namespace = re.search(r'-r __ns:=(\S+)', start).group(1)
    proc = subprocess.Popen(['sh', '-c', f'. install/setup.sh && exec {start}'],
                            cwd=workspace, env=shell_env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        out = first_conversion(odom_in, f'{namespace}/eci/odom', proc)
    except BaseException:
        proc.kill()
        print(proc.communicate()[0])
        raise
    code, text = stop(proc, signal.SIGINT)
    assert code == 0, text
    assert out.header.frame_id == 'eci'
