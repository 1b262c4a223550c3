"""The README's and docs' promises: code runs, commands exist, tables match, links resolve.

The README is the short first run; the depth is in docs/, one page a subject, and every
check reads the file that holds its text.
"""

from __future__ import annotations

from pathlib import Path
import re
import subprocess
import sys

from frame_converter.parameters import PARAMETERS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()
DOCS = {path: path.read_text() for path in sorted((ROOT / 'docs').glob('*.md'))}
PAGES = {ROOT / 'README.md': README, **DOCS}
LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')


def test_python_example_runs():
    blocks = [(path, block) for path, text in PAGES.items()
              for block in re.findall(r'```python\n(.*?)```', text, flags=re.S)]
    # geographic.md's client example runs against a node in test_geographic.py.
    assert sorted(path.name for path, _ in blocks) == ['geographic.md', 'library.md',
                                                       'library.md']
    blocks = [(path, block) for path, block in blocks if path.name == 'library.md']
    namespace: dict = {}
    for path, block in blocks:   # the second continues the first
        exec(compile(block, str(path.relative_to(ROOT)), 'exec'), namespace)   # noqa: S102
    assert namespace['r_i'].shape == (2, 3)
    assert abs(namespace['h2'] - namespace['h']).max() < 1e-6   # m
    assert namespace['v_gcrs'].shape == (2, 3)


def test_make_targets_exist():
    makefile = (ROOT / 'Makefile').read_text()
    for target in ('test', 'demo', 'bench'):
        assert f'make {target}' in README
        assert re.search(rf'^{target}:', makefile, flags=re.M)
    assert 'make test' in (ROOT / '.ci' / 'run').read_text()


def test_every_parameter_is_in_the_table():
    table = (ROOT / 'docs' / 'parameters.md').read_text()
    for name in PARAMETERS:
        assert f'| `{name}` |' in table, name


def anchors(text: str) -> set[str]:
    """Return the anchors GitHub gives a page's headings."""
    found = set()
    for heading in re.findall(r'^#+ (.+)$', re.sub(r'```.*?```', '', text, flags=re.S),
                              flags=re.M):
        found.add(re.sub(r'[^\w\- ]', '', heading.strip().lower()).replace(' ', '-'))
    return found


def test_every_page_is_linked_from_the_readme():
    linked = {(ROOT / target.split('#')[0]).resolve() for target in LINK.findall(README)}
    assert DOCS and set(DOCS) <= linked, sorted(p.name for p in set(DOCS) - linked)


def test_relative_links_resolve():
    for path, text in PAGES.items():
        for target in LINK.findall(text):
            if re.match(r'[a-z]+:', target):   # http:, https:, mailto:
                continue
            file, _, anchor = target.partition('#')
            dest = (path.parent / file).resolve() if file else path
            assert dest.is_file(), f'{path.name}: {target}'
            if anchor:
                assert anchor in anchors(dest.read_text()), f'{path.name}: {target}'


def test_the_readme_converts_a_real_recording(tmp_path):
    # The README's first real recording, run as written (in the checkout), its output put
    # under tmp_path; the summary says what the README says it shows.
    (line,) = [' '.join(block.replace('\\\n', ' ').split())
               for block in re.findall(r'```sh\n(.*?)```', README, flags=re.S)
               if 'frame_converter.bag test/data/' in block]
    words = line.split()
    assert words[:3] == ['.venv/bin/python', '-m', 'frame_converter.bag']
    words[4] = str(tmp_path / words[4])
    result = subprocess.run([sys.executable, *words[1:]], cwd=ROOT, capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert '  noted: imu at origin vertical 764, imu without orientation 2' in result.stdout
    assert '  dropped: none' in result.stdout
