"""drake_dmp.batch: ordered results, deterministic seeds, captured errors, dead workers.

The job functions are module-level so that spawned workers can import them.
"""

import io
import os
import time

import pytest

from drake_dmp.batch import BatchResult, job_seed, run_batch, worker_state


def square(spec, seed):
    # Later jobs finish first, so completion order differs from spec order.
    time.sleep(0.02 * (5 - spec) if 0 <= spec < 5 else 0.0)
    return {"spec": spec, "square": spec * spec, "seed": seed, "pid": os.getpid()}


def fail_on_three(spec, seed):
    if spec == 3:
        raise RuntimeError(f"job {spec} is broken")
    return spec


def die_on_two(spec, seed):
    if spec == 2:
        os._exit(3)  # the worker process dies without a Python exception
    return spec + 100


def make_state(offset):
    return {"offset": offset, "pid": os.getpid()}


def with_state(spec, seed):
    state = worker_state()
    return spec + state["offset"], state["pid"]


def unpicklable_result(spec, seed):
    return (lambda: spec) if spec == 1 else spec


def test_job_seed_is_deterministic_and_distinct():
    seeds = [job_seed(7, i) for i in range(100)]
    assert seeds == [job_seed(7, i) for i in range(100)]
    assert len(set(seeds)) == 100
    assert all(0 <= s < 2 ** 63 for s in seeds)
    assert job_seed(8, 0) != job_seed(7, 0)
    with pytest.raises(ValueError, match="integers"):
        job_seed(1.5, 0)


def test_results_are_ordered_and_seeds_do_not_depend_on_the_process_count():
    specs = list(range(8))
    stream = io.StringIO()
    parallel = run_batch(square, specs, seed=11, processes=2, stream=stream, label="squares")
    serial = run_batch(square, specs, seed=11, processes=0, progress=False)
    assert isinstance(parallel, BatchResult) and len(parallel) == 8 and parallel.n_ok == 8
    assert (parallel.engine, parallel.processes, serial.engine, serial.processes) == \
        ("local", 2, "inline", 0)
    assert all(r.worker is None for r in parallel)  # a Dask worker's address, on Dask only
    assert [r.index for r in parallel] == specs
    assert [v["square"] for v in parallel.values] == [s * s for s in specs]
    assert [v["seed"] for v in parallel.values] == [v["seed"] for v in serial.values] \
        == [job_seed(11, i) for i in specs]
    # Worker processes (at most two; which one ran what depends on their start-up), never
    # this one.
    pids = {v["pid"] for v in parallel.values}
    assert 1 <= len(pids) <= 2 and os.getpid() not in pids
    assert {v["pid"] for v in serial.values} == {os.getpid()}
    # The progress bar went to the given stream (not a terminal: one line per 10 %).
    text = stream.getvalue()
    assert "squares [" in text and "8/8" in text and "\r" not in text
    assert parallel.error_summary() == ""


@pytest.mark.parametrize("processes", [0, 2])
def test_an_exception_is_captured_and_the_other_jobs_run(processes):
    calls = []
    result = run_batch(fail_on_three, range(6), processes=processes,
                       progress=lambda done, total, failed: calls.append((done, total, failed)))
    assert result.n_ok == 5
    assert result.values == [0, 1, 2, None, 4, 5]
    (failure,) = result.failures
    assert failure.index == 3 and not failure.ok
    assert failure.error == "RuntimeError: job 3 is broken"
    assert "fail_on_three" in failure.traceback
    assert calls[-1] == (6, 6, 1) and len(calls) == 6
    assert "job 3" in result.error_summary()


def test_a_dying_worker_is_identified_and_does_not_crash_the_batch():
    result = run_batch(die_on_two, range(5), processes=2, progress=False)
    assert result.values == [100, 101, None, 103, 104]
    (failure,) = result.failures
    assert failure.index == 2 and "died" in failure.error


def test_setup_runs_once_per_worker():
    result = run_batch(with_state, range(6), processes=2, setup=make_state, setup_args=(10,),
                       progress=False)
    assert [v[0] for v in result.values] == list(range(10, 16))
    inline = run_batch(with_state, range(3), processes=0, setup=make_state, setup_args=(1,),
                       progress=False)
    assert [v for v, _ in inline.values] == [1, 2, 3]
    assert worker_state() is None  # restored after the inline batch


def test_unpicklable_return_value_is_a_job_error():
    result = run_batch(unpicklable_result, range(3), processes=1, progress=False)
    assert result.values == [0, None, 2]
    assert "pickle" in result.failures[0].error.lower()


def test_bad_arguments():
    with pytest.raises(ValueError, match="start_method"):
        run_batch(square, [1], start_method="fork")
    with pytest.raises(ValueError, match="processes"):
        run_batch(square, [1], processes=-1)
    with pytest.raises(ValueError, match="callable"):
        run_batch(None, [1])
    assert len(run_batch(square, [], progress=False)) == 0
