"""Where the runs of a sweep are made: in this process, in a local process pool, or on a Dask
cluster (a ``LocalCluster`` or a running one reached at ``tcp://host:port``).

The batched engine (:class:`BatchedEngine`) makes the runs that share a robot and a time base
in lockstep in this process (:mod:`safesync.sweep.batching`) and hands the others to the
process pool.

Every engine takes :class:`~safesync.sweep.tasks.RunTask` s and yields
:class:`~safesync.sweep.tasks.RunRecord` s as the runs finish (in completion order), and
:meth:`Engine.close` stops what is still running. The runs themselves are
:func:`~safesync.sweep.tasks.execute_task`, the same function on every engine.

A worker that dies while making a run (killed by the OS, or a crash inside a compiled library)
does not end the sweep: the run is made again on a fresh worker, and after
``MAX_WORKER_LOSSES`` deaths it becomes a row with status ``error`` (kind ``WorkerLost``). The
Dask engine gets this from Dask itself (its ``allowed-failures``, raised as ``KilledWorker``).
"""

from __future__ import annotations

import abc
import collections
import concurrent.futures as cf
import itertools
import multiprocessing
import multiprocessing.process
import os
import signal
import sys
import time
import uuid
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

from safesync.exceptions import InputError, SweepError, WorkerLost
from safesync.experiment.interruption import RunInterrupted
from safesync.sweep.table import error_facts
from safesync.sweep.tasks import RunRecord, RunTask, execute_task
from safesync.version import __version__

#: Modules the process pool's fork server imports before it forks workers.
WORKER_PRELOAD = (
    "safesync.sweep.tasks",
    "safesync.experiment.runner",
    "safesync.sweep.worker_warm_up",
)

#: Deaths of a worker during one run before that run is recorded as an error.
MAX_WORKER_LOSSES = 3


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _lost_record(task: RunTask, detail: str) -> RunRecord:
    exc = WorkerLost(f"the worker process died {detail} while making this run")
    return RunRecord(task.key, error_facts(exc, float("nan"), __version__))


class Engine(abc.ABC):
    """Makes runs.

    Attributes:
        workers: Runs made at the same time.
        returns_files: Tasks must have no ``folder``: workers return the run folder's files
            (they may not share this filesystem).
    """

    workers: int = 1
    returns_files: bool = False

    @abc.abstractmethod
    def run(self, tasks: Iterable[RunTask]) -> Iterator[RunRecord]:
        """Yields one record per task, as the runs finish (``tasks`` may be a lazy stream: an
        engine takes a task when it can start it)."""

    @property
    def running(self) -> int:
        """Runs in progress now (for the progress bar)."""
        return 0

    def close(self) -> None:  # noqa: B027 - an engine without workers has nothing to release
        """Stops what is still running and releases the workers."""

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialEngine(Engine):
    """Runs in this process, one after the other (debugging, tiny sweeps)."""

    def __init__(self) -> None:
        self._running = 0

    def run(self, tasks: Iterable[RunTask]) -> Iterator[RunRecord]:
        for task in tasks:
            self._running = 1
            record = execute_task(task)
            self._running = 0
            if record.interrupted_by is not None:  # the run caught the signal: the sweep stops
                raise RunInterrupted(record.interrupted_by)
            yield record

    @property
    def running(self) -> int:
        return self._running


#: Seconds between a worker's looks at whether the sweep's main process is still there.
PARENT_POLL_SECONDS = 0.5

#: Seconds a worker whose sweep is gone gives its run to write what it recorded (it sent
#: itself SIGTERM) before it exits.
PARENT_GONE_GRACE_SECONDS = 5.0


def _process_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - another user's process now has the pid
        return True
    return True


def watch_parent(main_pid: int, poll_seconds: float = PARENT_POLL_SECONDS) -> None:
    """Ends this worker soon after the sweep's main process is gone (killed with SIGKILL, so it
    could stop no one): its parent (the fork server, which exits with the main process)
    changes, or the main process no longer exists. The worker sends itself SIGTERM, so a run
    in progress turns it into an interruption and writes what it recorded (the resumed
    sweep makes it again), and exits after :data:`PARENT_GONE_GRACE_SECONDS` at the latest.
    Runs in a daemon thread of the worker."""
    parent = os.getppid()
    while True:
        time.sleep(poll_seconds)
        if os.getppid() != parent or not _process_exists(main_pid):
            break
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(PARENT_GONE_GRACE_SECONDS)
    os._exit(128 + signal.SIGTERM)


def _start_worker(main_pid: int) -> None:
    """Worker initializer. Ctrl-C reaches the whole process group; the parent alone acts on it
    (it stops the workers), so a worker never turns it into a half-finished result. A watchdog
    thread ends the worker when the sweep's main process is gone (:func:`watch_parent`)."""
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(
        target=watch_parent, args=(main_pid,), name="safesync-parent-watch", daemon=True
    ).start()


def worker_pool(workers: int, preload: Sequence[str]) -> cf.ProcessPoolExecutor:
    """A pool of ``workers`` processes forked from a fork server that has imported ``preload``.

    Raises:
        InputError: The main script is not a file (a script read from stdin): each worker
            starts by re-running it, and would die before its first run.
    """
    main = sys.modules.get("__main__")
    main_file = getattr(main, "__file__", None)
    if main_file and getattr(main, "__spec__", None) is None:  # a script, re-run by each worker
        # resolved as multiprocessing resolves it
        original_dir = vars(multiprocessing.process).get("ORIGINAL_DIR")  # not in typeshed
        path = os.path.join(original_dir or os.getcwd(), main_file)

        if not os.path.isfile(path):
            raise InputError(
                f"worker processes start by re-running the main script, and {main_file!r} is "
                "not a file (a script read from stdin?): save the script to a file and run "
                "that, or make the runs in this process (engine 'serial', or workers=1)"
            )
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(preload))
    return cf.ProcessPoolExecutor(
        workers, mp_context=context, initializer=_start_worker, initargs=(os.getpid(),)
    )


#: Seconds the workers of a stopped pool have, together, to end after SIGTERM before SIGKILL.
TERMINATE_GRACE_SECONDS = 5.0


def terminate_pool(
    pool: cf.ProcessPoolExecutor | None, grace_seconds: float = TERMINATE_GRACE_SECONDS
) -> None:
    """Stops a process pool now: pending work cancelled, its worker processes ended.

    Each worker gets SIGTERM first: a worker in the middle of a run turns it into an
    interruption and writes what the run recorded (its ``summary.json`` names the signal). Such a
    worker then goes back to the pool's call queue, whose lock a worker ended while it was
    waiting for work may hold forever, so every worker still running when ``grace_seconds`` (for
    all of them together) have passed is killed (SIGKILL): no worker outlives the pool and keeps
    the sweep's terminal or pipes open. A worker's end is read from its sentinel, which the
    pool's own thread reaping the process does not hide (``is_alive`` can, for a moment).
    """
    if pool is None:
        return
    processes = list(getattr(pool, "_processes", {}).values())  # no public handle to them
    pool.shutdown(wait=False, cancel_futures=True)
    for process in running_processes(processes):
        process.terminate()
    for process in running_processes(processes, grace_seconds):
        process.kill()
    running_processes(processes, grace_seconds)


def running_processes(processes: Sequence, wait_seconds: float = 0.0) -> list:
    """The ``multiprocessing`` processes that have not ended after up to ``wait_seconds`` [s]
    (returns as soon as all have ended)."""
    from multiprocessing.connection import wait

    deadline = time.monotonic() + wait_seconds
    running = list(processes)
    while running:
        ended = wait([p.sentinel for p in running], max(0.0, deadline - time.monotonic()))
        running = [p for p in running if p.sentinel not in ended]
        if time.monotonic() >= deadline:
            break
    return running


class _Queue:
    """Tasks to hand out: those put back (a retry) first, then the next of a lazy stream."""

    def __init__(self, tasks: Iterable[RunTask]) -> None:
        self._stream = iter(tasks)
        self._back: collections.deque[RunTask] = collections.deque()
        self._peeked: RunTask | None = None

    def append(self, task: RunTask) -> None:
        """Puts a task back, to be handed out before the stream's next."""
        self._back.append(task)

    def next(self) -> RunTask | None:
        """The next task, or None when there is none left."""
        if self._back:
            return self._back.popleft()
        if self._peeked is not None:
            task, self._peeked = self._peeked, None
            return task
        return next(self._stream, None)

    def __bool__(self) -> bool:
        if self._back or self._peeked is not None:
            return True
        self._peeked = next(self._stream, None)
        return self._peeked is not None


class ProcessEngine(Engine):
    """A pool of ``workers`` local processes, forked from a fork server (not from this process).

    At most ``workers`` runs are handed out at a time, so the runs in flight are the runs
    being made, and a worker's death is charged to the run it was making.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or available_cores())
        self._pool: cf.ProcessPoolExecutor | None = None
        self._in_flight: dict[cf.Future, RunTask] = {}

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        # A fork server that has imported the run's modules once forks every worker: a fresh
        # worker (at the start, or after a death) costs a fork, not an import of pinocchio
        # and numba; nothing of this process's state (threads, open clusters) is inherited.
        return worker_pool(self.workers, WORKER_PRELOAD)

    @property
    def running(self) -> int:
        return len(self._in_flight)

    def run(self, tasks: Iterable[RunTask]) -> Iterator[RunRecord]:
        queue = _Queue(tasks)  # taken from lazily: a task is made when a worker is free
        suspects: collections.deque[RunTask] = collections.deque()  # in flight at a death
        losses: collections.Counter[str] = collections.Counter()
        self._pool = self._new_pool()
        in_flight = self._in_flight
        solo = False  # the run in flight is a suspect, made alone
        while queue or suspects or in_flight:
            # After a death, the runs that were in flight are made one at a time, so the next
            # death is charged to the run that causes it and to no other.
            if suspects or solo:
                if not in_flight:
                    task = suspects.popleft()
                    in_flight[self._pool.submit(execute_task, task)] = task
                    solo = True
            else:
                while len(in_flight) < self.workers and (task := queue.next()) is not None:
                    in_flight[self._pool.submit(execute_task, task)] = task
            if not in_flight:  # the tasks ran out while only suspects were awaited
                continue
            done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            records = []
            broken = False
            for future in done:
                try:
                    record = future.result()
                except cf.process.BrokenProcessPool:
                    broken = True
                    continue
                task = in_flight.pop(future)
                if record.interrupted_by is not None:  # a signal reached this worker alone
                    losses[task.key] += 1
                    if losses[task.key] >= MAX_WORKER_LOSSES:
                        record = _lost_record(task, f"or was interrupted {losses[task.key]} times")
                    else:
                        queue.append(task)
                        continue
                records.append(record)
            if not in_flight:
                solo = False
            if broken:
                for task in in_flight.values():
                    if solo:
                        losses[task.key] += 1
                    if losses[task.key] >= MAX_WORKER_LOSSES:
                        records.append(_lost_record(task, f"{losses[task.key]} times"))
                    else:
                        suspects.append(task)
                in_flight.clear()
                solo = False
                self._terminate()
                self._pool = self._new_pool()
            yield from records
        self.close()

    def _terminate(self) -> None:
        pool, self._pool = self._pool, None
        terminate_pool(pool)

    def close(self) -> None:
        self._in_flight.clear()
        self._terminate()


def batch_chunks(group: Sequence[RunTask], workers: int, batch_size: int) -> list[list[RunTask]]:
    """``group`` split into batches of at most ``batch_size`` runs, and into at least
    ``workers`` batches when it has that many runs (so every worker gets one), of sizes that
    differ by one at most."""
    count = max(-(-len(group) // batch_size), min(workers, len(group)), 1)
    size, extra = divmod(len(group), count)
    chunks, start = [], 0
    for i in range(count):
        stop = start + size + (i < extra)
        chunks.append(list(group[start:stop]))
        start = stop
    return [c for c in chunks if c]


class BatchedEngine(Engine):
    """Runs that can share a batch are made in lockstep, the others by a process pool
    (:mod:`safesync.sweep.batching`).

    The runs are grouped by their batch key and each group split into batches
    (:func:`batch_chunks`: at most ``batch_size`` runs, and no more than the memory holds,
    :func:`~safesync.sweep.batching.batch_capacity`; at least one per worker); a signal
    loses at most the batches in progress. With one worker the batches are made in this
    process; with more, each batch is made by a worker process (forked from a fork server, as
    :class:`ProcessEngine`'s), so the batches of a sweep use every core without a
    synchronization per RK4 stage. A worker that dies with a batch hands its runs to a
    :class:`ProcessEngine` (one by one, with its death accounting). The runs without a key (a
    supervised loop, the scipy integrator) go to a :class:`ProcessEngine` of ``workers`` first.

    Args:
        workers: Processes (default: all cores).
        threads: Threads of ``pinocchio.abaInParallel`` (and of the controllers) in a batch.
        batch_size: Most runs in one batch.
    """

    def __init__(self, workers: int | None = None, threads: int = 1, batch_size: int = 128):
        if threads < 1 or batch_size < 1:
            raise InputError(f"--threads and the batch size must be >= 1, got {threads} and "
                             f"{batch_size}")  # fmt: skip
        self.workers = max(1, workers or available_cores())
        self.threads = int(threads)
        self.batch_size = int(batch_size)
        self._pool: ProcessEngine | None = None
        self._batches: cf.ProcessPoolExecutor | None = None
        self._running = 0

    @property
    def running(self) -> int:
        return self._running + (self._pool.running if self._pool is not None else 0)

    #: Tasks grouped into batches at a time (times the workers and the batch size): a large
    #: sweep streams through in windows, so its first rows come after one window, not after
    #: every task of the sweep has been made and grouped.
    WINDOW_BATCHES = 8

    def run(self, tasks: Iterable[RunTask]) -> Iterator[RunRecord]:
        window = self.WINDOW_BATCHES * self.workers * self.batch_size
        stream = iter(tasks)
        while chunk := list(itertools.islice(stream, window)):
            yield from self._run_window(chunk)

    def _run_window(self, tasks: Sequence[RunTask]) -> Iterator[RunRecord]:
        from safesync.preflight.resources import available_memory_bytes
        from safesync.sweep.batching import batch_capacity, batch_key
        from safesync.sweep.tasks import load_task_config

        groups: dict[str, list[RunTask]] = {}
        sizes: dict[str, int] = {}
        alone: list[RunTask] = []
        available = available_memory_bytes()
        for task in tasks:
            if task.folder is None:
                raise InputError("the batched engine writes run folders on this filesystem")
            try:
                config = load_task_config(task)
                key = batch_key(config)
                if key is not None and key not in sizes:  # runs of one key are of one size
                    capacity = batch_capacity(config, available, self.workers)
                    sizes[key] = min(self.batch_size, capacity)
            except Exception:  # the run itself will say what is wrong with it
                key = None
            (alone if key is None else groups.setdefault(key, [])).append(task)
        if alone:
            yield from self._one_by_one(alone)
        chunks = [
            chunk
            for key, group in groups.items()
            for chunk in batch_chunks(group, self.workers, sizes[key])
        ]
        for records in self._batches_made(chunks):
            interrupted = [r.interrupted_by for r in records if r.interrupted_by is not None]
            yield from (r for r in records if r.interrupted_by is None)
            if interrupted:  # a signal stopped the batch: the sweep stops
                raise RunInterrupted(interrupted[0])

    def _one_by_one(self, tasks: Sequence[RunTask]) -> Iterator[RunRecord]:
        self._pool = ProcessEngine(self.workers)
        try:
            yield from self._pool.run(tasks)
        finally:
            self._pool.close()
            self._pool = None

    def _batches_made(self, chunks: list[list[RunTask]]) -> Iterator[list[RunRecord]]:
        """The records of each batch, as the batches finish."""
        from safesync.sweep.batching import execute_batch

        if not chunks:  # every run was made one by one (e.g. all on the MuJoCo plant)
            return
        if self.workers == 1 or len(chunks) == 1:
            for chunk in chunks:
                self._running = len(chunk)
                yield execute_batch(chunk, self.threads)
                self._running = 0
            return
        self._batches = worker_pool(
            min(self.workers, len(chunks)), (*WORKER_PRELOAD, "safesync.sweep.batching")
        )
        pending = {self._batches.submit(execute_batch, c, self.threads): c for c in chunks}
        self._running = sum(len(c) for c in chunks)
        lost: list[RunTask] = []
        try:
            for future in cf.as_completed(list(pending)):
                chunk = pending.pop(future)
                try:
                    records = future.result()
                except cf.process.BrokenProcessPool:
                    lost.extend(chunk)  # a worker died: these runs are made one by one
                    continue
                self._running -= len(chunk)
                yield records
        except BaseException:  # a signal, or the sweep stopped reading: stop the workers now
            self._shutdown_batches()
            raise
        pool, self._batches = self._batches, None
        if lost:
            terminate_pool(pool)
        else:
            pool.shutdown(wait=True)
        self._running = 0
        if lost:
            yield list(self._one_by_one(lost))

    def _shutdown_batches(self) -> None:
        pool, self._batches = self._batches, None
        self._running = 0
        terminate_pool(pool)

    def close(self) -> None:
        self._shutdown_batches()
        if self._pool is not None:
            self._pool.close()
            self._pool = None


class DaskEngine(Engine):
    """Runs on a Dask cluster through ``distributed``.

    Args:
        scheduler: ``"local"`` (start a ``LocalCluster`` of ``workers`` single-threaded worker
            processes) or a scheduler address (``tcp://host:port``) of a running cluster whose
            workers have safesync installed.
        workers: Workers of the local cluster (default: all cores); ignored for an address.

    Workers return the run folders' files and the robot files travel with each task
    (:mod:`safesync.results.config_files`), so a cluster needs no shared filesystem.
    """

    returns_files = True

    def __init__(self, scheduler: str, workers: int | None = None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - the sweep extra is missing
            raise InputError(
                "--scheduler needs dask's distributed package: pip install 'safesync[sweep]'"
            ) from exc
        self._cluster = None
        if scheduler == "local":
            # distributed annotates dashboard_address as str but documents None as no dashboard
            no_dashboard: dict[str, Any] = {"dashboard_address": None}

            self._cluster = LocalCluster(
                n_workers=max(1, workers or available_cores()),
                threads_per_worker=1,
                processes=True,
                **no_dashboard,
            )
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(scheduler, timeout=30)
            except (OSError, TimeoutError) as exc:
                raise SweepError(f"--scheduler {scheduler}: cannot reach it ({exc})") from exc
        threads = self._client.nthreads()  # a dict from a synchronous client
        self.workers = max(1, sum(threads.values()) if isinstance(threads, dict) else 1)
        self._futures: list = []
        self._remaining = 0

    @property
    def running(self) -> int:
        return min(self.workers, self._remaining)

    #: Tasks submitted ahead per worker of the cluster (the rest of a stream waits its turn).
    AHEAD_PER_WORKER = 4

    def run(self, tasks: Iterable[RunTask]) -> Iterator[RunRecord]:
        from distributed import KilledWorker, as_completed

        token = uuid.uuid4().hex[:8]
        by_key = {}
        stream = iter(tasks)
        completed = as_completed()

        def submit(count: int) -> None:
            for task in itertools.islice(stream, count):
                future = self._client.submit(
                    execute_task, task, key=f"safesync-run-{task.key}-{token}"
                )
                by_key[future.key] = task
                self._futures.append(future)
                completed.add(future)
                self._remaining += 1

        submit(self.AHEAD_PER_WORKER * self.workers)
        for future in completed:
            task = by_key.pop(future.key)
            try:
                record = future.result()
            except KilledWorker as exc:
                record = _lost_record(task, f"repeatedly ({exc})")
            future.release()
            self._futures.remove(future)
            self._remaining -= 1
            submit(1)
            yield record
        self._futures = []

    def close(self) -> None:
        if self._futures:
            self._client.cancel(self._futures)
            self._futures = []
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()
