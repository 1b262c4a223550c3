"""The README's promises: its code runs, its commands exist, its tables match the node."""

from __future__ import annotations

from pathlib import Path
import re

from frame_converter.parameters import PARAMETERS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()


def test_python_example_runs():
    blocks = re.findall(r'```python\n(.*?)```', README, flags=re.S)
    assert len(blocks) == 2
    namespace: dict = {}
    for block in blocks:   # the second continues the first
        exec(compile(block, 'README.md', 'exec'), namespace)   # noqa: S102
    assert namespace['r_i'].shape == (2, 3)
    assert abs(namespace['h2'] - namespace['h']).max() < 1e-6   # m
    assert namespace['v_gcrs'].shape == (2, 3)


def test_make_targets_exist():
    makefile = (ROOT / 'Makefile').read_text()
    for target in ('test', 'demo'):
        assert f'make {target}' in README
        assert re.search(rf'^{target}:', makefile, flags=re.M)
    assert 'make test' in (ROOT / '.ci' / 'run').read_text()


def test_every_parameter_is_in_the_table():
    for name in PARAMETERS:
        assert f'| `{name}` |' in README, name
