"""The closed loop of Sec. 3.3, its runs (scenarios, baselines, randomized pushes) and the
batch of jobs.

The diagram (:func:`build_closed_loop`, every part added by :mod:`drake_dmp.systems.builders`
or the ``add_*`` function beside its system)::

    PerturbationSource --------------------------------------------> plant (iiwa + gripper)
    plant.state, acceleration, net_actuation -> InverseDynamicsTorqueEstimator
                 -> StiffnessSwitcher -> VariableImpedanceController
    plant.state -> EndEffectorPoint.p_WE -> PrimitiveSelector.p_WE        (enable = mode,
                                                                 1 ms before each query)
                                         -> SampledGprQuerySystem(mpgs).query (enable = mode,
                   PrimitiveSelector.primitive -> .primitive               every 0.03 s)
    SampledGprQuerySystem.dmp_params -> DmpSystem (restart = mode, y_start = measured q)
    DmpSystem.y_desired / yd_desired -> controller.q_desired / v_desired
    EndEffectorPoint.p_WE, v_WE, mode -> GraspMonitor.gripper_closed

The arm reaches with high joint stiffness; above the torque threshold the switcher goes LOW
and the arm is pushed around; while LOW a new movement is generalized every 0.03 s from the
current end-effector position and the DMP is held at the measured configuration; on release
the newest movement starts from the current state, from the MPG of the side the end effector
is on. The gripper closes at the end of the reach.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drake_dmp.experiments.iiwa_switching.config import SCENARIOS, VARIANTS, IiwaSwitchingConfig
from drake_dmp.experiments.iiwa_switching.metrics import run_metrics
from drake_dmp.experiments.iiwa_switching.scene import Scene, make_push, scenario_start, start_configuration
from drake_dmp.experiments.iiwa_switching.training import Model

__all__ = ["ClosedLoop", "RunResult", "SampleTimer", "build_closed_loop", "simulate", "scenario_pushes",
           "initial_tau", "run_scenario", "random_run", "job_specs", "run_jobs", "SCENARIO_FUNCTIONS"]


class SampleTimer:
    """Wall-clock and thread-CPU time of every sample of one
    :class:`~drake_dmp.systems.gpr_query.SampledGprQuerySystem` (the whole callback: port
    evaluations, clamp, MPG call, state writes) and wall time of its MPG call alone, in ns.

    Instrumentation of this experiment, kept here and not in the system or its Context: it
    wraps the instance's ``_sample`` and ``_predict`` (every sample -- initialization,
    periodic, forced -- goes through them), before the simulator is initialized.
    """

    def __init__(self, system):
        self.sample_ns: list[int] = []
        self.sample_cpu_ns: list[int] = []
        self.mpg_ns: list[int] = []
        sample, predict = system._sample, system._predict
        clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns

        def timed_sample(context, discrete_state):
            start, start_cpu = clock(), cpu_clock()
            try:
                return sample(context, discrete_state)
            finally:
                self.sample_ns.append(clock() - start)
                self.sample_cpu_ns.append(cpu_clock() - start_cpu)

        def timed_predict(index, q, context):
            start = clock()
            try:
                return predict(index, q, context)
            finally:
                self.mpg_ns.append(clock() - start)

        system._sample = timed_sample
        system._predict = timed_predict


@dataclass
class ClosedLoop:
    diagram: object
    handles: object
    loggers: dict
    gpr: object
    selector: object
    monitor: object
    dmp: object
    point: object


def build_closed_loop(scene: Scene, model: Model, *, p_start, q_start, pushes=(),
                      variant: str = "generalized") -> ClosedLoop:
    """The diagram of the paper's Sec. 3.3 on the iiwa (module docstring), or a baseline
    (:data:`~drake_dmp.experiments.iiwa_switching.config.VARIANTS`)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_dmp import robots
    from drake_dmp.systems.builders import (ClosedLoopHandles, add_arm_with_impedance_control, add_dmp_chain,
                                            add_interaction_control, add_loggers)
    from drake_dmp.systems.gpr_query import SampledGprQuerySystem
    from drake_dmp.systems.points import add_end_effector_point
    from drake_dmp.systems.sources import add_perturbation_source
    from drake_dmp.systems.supervision import add_grasp_monitor, add_primitive_selector

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    c = scene.config
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="iiwa", time_step=0.001, constant_gains=False)
    interaction = add_interaction_control(builder, arm=arm)
    mode = interaction.mode_port
    point = add_end_effector_point(builder, plant=arm.plant, frame_name=robots.IIWA_GRASP_FRAME)
    p_WE = point.GetOutputPort("p_WE")
    # The paper's scheme decides the side and generalizes while pushed (mode LOW); the
    # single-DMP baselines never do after the start.
    enable = (mode if variant == "generalized"
              else builder.AddNamedSystem("never", ConstantVectorSource([0.0])).get_output_port())
    side0 = int(scene.side_of(p_start))
    selector = add_primitive_selector(
        builder, p_WE_port=p_WE, enable_port=enable, p_WO=scene.p_WO, hysteresis=c.selector_hysteresis,
        period=c.query_period, offset=max(0.0, c.query_period - arm.time_step), initial_primitive=side0)
    gpr = SampledGprQuerySystem(mpgs=model.mpgs, period=c.query_period, query_bounds=model.query_bounds)
    lo, hi = model.query_bounds[side0]
    initial = model.mpgs[side0].query(np.clip(np.asarray(p_start, float), lo, hi)).replace(
        y0=np.asarray(q_start))
    chain = add_dmp_chain(builder, arm=arm, query_system=gpr, query_port=p_WE,
                          primitive_port=selector.GetOutputPort("primitive"), initial_params=initial,
                          enable_port=enable, restart_port=None if variant == "single_continue" else mode)
    source = add_perturbation_source(builder, plant=arm.plant, pushes=list(pushes))
    monitor = add_grasp_monitor(builder, point=point, mode_port=mode, p_grasp=scene.grasp_point,
                                tolerance=c.grasp_tolerance, speed=c.grasp_speed)
    handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    # The query (p_WE) is computed in Python; only the queries, the selector and the grasp
    # monitor need it, every 10 to 30 ms. Its log is recomputed from the logged state by
    # simulate() (SerialChainKinematics.fk, equal to the plant's to round-off) instead of
    # evaluating it at every log.
    loggers = add_loggers(builder, handles, publish_period=c.log_period, exclude=("query",), extra={
        "primitive": selector.GetOutputPort("primitive"),
        "active": gpr.GetOutputPort("active"),
        "query_used": gpr.GetOutputPort("query_used"),
        "gripper_closed": monitor.GetOutputPort("gripper_closed"),
        "force_W": source.GetOutputPort("force_W")})
    handles.loggers.update(loggers)
    diagram = builder.Build()
    return ClosedLoop(diagram=diagram, handles=handles, loggers=loggers, gpr=gpr, selector=selector,
                      monitor=monitor, dmp=chain.dmp, point=point)


@dataclass
class RunResult:
    """One simulated run: the logs (name -> (times (n,), data (k, n))), its numbers and
    what it was."""

    name: str
    variant: str
    p_start: np.ndarray
    pushes: list
    logs: dict
    metrics: dict


def simulate(scene: Scene, model: Model, *, p_start, pushes=(), variant: str = "generalized",
             name: str = "", max_time: float | None = None, keep_logs: bool = True) -> RunResult:
    """Builds the closed loop, starts the arm at rest at ``p_start`` (its side's posture) and
    simulates until ``settle_time`` after the grasp (and after the last push) or
    ``max_time``, checking every 0.1 s (:func:`~drake_dmp.systems.builders.advance_until`)."""
    from drake_dmp.systems.builders import advance_until, make_simulator, set_arm_state

    c = scene.config
    max_time = c.max_time if max_time is None else float(max_time)
    p_start = np.asarray(p_start, dtype=float)
    q0 = start_configuration(scene, p_start)
    loop = build_closed_loop(scene, model, p_start=p_start, q_start=q0, pushes=pushes, variant=variant)
    timer = SampleTimer(loop.gpr)
    simulator = make_simulator(loop.diagram)
    context = simulator.get_mutable_context()
    set_arm_state(loop.handles.arm, context, q=q0)
    monitor_context = loop.monitor.GetMyContextFromRoot(context)
    last_push = max([p.t_start + p.duration for p in pushes], default=0.0)

    def done(root_context):
        closed, t_closed, _ = monitor_context.get_discrete_state_vector().get_value()
        t = root_context.get_time()
        return bool(closed > 0.5 and t >= t_closed + c.settle_time and t >= last_push)

    advanced = advance_until(simulator, t_final=max_time, done=done, check_period=0.1)
    logs = {name_: (log.sample_times().copy(), log.data().copy())
            for name_, log in loop.handles.logs(context).items()}
    t_state, x_state = logs["state"]
    logs["query"] = (t_state.copy(), scene.kin.fk(x_state[:scene.kin.dof].T).T)
    grasp = monitor_context.get_discrete_state_vector().CopyToVector()
    timing = np.asarray(timer.sample_ns, dtype=float)
    metrics = run_metrics(c, logs, grasp=grasp, demo_paths=model.demo_paths,
                          effort_limits=scene.plant.GetEffortUpperLimits(),
                          velocity_limits=scene.plant.GetVelocityUpperLimits(),
                          push_jacobians=scene.push_point_jacobians)
    sim_time, wall, cpu = float(context.get_time()), advanced.wall_seconds, advanced.cpu_seconds
    metrics.update({
        "variant": variant, "sim_time_s": sim_time, "wall_s": wall,
        "real_time_factor": sim_time / wall if wall > 0 else float("nan"),
        "cpu_s": cpu,
        "real_time_factor_cpu": sim_time / cpu if cpu > 0 else float("nan"),
        "query_samples": int(timing.size),
        "query_us_mean": float(timing.mean() / 1e3) if timing.size else float("nan"),
        "query_us_median": float(np.median(timing) / 1e3) if timing.size else float("nan"),
        "query_us_max": float(timing.max() / 1e3) if timing.size else float("nan"),
        "query_ns": timing.tolist(),
        "query_mpg_ns": [float(v) for v in timer.mpg_ns],
        "query_cpu_ns": [float(v) for v in timer.sample_cpu_ns],
    })
    return RunResult(name=name, variant=variant, p_start=p_start, pushes=list(pushes),
                     logs=logs if keep_logs else {}, metrics=metrics)


# ============================================================================================
# Scenarios
# ============================================================================================


def scenario_pushes(name: str, *, tau: float) -> list:
    """The pushes of scenario ``name`` (forces in N, world frame; ``tau`` = the duration of
    the initial plan, for the push during the final approach)."""
    if name == "no_push":
        return []
    if name == "same_side":  # outwards and up: the arm stays on the right side
        return [make_push(t_start=0.6, duration=0.6, force_W=[0.0, -20.0, 8.0])]
    if name == "cross_side":  # to the left, over the object
        return [make_push(t_start=0.6, duration=0.6, force_W=[0.0, 25.0, 0.0])]
    if name == "two_pushes":  # outwards first, then across
        return [make_push(t_start=0.5, duration=0.4, force_W=[0.0, -15.0, 0.0]),
                make_push(t_start=2.0, duration=0.8, force_W=[0.0, 30.0, 0.0])]
    if name == "final_approach":  # back, out and up, in the last quarter of the reach
        return [make_push(t_start=0.75 * tau, duration=0.5, force_W=[-15.0, -5.0, 15.0])]
    raise ValueError(f"unknown scenario {name!r}; choose from {list(SCENARIOS)}")


def initial_tau(scene: Scene, model: Model, p_start) -> float:
    """The duration of the plan generalized at ``p_start`` (clamped to its side's box)."""
    side = int(scene.side_of(p_start))
    lo, hi = model.query_bounds[side]
    return float(model.mpgs[side].query_vector(np.clip(p_start, lo, hi))[0])


def run_scenario(scene: Scene, model: Model, name: str, *, variant: str = "generalized",
                 keep_logs: bool = True) -> RunResult:
    """One of :data:`~drake_dmp.experiments.iiwa_switching.config.SCENARIOS` (with the
    paper's scheme or a baseline variant), from :func:`scenario_start`."""
    p_start = scenario_start(scene)
    pushes = scenario_pushes(name, tau=initial_tau(scene, model, p_start))
    return simulate(scene, model, p_start=p_start, pushes=pushes, variant=variant, name=name,
                    keep_logs=keep_logs)


def _scenario(name: str, doc: str):
    def run(scene, model, **kwargs) -> RunResult:
        return run_scenario(scene, model, name, **kwargs)
    run.__name__ = run.__qualname__ = f"scenario_{name}"
    run.__doc__ = doc
    return run


SCENARIO_FUNCTIONS = {
    "no_push": _scenario("no_push", "Reach and grasp from the right side, undisturbed."),
    "same_side": _scenario("same_side", "Pushed outwards during the reach; stays on the right side."),
    "cross_side": _scenario("cross_side", "Pushed across to the left side: the left primitive takes over."),
    "two_pushes": _scenario("two_pushes", "Pushed outwards, released, then pushed across."),
    "final_approach": _scenario("final_approach", "Pushed back, outwards and up in the last quarter of "
                                                  "the reach."),
}
"""scenario name -> ``f(scene, model, **kwargs) -> RunResult``."""


# ============================================================================================
# Randomized pushes and the batch of jobs (drake_dmp.batch)
# ============================================================================================


def random_run(scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, list]:
    """A random start (uniform in a random side's region, ``start_inset`` inside it) and one
    random push (:class:`~drake_dmp.experiments.iiwa_switching.config.RandomPushRanges`)."""
    r = scene.config.random_push
    side = int(rng.integers(2))
    lo, hi = scene.regions[side]
    inset = np.minimum(r.start_inset, 0.5 * (hi - lo))
    p_start = rng.uniform(lo + inset, hi - inset)
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    elevation = math.radians(rng.uniform(-r.elevation_deg, r.elevation_deg))
    direction = np.array([math.cos(elevation) * math.cos(azimuth),
                          math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    force = rng.uniform(*r.force_n)
    push = make_push(t_start=rng.uniform(*r.t_start_s), duration=rng.uniform(*r.duration_s),
                     force_W=force * direction, ramp=r.ramp_s)
    return p_start, [push]


def job_specs(config: IiwaSwitchingConfig) -> list:
    """The jobs of :func:`~drake_dmp.experiments.iiwa_switching.run`: the scenarios, the
    single-DMP baselines (with the runs they are compared with), the random pushes."""
    specs = [{"kind": "scenario", "name": n, "variant": "generalized"} for n in config.scenarios]
    if config.baseline:
        if "no_push" not in config.scenarios:
            specs.insert(0, {"kind": "scenario", "name": "no_push", "variant": "generalized"})
        for name in ("cross_side", "same_side"):
            if name not in config.scenarios:
                specs.append({"kind": "scenario", "name": name, "variant": "generalized"})
            for variant in ("single_restart", "single_continue"):
                specs.append({"kind": "scenario", "name": name, "variant": variant})
    specs += [{"kind": "random", "index": i} for i in range(config.batch_runs)]
    return specs


def _worker_setup(config: IiwaSwitchingConfig, model: Model):
    return Scene(config), model


def _batch_job(spec: dict, seed: int) -> RunResult:
    """A job of :func:`run_jobs`: a scenario (with its logs) or a random push (numbers and the
    end-effector path every 20 ms)."""
    from drake_dmp.batch import worker_state

    scene, model = worker_state()
    if spec["kind"] == "scenario":
        return run_scenario(scene, model, spec["name"], variant=spec.get("variant", "generalized"))
    p_start, pushes = random_run(scene, np.random.default_rng(seed))
    result = simulate(scene, model, p_start=p_start, pushes=pushes, name=f"random {spec['index']}")
    t, p = result.logs["query"]
    step = max(1, int(round(0.02 / scene.config.log_period)))
    result.logs = {"path": (t[::step], p[:, ::step]),
                   "mode": (t[::step], result.logs["mode"][1][:, ::step])}
    return result


def run_jobs(config: IiwaSwitchingConfig, model: Model, specs: list, *, processes: int | None = None,
             progress: bool | Callable = True, client=None):
    """Runs scenario and random-push jobs with :func:`drake_dmp.batch.run_batch` (one Scene and
    one diagram per job in each worker, the trained model sent once per worker); ``client``:
    a ``dask.distributed.Client`` to run them on (None: the local process pool of
    ``processes``, default ``config.processes``)."""
    from drake_dmp.batch import run_batch

    extra = {} if client is None else {"client": client}
    return run_batch(_batch_job, specs, seed=config.batch_seed,
                     processes=config.processes if processes is None else processes,
                     setup=_worker_setup, setup_args=(config, model), progress=progress,
                     label="iiwa 3.3", **extra)
