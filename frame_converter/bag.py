"""`convert_bag`: the command line of the bag tool, one conversion here or many on the fleet.

`convert_bag INPUT OUTPUT` converts in this process (`run`, on bag_conversion's API); with
`--output-dir`, `--jobs` above 1 or `--scheduler` the fleet (`fleet.run_fleet`) converts,
on Dask. The conversion itself is bag_conversion's, which imports neither this module nor
the fleet.

Run: convert_bag INPUT OUTPUT [--params-file FILE] [-p NAME:=VALUE] [-r FROM:=TO]
[--namespace NS] [--storage mcap|sqlite3] [--overwrite]   (or python -m frame_converter.bag);
convert_bag INPUT... --output-dir DIR [--jobs N | --scheduler ADDRESS] [the same options]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import shutil
import signal
import sys
import tempfile
import time
from typing import Any, Sequence

from .bag_conversion import BagError, check_output, convert_source, DAMAGED, Interrupted, \
    open_source, Options, replace_output, STORAGES, Summary
from .bag_input import one_line as _one_line

__all__ = ['DAMAGED', 'main', 'parse_args', 'run']


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Return the parsed command line (argparse exits with status 2 on a bad one)."""
    parser = argparse.ArgumentParser(
        prog='convert_bag', description='Convert the ECEF Odometry and Imu of recorded bags '
        '(rosbag2 MCAP or SQLite, ROS 1) offline, exactly as the frame_converter node would.',
        usage='%(prog)s INPUT OUTPUT [options] | %(prog)s INPUT... --output-dir DIR [options]')
    parser.add_argument('paths', type=Path, nargs='+', metavar='INPUT',
                        help='a bag (directory or file) or a directory holding bags; without '
                        '--output-dir: INPUT OUTPUT, the bag to write')
    parser.add_argument('--output-dir', type=Path, metavar='DIR',
                        help='convert every INPUT into DIR/<its name>_converted')
    parser.add_argument('--jobs', type=_jobs, metavar='N',
                        help='parallel conversions, on a local Dask cluster of N worker '
                        'processes (default with --output-dir: the CPUs this process may use, '
                        'or this process alone when the inputs are too small for a cluster '
                        'to pay for its start)')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='run on this running Dask scheduler (tcp://HOST:8786) instead')
    parser.add_argument('--dashboard', action='store_true',
                        help="serve the Dask cluster's dashboard and print its address")
    parser.add_argument('--params-file', type=Path,
                        help="the node's parameter file (keyed /** or by node name)")
    parser.add_argument('-r', '--remap', action='append', default=[], metavar='FROM:=TO',
                        help='topic remap, as --ros-args -r (repeatable)')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='one parameter, as --ros-args -p (repeatable)')
    parser.add_argument('--namespace', default='', help="the node's namespace")
    parser.add_argument('--storage', choices=sorted(STORAGES),
                        help="output storage (default: the input's)")
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing output (with --output-dir: convert again '
                        'the outputs a run completed before, which are skipped otherwise)')
    args = parser.parse_args(argv)
    if args.output_dir is None and len(args.paths) != 2:
        parser.error('give INPUT OUTPUT, or INPUT... --output-dir DIR')
    return args


def _jobs(text: str) -> int:
    try:
        jobs = int(text)
    except ValueError:
        jobs = 0
    if jobs < 1:
        raise argparse.ArgumentTypeError(f'--jobs takes a whole number from 1, not {text!r}')
    return jobs


def _interrupt(signum: int, frame: Any) -> None:
    raise Interrupted(signum)




def run(argv: Sequence[str] | None = None) -> Summary:
    """Convert INPUT into OUTPUT in this process; return the summary, raise BagError on a problem.

    The output is written to a temporary directory beside OUTPUT and renamed at the end,
    so OUTPUT is the complete bag or, after a failure, what it was before.
    """
    args = parse_args(argv)
    if args.output_dir is not None:
        raise BagError("run() converts one INPUT into OUTPUT; --output-dir is main()'s")
    started = time.monotonic()
    options = Options.from_args(args)
    source_path, output = args.paths
    source = open_source(source_path)
    try:
        check_output(output, source_path, options.overwrite)
        # Made with SIGINT and SIGTERM held, so that a stop (main's handler raises
        # Interrupted) finds the staging directory's cleanup in place, never just before it.
        held = signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, signal.SIGTERM))
        try:
            scratch = Path(tempfile.mkdtemp(prefix=f'.{output.name}.', suffix='.partial',
                                            dir=output.parent))
        except OSError as exc:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
            raise BagError(f'cannot write beside {output}: {_one_line(exc)}') from None
        try:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
            summary = convert_source(source, scratch / output.name, options, output)
            try:
                replace_output(scratch / output.name, output, scratch / 'replaced')
            except OSError as exc:
                raise BagError(f'cannot write {output}: {_one_line(exc)}') from None
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
    finally:
        source.close()
    summary.seconds = time.monotonic() - started
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """Run convert_bag; print the summary; return 0, 3 (DAMAGED), or 1 with one line on stderr.

    INPUT OUTPUT converts in this process, as run() (with --jobs above 1 or --scheduler, on
    Dask, as fleet.py); INPUT... --output-dir DIR converts them all (fleet.py), on Dask
    unless there is one conversion to do or --jobs 1 with one input. SIGINT and SIGTERM
    stop it with 128 + the signal's number, no partial output written. A damaged input
    converts what it still holds; the summary says per file what is lost, and it returns 3.
    """
    args = parse_args(argv)
    handled = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, _interrupt) for s in handled}
    try:
        if args.output_dir is not None or args.scheduler is not None or (args.jobs or 1) > 1:
            from .fleet import run_fleet   # Dask is imported only where it is used
            return run_fleet(args)
        summary = run(argv)
    except BagError as exc:
        print(f'convert_bag: {exc}', file=sys.stderr)
        return 1
    except Interrupted as exc:
        print(f'convert_bag: stopped by {exc}; no output written', file=sys.stderr)
        return 128 + exc.signum
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    for warning in summary.warnings:
        print(f'convert_bag: warning: {warning}', file=sys.stderr)
    print(summary.text())
    return DAMAGED if summary.damaged else 0


if __name__ == '__main__':
    sys.exit(main())
