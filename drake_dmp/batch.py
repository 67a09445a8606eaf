"""Run many independent jobs (e.g. randomized scenario runs) on the cores of this machine or on
the workers of a Dask cluster.

::

    from drake_dmp.batch import dask_client, run_batch, worker_state

    def simulate(spec, seed):                 # a module-level function (pickled by reference)
        diagram = worker_state()              # what ``setup`` built once in this worker
        return {"ok": ..., "error_m": ...}    # anything picklable

    result = run_batch(simulate, specs, seed=7, processes=2, setup=build_diagram,
                       setup_args=(config,))
    with dask_client(scheduler="tcp://head:8786") as client:      # or dask_client(workers=4)
        same = run_batch(simulate, specs, seed=7, setup=build_diagram, setup_args=(config,),
                         client=client)
    result.values        # one entry per spec, in the order of ``specs`` (None where it failed)
    result.failures      # the JobResults that raised, with the error and its traceback

Three engines, one contract (same seeds, same values, same error capture, same progress):

* the **local pool** (default): worker processes on this machine's cores;
* **Dask distributed** (``client=`` a ``dask.distributed.Client``): the workers of a cluster
  (``dask scheduler`` / ``dask worker`` on each machine, ``dask-jobqueue`` under SLURM, or a
  ``LocalCluster``; see :func:`dask_client` and ``docs/CLUSTER.md``);
* **inline** (``processes=0``): one job after the other in this process, for debugging and for
  callers that are themselves workers.

Why the local pool stays the default (and the only engine without Dask installed) instead of
Dask's ``LocalCluster`` becoming the one local engine: (1) the library's dependencies stay
drake, numpy, scipy and threadpoolctl; ``dask[distributed]`` adds about fifteen packages
(tornado, msgpack, psutil, cloudpickle, toolz, zict, tblib, ...) that a one-machine user does
not need, so it is the optional extra ``[cluster]``; (2) the pool opens no socket (a
``LocalCluster`` listens on TCP ports of 127.0.0.1, which some sandboxes and login nodes
forbid) and needs no scheduler process or event loop; (3) on one machine it is not slower:
its overhead per job is smaller than a ``LocalCluster``'s and its start-up per batch about the
same, both negligible for real jobs (``bench/bench_batch.py``, ``bench/README.md``). What Dask adds is reach beyond one machine, and there a
campaign passes ``client=``. Both engines run the same ``_run_job``, and a test checks that
their results are equal, job for job.

Design:

* Processes are started with the ``spawn`` start method (``forkserver`` on request), never
  ``fork``: a forked pydrake (or any multithreaded library) is not safe. Each worker process
  is its own interpreter: diagrams, simulators and contexts are built inside it (``setup``,
  once per process, then reused by every job that process runs) and never pickled. On Dask
  the same holds per worker: ``setup`` travels (with its picklable ``setup_args``) in a
  ``WorkerPlugin`` that builds the state on every worker when the batch starts and on every
  worker that joins or is restarted later; a worker with several threads builds one more
  state for each job that runs while the others are in use, so no state is ever shared by
  two running jobs. The plugin is removed (and the states freed) when the batch ends.
* Job specs, ``setup_args`` and return values must be picklable; ``fn`` and ``setup`` must
  be importable module-level functions (with ``spawn``, ``__main__`` functions work only when
  the main module is importable without side effects, i.e. guarded by
  ``if __name__ == "__main__"``; Dask workers on other machines must be able to import them,
  i.e. have the same checkout or package installed).
* Every job gets a deterministic seed, ``job_seed(seed, index)``, a function of the batch seed
  and the job's index only: the results do not depend on the engine, the number of workers or
  on which worker ran which job.
* An exception in a job is captured (type, message, traceback) and reported in that job's
  :class:`JobResult`; the other jobs go on. A worker process that dies (a crash in C++, an
  ``os._exit``) breaks the local process pool: the jobs that had not finished are run again
  in a new pool, and a job that was pending in two broken pools is then run alone, so that the
  job that kills its process is identified and reported as failed instead of crashing the
  batch. On Dask the nanny restarts the dead worker and the scheduler runs its job again; a
  job that was running on ``allowed_failures + 1`` workers that died is failed by the
  scheduler with ``KilledWorker`` and reported as a failed job. The clusters of
  :func:`dask_client` use ``allowed_failures = 1`` (a job that kills its worker twice is
  failed) and ``worker-saturation = 1.0`` (a worker holds only the job it runs, so a death
  counts against that job alone): :data:`DASK_SCHEDULER_CONFIG`, which a scheduler started by
  hand should use too (``docs/CLUSTER.md``).
* Results come back in the order of the specs, whatever order they finished in.
* Progress: a one-line text bar on stderr (redrawn in place on a terminal, a line every 10%
  otherwise), or a callable ``progress(done, total, failed)``.
* BLAS: every worker is limited to ``blas_threads`` threads (default 1; threadpoolctl), so two
  processes on two cores do not oversubscribe them.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import dataclasses
import hashlib
import multiprocessing
import os
import re
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from threadpoolctl import threadpool_limits

__all__ = [
    "DASK_SCHEDULER_CONFIG",
    "START_METHODS",
    "BatchResult",
    "JobResult",
    "dask_client",
    "default_processes",
    "job_seed",
    "run_batch",
    "worker_state",
]

#: Start methods allowed for the worker processes (``fork`` is not: see the module docstring).
START_METHODS = ("spawn", "forkserver")

#: The Dask scheduler settings of the clusters :func:`dask_client` starts (and the ones to give
#: a scheduler started by hand, see ``docs/CLUSTER.md``): a job whose worker died while running
#: it is run again once, and failed (``KilledWorker``) if its second worker dies too; each
#: worker thread holds only the job it runs, so a worker's death is charged to that job alone.
DASK_SCHEDULER_CONFIG = {
    "distributed.scheduler.allowed-failures": 1,
    "distributed.scheduler.worker-saturation": 1.0,
}

#: How to get Dask (the ``[cluster]`` extra of pyproject.toml).
_DASK_HINT = ('install the [cluster] extra: pip install "drake_dmp[cluster]" '
              '(in a checkout: pip install -e ".[cluster]")')

_WORKER_STATE: Any = None  # a local pool worker's state (one job at a time per process)
_BLAS_LIMITS = None  # keeps threadpoolctl's limits object alive in a worker
_NO_STATE = object()
_THREAD = threading.local()  # .state: the state of the job running in this thread (inline, Dask)


def job_seed(seed: int, index: int) -> int:
    """The seed of job ``index`` of a batch with seed ``seed``: a 63-bit integer, a fixed
    function of the two (BLAKE2b of their decimal text), so ``numpy.random.default_rng``
    streams of different jobs are independent and reproducible."""
    if isinstance(seed, bool) or int(seed) != seed or isinstance(index, bool) or int(index) != index:
        raise ValueError(f"job_seed: seed and index must be integers, got {seed!r}, {index!r}")
    digest = hashlib.blake2b(f"drake_dmp.batch:{int(seed)}:{int(index)}".encode(),
                             digest_size=8).digest()
    return int.from_bytes(digest, "little") >> 1


def worker_state() -> Any:
    """What ``setup(*setup_args)`` returned in this worker (None without ``setup``): in a job,
    the state built for the job's worker process (local pool), for this batch on this Dask
    worker, or in this process (``processes=0``)."""
    state = getattr(_THREAD, "state", _NO_STATE)
    return _WORKER_STATE if state is _NO_STATE else state


def default_processes() -> int:
    """The number of CPUs this process may use (``os.sched_getaffinity``), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclasses.dataclass
class JobResult:
    """The outcome of one job.

    Attributes:
        index: position of the job's spec in the batch.
        seed: the job's seed (:func:`job_seed`).
        ok: True if ``fn`` returned; False if it raised or its process died.
        value: what ``fn`` returned (None if not ok).
        error: ``"ExceptionType: message"`` if not ok, else None.
        traceback: the formatted traceback (or a note on the dead process) if not ok.
        seconds: wall time of the job in its worker (NaN if its process died).
        pid: the process that ran it (None if its process died).
        worker: the Dask worker's address that ran it (None on the local engines and if its
            worker died).
    """

    index: int
    seed: int
    ok: bool
    value: Any = None
    error: str | None = None
    traceback: str | None = None
    seconds: float = float("nan")
    pid: int | None = None
    worker: str | None = None


@dataclasses.dataclass
class BatchResult:
    """All :class:`JobResult` in the order of the specs, and the batch's wall time.

    ``processes`` is the number of worker processes (local pool), 0 (inline) or the number of
    Dask workers when the batch started; ``engine`` is "local", "inline" or "dask".
    """

    results: list
    seconds: float
    processes: int
    seed: int
    engine: str = "local"

    def __len__(self) -> int:
        return len(self.results)

    def __iter__(self):
        return iter(self.results)

    def __getitem__(self, index) -> JobResult:
        return self.results[index]

    @property
    def values(self) -> list:
        """``fn``'s return value per job (None for a failed job)."""
        return [r.value if r.ok else None for r in self.results]

    @property
    def failures(self) -> list:
        return [r for r in self.results if not r.ok]

    @property
    def n_ok(self) -> int:
        return sum(r.ok for r in self.results)

    def error_summary(self, *, max_jobs: int = 10) -> str:
        """A few lines naming every failed job and its error ('' if none failed)."""
        failed = self.failures
        if not failed:
            return ""
        lines = [f"{len(failed)} of {len(self.results)} jobs failed:"]
        for r in failed[:max_jobs]:
            lines.append(f"  job {r.index} (seed {r.seed}): {r.error}")
        if len(failed) > max_jobs:
            lines.append(f"  ... and {len(failed) - max_jobs} more")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Worker side.


def _initialize_worker(setup, setup_args, blas_threads):
    global _WORKER_STATE, _BLAS_LIMITS
    if blas_threads is not None:
        _BLAS_LIMITS = threadpool_limits(limits=int(blas_threads))
    _WORKER_STATE = None if setup is None else setup(*setup_args)


def _run_job(fn, index, spec, seed) -> JobResult:
    start = time.perf_counter()
    try:
        value = fn(spec, seed)
    except Exception as err:  # noqa: BLE001 - every job error is captured and reported
        return JobResult(index=index, seed=seed, ok=False,
                         error=f"{type(err).__name__}: {err}",
                         traceback=traceback.format_exc(),
                         seconds=time.perf_counter() - start, pid=os.getpid())
    return JobResult(index=index, seed=seed, ok=True, value=value,
                     seconds=time.perf_counter() - start, pid=os.getpid())


# ---------------------------------------------------------------------------------------------
# Dask worker side. The plugin class subclasses distributed's WorkerPlugin, so it is created on
# first use (module __getattr__, PEP 562): importing this module never imports distributed,
# and the class still pickles by reference (``drake_dmp.batch._DaskSetupPlugin``).


def _import_distributed():
    try:
        import distributed  # optional: the cluster extra
    except ImportError as err:
        raise ImportError(f"drake_dmp.batch: running on Dask needs dask.distributed, which is "
                          f"not installed ({err}); {_DASK_HINT}") from err
    return distributed


def _make_dask_plugin_class():
    from distributed.diagnostics.plugin import WorkerPlugin  # optional: the cluster extra

    class _DaskSetupPlugin(WorkerPlugin):
        """Builds ``setup(*setup_args)`` on a Dask worker for the jobs of one batch.

        One state is built when the plugin is set up on the worker (when the batch starts, or
        when the worker joins or is restarted later), off the worker's event loop; a job takes
        a free state and gives it back when it ends, and a job that finds none free (a worker
        with several threads) builds one more. An error of ``setup`` is kept and reported by
        every job that needs the state, with its traceback.
        """

        def __init__(self, setup, setup_args, blas_threads):
            self.setup_fn, self.setup_args, self.blas_threads = setup, tuple(setup_args), blas_threads

        async def setup(self, worker):
            self._lock = threading.Lock()
            self._free, self._setup_error, self._blas_limits = [], None, None
            if self.blas_threads is not None:
                self._blas_limits = threadpool_limits(limits=int(self.blas_threads))
            try:
                state = await asyncio.get_running_loop().run_in_executor(None, self._build)
            except Exception as err:  # noqa: BLE001 - reported by every job of the batch
                self._setup_error = (f"{type(err).__name__}: {err} (in setup "
                                     f"{getattr(self.setup_fn, '__name__', self.setup_fn)!r} "
                                     f"on Dask worker {worker.address})", traceback.format_exc())
                return
            self._free.append(state)

        def teardown(self, worker):
            self._free.clear()
            if self._blas_limits is not None:
                self._blas_limits.restore_original_limits()

        def _build(self):
            return None if self.setup_fn is None else self.setup_fn(*self.setup_args)

        def acquire(self):
            """A state no running job uses (built now if there is none); raises
            :class:`_SetupFailed` (the error and its traceback) if setup failed here."""
            if self._setup_error is not None:
                raise _SetupFailed(*self._setup_error)
            with self._lock:
                if self._free:
                    return self._free.pop()
            return self._build()

        def release(self, state):
            with self._lock:
                self._free.append(state)

    _DaskSetupPlugin.__module__ = __name__
    _DaskSetupPlugin.__qualname__ = "_DaskSetupPlugin"
    return _DaskSetupPlugin


class _SetupFailed(Exception):
    def __init__(self, error: str, trace: str):
        super().__init__(error)
        self.error, self.trace = error, trace


def _dask_plugin_class():
    cls = globals().get("_DaskSetupPlugin")
    if cls is None:
        cls = globals()["_DaskSetupPlugin"] = _make_dask_plugin_class()
    return cls


def __getattr__(name):
    if name == "_DaskSetupPlugin":  # unpickling a plugin on a worker
        return _dask_plugin_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclasses.dataclass
class _DaskJob:
    """One job's arguments in one opaque object, so that Dask never reads a spec as a task or a
    key of its graph."""

    fn: Callable
    index: int
    spec: Any
    seed: int
    plugin: str


def _dask_job(job: _DaskJob) -> JobResult:
    """Runs on a Dask worker: ``fn(spec, seed)`` with :func:`worker_state` returning the
    state of the batch's plugin on this worker."""
    from distributed import get_worker  # optional: the cluster extra
    worker = get_worker()
    plugin = worker.plugins.get(job.plugin)
    try:
        if plugin is None:
            raise _SetupFailed(f"RuntimeError: Dask worker {worker.address} has no plugin "
                               f"{job.plugin!r} (the batch's setup was not installed there)", "")
        state = plugin.acquire()
    except Exception as err:  # noqa: BLE001 - a setup error is this job's error
        error, trace = ((err.error, err.trace) if isinstance(err, _SetupFailed) else
                        (f"{type(err).__name__}: {err} (in setup on Dask worker "
                         f"{worker.address})", traceback.format_exc()))
        return JobResult(index=job.index, seed=job.seed, ok=False, error=error, traceback=trace,
                         pid=os.getpid(), worker=worker.address)
    previous = getattr(_THREAD, "state", _NO_STATE)
    _THREAD.state = state
    try:
        result = _run_job(job.fn, job.index, job.spec, job.seed)
    finally:
        _THREAD.state = previous
        plugin.release(state)
    result.worker = worker.address
    return result


# ---------------------------------------------------------------------------------------------
# Progress.


class _Progress:
    def __init__(self, total, progress, label, stream):
        self.total, self.label = total, label
        self.callback = progress if callable(progress) else None
        self.enabled = bool(progress) and self.callback is None and total > 0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()
        self.last_decile = -1

    def update(self, done, failed):
        if self.callback is not None:
            self.callback(done, self.total, failed)
            return
        if not self.enabled:
            return
        decile = (10 * done) // self.total
        if not self.tty and decile == self.last_decile and done != self.total:
            return
        self.last_decile = decile
        width = 30
        filled = (width * done) // self.total
        elapsed = time.perf_counter() - self.start
        eta = elapsed / done * (self.total - done) if done else float("nan")
        text = (f"{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{self.total}"
                f"{f', {failed} failed' if failed else ''}, {elapsed:.0f} s"
                + (f", ETA {eta:.0f} s" if done and done < self.total else ""))
        if self.tty:
            self.stream.write("\r" + text + ("\n" if done == self.total else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


# ---------------------------------------------------------------------------------------------
# Driver.


def run_batch(fn: Callable[[Any, int], Any], specs: Sequence, *, seed: int = 0,
              processes: int | None = None, start_method: str = "spawn",
              setup: Callable | None = None, setup_args: tuple = (),
              blas_threads: int | None = 1, progress: bool | Callable = True,
              label: str = "batch", stream=None, client=None) -> BatchResult:
    """Runs ``fn(spec, job_seed(seed, i))`` for every ``specs[i]``; results in spec order.

    Args:
        fn: a picklable (module-level) function of (spec, seed) returning a picklable value.
        specs: the job specs (picklable).
        seed: the batch seed; job i gets :func:`job_seed` (seed, i).
        processes: local pool worker processes (default: the usable CPUs, at most the number
            of jobs); 0 runs the jobs in this process, one after the other. Unused with
            ``client`` (the cluster's workers run the jobs; a config's ``processes`` may
            still be passed through).
        start_method: "spawn" (default) or "forkserver" (local pool only).
        setup, setup_args: ``setup(*setup_args)`` runs once in every worker process before
            its first job (e.g. builds a diagram); :func:`worker_state` returns its result.
            With ``processes=0`` it runs once in this process; with ``client`` once on every
            Dask worker (one more per extra thread that runs a job concurrently).
        blas_threads: BLAS threads per worker (None leaves them alone).
        progress: True for the text bar on stderr (or ``stream``), False for none, or a
            callable ``progress(done, total, failed)``.
        label: the bar's label.
        client: a ``dask.distributed.Client``: run the jobs on its cluster's workers instead
            of the local pool (see :func:`dask_client`).

    Returns:
        A :class:`BatchResult`. Failed jobs are in it (``ok`` False), never raised; on Dask a
        job whose workers died ``allowed_failures + 1`` times has the error ``KilledWorker``.

    Raises:
        ValueError: bad arguments (before any job runs).
        ImportError: ``client`` given but dask.distributed is not installed.
    """
    if not callable(fn):
        raise ValueError(f"run_batch: fn must be callable, got {type(fn).__name__}")
    if setup is not None and not callable(setup):
        raise ValueError(f"run_batch: setup must be callable, got {type(setup).__name__}")
    if start_method not in START_METHODS:
        raise ValueError(f"run_batch: start_method must be one of {START_METHODS}, "
                         f"got {start_method!r}")
    specs = list(specs)
    n = len(specs)
    if processes is not None and (isinstance(processes, bool) or int(processes) != processes
                                  or processes < 0):
        raise ValueError(f"run_batch: processes must be an integer >= 0, got {processes!r}")
    if client is not None:
        return _run_on_dask(client, fn, specs, seed=seed, setup=setup, setup_args=setup_args,
                            blas_threads=blas_threads, bar=_Progress(n, progress, label, stream),
                            label=label)
    if processes is None:
        processes = min(default_processes(), max(1, n))
    processes = int(processes)
    seeds = [job_seed(seed, i) for i in range(n)]
    bar = _Progress(n, progress, label, stream)
    start = time.perf_counter()
    results: list = [None] * n
    if n == 0:
        return BatchResult(results=[], seconds=0.0, processes=processes, seed=seed)

    if processes == 0:
        previous = getattr(_THREAD, "state", _NO_STATE)
        try:
            _THREAD.state = None if setup is None else setup(*setup_args)
            failed = 0
            for i, spec in enumerate(specs):
                results[i] = _run_job(fn, i, spec, seeds[i])
                failed += not results[i].ok
                bar.update(i + 1, failed)
        finally:
            _THREAD.state = previous
        return BatchResult(results=results, seconds=time.perf_counter() - start,
                           processes=0, seed=seed, engine="inline")

    context = multiprocessing.get_context(start_method)
    breaks = [0] * n  # how many broken pools each job was pending in
    done = failed = 0

    def new_pool(workers):
        return concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_initialize_worker,
            initargs=(setup, tuple(setup_args), blas_threads))

    def run_pool(indices, workers):
        """Runs ``indices`` in one pool; returns the indices left unfinished by a break."""
        nonlocal done, failed
        pool = new_pool(workers)
        try:
            futures = {pool.submit(_run_job, fn, i, specs[i], seeds[i]): i for i in indices}
            unfinished = set(indices)
            try:
                for future in concurrent.futures.as_completed(futures):
                    i = futures[future]
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        raise
                    except Exception as err:  # noqa: BLE001 - e.g. an unpicklable return value
                        result = JobResult(index=i, seed=seeds[i], ok=False,
                                           error=f"{type(err).__name__}: {err}",
                                           traceback=traceback.format_exc())
                    results[i] = result
                    unfinished.discard(i)
                    done += 1
                    failed += not result.ok
                    bar.update(done, failed)
            except BrokenProcessPool:
                for i in unfinished:
                    breaks[i] += 1
                return sorted(unfinished)
            return []
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    pending = list(range(n))
    while pending:
        suspects = [i for i in pending if breaks[i] >= 2]
        others = [i for i in pending if breaks[i] < 2]
        left = []
        if others:
            left += run_pool(others, min(processes, len(others)))
        for i in suspects:
            # Pending in two broken pools: run it alone. If its process dies again, it is
            # the job that kills its process.
            if run_pool([i], 1):
                results[i] = JobResult(
                    index=i, seed=seeds[i], ok=False,
                    error="BrokenProcessPool: the worker process running this job died",
                    traceback="the process exited abruptly (a crash, os._exit or a signal) "
                              "while running this job alone")
                done += 1
                failed += 1
                bar.update(done, failed)
        pending = sorted(set(left))
    return BatchResult(results=results, seconds=time.perf_counter() - start,
                       processes=processes, seed=seed, engine="local")


def _run_on_dask(client, fn, specs, *, seed, setup, setup_args, blas_threads, bar,
                 label) -> BatchResult:
    """The Dask engine of :func:`run_batch`: one plugin for the batch (the setup on every
    worker), one task per spec, results gathered as they finish and put in spec order."""
    distributed = _import_distributed()
    if not isinstance(client, distributed.Client):
        raise ValueError(f"run_batch: client must be a dask.distributed.Client, got "
                         f"{type(client).__name__}")
    if client.status != "running":
        raise ValueError(f"run_batch: the Dask client is {client.status!r}, not running")
    from distributed.scheduler import KilledWorker  # optional: the cluster extra

    n = len(specs)
    seeds = [job_seed(seed, i) for i in range(n)]
    start = time.perf_counter()
    workers = len(client.scheduler_info().get("workers", {}))
    if n == 0:
        return BatchResult(results=[], seconds=0.0, processes=workers, seed=seed, engine="dask")
    name = f"drake_dmp.batch-{re.sub(r'[^A-Za-z0-9_.]+', '_', label)}-{uuid.uuid4().hex[:12]}"
    client.register_plugin(_dask_plugin_class()(setup, setup_args, blas_threads),
                           name=name)
    results: list = [None] * n
    pending: dict = {}  # key -> future of the jobs submitted and not yet finished
    # A batch of more than twice as many jobs as the cluster has threads is queued on the
    # scheduler ("root-ish" tasks: a worker thread gets its next job when it finishes one),
    # so a worker's death counts against the job it ran only. A smaller batch would be sent
    # to the workers at once, a few jobs waiting on each, and a death would count against
    # the waiting ones too: it is submitted one job per thread, the next as one finishes.
    threads = sum(client.nthreads().values())
    window = n if n > 2 * threads else max(1, threads)

    def submit(indices):
        futures = client.map(_dask_job, [_DaskJob(fn, i, specs[i], seeds[i], name)
                                         for i in indices], key=[(name, i) for i in indices])
        pending.update((future.key, future) for future in futures)
        return futures

    try:
        completed = distributed.as_completed(submit(range(window)))
        submitted = window
        done = failed = 0
        for future in completed:
            i = future.key[1]
            pending.pop(future.key, None)
            results[i] = _dask_outcome(future, i, seeds[i], KilledWorker)
            future.release()
            done += 1
            failed += not results[i].ok
            bar.update(done, failed)
            if submitted < n:
                completed.update(submit([submitted]))
                submitted += 1
    finally:
        if pending:
            client.cancel(list(pending.values()))
        with contextlib.suppress(Exception):  # the client may be closing (e.g. Ctrl-C)
            client.unregister_worker_plugin(name)
    return BatchResult(results=results, seconds=time.perf_counter() - start,
                       processes=workers, seed=seed, engine="dask")


def _dask_outcome(future, index, seed, killed_worker_type) -> JobResult:
    """The JobResult of a finished Dask future (the job's own, or a failure of the engine)."""
    if future.status == "finished":
        try:
            return future.result()
        except Exception as err:  # noqa: BLE001 - e.g. a result that does not unpickle here
            return JobResult(index=index, seed=seed, ok=False,
                             error=f"{type(err).__name__}: {err}",
                             traceback=traceback.format_exc())
    if future.status == "cancelled":
        return JobResult(index=index, seed=seed, ok=False,
                         error="CancelledError: the Dask scheduler cancelled this job "
                               "(the cluster was closed or lost)",
                         traceback="the job's future was cancelled before it finished")
    err, tb = future.exception(), future.traceback()
    if isinstance(err, killed_worker_type):
        return JobResult(index=index, seed=seed, ok=False,
                         error=f"KilledWorker: the Dask worker running this job died "
                               f"{err.allowed_failures + 1} times (the job kills its worker: "
                               f"a crash in C++, an os._exit, a signal or the memory limit)",
                         traceback=str(err))
    # Not the job's own exception (run_batch's wrapper captures those): e.g. a return value
    # that does not pickle on the worker.
    return JobResult(index=index, seed=seed, ok=False, error=f"{type(err).__name__}: {err}",
                     traceback="".join(traceback.format_exception(type(err), err, tb)))


# ---------------------------------------------------------------------------------------------
# Clients.

_ADDRESS = re.compile(r"(?:(?P<scheme>[a-z][a-z0-9+.-]*)://)?(?P<host>\[[0-9a-fA-F:.]+\]|"
                      r"[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})")
_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


@contextlib.contextmanager
def dask_client(*, scheduler: str | None = None, workers: int | None = None):
    """A ``dask.distributed.Client`` for :func:`run_batch` (``client=``), closed on exit.

    Give exactly one of:

    Args:
        scheduler: the address of a running Dask scheduler (``dask scheduler`` prints it),
            e.g. ``"tcp://head-node:8786"`` (the scheme defaults to tcp). Only the client is
            closed on exit; the cluster stays up.
        workers: start a ``LocalCluster`` of this many worker processes on this machine (one
            thread each, listening on 127.0.0.1 only, no dashboard, the scheduler settings of
            :data:`DASK_SCHEDULER_CONFIG`); it is closed on exit.

    Raises:
        ValueError: both or neither given, or a malformed address or worker count.
        ImportError: dask.distributed is not installed (the ``[cluster]`` extra).
        OSError: no scheduler answers at ``scheduler``.
    """
    if (scheduler is None) == (workers is None):
        raise ValueError(f"dask_client: give exactly one of scheduler (the address of a running "
                         f"Dask scheduler) or workers (the size of a local cluster); got "
                         f"scheduler={scheduler!r}, workers={workers!r}")
    if scheduler is not None:
        match = _ADDRESS.fullmatch(scheduler) if isinstance(scheduler, str) else None
        if (match is None or (match["scheme"] or "tcp") not in _SCHEMES
                or not 1 <= int(match["port"]) <= 65535):
            raise ValueError(f"dask_client: scheduler must be an address such as "
                             f"'tcp://host:8786' (scheme one of {_SCHEMES}, port 1-65535), "
                             f"got {scheduler!r}")
    elif isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"dask_client: workers must be an integer >= 1, got {workers!r}")
    distributed = _import_distributed()
    import dask  # optional: the cluster extra

    if scheduler is not None:
        try:
            client = distributed.Client(scheduler)
        except (OSError, TimeoutError) as err:
            raise OSError(f"dask_client: no Dask scheduler answers at {scheduler!r} ({err}); "
                          f"start one with `dask scheduler` and give the address it prints"
                          ) from err
        try:
            yield client
        finally:
            client.close()
        return
    with dask.config.set(DASK_SCHEDULER_CONFIG):
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, host="127.0.0.1",
                                           dashboard_address=None)
    try:
        client = distributed.Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()
