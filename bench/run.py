"""`make bench`: the node against a pass-through relay, the batch core against pymap3d.

Every figure is a ratio against a baseline measured in the same run (these machines are
shared and noisy), a median of several repeats with their min and max. Prints each figure
with its target and whether it is met, and writes bench_output/results.json.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
import time
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nav_msgs.msg import Odometry  # noqa: E402
import numpy as np  # noqa: E402
import pymap3d  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

import frame_converter as fc  # noqa: E402
from frame_converter.processes import build_workspace, installed_config, isolate_ros, \
    SpinningNode, start_node, stop_node  # noqa: E402
from frame_converter.node import FrameConverterNode, NodeConfig, PARAMETERS  # noqa: E402

OUTPUTS = ['eci', 'ned']
KINDS = ['odom', 'imu']
TRIAL_MESSAGES = 1500
REPEATS = 3
START_RATE = 250.0      # messages/s
MAX_RATE = 32000.0
BISECTIONS = 4
LATENCY_MESSAGES = 3000
MEMORY_MESSAGES = 100_000
CORE_STATES = 1_000_000
CORE_REPEATS = 11
GCRS_ASTROPY_STATES = 100_000   # astropy needs about 30 s for these; 1e6 with --full-astropy
DRAIN = 1.0             # s to wait after the last publish for stragglers
RELIABLE_IMU = ['-p', 'qos_overrides./ecef/imu.subscription.reliability:=reliable']
NODE_ARGS = ['-p', f'outputs:=[{", ".join(OUTPUTS)}]', '-p', 'max_odom_age:=3600.0',
             *RELIABLE_IMU]


def summary(values: list[float]) -> dict[str, float]:
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values)}


# --- processes ------------------------------------------------------------------------------

class Subscriber(SpinningNode):
    """The subscriber process's side (this process): counts arrivals and latencies."""

    def __init__(self) -> None:
        super().__init__('bench_subscriber')
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.counts = dict.fromkeys(KINDS, 0)
        self.latencies: list[int] = []
        self.subs = []
        for kind, msg_type in (('odom', Odometry), ('imu', Imu)):
            for out in OUTPUTS:
                self.subs.append(self.node.create_subscription(
                    msg_type, f'{out}/{kind}', self._callback(kind), qos))
        self.start()

    def _callback(self, kind: str) -> Callable[[Any], None]:
        def store(msg: Any) -> None:
            now = time.monotonic_ns()
            self.counts[kind] += 1
            stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
            self.latencies.append(now - stamp)
        return store

    def connected(self) -> bool:
        return all(s.get_publisher_count() > 0 for s in self.subs)

    def reset(self) -> None:
        self.counts = dict.fromkeys(KINDS, 0)
        self.latencies = []


class Rig:
    """A target (node or relay) process, the publisher process, and this subscriber."""

    def __init__(self, target: str, install: Path) -> None:
        self.name = target
        if target == 'node':
            self.proc = start_node(install, *NODE_ARGS)
        elif target == 'timed':
            # The same node, from the same parameter file, with its conversion timed.
            self.proc = subprocess.Popen(
                [sys.executable, str(ROOT / 'bench' / 'timed_node.py'), '--ros-args',
                 '--params-file', str(installed_config(install)), *NODE_ARGS],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True, env={**os.environ, 'PYTHONPATH': str(ROOT)})
        else:
            self.proc = subprocess.Popen(
                [sys.executable, str(ROOT / 'bench' / 'relay.py'), '--outputs',
                 ','.join(OUTPUTS), '--ros-args', *RELIABLE_IMU],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                env={**os.environ, 'PYTHONPATH': str(ROOT)})
        self.sub = Subscriber()
        self.pub = subprocess.Popen([sys.executable, str(ROOT / 'bench' / 'publisher.py')],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                    env={**os.environ, 'PYTHONPATH': str(ROOT)})
        assert self.pub.stdout is not None and self.pub.stdin is not None
        ready = self.pub.stdout.readline().strip()
        deadline = time.monotonic() + 30.0
        while not self.sub.connected() and time.monotonic() < deadline:
            time.sleep(0.05)
        if ready != 'ready' or not self.sub.connected():
            self.close()
            raise RuntimeError(f'{target}: processes did not connect ({ready!r})')
        # Matched is not yet acknowledged: a short warm-up, not counted, settles the
        # reliable handshakes before the first measured trial.
        for kind in KINDS:
            self.send(kind, 100.0, 50)

    def conversion_seconds(self) -> dict[str, tuple[int, float]]:
        """Ask the timed node for its conversion totals since the last request."""
        assert self.name == 'timed' and self.proc.stdin and self.proc.stdout
        self.proc.stdin.write('\n')
        self.proc.stdin.flush()
        totals: dict[str, tuple[int, float]] = {}
        while len(totals) < len(KINDS):
            words = self.proc.stdout.readline().split()
            if not words:
                raise RuntimeError('the timed node stopped')
            if words[0] == 'conversion':
                totals[words[1]] = (int(words[2]), float(words[3]))
        return totals

    def cpu_seconds(self) -> float:
        fields = Path(f'/proc/{self.proc.pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')

    def peak_rss_kb(self) -> int:
        for line in Path(f'/proc/{self.proc.pid}/status').read_text().splitlines():
            if line.startswith('VmHWM:'):
                return int(line.split()[1])
        raise RuntimeError('no VmHWM')

    def send(self, kind: str, rate: float, n: int) -> bool:
        """Publish n messages at rate; return whether every output arrived."""
        assert self.pub.stdin is not None and self.pub.stdout is not None
        self.sub.reset()
        self.pub.stdin.write(f'{kind} {rate} {n}\n')
        self.pub.stdin.flush()
        answer = self.pub.stdout.readline()
        if not answer.startswith('sent'):
            raise RuntimeError(f'publisher: {answer!r}')
        expected = n * len(OUTPUTS)
        deadline = time.monotonic() + DRAIN
        while self.sub.counts[kind] < expected and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.sub.counts[kind] == expected

    def max_rate(self, kind: str) -> float:
        """Return the highest rate with no message lost: doubling, then bisection."""
        good, rate = 0.0, START_RATE
        while rate <= MAX_RATE and self.send(kind, rate, TRIAL_MESSAGES):
            good, rate = rate, rate * 2
        bad = rate
        for _ in range(BISECTIONS):
            mid = (good + bad) / 2
            if self.send(kind, mid, TRIAL_MESSAGES):
                good = mid
            else:
                bad = mid
        return good

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> str:
        if self.pub.poll() is None and self.pub.stdin is not None:
            self.pub.stdin.write('quit\n')
            self.pub.stdin.flush()
            try:
                self.pub.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.pub.kill()
        self.sub.close()
        code, out = stop_node(self.proc)
        if code != 0:
            print(f'  warning: {self.name} exited with {code}:\n{out}')
        return out


# --- the figures ----------------------------------------------------------------------------

def each_rig(install: Path,
             measure: Callable[[Rig, str], tuple[Any, str]]) -> dict[str, Any]:
    """Run measure(rig, kind) for the relay, then the node, on each message kind."""
    result: dict[str, Any] = {}
    for target in ('relay', 'node'):
        with Rig(target, install) as rig:
            for kind in KINDS:
                value, text = measure(rig, kind)
                result[f'{target}_{kind}'] = value
                print(f'  {target:5s} {kind:4s}{text}', flush=True)
    return result


def throughput(install: Path) -> dict[str, Any]:
    def measure(rig: Rig, kind: str) -> tuple[Any, str]:
        rates = [rig.max_rate(kind) for _ in range(REPEATS)]
        return summary(rates), (f': highest rate with no loss {statistics.median(rates):7.0f}/s'
                                f' (min {min(rates):.0f}, max {max(rates):.0f})')
    return each_rig(install, measure)


def latency_and_cpu(install: Path, rates: dict[str, float]) -> dict[str, Any]:
    def measure(rig: Rig, kind: str) -> tuple[Any, str]:
        p50s, p99s, cpus = [], [], []
        for _ in range(REPEATS):
            before = rig.cpu_seconds()
            complete = rig.send(kind, rates[kind], LATENCY_MESSAGES)
            cpus.append((rig.cpu_seconds() - before) / LATENCY_MESSAGES * 1e6)   # us
            lat = np.array(rig.sub.latencies) / 1e3   # us
            p50s.append(float(np.percentile(lat, 50)))
            p99s.append(float(np.percentile(lat, 99)))
            if not complete:
                print(f'  note: {rig.name} lost {kind} messages at {rates[kind]:.0f}/s')
        value = {'p50_us': summary(p50s), 'p99_us': summary(p99s),
                 'cpu_us_per_msg': summary(cpus)}
        return value, (f' at {rates[kind]:.0f}/s: p50 {statistics.median(p50s):7.1f} us, '
                       f'p99 {statistics.median(p99s):7.1f} us, '
                       f'CPU {statistics.median(cpus):6.1f} us/message')
    return each_rig(install, measure)


def memory(install: Path, rates: dict[str, float]) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for target in ('relay', 'node'):
        with Rig(target, install) as rig:
            half = MEMORY_MESSAGES // 2
            rig.send('odom', rates['odom'], half)
            rig.send('imu', rates['imu'], MEMORY_MESSAGES - half)
            result[target] = rig.peak_rss_kb()
            print(f'  {target:5s}: peak RSS {result[target]} kB after {MEMORY_MESSAGES} '
                  'messages', flush=True)
    return result


def conversion_cost(install: Path, rates: dict[str, float]) -> dict[str, Any]:
    """Return the node's conversion work per message, us: in the running node, and warm.

    `in_node` is the figure: the callback's reading, math and filling, timed inside the
    node while it runs at the latency rate. `warm_loop` is the same code called back to
    back in this process, with caches kept hot; the difference is what the executor and
    DDS, running between two messages, cost the conversion.
    """
    result: dict[str, Any] = {'in_node': {}, 'warm_loop': warm_conversion_cost()}
    with Rig('timed', install) as rig:
        for kind in KINDS:
            times = []
            for _ in range(REPEATS):
                rig.conversion_seconds()
                rig.send(kind, rates[kind], LATENCY_MESSAGES)
                count, seconds = rig.conversion_seconds()[kind]
                times.append(seconds / max(count, 1) * 1e6)
            result['in_node'][kind] = summary(times)
    return result


def warm_conversion_cost() -> dict[str, Any]:
    """Return the node's callback work without rclpy, called in a loop here, us."""
    sys.path.insert(0, str(ROOT / 'bench'))
    from publisher import imu, odometry   # noqa: E402

    values = {name: spec[0] for name, spec in PARAMETERS.items()}
    values.update(outputs=OUTPUTS, max_odom_age=3600.0)
    config = NodeConfig.from_values(values)
    odom, imu_msg = odometry(), imu()

    class Bare:
        # The node's own conversion methods, without a running rclpy node.
        _fix = None
        _fix_stamp_ns = 0
        _odom_out = {o: Odometry() for o in OUTPUTS}
        _imu_out = {o: Imu() for o in OUTPUTS}
        _convert_imu = FrameConverterNode._convert_imu
        _convert_odom = FrameConverterNode._convert_odom

    bare = Bare()
    _, bare._fix = bare._convert_odom(odom, config)
    result = {}
    for kind, call in (('odom', lambda: bare._convert_odom(odom, config)),
                       ('imu', lambda: bare._convert_imu(imu_msg, config))):
        times = []
        for _ in range(CORE_REPEATS):
            n = 2000
            start = time.perf_counter()
            for _ in range(n):
                call()
            times.append((time.perf_counter() - start) / n * 1e6)
        result[kind] = summary(times)
    return result


def timed(func: Callable[[], Any]) -> tuple[list[float], Any]:
    func()   # warm: first-touch page faults and caches are not the function's cost
    times, out = [], None
    for _ in range(CORE_REPEATS):
        start = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - start)
    return times, out


def core() -> dict[str, Any]:
    rng = np.random.default_rng(1)
    n = CORE_STATES
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    h = rng.uniform(-1e4, 4e7, n)
    r = fc.geodetic2ecef(lat, lon, h)
    x, y, z = (np.ascontiguousarray(r[:, i]) for i in range(3))
    lat0, lon0, h0 = 0.7, -1.2, 50.0
    ell = pymap3d.Ellipsoid.from_name('wgs84')
    out: dict[str, Any] = {}

    ours, ned = timed(lambda: fc.ecef2ned(r, lat0, lon0, h0))
    theirs, ned_p = timed(lambda: pymap3d.ecef2ned(x, y, z, lat0, lon0, h0, ell=ell,
                                                   deg=False))
    diff = float(np.abs(ned - np.stack(ned_p, axis=1)).max())
    out['ecef2ned'] = {'ours_s': summary(ours), 'pymap3d_s': summary(theirs),
                       'speedup': statistics.median(theirs) / statistics.median(ours),
                       'max_difference_m': diff}

    ours, geo = timed(lambda: fc.ecef2geodetic(r))
    theirs, geo_p = timed(lambda: pymap3d.ecef2geodetic(x, y, z, ell=ell, deg=False))

    def error(g: Any) -> float:
        r_n, r_e = fc.radii_of_curvature(lat)
        dlon = np.angle(np.exp(1j * (g[1] - lon)))
        return float(np.maximum.reduce([np.abs(g[0] - lat) * (r_n + h),
                                        np.abs(dlon) * (r_e + h) * np.cos(lat),
                                        np.abs(g[2] - h)]).max())

    out['ecef2geodetic'] = {'ours_s': summary(ours), 'pymap3d_s': summary(theirs),
                            'speedup': statistics.median(theirs) / statistics.median(ours),
                            'our_error_m': error(geo), 'pymap3d_error_m': error(geo_p)}

    v = rng.normal(scale=300, size=(n, 3))
    a = rng.normal(scale=10, size=(n, 3))
    w = rng.normal(scale=0.1, size=(n, 3))
    q = rng.normal(size=(n, 4))
    c = fc.quat2dcm(q / np.linalg.norm(q, axis=1, keepdims=True))
    dt = rng.uniform(0, 86400, n)

    def full() -> Any:
        return (fc.ecef2eci(r, dt), fc.ecef2eciv(r, v, dt), fc.ecef2ecia(r, v, a, dt),
                fc.ecef2eci_rate(w, dt), fc.ecef2eci_attitude(c, dt))

    def copy() -> Any:
        return (r.copy(), v.copy(), a.copy(), w.copy(), c.copy(), dt.copy())

    ours, _ = timed(full)
    base, _ = timed(copy)
    out['ecef2eci_full'] = {
        'states_per_s': n / statistics.median(ours), 'copy_states_per_s':
        n / statistics.median(base), 'ratio': statistics.median(base) / statistics.median(ours),
        'ours_s': summary(ours), 'copy_s': summary(base)}
    return out


def gcrs(astropy_states: int) -> dict[str, Any]:
    """GCRS: position and velocity of 1e6 states at distinct times (a day at 11.6 Hz)."""
    sys.path.insert(0, str(ROOT / 'test'))
    from test_gcrs import astropy_itrs_to_gcrs, EOP   # noqa: E402

    from frame_converter.gcrs import gcrs_motion
    from frame_converter.inertial import ecef2inertial, ecef2inertialv
    rng = np.random.default_rng(2)
    n = CORE_STATES
    sec = 1_765_000_000 + np.sort(rng.integers(0, 86400, n))
    ns = rng.integers(0, 10 ** 9, n)
    # Distinct times: nanoseconds drawn per state (a repeat is one in 1e9 per pair).
    r = rng.normal(size=(n, 3)) * 4e6
    v = rng.normal(size=(n, 3)) * 1e3

    def ours(k: int) -> Any:
        m = gcrs_motion(sec[:k], ns[:k], EOP)
        return ecef2inertial(m, r[:k]), ecef2inertialv(m, r[:k], v[:k])

    times, (p_ours, v_ours) = timed(lambda: ours(n))
    k = min(astropy_states, n)
    start = time.perf_counter()
    p_ref, v_ref = astropy_itrs_to_gcrs(sec[:k], ns[:k], r[:k], v[:k], EOP)
    astropy_s = time.perf_counter() - start
    per_ours = statistics.median(times) / n
    return {'ours_s': summary(times), 'states': n, 'astropy_states': k,
            'astropy_s': astropy_s, 'speedup': (astropy_s / k) / per_ours,
            'max_position_difference_m': float(np.abs(p_ours[:k] - p_ref).max()),
            'max_velocity_difference_m_s': float(np.abs(v_ours[:k] - v_ref).max())}


def machine() -> dict[str, str]:
    cpu = 'unknown'
    for line in Path('/proc/cpuinfo').read_text().splitlines():
        if line.startswith('model name'):
            cpu = line.split(':', 1)[1].strip()
            break
    return {'cpu': cpu, 'cores': str(os.cpu_count()), 'python': platform.python_version(),
            'numpy': np.__version__, 'date': time.strftime('%Y-%m-%d')}


def verdict(ok: bool) -> str:
    return 'met' if ok else 'MISSED'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--output', type=Path, default=ROOT / 'bench_output')
    parser.add_argument('--skip-node', action='store_true', help='only the batch core')
    parser.add_argument('--full-astropy', action='store_true',
                        help='run astropy on all 1e6 GCRS states (about 5 minutes)')
    args = parser.parse_args(argv)
    isolate_ros()
    args.output.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {'machine': machine()}
    print(f"frame_converter benchmark on {results['machine']['cpu']}, "
          f"{results['machine']['cores']} cores", flush=True)
    lines = []
    print('4. the batch core on 1,000,000 states')
    cr = core()
    results['core'] = cr
    lines.append(('ecef2ned speed-up over pymap3d '
                  f"(max difference {cr['ecef2ned']['max_difference_m']:.1e} m)",
                  f"{cr['ecef2ned']['speedup']:.1f}x", '>= 3x, <= 1e-6 m',
                  verdict(cr['ecef2ned']['speedup'] >= 3
                          and cr['ecef2ned']['max_difference_m'] <= 1e-6)))
    g = cr['ecef2geodetic']
    lines.append((f"ecef2geodetic speed-up over pymap3d (error {g['our_error_m']:.1e} m vs "
                  f"{g['pymap3d_error_m']:.1e} m)", f"{g['speedup']:.1f}x",
                  '>= 2x, error no larger',
                  verdict(g['speedup'] >= 2 and g['our_error_m'] <= g['pymap3d_error_m'])))
    e = cr['ecef2eci_full']
    lines.append((f"full ECEF->ECI kinematics {e['states_per_s'] / 1e6:.2f} M states/s vs "
                  f"copy {e['copy_states_per_s'] / 1e6:.1f} M/s", f"{e['ratio']:.2f}",
                  '(reported)', ''))
    print('6. GCRS on 1,000,000 states at distinct times, against astropy', flush=True)
    gc = gcrs(CORE_STATES if args.full_astropy else GCRS_ASTROPY_STATES)
    results['gcrs'] = gc
    lines.append((f"GCRS speed-up over astropy per state ({gc['states']:,} ours, "
                  f"{gc['astropy_states']:,} astropy; differences "
                  f"{gc['max_position_difference_m']:.0e} m, "
                  f"{gc['max_velocity_difference_m_s']:.0e} m/s)", f"{gc['speedup']:.0f}x",
                  '>= 5x', verdict(gc['speedup'] >= 5)))
    if not args.skip_node:
        install = build_workspace(ROOT, args.output / 'ws')
        print('1. throughput, reliable QoS, publisher -> node/relay -> subscriber processes')
        tp = throughput(install)
        rates = {k: min(1000.0, 0.5 * min(tp[f'node_{k}']['median'],
                                          tp[f'relay_{k}']['median'])) for k in KINDS}
        print('2. latency and CPU per message at a rate both sustain')
        lat = latency_and_cpu(install, rates)
        print('3. conversion cost inside the callback (math and message filling)')
        conv = conversion_cost(install, rates)
        for kind in KINDS:
            print(f"  {kind:4s} {conv['in_node'][kind]['median']:6.1f} us in the running node "
                  f"(min {conv['in_node'][kind]['min']:.1f}, max "
                  f"{conv['in_node'][kind]['max']:.1f}), "
                  f"{conv['warm_loop'][kind]['median']:6.1f} us in a warm loop", flush=True)
        print('5. memory')
        mem = memory(install, {k: 0.9 * tp[f'node_{k}']['median'] for k in KINDS})
        results.update(throughput=tp, latency=lat, latency_rates=rates, conversion_us=conv,
                       peak_rss_kb=mem)
        for kind in KINDS:
            ratio = tp[f'node_{kind}']['median'] / tp[f'relay_{kind}']['median']
            lines.append((f'throughput node/relay, {kind}', f'{ratio:.2f}', '>= 0.85',
                          verdict(ratio >= 0.85)))
        for kind in KINDS:
            ratio = lat[f'node_{kind}']['p99_us']['median'] / \
                lat[f'relay_{kind}']['p99_us']['median']
            p50 = lat[f'node_{kind}']['p50_us']['median'] / \
                lat[f'relay_{kind}']['p50_us']['median']
            lines.append((f'latency p99 node/relay, {kind} at {rates[kind]:.0f}/s '
                          f'(p50 ratio {p50:.2f})', f'{ratio:.2f}', '<= 1.2',
                          verdict(ratio <= 1.2)))
        for kind in KINDS:
            rclpy_cost = lat[f'relay_{kind}']['cpu_us_per_msg']['median']
            in_node = conv['in_node'][kind]['median']
            ratio = in_node / rclpy_cost
            lines.append((f'conversion in the node / rclpy per-message cost, {kind} '
                          f"({in_node:.0f} / {rclpy_cost:.0f} us; warm loop "
                          f"{conv['warm_loop'][kind]['median']:.0f} us)",
                          f'{ratio:.2f}', '<= 0.15', verdict(ratio <= 0.15)))
        lines.append(('peak RSS node/relay after 100,000 messages',
                      f"{mem['node'] / mem['relay']:.2f}", '(reported)',
                      f"{mem['node'] / 1024:.0f} / {mem['relay'] / 1024:.0f} MB"))
    print('\nfigure' + ' ' * 74 + 'value     target            result')
    for name, value, target, result in lines:
        print(f'{name:80s}{value:10s}{target:18s}{result}' if len(name) <= 80 else
              f'{name}\n{"":80s}{value:10s}{target:18s}{result}')
    (args.output / 'results.json').write_text(json.dumps(results, indent=2))
    print(f"\nresults written to {args.output / 'results.json'}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
