"""One query through the diagram of the Drake run (built by :mod:`drake_dmp.systems.builders`
only), and the Meshcat replay of several queries."""

import math
import time
from collections import namedtuple
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.geometry import Rgba, Sphere, StartMeshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.dmp import rollout
from drake_dmp.experiments.sim_drake_run import metrics
from drake_dmp.experiments.sim_drake_run.config import SimDrakeRunConfig
from drake_dmp.plotting import box_edges
from drake_dmp.robots import HOAP3_RIGHT_HAND_FRAME
from drake_dmp.systems.builders import add_meshcat_replay, advance_until, build_closed_loop, make_simulator, set_arm_state

__all__ = ["QueryRun", "simulate_query", "record_replay"]

REPLAY_GRID = 0.25
"""Replay start times are multiples of this (s)."""


#: One query through the diagram, on the plant steps ``t``: joints ``q``, ``q_desired``, ``q_rollout``
#: (n, 4), hand positions in R ``p``, ``p_desired``, ``p_true`` (the true reach at the same times)
#: (n, 3), ``actuation``, the true ``reach``, the generalized ``params``, the ``gains``, the
#: ``numbers`` and the ``replay`` (a ``MeshcatReplay`` or None).
QueryRun = namedtuple("QueryRun", "query params reach t q q_desired q_rollout p p_desired p_true actuation gains "
                      "numbers replay", defaults=(None,))


def simulate_query(setup, query, *, config: SimDrakeRunConfig | None = None, meshcat=None,
                   previous_replay=None, t_start: float = 0.0) -> QueryRun:
    """One query through ``build_closed_loop(config.loop)`` from the training start at rest, from
    time ``t_start``, for tau + ``settle_time``; recording into ``meshcat``, or going on with the
    recording of ``previous_replay`` (a ``QueryRun.replay``), with ``add_meshcat_replay``."""
    config = config or SimDrakeRunConfig()
    config.validate()
    query = np.asarray(query, dtype=float).reshape(3)
    mpg = setup.mpg(config.n_basis)
    params, reach, h = mpg.query(query), setup.reach(query), config.loop.time_step
    n_steps = int(round((params.tau + config.settle_time) / h))
    duration = n_steps * h
    t0 = time.perf_counter()
    builder = DiagramBuilder()
    handles = build_closed_loop(builder, config=config.loop, mpg=mpg, query=query)
    replay = None  # else publishes every ~1/64 s, a whole number of plant steps
    if previous_replay is not None or meshcat is not None:
        replay = add_meshcat_replay(builder, scene_graph=handles.scene_graph, previous=previous_replay, **(
            {} if previous_replay is not None else {"meshcat": meshcat, "publish_period": h * max(1, round(1 / 64 / h))}))
    simulator = make_simulator(builder.Build(), config=config.loop.simulator)
    context = simulator.get_mutable_context()
    context.SetTime(t_start)
    set_arm_state(handles.arm, context, q=setup.theta_start)
    handles.dmp.SetInitialState(handles.dmp.GetMyMutableContextFromRoot(context), y0=setup.theta_start)
    simulator.Initialize()
    build_s = time.perf_counter() - t0
    advanced = advance_until(simulator, t_final=t_start + duration, check_period=duration, initialize=False)
    if replay is not None:
        replay.publish(context)  # the final pose at the end of the recording
    logs = {name: metrics.on_steps(log.sample_times(), log.data(), t_start, h, n_steps + 1)
            for name, log in handles.logs(context).items() if name in ("state", "q_desired", "actuation", "dmp_params")}
    q, q_desired = logs["state"][:, :4], logs["q_desired"]
    missing = int(np.isnan(logs["state"]).any(axis=1).sum() + np.isnan(q_desired).any(axis=1).sum())
    if missing:
        raise RuntimeError(f"simulate_query: {missing} plant steps were not logged")
    t = np.arange(n_steps + 1) * h
    _, q_rollout, _, _ = rollout(params, dt=h, duration=duration, y0=setup.theta_start)
    p, p_desired, p_goal = (handles.arm.frame_positions(HOAP3_RIGHT_HAND_FRAME, x) - setup.p_CR
                            for x in (q, q_desired, params.g[None]))
    p_true = np.stack([np.interp(t, reach.t, reach.p[:, i]) for i in range(3)], axis=1)
    numbers = metrics.query_numbers(
        query=query, params=params, reach_duration=reach.duration, duration=duration, q=q, q_desired=q_desired,
        q_rollout=q_rollout, p=p, p_desired=p_desired, p_goal=p_goal[0], p_true=p_true, p_numpy=setup.fk(q),
        actuation=logs["actuation"], dmp_params=logs["dmp_params"], theta_start=setup.theta_start,
        wall_s=advanced.wall_seconds, build_s=build_s)
    gains = {name: np.array(source.get_output_port().Eval(source.GetMyContextFromRoot(context)), dtype=float).tolist()
             for name, source in (("stiffness", handles.arm.stiffness_source), ("damping", handles.arm.damping_source))}
    return QueryRun(query=query, params=params, reach=reach, t=t, q=q, q_desired=q_desired, q_rollout=q_rollout, p=p,
                    p_desired=p_desired, p_true=p_true, actuation=logs["actuation"], gains=gains, numbers=numbers,
                    replay=replay)


def _start_meshcat():
    """(meshcat, None) or (None, reason)."""
    try:
        return StartMeshcat(), None
    except Exception as err:  # noqa: BLE001 -- any failure to open a local port skips the replay
        return None, f"{type(err).__name__}: {err}"


def _draw_scene(meshcat, setup, runs: list[QueryRun]) -> None:
    """The training box, the start, the targets (red), the true (blue) and measured (green) hand paths, in C."""
    p_CR = setup.p_CR
    meshcat.SetProperty("/Grid", "visible", False)  # z = 0 of C is shoulder height, through the box
    edges = box_edges(setup.box_lo + p_CR, setup.box_hi + p_CR)
    meshcat.SetLineSegments("/task/training_box", np.ascontiguousarray(edges[:, 0].T),
                            np.ascontiguousarray(edges[:, 1].T), 1.0, Rgba(0.5, 0.5, 0.5, 1.0))
    points = [("/task/start", setup.start, 0.004, Rgba(0.1, 0.1, 0.1, 1.0))] + [
        (f"/task/target_{k}", r.query, 0.005, Rgba(0.85, 0.1, 0.1, 1.0)) for k, r in enumerate(runs)]
    for path, point, radius, color in points:
        meshcat.SetObject(path, Sphere(radius), color)
        meshcat.SetTransform(path, RigidTransform(point + p_CR))
    for k, r in enumerate(runs):
        meshcat.SetLine(f"/task/true_path_{k}", np.asfortranarray((r.reach.p + p_CR).T), 2.0, Rgba(0.12, 0.47, 0.71, 1))
        meshcat.SetLine(f"/task/hand_path_{k}", np.asfortranarray((r.p[::5] + p_CR).T), 2.0, Rgba(0.17, 0.63, 0.17, 1))
    centre = 0.5 * (setup.box_lo + setup.box_hi) + p_CR
    try:
        meshcat.SetCameraPose(centre + np.array([0.45, -0.55, 0.30]), centre + np.array([-0.05, 0.0, -0.03]))
    except Exception:  # noqa: BLE001 -- an older Meshcat without SetCameraPose keeps its default view
        pass


def record_replay(setup, runs: list[QueryRun], config: SimDrakeRunConfig, path, *,
                  progress: Callable[[str], None] | None = None) -> dict:
    """Runs ``runs``' queries again into one Meshcat recording, one after the other, and writes the
    page to ``path``; its numbers (``available`` False, the reason in ``note``, without Meshcat)."""
    progress, path = progress or (lambda line: None), Path(path)
    meshcat, reason = _start_meshcat()
    if meshcat is None:
        note = f"Meshcat could not start ({reason}); no replay written."
        progress(f"[sim_drake_run] {note}")
        return {"available": False, "note": note, "file": None}
    if not runs:
        raise ValueError("record_replay: no runs to replay")
    t0, t_start, starts, diffs, rtfs, again = time.perf_counter(), 0.0, [], [], [], None
    try:
        _draw_scene(meshcat, setup, runs)
        for r in runs:
            starts.append(t_start)
            again = simulate_query(setup, r.query, config=config, meshcat=meshcat if again is None else None,
                                   previous_replay=None if again is None else again.replay, t_start=t_start)
            diffs.append(float(np.abs(again.q - r.q).max()))
            rtfs.append(again.numbers["realtime_factor"])
            # The next start on a 0.25 s grid (a binary fraction): the periodic events then fall on
            # t_start + k h as from t = 0, and the replay repeats the run to round-off.
            t_start = REPLAY_GRID * math.ceil((t_start + again.numbers["simulated_s"] + config.meshcat_gap)
                                              / REPLAY_GRID - 1e-9)
        size = again.replay.save_html(path)  # the recording of all the diagrams
        ok = size > 100_000 and "meshcat" in path.read_text(encoding="utf-8").lower()
    finally:
        del meshcat
    note = (f"{len(runs)} reaches recorded ({t_start:.2f} s of animation) and written as a static page of "
            f"{size / 1e6:.1f} MB." + ("" if ok else " The page looks empty (small, or no 'meshcat' in it)."))
    progress(f"[sim_drake_run] Meshcat replay: {path.name}, {size / 1e6:.1f} MB, {time.perf_counter() - t0:.1f} s")
    return {"available": True, "file": path.name, "bytes": size, "valid": ok, "note": note, "start_times_s": starts,
            "replay_vs_run_max_joint_diff_rad": float(max(diffs)), "replay_realtime_factor_min": float(min(rtfs)),
            "seconds": time.perf_counter() - t0}
