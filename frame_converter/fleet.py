"""convert_bag over a fleet's logs: many bags and the files of split bags, in parallel on Dask.

`convert_bag INPUT... --output-dir DIR` converts each input (a bag, or each bag found in a
directory) into `DIR/<its name>_converted`, with the same options. The work is tasks, one
per input, or one per file of a split rosbag2 (bag_conversion.convert_source with `part`: a file's
task first rebuilds the state the earlier files leave, so its outputs are exactly those of
the whole bag converted in one process), run by Dask distributed: on a `LocalCluster` of
`--jobs` single-threaded worker processes that this run starts and stops, or on a running
scheduler (`--scheduler`). Dask places the tasks, and reruns one whose worker died; nothing
here pools, queues or retries. One conversion to do, or one input with --jobs 1, runs in
this process; so do the tasks of a run with --jobs left at its default when a cluster
would not pay for its start (`choose`: the inputs' messages against the cluster's measured
start), and Dask is then not imported. The summary's second line says which was chosen.

Each task writes its bag in the output's staging directory (a hidden `.NAME.*.partial`
beside it, made and removed by this process, which holds an flock on its `lock` file for
as long as it runs), and the output is renamed into place when every task of its input is
complete (a split input's files, each a one-file bag, become one split bag with one file
per input file and one metadata.yaml): a failure, a killed worker or Ctrl-C leaves no
partial output under an output's name, and --overwrite's old output is put back if the run
stops before the new one is in place. A rerun removes the staging of its outputs that no
live run holds (left by a killed run, or by one whose remote workers went on writing), and
skips an output that is complete (`--overwrite` converts it again). A bag that fails is
reported with its one-line reason and the others go on; the exit status is then 1. With
--scheduler, every worker must see the inputs and the output directory at this process's
paths (a shared filesystem): that is checked before any task is submitted.
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager, ExitStack, suppress
from dataclasses import dataclass, field
import fcntl
from importlib.util import find_spec
import logging
import os
from pathlib import Path, PurePath
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from types import FrameType
from typing import Any, Callable, Iterator, Sequence, TYPE_CHECKING
import uuid

from tqdm import tqdm
import yaml

from .bag_conversion import BagError, check_output, check_parameters, convert_source, \
    DAMAGED, Interrupted, open_source, Options, replace_output, Summary
from .bag_input import one_line
from .converter import INTERNAL_ERROR, REASONS

if TYPE_CHECKING:   # Dask is imported only by a run on it (a choice here costs no import)
    from distributed import Client

__all__ = ['Job', 'Task', 'Outcome', 'choose', 'convert_task', 'find_inputs', 'merge_metadata',
           'run_fleet', 'SUFFIX']

SUFFIX = '_converted'
BAG_FILES = ('.mcap', '.db3', '.bag')
# s to wait for a scheduler given by --scheduler (distributed's connect timeout), and for
# it to have a worker.
CONNECT_TIMEOUT = 5.0
# With --jobs left at its default, choose() weighs this process against a LocalCluster with
# these, measured by bench/fleet_bench.py on a 2-core VM (docs/benchmarks.md): the messages
# per second of one conversion in a process of its own (MCAP; SQLite is slower, which
# only makes a cluster pay sooner), the share of that rate each of the workers gets side
# by side, and what a cluster costs besides its tasks (importing Dask, starting the
# scheduler and the workers, their imports, stopping them), s.
HERE_PER_S = 110_000.0
WORKER_SHARE = 0.8
CLUSTER_START_S = 1.5
# In a staging directory: the file its run holds an flock on, and an old output that
# --overwrite moved aside.
LOCK = 'lock'
ASIDE = 'replaced'
# A staging directory's name: the output's, then mkdtemp's 8 characters.
STAGING = re.compile(r'\.(.+)\.[a-z0-9_]{8}\.partial')


@dataclass(frozen=True)
class Task:
    """One conversion for a worker: an input (or its file `part`) into a bag in `staging`.

    `name` is the bag's directory name there (and so its storage file's). Picklable.
    """

    input: Path
    name: str
    staging: Path
    options: Options
    part: int | None = None
    progress: bool = False


@dataclass
class Outcome:
    """A task's result: the summary and the complete bag, or the one-line reason it failed."""

    task: Task
    summary: Summary | None = None
    bag: Path | None = None
    error: str | None = None


@dataclass
class Job:
    """One input, its output, and what became of it."""

    input: Path
    output: Path
    parts: int = 1
    files: list[str] = field(default_factory=list)
    messages: int = 0
    staging: Path | None = None
    lock: int | None = None
    tasks: list[Task] = field(default_factory=list)
    outcomes: list[Outcome] = field(default_factory=list)
    summary: Summary | None = None
    error: str | None = None
    skipped: bool = False


def convert_task(task: Task) -> Outcome:
    """Convert one task (on a Dask worker, or here); a failure is returned, not raised.

    Each attempt writes into a directory of its own in the staging directory, so that a
    rerun of a task whose worker died never meets the dead attempt's files.
    """
    try:
        source = open_source(task.input)
        try:
            scratch = Path(tempfile.mkdtemp(prefix=f'{task.name}.', dir=task.staging))
            staged = scratch / task.name
            summary = convert_source(source, staged, task.options, part=task.part,
                                     progress=task.progress)
        finally:
            source.close()
    except BagError as exc:
        return Outcome(task, error=str(exc))
    except OSError as exc:     # the staging directory: gone (the run stopped) or unwritable
        return Outcome(task, error=f'cannot write in {task.staging}: {one_line(exc)}')
    return Outcome(task, summary, staged)


# --- the inputs ------------------------------------------------------------------------------

def _is_bag(path: Path) -> bool:
    return (path / 'metadata.yaml').is_file() if path.is_dir() else path.suffix in BAG_FILES


def _bags_in(directory: Path, skip: Path) -> list[Path]:
    # The bags in a directory, searched below it: a directory with metadata.yaml is one
    # (not searched further), so is an .mcap, .db3 or .bag file elsewhere. Hidden entries
    # (convert_bag's own staging directories among them) and the output directory are not
    # searched.
    found = []
    for root, dirs, files in os.walk(directory):
        here = Path(root)
        dirs[:] = sorted(d for d in dirs if not d.startswith('.')
                         and (here / d).resolve() != skip)
        for d in list(dirs):
            if _is_bag(here / d):
                found.append(here / d)
                dirs.remove(d)
        found += [here / f for f in sorted(files)
                  if not f.startswith('.') and Path(f).suffix in BAG_FILES]
    return sorted(found)


def find_inputs(paths: Sequence[Path], output_dir: Path) -> list[Job]:
    """Return the jobs of the command line's inputs, each bag once; BagError if one is bad.

    Refused: an input that does not exist, that is no bag nor holds one, a bag given twice
    (also through a directory), two bags whose outputs would have one name.
    """
    bags: list[Path] = []
    skip = output_dir.resolve()
    for path in paths:
        if not path.exists():
            raise BagError(f'input {path} does not exist')
        if _is_bag(path):
            bags.append(path)
        elif path.is_dir():
            inside = _bags_in(path, skip)
            if not inside:
                raise BagError(f'input {path} holds no bag (no directory with metadata.yaml, '
                               'no .mcap, .db3 or .bag file)')
            bags += inside
        else:
            raise BagError(f'input {path} is no bag (a rosbag2 directory, an .mcap, .db3 or '
                           'ROS 1 .bag file, or a directory holding bags)')
    seen: dict[Path, Path] = {}
    outputs: dict[Path, Path] = {}
    jobs = []
    for bag in bags:
        key = bag.resolve()
        if key in seen:
            twice = f'{bag}' if seen[key] == bag else f'{bag} (as {seen[key]})'
            raise BagError(f'input {twice} is given twice')
        seen[key] = bag
        output = output_dir / f'{bag.name if bag.is_dir() else bag.stem}{SUFFIX}'
        if output in outputs:
            raise BagError(f'inputs {outputs[output]} and {bag} would both be written to '
                           f'{output}; convert them into different --output-dir')
        outputs[output] = bag
        jobs.append(Job(bag, output))
    return jobs


def _prepare(job: Job, options: Options, skip_complete: bool) -> None:
    # Skip a complete output (a rerun), check the output may be written, open the input
    # for its files and messages: a problem is this job's error, not the run's.
    if skip_complete and not options.overwrite and (job.output / 'metadata.yaml').exists():
        job.skipped = True
        return
    try:
        check_output(job.output, job.input, options.overwrite)
        source = open_source(job.input)
        job.parts, job.messages = source.parts, source.message_count
        source.close()
    except BagError as exc:
        job.error = str(exc)
        return
    if job.parts > 1:   # a split rosbag2, opened: its metadata.yaml names its files
        meta = yaml.safe_load((job.input / 'metadata.yaml').read_text())
        job.files = [PurePath(f).name
                     for f in meta['rosbag2_bagfile_information']['relative_file_paths']]


# --- the output ------------------------------------------------------------------------------

def merge_metadata(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Return the rosbag2 metadata of a split bag made of one-file bags' (in their order).

    The files, their counts and times as each part says; per topic the sum of the parts'
    counts (every part has the same topics); the bag's start and duration over them all.
    """
    info = dict(parts[0])
    info['relative_file_paths'] = [p['relative_file_paths'][0] for p in parts]
    info['files'] = [f for p in parts for f in p['files']]
    info['message_count'] = sum(p['message_count'] for p in parts)
    topics = [dict(t) for t in parts[0]['topics_with_message_count']]
    for part in parts[1:]:
        for topic, other in zip(topics, part['topics_with_message_count'], strict=True):
            assert topic['topic_metadata'] == other['topic_metadata']
            topic['message_count'] += other['message_count']
    info['topics_with_message_count'] = topics
    timed = [p for p in parts if p['message_count']]
    if timed:
        start = min(p['starting_time']['nanoseconds_since_epoch'] for p in timed)
        end = max(p['starting_time']['nanoseconds_since_epoch'] + p['duration']['nanoseconds']
                  for p in timed)
        info['starting_time'] = {'nanoseconds_since_epoch': start}
        info['duration'] = {'nanoseconds': end - start}
    return info


def _assemble(outcomes: Sequence[Outcome], target: Path) -> None:
    # The parts' storage files moved into one bag directory, with the merged metadata.
    target.mkdir()
    metas = []
    for outcome in outcomes:
        assert outcome.bag is not None
        meta = yaml.safe_load((outcome.bag / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        (name,) = info['relative_file_paths']
        (outcome.bag / name).rename(target / name)
        metas.append(info)
    (target / 'metadata.yaml').write_text(yaml.safe_dump(
        {'rosbag2_bagfile_information': merge_metadata(metas)}, sort_keys=False))


def _finish(job: Job) -> None:
    # Every task of the job has an outcome: its output renamed into place, or its error.
    outcomes = sorted(job.outcomes, key=lambda o: o.task.part or 0)
    failed = [o for o in outcomes if o.error is not None]
    if failed:
        part = failed[0].task.part
        job.error = failed[0].error if part is None else \
            f'file {job.files[part]}: {failed[0].error}'
        return
    summary: Summary | None = None
    for outcome in outcomes:
        assert outcome.summary is not None
        if summary is None:
            summary = outcome.summary
        else:
            summary.add(outcome.summary)
    assert summary is not None and job.staging is not None
    summary.input, summary.output = job.input, job.output
    try:
        if len(outcomes) == 1:
            staged = outcomes[0].bag
            assert staged is not None
        else:
            staged = job.staging / job.output.name
            _assemble(outcomes, staged)
        replace_output(staged, job.output, job.staging / ASIDE)
    except OSError as exc:
        job.error = f'cannot write {job.output}: {one_line(exc)}'
        return
    job.summary = summary


def _stage(job: Job) -> None:
    # The job's staging directory beside its output, owned by this run: an flock on its
    # lock file, held until the run is over, tells a rerun that it is live, whoever writes
    # in it (remote workers too). The lock file is locked before it takes its name, so that
    # no rerun finds it unlocked. (On a filesystem without flock it stays unlocked and no
    # rerun can lock it: never removed as stale.) All made with SIGINT and SIGTERM deferred,
    # so that a stop finds the directory whole in the job, where run_fleet's cleanup does.
    try:
        with _signals_deferred():
            job.staging = Path(tempfile.mkdtemp(prefix=f'.{job.output.name}.',
                                                suffix='.partial',
                                                dir=job.output.parent.absolute()))
            job.lock, name = tempfile.mkstemp(dir=job.staging)
            with suppress(OSError):
                fcntl.flock(job.lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            os.rename(name, job.staging / LOCK)
    except OSError as exc:
        raise BagError(f'cannot write beside {job.output}: {one_line(exc)}') from None


def _discard(staging: Path, output: Path) -> bool:
    # Remove a staging directory; return if it put back an old output that --overwrite had
    # moved aside (the run stopped between the two renames). The lock file goes last, once
    # nothing else is left: a remote worker still writing keeps the directory, and its
    # lock, for a rerun to remove.
    aside = staging / ASIDE
    restored = False
    if (aside.exists() or aside.is_symlink()) and not (output.exists() or output.is_symlink()):
        with suppress(OSError):
            aside.rename(output)
            restored = True
    with suppress(OSError):
        for entry in staging.iterdir():
            if entry.name == LOCK:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
        if [e.name for e in staging.iterdir()] == [LOCK]:
            (staging / LOCK).unlink()
            staging.rmdir()
    return restored


def _sweep(jobs: Sequence[Job]) -> None:
    # Remove the staging of these outputs that earlier runs left (killed, or stopped while
    # remote workers were still writing): those whose lock no process holds. Without a
    # lock file (convert_bag INPUT OUTPUT's own, or a run's in its first microseconds) or
    # with a held one, it is a live run's: left alone.
    outputs = {j.output.parent.absolute() / j.output.name: j.output for j in jobs}
    for directory in {path.parent for path in outputs}:
        try:
            entries = sorted(directory.iterdir())
        except OSError:
            continue
        for staging in entries:
            found = STAGING.fullmatch(staging.name)
            output = outputs.get(directory / found[1]) if found else None
            if output is None:
                continue
            try:
                fd = os.open(staging / LOCK, os.O_RDWR)
            except OSError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            size = _size(staging)
            restored = _discard(staging, output)
            os.close(fd)
            print(f'convert_bag: removed {staging} ({size}), the staging of a run that '
                  'stopped', file=sys.stderr)
            if restored:
                print(f'convert_bag: put back {output}, which that run had moved aside to '
                      'replace it (--overwrite)', file=sys.stderr)


def _size(directory: Path) -> str:
    # The bytes of the files below `directory`, as a person reads them (340 kB, 2.1 GB).
    size = 0
    for root, _, names in os.walk(directory):
        for name in names:
            with suppress(OSError):
                size += os.lstat(os.path.join(root, name)).st_size
    for unit, scale in (('GB', 1e9), ('MB', 1e6), ('kB', 1e3)):
        if size >= scale:
            return f'{size / scale:.1f} {unit}'
    return f'{size} bytes'


# --- a shared filesystem ---------------------------------------------------------------------

def _files(path: Path) -> list[tuple[str, int]]:
    # An input's files and their sizes: what a worker must see as this process does.
    if path.is_dir():
        return sorted((p.name, p.stat().st_size) for p in path.iterdir() if p.is_file())
    return [(path.name, path.stat().st_size)]


def worker_view(inputs: Sequence[tuple[str, list[tuple[str, int]]]],
                stagings: Sequence[str]) -> str | None:
    """Return what this worker misses of a run's paths, or None (client.run on each worker).

    `inputs`: each input's path and files with their sizes as the client sees them;
    `stagings`: a staging directory the client made in each output directory.
    """
    for path, files in inputs:
        if not os.path.exists(path):
            return f'does not see input {path}'
        try:
            mine = _files(Path(path))
        except OSError as exc:
            return f'cannot read input {path}: {one_line(exc)}'
        if mine != files:
            return f'sees input {path} with other files or sizes than this machine does'
    for staging in stagings:
        directory = os.path.dirname(staging)
        if not os.path.isdir(staging):
            return f'does not see output directory {directory} as this machine does'
        try:
            fd, probe = tempfile.mkstemp(dir=staging)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            return f'cannot write in output directory {directory}: {one_line(exc)}'
    return None


def _check_shared(client: Client, scheduler: str, jobs: Sequence[Job]) -> None:
    # With --scheduler the tasks carry this machine's paths: BagError unless every worker
    # sees the inputs (the same files, the same sizes) and can write in the staging
    # directories made here, on a filesystem shared at the same paths.
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
    except TimeoutError:
        raise BagError(f'scheduler {scheduler} has no worker (none joined within '
                       f'{CONNECT_TIMEOUT:.0f} s)') from None
    inputs = [(str(j.input.absolute()), _files(j.input)) for j in jobs]
    stagings = {str(j.staging.parent): str(j.staging) for j in jobs if j.staging is not None}
    views = client.run(worker_view, inputs, list(stagings.values()), on_error='return')
    for worker, missing in sorted(views.items()):
        if isinstance(missing, Exception):   # no frame_converter there, say
            raise BagError(f'worker {worker} cannot run convert_bag: {one_line(missing)}; '
                           'with --scheduler, every worker needs this package installed, and '
                           "this machine's Dask")
        if missing is not None:
            raise BagError(f'worker {worker} {missing}; with --scheduler, the inputs and the '
                           'output directory must be on a filesystem the workers share, at '
                           'the same paths')


# --- running ---------------------------------------------------------------------------------

@contextmanager
def _signals_deferred() -> Iterator[None]:
    # SIGINT and SIGTERM (bag.main's Interrupted) wait for the block's end: a LocalCluster
    # stopped half started is never closed, and its worker processes run on until this
    # process exits. A second signal does not wait. The signal is delivered whatever the
    # block raised: Ctrl-C on a terminal also stops the workers starting, and so the start.
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handlers: dict[int, Callable[[int, FrameType | None], Any]] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if callable(handler):
            handlers[sig] = handler
    caught: list[int] = []

    def defer(signum: int, frame: FrameType | None) -> None:
        caught.append(signum)
        if len(caught) > 1:
            handlers[signum](signum, frame)

    for signum in handlers:
        signal.signal(signum, defer)
    try:
        yield
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        if caught:
            handlers[caught[0]](caught[0], None)


@contextmanager
def _client(scheduler: str | None, workers: int, dashboard: bool = False) -> Iterator[Client]:
    # A client of the running scheduler, or of a LocalCluster of `workers` single-threaded
    # worker processes on loopback, with a dashboard only if asked, closed on the way out.
    import dask
    from distributed import Client, LocalCluster

    from .fleet_plugins import IgnoreInterrupt
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise BagError(f'scheduler {scheduler} does not answer: {one_line(exc)}') from None
        try:
            yield client
        finally:
            client.close()
        return
    # Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which has glibc
    # give memory back at every free of 64 KiB and stop adapting its mmap threshold: a
    # conversion, which allocates and frees a chunk's megabyte per chunk, ran 1.3 to 1.5
    # times slower on a worker than in a thread of this process (200,000 messages: 1.8 s
    # against 1.3 s). None unsets it (distributed's documented override).
    settings: dict[str, Any] = {'distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_':
                                None}
    if not dashboard:
        # The scheduler and each worker start an HTTP server whatever they are told (the
        # scheduler's on 8787 unless given an address): on a free loopback port, with no
        # pages (not even /health and /metrics), it serves nothing.
        settings['distributed.scheduler.http.routes'] = []
        settings['distributed.worker.http.routes'] = []
    cluster: LocalCluster | None = None
    try:
        with dask.config.set(settings), _signals_deferred():
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host='127.0.0.1', scheduler_port=0,
                                   dashboard_address='127.0.0.1:0',
                                   scheduler_kwargs={'dashboard': dashboard},
                                   silence_logs=logging.ERROR)
        client = Client(cluster)
        try:
            client.register_plugin(IgnoreInterrupt())
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            with _signals_deferred():
                cluster.close()


def _done(job: Job, out: Any) -> None:
    # The line of an input as it finishes.
    if job.summary is not None:
        s = job.summary
        for warning in s.warnings:
            print(f'convert_bag: warning: {job.input}: {warning}', file=sys.stderr)
        out(f'convert_bag: {job.input} -> {job.output}: {s.messages} messages in '
            f'{s.seconds:.1f} s')
    else:
        print(f'convert_bag: {job.input}: {job.error}', file=sys.stderr)


def _run_dask(client: Client, jobs: Sequence[Job]) -> None:
    from distributed import as_completed
    from distributed.scheduler import KilledWorker
    bar = tqdm(total=sum(j.messages for j in jobs), unit='msg', file=sys.stderr,
               disable=not sys.stderr.isatty())
    futures = {}
    # The largest inputs first: the last task to start is then a short one. Each task's key
    # names its output (file), as Dask's dashboard and logs show it.
    for job in sorted(jobs, key=lambda j: -j.messages):
        for task in job.tasks:
            key = f'convert-{task.name}-{uuid.uuid4().hex}'
            futures[client.submit(convert_task, task, key=key)] = (job, task)
    try:
        for future in as_completed(futures):
            job, task = futures.pop(future)
            try:
                outcome = future.result()
            except KilledWorker:
                outcome = Outcome(task, error='its worker died during the conversion as '
                                  'often as Dask allows (allowed-failures)')
            except Exception as exc:  # noqa: B902 (Dask's errors, or a bug: one line)
                outcome = Outcome(task, error=f'{INTERNAL_ERROR}: {one_line(exc)}')
            job.outcomes.append(outcome)
            bar.update(outcome.summary.messages if outcome.summary else 0)
            if len(job.outcomes) == len(job.tasks):
                _finish(job)
                _done(job, lambda line: tqdm.write(line, file=sys.stdout))
    finally:
        bar.close()
        client.cancel(list(futures))


def run_fleet(args: argparse.Namespace) -> int:
    """Convert the command line's inputs (bag.parse_args); print the summary; the status.

    0; 1 if an input failed; 3 (DAMAGED) if none failed but a damaged one converted what it
    holds; 128 + N when stopped by signal N.

    Raises BagError for a problem of the whole run (a bad input or option, a scheduler
    that does not answer or whose workers do not share this machine's filesystem), before
    anything is converted.
    """
    started = time.monotonic()
    options = Options.from_args(args)
    dashboard: bool = args.dashboard
    output_dir: Path | None = args.output_dir
    if output_dir is None:      # INPUT OUTPUT, on Dask
        source, output = args.paths
        if not source.exists():
            raise BagError(f'input {source} does not exist')
        jobs = [Job(source, output)]
    else:
        if output_dir.exists() and not output_dir.is_dir():
            raise BagError(f'output directory {output_dir} is a file')
        jobs = find_inputs(args.paths, output_dir)
    check_parameters(options)
    with ExitStack() as stack:
        # A scheduler that does not answer stops the run before anything is written.
        client = stack.enter_context(_client(args.scheduler, 0)) if args.scheduler else None
        if output_dir is not None:
            try:
                output_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise BagError(f'cannot make {output_dir}: {one_line(exc)}') from None
        _sweep(jobs)
        for job in jobs:
            _prepare(job, options, skip_complete=output_dir is not None)
        todo = [j for j in jobs if not j.skipped and j.error is None]
        workers = args.jobs or len(os.sched_getaffinity(0))
        whole = client is None and len(todo) <= 1 and (workers == 1 or not todo
                                                       or todo[0].parts == 1)
        if not todo:
            here, how = True, ''
        elif client is not None:
            here, how = False, f'converted on the scheduler {args.scheduler}'
        elif whole:
            here, how = True, 'converted in this process: one conversion to do'
        elif args.jobs is not None:
            here, how = False, f'converted on a LocalCluster of {_workers(workers)} ' \
                f'(--jobs {workers})'
        else:
            here, how = choose([j.messages / j.parts for j in todo for _ in range(j.parts)],
                               workers)
        try:
            for job in todo:
                job.tasks = _tasks(job, options, whole, progress=here)
            if here:
                for job in todo:
                    job.outcomes += [convert_task(task) for task in job.tasks]
                    _finish(job)
                    _done(job, print)
            elif todo:
                if client is None:
                    client = stack.enter_context(_client(None, workers, dashboard))
                else:
                    _check_shared(client, args.scheduler, todo)
                if dashboard:   # Bokeh is the scheduler's: here for the LocalCluster's
                    bokeh = '' if args.scheduler or find_spec('bokeh') else \
                        ' (its plots need Bokeh, which is not installed: pip install bokeh)'
                    print(f'convert_bag: dashboard at {client.dashboard_link}{bokeh}',
                          file=sys.stderr)
                _run_dask(client, todo)
        except Interrupted as exc:
            print(f'convert_bag: stopped by {exc}; no partial output written (outputs '
                  'completed before are kept: a rerun skips them)', file=sys.stderr)
            return 128 + exc.signum
        finally:
            stack.close()   # the cluster stopped before the staging directories go
            for job in todo:
                if job.staging is not None:
                    _discard(job.staging, job.output)
                if job.lock is not None:
                    os.close(job.lock)
    print(report(jobs, time.monotonic() - started, how))
    if any(j.error is not None for j in jobs):
        return 1
    return DAMAGED if any(j.summary is not None and j.summary.damaged for j in jobs) else 0


def choose(tasks: Sequence[float], workers: int) -> tuple[bool, str]:
    """Return whether to convert in this process rather than on a LocalCluster, and why.

    `tasks`: each task's messages (a split input's per file); `workers`: the cluster's.
    Here the tasks take their messages at HERE_PER_S one after the other; on the cluster,
    CLUSTER_START_S first, then the tasks spread over the workers at WORKER_SHARE of that
    rate each, and never less than the longest task. The faster wins, this process on a
    tie. The reason is the summary's line (report's `how`).
    """
    messages = sum(tasks)
    here_s = messages / HERE_PER_S
    lanes = min(workers, len(tasks))
    cluster_s = CLUSTER_START_S + max(here_s / lanes, max(tasks) / HERE_PER_S) / WORKER_SHARE
    estimate = f'{messages:,.0f} messages: about {here_s:.1f} s in this process, ' \
        f'{cluster_s:.1f} s on a LocalCluster of {_workers(workers)} with its start'
    if here_s <= cluster_s:
        return True, f'converted in this process ({estimate}; --jobs N for a cluster)'
    return False, f'converted on a LocalCluster of {_workers(workers)} ({estimate})'


def _workers(n: int) -> str:
    return f'{n} worker{"s" if n != 1 else ""}'


def _tasks(job: Job, options: Options, whole: bool, progress: bool) -> list[Task]:
    # The job's staging directory, and its tasks: the whole input, or each file of a split
    # one; `progress`: converted in this process (a bar per task on a terminal). Absolute
    # paths: a remote worker's working directory is not this process's.
    _stage(job)
    assert job.staging is not None
    parts: list[int | None] = [None] if whole or job.parts == 1 else list(range(job.parts))
    return [Task(job.input.absolute(), job.output.name if k is None
                 else f'{job.output.name}_{k}', job.staging, options, k, progress=progress)
            for k in parts]


def _dropped(dropped: Any) -> str:
    return ', '.join(f'{r} {dropped[r]}' for r in [*REASONS, INTERNAL_ERROR]
                     if dropped[r]) or 'none'


def report(jobs: Sequence[Job], seconds: float, how: str = '') -> str:
    """Return the summary table: per input and in total, read, converted, dropped, rate.

    `how`: where the inputs were converted, and why there (a line under the first).
    """
    done = [j for j in jobs if j.summary is not None]
    skipped = [j for j in jobs if j.skipped]
    failed = [j for j in jobs if j.error is not None]
    lines = [f'convert_bag: {len(jobs)} input{"s" if len(jobs) != 1 else ""}: '
             f'{len(done)} converted, {len(skipped)} skipped (complete), {len(failed)} '
             f'failed, in {seconds:.1f} s']
    if how:
        lines.append(f'  {how}')
    width = max([len(str(j.input)) for j in jobs] + [5])
    lines.append(f'  {"input":<{width}} {"read":>10} {"converted":>10} {"time s":>7} '
                 f'{"messages/s":>10}  dropped')
    total = Summary(Path(), Path(), '')
    for job in jobs:
        s = job.summary
        if s is None:
            state = 'skipped (complete)' if job.skipped else 'failed'
            lines.append(f'  {str(job.input):<{width}} {"-":>10} {"-":>10} {"-":>7} '
                         f'{"-":>10}  {state}')
            continue
        total.add(s)
        rate = s.messages / s.seconds if s.seconds > 0 else 0.0
        lines.append(f'  {str(job.input):<{width}} {s.messages:>10} '
                     f'{sum(s.converted.values()):>10} {s.seconds:>7.1f} {rate:>10.0f}  '
                     f'{_dropped(s.dropped)}')
    rate = total.messages / seconds if seconds > 0 else 0.0
    lines.append(f'  {"total":<{width}} {total.messages:>10} '
                 f'{sum(total.converted.values()):>10} {seconds:>7.1f} {rate:>10.0f}  '
                 f'{_dropped(total.dropped)}')
    lines += [f'  failed: {j.input}: {j.error}' for j in failed]
    lines += [f'  damaged: {line}' for j in done if j.summary is not None
              for line in j.summary.damaged]
    return '\n'.join(lines)
