"""The closed loop of Sec. 3.3 (``builders.add_switching_primitives``), its runs and the batch of jobs."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drake_dmp.analysis import MethodTimer, summary_statistics
from drake_dmp.experiments.iiwa_switching.config import SCENARIOS, VARIANTS, IiwaSwitchingConfig
from drake_dmp.experiments.iiwa_switching.metrics import run_metrics
from drake_dmp.experiments.iiwa_switching.scene import (PUSH_BODY, PUSH_POINT, Scene, make_push, scenario_start,
                                                        start_configuration)
from drake_dmp.experiments.iiwa_switching.training import Model
from drake_dmp.kinematics import point_jacobians

__all__ = ["RunResult", "SampleTimer", "build_closed_loop", "simulate", "scenario_pushes", "run_scenario",
           "random_run", "job_specs", "run_jobs"]


class SampleTimer:
    """Wall and CPU time (ns) of every sample of a ``SampledGprQuerySystem`` (``sample_ns``, ``sample_cpu_ns``), wall
    time of its MPG calls (``mpg_ns``): ``analysis.MethodTimer`` on ``_sample``, ``_predict`` (before initializing)."""

    def __init__(self, system):
        sample, mpg = MethodTimer(system, "_sample", cpu=True), MethodTimer(system, "_predict")
        self.sample_ns, self.sample_cpu_ns, self.mpg_ns = sample.wall_ns, sample.cpu_ns, mpg.wall_ns


def build_closed_loop(scene: Scene, model: Model, *, p_start, q_start, pushes=(), variant: str = "generalized"):
    """(diagram, ``SwitchingHandles``): the iiwa (1 ms plant) under ``builders.add_switching_primitives`` with the
    two MPGs, or a single-DMP baseline (``variant``: :data:`~.config.VARIANTS`)."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp import robots
    from drake_dmp.systems.builders import add_arm_with_impedance_control, add_switching_primitives

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    c, builder = scene.config, DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="iiwa", time_step=0.001, constant_gains=False)
    loop = add_switching_primitives(
        builder, arm=arm, mpgs=model.mpgs, query_bounds=model.query_bounds, p_WO=scene.p_WO,
        frame_name=robots.IIWA_GRASP_FRAME, initial_query=p_start, q_start=q_start,
        query_period=c.query_period, hysteresis=c.selector_hysteresis, pushes=pushes,
        grasp_point=scene.grasp_point, grasp_tolerance=c.grasp_tolerance, grasp_speed=c.grasp_speed,
        regenerate=variant == "generalized", restart_on_release=variant != "single_continue",
        log_period=c.log_period)
    return builder.Build(), loop


@dataclass
class RunResult:
    """One simulated run: logs (name -> (times (n,), data (k, n))), numbers, what it was."""

    name: str
    variant: str
    p_start: np.ndarray
    pushes: list
    logs: dict
    metrics: dict


def simulate(scene: Scene, model: Model, *, p_start, pushes=(), variant: str = "generalized",
             name: str = "", max_time: float | None = None, keep_logs: bool = True) -> RunResult:
    """Builds the closed loop, starts the arm at rest at ``p_start`` (its side's posture) and
    simulates until ``settle_time`` after the grasp (and the last push) or ``max_time``."""
    from drake_dmp.systems.builders import advance_until, make_simulator, set_arm_state

    c, p_start = scene.config, np.asarray(p_start, dtype=float)
    q0 = start_configuration(scene, p_start)
    diagram, loop = build_closed_loop(scene, model, p_start=p_start, q_start=q0, pushes=pushes, variant=variant)
    timer = SampleTimer(loop.gpr_query)
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(loop.arm, context, q=q0)
    monitor_context = loop.monitor.GetMyContextFromRoot(context)
    last_push = max([p.t_start + p.duration for p in pushes], default=0.0)

    def done(root_context):
        closed, t_closed, _ = monitor_context.get_discrete_state_vector().get_value()
        t = root_context.get_time()
        return bool(closed > 0.5 and t >= t_closed + c.settle_time and t >= last_push)

    advanced = advance_until(simulator, t_final=c.max_time if max_time is None else float(max_time), done=done,
                             check_period=0.1)
    logs = {key: (log.sample_times().copy(), log.data().copy()) for key, log in loop.logs(context).items()}
    # p_WE is not logged (computed in Python); recomputed from the state, equal to round-off.
    t_state, x_state = logs["state"]
    logs["query"] = (t_state.copy(), scene.kin.fk(x_state[:scene.kin.dof].T).T)
    timing = np.asarray(timer.sample_ns, dtype=float)
    metrics = run_metrics(c, logs, grasp=monitor_context.get_discrete_state_vector().CopyToVector(),
                          demo_paths=model.demo_paths, effort_limits=scene.plant.GetEffortUpperLimits(),
                          velocity_limits=scene.plant.GetVelocityUpperLimits(),
                          push_jacobians=lambda q: point_jacobians(scene.plant, q, frame_name=PUSH_BODY,
                                                                   p_FQ=PUSH_POINT))
    sim_time, wall, cpu = float(context.get_time()), advanced.wall_seconds, advanced.cpu_seconds
    metrics.update({
        "variant": variant, "sim_time_s": sim_time, "wall_s": wall,
        "real_time_factor": sim_time / wall if wall > 0 else float("nan"), "cpu_s": cpu,
        "real_time_factor_cpu": sim_time / cpu if cpu > 0 else float("nan"), "query_samples": int(timing.size),
        **{f"query_us_{k}": v for k, v in summary_statistics(timing, scale=1e-3).items()
           if k in ("mean", "median", "max")},
        "query_ns": timing.tolist(), "query_mpg_ns": [float(v) for v in timer.mpg_ns],
        "query_cpu_ns": [float(v) for v in timer.sample_cpu_ns]})
    return RunResult(name=name, variant=variant, p_start=p_start, pushes=list(pushes),
                     logs=logs if keep_logs else {}, metrics=metrics)


def scenario_pushes(config: IiwaSwitchingConfig, name: str, *, tau: float) -> list:
    """The pushes of scenario ``name`` (``config.scenario_pushes``; ``tau``: the initial plan's duration)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {list(SCENARIOS)}")
    return [make_push(t_start=p.t_start + p.t_start_tau * tau, duration=p.duration, force_W=p.force_W)
            for p in config.scenario_pushes[name]]


def run_scenario(scene: Scene, model: Model, name: str, *, variant: str = "generalized",
                 keep_logs: bool = True) -> RunResult:
    """Scenario ``name`` (:data:`~.config.SCENARIOS`; the paper's scheme or ``variant``) from :func:`scenario_start`."""
    p_start = scenario_start(scene)
    side = int(scene.side_of(p_start))  # tau: of the plan generalized at the start (clamped to the side's box)
    tau = float(model.mpgs[side].query_vector(np.clip(p_start, *model.query_bounds[side]))[0])
    pushes = scenario_pushes(scene.config, name, tau=tau)
    return simulate(scene, model, p_start=p_start, pushes=pushes, variant=variant, name=name, keep_logs=keep_logs)


def random_run(scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, list]:
    """A random start (uniform in a random side's region, ``start_inset`` inside it) and one
    random push (:class:`~drake_dmp.experiments.iiwa_switching.config.RandomPushRanges`)."""
    r, side = scene.config.random_push, int(rng.integers(2))
    lo, hi = scene.regions[side]
    inset = np.minimum(r.start_inset, 0.5 * (hi - lo))
    p_start = rng.uniform(lo + inset, hi - inset)
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    elevation = math.radians(rng.uniform(-r.elevation_deg, r.elevation_deg))
    direction = np.array([math.cos(elevation) * math.cos(azimuth),
                          math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    force = rng.uniform(*r.force_n)
    return p_start, [make_push(t_start=rng.uniform(*r.t_start_s), duration=rng.uniform(*r.duration_s),
                               force_W=force * direction, ramp=r.ramp_s)]


def job_specs(config: IiwaSwitchingConfig) -> list:
    """The jobs of ``run``: the scenarios, the single-DMP baselines (with their references), the random pushes."""
    specs = [{"kind": "scenario", "name": n, "variant": "generalized"} for n in config.scenarios]
    if config.baseline:
        if "no_push" not in config.scenarios:
            specs.insert(0, {"kind": "scenario", "name": "no_push", "variant": "generalized"})
        for name in ("cross_side", "same_side"):
            if name not in config.scenarios:
                specs.append({"kind": "scenario", "name": name, "variant": "generalized"})
            specs += [{"kind": "scenario", "name": name, "variant": v} for v in ("single_restart", "single_continue")]
    return specs + [{"kind": "random", "index": i} for i in range(config.batch_runs)]


def _worker_setup(config: IiwaSwitchingConfig, model: Model):
    return Scene(config), model


def _batch_job(spec: dict, seed: int) -> RunResult:
    """A scenario (with its logs) or a random push (numbers, the path and mode every 20 ms)."""
    from drake_dmp.batch import worker_state

    scene, model = worker_state()
    if spec["kind"] == "scenario":
        return run_scenario(scene, model, spec["name"], variant=spec.get("variant", "generalized"))
    p_start, pushes = random_run(scene, np.random.default_rng(seed))
    result = simulate(scene, model, p_start=p_start, pushes=pushes, name=f"random {spec['index']}")
    t, p = result.logs["query"]
    step = max(1, int(round(0.02 / scene.config.log_period)))
    result.logs = {"path": (t[::step], p[:, ::step]), "mode": (t[::step], result.logs["mode"][1][:, ::step])}
    return result


def run_jobs(config: IiwaSwitchingConfig, model: Model, specs: list, *, processes: int | None = None,
             progress: bool | Callable = True, client=None):
    """Runs the jobs with ``drake_dmp.batch.run_batch`` (a Scene and the model once per worker) on ``client`` (a dask
    Client) or ``processes`` local processes (default ``config.processes``)."""
    from drake_dmp.batch import run_batch

    extra = {} if client is None else {"client": client}
    return run_batch(_batch_job, specs, seed=config.batch_seed,
                     processes=config.processes if processes is None else processes,
                     setup=_worker_setup, setup_args=(config, model), progress=progress, label="iiwa 3.3", **extra)
