"""What publish_tf costs per Odometry: in the running node, and in a warm loop.

Run: .venv/bin/python bench/tf_cost.py [--quick]   (bench/run.py runs `node_cost` as its
part `tf`). The figure with a target: the node's CPU per Odometry with publish_tf true over
the same node's with it false, both on the data plane (where /tf is written and published
in compiled code), outputs eci and ned, at a fixed rate: two node processes (venv, the
shipped parameters), one publisher, a subscriber per node (the one of the TF node on /tf
too), trials alternating between the two within each pair; the ratio is taken per pair.
Then, in this process: the Pipeline's decision per Odometry with and without TF and the /tf
message's CDR bytes (conversions.tf_cdr, the compiled writer the data plane uses).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import statistics
import subprocess
import sys
import time
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'test'))

from frame_converter.conversions import tf_cdr, to_cdr  # noqa: E402
from frame_converter.converter import Settings  # noqa: E402
from frame_converter.pipeline import Pipeline  # noqa: E402
from frame_converter.wgs84 import geodetic2ecef  # noqa: E402

# The node's target (issue 33): publish_tf true costs at most this much of false.
TF_OVER_NO_TF = 1.10
OUTPUTS = 'eci,ned'
DEPTH = 1000
# name: publish_tf
NODES = {'tf_off': False, 'tf_on': True}

N = 20_000
REPEATS = 7

Spawn = Callable[..., subprocess.Popen[str]]


def best(fn: Callable[[], Any], n: int = N) -> float:
    """Return the best of REPEATS runs of n calls of fn, microseconds per call."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - start) / n * 1e6)
    return min(times)


def warm_loop(model: str, n: int = N) -> dict[str, float]:
    """Return the Pipeline's figures of one eci_model in this process, us per Odometry."""
    from messages import make_odom
    data = to_cdr(make_odom(geodetic2ecef(0.84, 0.2, 500.0), v=(10.0, 2.0, 0.5),
                            t=(1_735_732_800, 250_000_000), pose_cov=[[0.01] * 6] * 6,
                            twist_cov=[[0.001] * 6] * 6))
    settings = Settings(outputs=('eci', 'ned', 'enu'), latitude=48.1, longitude=11.6,
                        eci_model=model)
    off, on = Pipeline(settings), Pipeline(settings)
    on.publish_tf = True
    stream = on.direct_stream
    assert stream is not None
    transforms = on.odometry(data).tf
    return {'pipeline_us': best(lambda: off.odometry(data), n),
            'pipeline_tf_us': best(lambda: on.odometry(data), n),
            'tf_cdr_us': best(lambda: tf_cdr(transforms), n),
            'stream_tf_bytes_us': best(stream.tf_bytes, n)}


def node_cost(spawn: Spawn, cpu_seconds: Callable[[int], float],
              ask: Callable[[subprocess.Popen[str], str, str], str], repeats: int = 3,
              pairs: int = 4, messages: int = 450, rate: float = 300.0,
              tf_reader: bool = True) -> dict[str, Any]:
    """Return the nodes' CPU per Odometry (us) and the per-pair ratios tf_on / tf_off.

    spawn(args, stdin=, stdout=, stderr=): a process in a session of its own (its pid the
    session's), stopped by the caller's guard should this fail; cpu_seconds(session): the
    CPU time of a session's processes; ask(proc, command, answer): one command line.
    tf_reader: whether /tf has a subscriber (without one, the publish has no one to send to:
    what the node's own work costs, apart from DDS's delivery).
    """
    config = ROOT / 'config' / 'frame_converter.yaml'
    nodes = {name: spawn(
        [sys.executable, '-m', 'frame_converter.node', '--ros-args', '--params-file',
         str(config), '-r', f'__ns:=/{name}', '-p', f'outputs:=[{OUTPUTS}]',
         '-p', 'max_odom_age:=3600.0', '-p', f'publish_tf:={str(tf).lower()}',
         *(a for t in (f'/{name}/ecef/odom.subscription',
                       *(f'/{name}/{o}/odom.publisher' for o in OUTPUTS.split(',')))
           for a in ('-p', f'qos_overrides.{t}.depth:={DEPTH}'))],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for name, tf in NODES.items()}
    pub = spawn([sys.executable, str(ROOT / 'bench' / 'publisher.py'), '--namespaces',
                 ','.join(NODES), '--depth', str(DEPTH)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    subs = {name: spawn([sys.executable, str(ROOT / 'bench' / 'subscriber.py'), '--outputs',
                         OUTPUTS, '--namespaces', name, '--depth', str(DEPTH),
                         *(['--tf'] if tf and tf_reader else [])],
                        stdin=subprocess.PIPE, stdout=subprocess.PIPE)
            for name, tf in NODES.items()}
    procs = [*nodes.values(), pub, *subs.values()]
    try:
        for proc in (pub, *subs.values()):
            assert proc.stdout is not None
            if proc.stdout.readline().strip() != 'ready':
                raise RuntimeError(f'{proc.args[:2]} did not start')
        wait_matched(nodes, pub, subs, ask)

        def trial(name: str, n: int) -> float:
            ask(subs[name], 'reset', 'reset')
            before = cpu_seconds(nodes[name].pid)
            ask(pub, f'send {name} odom {rate} {n}', 'sent')
            got = json.loads(ask(subs[name], f'collect {name} odom {n} 2.0', 'collected'))
            if min(got['count'].values()) != n:
                raise RuntimeError(f'{name}: {got["count"]} of {n} Odometry arrived')
            return (cpu_seconds(nodes[name].pid) - before) / n * 1e6

        for name in NODES:   # warm-up: the reliable handshakes settle, caches fill
            trial(name, 100)
        us: dict[str, list[float]] = {name: [] for name in NODES}
        for k in range(repeats * pairs):
            order = list(NODES) if k % 2 == 0 else list(NODES)[::-1]
            for name in order:
                us[name].append(trial(name, messages))
            print(f'    pair {k + 1}/{repeats * pairs}: publish_tf true '
                  f'{us["tf_on"][-1]:6.1f}, false {us["tf_off"][-1]:6.1f} us/Odometry',
                  flush=True)
    finally:
        for proc in (pub, *subs.values()):
            if proc.poll() is None and proc.stdin is not None:
                proc.stdin.write('quit\n')
                proc.stdin.flush()
        for proc in nodes.values():
            if proc.poll() is None:
                proc.send_signal(2)   # SIGINT: the node's own stop
        for proc in procs:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    ratios = [a / b for a, b in zip(us['tf_on'], us['tf_off'])]
    return {'cpu_us_per_odometry': us, 'rate': rate, 'messages': messages,
            'ratio': {'median': statistics.median(ratios), 'min': min(ratios),
                      'max': max(ratios), 'values': ratios},
            'target': TF_OVER_NO_TF, 'met': statistics.median(ratios) <= TF_OVER_NO_TF}


def wait_matched(nodes: dict[str, subprocess.Popen[str]], pub: subprocess.Popen[str],
                  subs: dict[str, subprocess.Popen[str]],
                  ask: Callable[[subprocess.Popen[str], str, str], str],
                  timeout: float = 60.0) -> None:
    """Wait until publisher -> node -> subscriber (and /tf) are matched (run.py's too)."""
    deadline = time.monotonic() + timeout
    while True:
        for name, proc in nodes.items():
            if proc.poll() is not None:
                raise RuntimeError(f'the node {name} exited with {proc.returncode}')
        counts = json.loads(ask(pub, 'matched', 'matched'))
        for sub in subs.values():
            counts.update(json.loads(ask(sub, 'matched', 'matched')))
        missing = [topic for topic, count in counts.items() if count < 1]
        if not missing:
            return
        if time.monotonic() > deadline:
            raise RuntimeError(f'not matched after {timeout} s: {missing}')
        time.sleep(0.1)


def main() -> None:
    """Print the node's figure (its ratio against the target), then the warm loop's."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='one repeat of 2 pairs')
    parser.add_argument('--no-tf-reader', action='store_true',
                        help='no subscriber on /tf (the publish then delivers to no one)')
    args = parser.parse_args()
    import run   # bench/run.py: its process guard and CPU readings
    run.guard_processes()
    run.isolate_ros()
    result = node_cost(run.CHILDREN.spawn, run.cpu_seconds, run.ask,
                       tf_reader=not args.no_tf_reader,
                       **({'repeats': 1, 'pairs': 2} if args.quick else {}))
    r, us = result['ratio'], result['cpu_us_per_odometry']
    print(f"node CPU per Odometry, publish_tf true / false: {r['median']:.3f} "
          f"(min {r['min']:.3f}, max {r['max']:.3f}; {statistics.median(us['tf_on']):.0f} / "
          f"{statistics.median(us['tf_off']):.0f} us), target <= {TF_OVER_NO_TF}: "
          f"{'met' if result['met'] else 'MISSED'}")
    for model in ('groves', 'gcrs'):
        w = warm_loop(model)
        print(f"{model}: Pipeline.odometry {w['pipeline_us']:.2f} us, with publish_tf "
              f"{w['pipeline_tf_us']:.2f} us (+{w['pipeline_tf_us'] - w['pipeline_us']:.2f}); "
              f"the /tf message's CDR: tf_cdr {w['tf_cdr_us']:.2f} us, Stream.tf_bytes "
              f"{w['stream_tf_bytes_us']:.2f} us")


if __name__ == '__main__':
    main()
