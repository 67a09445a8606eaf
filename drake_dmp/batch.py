"""Run many independent jobs (e.g. randomized scenario runs) across the cores of the machine.

::

    from drake_dmp.batch import run_batch, worker_state

    def simulate(spec, seed):                 # a module-level function (pickled by reference)
        diagram = worker_state()              # what ``setup`` built once in this process
        return {"ok": ..., "error_m": ...}    # anything picklable

    result = run_batch(simulate, specs, seed=7, processes=2, setup=build_diagram,
                       setup_args=(config,))
    result.values        # one entry per spec, in the order of ``specs`` (None where it failed)
    result.failures      # the JobResults that raised, with the error and its traceback

Design:

* Processes are started with the ``spawn`` start method (``forkserver`` on request), never
  ``fork``: a forked pydrake (or any multithreaded library) is not safe. Each worker process
  is its own interpreter: diagrams, simulators and contexts are built inside it (``setup``,
  once per process, then reused by every job that process runs) and never pickled.
* Job specs, ``setup_args`` and return values must be picklable; ``fn`` and ``setup`` must
  be importable module-level functions (with ``spawn``, ``__main__`` functions work only when
  the main module is importable without side effects, i.e. guarded by
  ``if __name__ == "__main__"``).
* Every job gets a deterministic seed, ``job_seed(seed, index)``, a function of the batch seed
  and the job's index only: the results do not depend on the number of processes or on which
  process ran which job.
* An exception in a job is captured (type, message, traceback) and reported in that job's
  :class:`JobResult`; the other jobs go on. A worker process that dies (a crash in C++, an
  ``os._exit``) breaks the process pool: the jobs that had not finished are run again in a new
  pool, and a job that was pending in two broken pools is then run alone, so that the job that
  kills its process is identified and reported as failed instead of crashing the batch.
* Results come back in the order of the specs, whatever order they finished in.
* Progress: a one-line text bar on stderr (redrawn in place on a terminal, a line every 10%
  otherwise), or a callable ``progress(done, total, failed)``.
* BLAS: every worker is limited to ``blas_threads`` threads (default 1; threadpoolctl), so two
  processes on two cores do not oversubscribe them.

``processes=0`` runs the jobs one after the other in this process (same seeds, same error
capture), for debugging and for callers that are themselves workers.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any

__all__ = [
    "START_METHODS",
    "BatchResult",
    "JobResult",
    "default_processes",
    "job_seed",
    "run_batch",
    "worker_state",
]

#: Start methods allowed for the worker processes (``fork`` is not: see the module docstring).
START_METHODS = ("spawn", "forkserver")

_WORKER_STATE: Any = None
_BLAS_LIMITS = None  # keeps threadpoolctl's limits object alive in a worker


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
    """What ``setup(*setup_args)`` returned in this process (None without ``setup``)."""
    return _WORKER_STATE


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
    """

    index: int
    seed: int
    ok: bool
    value: Any = None
    error: str | None = None
    traceback: str | None = None
    seconds: float = float("nan")
    pid: int | None = None


@dataclasses.dataclass
class BatchResult:
    """All :class:`JobResult` in the order of the specs, and the batch's wall time."""

    results: list
    seconds: float
    processes: int
    seed: int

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
        from threadpoolctl import threadpool_limits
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
              label: str = "batch", stream=None) -> BatchResult:
    """Runs ``fn(spec, job_seed(seed, i))`` for every ``specs[i]``; results in spec order.

    Args:
        fn: a picklable (module-level) function of (spec, seed) returning a picklable value.
        specs: the job specs (picklable).
        seed: the batch seed; job i gets :func:`job_seed` (seed, i).
        processes: worker processes (default: the usable CPUs, at most the number of jobs);
            0 runs the jobs in this process, one after the other.
        start_method: "spawn" (default) or "forkserver".
        setup, setup_args: ``setup(*setup_args)`` runs once in every worker process before
            its first job (e.g. builds a diagram); :func:`worker_state` returns its result.
            With ``processes=0`` it runs once in this process.
        blas_threads: BLAS threads per worker (None leaves them alone).
        progress: True for the text bar on stderr (or ``stream``), False for none, or a
            callable ``progress(done, total, failed)``.
        label: the bar's label.

    Returns:
        A :class:`BatchResult`. Failed jobs are in it (``ok`` False), never raised.

    Raises:
        ValueError: bad arguments (before any job runs).
    """
    global _WORKER_STATE
    if not callable(fn):
        raise ValueError(f"run_batch: fn must be callable, got {type(fn).__name__}")
    if setup is not None and not callable(setup):
        raise ValueError(f"run_batch: setup must be callable, got {type(setup).__name__}")
    if start_method not in START_METHODS:
        raise ValueError(f"run_batch: start_method must be one of {START_METHODS}, "
                         f"got {start_method!r}")
    specs = list(specs)
    n = len(specs)
    if processes is None:
        processes = min(default_processes(), max(1, n))
    if isinstance(processes, bool) or int(processes) != processes or processes < 0:
        raise ValueError(f"run_batch: processes must be an integer >= 0, got {processes!r}")
    processes = int(processes)
    seeds = [job_seed(seed, i) for i in range(n)]
    bar = _Progress(n, progress, label, stream)
    start = time.perf_counter()
    results: list = [None] * n
    if n == 0:
        return BatchResult(results=[], seconds=0.0, processes=processes, seed=seed)

    if processes == 0:
        previous = _WORKER_STATE
        try:
            _WORKER_STATE = None if setup is None else setup(*setup_args)
            failed = 0
            for i, spec in enumerate(specs):
                results[i] = _run_job(fn, i, spec, seeds[i])
                failed += not results[i].ok
                bar.update(i + 1, failed)
        finally:
            _WORKER_STATE = previous
        return BatchResult(results=results, seconds=time.perf_counter() - start,
                           processes=0, seed=seed)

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
                       processes=processes, seed=seed)
