"""The closed loop of Sec. 3.3: the station of the scene's scenario (:func:`drake_dmp.station.make_station`) and the
controller (:func:`drake_dmp.controller.make_dmp_controller`) connected by port names, one run of it
(:func:`simulate`), and the campaign's batch of jobs."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp import robots
from drake_dmp.analysis import MethodTimer, summary_statistics
from drake_dmp.batch import run_batch, worker_state
from drake_dmp.controller import DmpControllerConfig, switching_variant
from drake_dmp.experiments.iiwa_switching.campaign import FAMILY_CODES, sample_run
from drake_dmp.experiments.iiwa_switching.config import VARIANTS, IiwaSwitchingConfig
from drake_dmp.experiments.iiwa_switching.demo_check import replay_demonstration
from drake_dmp.experiments.iiwa_switching.metrics import run_metrics
from drake_dmp.experiments.iiwa_switching.scene import Scene
from drake_dmp.experiments.iiwa_switching.training import Model
from drake_dmp.grasp_outcome import OUTCOME_INDEX, classify_grasp, outcome_dict
from drake_dmp.station import Scenario, seed_station_noise, set_arm_positions
from drake_dmp.station_loop import add_station_loop
from drake_dmp.systems.builders import advance_until, make_simulator
from drake_dmp.systems.grasp_sequence import GraspStage

__all__ = ["RunResult", "SampleTimer", "LOGGED", "ClosedLoop", "controller_config", "build_closed_loop",
           "end_of_run", "simulate", "run_jobs"]


#: The log period of a run whose logs are not kept (its metrics need the mode, stage and path at 10 ms only).
_BRIEF_LOG_PERIOD = 0.01


class SampleTimer:
    """Wall and CPU time (ns) of every sample of a ``SampledGprQuerySystem`` (``sample_ns``, ``sample_cpu_ns``), wall
    time of its MPG calls (``mpg_ns``): ``analysis.MethodTimer`` on ``_sample``, ``_predict`` (before initializing)."""

    def __init__(self, system):
        sample, mpg = MethodTimer(system, "_sample", cpu=True), MethodTimer(system, "_predict")
        self.sample_ns, self.sample_cpu_ns, self.mpg_ns = sample.wall_ns, sample.cpu_ns, mpg.wall_ns


#: The signals a run logs: name -> (the subsystem, its output port).
LOGGED = {"state": ("station", "iiwa.state_estimated"), "actuation": ("station", "iiwa.torque_commanded"),
          "tau_external": ("station", "iiwa.torque_external"), "mode": ("controller", "mode"),
          "stiffness": ("controller", "stiffness"), "dmp_params": ("controller", "dmp_params"),
          "variance": ("controller", "variance"), "q_desired": ("controller", "q_desired"),
          "v_desired": ("controller", "v_desired"), "primitive": ("controller", "primitive"),
          "active": ("controller", "active"), "query_used": ("controller", "query_used"),
          "phase": ("controller", "phase"), "gripper_command": ("controller", "wsg.position"),
          "stage": ("controller", "stage"), "q_command": ("controller", "iiwa.position"),
          "force_W": ("perturbation_source", "force_W"), "object_state": ("station", "object.state"),
          "gripper_state": ("station", "wsg.state"), "grip_force": ("station", "wsg.force_measured")}


@dataclass
class ClosedLoop:
    """The diagram of one run and its parts: the ``station`` (:func:`drake_dmp.station.make_station`), the
    ``controller`` (:func:`drake_dmp.controller.make_dmp_controller`), the ``perturbation`` source and the
    ``loggers`` (name -> LogVectorOutput sink)."""

    diagram: object
    station: object
    controller: object
    perturbation: object
    loggers: dict

    @property
    def gpr_query(self):
        return self.controller.GetSubsystemByName("gpr_query")

    @property
    def sequencer(self):
        return self.controller.GetSubsystemByName("grasp_sequencer")

    def outcome(self, root_context) -> np.ndarray:
        return self.station.GetOutputPort("outcome").Eval(self.station.GetMyContextFromRoot(root_context))

    def logs(self, root_context) -> dict:
        """name -> (times (n,), data (k, n)), copies."""
        return {name: (sink.FindLog(root_context).sample_times().copy(), sink.FindLog(root_context).data().copy())
                for name, sink in self.loggers.items()}


def controller_config(scene: Scene, *, p_start, q_start, variant: str) -> DmpControllerConfig:
    """The controller of a run of ``variant`` from ``p_start`` (the arm at ``q_start``)."""
    c = scene.config
    return DmpControllerConfig(arm=scene.scenario.arm.model_instance, gripper=scene.scenario.gripper.model_instance,
                               frame_name=robots.IIWA_GRASP_FRAME, variant=variant, p_WO=scene.p_WO.tolist(),
                               hysteresis=c.selector_hysteresis, query_period=c.query_period,
                               initial_query=[float(v) for v in p_start], q_start=[float(v) for v in q_start],
                               switcher=c.switcher, grasp=c.grasp)


def build_closed_loop(scene: Scene, model: Model, *, p_start, q_start, pushes=(), variant: str = "generalized",
                      log_period: float | None = None) -> ClosedLoop:
    """The station of the scene's scenario and the controller of ``variant`` (:data:`~.config.VARIANTS`), connected
    by port names, the pushes on the station's ``applied_spatial_force``; the signals of :data:`LOGGED` logged every
    ``log_period`` (default ``config.log_period``; the outcome and the contact forces at the outcome monitor's
    period). Pictures and replays are made from these logs (:mod:`.render`)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    c, builder = scene.config, DiagramBuilder()
    log_period = c.log_period if log_period is None else float(log_period)
    loop = add_station_loop(builder, scenario=scene.scenario, mpgs=model.mpgs, query_bounds=model.query_bounds,
                            controller_config=controller_config(scene, p_start=p_start, q_start=q_start,
                                                                variant=variant), pushes=pushes)
    station, controller, source = loop.station, loop.controller, loop.perturbation
    systems = {"station": station, "controller": controller, "perturbation_source": source}
    loggers = {name: LogVectorOutput(systems[system].GetOutputPort(port), builder, log_period)
               for name, (system, port) in LOGGED.items()}
    period = scene.scenario.grasp.outcome.period
    for name in ("outcome", "contact_forces"):  # the monitor's state, sampled at its own period
        loggers[name] = LogVectorOutput(station.GetOutputPort(name), builder, period)
    return ClosedLoop(diagram=builder.Build(), station=station, controller=controller, perturbation=source,
                      loggers=loggers)


@dataclass
class RunResult:
    """One simulated run: logs (name -> (times (n,), data (k, n))), numbers, what it was."""

    name: str
    variant: str
    p_start: np.ndarray
    pushes: list
    logs: dict
    metrics: dict


def end_of_run(config: IiwaSwitchingConfig, *, outcome_config, outcome, sequencer, sequencer_context,
               pushes=()) -> Callable:
    """The end-of-run rule of :func:`simulate` (and of ``over_lcm.simulate_over_lcm``) as the ``done`` of
    ``advance_until``: True once the object is knocked (``displacement_before_close`` over the outcome's
    ``knock_distance``), an arm link touched it (``forbidden_contact``) or it is held lifted for the outcome's
    ``hold_time`` (``outcome(root_context)``: the monitor's outcome vector); or once the grasp ``sequencer`` (its
    context ``sequencer_context``) is HOLDING for the outcome's ``hold_time`` + 0.2 s without success and the last
    of ``pushes`` is over."""
    last_push = max([p.t_start + p.duration for p in pushes], default=0.0)
    knocked, forbidden, held = (OUTCOME_INDEX[k] for k in ("displacement_before_close", "forbidden_contact",
                                                           "max_held_time"))
    hold_time = outcome_config.hold_time

    def done(root_context):
        o = outcome(root_context)
        if o[knocked] > outcome_config.knock_distance or o[forbidden] > 0.5 or o[held] >= hold_time:
            return True
        stage, t_stage = sequencer_context.get_discrete_state(0).get_value()[:2]
        t = root_context.get_time()
        return bool(stage == GraspStage.HOLDING and t >= t_stage + hold_time + 0.2 and t >= last_push)

    return done


def simulate(scene: Scene, model: Model, *, p_start, q_start, pushes=(), variant: str = "generalized",
             name: str = "", max_time: float | None = None, keep_logs: bool = True,
             noise_seed: int | None = None) -> RunResult:
    """Builds the closed loop on the station, starts the arm at rest at ``q_start`` (at ``p_start``) and simulates
    until the outcome is decided: the object knocked or touched by an arm link (latched by the outcome monitor: the
    cause cannot change), held lifted for ``hold_time``, the lifted configuration held ``hold_time`` + 0.2 s without
    success, or ``max_time``. Logs every ``config.log_period`` (every 10 ms without ``keep_logs``); ``noise_seed``:
    of the station's torque noise (default its config's). The metrics:
    :func:`~.metrics.run_metrics`, the cause by ``grasp_outcome.classify_grasp`` of the monitor's outcome, the run's
    clocks and the query timing."""
    c, p_start = scene.config, np.asarray(p_start, dtype=float)
    loop = build_closed_loop(scene, model, p_start=p_start, q_start=q_start, pushes=pushes, variant=variant,
                             log_period=c.log_period if keep_logs else _BRIEF_LOG_PERIOD)
    timer = SampleTimer(loop.gpr_query)
    simulator = make_simulator(loop.diagram)
    context = simulator.get_mutable_context()
    set_arm_positions(loop.station, context, q=q_start)
    seed_station_noise(loop.station, context, seed=scene.scenario.arm.torque_noise.seed if noise_seed is None
                       else noise_seed)
    outcome_config = scene.scenario.grasp.outcome
    done = end_of_run(c, outcome_config=outcome_config, outcome=loop.outcome, sequencer=loop.sequencer,
                      sequencer_context=loop.sequencer.GetMyContextFromRoot(context), pushes=pushes)
    advanced = advance_until(simulator, t_final=c.max_time if max_time is None else float(max_time), done=done,
                             check_period=0.05)
    logs = loop.logs(context)
    t_state, x_state = logs["state"]
    logs["query"] = (t_state.copy(), scene.kin.fk(x_state[:scene.kin.dof].T).T)  # the grasp point, recomputed
    outcome = loop.outcome(context)
    cause = classify_grasp(outcome, config=outcome_config)
    metrics = run_metrics(scene, logs, outcome=outcome_dict(outcome), cause=cause, start_side=int(scene.side_of(p_start)),
                          pushes=list(pushes), plan_held_while_pushed=switching_variant(variant).restart_on_release)
    source = loop.perturbation  # where the pushes really were (a push that ends at its plane ends early)
    source_context = source.GetMyContextFromRoot(context)
    windows, reached = source.windows(source_context), source.reached_plane(source_context)
    metrics.update({"push_windows": [list(w) for w in windows],
                    "push_reached_plane": any(reached) if source.ends_at_plane else None})
    timing = np.asarray(timer.sample_ns, dtype=float)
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


def _worker_setup(config: IiwaSwitchingConfig, model: Model, scenario_yaml: str | None = None):
    """The worker's (Scene, model); the scenario from its YAML text when given (a scenario edited in Python)."""
    scenario = None if scenario_yaml is None else yaml_load_typed(schema=Scenario, data=scenario_yaml)
    return Scene(config, scenario=scenario), model


def _batch_job(spec: dict, seed: int):
    """One campaign run (the start and push of (family, index), the variant), its logs only when ``keep_logs``;
    or one demonstration replay."""
    scene, model = worker_state()
    if spec["kind"] == "demo_replay":
        return replay_demonstration(scene, spec["side"], spec["index"])
    run = sample_run(scene, model, spec["family"], spec["index"], switcher=scene.config.switcher)
    return simulate(scene, model, p_start=run.p_start, q_start=run.q_start, pushes=run.pushes,
                    variant=spec["variant"], name=f"{spec['family']} {spec['index']}", keep_logs=spec["keep_logs"],
                    noise_seed=noise_seed(scene, spec["family"], spec["index"]))


def noise_seed(scene: Scene, family: str, index: int) -> int:
    """The torque noise's seed of run (family, index): the same for every variant, different per run."""
    return int(np.random.SeedSequence([scene.scenario.arm.torque_noise.seed, scene.config.campaign.seed,
                                       FAMILY_CODES[family], index]).generate_state(1)[0] % (2 ** 31))


def run_jobs(config: IiwaSwitchingConfig, model: Model, specs: list, *, processes: int | None = None,
             progress: bool | Callable = True, client=None, scenario=None):
    """Runs the jobs with ``drake_dmp.batch.run_batch`` (a Scene and the model once per worker) on ``client`` (a dask
    Client) or ``processes`` local processes (default ``config.processes``); ``scenario``: the scene's scenario
    (default ``config.scenario`` loaded by each worker)."""
    extra = {} if client is None else {"client": client}
    return run_batch(_batch_job, specs, seed=config.campaign.seed,
                     processes=config.processes if processes is None else processes,
                     setup=_worker_setup,
                     setup_args=(config, model, None if scenario is None else yaml_dump_typed(scenario)), progress=progress, label="iiwa 3.3", **extra)
