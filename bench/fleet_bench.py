"""convert_bag over a fleet's logs: --jobs 2 against --jobs 1, a real scheduler, worker RSS.

The inputs: 8 bags of 200,000 messages each (bag_bench.make_bag's: half ECEF Odometry, half
Imu, with covariances, MCAP), and one split bag of 8 such files (one drive, its files
going on from each other). Timed, each a `convert_bag ... --output-dir` process of its own,
alternately within each repeat: the 8 bags with --jobs 1 (a LocalCluster of one worker) and
--jobs 2; the split bag with --jobs 1 (in this process, as one bag) and --jobs 2 (a task
per file); the 8 bags on a running scheduler with 2 worker processes (`dask scheduler`,
`dask worker --nworkers 2 --nthreads 1`, started here, on loopback). Reports messages per
second, the ratios against --jobs 1 (targets: >= 1.7 on 2 cores locally, >= 1.6 on the
scheduler), each worker's peak RSS (VmHWM of the scheduler's workers after every run;
target < 200 MB) and what starting and stopping a 2-worker LocalCluster costs.

Run: python bench/fleet_bench.py [--quick] [--messages N] [--repeats R] [--output DIR]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import statistics
import subprocess
import sys
import time
from typing import Any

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
REPEATS = 3
TARGET_LOCAL = 1.7
TARGET_SCHEDULER = 1.6
TARGET_RSS_MB = 200.0
CONVERT_ARGS = ['-p', 'outputs:=[eci, ned]']


def summary(values: list[float]) -> dict[str, float]:
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values)}


def make_inputs(work: Path, messages: int) -> tuple[Path, Path]:
    """Write the 8 bags (in work/bags) and the split bag of 8 files (work/split/drive)."""
    bags = work / 'bags'
    bags.mkdir()
    for k in range(BAGS):
        make_bag(bags / f'drive_{k}', messages, writer_class=BagWriter)
    split = work / 'split' / 'drive'
    split.mkdir(parents=True)
    metas = []
    for k in range(BAGS):
        part = work / 'split' / f'drive_{k}'
        make_bag(part, messages, first=k * messages, writer_class=BagWriter)
        (part / f'drive_{k}.mcap').rename(split / f'drive_{k}.mcap')
        metas.append(yaml.safe_load((part / 'metadata.yaml').read_text())
                     ['rosbag2_bagfile_information'])
        shutil.rmtree(part)
    (split / 'metadata.yaml').write_text(yaml.safe_dump(
        {'rosbag2_bagfile_information': merge_metadata(metas)}, sort_keys=False))
    return bags, split


def convert(inputs: Path, out: Path, *args: str) -> float:
    """Run convert_bag on `inputs` into the empty `out`; return its wall time, s."""
    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    result = subprocess.run([sys.executable, '-m', 'frame_converter.bag', str(inputs),
                             '--output-dir', str(out), *CONVERT_ARGS, *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=die_with_parent)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise RuntimeError(f'convert_bag {args} failed: {result.stderr[-2000:]}')
    return seconds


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


def run(output_dir: Path, messages: int = MESSAGES, repeats: int = REPEATS) -> dict[str, Any]:
    """Make the inputs in output_dir, time the runs; return the figures.

    The scheduler's and workers' output: output_dir/logs/scheduler.log and workers.log.
    """
    output_dir = output_dir.absolute()   # convert_bag runs in the checkout
    work = output_dir / 'fleet_bench'
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    started = time.perf_counter()
    bags, split = make_inputs(work, messages)
    made = time.perf_counter() - started
    total = BAGS * messages
    scheduler = Scheduler(work, output_dir / 'logs')
    try:
        runs = {
            'bags_jobs1': (bags, ['--jobs', '1']),
            'bags_jobs2': (bags, ['--jobs', '2']),
            'split_jobs1': (split, ['--jobs', '1']),
            'split_jobs2': (split, ['--jobs', '2']),
            'bags_scheduler': (bags, ['--scheduler', scheduler.address]),
        }
        rates: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(repeats):
            for name, (inputs, args) in runs.items():
                seconds = convert(inputs, work / 'out', *args)
                rates[name].append(total / seconds)
                print(f'  {name}: {total} messages in {seconds:.1f} s '
                      f'({total / seconds:,.0f}/s)', flush=True)
        rss = scheduler.peak_rss_mb()
    finally:
        scheduler.close()
    start = cluster_start_s(max(repeats, 1))
    shutil.rmtree(work, ignore_errors=True)

    def ratio(num: str, den: str) -> dict[str, float]:
        return summary([a / b for a, b in zip(rates[num], rates[den])])
    figures = {'bags_jobs2': ratio('bags_jobs2', 'bags_jobs1'),
               'split_jobs2': ratio('split_jobs2', 'split_jobs1'),
               'bags_scheduler': ratio('bags_scheduler', 'bags_jobs1')}
    return {
        'bags': BAGS, 'messages_per_bag': messages, 'repeats': repeats, 'bags_made_s': made,
        'per_s': {name: summary(r) for name, r in rates.items()},
        'ratio': figures, 'ratio_targets': {'bags_jobs2': TARGET_LOCAL,
                                            'split_jobs2': TARGET_LOCAL,
                                            'bags_scheduler': TARGET_SCHEDULER},
        'ratio_met': {'bags_jobs2': figures['bags_jobs2']['median'] >= TARGET_LOCAL,
                      'split_jobs2': figures['split_jobs2']['median'] >= TARGET_LOCAL,
                      'bags_scheduler': figures['bags_scheduler']['median']
                      >= TARGET_SCHEDULER},
        'worker_peak_rss_mb': rss, 'rss_target_mb': TARGET_RSS_MB,
        'rss_met': max(rss) < TARGET_RSS_MB,
        'per_core_per_s': statistics.median(rates['bags_jobs2']) / 2,
        'local_cluster_start_s': start['start'], 'local_cluster_stop_s': start['stop'],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='20,000 messages a bag, 1 repeat')
    parser.add_argument('--messages', type=int, default=MESSAGES)
    parser.add_argument('--repeats', type=int, default=REPEATS)
    parser.add_argument('--output', type=Path, default=ROOT / 'bench_output')
    args = parser.parse_args()
    if args.quick:
        args.messages, args.repeats = 20_000, 1
    results = run(args.output, args.messages, args.repeats)
    print(json.dumps(results, indent=2))
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / 'fleet_bench.json').write_text(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
