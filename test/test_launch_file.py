"""The launch file, as far as it can be checked without `launch` (not on PyPI).

It parses as XML, uses only the launch XML elements, attributes and substitutions that ROS 2
Jazzy's parsers read, names the installed package and executable, remaps topics the node
has, and every path it builds with $(find-pkg-share frame_converter) exists in an install.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import xml.etree.ElementTree as ET

from catkin_pkg.package import parse_package
import pytest
import rclpy
from rclpy.logging import get_logging_severity_from_string

from frame_converter.node import FrameConverterNode

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'frame_converter.launch.xml'
PACKAGE = parse_package(str(ROOT / 'package.xml')).name

_RUN = {'if', 'unless'}   # every action takes these (launch/action.py)
# element: (attributes, child elements), as the parse() methods of the jazzy branches of
# ros2/launch (launch/frontend/parser.py, actions/declare_launch_argument.py,
# execute_process.py, group_action.py, set_launch_configuration.py,
# include_launch_description.py) and ros2/launch_ros (actions/node.py,
# push_ros_namespace.py) read them.
ELEMENTS: dict[str, tuple[set[str], set[str]]] = {
    'launch': ({'deprecated'}, {'arg', 'let', 'node', 'group', 'include',
                                'push-ros-namespace'}),
    'arg': ({'name', 'default', 'description'} | _RUN, {'choice'}),
    'choice': ({'value'}, set()),
    'let': ({'name', 'value'} | _RUN, set()),
    'group': ({'scoped', 'forwarding'} | _RUN, {'keep', 'arg', 'let', 'node', 'group',
                                               'include', 'push-ros-namespace'}),
    'keep': ({'name', 'value'}, set()),
    'include': ({'file'} | _RUN, {'arg'}),
    'push-ros-namespace': ({'namespace'} | _RUN, set()),
    'node': ({'pkg', 'exec', 'name', 'namespace', 'args', 'ros_args', 'exec_name',
              'output', 'respawn', 'respawn_delay', 'respawn_max_retries', 'cwd',
              'launch-prefix', 'emulate_tty', 'sigterm_timeout', 'sigkill_timeout',
              'shell', 'on_exit'} | _RUN, {'param', 'remap', 'env'}),
    'param': ({'name', 'value', 'from', 'type', 'allow_substs'}, {'param'}),
    'remap': ({'from', 'to'}, set()),
    'env': ({'name', 'value'}, set()),
}
# An `arg` inside an `include` is the included file's argument: name and value.
INCLUDE_ARG = {'name', 'value'}
# @expose_substitution names of the same branches.
SUBSTITUTIONS = {'var', 'env', 'find-pkg-share', 'find-pkg-prefix', 'find-exec',
                 'exec-in-pkg', 'dirname', 'filename', 'anon', 'command', 'eval', 'not',
                 'and', 'or', 'any', 'all', 'equals', 'not-equals', 'if', 'file-content',
                 'param', 'log_dir', 'launch_log_dir'}
SUBSTITUTION = re.compile(r'\$\(([^\s()]+)((?:\s+[^\s()]+)*)\)')
# The arguments the README documents (docs/running.md), and what each must default to.
ARGUMENTS = {'namespace': '', 'params_file': f'$(find-pkg-share {PACKAGE})/config/'
             'frame_converter.yaml', 'odom_topic': 'ecef/odom', 'imu_topic': 'ecef/imu',
             'log_level': 'info', 'gnss_topic': 'gnss/fix', 'autostart': 'true'}

TREE = ET.parse(LAUNCH)   # raises on malformed XML
ROOT_ELEMENT = TREE.getroot()


def walk(element: ET.Element, parent: str | None = None):
    yield element, parent
    for child in element:
        yield from walk(child, element.tag)


def values(element: ET.Element):
    """Yield every attribute value in the file (substitutions live only in attributes)."""
    for e, _ in walk(element):
        yield from e.attrib.values()


def test_only_documented_elements_and_attributes():
    assert ROOT_ELEMENT.tag == 'launch'
    for element, parent in walk(ROOT_ELEMENT):
        assert element.tag in ELEMENTS, element.tag
        attributes, children = ELEMENTS[element.tag]
        if element.tag == 'arg' and parent == 'include':
            attributes = INCLUDE_ARG
        assert set(element.attrib) <= attributes, (element.tag, element.attrib)
        assert {c.tag for c in element} <= children, element.tag
        assert not (element.text or '').strip(), f'text in <{element.tag}>'


def test_only_documented_substitutions_of_declared_arguments():
    declared = {e.get('name') for e, _ in walk(ROOT_ELEMENT) if e.tag in ('arg', 'let')}
    used = set()
    for value in values(ROOT_ELEMENT):
        assert value.count('$(') == len(SUBSTITUTION.findall(value)), value
        for name, args in SUBSTITUTION.findall(value):
            assert name in SUBSTITUTIONS, name
            if name == 'var':
                assert args.strip() in declared, args
                used.add(args.strip())
    assert used == declared   # no argument declared and then ignored


def test_the_arguments_the_readme_documents():
    args = {e.get('name'): e for e in ROOT_ELEMENT if e.tag == 'arg'}
    assert {n: a.get('default') for n, a in args.items()} == ARGUMENTS
    levels = [c.get('value') for c in args['log_level'] if c.tag == 'choice']
    assert ARGUMENTS['log_level'] in levels
    running = (ROOT / 'docs' / 'running.md').read_text()   # the README links its table
    for name in ARGUMENTS:
        assert f'`{name}`' in running, name
    assert f'ros2 launch {PACKAGE} {LAUNCH.name}' in (ROOT / 'README.md').read_text()


def the_node() -> ET.Element:
    nodes = ROOT_ELEMENT.findall('node')
    assert len(nodes) == 1
    return nodes[0]


def test_node_takes_every_argument():
    node = the_node()
    assert node.get('namespace') == '$(var namespace)'
    assert '--log-level $(var log_level)' in node.get('ros_args')
    assert [p.attrib for p in node.findall('param')] == [
        {'from': '$(var params_file)'}, {'name': 'autostart', 'value': '$(var autostart)'}]
    remaps = {r.get('from'): r.get('to') for r in node.findall('remap')}
    assert remaps == {'ecef/odom': '$(var odom_topic)', 'ecef/imu': '$(var imu_topic)',
                      'gnss/fix': '$(var gnss_topic)'}


def test_remapped_names_are_the_nodes_inputs_and_log_levels_are_valid():
    node = the_node()
    args = {e.get('name'): e for e in ROOT_ELEMENT if e.tag == 'arg'}
    for level in [c.get('value') for c in args['log_level'] if c.tag == 'choice']:
        # rcutils' own parser of --log-level values (it raises on an unknown one).
        get_logging_severity_from_string(level)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        converter = FrameConverterNode(context=context)
        inputs = {s.topic_name for s in converter.input_subscriptions}
        converter.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert {'/' + r.get('from') for r in node.findall('remap')} == inputs
    assert node.get('name') == 'frame_converter'


@pytest.fixture(scope='module')
def share(install) -> Path:
    return install / PACKAGE / 'share' / PACKAGE


def test_installed_with_the_package(install, share):
    assert (share / 'launch' / LAUNCH.name).read_bytes() == LAUNCH.read_bytes()
    node = the_node()
    assert node.get('pkg') == PACKAGE
    # Where launch_ros looks for an executable: <prefix>/lib/<package>/<exec>.
    exe = install / PACKAGE / 'lib' / node.get('pkg') / node.get('exec')
    assert exe.is_file() and os.access(exe, os.X_OK)


def test_every_find_pkg_share_path_exists_in_the_install(share):
    paths = []
    for value in values(ROOT_ELEMENT):
        for match in re.finditer(r'\$\(find-pkg-share\s+([^\s()]+)\)([^\s$]*)', value):
            assert match.group(1) == PACKAGE, match.group(0)
            paths.append(match.group(2))
    assert paths, 'no $(find-pkg-share) path'
    for path in paths:
        assert (share / path.lstrip('/')).is_file(), path
