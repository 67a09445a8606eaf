"""Benchmark of drake_dmp.batch: jobs per minute and per-job overhead of the local process pool
and of Dask distributed (a LocalCluster of 1 and 2 workers) on this machine, and the projected
wall time of a 10,000-run campaign on 1, 8 and 64 workers.

    python bench/bench_batch.py [--quick] [--campaign 10000] [--job-seconds 2.5]
                                [--out bench/results/batch.json]

Two jobs, each through ``run_batch`` exactly as a campaign calls it:

* ``trivial``: returns a number derived from its seed (the engine's cost alone);
* ``closed_loop``: a real closed loop, built once per worker by the setup and reset per job:
  the HOAP-3 right arm (1 ms MultibodyPlant, impedance controller) driven by a GPR -> DMP
  chain (MPG of 12 reaches x 4 DOF x 10 basis functions) whose query is drawn from the job's
  seed, simulated for 1 s.

Model. For each engine, worker count W and job, one batch of n jobs is timed through
``run_batch`` with a progress callback that stamps the time each job finished (in the
driver). The wall time per job in the steady state, ``b``, is the time from the W-th finished
job to the last one divided by the jobs in between (jobs per minute = 60 / b); the fixed cost
``a`` is the time to the first finished job minus one job's time (for the pool: starting its
processes and the setup in each; for Dask: the plugin's setup on every worker). The job's own
time ``t`` is the mean of ``JobResult.seconds`` (time inside the worker); the per-job overhead
is ``o = W b - t`` (what the engine adds per job and worker: pickling, queues, the scheduler's
round trip). A Dask cluster's start-up (``start``: ``LocalCluster`` and ``Client``) is timed
on its own. On a machine shared with other work, ``t`` and ``b`` both include the waits for a
core (``o`` can then come out slightly negative: noise).

Projection of a campaign of N jobs on W workers (``--campaign``, default 10,000):
``start + a + N max((t + o) / W, s)``, with ``o`` measured with one worker and ``s`` the
engine's serial floor per job: the measured ``b`` of the trivial job on the most workers
measured (an upper bound of the per-job time the driver or the scheduler spend one job after
the other, which more workers do not divide). The local pool's rows for 8 and 64 workers mean
a machine with that many cores; ``a`` and ``start`` are those measured with 2 workers (more
workers start in parallel; a real cluster's start-up is not measured here). ``--job-seconds``
adds rows for a job of that length (e.g. a Sec. 3.3 random push) with each engine's measured
overhead.

Speed is reported, never asserted.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from _common import environment_info, fmt, markdown_table, print_header, write_json

from drake_dmp.batch import dask_client, run_batch, worker_state  # noqa: E402

LO, HI = np.array([0.10, -0.19, 0.08]), np.array([0.16, -0.07, 0.20])
SIM_SECONDS = 1.0


# ---------------------------------------------------------------------------------- jobs


def trivial(spec, seed):
    return seed % 1000


def hoap3_mpg():
    """12 minimum-jerk reaches of the HOAP-3 right arm (3 x 2 x 2 targets), N = 10."""
    import drake_dmp as dd
    from drake_dmp.systems.builders import HOAP3_NOMINAL_POSITIONS
    axes = [np.linspace(-1.0, 1.0, k) for k in (3, 2, 2)]
    u = np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)
    examples = []
    for ux, uy, uz in u:
        goal = np.array([-0.2 + 0.4 * uz + 0.1 * ux * uz + 0.1 * np.sin(uy),
                         -0.5 + 0.2 * np.tanh(1.2 * uy) + 0.1 * ux,
                         0.2 * np.sin(0.8 * uy + 0.4 * uz),
                         -1.2 + 0.3 * ux + 0.1 * uy ** 2 - 0.1 * uz ** 2])
        duration = 1.0 + 0.15 * ux + 0.1 * uy
        t = np.linspace(0.0, duration, int(round(duration * 500.0)) + 1)
        y, yd, ydd = dd.minimum_jerk(np.asarray(HOAP3_NOMINAL_POSITIONS), goal,
                                     duration=duration, t=t)
        query = LO + (np.array([ux, uy, uz]) + 1.0) * 0.5 * (HI - LO)
        examples.append(dd.Example(query=query, t=t, y=y, yd=yd, ydd=ydd))
    return dd.MPG.fit(dd.TrajectoryDatabase(examples), n_basis=10)


def build_loop(mpg):
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.systems.builders import (add_arm_with_impedance_control, add_dmp_chain,
                                            make_simulator)
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="hoap3_right_arm", time_step=0.001)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=0.5 * (LO + HI))
    diagram = builder.Build()
    return {"mpg": mpg, "arm": arm, "chain": chain, "simulator": make_simulator(diagram),
            "default_context": diagram.CreateDefaultContext()}


def closed_loop(spec, seed):
    from drake_dmp.systems.builders import set_arm_state
    s = worker_state()
    context = s["simulator"].get_mutable_context()
    context.SetTimeStateAndParametersFrom(s["default_context"])
    query = LO + np.random.default_rng(seed).uniform(size=3) * (HI - LO)
    source = s["chain"].query_source
    source.get_mutable_source_value(source.GetMyMutableContextFromRoot(context)).SetFromVector(query)
    set_arm_state(s["arm"], context, q=s["mpg"].query(query).y0)
    s["simulator"].Initialize()
    s["simulator"].AdvanceTo(SIM_SECONDS)
    return s["arm"].plant.GetPositions(s["arm"].plant.GetMyContextFromRoot(context))


# ---------------------------------------------------------------------------------- timing


def time_batch(fn, n, *, setup, setup_args, workers, client):
    """Wall time of ``run_batch`` over ``n`` jobs, the times (from its start) at which each job
    finished (the progress callback), and the jobs' mean time inside the worker."""
    kwargs = dict(seed=1, setup=setup, setup_args=setup_args)
    if client is None:
        kwargs["processes"] = workers
    finished = []
    t0 = time.perf_counter()
    result = run_batch(fn, range(n), client=client,
                       progress=lambda done, total, failed: finished.append(time.perf_counter()),
                       **kwargs)
    wall = time.perf_counter() - t0
    if result.failures:
        raise RuntimeError(f"bench_batch: {result.error_summary()}")
    return wall, np.array(finished) - t0, float(np.mean([r.seconds for r in result]))


def measure(engine, workers, jobs, sizes, mpg, client=None, start=0.0):
    rows = []
    for job in jobs:
        fn, setup, setup_args = ((trivial, None, ()) if job == "trivial" else
                                 (closed_loop, build_loop, (mpg,)))
        n = sizes[job]
        wall, finished, t_job = time_batch(fn, n, setup=setup, setup_args=setup_args,
                                           workers=workers, client=client)
        # Steady state: from the time every worker has finished a job to the last job.
        b = (finished[-1] - finished[workers - 1]) / (n - workers)
        rows.append({"engine": engine, "workers": workers, "job": job, "n": n, "wall_s": wall,
                     "start_s": start, "fixed_s": finished[0] - t_job, "per_job_s": b,
                     "job_s": t_job, "overhead_s": workers * b - t_job,
                     "jobs_per_minute": 60.0 / b, "jobs_per_minute_all": 60.0 * n / (wall + start)})
        print(f"  {engine} x{workers} {job}: {n} jobs in {wall:.2f} s; "
              f"{t_job * 1e3:.2f} ms/job inside", flush=True)
    return rows


def project(rows, engine, job_s, campaign, worker_counts):
    """Wall seconds of ``campaign`` jobs of ``job_s`` on each worker count (the model above)."""
    one = next(r for r in rows if r["engine"] == engine and r["workers"] == 1
               and r["job"] == "trivial")
    most = max((r for r in rows if r["engine"] == engine and r["job"] == "trivial"),
               key=lambda r: r["workers"])
    fixed = max(most["fixed_s"], 0.0) + most["start_s"]
    overhead = max(one["overhead_s"], 0.0)
    floor = most["per_job_s"]
    return {w: fixed + campaign * max((job_s + overhead) / w, floor) for w in worker_counts}


def duration(seconds):
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer jobs per batch")
    ap.add_argument("--campaign", type=int, default=10_000, help="jobs of the projection")
    ap.add_argument("--job-seconds", type=float, action="append", default=[],
                    help="also project a job of this many seconds (repeatable)")
    ap.add_argument("--out", default=None, help="JSON path (default bench/results/batch.json)")
    args = ap.parse_args(argv)
    if args.campaign < 1 or any(not s > 0 for s in args.job_seconds):
        ap.error("--campaign and --job-seconds must be positive")
    sizes = ({"trivial": 200, "closed_loop": 10} if args.quick else
             {"trivial": 1000, "closed_loop": 30})
    jobs = ("trivial", "closed_loop")
    info = environment_info()
    load_before = os.getloadavg()
    print_header("drake_dmp.batch: local pool vs Dask distributed", info, {
        "load average before": "/".join(f"{x:.2f}" for x in load_before),
        "batch sizes": ", ".join(f"{j} {n} jobs" for j, n in sizes.items()),
        "closed loop": f"HOAP-3 arm + GPR -> DMP, {SIM_SECONDS:g} s simulated per job"})
    try:
        import distributed  # noqa: F401
        engines = ("local pool", "dask")
    except ImportError:
        engines = ("local pool",)
        print("dask.distributed is not installed (the [cluster] extra): the local pool only\n")
    mpg = hoap3_mpg()
    rows = []
    for workers in (1, 2):
        rows += measure("local pool", workers, jobs, sizes, mpg)
        if "dask" not in engines:
            continue
        t0 = time.perf_counter()
        with dask_client(workers=workers) as client:
            client.wait_for_workers(workers)
            start = time.perf_counter() - t0
            rows += measure("dask", workers, jobs, sizes, mpg, client=client, start=start)
    load_after = os.getloadavg()

    print("\n## Measured\n")
    print(markdown_table(
        ["engine", "workers", "job", "jobs", "start s", "fixed s", "job ms", "wall ms/job",
         "overhead ms/job", "jobs/min", "jobs/min incl. start"],
        [[r["engine"], str(r["workers"]), r["job"], str(r["n"]), r["start_s"], r["fixed_s"],
          r["job_s"] * 1e3, r["per_job_s"] * 1e3, r["overhead_s"] * 1e3, r["jobs_per_minute"],
          r["jobs_per_minute_all"]] for r in rows]))
    counts = (1, 8, 64)
    closed = {e: next(r["job_s"] for r in rows if r["engine"] == e and r["workers"] == 1
                      and r["job"] == "closed_loop") for e in engines}
    cases = [("trivial", {e: 0.0 for e in closed}), ("closed_loop", closed)]
    cases += [(f"{s:g} s job", {e: s for e in closed}) for s in args.job_seconds]
    projection = []
    for job, job_s in cases:
        for engine in engines:
            walls = project(rows, engine, job_s[engine], args.campaign, counts)
            projection.append({"job": job, "engine": engine, "job_s": job_s[engine],
                               "wall_s": {str(w): v for w, v in walls.items()}})
    print(f"\n## Projected wall time of {args.campaign:,} jobs\n")
    print(markdown_table(["job", "engine", "job s", *(f"{w} worker{'s' * (w > 1)}" for w in counts)],
                         [[p["job"], p["engine"], fmt(p["job_s"]),
                           *(duration(p["wall_s"][str(w)]) for w in counts)] for p in projection]))
    print(f"\nload average before {'/'.join(f'{x:.2f}' for x in load_before)}, after "
          f"{'/'.join(f'{x:.2f}' for x in load_after)}")
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                                   "batch.json")
    write_json(out, {"environment": info, "sizes": sizes, "measured": rows,
                     "campaign": args.campaign, "projection": projection,
                     "load_average": {"before": load_before, "after": load_after}})
    print(f"JSON: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
