"""Run a module (`-m name`) or a script as Python would, then record its own peak RSS.

`python bench/peak_rss.py REPORT -m module args...` or `... REPORT script.py args...`
writes VmHWM (kB) of this process to REPORT when the program ends, whatever its exit.
VmHWM belongs to the address space that exec created, so it is the program's own peak;
getrusage's ru_maxrss is not: Linux carries the parent's high-water mark across fork and
exec into the child, so a child of a large benchmark process reports the benchmark's size.
"""

from __future__ import annotations

import os
from pathlib import Path
import runpy
import sys


def vm_hwm_kb() -> int:
    """Return this process's peak resident set size, kB (/proc/self/status VmHWM)."""
    for line in Path('/proc/self/status').read_text().splitlines():
        if line.startswith('VmHWM:'):
            return int(line.split()[1])
    raise RuntimeError('no VmHWM in /proc/self/status')


def main() -> None:
    report, *rest = sys.argv[1:]
    code: int | str | None = 0
    try:
        # sys.path[0] as python itself sets it: the working directory for -m, else the
        # script's directory (this file's is not the program's).
        if rest[0] == '-m':
            sys.argv = [rest[1], *rest[2:]]
            sys.path[0] = os.getcwd()
            runpy.run_module(rest[1], run_name='__main__', alter_sys=True)
        else:
            sys.argv = rest
            sys.path[0] = str(Path(rest[0]).resolve().parent)
            runpy.run_path(rest[0], run_name='__main__')
    except SystemExit as exc:
        code = exc.code
    finally:
        Path(report).write_text(str(vm_hwm_kb()))
    sys.exit(code)


if __name__ == '__main__':
    main()
