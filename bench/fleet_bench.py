"""convert_bag over a fleet's logs, against plain `convert_bag IN OUT` processes side by side.

The inputs: 8 bags of 200,000 messages each (bag_bench.make_bag's: half ECEF Odometry, half
Imu, with covariances, MCAP), one split bag of 8 such files (one drive, its files going on
from each other), and 4 small bags of 30,000 messages (about 1 s each as `convert_bag IN
OUT`). Timed, each a process of its own (convert_bag, or xargs), in an order that turns from
one repeat to the next:
  bags_xargs2      the fair baseline: the 8 bags over two plain `convert_bag IN OUT`
                   processes side by side (`xargs -P 2`, as a user would run them);
  bags_jobs2       the 8 bags, `--output-dir --jobs 2`: a LocalCluster started and stopped;
  bags_scheduler   the same on a running scheduler with 2 worker processes (`dask
                   scheduler`, `dask worker --nworkers 2 --nthreads 1`, on loopback),
                   started before the timing;
  split_jobs2      the split bag, `--jobs 2` (a task per file);
  small_default    the 4 small bags, `--output-dir` with `--jobs` left at its default
                   (convert_bag chooses in this process or a cluster; its choice line is
                   kept in the results);
  small_loop       a loop of `convert_bag IN OUT` over the 4 small bags;
  bags_jobs1, split_jobs1   reported: --jobs 1 (a LocalCluster of one worker; the split
                   bag in this process, as one bag).
Judged, each the median of the per-repeat ratios of messages per second (min, max too):
  bags_jobs2 / bags_xargs2 >= 0.90, bags_scheduler / bags_xargs2 >= 0.97,
  split_jobs2 / bags_jobs2 >= 0.90, small_default / small_loop >= 1.4 and never below 1.0;
the scheduler's workers' peak RSS (VmHWM after every run) < 200 MB; and reported what
starting and stopping a 2-worker LocalCluster costs, and each run's CPU time per message
(all its processes: those ended, from getrusage's children, and the scheduler's from /proc).
The judged figures are those of the sizes above; --quick (4 bags of 20,000, small bags
of 10,000, one repeat) checks the harness in about a minute.

Run: python bench/fleet_bench.py [--quick] [--bags N] [--messages N] [--small-messages N]
[--repeats R] [--output DIR]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import resource
import shutil
import statistics
import subprocess
import sys
import time
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from bag_bench import make_bag  # noqa: E402
import yaml  # noqa: E402

from frame_converter.bag_storage import BagWriter  # noqa: E402
from frame_converter.fleet import merge_metadata  # noqa: E402
from frame_converter.processes import DaskScheduler, die_with_parent  # noqa: E402

BAGS = 8
MESSAGES = 200_000
SMALL_BAGS = 4
SMALL_MESSAGES = 30_000
REPEATS = 3
QUICK = {'bags': 4, 'messages': 20_000, 'small_messages': 10_000, 'repeats': 1}
# The judged ratios: (numerator, denominator, target).
JUDGED = {
    'bags_jobs2': ('bags_jobs2', 'bags_xargs2', 0.90),
    'bags_scheduler': ('bags_scheduler', 'bags_xargs2', 0.97),
    'split_jobs2': ('split_jobs2', 'bags_jobs2', 0.90),
    'small_default': ('small_default', 'small_loop', 1.4),
}
# Reported: against --jobs 1, the figures of the benchmark before the fair baseline.
REPORTED = {
    'bags_jobs2_over_jobs1': ('bags_jobs2', 'bags_jobs1'),
    'split_jobs2_over_jobs1': ('split_jobs2', 'split_jobs1'),
}
# small_default is never slower than the loop: its worst repeat too.
FLOOR_SMALL = 1.0
TARGET_RSS_MB = 200.0
CONVERT_ARGS = ['-p', 'outputs:=[eci, ned]']
CONVERT_BAG = [sys.executable, '-m', 'frame_converter.bag']


def summary(values: list[float]) -> dict[str, float]:
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values)}


def make_inputs(work: Path, messages: int, bags_n: int = BAGS,
                small_messages: int = SMALL_MESSAGES) -> tuple[Path, Path, Path]:
    """Write the bags (work/bags), a split bag of as many files, the small bags.

    The split bag is work/split/drive, the small bags are in work/small.
    """
    bags = work / 'bags'
    bags.mkdir()
    for k in range(bags_n):
        make_bag(bags / f'drive_{k}', messages, writer_class=BagWriter)
    split = work / 'split' / 'drive'
    split.mkdir(parents=True)
    metas = []
    for k in range(bags_n):
        part = work / 'split' / f'drive_{k}'
        make_bag(part, messages, first=k * messages, writer_class=BagWriter)
        (part / f'drive_{k}.mcap').rename(split / f'drive_{k}.mcap')
        metas.append(yaml.safe_load((part / 'metadata.yaml').read_text())
                     ['rosbag2_bagfile_information'])
        shutil.rmtree(part)
    (split / 'metadata.yaml').write_text(yaml.safe_dump(
        {'rosbag2_bagfile_information': merge_metadata(metas)}, sort_keys=False))
    small = work / 'small'
    small.mkdir()
    for k in range(SMALL_BAGS):
        make_bag(small / f'short_{k}', small_messages, writer_class=BagWriter)
    return bags, split, small


def timed(command: list[str]) -> tuple[float, str]:
    """Run `command` in the checkout; return its wall time, s, and its stdout."""
    started = time.perf_counter()
    result = subprocess.run(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=die_with_parent)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise RuntimeError(f'{command} failed ({result.returncode}): {result.stderr[-2000:]}')
    return seconds, result.stdout


def bags_of(inputs: Path) -> list[Path]:
    return sorted(p for p in inputs.iterdir() if (p / 'metadata.yaml').is_file())


def fleet_run(inputs: Path, out: Path, *args: str) -> tuple[float, str]:
    """convert_bag INPUTS --output-dir OUT ARGS."""
    return timed([*CONVERT_BAG, str(inputs), '--output-dir', str(out), *CONVERT_ARGS, *args])


def xargs_run(inputs: Path, out: Path) -> tuple[float, str]:
    """Convert the bags of `inputs` with two plain `convert_bag IN OUT` processes side by side."""
    out.mkdir()
    pairs = ''.join(f'{b}\0{out / (b.name + "_converted")}\0' for b in bags_of(inputs))
    started = time.perf_counter()
    result = subprocess.run(['xargs', '-0', '-P', '2', '-n', '2', *CONVERT_BAG, *CONVERT_ARGS],
                            input=pairs, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, preexec_fn=die_with_parent)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise RuntimeError(f'xargs -P 2 convert_bag failed: {result.stderr[-2000:]}')
    return seconds, ''


def loop_run(inputs: Path, out: Path) -> tuple[float, str]:
    """Convert the bags of `inputs` by a loop of `convert_bag IN OUT`, one after the other."""
    out.mkdir()
    seconds = 0.0
    for source in bags_of(inputs):
        seconds += timed([*CONVERT_BAG, str(source), str(out / f'{source.name}_converted'),
                          *CONVERT_ARGS])[0]
    return seconds, ''


def children_cpu_s() -> float:
    """Return the CPU time of this process's children that have ended (and theirs), s."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def choice_line(printed: str) -> str:
    """Return the summary's line that says where convert_bag converted (or '')."""
    return next((line.strip() for line in printed.splitlines()
                 if line.strip().startswith('converted ')), '')


class Scheduler(DaskScheduler):
    """The running scheduler the benchmark converts on: 2 workers, their peak RSS."""

    def __init__(self, work: Path, logs: Path) -> None:
        # The scheduler unpickles the tasks too: frame_converter importable in both. The
        # workers as docs/bags.md says to start them: a Dask configuration that unsets the
        # nanny's MALLOC_TRIM_THRESHOLD_ (as convert_bag's LocalCluster does; fleet.py).
        config = work / 'dask-config'
        config.mkdir(exist_ok=True)
        (config / 'convert_bag.yaml').write_text(
            'distributed:\n  nanny:\n    pre-spawn-environ:\n      MALLOC_TRIM_THRESHOLD_: null\n')
        super().__init__(work, {**os.environ, 'PYTHONPATH': str(ROOT),
                                'DASK_CONFIG': str(config)}, logs=logs)

    def cpu_s(self) -> float:
        """Return the CPU time its processes (scheduler, nannies, workers) used so far, s."""
        ticks = 0
        for pid in [p.pid for p in self.procs] + self.workers:
            fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
            ticks += int(fields[11]) + int(fields[12])
        return ticks / os.sysconf('SC_CLK_TCK')

    def peak_rss_mb(self) -> list[float]:
        """Return each worker process's peak RSS so far (VmHWM), MB."""
        peaks = []
        for pid in self.workers:
            for line in Path(f'/proc/{pid}/status').read_text().splitlines():
                if line.startswith('VmHWM:'):
                    peaks.append(int(line.split()[1]) / 1024.0)
        return peaks


def cluster_start_s(repeats: int) -> dict[str, float]:
    """Time starting a 2-worker LocalCluster as convert_bag does, and stopping it."""
    from distributed import Client

    from frame_converter.fleet import _client
    starts, stops = [], []
    for _ in range(repeats):
        started = time.perf_counter()
        with _client(None, 2) as client:
            client.wait_for_workers(2)
            starts.append(time.perf_counter() - started)
            assert isinstance(client, Client)
            stopping = time.perf_counter()
        stops.append(time.perf_counter() - stopping)
    return {'start': statistics.median(starts), 'stop': statistics.median(stops)}


def run(output_dir: Path, messages: int = MESSAGES, repeats: int = REPEATS, bags: int = BAGS,
        small_messages: int = SMALL_MESSAGES) -> dict[str, Any]:
    """Make the inputs in output_dir, time the runs; return the figures.

    The scheduler's and workers' output: output_dir/logs/scheduler.log and workers.log.
    """
    output_dir = output_dir.absolute()   # convert_bag runs in the checkout
    work = output_dir / 'fleet_bench'
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    started = time.perf_counter()
    bag_dir, split, small = make_inputs(work, messages, bags, small_messages)
    made = time.perf_counter() - started
    total = bags * messages
    small_total = SMALL_BAGS * small_messages
    scheduler = Scheduler(work, output_dir / 'logs')
    choices: list[str] = []
    try:
        runs: dict[str, tuple[int, Callable[[Path], tuple[float, str]]]] = {
            'bags_xargs2': (total, lambda out: xargs_run(bag_dir, out)),
            'bags_jobs2': (total, lambda out: fleet_run(bag_dir, out, '--jobs', '2')),
            'bags_scheduler': (total, lambda out: fleet_run(bag_dir, out, '--scheduler',
                                                            scheduler.address)),
            'split_jobs2': (total, lambda out: fleet_run(split, out, '--jobs', '2')),
            'small_default': (small_total, lambda out: fleet_run(small, out)),
            'small_loop': (small_total, lambda out: loop_run(small, out)),
            'bags_jobs1': (total, lambda out: fleet_run(bag_dir, out, '--jobs', '1')),
            'split_jobs1': (total, lambda out: fleet_run(split, out, '--jobs', '1')),
        }
        names = list(runs)
        rates: dict[str, list[float]] = {name: [] for name in runs}
        cpu_us: dict[str, list[float]] = {name: [] for name in runs}
        for r in range(repeats):
            for name in names[r % len(names):] + names[:r % len(names)]:
                count, command = runs[name]
                shutil.rmtree(work / 'out', ignore_errors=True)
                cpu = children_cpu_s() + scheduler.cpu_s()
                seconds, printed = command(work / 'out')
                cpu = children_cpu_s() + scheduler.cpu_s() - cpu
                rates[name].append(count / seconds)
                cpu_us[name].append(cpu / count * 1e6)
                if name == 'small_default':
                    choices.append(choice_line(printed))
                print(f'  {name}: {count} messages in {seconds:.2f} s '
                      f'({count / seconds:,.0f}/s), CPU {cpu_us[name][-1]:.1f} us a message',
                      flush=True)
        rss = scheduler.peak_rss_mb()
    finally:
        scheduler.close()
    start = cluster_start_s(max(repeats, 1))
    shutil.rmtree(work, ignore_errors=True)

    def ratio(num: str, den: str) -> dict[str, float]:
        return summary([a / b for a, b in zip(rates[num], rates[den])])
    figures = {key: ratio(num, den) for key, (num, den, _) in JUDGED.items()}
    met = {key: figures[key]['median'] >= target for key, (_, _, target) in JUDGED.items()}
    met['small_default'] = met['small_default'] and \
        figures['small_default']['min'] >= FLOOR_SMALL
    return {
        'bags': bags, 'messages_per_bag': messages, 'small_bags': SMALL_BAGS,
        'messages_per_small_bag': small_messages, 'repeats': repeats, 'bags_made_s': made,
        'per_s': {name: summary(r) for name, r in rates.items()},
        # CPU per message of every process of a run (this machine's load moves it less
        # than the wall time): reported.
        'cpu_us_per_message': {name: summary(c) for name, c in cpu_us.items()},
        'ratio': figures, 'ratio_of': {key: [num, den] for key, (num, den, _) in JUDGED.items()},
        'ratio_targets': {key: target for key, (_, _, target) in JUDGED.items()},
        'ratio_met': met, 'small_default_floor': FLOOR_SMALL,
        'reported': {key: ratio(num, den) for key, (num, den) in REPORTED.items()},
        'small_default_choice': choices,
        'worker_peak_rss_mb': rss, 'rss_target_mb': TARGET_RSS_MB,
        'rss_met': max(rss) < TARGET_RSS_MB,
        'per_core_per_s': statistics.median(rates['bags_scheduler']) / 2,
        'local_cluster_start_s': start['start'], 'local_cluster_stop_s': start['stop'],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true',
                        help='a quick check: 4 bags of 20,000 messages, small ones of 10,000, '
                        '1 repeat (not the judged sizes)')
    parser.add_argument('--bags', type=int, default=BAGS)
    parser.add_argument('--messages', type=int, default=MESSAGES)
    parser.add_argument('--small-messages', type=int, default=SMALL_MESSAGES)
    parser.add_argument('--repeats', type=int, default=REPEATS)
    parser.add_argument('--output', type=Path, default=ROOT / 'bench_output')
    args = parser.parse_args()
    if args.quick:
        vars(args).update(QUICK)
    results = run(args.output, args.messages, args.repeats, args.bags, args.small_messages)
    print(json.dumps(results, indent=2))
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / 'fleet_bench.json').write_text(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
