"""package.xml against the code: every imported module declared, every key resolvable.

What `rosdep install --from-paths src --ignore-src -y` and then `colcon build` and
`colcon test` need on a ROS machine, checked without rosdep: the imports of the package,
setup.py, the tests and the benchmark, read with ast, against package.xml's dependencies;
and every key against rosdistro's rosdep database or the repository's own rosdep YAML.
"""

from __future__ import annotations

import ast
from pathlib import Path
import sys

from catkin_pkg.package import parse_package
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = parse_package(str(ROOT / 'package.xml'))
OWN_ROSDEP = yaml.safe_load((ROOT / 'rosdep' / 'frame_converter.yaml').read_text())

# Third-party module (top-level name) -> its rosdep key.
MODULE_KEYS = {
    'numpy': 'python3-numpy',
    'erfa': 'python3-erfa',
    'matplotlib': 'python3-matplotlib',
    'yaml': 'python3-yaml',
    'rosbags': 'python3-rosbags-pip',
    'tqdm': 'python3-tqdm',
    'Cython': 'cython3',
    'setuptools': 'python3-setuptools',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'astropy': 'python3-astropy',
    'pymap3d': 'python3-pymap3d',
    'catkin_pkg': 'python3-catkin-pkg',
    'mcap': 'python3-mcap-pip',
    'dask': 'python3-dask-pip',
    'distributed': 'python3-distributed-pip',
    'psutil': 'python3-psutil',
    'apsw': 'python3-apsw-pip',
    **{name: name for name in ('rclpy', 'nav_msgs', 'sensor_msgs', 'geometry_msgs',
                               'diagnostic_msgs', 'rcl_interfaces', 'std_srvs', 'std_msgs',
                               'lifecycle_msgs',
                               'builtin_interfaces', 'tf2_msgs', 'geographic_msgs',
                               'robot_localization')},
}
# Keys of rosdistro's rosdep/python.yaml (none of base.yaml is used), checked against
# ros/rosdistro at 8468e88 (2026-08-22). Neither file has python3-erfa (nor any erfa) or a
# C compiler key, nor any key of the `mcap` package (PyPI's mcap; the tests' independent
# MCAP reader and writer): those are in rosdep/frame_converter.yaml.
ROSDISTRO_KEYS = {'python3-numpy', 'python3-matplotlib', 'python3-yaml', 'python3-pymap3d',
                  'python3-catkin-pkg', 'python3-pytest', 'python3-hypothesis',
                  'python3-astropy', 'cython3', 'python3-tqdm', 'python3-dev',
                  'python3-setuptools', 'python3-rosbags-pip', 'python3-psutil'}
# ROS packages released for Jazzy (rosdistro jazzy/distribution.yaml, same snapshot).
JAZZY_PACKAGES = {'rclpy', 'nav_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs',
                  'rcl_interfaces', 'std_srvs', 'std_msgs', 'builtin_interfaces',
                  'launch_xml', 'launch_ros', 'tf2_msgs', 'geographic_msgs',
                  'robot_localization', 'lifecycle_msgs'}
# Code that other work adds, whose imports must be declared already: the bag converter
# (frame_converter/bag_conversion.py), the compiled core's build (setup.py) and the node's TF
# (issue 21: tf2_msgs, which the venv builds from interfaces/tf2_msgs).
COMING = {'frame_converter/bag_conversion.py': {'rosbags', 'tqdm'}, 'setup.py': {'Cython'},
          'frame_converter/node.py': {'tf2_msgs'}}
# The platforms the own rosdep keys must cover: Ubuntu 24.04 and Debian 12.
PLATFORMS = {'ubuntu': 'noble', 'debian': 'bookworm'}

EXEC = {d.name for d in PACKAGE.exec_depends}
BUILD = {d.name for d in [*PACKAGE.build_depends, *PACKAGE.buildtool_depends]}
TEST = {d.name for d in PACKAGE.test_depends}
# Where the modules each part of the repository imports must be declared.
NEEDS = {'frame_converter': EXEC, 'setup.py': BUILD, 'test': TEST | EXEC,
         'bench': TEST | EXEC}
KIND = {'frame_converter': 'exec', 'setup.py': 'build', 'test': 'test', 'bench': 'test'}


def sources() -> dict[str, list[Path]]:
    return {'frame_converter': sorted((ROOT / 'frame_converter').glob('*.py')),
            'setup.py': [ROOT / 'setup.py'],
            'test': sorted((ROOT / 'test').glob('*.py')),
            'bench': sorted((ROOT / 'bench').glob('*.py'))}


def local_modules() -> set[str]:
    """Return the repository's own modules: the package, and what tests and bench import."""
    return {'frame_converter'} | {p.stem for part in ('test', 'bench')
                                  for p in (ROOT / part).glob('*.py')}


def third_party_imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {n.split('.')[0] for n in names}
    return found - set(sys.stdlib_module_names) - local_modules()


def imports_by_part() -> dict[str, dict[str, set[str]]]:
    """Part -> module -> files importing it (the coming files' imports included)."""
    found: dict[str, dict[str, set[str]]] = {part: {} for part in NEEDS}
    for part, paths in sources().items():
        for path in paths:
            for module in third_party_imports(path):
                found[part].setdefault(module, set()).add(path.name)
    for file, modules in COMING.items():
        part = file.split('/')[0]
        for module in modules:
            found[part].setdefault(module, set()).add(file + ' (coming)')
    return found


def test_every_imported_module_is_declared():
    missing = []
    for part, modules in imports_by_part().items():
        for module, files in sorted(modules.items()):
            key = MODULE_KEYS.get(module)
            if key is None:
                missing.append(f'{module} ({", ".join(sorted(files))}): no rosdep key known; '
                               'add one to MODULE_KEYS and package.xml')
            elif key not in NEEDS[part]:
                missing.append(f'{module} ({", ".join(sorted(files))}) needs {key} as a '
                               f'{KIND[part]} dependency')
    assert not missing, '\n'.join(missing)


def test_the_scan_finds_what_the_code_imports():
    # The scan itself: known imports of known files (a scan that finds nothing passes the
    # test above vacuously).
    assert {'numpy', 'erfa'} <= third_party_imports(ROOT / 'frame_converter' / 'gcrs.py')
    assert {'rclpy', 'std_srvs'} <= third_party_imports(ROOT / 'frame_converter' / 'node.py')
    assert {'matplotlib', 'yaml'} <= third_party_imports(ROOT / 'frame_converter' / 'demo.py')
    assert 'catkin_pkg' in third_party_imports(ROOT / 'test' / 'test_package_build.py')
    assert {'mcap', 'rosbags'} <= third_party_imports(ROOT / 'test' / 'test_bag_storage.py')
    assert 'setuptools' in third_party_imports(ROOT / 'setup.py')
    assert 'messages' not in third_party_imports(ROOT / 'test' / 'test_node.py')


def test_every_test_dependency_is_used():
    # Nothing runs ament_flake8 or ament_pep257 (ruff lints): a test dependency that no
    # test or benchmark imports is one rosdep installs for nothing.
    imported = {MODULE_KEYS.get(m) for part in ('test', 'bench')
                for m in imports_by_part()[part]}
    assert TEST <= imported, TEST - imported


def test_every_key_resolves():
    declared = {d.name for d in [*PACKAGE.build_depends, *PACKAGE.buildtool_depends,
                                 *PACKAGE.build_export_depends, *PACKAGE.exec_depends,
                                 *PACKAGE.test_depends, *PACKAGE.doc_depends]}
    unresolved = declared - ROSDISTRO_KEYS - JAZZY_PACKAGES - set(OWN_ROSDEP)
    assert not unresolved, f'no rosdep definition for {sorted(unresolved)}'
    assert {'python3-erfa', 'python3-mcap-pip'} <= set(OWN_ROSDEP)
    # The own file adds keys, never redefines rosdistro's (the earlier source would win).
    assert not set(OWN_ROSDEP) & (ROSDISTRO_KEYS | JAZZY_PACKAGES)
    assert set(OWN_ROSDEP) <= declared   # no stale key


def resolve(rule, codename: str):
    """Return (installer, packages) for one OS's rule on `codename`, as rosdep reads it."""
    if isinstance(rule, list):
        return 'apt', rule
    assert isinstance(rule, dict), rule
    if 'pip' in rule:
        return 'pip', rule['pip']['packages']
    chosen = rule.get(codename, rule.get('*'))
    assert chosen is not None, f'nothing for {codename}'
    return resolve(chosen, codename)


@pytest.mark.parametrize('key', sorted(OWN_ROSDEP))
@pytest.mark.parametrize('os_name, codename', PLATFORMS.items())
def test_own_keys_cover_ubuntu_noble_and_debian_bookworm(key, os_name, codename):
    installer, packages = resolve(OWN_ROSDEP[key][os_name], codename)
    assert installer in ('apt', 'pip')
    assert packages and all(isinstance(p, str) and p for p in packages)
    # An unknown release of the same OS still gets something (pip, where apt may not).
    resolve(OWN_ROSDEP[key][os_name], 'a-future-release')


def test_readme_shows_the_rosdep_source_line():
    readme = (ROOT / 'README.md').read_text()
    line = ('echo "yaml file://$PWD/src/frame_converter/rosdep/frame_converter.yaml" | '
            'sudo tee /etc/ros/rosdep/sources.list.d/50-frame-converter.list')
    assert line in readme
    assert line in (ROOT / 'rosdep' / 'frame_converter.yaml').read_text()
    assert 'rosdep install --from-paths src --ignore-src -y' in readme
