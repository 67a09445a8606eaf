"""Soak test: an hour of simulated time at the 30 Hz query rate; memory and latency over time.

    python bench/soak.py [--minutes 60] [--full] [--step 0.01]
                         [--out bench/results/soak.json]

Default: the GPR -> DMP chain without a plant: a moving query (below) -> SampledGprQuerySystem
(0.03 s, the paper's rate) on the 144 x 7 x 27 MPG (``_common.arm7_like_database``, the
iiwa size) -> DmpSystem restarted every 4 s (held 0.05 s at its own current position, checked
every 0.01 s), explicit Euler at ``--step`` (default 0.01 s: a coarser step than the 1 ms of the
closed loops; the DMP's fastest eigenvalue, about -alpha_z / (2 tau) = -10/s, makes h |lambda| =
0.1). ``--full``: the HOAP-3 right arm at 1 kHz instead (``builders.add_arm_with_impedance_control``
+ ``add_dmp_chain`` with the same query and restart signals, the 75 x 4 x 27 reach MPG of
``bench_closed_loop.hoap3_reach_database``, 1 ms explicit Euler, no loggers), which takes
several times longer.

The query (``QueryPattern``): a Lissajous path inside the training box (periods 7, 11, 13 s,
amplitude 40% of the range); every 20 s for 2 s a jump across the region to the opposite
corner (mirrored through the centre); and every simulated minute for 1 s a far-away query
(centre + 5 ranges: the GPR returns its prior mean there, normalized variance ~1).

Every simulated minute: resident memory (``/proc/self/statm``; ``ru_maxrss``), Python objects
tracked by the GC, wall time of the minute (real-time factor), and the latency of each
``SampledGprQuerySystem`` sample of that minute (its periodic update callback timed with
``perf_counter_ns``, 2000 samples a minute; the timer writes into an array preallocated for
the whole run and written up front, and the per-minute records go into a preallocated array too,
so the measurement itself allocates nothing while the simulation runs). Summary: RSS growth in MB per
simulated hour (least-squares slope from minute 5 on, and last minus minute 5) and latency
drift (median of the samples of the first vs the last 10 minutes). Speed is reported, never
asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import gc
import os
import resource
import sys
import time
import warnings

import numpy as np

from _common import (REPO_ROOT, arm7_like_database, environment_info, fmt, markdown_table,
                     print_header, time_once, write_json)

import drake_dmp as dd  # noqa: E402  (after _common put the repository on sys.path)
from pydrake.systems.analysis import Simulator, SimulatorConfig, ApplySimulatorConfig  # noqa: E402
from pydrake.systems.framework import DiagramBuilder, LeafSystem  # noqa: E402

from drake_dmp.systems import builders  # noqa: E402
from drake_dmp.systems.dmp_system import DmpSystem  # noqa: E402
from drake_dmp.systems.gpr_query import SampledGprQuerySystem  # noqa: E402

N_BASIS = 27
QUERY_PERIOD = 0.03
RESTART_EVERY = 4.0
RESTART_HOLD = 0.05
PAGE = os.sysconf("SC_PAGE_SIZE")


def _loadavg():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6  # KiB on Linux


# ----------------------------------------------------------------------------------------------
# signals


class QueryPattern(LeafSystem):
    """A query moving inside the training box, jumping across it every 20 s (for 2 s) and far
    outside every 60 s (for 1 s); see the module docstring."""

    def __init__(self, queries):
        super().__init__()
        Q = np.asarray(queries, dtype=float)
        self._lo, self._hi = Q.min(axis=0), Q.max(axis=0)
        self._c = 0.5 * (self._lo + self._hi)
        self._r = self._hi - self._lo
        self._m = Q.shape[1]
        self._periods = np.array([7.0, 11.0, 13.0, 17.0, 19.0, 23.0])[:self._m]
        self.DeclareVectorOutputPort("query", self._m, self._calc)

    def query_at(self, t: float) -> np.ndarray:
        inside = self._c + 0.4 * self._r * np.sin(2 * np.pi * t / self._periods + np.arange(self._m))
        if t % 60.0 >= 59.0:
            return self._c + 5.0 * self._r  # far away
        if t % 20.0 >= 18.0:
            return 2 * self._c - inside  # across the region
        return inside

    def kind_at(self, t: float) -> str:
        return "far" if t % 60.0 >= 59.0 else ("across" if t % 20.0 >= 18.0 else "inside")

    def _calc(self, context, output):
        output.SetFromVector(self.query_at(context.get_time()))


class RestartPulse(LeafSystem):
    """1 for ``hold`` seconds every ``every`` seconds (from t = every), else 0."""

    def __init__(self, *, every: float, hold: float):
        super().__init__()
        self._every, self._hold = every, hold
        self.DeclareVectorOutputPort("restart", 1, self._calc)

    def _calc(self, context, output):
        t = context.get_time()
        output.SetAtIndex(0, 1.0 if t >= self._every and t % self._every < self._hold else 0.0)


# ----------------------------------------------------------------------------------------------
# diagrams


def build_chain(mpg, step: float):
    """QueryPattern -> SampledGprQuerySystem -> DmpSystem (restarted), no plant."""
    builder = DiagramBuilder()
    pattern = builder.AddNamedSystem("query", QueryPattern(mpg.gpr.X))
    gpr = builder.AddNamedSystem("gpr_query", SampledGprQuerySystem(mpg, period=QUERY_PERIOD))
    initial = mpg.query(pattern.query_at(0.0))
    dmp = builder.AddNamedSystem("dmp", DmpSystem(
        n_basis=mpg.n_basis, dof=mpg.dof, config=mpg.config, initial_params=initial,
        start_from_params_y0=False, restart_period=max(step, 0.001)))
    pulse = builder.AddNamedSystem("restart", RestartPulse(every=RESTART_EVERY, hold=RESTART_HOLD))
    builder.Connect(pattern.get_output_port(), gpr.GetInputPort("query"))
    builder.Connect(gpr.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    builder.Connect(pulse.get_output_port(), dmp.GetInputPort("restart"))
    builder.Connect(dmp.GetOutputPort("y_desired"), dmp.GetInputPort("y_start"))  # hold where it is
    diagram = builder.Build()
    config = SimulatorConfig(integration_scheme="explicit_euler", max_step_size=step,
                             use_error_control=False)
    return diagram, config, None


def build_hoap3(mpg):
    """The HOAP-3 right arm at 1 kHz under the same query and restart signals."""
    builder = DiagramBuilder()
    arm = builders.add_arm_with_impedance_control(builder, robot="hoap3_right_arm", time_step=0.001)
    pattern = builder.AddNamedSystem("query", QueryPattern(mpg.gpr.X))
    pulse = builder.AddNamedSystem("restart", RestartPulse(every=RESTART_EVERY, hold=RESTART_HOLD))
    chain = builders.add_dmp_chain(builder, arm=arm, mpg=mpg, query_port=pattern.get_output_port(),
                                   initial_query=pattern.query_at(0.0), sampled=True,
                                   period=QUERY_PERIOD, restart_port=pulse.get_output_port())
    diagram = builder.Build()
    q0 = mpg.query(pattern.query_at(0.0)).y0
    return diagram, builders.ClosedLoopConfig().simulator, (arm, q0, chain)


# ----------------------------------------------------------------------------------------------
# sample timing


@contextlib.contextmanager
def timed_samples(capacity: int):
    """Wraps SampledGprQuerySystem._on_period (the class attribute, so build inside) with a
    perf_counter_ns timer writing into a preallocated array; yields (times_ns, count_box)."""
    times = np.full(capacity, -1, dtype=np.int64)  # written now: np.zeros' lazily mapped pages would grow RSS
    box = [0]
    original = SampledGprQuerySystem.__dict__["_on_period"]
    clock = time.perf_counter_ns

    @functools.wraps(original)
    def timed(self, context, discrete_state):
        t0 = clock()
        status = original(self, context, discrete_state)
        dt = clock() - t0
        i = box[0]
        if i < capacity:
            times[i] = dt
        box[0] = i + 1
        return status

    SampledGprQuerySystem._on_period = timed
    try:
        yield times, box
    finally:
        SampledGprQuerySystem._on_period = original


# ----------------------------------------------------------------------------------------------


def run(args) -> dict:
    minutes = args.minutes
    if args.full:
        from bench_closed_loop import hoap3_reach_database
        db = hoap3_reach_database()
        what = "HOAP-3 right arm, 1 kHz plant, MPG 75 x 4 x 27"
    else:
        db = arm7_like_database()
        what = f"GPR -> DMP chain, no plant, Euler {args.step:g} s, MPG 144 x 7 x 27"
    mpg, fit_s = time_once(dd.MPG.fit, db, n_basis=N_BASIS, n_restarts=0)
    samples_per_min = round(60.0 / QUERY_PERIOD)
    capacity = (minutes + 1) * samples_per_min + 100
    with timed_samples(capacity) as (times, box):
        if args.full:
            diagram, config, extra = build_hoap3(mpg)
        else:
            diagram, config, extra = build_chain(mpg, args.step)
        simulator = Simulator(diagram)
        ApplySimulatorConfig(config, simulator)
        context = simulator.get_mutable_context()
        if extra is not None:
            arm, q0, _ = extra
            builders.set_arm_state(arm, context, q=q0)
        simulator.Initialize()
        pattern = diagram.GetSubsystemByName("query")
        # Per-minute records in arrays allocated (and written) up front, so that this script's
        # own bookkeeping adds no Python objects and no memory while the simulation runs.
        rec = np.full((minutes + 1, 8), np.nan)  # rss, maxrss, gc objects, wall, load1, load5, load15, count
        gc.collect()

        def record(k, wall):
            la = os.getloadavg()
            rec[k, 0], rec[k, 1], rec[k, 2], rec[k, 3] = rss_mb(), maxrss_mb(), len(gc.get_objects()), wall
            rec[k, 4], rec[k, 5], rec[k, 6], rec[k, 7] = la[0], la[1], la[2], box[0]

        record(0, 0.0)
        print(f"  minute 0: RSS {rec[0, 0]:.1f} MB", flush=True)
        wall0 = time.perf_counter()
        for k in range(1, minutes + 1):
            simulator.AdvanceTo(60.0 * k)
            record(k, time.perf_counter() - wall0)
            if k == 1 or k % 10 == 0 or k == minutes:
                a, b = int(rec[k - 1, 7]), int(rec[k, 7])
                lat = times[a:min(b, capacity)] / 1e3
                print(f"  minute {k}: RSS {rec[k, 0]:.2f} MB, {b - a} samples, median "
                      f"{np.median(lat):.1f} us, RTF {60.0 / (rec[k, 3] - rec[k - 1, 3]):.1f}, "
                      f"wall {rec[k, 3]:.0f} s, load {rec[k, 4]:.2f}", flush=True)
        rows = []
        for k in range(minutes + 1):
            a = int(rec[k - 1, 7]) if k else 0
            b = int(rec[k, 7])
            lat = times[a:min(b, capacity)] / 1e3
            rows.append({"minute": k, "rss_mb": float(rec[k, 0]), "maxrss_mb": float(rec[k, 1]),
                         "gc_objects": int(rec[k, 2]), "wall_s": float(rec[k, 3]),
                         "rtf": 60.0 / (rec[k, 3] - rec[k - 1, 3]) if k else None, "samples": b - a,
                         "median_us": float(np.median(lat)) if lat.size else None,
                         "p99_us": float(np.percentile(lat, 99)) if lat.size else None,
                         "max_us": float(lat.max()) if lat.size else None,
                         "loadavg": [float(x) for x in rec[k, 4:7]], "sample_range": [a, b]})
        n_samples = min(box[0], capacity)
        # the DMP is still sane (finite) and the far-away queries happened
        state = diagram.GetSubsystemByName("dmp").GetMyContextFromRoot(
            context).get_continuous_state_vector().CopyToVector()
        far_t = [60.0 * k + 59.5 for k in range(minutes)]
        far_var = float(mpg.normalized_variance(pattern.query_at(far_t[0]))) if far_t else None
        lat_all = times[:n_samples] / 1e3
    w = min(10, max(1, minutes // 3))
    first = lat_all[rows[1]["sample_range"][0]:rows[w]["sample_range"][1]]
    last = lat_all[rows[minutes - w + 1]["sample_range"][0]:rows[minutes]["sample_range"][1]]
    mins = np.array([r["minute"] for r in rows[1:]], dtype=float)
    rss = np.array([r["rss_mb"] for r in rows[1:]])
    start = min(5, minutes - 1)
    sel = mins >= start
    slope = float(np.polyfit(mins[sel] / 60.0, rss[sel], 1)[0]) if sel.sum() >= 2 else float("nan")
    summary = {
        "what": what, "minutes": minutes, "mpg_fit_s": fit_s, "samples": int(n_samples),
        "wall_s": rows[-1]["wall_s"], "rtf": 60.0 * minutes / rows[-1]["wall_s"],
        "rss_start_mb": rows[0]["rss_mb"], "rss_end_mb": rows[-1]["rss_mb"],
        "rss_growth_mb_per_sim_hour_fit": slope,
        "rss_growth_mb_after_minute": {"minute": start, "mb": float(rows[-1]["rss_mb"] - rows[start]["rss_mb"])},
        "gc_objects_start": rows[1]["gc_objects"], "gc_objects_end": rows[-1]["gc_objects"],
        "latency_window_minutes": w,
        "latency_first_median_us": float(np.median(first)), "latency_last_median_us": float(np.median(last)),
        "latency_first_p99_us": float(np.percentile(first, 99)),
        "latency_last_p99_us": float(np.percentile(last, 99)),
        "latency_drift": float(np.median(last) / np.median(first)),
        "latency_all_median_us": float(np.median(lat_all)), "latency_all_p99_us": float(np.percentile(lat_all, 99)),
        "latency_all_max_us": float(lat_all.max()),
        **latency_trend(rows),
        "final_dmp_state_finite": bool(np.all(np.isfinite(state))),
        "far_query_normalized_variance": far_var,
    }
    return {"rows": rows, "summary": summary}


def latency_trend(rows) -> dict:
    """Least-squares trend of the per-minute median latencies (us per simulated hour) and their range."""
    mins = np.array([r["minute"] for r in rows[1:]], dtype=float)
    med = np.array([r["median_us"] for r in rows[1:]], dtype=float)
    return {"latency_trend_us_per_sim_hour": float(np.polyfit(mins / 60.0, med, 1)[0]),
            "latency_minute_median_range_us": [float(med.min()), float(med.max())]}


def print_report(res: dict) -> None:
    rows, s = res["rows"], res["summary"]
    if "latency_trend_us_per_sim_hour" not in s:  # a JSON from before the trend was recorded
        s.update(latency_trend(rows))
    print()
    print(f"### soak: {s['what']}, {s['minutes']} simulated minutes")
    print()
    table = []
    for r in rows:
        table.append([str(r["minute"]), f"{r['rss_mb']:.2f}", f"{r['maxrss_mb']:.2f}", str(r["gc_objects"]),
                      fmt(r["wall_s"]), fmt(r["rtf"]), str(r["samples"]), fmt(r["median_us"]),
                      fmt(r["p99_us"]), fmt(r["max_us"]),
                      f"{r['loadavg'][0]:.2f}" if r["loadavg"] else "-"])
    print(markdown_table(["sim min", "RSS MB", "max RSS MB", "GC objects", "wall s", "RTF (minute)",
                          "samples", "sample median us", "p99 us", "max us", "load"], table))
    print()
    w = s["latency_window_minutes"]
    print(f"- RSS {s['rss_start_mb']:.2f} MB at start -> {s['rss_end_mb']:.2f} MB; growth "
          f"{s['rss_growth_mb_per_sim_hour_fit']:+.3f} MB per simulated hour (fit from minute "
          f"{s['rss_growth_mb_after_minute']['minute']}), {s['rss_growth_mb_after_minute']['mb']:+.3f} MB "
          f"last minus minute {s['rss_growth_mb_after_minute']['minute']}; GC-tracked objects "
          f"{s['gc_objects_start']} -> {s['gc_objects_end']}")
    print(f"- per-sample query latency (SampledGprQuerySystem periodic update), median of the first "
          f"{w} minutes {s['latency_first_median_us']:.2f} us vs last {w} minutes "
          f"{s['latency_last_median_us']:.2f} us: drift x{s['latency_drift']:.3f} "
          f"(p99 {s['latency_first_p99_us']:.1f} -> {s['latency_last_p99_us']:.1f} us); whole run median "
          f"{s['latency_all_median_us']:.2f} us, p99 {s['latency_all_p99_us']:.1f} us, max "
          f"{s['latency_all_max_us']:.0f} us over {s['samples']} samples; trend of the per-minute medians "
          f"{s['latency_trend_us_per_sim_hour']:+.2f} us per simulated hour, per-minute medians "
          f"{s['latency_minute_median_range_us'][0]:.1f}-{s['latency_minute_median_range_us'][1]:.1f} us")
    print(f"- {s['wall_s']:.0f} s wall for {s['minutes']} simulated minutes (RTF {s['rtf']:.1f}); "
          f"final DMP state finite: {s['final_dmp_state_finite']}; normalized variance at the "
          f"far-away query {s['far_query_normalized_variance']:.3f}")
    print(flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=int, default=60, help="simulated minutes (default 60)")
    ap.add_argument("--full", action="store_true", help="HOAP-3 arm at 1 kHz instead of the plant-free chain")
    ap.add_argument("--quick", action="store_true", help="the default (for run_all.py)")
    ap.add_argument("--step", type=float, default=0.01, help="Euler step of the plant-free chain, s")
    ap.add_argument("--out", default=None, help="JSON path (default bench/results/soak[_full].json)")
    ap.add_argument("--report", metavar="JSON", help="print the report of a saved run and exit")
    args = ap.parse_args(argv)
    if args.report:
        import json
        from pathlib import Path
        print_report(json.loads(Path(args.report).read_text()))
        return 0
    if args.minutes < 2:
        ap.error("--minutes must be >= 2")
    info = environment_info()
    print_header("drake_dmp soak test (bench/soak.py)" + (" --full" if args.full else ""), info, {
        "simulated": f"{args.minutes} min; query every {QUERY_PERIOD} s; DMP restart every {RESTART_EVERY} s",
        "load average (1/5/15 min)": _loadavg(),
    })
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=DeprecationWarning)
        res = run(args)
    print_report(res)
    out = args.out or str(REPO_ROOT / "bench" / "results" / ("soak_full.json" if args.full else "soak.json"))
    path = write_json(out, {"benchmark": "soak", "full": args.full, "environment": info,
                            "args": vars(args), **res})
    print(f"JSON: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
