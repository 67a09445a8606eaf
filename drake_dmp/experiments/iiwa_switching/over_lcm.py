"""Sec. 3.3 on the grasp station through Drake's iiwa LCM interface: the same runs as :func:`.loop.simulate`
with the controller and the station in two halves that talk only LCM (``builders.lcm.add_iiwa_lcm_loop``), and the
two side by side. ``drake-dmp iiwa-switching --lcm memq://`` calls :func:`compare_over_lcm`.

The two halves run in one diagram under one Simulator on one ``DrakeLcm("memq://")`` (lockstep, deterministic); the
controller half is the diagram ``drake-dmp iiwa-controller`` runs alone against a robot or another process.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from drake_dmp.experiments.iiwa_switching.loop import end_of_run, simulate
from drake_dmp.experiments.iiwa_switching.scene import Scene
from drake_dmp.experiments.iiwa_switching.training import Model

__all__ = ["controller_arguments", "build_over_lcm", "simulate_over_lcm", "grasp_error", "compare_over_lcm"]


def controller_arguments(scene: Scene, model: Model, *, p_start, q_start, variant: str = "generalized") -> dict:
    """The keyword arguments of ``builders.lcm.add_iiwa_controller_lcm`` for the experiment's loop (the same as
    :func:`.loop.build_closed_loop` gives ``add_switching_primitives``)."""
    from drake_dmp import robots

    c = scene.config
    return dict(mpgs=model.mpgs, query_bounds=model.query_bounds, p_WO=scene.p_WO, frame_name=robots.IIWA_GRASP_FRAME,
                initial_query=np.asarray(p_start, dtype=float), q_start=np.asarray(q_start, dtype=float),
                query_period=c.query_period, hysteresis=c.selector_hysteresis, variant=variant,
                grasp_sequence=c.grasp, switcher_config=c.switcher)


def build_over_lcm(scene: Scene, model: Model, *, lcm, p_start, q_start, pushes=(), variant: str = "generalized",
                   lcm_config=None, status_drop=()):
    """(diagram, ``IiwaLcmLoopHandles``): the station half on the experiment's grasp station and the controller half,
    in one diagram on ``lcm``."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.station import grasp_station_config
    from drake_dmp.systems.builders.lcm import add_iiwa_lcm_loop

    c, builder = scene.config, DiagramBuilder()
    handles = add_iiwa_lcm_loop(builder, lcm=lcm, pushes=pushes, config=lcm_config, station_config=grasp_station_config(scene.scenario),
                                status_drop=status_drop, station_log_period=c.log_period, log_period=c.log_period,
                                **controller_arguments(scene, model, p_start=p_start, q_start=q_start, variant=variant))
    return builder.Build(), handles


def grasp_error(scene: Scene, logs: dict) -> float:
    """m: the grasp point's distance from the object's centre when the gripper starts closing (NaN if it never
    does). ``logs``: ``state`` (the arm's [q; v]), ``object_state`` (13: quaternion, p_WO, ...), ``stage``."""
    from drake_dmp.analysis import switch_times

    t, stage = logs["stage"][0], logs["stage"][1][0]
    t_close = next((tt for tt, _, v in switch_times(t, stage) if v == 1.0), None)
    if t_close is None:
        return float("nan")
    (t_x, x), (t_o, o) = logs["state"], logs["object_state"]
    q = x[:scene.kin.dof, min(int(np.searchsorted(t_x, t_close)), len(t_x) - 1)]
    p_object = o[4:7, min(int(np.searchsorted(t_o, t_close)), len(t_o) - 1)]
    return float(np.linalg.norm(scene.kin.fk(q) - p_object))


def simulate_over_lcm(scene: Scene, model: Model, *, p_start, q_start, pushes=(), variant: str = "generalized",
                      lcm_url: str = "memq://", lcm_config=None, max_time: float | None = None,
                      status_drop=(), noise_seed: int | None = None) -> dict:
    """One run of :func:`.loop.simulate`'s kind through the two LCM halves, ended by the same rule; returns its
    numbers (the keys of :func:`~.metrics.run_metrics` computed from the controller's and the station's logs, the
    run's pushes deciding "triggered", plus ``grasp_error_m``, ``cpu_s``, ``wall_s``, ``sim_time_s``, ``holds``) and,
    under ``"logs"``, the logs (name -> (t, data)). ``noise_seed``: of the station's torque noise (default its
    config's), as :func:`.loop.simulate`'s: the same seed gives the same noise samples in both."""
    from pydrake.lcm import DrakeLcm

    from drake_dmp.experiments.iiwa_switching.metrics import run_metrics
    from drake_dmp.grasp_outcome import classify_grasp, outcome_dict
    from drake_dmp.systems.builders import advance_until, make_simulator, switching_variant

    if not lcm_url.startswith("memq://"):
        raise ValueError(f"simulate_over_lcm: both halves run in this process, so the LCM must be memq://, got "
                         f"{lcm_url!r} (run drake-dmp iiwa-controller --lcm-url URL for another process)")
    c, p_start = scene.config, np.asarray(p_start, dtype=float)
    diagram, handles = build_over_lcm(scene, model, lcm=DrakeLcm(lcm_url), p_start=p_start, q_start=q_start,
                                      pushes=pushes, variant=variant, lcm_config=lcm_config, status_drop=status_drop)
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    handles.prime(context)  # seeds the noise with the config's seed and publishes the status at t = 0
    grasp = handles.station.grasp_station
    if noise_seed is not None:  # another seed: the first status again, with this seed's noise
        grasp.seed_noise(context, seed=noise_seed)
        publisher = handles.station.status_publisher
        publisher.ForcedPublish(publisher.GetMyContextFromRoot(context))
        handles.station.lcm_interface.HandleSubscriptions(0)
    monitor_context = grasp.monitor.GetMyContextFromRoot(context)
    sequencer = handles.controller.sequencer
    sequencer_context = sequencer.GetMyContextFromRoot(context)
    outcome_config = grasp.config.outcome
    done = end_of_run(c, outcome_config=outcome_config, outcome=lambda root: grasp.outcome_port.Eval(monitor_context),
                      sequencer=sequencer, sequencer_context=sequencer_context, pushes=pushes)  # loop.simulate's rule
    advanced = advance_until(simulator, t_final=c.max_time if max_time is None else float(max_time), done=done,
                             check_period=0.05)
    logs = {key: (log.sample_times().copy(), log.data().copy())
            for key, log in handles.controller.logs(context).items()}
    station = {key: (log.sample_times().copy(), log.data().copy()) for key, log in handles.station.logs(context).items()}
    logs["controller_state"] = logs.pop("state")
    logs.update(state=station["state"], object_state=station["object_state"], force_W=station["force_W"],
                station_tau_external=station["tau_external"], outcome=station["outcome"])
    t_state, x_state = logs["state"]
    logs["query"] = (t_state.copy(), scene.kin.fk(x_state[:scene.kin.dof].T).T)
    outcome = grasp.outcome_port.Eval(monitor_context)
    cause = classify_grasp(outcome, config=outcome_config)
    numbers = run_metrics(scene, logs, outcome=outcome_dict(outcome), cause=cause, start_side=int(scene.side_of(p_start)),
                          pushes=list(pushes), plan_held_while_pushed=switching_variant(variant).restart_on_release)
    source = handles.station.perturbation  # where the pushes really were (a push that ends at its plane ends early)
    source_context = source.GetMyContextFromRoot(context)
    numbers.update(push_windows=[list(w) for w in source.windows(source_context)],
                   push_reached_plane=any(source.reached_plane(source_context)) if source.ends_at_plane else None)
    hold = logs["hold"][1][0]
    numbers.update(grasp_error_m=grasp_error(scene, logs), cpu_s=advanced.cpu_seconds, wall_s=advanced.wall_seconds,
                   sim_time_s=float(context.get_time()), holds=int(np.count_nonzero(np.diff(hold) > 0.5)),
                   logs=logs)
    return numbers


#: The numbers :func:`compare_over_lcm` puts side by side.
COMPARED = ("cause", "campaign_cause", "triggered", "t_low", "t_release", "primitive_switches", "start_side",
            "final_active", "t_close", "grasp_error_m", "peak_tau_ext_nm", "outcome", "push_windows",
            "push_reached_plane", "sim_time_s", "cpu_s")


def compare_over_lcm(scene: Scene, model: Model, *, families=("no_push", "cross_side"), index: int = 0,
                     variant: str = "generalized", lcm_url: str = "memq://", lcm_config=None,
                     progress: Callable[[str], None] = print) -> list[dict]:
    """Run ``index`` of each campaign family (``campaign.sample_run``: its start and push) directly
    (:func:`.loop.simulate`) and through the LCM halves (:func:`simulate_over_lcm`), both with the campaign's torque
    noise seed of that run (``loop.noise_seed``); returns one row per family: ``{"family", "index", "variant",
    "direct": {...}, "lcm": {...}}`` with the :data:`COMPARED` numbers (``lcm`` also ``holds``: the watchdog's holds),
    and prints them."""
    from drake_dmp.experiments.iiwa_switching.campaign import sample_run
    from drake_dmp.experiments.iiwa_switching.loop import noise_seed

    rows = []
    for family in families:
        run = sample_run(scene, model, family, index, switcher=scene.config.switcher)
        seed = noise_seed(scene, family, index)
        direct = simulate(scene, model, p_start=run.p_start, q_start=run.q_start, pushes=run.pushes, variant=variant,
                          name=f"{family} {index}", noise_seed=seed)
        numbers = dict(direct.metrics)
        numbers["grasp_error_m"] = grasp_error(scene, direct.logs)
        over = simulate_over_lcm(scene, model, p_start=run.p_start, q_start=run.q_start, pushes=run.pushes,
                                 variant=variant, lcm_url=lcm_url, lcm_config=lcm_config, noise_seed=seed)
        row = {"family": family, "index": index, "variant": variant,
               "direct": {k: numbers.get(k) for k in COMPARED}, "lcm": {k: over.get(k) for k in COMPARED}}
        row["lcm"]["holds"] = over["holds"]
        rows.append(row)
        for kind in ("direct", "lcm"):
            r = row[kind]
            progress(f"[3.3 over LCM] {family} {index} {kind:6s}: {r['cause']}, LOW at {_times(r['t_low'])}, "
                     f"released at {_times(r['t_release'])}, {r['primitive_switches']} primitive switch(es), closing "
                     f"at {r['t_close']:.3f} s, grasp error {1e3 * r['grasp_error_m']:.1f} mm, {r['cpu_s']:.1f} CPU s")
    return rows


def _times(values) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "] s"
