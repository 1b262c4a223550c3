"""`make bench`: the node against pass-through relays, the batch core against pymap3d.

Every figure is a ratio against a baseline measured in the same run (these machines are
shared and noisy): node and relay alternate within each repeat, the ratio is taken per
repeat, and its median is printed with the min and max over the repeats, the target and
whether it is met. bench_output/results.json keeps every number.

The processes, each in a session of its own, all stopped when this one ends or is killed:
the targets, each in a namespace of its own and running for the whole benchmark (the node,
the message-object relay and the raw-bytes relay on rclpy.spin, the raw-bytes relay on the
node's EventsExecutor, the relay in C on rcl (bench/c_relay.c, the floor below rclpy), the
node with its conversion timed (on the executor's path), groves and gcrs, all with queues
20,000 deep on every hop; the node and the relay at their default depth, for the loss-free
rate search); one publisher (serialized messages, stamped at
send); and a subscriber per target (raw, draining its queues at each wake-up, so that the
instrument costs a fraction of what it measures and never falls behind). Every hop is
matched, then warmed up with messages that are not counted, before the first trial.
"""

from __future__ import annotations

import argparse
import atexit
from dataclasses import asdict, dataclass
import importlib.util
import inspect
import json
import os
from pathlib import Path
import platform
import signal
import statistics
import subprocess
import sys
import time
import traceback
from types import FrameType
from typing import Any, Callable, IO, Iterator

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

import numpy as np  # noqa: E402
import pymap3d  # noqa: E402

import frame_converter as fc  # noqa: E402
from frame_converter import _compiled  # noqa: E402
from frame_converter.processes import build_workspace, die_with_parent, installed_config, \
    isolate_ros, start_node  # noqa: E402

OUTPUTS = ['eci', 'ned']
KINDS = ['odom', 'imu']
DEEP = 20_000           # queue depth on every hop for the burst and the fixed-rate trials
FIXED_RATE = 300.0      # messages/s: the fixed rate for CPU and latency (issue 13's)
# The floor groups' targets: the node, and the relays below rclpy's message objects.
FLOOR = ['raw_events', 'c_relay', 'node']
# The node's targets (issue 18's "what must not move", issue 27's data plane): the
# conversion inside the running node as a share of rclpy's per-message cost (the
# message-object relay's CPU), the node's CPU per message over the message-object relay's,
# over the raw-bytes relay's on rclpy.spin (issue 13's floor), over the raw-bytes relay's
# on the same EventsExecutor with the same topics (the floor of any rclpy node spun as the
# node is) and over the C relay's on rcl (the floor of any node); the node's saturation
# rate over the raw relay's on the EventsExecutor, and its p99 latency over the C relay's.
CONVERSION_SHARE = 0.035
OVER_RELAY = 0.35
OVER_RAW = 1.10
OVER_RAW_EVENTS = 0.80
OVER_C_RELAY = 1.10   # issue 33
SATURATION_OVER_RAW_EVENTS = 1.0
P99_OVER_C_RELAY = 1.2
NODE_ARGS = ['-p', f'outputs:=[{", ".join(OUTPUTS)}]', '-p', 'max_odom_age:=3600.0']
# name: (namespace, kind of process, deep queues, extra node parameters)
TARGETS = {
    'relay': ('relay', 'relay', True, []),
    'raw': ('raw', 'raw', True, []),
    'raw_events': ('raw_events', 'raw_events', True, []),
    'c_relay': ('c_relay', 'c_relay', True, []),
    'node': ('node', 'node', True, []),
    # The node on the executor's path (what it was before the data plane), for its RSS
    # and its CPU in the same run.
    'node_rclpy': ('node_rclpy', 'node', True, ['-p', 'data_plane:=false']),
    # The conversion is timed where Python calls it: on the executor's path.
    'timed': ('timed', 'timed', True, ['-p', 'data_plane:=false']),
    'gcrs': ('gcrs', 'timed', True, ['-p', 'eci_model:=gcrs', '-p', 'data_plane:=false']),
    'relay_default': ('relay_default', 'relay', False, []),
    'node_default': ('node_default', 'node', False, []),
}
# bench/relay.py's arguments for each kind of relay: every relay has the node's topics for
# the measured stream (ecef/odom and ecef/imu in, <output>/odom and <output>/imu out for each
# of OUTPUTS), its QoS and qos_overrides. The raw relay on the EventsExecutor, spun by
# frame_converter.spinning as the node is, is the floor of any rclpy node spun like it.
RELAY_ARGS = {'relay': [], 'raw': ['--raw'], 'raw_events': ['--raw', '--executor', 'events']}


@dataclass(frozen=True)
class Plan:
    """How much to measure: the full benchmark, or --quick for developing the harness."""

    repeats: int = 3
    burst: int = 20_000             # messages per saturation burst
    fixed_messages: int = 900       # per fixed-rate trial (3 s at 300/s)
    timed_messages: int = 600       # per timed-conversion trial
    # The node against the floor (the raw relay on the same executor): pairs of fixed-rate
    # trials per kind and repeat, node and relay alternating. A trial's CPU per message
    # varies by up to 2x from one trial to the next on a shared 2-core VM; the median of
    # many short pairs says more than a few long ones.
    floor_pairs: int = 4
    floor_messages: int = 450
    trial_messages: int = 500       # per loss-free search trial
    bisections: int = 4
    core_states: int = 1_000_000
    core_repeats: int = 11
    gcrs_repeats: int = 5
    astropy_states: int = 30_000    # astropy needs about 1 s per 3,000 states
    warm_loop: int = 2000


QUICK = Plan(repeats=1, burst=2000, fixed_messages=300, timed_messages=200,
             floor_pairs=1, floor_messages=200, trial_messages=200, bisections=2,
             core_states=100_000, core_repeats=3,
             gcrs_repeats=2, astropy_states=1000, warm_loop=200)


def summary(values: list[float]) -> dict[str, float]:
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values),
            'values': list(values)}


# --- the processes this one starts, and stopping them whatever happens -------------------

class Children:
    """Every process this benchmark starts, each the leader of a process group of its own."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[str]] = []

    def spawn(self, args: list[str], stdin: int | None = None, stdout: int | IO[str] | None = None,
              stderr: int | IO[str] | None = None) -> subprocess.Popen[str]:
        proc = subprocess.Popen(args, stdin=stdin, stdout=stdout, stderr=stderr, text=True,
                                env={**os.environ, 'PYTHONPATH': str(ROOT)},
                                preexec_fn=die_with_parent, start_new_session=True)
        self.procs.append(proc)
        return proc

    def add(self, proc: subprocess.Popen[str]) -> subprocess.Popen[str]:
        self.procs.append(proc)
        return proc

    def kill_all(self, grace: float = 3.0) -> None:
        """SIGTERM every child's group and every other descendant; SIGKILL what remains."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for proc in self.procs:
                if proc.poll() is None:
                    try:
                        os.killpg(proc.pid, sig)
                    except (ProcessLookupError, PermissionError):
                        pass
            for pid in descendants():
                try:
                    os.kill(pid, sig)
                except (ProcessLookupError, PermissionError):
                    pass
            deadline = time.monotonic() + grace
            while time.monotonic() < deadline:
                alive = [p for p in self.procs if p.poll() is None] + descendants()
                if not alive:
                    return
                time.sleep(0.05)


def proc_stats() -> Iterator[tuple[Path, list[str]]]:
    """Yield each process's /proc directory and its stat fields after the command name.

    Fields (0-based, proc(5) numbering less 3): 0 state, 1 ppid, 3 session, 11 utime,
    12 stime (clock ticks, all threads).
    """
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                yield entry, (entry / 'stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue


def descendants() -> list[int]:
    """Return the live (not zombie) processes below this one, found through /proc."""
    parents: dict[int, list[int]] = {}
    for entry, fields in proc_stats():
        if fields[0] != 'Z':
            parents.setdefault(int(fields[1]), []).append(int(entry.name))
    found, todo = [], [os.getpid()]
    while todo:
        for child in parents.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


CHILDREN = Children()


def _on_signal(signum: int, frame: FrameType | None) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    print(f'\n{signal.Signals(signum).name}: stopping every process the benchmark started',
          file=sys.stderr, flush=True)
    CHILDREN.kill_all()
    raise SystemExit(128 + signum)


def guard_processes() -> None:
    """Stop every child on exit, SIGINT or SIGTERM, and die (SIGTERM) with the parent.

    The children are in sessions of their own (a terminal's Ctrl-C reaches only this
    process, which stops them in order) and get SIGTERM from the kernel should this
    process die without cleaning up. As a subreaper, this process also inherits (and
    stops) anything a child left behind.
    """
    die_with_parent()
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(36, 1)   # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        pass
    atexit.register(CHILDREN.kill_all)
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)


def ask(proc: subprocess.Popen[str], command: str, answer: str) -> str:
    """Send a command line to a child, return the rest of its answer line."""
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write(command + '\n')
    proc.stdin.flush()
    while True:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError(f'{proc.args[:3]} stopped (exit {proc.poll()})')
        if line.startswith(answer):
            return line[len(answer):].strip()


SCHEDSTAT = Path('/proc/self/schedstat').exists()


def process_cpu_seconds(entry: Path, fields: list[str]) -> float:
    """Return the CPU time of a process, s: its threads' schedstat run times where it has them.

    /proc's utime and stime count clock ticks (10 ms): over a trial of 900 messages that is
    11 us per message of rounding, half the node's margin over the floor (1.10 of about
    200 us). schedstat's first field is each thread's time on a CPU in nanoseconds. (The
    targets' threads live as long as they do: a thread that ended would take its time with
    it.)
    """
    if not SCHEDSTAT:
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    total = 0
    try:
        tasks = list((entry / 'task').iterdir())
    except OSError:   # the process has ended
        return 0.0
    for task in tasks:
        try:
            total += int((task / 'schedstat').read_text().split()[0])
        except OSError:   # the thread has ended
            continue
    return total / 1e9


def cpu_seconds(session: int) -> float:
    """Return the CPU time of every process of a session (the target and any wrapper), s."""
    return sum(process_cpu_seconds(entry, fields) for entry, fields in proc_stats()
               if int(fields[3]) == session)


def peak_rss_kb(session: int) -> int:
    """Return the peak RSS of the session's largest process, kB."""
    peak = 0
    for entry, fields in proc_stats():
        if int(fields[3]) != session:
            continue
        try:
            for line in (entry / 'status').read_text().splitlines():
                if line.startswith('VmHWM:'):
                    peak = max(peak, int(line.split()[1]))
        except OSError:
            continue
    return peak


def depth_overrides(ns: str, depth: int) -> list[str]:
    topics = [f'/{ns}/ecef/{k}.subscription' for k in KINDS] + \
        [f'/{ns}/{o}/{k}.publisher' for o in OUTPUTS for k in KINDS]
    return [a for t in topics for a in ('-p', f'qos_overrides.{t}.depth:={depth}')]


class Bench:
    """The publisher, the subscriber and every target, started once, matched and warm."""

    def __init__(self, install: Path, logs: Path, c_relay: Path,
                 pin: int | None = None) -> None:
        logs.mkdir(parents=True, exist_ok=True)
        self.handled: dict[str, int] = dict.fromkeys(TARGETS, 0)
        self.targets: dict[str, subprocess.Popen[str]] = {}
        namespaces = ','.join(ns for ns, *_ in TARGETS.values())
        for name, (ns, what, deep, extra) in TARGETS.items():
            log = (logs / f'{name}.log').open('w')
            ros = ['-r', f'__ns:=/{ns}',
                   '-p', f'qos_overrides./{ns}/ecef/imu.subscription.reliability:=reliable',
                   *(depth_overrides(ns, DEEP) if deep else [])]
            if what == 'node':
                proc = CHILDREN.add(start_node(install, *NODE_ARGS, *ros, *extra,
                                               new_session=True, output=log))
            elif what == 'c_relay':
                # Its QoS as the node's and the other relays' here: Imu in reliable, every
                # queue DEEP (it takes options, not qos_overrides).
                proc = CHILDREN.spawn(
                    [str(c_relay), '--outputs', ','.join(OUTPUTS), '--imu-reliable',
                     *(['--depth', str(DEEP), '--out-depth', str(DEEP)] if deep else []),
                     '--ros-args', '-r', f'__ns:=/{ns}'], stdout=log,
                    stderr=subprocess.STDOUT)
            elif what == 'timed':
                proc = CHILDREN.spawn(
                    [sys.executable, str(ROOT / 'bench' / 'timed_node.py'), '--ros-args',
                     '--params-file', str(installed_config(install)), *NODE_ARGS, *ros,
                     *extra], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log)
            else:
                proc = CHILDREN.spawn(
                    [sys.executable, str(ROOT / 'bench' / 'relay.py'), '--outputs',
                     ','.join(OUTPUTS), *RELAY_ARGS[what], '--ros-args', *ros],
                    stdout=log, stderr=subprocess.STDOUT)
            if pin is not None:
                # Before rclpy starts its threads (they inherit the main thread's mask).
                os.sched_setaffinity(proc.pid, {pin})
            self.targets[name] = proc
        self.pub = CHILDREN.spawn([sys.executable, str(ROOT / 'bench' / 'publisher.py'),
                                   '--namespaces', namespaces, '--depth', str(DEEP)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        # A subscriber process per target: an executor's cost per callback grows with the
        # entities it waits on, and one subscriber for every target (28 subscriptions)
        # spent as much CPU per message as the relay it measured.
        self.subs = {name: CHILDREN.spawn(
            [sys.executable, str(ROOT / 'bench' / 'subscriber.py'), '--outputs',
             ','.join(OUTPUTS), '--namespaces', ns, '--depth', str(DEEP)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE) for name, (ns, *_) in TARGETS.items()}
        for proc in (self.pub, *self.subs.values()):
            assert proc.stdout is not None
            if proc.stdout.readline().strip() != 'ready':
                raise RuntimeError(f'{proc.args[:2]} did not start')
        self.wait_matched()
        self.warm_up()

    def wait_matched(self, timeout: float = 60.0) -> None:
        """Wait until every hop is matched: publisher -> target -> subscriber."""
        from tf_cost import wait_matched
        wait_matched(self.targets, self.pub, self.subs, ask, timeout)

    def warm_up(self, n: int = 40) -> None:
        """Settle the reliable handshakes: matched is not yet acknowledged.

        Found by experiment: the first messages after a match can be lost on a hop even
        with deep queues (about 20 at 250/s); a few messages, not counted, that must all
        arrive on every output of every target, settle it.
        """
        for name in TARGETS:
            for kind in KINDS:
                for _ in range(5):
                    if self.trial(name, kind, 200.0, n, quiet=1.0)['complete']:
                        break
                else:
                    raise RuntimeError(f'{name} {kind}: warm-up messages do not arrive')

    def trial(self, name: str, kind: str, rate: float, n: int,
              quiet: float = 1.0) -> dict[str, Any]:
        """Publish n messages at rate (0: a burst) to a target; arrivals, latency, CPU."""
        ns = TARGETS[name][0]
        session, sub = self.targets[name].pid, self.subs[name]
        ask(sub, 'reset', 'reset')
        cpu_before = cpu_seconds(session)
        sub_before = cpu_seconds(sub.pid)
        sent = ask(self.pub, f'send {ns} {kind} {rate} {n}', 'sent').split()
        got = json.loads(ask(sub, f'collect {ns} {kind} {n} {quiet}', 'collected'))
        cpu = cpu_seconds(session) - cpu_before
        sub_cpu = cpu_seconds(sub.pid) - sub_before
        handled = n + (1 if kind == 'imu' else 0)   # an Odometry before every Imu send
        self.handled[name] += handled
        delivered = min(got['count'].values())
        span = (got['last_ns'] - got['first_ns']) / 1e9 if delivered > 1 else float('nan')
        return {'complete': delivered == n, 'delivered': delivered, 'send_s': float(sent[1]),
                'rate_per_s': delivered / span if span > 0 else float('nan'),
                'cpu_us_per_msg': cpu / handled * 1e6,
                # The instrument's own cost, to show it is not what limits a burst.
                'subscriber_cpu_us_per_msg': sub_cpu / max(delivered, 1) * 1e6,
                'p50_us': got.get('p50_us', np.nan),
                'p99_us': got.get('p99_us', np.nan)}

    def conversion_totals(self, name: str) -> dict[str, tuple[int, float]]:
        """Ask a timed node for its conversion totals since the last request."""
        proc = self.targets[name]
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write('\n')
        proc.stdin.flush()
        totals: dict[str, tuple[int, float]] = {}
        while len(totals) < len(KINDS):
            words = proc.stdout.readline().split()
            if not words:
                raise RuntimeError(f'the timed node {name} stopped')
            if words[0] == 'conversion':
                totals[words[1]] = (int(words[2]), float(words[3]))
        return totals

    def timed_conversion(self, name: str, kind: str, rate: float, n: int) -> float:
        """Return the conversion time per message inside the running timed node, us."""
        self.conversion_totals(name)
        self.trial(name, kind, rate, n)
        count, seconds = self.conversion_totals(name)[kind]
        return seconds / max(count, 1) * 1e6

    def loss_free_rate(self, name: str, kind: str, ceiling: float, plan: Plan) -> float:
        """Return the highest rate found loss-free, bisecting between 0 and `ceiling`."""
        good, bad = 0.0, ceiling
        for _ in range(plan.bisections):
            rate = (good + bad) / 2
            if self.trial(name, kind, rate, plan.trial_messages, quiet=0.5)['complete']:
                good = rate
            else:
                bad = rate
        return good

    def close(self) -> None:
        for proc in (self.pub, *self.subs.values()):
            if proc.poll() is None and proc.stdin is not None:
                proc.stdin.write('quit\n')
                proc.stdin.flush()
        for proc in self.targets.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in [self.pub, *self.subs.values(), *self.targets.values()]:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


# --- the node figures ------------------------------------------------------------------

def node_figures(install: Path, output: Path, plan: Plan, c_relay: Path,
                 pin: int | None = None) -> dict[str, Any]:
    """Run every node figure, node and relays alternating within each repeat."""
    bench = Bench(install, output / 'logs', c_relay, pin)
    raw: dict[str, Any] = {}

    def record(key: str, value: Any) -> None:
        raw.setdefault(key, []).append(value)

    rate = floor_rate = FIXED_RATE
    try:
        for repeat in range(plan.repeats):
            forward = repeat % 2 == 0
            pair = ['relay', 'node'] if forward else ['node', 'relay']
            # The floor relay takes the bursts too: they fill the publishers' histories
            # (KEEP_LAST, 20,000 deep), after which each publish also drops the oldest
            # sample; without them the node paid for that and the floor did not (5-10% of
            # a message, measured).
            bursts = ['relay', 'raw_events', 'c_relay', 'node_rclpy', 'node']
            bursts = bursts if forward else bursts[::-1]
            print(f'  repeat {repeat + 1}/{plan.repeats}', flush=True)
            for kind in KINDS:
                for name in bursts:
                    t = bench.trial(name, kind, 0.0, plan.burst, quiet=3.0)
                    if not t['complete']:
                        print(f'    note: {name} {kind} burst delivered {t["delivered"]} of '
                              f'{plan.burst}')
                    record(f'saturation_{name}_{kind}', t['rate_per_s'])
                    record(f'burst_cpu_us_per_msg_{name}_{kind}', t['cpu_us_per_msg'])
                    record(f'burst_subscriber_cpu_us_per_msg_{name}_{kind}',
                           t['subscriber_cpu_us_per_msg'])
                    print(f'    burst of {plan.burst} {kind:4s} {name:10s} '
                          f'{t["rate_per_s"]:7.0f}/s (CPU {t["cpu_us_per_msg"]:4.0f} us/message,'
                          f' subscriber {t["subscriber_cpu_us_per_msg"]:4.0f})', flush=True)
            if repeat == 0:
                # Half the slowest saturation rate of the targets, at most FIXED_RATE: for
                # the node and the message-object relay; for the floor groups (the node and
                # the relays below rclpy's message objects, thousands a second) their own,
                # not held to that relay's.
                rate, floor_rate = (
                    min(FIXED_RATE, round(0.5 * min(min(raw[f'saturation_{n}_{k}'])
                                                    for n in names for k in KINDS)))
                    for names in (pair, FLOOR))
            group = ['relay', 'raw', 'raw_events', 'c_relay', 'node_rclpy', 'node']
            for kind in KINDS:
                for name in group if forward else reversed(group):
                    t = bench.trial(name, kind, rate, plan.fixed_messages, quiet=2.0)
                    if not t['complete']:
                        print(f'    note: {name} lost {kind} messages at {rate:.0f}/s')
                    for field in ('cpu_us_per_msg', 'p50_us', 'p99_us'):
                        record(f'{field}_{name}_{kind}', t[field])
                    print(f'    {kind:4s} {name:10s} at {rate:.0f}/s: CPU '
                          f'{t["cpu_us_per_msg"]:6.0f} us/message, p50 {t["p50_us"]:6.0f} us, '
                          f'p99 {t["p99_us"]:6.0f} us', flush=True)
                for name in ('timed', 'gcrs'):
                    us = bench.timed_conversion(name, kind, rate, plan.timed_messages)
                    record(f'conversion_{name}_{kind}', us)
                    print(f'    {kind:4s} conversion in the running node ({name}): {us:6.1f} us',
                          flush=True)
                for k in range(plan.floor_pairs):
                    # The node and both floors, in an order that turns with each group.
                    turn = (k + repeat) % 3
                    floor = FLOOR[turn:] + FLOOR[:turn]
                    t = {name: bench.trial(name, kind, floor_rate, plan.floor_messages,
                                           quiet=2.0) for name in floor}
                    for name in floor:
                        record(f'floor_cpu_us_per_msg_{name}_{kind}', t[name]['cpu_us_per_msg'])
                    print(f'    {kind:4s} floor group {k + 1}/{plan.floor_pairs}: node '
                          f'{t["node"]["cpu_us_per_msg"]:6.0f}, raw relay (events) '
                          f'{t["raw_events"]["cpu_us_per_msg"]:6.0f}, C relay '
                          f'{t["c_relay"]["cpu_us_per_msg"]:6.0f} us/message', flush=True)
            for kind in KINDS:
                for name in pair:
                    ceiling = max(raw[f'saturation_{name}_{kind}'][-1], 100.0)
                    found = bench.loss_free_rate(f'{name}_default', kind, ceiling, plan)
                    record(f'loss_free_{name}_{kind}', found)
                    print(f'    loss-free at default depth {kind:4s} {name:10s} '
                          f'{found:7.0f}/s (of {ceiling:.0f})', flush=True)
        raw['fixed_rate'] = rate
        raw['floor_rate'] = floor_rate
        raw['peak_rss_kb'] = {name: peak_rss_kb(proc.pid)
                              for name, proc in bench.targets.items()}
        raw['messages_handled'] = dict(bench.handled)
    finally:
        bench.close()
    return raw


def ratios(raw: dict[str, Any], key: str, over: str, kind: str) -> dict[str, float]:
    """Summarise the per-repeat ratio of two recorded series, key/over."""
    a, b = raw[f'{key}_{kind}'], raw[f'{over}_{kind}']
    return summary([x / y for x, y in zip(a, b)])


def warm_conversion_cost(plan: Plan) -> dict[str, Any]:
    """Return the node's callback work without DDS, in a warm loop in this process, us.

    A real FrameConverterNode on a context of its own, its pipeline fed the CDR bytes the
    node receives: the same work the timed node measures, with caches kept hot.
    """
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from frame_converter.node import FrameConverterNode
    from publisher import imu, odometry

    context = rclpy.Context()
    rclpy.init(context=context)
    node = FrameConverterNode(context=context, parameter_overrides=[
        Parameter('outputs', value=OUTPUTS), Parameter('max_odom_age', value=3600.0)])
    try:
        odom, imu_msg = serialize_message(odometry()), serialize_message(imu())
        pipeline = node.pipeline
        pipeline.odometry(odom)
        result = {}
        for kind, call in (('odom', lambda: pipeline.odometry(odom)),
                           ('imu', lambda: pipeline.imu(imu_msg))):
            times = []
            for _ in range(plan.core_repeats):
                start = time.thread_time()   # CPU time, as in the timed node
                for _ in range(plan.warm_loop):
                    call()
                times.append((time.thread_time() - start) / plan.warm_loop * 1e6)
            result[kind] = summary(times)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return result


# --- the batch core --------------------------------------------------------------------

def interleaved(funcs: dict[str, Callable[[], Any]],
                repeats: int) -> tuple[dict[str, list[float]], dict[str, Any]]:
    """Time each function once per repeat, in turn; return the times and last results."""
    outs = {name: func() for name, func in funcs.items()}   # warm: first-touch page faults
    times: dict[str, list[float]] = {name: [] for name in funcs}
    for _ in range(repeats):
        for name, func in funcs.items():
            start = time.perf_counter()
            outs[name] = func()
            times[name].append(time.perf_counter() - start)
    return times, outs


def paired(times: dict[str, list[float]], num: str, den: str) -> dict[str, Any]:
    """Summarise the per-repeat ratio num/den; `best` is the ratio of the fastest times."""
    return {**summary([a / b for a, b in zip(times[num], times[den])]),
            'best': min(times[num]) / min(times[den])}


def core(plan: Plan) -> dict[str, Any]:
    rng = np.random.default_rng(1)
    n = plan.core_states
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    h = rng.uniform(-1e4, 4e7, n)
    r = fc.geodetic2ecef(lat, lon, h)
    x, y, z = (np.ascontiguousarray(r[:, i]) for i in range(3))
    lat0, lon0, h0 = 0.7, -1.2, 50.0
    ell = pymap3d.Ellipsoid.from_name('wgs84')
    out: dict[str, Any] = {'states': n, 'build': _compiled.core.__name__.rsplit('.', 1)[1]}

    times, res = interleaved({
        'ours': lambda: fc.ecef2ned(r, lat0, lon0, h0),
        'pymap3d': lambda: pymap3d.ecef2ned(x, y, z, lat0, lon0, h0, ell=ell, deg=False),
        'copy': lambda: r.copy()}, plan.core_repeats)
    diff = float(np.abs(res['ours'] - np.stack(res['pymap3d'], axis=1)).max())
    out['ecef2ned'] = {**{f'{k}_s': summary(v) for k, v in times.items()},
                       'speedup': paired(times, 'pymap3d', 'ours'),
                       'over_copy': paired(times, 'ours', 'copy'), 'max_difference_m': diff}

    times, res = interleaved({
        'ours': lambda: fc.ecef2geodetic(r),
        'pymap3d': lambda: pymap3d.ecef2geodetic(x, y, z, ell=ell, deg=False)},
        plan.core_repeats)

    def error(g: Any) -> float:
        r_n, r_e = fc.radii_of_curvature(lat)
        dlon = np.angle(np.exp(1j * (g[1] - lon)))
        return float(np.maximum.reduce([np.abs(g[0] - lat) * (r_n + h),
                                        np.abs(dlon) * (r_e + h) * np.cos(lat),
                                        np.abs(g[2] - h)]).max())

    out['ecef2geodetic'] = {**{f'{k}_s': summary(v) for k, v in times.items()},
                            'speedup': paired(times, 'pymap3d', 'ours'),
                            'ns_per_point': summary([t / n * 1e9 for t in times['ours']]),
                            'our_error_m': error(res['ours']),
                            'pymap3d_error_m': error(res['pymap3d'])}

    v = rng.normal(scale=300, size=(n, 3))
    a = rng.normal(scale=10, size=(n, 3))
    w = rng.normal(scale=0.1, size=(n, 3))
    q = rng.normal(size=(n, 4))
    c = fc.quat2dcm(q / np.linalg.norm(q, axis=1, keepdims=True))
    dt = rng.uniform(0, 86400, n)
    times, _ = interleaved({
        'ours': lambda: fc.ecef2eci_kinematics(r, v, a, w, c, dt),
        'copy': lambda: (r.copy(), v.copy(), a.copy(), w.copy(), c.copy(), dt.copy())},
        plan.core_repeats)
    out['ecef2eci_full'] = {**{f'{k}_s': summary(v) for k, v in times.items()},
                            'states_per_s': n / statistics.median(times['ours']),
                            'copy_states_per_s': n / statistics.median(times['copy']),
                            'ratio': paired(times, 'copy', 'ours')}
    return out


def gcrs(plan: Plan) -> dict[str, Any]:
    """GCRS: position and velocity of 1e6 states at distinct times (a day at 11.6 Hz)."""
    sys.path.insert(0, str(ROOT / 'test'))
    from test_gcrs import astropy_itrs_to_gcrs, EOP

    from frame_converter.gcrs import gcrs_motion
    rng = np.random.default_rng(2)
    n = plan.core_states
    sec = 1_765_000_000 + np.sort(rng.integers(0, 86400, n))
    ns = rng.integers(0, 10 ** 9, n)
    # Distinct times: nanoseconds drawn per state (a repeat is one in 1e9 per pair).
    r = rng.normal(size=(n, 3)) * 4e6
    v = rng.normal(size=(n, 3)) * 1e3

    def ours(k: int) -> Any:
        m = gcrs_motion(sec[:k], ns[:k], EOP)
        return fc.ecef2eci(r[:k], m), fc.ecef2eciv(r[:k], v[:k], m)

    times, res = interleaved({'ours': lambda: ours(n)}, plan.gcrs_repeats)
    p_ours, v_ours = res['ours']
    k = min(plan.astropy_states, n)
    start = time.perf_counter()
    p_ref, v_ref = astropy_itrs_to_gcrs(sec[:k], ns[:k], r[:k], v[:k], EOP)
    astropy_s = time.perf_counter() - start
    return {'ours_s': summary(times['ours']), 'states': n, 'astropy_states': k,
            'astropy_s': astropy_s,
            'speedup': summary([(astropy_s / k) / (t / n) for t in times['ours']]),
            'max_position_difference_m': float(np.abs(p_ours[:k] - p_ref).max()),
            'max_velocity_difference_m_s': float(np.abs(v_ours[:k] - v_ref).max())}


def bag(output: Path, quick: bool, storage: str = 'mcap') -> dict[str, Any] | None:
    """Run bench/bag_bench.py's `run(output_dir)` on `storage` if that module exists."""
    if importlib.util.find_spec('bag_bench') is None:
        return None
    import bag_bench
    params = inspect.signature(bag_bench.run).parameters
    kwargs: dict[str, Any] = {'storage': storage} if 'storage' in params else {}
    if quick:
        kwargs.update({k: v for k, v in (('messages', 20_000), ('repeats', 1)) if k in params})
    result: dict[str, Any] = bag_bench.run(output, **kwargs)
    return result


def tf(plan: Plan) -> dict[str, Any]:
    """Run bench/tf_cost.py's `node_cost`: the node's CPU per Odometry with and without TF."""
    import tf_cost
    result: dict[str, Any] = tf_cost.node_cost(
        CHILDREN.spawn, cpu_seconds, ask, repeats=plan.repeats, pairs=plan.floor_pairs,
        messages=plan.floor_messages, rate=FIXED_RATE)
    return result


def fleet(output: Path, quick: bool) -> dict[str, Any]:
    """Run bench/fleet_bench.py's `run(output_dir)`: convert_bag over many bags on Dask."""
    import fleet_bench
    kwargs = fleet_bench.QUICK if quick else {}
    result: dict[str, Any] = fleet_bench.run(output, **kwargs)
    return result


def node_part(output: Path, plan: Plan, pin: int | None) -> dict[str, Any]:
    """Build the workspace and the C relay, run the node figures and the warm loop."""
    install = build_workspace(ROOT, output / 'ws')
    print('the node against the relays: publisher -> target -> subscriber processes',
          flush=True)
    c_relay = output / 'c_relay'
    if not c_relay.exists():   # make bench builds it; bench/run.py alone, here
        subprocess.run(['sh', str(ROOT / 'bench' / 'build_c_relay.sh'), sys.executable,
                        str(c_relay)], check=True)
    raw = node_figures(install, output, plan, c_relay, pin)
    raw['pinned_to_cpu'] = pin
    print('the conversion in a warm loop (no DDS)', flush=True)
    return {'raw': raw, 'warm_loop_us': warm_conversion_cost(plan)}


# --- the parts, each kept whatever happens to the others ---------------------------------

# Names parts (comma-separated) that raise as they start: the failure report, tested.
FAIL = 'FRAME_CONVERTER_BENCH_FAIL'


@dataclass(frozen=True)
class Part:
    """A part of the benchmark: its key in results.json, what it measures, its rows."""

    name: str
    title: str
    measure: Callable[[], dict[str, Any] | None]
    rows: Callable[[dict[str, Any]], None]

    def run(self, results: dict[str, Any], path: Path, started: float) -> str | None:
        """Measure into `results`, add the rows, write `path`; return the error, if one.

        The error, the exception's type and message, is kept in results['failed'] too;
        whatever the part had measured stays (a failure in its rows loses no figures).
        """
        print(self.title, flush=True)
        try:
            if self.name in os.environ.get(FAIL, '').split(','):
                raise RuntimeError(f'{FAIL}={os.environ[FAIL]}: failed as asked')
            result = self.measure()
            if result is None:
                print('  nothing to measure: skipped', flush=True)
            else:
                results[self.name] = result
                self.rows(result)
        except Exception as exc:   # the parts after it go on; main() exits 1
            traceback.print_exc()
            error = f'{type(exc).__name__}: {exc}'
            results.setdefault('failed', {})[self.name] = error
            return error
        finally:   # a SIGINT or SIGTERM too (SystemExit) keeps the parts so far
            write_results(path, results, started)
        return None


def write_results(path: Path, results: dict[str, Any], started: float) -> None:
    results['seconds'] = time.monotonic() - started
    path.write_text(json.dumps(results, indent=2, default=float))


# --- the table -------------------------------------------------------------------------

def machine() -> dict[str, str]:
    cpu = 'unknown'
    for line in Path('/proc/cpuinfo').read_text().splitlines():
        if line.startswith('model name'):
            cpu = line.split(':', 1)[1].strip()
            break
    return {'cpu': cpu, 'cores': str(os.cpu_count()), 'python': platform.python_version(),
            'numpy': np.__version__, 'date': time.strftime('%Y-%m-%d %H:%M %Z'),
            'load_average': ' '.join(f'{x:.2f}' for x in os.getloadavg())}


class Table:
    """Figure lines: name, value, min-max, target, met/MISSED."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, str, str, str, str]] = []

    def add(self, name: str, s: dict[str, float] | float, fmt: str, target: str = '',
            ok: bool | None = None, suffix: str = '') -> None:
        if isinstance(s, dict):
            value = format(s['median'], fmt) + suffix
            spread = f"{format(s['min'], fmt)}-{format(s['max'], fmt)}"
        else:
            value, spread = format(s, fmt) + suffix, ''
        verdict = '' if ok is None else ('met' if ok else 'MISSED')
        self.rows.append((name, value, spread, target, verdict))

    def failed(self, part: str, error: str) -> None:
        self.rows.append((f'{part}: {error.splitlines()[0]}', '', '', '', 'FAILED'))

    def print(self) -> None:
        width = 78
        print(f"\n{'figure':{width}s} {'value':>9s} {'min-max':>13s}  {'target':14s} result")
        for name, value, spread, target, verdict in self.rows:
            if len(name) > width:
                print(name)
                name = ''
            print(f'{name:{width}s} {value:>9s} {spread:>13s}  {target:14s} {verdict}')


def node_rows(table: Table, raw: dict[str, Any], warm: dict[str, Any],
              plan: Plan) -> dict[str, Any]:
    fig: dict[str, Any] = {}
    rate = raw['fixed_rate']
    for model, name, target in (('groves', 'timed', CONVERSION_SHARE),
                                ('gcrs', 'gcrs', CONVERSION_SHARE)):
        for kind in KINDS:
            s = ratios(raw, f'conversion_{name}', 'cpu_us_per_msg_relay', kind)
            fig[f'conversion_over_rclpy_{model}_{kind}'] = s
            conv = statistics.median(raw[f'conversion_{name}_{kind}'])
            rclpy_us = statistics.median(raw[f'cpu_us_per_msg_relay_{kind}'])
            extra = f", warm loop {warm[kind]['median']:.0f} us" if model == 'groves' else ''
            table.add(f'conversion in the running node / rclpy per-message cost, {kind}, '
                      f'{model} ({conv:.0f} / {rclpy_us:.0f} us{extra})', s, '.3f',
                      f'<= {target}', s['median'] <= target)
    for over, label, target, series in (
            ('relay', 'message-object relay', OVER_RELAY, 'cpu_us_per_msg'),
            ('raw', 'raw-bytes relay, rclpy.spin (issue 13)', OVER_RAW, 'cpu_us_per_msg'),
            ('raw_events', 'raw relay (events, same topics)', OVER_RAW_EVENTS,
             'floor_cpu_us_per_msg'),
            ('c_relay', 'C relay on rcl (same topics)', OVER_C_RELAY,
             'floor_cpu_us_per_msg')):
        for kind in KINDS:
            s = ratios(raw, f'{series}_node', f'{series}_{over}', kind)
            fig[f'cpu_node_over_{over}_{kind}'] = s
            us = [statistics.median(raw[f'{series}_{t}_{kind}']) for t in ('node', over)]
            pairs = f', {len(s["values"])} pairs' if series != 'cpu_us_per_msg' else ''
            at = rate if series == 'cpu_us_per_msg' else raw['floor_rate']
            table.add(f'node CPU per message / {label}, {kind} at {at:.0f}/s '
                      f'({us[0]:.0f} / {us[1]:.0f} us{pairs})', s, '.2f', f'<= {target:.2f}',
                      s['median'] <= target)
    for kind in KINDS:
        s = ratios(raw, 'saturation_node', 'saturation_relay', kind)
        fig[f'saturation_node_over_relay_{kind}'] = s
        per_s = [statistics.median(raw[f'saturation_{t}_{kind}']) for t in ('node', 'relay')]
        table.add(f'saturation rate node / relay, burst of {plan.burst:,} {kind}, queues deep '
                  f'({per_s[0]:.0f} / {per_s[1]:.0f} per s)', s, '.2f', '>= 0.90',
                  s['median'] >= 0.90)
    for over, label, target in (
            ('raw_events', 'raw relay (events)', SATURATION_OVER_RAW_EVENTS),
            ('c_relay', 'C relay on rcl', None)):
        for kind in KINDS:
            s = ratios(raw, 'saturation_node', f'saturation_{over}', kind)
            fig[f'saturation_node_over_{over}_{kind}'] = s
            per_s = [statistics.median(raw[f'saturation_{t}_{kind}']) for t in ('node', over)]
            table.add(f'saturation rate node / {label}, burst of {plan.burst:,} {kind} '
                      f'({per_s[0]:.0f} / {per_s[1]:.0f} per s)', s, '.2f',
                      '(reported)' if target is None else f'>= {target:.2f}',
                      None if target is None else s['median'] >= target)
    for over, label, target in (('relay', 'relay', 1.2),
                                ('c_relay', 'C relay on rcl', P99_OVER_C_RELAY)):
        for kind in KINDS:
            s = ratios(raw, 'p99_us_node', f'p99_us_{over}', kind)
            fig[f'p99_node_over_{over}_{kind}'] = s
            us = [statistics.median(raw[f'p99_us_{t}_{kind}']) for t in ('node', over)]
            p50 = ratios(raw, 'p50_us_node', f'p50_us_{over}', kind)['median']
            table.add(f'p99 latency node / {label}, {kind} at {rate:.0f}/s ({us[0]:.0f} / '
                      f'{us[1]:.0f} us; p50 ratio {p50:.2f})', s, '.2f', f'<= {target}',
                      s['median'] <= target)
    for kind in KINDS:
        s = ratios(raw, 'loss_free_node', 'loss_free_relay', kind) \
            if min(raw[f'loss_free_relay_{kind}']) > 0 else {'median': float('nan'),
                                                            'min': float('nan'),
                                                            'max': float('nan')}
        fig[f'loss_free_node_over_relay_{kind}'] = s
        per_s = [statistics.median(raw[f'loss_free_{t}_{kind}']) for t in ('node', 'relay')]
        table.add(f'highest loss-free rate node / relay at default depth, {kind} '
                  f'({per_s[0]:.0f} / {per_s[1]:.0f} per s)', s, '.2f', '(reported)')
    rss, handled = raw['peak_rss_kb'], raw['messages_handled']
    table.add(f"peak RSS node / relay after {handled['node']:,} / {handled['relay']:,} "
              f"messages, queues 20,000 deep ({rss['node'] / 1024:.0f} / "
              f"{rss['relay'] / 1024:.0f} MB; C relay {rss['c_relay'] / 1024:.0f} MB)",
              rss['node'] / rss['relay'], '.2f', '(reported)')
    fig['rss_node_over_node_rclpy'] = rss['node'] / rss['node_rclpy']
    table.add(f"peak RSS node / the node on the executor's path, same messages "
              f"({rss['node'] / 1024:.0f} / {rss['node_rclpy'] / 1024:.0f} MB)",
              fig['rss_node_over_node_rclpy'], '.2f', '<= 1.00',
              fig['rss_node_over_node_rclpy'] <= 1.0)
    for kind in KINDS:
        s = ratios(raw, 'cpu_us_per_msg_node', 'cpu_us_per_msg_node_rclpy', kind)
        fig[f'cpu_node_over_node_rclpy_{kind}'] = s
        us = [statistics.median(raw[f'cpu_us_per_msg_{t}_{kind}']) for t in ('node', 'node_rclpy')]
        table.add(f"node CPU per message / the node on the executor's path, {kind} at "
                  f'{rate:.0f}/s ({us[0]:.0f} / {us[1]:.0f} us)', s, '.2f', '(reported)')
    return fig


def core_rows(table: Table, cr: dict[str, Any]) -> None:
    e = cr['ecef2ned']
    table.add(f"ecef2ned, {cr['states']:,} states, over pymap3d (max difference "
              f"{e['max_difference_m']:.0e} m; fastest/fastest {e['speedup']['best']:.1f}x)",
              e['speedup'], '.1f', '>= 4x, <= 1e-6 m',
              e['speedup']['median'] >= 4 and e['max_difference_m'] <= 1e-6, 'x')
    table.add(f"ecef2ned time / a numpy copy of the same (N, 3) array "
              f"({statistics.median(e['ours_s']['values']) * 1e3:.1f} / "
              f"{statistics.median(e['copy_s']['values']) * 1e3:.1f} ms; fastest/fastest "
              f"{e['over_copy']['best']:.2f})", e['over_copy'],
              '.2f', '<= 1.5', e['over_copy']['median'] <= 1.5)
    g = cr['ecef2geodetic']
    table.add(f"ecef2geodetic over pymap3d (error {g['our_error_m']:.0e} m vs "
              f"{g['pymap3d_error_m']:.0e} m; fastest/fastest {g['speedup']['best']:.1f}x)",
              g['speedup'], '.1f', '>= 4x, error <=',
              g['speedup']['median'] >= 4 and g['our_error_m'] <= g['pymap3d_error_m'], 'x')
    table.add(f"ecef2geodetic, {cr['states']:,} points, ns a point (outputs allocated "
              f"included; the core's {cr['build']} build)", g['ns_per_point'], '.0f', '<= 40',
              g['ns_per_point']['median'] <= 40)
    f = cr['ecef2eci_full']
    table.add(f"full ECEF->ECI kinematics, states/s / a numpy copy of the arrays "
              f"({f['states_per_s'] / 1e6:.2f} / {f['copy_states_per_s'] / 1e6:.1f} M/s; "
              f"fastest/fastest {f['ratio']['best']:.2f})",
              f['ratio'], '.2f', '>= 0.5', f['ratio']['median'] >= 0.5)


def gcrs_rows(table: Table, gc: dict[str, Any]) -> None:
    table.add(f"GCRS per state over astropy ({gc['states']:,} ours, "
              f"{gc['astropy_states']:,} astropy; differences "
              f"{gc['max_position_difference_m']:.0e} m, "
              f"{gc['max_velocity_difference_m_s']:.0e} m/s)", gc['speedup'], '.0f',
              '>= 5x', gc['speedup']['median'] >= 5, 'x')


def bag_rows(table: Table, result: dict[str, Any], storage: str) -> None:
    rates = (f"{result['convert_bag_per_s']['median']:,.0f} / "
             f"{result['rosbags_copy_per_s']['median']:,.0f} per s")
    ratio = result['ratio_per_repeat']
    table.add(f"bag conversion / a plain rosbags copy, {storage}, {result['messages']:,} "
              f'messages ({rates})', ratio, '.2f', f">= {result['ratio_target']}",
              result['ratio_met'])
    table.add(f'convert_bag peak RSS, {storage}, MB', float(result['convert_bag_peak_rss_mb']),
              '.0f', f"< {result['rss_target_mb']:.0f}", result['rss_met'])


def tf_rows(table: Table, result: dict[str, Any]) -> None:
    us = {name: statistics.median(v) for name, v in result['cpu_us_per_odometry'].items()}
    table.add(f"node CPU per Odometry, publish_tf true / false, on the data plane, at "
              f"{result['rate']:.0f}/s ({us['tf_on']:.0f} / {us['tf_off']:.0f} us, "
              f"{len(result['ratio']['values'])} pairs)", result['ratio'], '.2f',
              f"<= {result['target']:.2f}", result['met'])


def fleet_rows(table: Table, result: dict[str, Any]) -> None:
    n = f"{result['bags']} x {result['messages_per_bag']:,}"
    small = f"{result['small_bags']} x {result['messages_per_small_bag']:,}"
    rates = result['per_s']
    for key, what in (('bags_jobs2', f'{n}-message bags, --jobs 2 / xargs -P 2 convert_bag'),
                      ('bags_scheduler', f'{n}-message bags, a scheduler with 2 workers / '
                       'xargs -P 2 convert_bag'),
                      ('split_jobs2', f'a split bag of {n}-message files / {n} bags, '
                       '--jobs 2'),
                      ('small_default', f'{small}-message bags, default --jobs / a loop of '
                       'convert_bag')):
        num, den = (rates[k]['median'] for k in result['ratio_of'][key])
        table.add(f'convert_bag, {what} ({num:,.0f} / {den:,.0f} per s)',
                  result['ratio'][key], '.2f', f">= {result['ratio_targets'][key]}",
                  result['ratio_met'][key])
    table.add('convert_bag worker peak RSS, MB', max(result['worker_peak_rss_mb']), '.0f',
              f"< {result['rss_target_mb']:.0f}", result['rss_met'])
    table.add('starting / stopping a 2-worker LocalCluster, s',
              result['local_cluster_start_s'], '.1f', 'reported',
              suffix=f" / {result['local_cluster_stop_s']:.1f}")


def main(argv: list[str] | None = None) -> int:
    guard_processes()
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--output', type=Path, default=ROOT / 'bench_output')
    parser.add_argument('--quick', action='store_true',
                        help='small trials, one repeat: for developing the harness')
    parser.add_argument('--skip-node', action='store_true', help='no node figures')
    parser.add_argument('--skip-core', action='store_true', help='no batch-core figures')
    parser.add_argument('--skip-bag', action='store_true', help='no bag figures')
    parser.add_argument('--skip-tf', action='store_true',
                        help='no figure of what publish_tf costs the node (bench/tf_cost.py)')
    parser.add_argument('--skip-fleet', action='store_true',
                        help='no figures of convert_bag over many bags (Dask)')
    parser.add_argument('--pin', type=int, metavar='CPU',
                        help='pin every target (node, relays) to this CPU; nothing is pinned '
                        'by default')
    parser.add_argument('--full-astropy', action='store_true',
                        help='run astropy on all GCRS states (about 5 minutes for 1e6)')
    args = parser.parse_args(argv)
    plan = QUICK if args.quick else Plan()
    if args.full_astropy:
        plan = Plan(**{**asdict(plan), 'astropy_states': plan.core_states})
    isolate_ros()
    # Absolute: the parts run processes in directories of their own (convert_bag in the
    # checkout, the Dask scheduler in its work directory).
    output: Path = args.output.absolute()
    output.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    results: dict[str, Any] = {'machine': machine(), 'plan': asdict(plan)}
    print(f"frame_converter benchmark on {results['machine']['cpu']}, "
          f"{results['machine']['cores']} cores, load {results['machine']['load_average']}",
          flush=True)
    table = Table()
    parts: list[Part] = []
    if not args.skip_node:
        parts.append(Part('node', 'building the workspace (colcon)',
                          lambda: node_part(output, plan, args.pin),
                          lambda r: r.update(figures=node_rows(
                              table, r['raw'], r['warm_loop_us'], plan))))
    if not args.skip_tf:
        parts.append(Part('tf', 'publish_tf on the data plane: the node per Odometry with and '
                          'without TF (bench/tf_cost.py)', lambda: tf(plan),
                          lambda r: tf_rows(table, r)))
    if not args.skip_core:
        parts += [Part('core', f'the batch core on {plan.core_states:,} states',
                       lambda: core(plan), lambda r: core_rows(table, r)),
                  Part('gcrs', 'GCRS against astropy', lambda: gcrs(plan),
                       lambda r: gcrs_rows(table, r))]
    if not args.skip_bag:
        parts += [Part(key, f'the bag converter, {storage} (bench/bag_bench.py)',
                       lambda storage=storage: bag(output, args.quick, storage),
                       lambda r, storage=storage: bag_rows(table, r, storage))
                  for storage, key in (('mcap', 'bag'), ('sqlite3', 'bag_sqlite3'))]
    if not args.skip_fleet:
        parts.append(Part('fleet', 'convert_bag over many bags, on Dask (bench/fleet_bench.py)',
                          lambda: fleet(output, args.quick), lambda r: fleet_rows(table, r)))
    failed: dict[str, str] = {}
    for part in parts:
        error = part.run(results, output / 'results.json', started)
        if error is not None:
            failed[part.name] = error
            table.failed(part.name, error)
    write_results(output / 'results.json', results, started)
    table.print()
    print(f"\n{results['seconds'] / 60:.1f} min; results written to {output / 'results.json'}")
    if failed:
        print(f"bench/run.py: failed: {', '.join(failed)} (the error above; results.json's "
              '"failed" too)', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
