"""The closed loop of Sec. 3.3 on the grasp station (``builders.add_grasp_station`` + ``add_switching_primitives``),
one run of it (:func:`simulate`), and the campaign's batch of jobs."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drake_dmp.analysis import MethodTimer, summary_statistics
from drake_dmp.experiments.iiwa_switching.config import VARIANTS, IiwaSwitchingConfig, grasp_config, station_config
from drake_dmp.experiments.iiwa_switching.scene import Scene
from drake_dmp.experiments.iiwa_switching.training import Model

__all__ = ["RunResult", "SampleTimer", "station_config", "grasp_config", "build_closed_loop", "end_of_run",
           "simulate", "run_jobs"]


#: The log period of a run whose logs are not kept (its metrics need the mode, stage and path at 10 ms only).
_BRIEF_LOG_PERIOD = 0.01


class SampleTimer:
    """Wall and CPU time (ns) of every sample of a ``SampledGprQuerySystem`` (``sample_ns``, ``sample_cpu_ns``), wall
    time of its MPG calls (``mpg_ns``): ``analysis.MethodTimer`` on ``_sample``, ``_predict`` (before initializing)."""

    def __init__(self, system):
        sample, mpg = MethodTimer(system, "_sample", cpu=True), MethodTimer(system, "_predict")
        self.sample_ns, self.sample_cpu_ns, self.mpg_ns = sample.wall_ns, sample.cpu_ns, mpg.wall_ns


def build_closed_loop(scene: Scene, model: Model, *, p_start, q_start, pushes=(), variant: str = "generalized",
                      log_period: float | None = None):
    """(diagram, loop handles, station handles, extra loggers): the grasp station (SAP plant with the arm, gripper,
    table and object; controller and observer on the control plant) under ``builders.add_switching_primitives``
    (``variant``: :data:`~.config.VARIANTS`) with the grasp sequence; the outcome, the object's and the fingers'
    states and the grip force logged every ``log_period`` (default ``config.log_period``; pictures and replays are
    made from these logs: :mod:`.render`)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from drake_dmp import robots
    from drake_dmp.systems.builders import add_switching_primitives
    from drake_dmp.systems.builders.station import add_grasp_station

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    c, builder = scene.config, DiagramBuilder()
    log_period = c.log_period if log_period is None else float(log_period)
    station = add_grasp_station(builder, config=station_config(c), q_start=q_start, constant_gains=False)
    loop = add_switching_primitives(
        builder, arm=station.arm, mpgs=model.mpgs, query_bounds=model.query_bounds, p_WO=scene.p_WO,
        frame_name=robots.IIWA_GRASP_FRAME, initial_query=p_start, q_start=q_start,
        query_period=c.query_period, hysteresis=c.selector_hysteresis, pushes=pushes, variant=variant,
        grasp_sequence=grasp_config(c), log_period=log_period)
    builder.Connect(loop.gripper_command_port, station.gripper_command_input)
    extra = {"outcome": LogVectorOutput(station.outcome_port, builder, station.config.outcome.period),
             # The monitor's per-link contact forces on the object: its state, sampled at its own period.
             "contact_forces": LogVectorOutput(station.contact_forces_port, builder, station.config.outcome.period),
             **{name: LogVectorOutput(port, builder, log_period) for name, port in (
                 ("object_state", station.object_state_port), ("gripper_state", station.gripper_state_port),
                 ("grip_force", station.grip_force_port))}}
    return builder.Build(), loop, station, extra


@dataclass
class RunResult:
    """One simulated run: logs (name -> (times (n,), data (k, n))), numbers, what it was."""

    name: str
    variant: str
    p_start: np.ndarray
    pushes: list
    logs: dict
    metrics: dict


def end_of_run(config: IiwaSwitchingConfig, *, station, monitor_context, sequencer_context,
               pushes=()) -> Callable:
    """The end-of-run rule of :func:`simulate` (and of ``over_lcm.simulate_over_lcm``) as the ``done`` of
    ``advance_until``: True once the object is knocked (``displacement_before_close`` over the outcome's
    ``knock_distance``), an arm link touched it (``forbidden_contact``) or it is held lifted for the outcome's
    ``hold_time``, read from the grasp ``station``'s outcome port in ``monitor_context``; or once the grasp
    sequencer (its state in ``sequencer_context``) is HOLDING for ``config.hold_time`` + 0.2 s without success and
    the last of ``pushes`` is over."""
    from drake_dmp.grasp_outcome import OUTCOME_INDEX
    from drake_dmp.systems.grasp_sequence import GraspStage

    outcome_config = station.config.outcome
    last_push = max([p.t_start + p.duration for p in pushes], default=0.0)
    knocked, forbidden, held = (OUTCOME_INDEX[k] for k in ("displacement_before_close", "forbidden_contact",
                                                           "max_held_time"))

    def done(root_context):
        o = station.outcome_port.Eval(monitor_context)
        if o[knocked] > outcome_config.knock_distance or o[forbidden] > 0.5 or o[held] >= outcome_config.hold_time:
            return True
        stage, t_stage = sequencer_context.get_discrete_state(0).get_value()[:2]
        t = root_context.get_time()
        return bool(stage == GraspStage.HOLDING and t >= t_stage + config.hold_time + 0.2 and t >= last_push)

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
    from drake_dmp.experiments.iiwa_switching.metrics import run_metrics
    from drake_dmp.grasp_outcome import classify_grasp, outcome_dict
    from drake_dmp.systems.builders import advance_until, make_simulator, set_arm_state
    from drake_dmp.systems.builders.switching import switching_variant

    c, p_start = scene.config, np.asarray(p_start, dtype=float)
    diagram, loop, station, extra = build_closed_loop(
        scene, model, p_start=p_start, q_start=q_start, pushes=pushes, variant=variant,
        log_period=c.log_period if keep_logs else _BRIEF_LOG_PERIOD)
    timer = SampleTimer(loop.gpr_query)
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(loop.arm, context, q=q_start)
    station.seed_noise(context, seed=noise_seed)  # the torque noise's seed (default the station config's)
    monitor_context = station.monitor.GetMyContextFromRoot(context)
    sequencer_context = loop.sequencer.GetMyContextFromRoot(context)
    outcome_config = station.config.outcome
    done = end_of_run(c, station=station, monitor_context=monitor_context, sequencer_context=sequencer_context,
                      pushes=pushes)
    advanced = advance_until(simulator, t_final=c.max_time if max_time is None else float(max_time), done=done,
                             check_period=0.05)
    logs = {key: (log.sample_times().copy(), log.data().copy()) for key, log in loop.logs(context).items()}
    logs.update({key: (sink.FindLog(context).sample_times().copy(), sink.FindLog(context).data().copy())
                 for key, sink in extra.items()})
    t_state, x_state = logs["state"]
    logs["query"] = (t_state.copy(), scene.kin.fk(x_state[:scene.kin.dof].T).T)  # the grasp point, recomputed
    outcome = station.outcome_port.Eval(monitor_context)
    cause = classify_grasp(outcome, config=outcome_config)
    metrics = run_metrics(c, logs, outcome=outcome_dict(outcome), cause=cause, start_side=int(scene.side_of(p_start)),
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


def _worker_setup(config: IiwaSwitchingConfig, model: Model):
    return Scene(config), model


def _batch_job(spec: dict, seed: int):
    """One campaign run (the start and push of (family, index), the variant), its logs only when ``keep_logs``;
    or one demonstration replay."""
    from drake_dmp.batch import worker_state
    from drake_dmp.experiments.iiwa_switching.campaign import sample_run
    from drake_dmp.systems.gains import default_iiwa_switcher_config

    scene, model = worker_state()
    if spec["kind"] == "demo_replay":
        from drake_dmp.experiments.iiwa_switching.demo_check import replay_demonstration

        return replay_demonstration(scene, spec["side"], spec["index"])
    run = sample_run(scene, model, spec["family"], spec["index"], switcher=default_iiwa_switcher_config())
    return simulate(scene, model, p_start=run.p_start, q_start=run.q_start, pushes=run.pushes,
                    variant=spec["variant"], name=f"{spec['family']} {spec['index']}", keep_logs=spec["keep_logs"],
                    noise_seed=noise_seed(scene.config, spec["family"], spec["index"]))


def noise_seed(config: IiwaSwitchingConfig, family: str, index: int) -> int:
    """The torque noise's seed of run (family, index): the same for every variant, different per run."""
    from drake_dmp.experiments.iiwa_switching.campaign import FAMILY_CODES

    return int(np.random.SeedSequence([config.station.torque_noise.seed, config.campaign.seed, FAMILY_CODES[family],
                                       index]).generate_state(1)[0] % (2 ** 31))


def run_jobs(config: IiwaSwitchingConfig, model: Model, specs: list, *, processes: int | None = None,
             progress: bool | Callable = True, client=None):
    """Runs the jobs with ``drake_dmp.batch.run_batch`` (a Scene and the model once per worker) on ``client`` (a dask
    Client) or ``processes`` local processes (default ``config.processes``)."""
    from drake_dmp.batch import run_batch

    extra = {} if client is None else {"client": client}
    return run_batch(_batch_job, specs, seed=config.campaign.seed,
                     processes=config.processes if processes is None else processes,
                     setup=_worker_setup, setup_args=(config, model), progress=progress, label="iiwa 3.3", **extra)
