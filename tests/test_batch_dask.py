"""drake_dmp.batch on Dask distributed: a LocalCluster of 2 worker processes on 127.0.0.1.

The campaign's jobs are real closed loops: the HOAP-3 right arm (1 ms plant, impedance
controller) driven by a GPR -> DMP chain whose query is drawn from the job's seed, built once
per worker by the setup (``build_loop``) and reset for every job. The same specs run through
the local process pool give the same numbers, bit for bit. One test kills a worker once (the
job is run again and succeeds), one has a job that kills every worker that runs it (reported
as failed with KilledWorker after its second worker died).

The job functions are module-level so that the workers import them (pickled by reference).
"""

import io
import os
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed", reason="dask.distributed is not installed "
                                          "(pip install -e \".[cluster]\")")

import drake_dmp as dd  # noqa: E402
from drake_dmp.batch import (DASK_SCHEDULER_CONFIG, dask_client, job_seed,  # noqa: E402
                             run_batch, worker_state)

# A small MPG of the HOAP-3 right arm: 12 minimum-jerk reaches from the nominal configuration,
# the goal a smooth function of a target in the paper's test box (as in test_builders.py).
LO, HI = np.array([0.10, -0.19, 0.08]), np.array([0.16, -0.07, 0.20])
T_FINAL = 0.4          # s of simulated time per job
CHECK_PERIOD = 0.05    # s between the samples a job returns
_BUILDS = []           # the setups run in this process (one per worker, not per job)


def _goal(u):
    ux, uy, uz = u
    return np.array([-0.2 + 0.4 * uz + 0.1 * ux * uz + 0.1 * np.sin(uy),
                     -0.5 + 0.2 * np.tanh(1.2 * uy) + 0.1 * ux,
                     0.2 * np.sin(0.8 * uy + 0.4 * uz),
                     -1.2 + 0.3 * ux + 0.1 * uy ** 2 - 0.1 * uz ** 2])


def hoap3_mpg():
    from drake_dmp.systems.builders import HOAP3_NOMINAL_POSITIONS
    axes = [np.linspace(-1.0, 1.0, k) for k in (3, 2, 2)]
    u = np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)
    examples = []
    for uu in u:
        duration = 1.0 + 0.15 * uu[0] + 0.1 * uu[1]
        t = np.linspace(0.0, duration, int(round(duration * 500.0)) + 1)
        y, yd, ydd = dd.minimum_jerk(np.asarray(HOAP3_NOMINAL_POSITIONS), _goal(uu),
                                     duration=duration, t=t)
        examples.append(dd.Example(query=LO + (uu + 1.0) * 0.5 * (HI - LO), t=t, y=y, yd=yd,
                                   ydd=ydd))
    return dd.MPG.fit(dd.TrajectoryDatabase(examples), n_basis=10)


def build_loop(mpg):
    """The setup: arm + controller + GPR -> DMP chain (constant query source), a simulator."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.systems.builders import (add_arm_with_impedance_control, add_dmp_chain,
                                            make_simulator)
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="hoap3_right_arm", time_step=0.001)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=0.5 * (LO + HI))
    diagram = builder.Build()
    _BUILDS.append(os.getpid())
    return {"mpg": mpg, "arm": arm, "chain": chain, "simulator": make_simulator(diagram),
            "default_context": diagram.CreateDefaultContext(), "build": len(_BUILDS),
            "pid": os.getpid(), "jobs": 0}


def reach(spec, seed):
    """One job: a random target in the box (from ``seed``), the arm starting at the plan's
    y0; the joints and the DMP's plan every 50 ms for 0.4 s."""
    from drake_dmp.systems.builders import set_arm_state
    state = worker_state()
    state["jobs"] += 1
    arm, chain, simulator = state["arm"], state["chain"], state["simulator"]
    context = simulator.get_mutable_context()
    context.SetTimeStateAndParametersFrom(state["default_context"])
    query = LO + np.random.default_rng(seed).uniform(size=3) * (HI - LO)
    source_context = chain.query_source.GetMyMutableContextFromRoot(context)
    chain.query_source.get_mutable_source_value(source_context).SetFromVector(query)
    set_arm_state(arm, context, q=state["mpg"].query(query).y0)
    simulator.Initialize()
    plant_context = arm.plant.GetMyContextFromRoot(context)
    dmp_context = chain.dmp.GetMyContextFromRoot(context)
    q, q_desired = [], []
    for t in np.arange(CHECK_PERIOD, T_FINAL + 1e-9, CHECK_PERIOD):
        simulator.AdvanceTo(t)
        q.append(arm.plant.GetPositions(plant_context))
        q_desired.append(chain.dmp.GetOutputPort("y_desired").Eval(dmp_context))
    return {"spec": spec, "query": query, "q": np.array(q), "q_desired": np.array(q_desired),
            "pid": os.getpid(), "build": (state["pid"], state["build"]),
            "job_of_worker": state["jobs"]}


def reach_or_raise(spec, seed):
    if spec == "raise":
        raise RuntimeError("this job's spec asks it to fail")
    return reach(spec, seed)


def exit_once(spec, seed):
    """Kills its worker the first time it runs (a marker file records that), then reaches."""
    marker = spec.get("marker")
    if marker is not None and not os.path.exists(marker):
        Path(marker).write_text(str(os.getpid()))
        os._exit(7)
    return reach(spec["n"], seed)


def always_exit(spec, seed):
    """Kills every worker that runs it (appends the worker's pid to a file first)."""
    if isinstance(spec, str):
        with open(spec, "a") as f:
            f.write(f"{os.getpid()}\n")
        os._exit(9)
    return spec * 10


def failing_setup(mpg):
    raise OSError("no HOAP-3 model here")


NUMBERS = ("query", "q", "q_desired")
#: The metrics of a Sec. 3.3 run that time the run itself (they differ from run to run).
TIMING_METRICS = {"wall_s", "cpu_s", "real_time_factor", "real_time_factor_cpu", "query_us_mean",
                  "query_us_median", "query_us_max", "query_ns", "query_mpg_ns", "query_cpu_ns"}


def assert_same_numbers(a, b):
    for name in NUMBERS:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.fixture(scope="module")
def mpg():
    return hoap3_mpg()


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as client:
        client.wait_for_workers(2, timeout=60)
        yield client


@pytest.fixture(scope="module")
def local_reaches(mpg):
    """The reference: 6 jobs through the local process pool (2 processes)."""
    return run_batch(reach, range(6), seed=5, processes=2, setup=build_loop, setup_args=(mpg,),
                     progress=False)


def test_the_local_cluster_has_the_scheduler_settings(client):
    settings = client.run_on_scheduler(
        lambda dask_scheduler: (dask_scheduler.allowed_failures,
                                dask_scheduler.WORKER_SATURATION))
    assert settings == (DASK_SCHEDULER_CONFIG["distributed.scheduler.allowed-failures"],
                        DASK_SCHEDULER_CONFIG["distributed.scheduler.worker-saturation"]) == (1, 1.0)
    workers = client.scheduler_info()["workers"]
    assert len(workers) == 2 and all(a.startswith("tcp://127.0.0.1:") for a in workers)
    assert all(w["nthreads"] == 1 for w in workers.values())


def test_a_campaign_on_dask_equals_the_local_pool(client, mpg, local_reaches):
    stream = io.StringIO()
    result = run_batch(reach, range(6), seed=5, setup=build_loop, setup_args=(mpg,),
                       client=client, stream=stream, label="hoap3 reaches")
    assert result.engine == "dask" and result.processes == 2
    assert result.n_ok == 6 == local_reaches.n_ok
    assert [r.index for r in result] == list(range(6))
    assert [r.seed for r in result] == [r.seed for r in local_reaches] \
        == [job_seed(5, i) for i in range(6)]
    for dask_value, local_value in zip(result.values, local_reaches.values):
        assert_same_numbers(dask_value, local_value)
    values = result.values
    assert [v["spec"] for v in values] == list(range(6))
    # Real, distinct closed loops: the targets differ, the arm tracks the plan (the test of
    # the builders measures 1.8e-3 rad at most) and moves (the DMP leaves y0).
    assert len({tuple(v["query"]) for v in values}) == 6
    for v in values:
        assert np.abs(v["q"] - v["q_desired"]).max() < 5e-3
        assert np.abs(v["q_desired"][-1] - v["q_desired"][0]).max() > 1e-3
    # Run on the workers (never here), one setup per worker process, reused by its jobs.
    pids = {v["pid"] for v in values}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    assert {v["build"] for v in values} == {(pid, 1) for pid in pids}
    for pid in pids:
        counts = sorted(v["job_of_worker"] for v in values if v["pid"] == pid)
        assert counts == list(range(1, len(counts) + 1))
    assert {r.worker for r in result} <= set(client.scheduler_info()["workers"])
    # The progress bar (not a terminal: a line every 10 %), as on the local pool.
    text = stream.getvalue()
    assert "hoap3 reaches [" in text and "6/6" in text and "\r" not in text
    # The batch's plugin is gone from the workers when the batch is over.
    plugins = client.run(lambda dask_worker: sorted(dask_worker.plugins))
    assert not any("drake_dmp.batch" in name for names in plugins.values() for name in names)


def test_a_job_that_raises_is_reported_with_its_traceback(client, mpg, local_reaches):
    specs = [0, 1, "raise", 3]
    calls = []
    result = run_batch(reach_or_raise, specs, seed=5, setup=build_loop, setup_args=(mpg,),
                       client=client,
                       progress=lambda done, total, failed: calls.append((done, total, failed)))
    assert result.n_ok == 3
    (failure,) = result.failures
    assert failure.index == 2 and failure.value is None
    assert failure.error == "RuntimeError: this job's spec asks it to fail"
    assert "reach_or_raise" in failure.traceback and "Traceback" in failure.traceback
    assert failure.worker in client.scheduler_info()["workers"]
    for i in (0, 1, 3):
        assert_same_numbers(result.values[i], local_reaches.values[i])
    assert calls[-1] == (4, 4, 1) and len(calls) == 4
    assert "job 2" in result.error_summary()


def test_a_setup_error_is_every_jobs_error(client, mpg):
    result = run_batch(reach, range(3), setup=failing_setup, setup_args=(mpg,), client=client,
                       progress=False)
    assert result.n_ok == 0 and len(result.failures) == 3
    for failure in result.failures:
        assert failure.error.startswith("OSError: no HOAP-3 model here (in setup 'failing_setup'")
        assert "failing_setup" in failure.traceback


def test_a_worker_killed_mid_campaign_is_replaced_and_its_job_run_again(client, mpg,
                                                                          local_reaches,
                                                                          tmp_path):
    marker = tmp_path / "died"
    specs = [{"n": n, "marker": str(marker) if n == 2 else None} for n in range(6)]
    result = run_batch(exit_once, specs, seed=5, setup=build_loop, setup_args=(mpg,),
                       client=client, progress=False)
    assert marker.exists(), "job 2 did not kill its worker"
    dead_pid = int(marker.read_text())
    assert result.n_ok == 6, result.error_summary()
    for dask_value, local_value in zip(result.values, local_reaches.values):
        assert_same_numbers(dask_value, local_value)
    # Job 2 was run again on another (or the restarted) worker process, after its setup.
    assert result[2].pid != dead_pid
    client.wait_for_workers(2, timeout=60)


def test_a_job_that_kills_every_worker_is_reported_failed_not_lost(client, tmp_path):
    # 4 jobs on 2 workers: submitted one per worker thread (a batch of more than twice the
    # threads is queued on the scheduler instead: the tests above).
    deaths = tmp_path / "deaths"
    specs = [0, str(deaths), 2, 3]
    result = run_batch(always_exit, specs, client=client, progress=False)
    assert result.values == [0, None, 20, 30]
    (failure,) = result.failures
    assert failure.index == 1 and failure.error.startswith("KilledWorker: ")
    assert "died 2 times" in failure.error
    # It ran on two workers, both died: allowed_failures = 1.
    pids = deaths.read_text().split()
    assert len(pids) == 2 and len(set(pids)) == 2
    client.wait_for_workers(2, timeout=60)


def test_bad_arguments_and_a_missing_dask(client, monkeypatch):
    # A config's local pool size may be passed along; the cluster's workers run the jobs.
    on_dask = run_batch(always_exit, [1, 2, 3], processes=1, client=client, progress=False)
    assert on_dask.engine == "dask" and on_dask.values == [10, 20, 30]
    assert len({r.worker for r in on_dask}) >= 1 and all(r.worker for r in on_dask)
    with pytest.raises(ValueError, match="processes must be an integer >= 0"):
        run_batch(always_exit, [1], processes=-1, client=client)
    with pytest.raises(ValueError, match="must be a dask.distributed.Client"):
        run_batch(always_exit, [1], client="tcp://127.0.0.1:8786")
    empty = run_batch(always_exit, [], client=client)
    assert len(empty) == 0 and empty.engine == "dask"
    for kwargs in ({}, {"scheduler": "tcp://127.0.0.1:8786", "workers": 2}):
        with pytest.raises(ValueError, match="exactly one of scheduler"):
            with dask_client(**kwargs):
                pass
    for address in ("127.0.0.1", "http://127.0.0.1:8786", "tcp://127.0.0.1:99999", "", 8786):
        with pytest.raises(ValueError, match="scheduler must be an address"):
            with dask_client(scheduler=address):
                pass
    for workers in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers must be an integer >= 1"):
            with dask_client(workers=workers):
                pass
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    with pytest.raises(ImportError, match=r"\[cluster\] extra"):
        with dask_client(workers=1):
            pass
    with pytest.raises(ImportError, match=r"\[cluster\] extra"):
        run_batch(always_exit, [1], client=object())


def test_no_scheduler_at_the_address_is_an_oserror():
    import socket
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    import dask
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        with pytest.raises(OSError, match="no Dask scheduler answers at"):
            with dask_client(scheduler=f"tcp://127.0.0.1:{port}"):
                pass


@pytest.mark.slow
def test_the_3_3_quick_campaign_is_the_same_through_dask_and_the_local_pool(client):
    """The acceptance check of the Dask path: the first campaign runs of the Sec. 3.3 quick config (the
    cross-side run 0, a guided push, under each of the 4 variants, on the grasp station; their
    logs kept), trained once here, through Dask and through the local pool: the same runs
    (RunResult), metric for metric (all but the run's own timings: wall and CPU seconds,
    real-time factors, the GPR query times; the outcome monitor's vector and the cause
    included), log for log, and the same number of GPR queries."""
    from drake_dmp.experiments.iiwa_switching import campaign_specs, load_config, run_jobs, train

    config = load_config()
    training = train(config)
    specs = campaign_specs(config)[:4]
    assert [(s["kind"], s["family"], s["index"], s["keep_logs"]) for s in specs] == [
        ("campaign", "cross_side", 0, True)] * 4
    assert sorted(s["variant"] for s in specs) == sorted(config.campaign.variants)
    local = run_jobs(config, training.model, specs, processes=2, progress=False)
    on_dask = run_jobs(config, training.model, specs, client=client, progress=False)
    assert local.n_ok == on_dask.n_ok == 4, local.error_summary() + on_dask.error_summary()
    assert on_dask.engine == "dask" and local.engine == "local"
    for spec, a, b in zip(specs, local.values, on_dask.values):
        assert a.name == b.name == "cross_side 0" and a.variant == b.variant == spec["variant"]
        np.testing.assert_array_equal(a.p_start, b.p_start)
        assert a.pushes == b.pushes and len(a.pushes) == 3  # up, across, down
        assert a.metrics.keys() == b.metrics.keys()
        timings = {k for k in a.metrics if k in TIMING_METRICS}
        assert timings == TIMING_METRICS  # the names excluded exist (else update them here)
        assert len(a.metrics) > len(timings) + 10
        np.testing.assert_equal({k: v for k, v in a.metrics.items() if k not in timings},
                                {k: v for k, v in b.metrics.items() if k not in timings})
        assert a.metrics["query_samples"] == b.metrics["query_samples"] > 0
        assert a.logs.keys() == b.logs.keys() and {"state", "outcome", "object_state"} <= set(a.logs)
        for group in a.logs:
            for x, y in zip(a.logs[group], b.logs[group]):
                np.testing.assert_array_equal(x, y)
