"""Sec. 3.3 on the grasp station through Drake's iiwa LCM interface: the same runs as :func:`.loop.simulate`
with the simulated station behind the robot's LCM messages (:func:`drake_dmp.station.make_hardware_sim`) and the same
controller on the station's LCM interface (``make_station(scenario, hardware=True)``), and the two side by side.
``drake-dmp iiwa-switching --lcm memq://`` calls :func:`compare_over_lcm`.

Both run in one diagram under one Simulator on one ``DrakeLcm("memq://")`` (lockstep, deterministic); against a robot
the controller and the interface run alone in their own process.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp.analysis import switch_times
from drake_dmp.controller import switching_variant
from drake_dmp.experiments.iiwa_switching.campaign import sample_run
from drake_dmp.experiments.iiwa_switching.loop import controller_config, end_of_run, noise_seed, simulate
from drake_dmp.experiments.iiwa_switching.metrics import run_metrics
from drake_dmp.experiments.iiwa_switching.scene import Scene
from drake_dmp.experiments.iiwa_switching.training import Model
from drake_dmp.grasp_outcome import classify_grasp, outcome_dict
from drake_dmp.station import prime_hardware_sim, seed_station_noise, set_arm_positions
from drake_dmp.station_loop import add_station_loop
from drake_dmp.systems.builders import advance_until, make_simulator

__all__ = ["build_over_lcm", "simulate_over_lcm", "grasp_error", "compare_over_lcm"]


def build_over_lcm(scene: Scene, model: Model, *, lcm, p_start, q_start, pushes=(), variant: str = "generalized",
                   lcm_config=None, status_drop=()) -> dict:
    """The run of :func:`.loop.build_closed_loop` with the station behind LCM, in one diagram on ``lcm``:
    the hardware sim (:func:`drake_dmp.station.make_hardware_sim`: the simulated station speaking the iiwa's and the
    gripper's messages), the station's LCM interface (``make_station(scenario, hardware=True)``) and the same
    controller (:func:`drake_dmp.controller.make_dmp_controller`, its loop and switcher at the status period, holding
    the arm when the status stops) connected to the interface by port names; one ``LcmInterfaceSystem``.
    ``status_drop``: (t_start, duration) windows whose status messages are lost (the hardware sim publishes on
    ``<status_channel>_STATION`` and an :class:`~drake_dmp.systems.lcm.LcmChannelRelay` copies the others).
    Returns the parts: ``diagram``, ``hardware_sim``, ``interface``, ``controller``, ``perturbation``, ``relay``,
    ``loggers`` (name -> sink) and ``lcm``."""
    c, builder = scene.config, DiagramBuilder()
    loop = add_station_loop(builder, scenario=scene.scenario, mpgs=model.mpgs, query_bounds=model.query_bounds,
                            controller_config=controller_config(scene, p_start=p_start, q_start=q_start,
                                                                variant=variant),
                            pushes=pushes, lcm=lcm, lcm_config=lcm_config, status_drop=status_drop)
    sim, interface, controller, source = loop.station, loop.interface, loop.controller, loop.perturbation
    sinks = {}
    for name, (system, port, sample) in {
            "controller_state": (interface, "iiwa.state_estimated", c.log_period), "q_desired": (controller, "q_desired", c.log_period),
            "v_desired": (controller, "v_desired", c.log_period), "mode": (controller, "mode", c.log_period),
            "stiffness": (controller, "stiffness", c.log_period), "tau_external": (interface, "iiwa.torque_external", c.log_period),
            "torque_command": (controller, "iiwa.feedforward_torque", c.log_period), "hold": (controller, "hold", c.log_period),
            "stale": (controller, "stale", c.log_period), "primitive": (controller, "primitive", c.log_period),
            "active": (controller, "active", c.log_period), "query_used": (controller, "query_used", c.log_period),
            "phase": (controller, "phase", c.log_period), "gripper_command": (controller, "wsg.position", c.log_period),
            "stage": (controller, "stage", c.log_period), "wsg_state": (interface, "wsg.state_measured", c.log_period),
            "wsg_force": (interface, "wsg.force_measured", c.log_period), "state": (sim, "iiwa.state", c.log_period),
            "object_state": (sim, "object.state", c.log_period), "force_W": (source, "force_W", c.log_period),
            "station_tau_external": (sim, "iiwa.torque_external", c.log_period),
            "outcome": (sim, "outcome", scene.scenario.grasp.outcome.period)}.items():
        sinks[name] = LogVectorOutput(system.GetOutputPort(port), builder, sample)
    return {"diagram": builder.Build(), "hardware_sim": sim, "interface": interface, "controller": controller,
            "perturbation": source, "relay": loop.relay, "loggers": sinks, "lcm": lcm}


def grasp_error(scene: Scene, logs: dict) -> float:
    """m: the grasp point's distance from the object's centre when the gripper starts closing (NaN if it never
    does). ``logs``: ``state`` (the arm's [q; v]), ``object_state`` (13: quaternion, p_WO, ...), ``stage``."""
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
    if not lcm_url.startswith("memq://"):
        raise ValueError(f"simulate_over_lcm: both halves run in this process, so the LCM must be memq://, got "
                         f"{lcm_url!r} (run drake-dmp iiwa-controller --lcm-url URL for another process)")
    c, p_start = scene.config, np.asarray(p_start, dtype=float)
    loop = build_over_lcm(scene, model, lcm=DrakeLcm(lcm_url), p_start=p_start, q_start=q_start, pushes=pushes,
                          variant=variant, lcm_config=lcm_config, status_drop=status_drop)
    simulator = make_simulator(loop["diagram"])
    context = simulator.get_mutable_context()
    sim, controller = loop["hardware_sim"], loop["controller"]
    set_arm_positions(sim, context, q=q_start)
    seed_station_noise(sim, context, seed=scene.scenario.arm.torque_noise.seed if noise_seed is None else noise_seed)
    prime_hardware_sim(sim, context, lcm=loop["lcm"])  # the status at t = 0, as a robot's driver sends it first
    outcome_config = scene.scenario.grasp.outcome
    sequencer = controller.GetSubsystemByName("grasp_sequencer")

    def outcome(root_context):
        return sim.GetOutputPort("outcome").Eval(sim.GetMyContextFromRoot(root_context))

    done = end_of_run(c, outcome_config=outcome_config, outcome=outcome, sequencer=sequencer,
                      sequencer_context=sequencer.GetMyContextFromRoot(context), pushes=pushes)  # loop.simulate's rule
    advanced = advance_until(simulator, t_final=c.max_time if max_time is None else float(max_time), done=done,
                             check_period=0.05)
    logs = {key: (sink.FindLog(context).sample_times().copy(), sink.FindLog(context).data().copy())
            for key, sink in loop["loggers"].items()}
    t_state, x_state = logs["state"]
    logs["query"] = (t_state.copy(), scene.kin.fk(x_state[:scene.kin.dof].T).T)
    final = outcome(context)
    cause = classify_grasp(final, config=outcome_config)
    numbers = run_metrics(scene, logs, outcome=outcome_dict(final), cause=cause, start_side=int(scene.side_of(p_start)),
                          pushes=list(pushes), plan_held_while_pushed=switching_variant(variant).restart_on_release)
    source = loop["perturbation"]  # where the pushes really were (a push that ends at its plane ends early)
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
