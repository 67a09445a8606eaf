"""The diagram of the Drake run (built by :mod:`drake_dmp.systems.builders` only), one query
through it, and the Meshcat replay of several queries."""

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from drake_dmp.dmp import rollout
from drake_dmp.experiments.sim_drake_run import metrics
from drake_dmp.experiments.sim_drake_run.config import SimDrakeRunConfig
from drake_dmp.experiments._plotting import box_edges
from drake_dmp.robots import HOAP3_RIGHT_HAND_FRAME

__all__ = ["QueryRun", "simulate_query", "record_replay", "replay_publish_period"]

REPLAY_GRID = 0.25
"""Replay start times are multiples of this (s)."""


@dataclass
class QueryRun:
    """One query run through the diagram: logs resampled on the plant steps and the numbers.

    ``t`` (n,), ``q`` / ``q_desired`` / ``q_rollout`` (n, 4) joints, ``p`` / ``p_desired`` (n, 3)
    hand positions in R from the plant's kinematics, ``p_true`` (n, 3) the true minimum-jerk
    hand path at the same times (at the target after its duration), ``actuation`` (n, 4);
    ``reach`` the true reach (:class:`sim_generalization.Reach`), ``params`` the generalized
    DMP, ``gains`` the constant gains of the diagram (stiffness, damping), ``numbers`` its
    entries of the results, ``replay`` the :class:`~drake_dmp.systems.builders.MeshcatReplay`
    of a run recorded into a Meshcat (else None).
    """

    query: np.ndarray
    params: object
    reach: object
    t: np.ndarray
    q: np.ndarray
    q_desired: np.ndarray
    q_rollout: np.ndarray
    p: np.ndarray
    p_desired: np.ndarray
    p_true: np.ndarray
    actuation: np.ndarray
    gains: dict
    numbers: dict
    replay: object = None


def replay_publish_period(config: SimDrakeRunConfig) -> float:
    """About 1/64 s, a whole number of plant steps."""
    h = config.loop.time_step
    return max(1, round(1.0 / 64.0 / h)) * h


def _gains(handles, context) -> dict:
    """The constant stiffness and damping the diagram's sources give."""
    out = {}
    for name in ("stiffness", "damping"):
        source = getattr(handles.arm, f"{name}_source")
        out[name] = np.array(source.get_output_port().Eval(source.GetMyContextFromRoot(context)),
                             dtype=float).tolist()
    return out


def simulate_query(setup, query, *, config: SimDrakeRunConfig | None = None, meshcat=None,
                   previous_replay=None, t_start: float = 0.0) -> QueryRun:
    """Runs one query through the closed loop from the training start configuration.

    The diagram is ``builders.build_closed_loop(config.loop)`` (arm, impedance controller,
    GPR -> DMP chain, loggers), with ``builders.add_meshcat_replay`` starting a recording in
    ``meshcat`` or going on with the recording of ``previous_replay`` (a ``QueryRun.replay``)
    when one is given. The arm is set to ``setup.theta_start`` at rest, the DMP's state to the same
    start, the context time to ``t_start`` (a Meshcat recording of several reaches), and the
    diagram is advanced by ``builders.advance_until`` for tau + ``config.settle_time``.
    """
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.systems.builders import (add_meshcat_replay, advance_until, build_closed_loop,
                                            make_simulator, set_arm_state)
    config = config or SimDrakeRunConfig()
    config.validate()
    query = np.asarray(query, dtype=float).reshape(3)
    mpg = setup.mpg(config.n_basis)
    params = mpg.query(query)
    reach = setup.reach(query)
    h = config.loop.time_step
    n_steps = int(round((params.tau + config.settle_time) / h))
    duration = n_steps * h

    t0 = time.perf_counter()
    builder = DiagramBuilder()
    handles = build_closed_loop(builder, config=config.loop, mpg=mpg, query=query)
    replay = None
    if previous_replay is not None:
        replay = add_meshcat_replay(builder, scene_graph=handles.scene_graph, previous=previous_replay)
    elif meshcat is not None:
        replay = add_meshcat_replay(builder, scene_graph=handles.scene_graph, meshcat=meshcat,
                                    publish_period=replay_publish_period(config))
    diagram = builder.Build()
    simulator = make_simulator(diagram, config=config.loop.simulator)
    context = simulator.get_mutable_context()
    context.SetTime(t_start)
    set_arm_state(handles.arm, context, q=setup.theta_start)
    handles.dmp.SetInitialState(handles.dmp.GetMyMutableContextFromRoot(context), y0=setup.theta_start)
    simulator.Initialize()
    build_s = time.perf_counter() - t0
    advanced = advance_until(simulator, t_final=t_start + duration, check_period=duration, initialize=False)
    if replay is not None:
        replay.publish(context)  # the final pose at the end of the recording
    logs = handles.logs(context)

    n = n_steps + 1

    def steps(name):
        return metrics.on_steps(logs[name].sample_times(), logs[name].data(), t_start, h, n)

    state = steps("state")
    q, q_desired = state[:, :4], steps("q_desired")
    missing = int(np.isnan(state).any(axis=1).sum() + np.isnan(q_desired).any(axis=1).sum())
    if missing:
        raise RuntimeError(f"simulate_query: {missing} plant steps were not logged")
    t = np.arange(n) * h
    _, q_rollout, _, _ = rollout(params, dt=h, duration=duration, y0=setup.theta_start)
    p = handles.arm.frame_positions(HOAP3_RIGHT_HAND_FRAME, q) - setup.p_CR
    p_desired = handles.arm.frame_positions(HOAP3_RIGHT_HAND_FRAME, q_desired) - setup.p_CR
    p_goal = handles.arm.frame_positions(HOAP3_RIGHT_HAND_FRAME, params.g[None])[0] - setup.p_CR
    p_true = np.stack([np.interp(t, reach.t, reach.p[:, i]) for i in range(3)], axis=1)
    actuation = steps("actuation")
    numbers = metrics.query_numbers(
        query=query, params=params, reach_duration=reach.duration, duration=duration, q=q, q_desired=q_desired,
        q_rollout=q_rollout, p=p, p_desired=p_desired, p_goal=p_goal, p_true=p_true, p_numpy=setup.fk(q),
        actuation=actuation, dmp_params=steps("dmp_params"), theta_start=setup.theta_start,
        wall_s=advanced.wall_seconds, build_s=build_s)
    return QueryRun(query=query, params=params, reach=reach, t=t, q=q, q_desired=q_desired,
                    q_rollout=q_rollout, p=p, p_desired=p_desired, p_true=p_true, actuation=actuation,
                    gains=_gains(handles, context), numbers=numbers, replay=replay)


# ============================================================================================
# Meshcat replay
# ============================================================================================


def _start_meshcat():
    """(meshcat, None) or (None, reason)."""
    try:
        from pydrake.geometry import StartMeshcat
        return StartMeshcat(), None
    except Exception as err:  # noqa: BLE001 -- any failure to open a local port skips the replay
        return None, f"{type(err).__name__}: {err}"


def _draw_scene(meshcat, setup, runs: list[QueryRun]) -> None:
    from pydrake.geometry import Rgba, Sphere
    from pydrake.math import RigidTransform
    p_CR = setup.p_CR
    meshcat.SetProperty("/Grid", "visible", False)  # z = 0 of C is shoulder height, through the box
    edges = box_edges(setup.box_lo + p_CR, setup.box_hi + p_CR)
    meshcat.SetLineSegments("/task/training_box", np.ascontiguousarray(edges[:, 0].T),
                            np.ascontiguousarray(edges[:, 1].T), 1.0, Rgba(0.5, 0.5, 0.5, 1.0))
    meshcat.SetObject("/task/start", Sphere(0.004), Rgba(0.1, 0.1, 0.1, 1.0))
    meshcat.SetTransform("/task/start", RigidTransform(setup.start + p_CR))
    for k, r in enumerate(runs):
        meshcat.SetObject(f"/task/target_{k}", Sphere(0.005), Rgba(0.85, 0.1, 0.1, 1.0))
        meshcat.SetTransform(f"/task/target_{k}", RigidTransform(r.query + p_CR))
        meshcat.SetLine(f"/task/true_path_{k}", np.asfortranarray((r.reach.p + p_CR).T), 2.0,
                        Rgba(0.12, 0.47, 0.71, 1.0))
        meshcat.SetLine(f"/task/hand_path_{k}", np.asfortranarray((r.p[::5] + p_CR).T), 2.0,
                        Rgba(0.17, 0.63, 0.17, 1.0))
    centre = 0.5 * (setup.box_lo + setup.box_hi) + p_CR
    try:
        meshcat.SetCameraPose(centre + np.array([0.45, -0.55, 0.30]), centre + np.array([-0.05, 0.0, -0.03]))
    except Exception:  # noqa: BLE001 -- an older Meshcat without SetCameraPose keeps its default view
        pass


def record_replay(setup, runs: list[QueryRun], config: SimDrakeRunConfig, path, *,
                  progress: Callable[[str], None] | None = None) -> dict:
    """Simulates ``runs``' queries again, each in a diagram with ``builders.add_meshcat_replay``
    recording into one Meshcat (reach k starts at a time offset, so they play one after the
    other), and writes the self-contained page to ``path``. Returns its numbers; ``available``
    is False (with the reason in ``note``) if Meshcat could not start."""
    progress = progress or (lambda line: None)
    path = Path(path)
    meshcat, reason = _start_meshcat()
    if meshcat is not None and not runs:
        raise ValueError("record_replay: no runs to replay")
    if meshcat is None:
        note = f"Meshcat could not start ({reason}); no replay written."
        progress(f"[sim_drake_run] {note}")
        return {"available": False, "note": note, "file": None}
    t0 = time.perf_counter()
    try:
        _draw_scene(meshcat, setup, runs)
        t_start, starts, replay_diff, rtfs, again = 0.0, [], [], [], None
        for r in runs:
            starts.append(t_start)
            again = simulate_query(setup, r.query, config=config, meshcat=meshcat if again is None else None,
                                   previous_replay=None if again is None else again.replay, t_start=t_start)
            replay_diff.append(float(np.abs(again.q - r.q).max()))
            rtfs.append(again.numbers["realtime_factor"])
            # The next start on a grid of 0.25 s (a binary fraction): the periodic events of the
            # plant and the loggers then fall on t_start + k h as from t = 0, and the replay
            # repeats the run to round-off (an offset like 2.126 s shifts the first step).
            t_next = t_start + again.numbers["simulated_s"] + config.meshcat_gap
            t_start = REPLAY_GRID * math.ceil(t_next / REPLAY_GRID - 1e-9)
        size = again.replay.save_html(path)  # the recording of all the diagrams
        html_ok = "meshcat" in path.read_text(encoding="utf-8").lower()
    finally:
        del meshcat
    ok = size > 100_000 and html_ok
    note = (f"{len(runs)} reaches recorded ({t_start:.2f} s of animation) and written as a static page of "
            f"{size / 1e6:.1f} MB.")
    if not ok:
        note += " The page looks empty (small, or no 'meshcat' in it)."
    progress(f"[sim_drake_run] Meshcat replay: {path.name}, {size / 1e6:.1f} MB, "
             f"{time.perf_counter() - t0:.1f} s")
    return {"available": True, "file": path.name, "bytes": size, "valid": ok, "note": note,
            "start_times_s": starts, "replay_vs_run_max_joint_diff_rad": float(max(replay_diff)),
            "replay_realtime_factor_min": float(min(rtfs)),
            "seconds": time.perf_counter() - t0}
