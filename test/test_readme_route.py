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


@pytest.fixture(scope='module')
def home(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp('home')


@pytest.fixture(scope='module')
def shell_env(home) -> dict[str, str]:
    # An activated venv: its bin first on PATH (colcon among it), VIRTUAL_ENV set.
    return {**os.environ, 'HOME': str(home), 'VIRTUAL_ENV': str(BIN.parent),
            'PATH': f'{BIN}:{os.environ["PATH"]}'}


@pytest.fixture(scope='module')
def workspace(home, shell_env) -> Path:
    clone = readme_command(r'git clone .* frame_converter$')
    assert clone.startswith('mkdir -p ~/ws/src && cd ~/ws/src && git clone ')
    copy_package(ROOT, home / 'ws', tracked_files())
    build = readme_command(r'colcon build')
    assert '--packages-select frame_converter' in build
    # The README's line, then what its `. install/setup.sh` left in the environment.
    result = subprocess.run(['sh', '-c', f'set -e\n{build}\nprintf "\\n%s" "$AMENT_PREFIX_PATH"'],
                            cwd=home, env=shell_env, capture_output=True, text=True,
                            timeout=BUILD_TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
    ws = home / 'ws'
    prefixes = result.stdout.rsplit('\n', 1)[-1].split(':')
    assert str(ws / 'install' / 'frame_converter') in prefixes, result.stdout
    return ws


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
