"""Section 3.1 in Drake: the generalized reaches executed by the HOAP-3 arm model.

The numerical experiment of :mod:`drake_dmp.experiments.sim_generalization` evaluates the MPG
on rollouts of the generalized DMPs. Here a few of its test queries (cell centres of the
training grid, between the training points) run through the Drake diagram of
:mod:`drake_dmp.systems.builders`::

    query (constant) -> SampledGprQuerySystem (30 Hz) -> DmpSystem -> VariableImpedanceController
                                                                          <-> MultibodyPlant (1 ms)

on the right arm of our HOAP-3 model (chest welded: the plant's world frame is the CHEST
frame C; the task frame R is C shifted by ``p_CR``, :class:`SimGeneralizationConfig`). The
arm and the DMP start at the training start configuration (the IK rule's solution at the
start point), the diagram runs for tau + ``settle_time``, and the loggers give the measured
joints q, the DMP's desired joints q_d and the actuation. Reported per query:

a) tracking: |q - q_d| (max and RMS per joint) and the hand's Cartesian tracking error
   |p(q) - p(q_d)|, the hand position p computed by the plant's forward kinematics of
   :data:`drake_dmp.robots.HOAP3_RIGHT_HAND_FRAME` in C and converted to R (checked against
   the numpy kinematics of the experiment);
b) the final hand position against the query, against the DMP's own final point p(q_d(T))
   and against the generalized goal p(g) (with the goal error |p(g) - query| of the MPG), and
   the hand path against the true minimum-jerk path at equal times;
c) the largest difference between the DmpSystem's desired trajectory and the core's
   :func:`drake_dmp.rollout` of the same parameters from the same start at the plant step:
   the simulator (``builders.make_simulator``) takes fixed explicit-Euler steps of the
   plant's time step, the integrator of the rollout, so the difference is round-off;
d) the real-time factor (simulated time / wall time of ``AdvanceTo``; the build is excluded).

Meshcat. With ``meshcat`` on, the same reaches are simulated again in diagrams with a
``MeshcatVisualizer`` into one recording (reach k starts at a time offset, so they play one
after the other), with the targets (red spheres), the true minimum-jerk paths (blue) and the
measured hand paths (green) drawn in the scene and the training box outlined; the recording is
published and ``Meshcat.StaticHtml()`` is written to ``<report dir>/meshcat_sim_reaches.html``
(a self-contained page, linked from the report). If Meshcat cannot start (no local port), the
replay is skipped with a note.
"""

import math
import re
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from drake_dmp.dmp import rollout
from drake_dmp.experiments import sim_generalization as sg
from drake_dmp.experiments._plotting import box_edges, draw_box, figure, set_equal_3d
from drake_dmp.report import atomic_write_text
from drake_dmp.robots import HOAP3_ARM_EFFORT_LIMIT, HOAP3_RIGHT_HAND_FRAME
from drake_dmp.systems.builders import JointGains

if typing.TYPE_CHECKING:  # pragma: no cover
    from drake_dmp.report import Report

__all__ = ["SimDrakeRunConfig", "QueryRun", "choose_queries", "simulate_query", "run",
           "write_meshcat_replay", "SECTION_KEY", "RESULTS_KEY"]

SECTION_KEY = "sim_drake_run"
RESULTS_KEY = "sim_drake_run"
ROBOT = "hoap3_right_arm"
_REPLAY_GRID = 0.25
"""Replay start times are multiples of this (s)."""
_FILE_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*\.html$")
QUERY_COLORS = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:cyan",
                "tab:olive", "tab:gray")


@dataclass
class SimDrakeRunConfig:
    """Settings of the Drake run of Sec. 3.1 (loads with ``yaml_load_typed``).

    Attributes:
        n_basis: N of the MPG (the paper's 18).
        n_queries: how many cell-centre test queries run (well spread: farthest-point
            sampling from the lowest corner); ignored when ``queries`` is given.
        queries: explicit queries in the task frame R (m); empty = chosen from the test queries.
        time_step: the plant's discrete step and the simulator's fixed Euler step, s.
        gains: constant joint impedance gains (empty = the builders' HOAP-3 defaults).
        feedforward_acceleration: add M(q) ydd_desired in the controller.
        sampled_query: the GPR as SampledGprQuerySystem (every ``query_period``) or continuous.
        query_period: s (the paper's 30 Hz).
        settle_time: simulated time after tau, s.
        meshcat: record a Meshcat replay of the reaches and write it as a static HTML page.
        meshcat_file: the page's file name, in the report directory.
        meshcat_gap: pause between two reaches in the replay, s (at least; the next reach starts
            on a 0.25 s grid).
    """

    n_basis: int = 18
    n_queries: int = 4
    queries: list[list[float]] = field(default_factory=list)
    time_step: float = 0.001
    gains: JointGains = field(default_factory=JointGains)
    feedforward_acceleration: bool = False
    sampled_query: bool = True
    query_period: float = 0.03
    settle_time: float = 0.5
    meshcat: bool = True
    meshcat_file: str = "meshcat_sim_reaches.html"
    meshcat_gap: float = 0.5

    def validate(self) -> None:
        if isinstance(self.n_basis, bool) or int(self.n_basis) != self.n_basis or self.n_basis < 2:
            raise ValueError(f"SimDrakeRunConfig.n_basis must be an integer >= 2, got {self.n_basis!r}")
        if not self.queries and (isinstance(self.n_queries, bool) or int(self.n_queries) != self.n_queries
                                 or self.n_queries < 1):
            raise ValueError(f"SimDrakeRunConfig.n_queries must be an integer >= 1, got {self.n_queries!r}")
        for i, q in enumerate(self.queries):
            q = np.asarray(q, dtype=float)
            if q.shape != (3,) or not np.all(np.isfinite(q)):
                raise ValueError(f"SimDrakeRunConfig.queries[{i}] must be 3 finite numbers, got {self.queries[i]!r}")
        for name in ("time_step", "query_period"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"SimDrakeRunConfig.{name} must be positive, got {value!r}")
        for name in ("settle_time", "meshcat_gap"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"SimDrakeRunConfig.{name} must be >= 0, got {value!r}")
        if not isinstance(self.gains, JointGains):
            raise ValueError(f"SimDrakeRunConfig.gains must be a JointGains, got {type(self.gains).__name__}")
        if not _FILE_RE.match(self.meshcat_file):
            raise ValueError("SimDrakeRunConfig.meshcat_file must be a plain file name ending in .html, "
                             f"got {self.meshcat_file!r}")


@dataclass
class QueryRun:
    """One query run through the diagram: logs resampled on the plant steps and the numbers.

    ``t`` (n,), ``q`` / ``q_desired`` / ``q_rollout`` (n, 4) joints, ``p`` / ``p_desired`` (n, 3)
    hand positions in R from the plant's kinematics, ``p_true`` (n, 3) the true minimum-jerk
    hand path at the same times (at the target after its duration), ``actuation`` (n, 4);
    ``reach`` the true reach (:class:`sim_generalization.Reach`), ``params`` the generalized
    DMP, ``numbers`` its entries of the results.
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
    numbers: dict


# ============================================================================================
# Queries, diagram and one simulation
# ============================================================================================


def choose_queries(setup: sg.Setup, config: SimDrakeRunConfig) -> np.ndarray:
    """The queries (k, 3) in R: ``config.queries``, or ``n_queries`` spread cell centres."""
    if config.queries:
        return np.asarray(config.queries, dtype=float).reshape(-1, 3)
    idx = sg._spread(setup.test_queries, int(config.n_queries))
    return setup.test_queries[idx]


def _simulator_config(config: SimDrakeRunConfig):
    from pydrake.systems.analysis import SimulatorConfig
    # Every simulator step is one plant step (the plant's periodic update bounds it), and the
    # DMP's continuous state takes one explicit Euler step of that length: dd.rollout's scheme.
    return SimulatorConfig(integration_scheme="explicit_euler", max_step_size=config.time_step,
                           use_error_control=False)


def _replay_publish_period(config: SimDrakeRunConfig) -> float:
    """About 1/64 s, a whole number of plant steps."""
    return max(1, round(1.0 / 64.0 / config.time_step)) * config.time_step


def _build(setup: sg.Setup, mpg, query, config: SimDrakeRunConfig, *, meshcat=None):
    """Arm + controller + GPR -> DMP chain + loggers (+ MeshcatVisualizer); returns
    (diagram, handles)."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.systems.builders import (ClosedLoopHandles, add_arm_with_impedance_control,
                                            add_dmp_chain, add_loggers)
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=ROBOT, time_step=config.time_step,
                                         gains=config.gains,
                                         feedforward_acceleration=config.feedforward_acceleration)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=query, sampled=config.sampled_query,
                          period=config.query_period)
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    handles.loggers.update(add_loggers(builder, handles, publish_period=config.time_step))
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
        # Publish on the plant's step grid: a publish event between two plant steps would split
        # a simulator step and change the DMP's Euler integration.
        MeshcatVisualizer.AddToBuilder(builder, arm.scene_graph, meshcat, MeshcatVisualizerParams(
            publish_period=_replay_publish_period(config), delete_on_initialization_event=False))
    return builder.Build(), handles


class _HandKinematics:
    """Hand position in C from the plant's forward kinematics (one plant context)."""

    def __init__(self, plant):
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._frame = plant.GetFrameByName(HOAP3_RIGHT_HAND_FRAME)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        out = np.empty((len(q), 3))
        for i, qi in enumerate(q):
            self._plant.SetPositions(self._context, qi)
            out[i] = self._frame.CalcPoseInWorld(self._context).translation()
        return out


def _on_steps(log, t_start: float, h: float, n: int) -> np.ndarray:
    """Samples (n, size) of a VectorLog at t_start + k h, k = 0 .. n-1 (each step logged once)."""
    times, data = log.sample_times(), log.data()
    k = np.round((times - t_start) / h).astype(int)
    out = np.full((n, data.shape[0]), np.nan)
    keep = (k >= 0) & (k < n)
    out[k[keep]] = data[:, keep].T  # a later sample at the same step (none expected) wins
    return out


def simulate_query(setup: sg.Setup, query, config: SimDrakeRunConfig | None = None, *,
                   meshcat=None, t_start: float = 0.0) -> QueryRun:
    """Runs one query through the diagram from the training start configuration.

    The arm is set to ``setup.theta_start`` at rest, the DMP's state to the same start, the
    context time to ``t_start`` (a Meshcat recording of several reaches), and the diagram is
    simulated for tau + ``config.settle_time``.
    """
    from drake_dmp.systems.builders import make_simulator, set_arm_state
    config = config or SimDrakeRunConfig()
    config.validate()
    query = np.asarray(query, dtype=float).reshape(3)
    mpg = setup.mpg(config.n_basis)
    params = mpg.query(query)
    reach = setup.reach(query)
    h = config.time_step
    n_steps = int(round((params.tau + config.settle_time) / h))
    duration = n_steps * h

    t0 = time.perf_counter()
    diagram, handles = _build(setup, mpg, query, config, meshcat=meshcat)
    simulator = make_simulator(diagram, config=_simulator_config(config))
    context = simulator.get_mutable_context()
    context.SetTime(t_start)
    set_arm_state(handles.arm, context, q=setup.theta_start)
    handles.dmp.SetInitialState(handles.dmp.GetMyMutableContextFromRoot(context), y0=setup.theta_start)
    simulator.Initialize()
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulator.AdvanceTo(t_start + duration)
    wall_s = time.perf_counter() - t0
    if meshcat is not None:
        diagram.ForcedPublish(context)  # the final pose at the end of the recording
    logs = handles.logs(context)

    n = n_steps + 1
    state = _on_steps(logs["state"], t_start, h, n)
    q, q_desired = state[:, :4], _on_steps(logs["q_desired"], t_start, h, n)
    actuation = _on_steps(logs["actuation"], t_start, h, n)
    dmp_params = _on_steps(logs["dmp_params"], t_start, h, n)
    missing = int(np.isnan(state).any(axis=1).sum() + np.isnan(q_desired).any(axis=1).sum())
    if missing:
        raise RuntimeError(f"simulate_query: {missing} plant steps were not logged")
    t = np.arange(n) * h
    _, q_rollout, _, _ = rollout(params, dt=h, duration=duration, y0=setup.theta_start)

    fk = _HandKinematics(handles.plant)
    p = fk(q) - setup.p_CR
    p_desired = fk(q_desired) - setup.p_CR
    p_goal = fk(params.g[None])[0] - setup.p_CR
    p_true = np.stack([np.interp(t, reach.t, reach.p[:, i]) for i in range(3)], axis=1)

    e = q - q_desired
    hand_tracking = np.linalg.norm(p - p_desired, axis=1)
    path_error = np.linalg.norm(p - p_true, axis=1)
    desired_path_error = np.linalg.norm(p_desired - p_true, axis=1)
    numbers = {
        "query_R": query.tolist(),
        "tau_s": float(params.tau),
        "true_duration_s": reach.duration,
        "simulated_s": duration,
        "joint_max_abs_error_rad": np.abs(e).max(axis=0).tolist(),
        "joint_rms_error_rad": np.sqrt(np.mean(e ** 2, axis=0)).tolist(),
        "hand_tracking_max_mm": 1e3 * float(hand_tracking.max()),
        "hand_tracking_rms_mm": 1e3 * float(np.sqrt(np.mean(hand_tracking ** 2))),
        "final_error_vs_query_mm": 1e3 * float(np.linalg.norm(p[-1] - query)),
        "final_error_vs_dmp_final_mm": 1e3 * float(np.linalg.norm(p[-1] - p_desired[-1])),
        "final_error_vs_goal_mm": 1e3 * float(np.linalg.norm(p[-1] - p_goal)),
        "dmp_final_vs_goal_mm": 1e3 * float(np.linalg.norm(p_desired[-1] - p_goal)),
        "goal_error_mm": 1e3 * float(np.linalg.norm(p_goal - query)),
        "final_joint_error_vs_dmp_rad": float(np.abs(e[-1]).max()),
        "path_error_vs_true_max_mm": 1e3 * float(path_error.max()),
        "path_error_vs_true_rms_mm": 1e3 * float(np.sqrt(np.mean(path_error ** 2))),
        "desired_path_error_vs_true_max_mm": 1e3 * float(desired_path_error.max()),
        "desired_vs_rollout_max_rad": float(np.abs(q_desired - q_rollout).max()),
        "params_logged_vs_query_max": float(np.abs(dmp_params - params.to_vector()).max()),
        "y0_vs_start_max_rad": float(np.abs(params.y0 - setup.theta_start).max()),
        "plant_vs_numpy_fk_max_m": float(np.abs(p - setup.fk(q)).max()),
        "max_abs_actuation_Nm": float(np.abs(actuation).max()),
        "build_s": build_s,
        "wall_s": wall_s,
        "realtime_factor": duration / wall_s,
    }
    return QueryRun(query=query, params=params, reach=reach, t=t, q=q, q_desired=q_desired,
                    q_rollout=q_rollout, p=p, p_desired=p_desired, p_true=p_true,
                    actuation=actuation, numbers=numbers)


def _gains_used(setup: sg.Setup, config: SimDrakeRunConfig) -> dict:
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.systems.builders import add_arm_with_impedance_control
    arm = add_arm_with_impedance_control(DiagramBuilder(), robot=ROBOT, time_step=config.time_step,
                                         gains=config.gains)
    out = {}
    for name in ("stiffness", "damping"):
        source = getattr(arm, f"{name}_source")
        context = source.CreateDefaultContext()
        out[name] = np.array(source.get_output_port().Eval(context), dtype=float).tolist()
    return out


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


def _draw_scene(meshcat, setup: sg.Setup, runs: list[QueryRun]) -> None:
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


def write_meshcat_replay(setup: sg.Setup, runs: list[QueryRun], config: SimDrakeRunConfig,
                         path, *, progress: Callable[[str], None] | None = None) -> dict:
    """Simulates ``runs``' queries again with a MeshcatVisualizer into one recording and writes
    ``Meshcat.StaticHtml()`` to ``path`` (atomically). Returns its numbers; ``available`` is
    False (with the reason in ``note``) if Meshcat could not start."""
    progress = progress or (lambda line: None)
    path = Path(path)
    meshcat, reason = _start_meshcat()
    if meshcat is None:
        note = f"Meshcat could not start ({reason}); no replay written."
        progress(f"[sim_drake_run] {note}")
        return {"available": False, "note": note, "file": None}
    t0 = time.perf_counter()
    try:
        _draw_scene(meshcat, setup, runs)
        meshcat.StartRecording(frames_per_second=1.0 / _replay_publish_period(config),
                               set_visualizations_while_recording=False)
        t_start, starts, replay_diff, rtfs = 0.0, [], [], []
        for r in runs:
            starts.append(t_start)
            replay = simulate_query(setup, r.query, config, meshcat=meshcat, t_start=t_start)
            replay_diff.append(float(np.abs(replay.q - r.q).max()))
            rtfs.append(replay.numbers["realtime_factor"])
            # The next start on a grid of 0.25 s (a binary fraction): the periodic events of the
            # plant and the loggers then fall on t_start + k h as from t = 0, and the replay
            # repeats the run to round-off (an offset like 2.126 s shifts the first step).
            t_next = t_start + replay.numbers["simulated_s"] + config.meshcat_gap
            t_start = _REPLAY_GRID * math.ceil(t_next / _REPLAY_GRID - 1e-9)
        meshcat.StopRecording()
        meshcat.PublishRecording()
        html = meshcat.StaticHtml()
        atomic_write_text(path, html)
    finally:
        del meshcat
    size = path.stat().st_size
    ok = size > 100_000 and "meshcat" in html.lower()
    note = (f"{len(runs)} reaches recorded ({t_start:.2f} s of animation) and written as a static page of "
            f"{size / 1e6:.1f} MB.")
    if not ok:
        note += " The page looks empty (small, or no 'meshcat' in it)."
    progress(f"[sim_drake_run] Meshcat replay: {path.name}, {size / 1e6:.1f} MB, "
             f"{time.perf_counter() - t0:.1f} s")
    return {"available": True, "file": path.name, "bytes": size, "valid": ok, "note": note,
            "start_times_s": starts, "replay_vs_run_max_joint_diff_rad": float(max(replay_diff)),
            "replay_realtime_factor_min": float(min(rtfs)), "seconds": time.perf_counter() - t0}


# ============================================================================================
# Driver and report
# ============================================================================================


def run(setup_or_config: sg.Setup | sg.SimGeneralizationConfig | None = None, *,
        report: "Report | None" = None, progress: Callable[[str], None] | None = None,
        config: SimDrakeRunConfig | None = None, html_dir=None) -> dict:
    """Runs the generalized reaches through the Drake diagram and returns the numbers.

    Args:
        setup_or_config: the Sec. 3.1 :class:`sim_generalization.Setup` (reused: its database and
            MPG cache), or a ``SimGeneralizationConfig`` to build one (None: the default).
        report: adds the section :data:`SECTION_KEY` and ``results["sim_drake_run"]``.
        progress: receives one line per step.
        config: :class:`SimDrakeRunConfig` (None: the defaults).
        html_dir: where the Meshcat page goes (default: the report's directory; with neither,
            no replay is recorded).
    """
    config = config or SimDrakeRunConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start = time.perf_counter()
    if isinstance(setup_or_config, sg.Setup):
        setup = setup_or_config
    else:
        setup = sg.prepare(setup_or_config, progress=progress)
    queries = choose_queries(setup, config)
    runs = []
    for k, query in enumerate(queries):
        r = simulate_query(setup, query, config)
        runs.append(r)
        nb = r.numbers
        progress(f"[sim_drake_run] query {k + 1}/{len(queries)} {sg._v(query, 3)}: tracking max "
                 f"{nb['hand_tracking_max_mm']:.2f} mm, final vs query {nb['final_error_vs_query_mm']:.2f} mm, "
                 f"vs DMP {nb['final_error_vs_dmp_final_mm']:.1e} mm, RTF {nb['realtime_factor']:.1f}")
    per = [r.numbers for r in runs]

    def stat(key, fn=max):
        return float(fn([p[key] for p in per]))

    out = {
        "n_basis": int(config.n_basis),
        "n_queries": len(runs),
        "time_step_s": config.time_step,
        "settle_time_s": config.settle_time,
        "sampled_query": config.sampled_query,
        "feedforward_acceleration": config.feedforward_acceleration,
        "gains": _gains_used(setup, config),
        "queries": per,
        "summary": {
            "joint_max_abs_error_rad": np.max([p["joint_max_abs_error_rad"] for p in per], axis=0).tolist(),
            "joint_rms_error_rad": np.sqrt(np.mean(np.square([p["joint_rms_error_rad"] for p in per]),
                                                   axis=0)).tolist(),
            "hand_tracking_max_mm": stat("hand_tracking_max_mm"),
            "hand_tracking_rms_mm_mean": stat("hand_tracking_rms_mm", np.mean),
            "final_error_vs_query_mm_mean": stat("final_error_vs_query_mm", np.mean),
            "final_error_vs_query_mm_max": stat("final_error_vs_query_mm"),
            "final_error_vs_dmp_final_mm_max": stat("final_error_vs_dmp_final_mm"),
            "goal_error_mm_mean": stat("goal_error_mm", np.mean),
            "path_error_vs_true_max_mm": stat("path_error_vs_true_max_mm"),
            "desired_vs_rollout_max_rad": stat("desired_vs_rollout_max_rad"),
            "params_logged_vs_query_max": stat("params_logged_vs_query_max"),
            "plant_vs_numpy_fk_max_m": stat("plant_vs_numpy_fk_max_m"),
            "max_abs_actuation_Nm": stat("max_abs_actuation_Nm"),
            "realtime_factor_min": stat("realtime_factor", min),
            "realtime_factor_mean": stat("realtime_factor", np.mean),
        },
    }
    if html_dir is None and report is not None:
        html_dir = report.out_dir
    if not config.meshcat:
        out["meshcat"] = {"available": None, "file": None, "note": "Meshcat replay off (config.meshcat)."}
    elif html_dir is None:
        out["meshcat"] = {"available": None, "file": None, "note": "no report or html_dir: no replay written."}
    else:
        out["meshcat"] = write_meshcat_replay(setup, runs, config, Path(html_dir) / config.meshcat_file,
                                              progress=progress)
    out["seconds"] = time.perf_counter() - start
    if report is not None:
        _report(setup, report, config, out, runs)
    return out


def _report(setup: sg.Setup, report: "Report", config: SimDrakeRunConfig, out: dict,
            runs: list[QueryRun]) -> None:
    s = out["summary"]
    g = out["gains"]
    header = ("| query (R, m) | tau (s) | joint max \\|q - q_d\\| (mrad) | joint RMS (mrad) "
              "| hand tracking max / RMS (mm) | final vs query (mm) | final vs DMP final (mm) "
              "| goal error \\|p(g) - q\\| (mm) | path vs true max (mm) | desired vs rollout (rad) | RTF |")
    rows = [header, "|---" * 11 + "|"]
    for p in out["queries"]:
        rows.append(
            f"| {sg._v(p['query_R'], 3)} | {p['tau_s']:.3f} | "
            f"{', '.join(f'{1e3 * v:.2f}' for v in p['joint_max_abs_error_rad'])} | "
            f"{', '.join(f'{1e3 * v:.2f}' for v in p['joint_rms_error_rad'])} | "
            f"{p['hand_tracking_max_mm']:.2f} / {p['hand_tracking_rms_mm']:.2f} | "
            f"{p['final_error_vs_query_mm']:.2f} | {p['final_error_vs_dmp_final_mm']:.2e} | "
            f"{p['goal_error_mm']:.2f} | {p['path_error_vs_true_max_mm']:.2f} | "
            f"{p['desired_vs_rollout_max_rad']:.1e} | {p['realtime_factor']:.1f} |")
    m = out["meshcat"]
    if m.get("available"):
        replay = (f"**Meshcat replay:** [{m['file']}]({m['file']}) -- a self-contained page (open it in a "
                  f"browser; no server needed) that plays the {out['n_queries']} reaches one after the other "
                  f"(Drake's MeshcatVisualizer in the diagram, one recording, the reaches offset in time): "
                  f"targets red, true minimum-jerk paths blue, measured hand paths green, the training box "
                  f"grey. {m['note']} The replay's diagrams reproduce the runs above to "
                  f"{m['replay_vs_run_max_joint_diff_rad']:.1e} rad.")
    else:
        replay = f"**Meshcat replay:** not written. {m['note']}"
    qs = "feedforward M(q) ydd_d, " if out["feedforward_acceleration"] else ""
    gpr = (f"SampledGprQuerySystem (every {config.query_period:g} s)" if config.sampled_query
           else "GprQuerySystem")
    text = (
        f"The generalized movements of Sec. 3.1 (MPG, N = {out['n_basis']}) executed by the HOAP-3 right-arm "
        f"model in Drake, for {out['n_queries']} test queries at centres of the training grid cells (between "
        f"the training points): constant query -> "
        f"{gpr}"
        f" -> DmpSystem -> joint impedance controller with gravity compensation ({qs}stiffness "
        f"{sg._v(g['stiffness'], 1)} N m/rad, damping {sg._v(g['damping'], 3)} N m s/rad) -> MultibodyPlant "
        f"with a {1e3 * config.time_step:g} ms step (chest welded: its world is the CHEST frame C; hand "
        f"positions from the plant's kinematics of `{HOAP3_RIGHT_HAND_FRAME}`, converted to the task frame R). "
        f"Arm and DMP start at rest at the training start configuration; each run lasts tau + "
        f"{config.settle_time:g} s; fixed explicit-Euler steps of the plant step (`builders.make_simulator`).\n\n"
        + "\n".join(rows) + "\n\n"
        f"* **Tracking.** Largest joint error {1e3 * max(s['joint_max_abs_error_rad']):.2f} mrad (per joint "
        f"{', '.join(f'{1e3 * v:.2f}' for v in s['joint_max_abs_error_rad'])} mrad: pitch, roll, torsion, elbow); "
        f"largest Cartesian hand tracking error {s['hand_tracking_max_mm']:.2f} mm "
        f"(RMS {s['hand_tracking_rms_mm_mean']:.2f} mm on average). Largest torque "
        f"{s['max_abs_actuation_Nm']:.2f} N m (servo limit "
        f"{HOAP3_ARM_EFFORT_LIMIT:g} N m).\n"
        f"* **Final position.** After tau + {config.settle_time:g} s the hand is "
        f"{s['final_error_vs_query_mm_mean']:.2f} mm from the query on average "
        f"(max {s['final_error_vs_query_mm_max']:.2f} mm); that is the MPG's goal error "
        f"(mean {s['goal_error_mm_mean']:.2f} mm, |p(g) - q|), the arm adding at most "
        f"{s['final_error_vs_dmp_final_mm_max']:.1e} mm to the DMP's own final point. (The cell centres are the "
        f"points farthest from the training queries, where the goal error is largest; Sec. 3.1b.) Largest "
        f"deviation from the "
        f"true minimum-jerk path at equal times: {s['path_error_vs_true_max_mm']:.2f} mm (generalization and "
        f"tracking together; the generalized tau differs from the true duration).\n"
        f"* **Drake vs the core.** The DmpSystem's desired joints equal `dd.rollout` of the same parameters from "
        f"the same start at the plant step to {s['desired_vs_rollout_max_rad']:.1e} rad (round-off); the logged "
        f"GPR output equals `mpg.query` to {s['params_logged_vs_query_max']:.1e}; the plant's hand kinematics "
        f"equal the experiment's numpy kinematics to {s['plant_vs_numpy_fk_max_m']:.1e} m.\n"
        f"* **Speed.** Real-time factor {s['realtime_factor_min']:.1f} to "
        f"{max(p['realtime_factor'] for p in out['queries']):.1f} (simulated / wall time of AdvanceTo, "
        f"single-threaded, the diagram build excluded).\n\n" + replay)
    report.add_section("3.1 in Drake: the generalized reaches on the HOAP-3 arm", key=SECTION_KEY, markdown=text)
    _figures(setup, report, out, runs)
    report.add_comparison_row(
        "3.1 reaches executed by the arm (Drake)", "not reported (kinematic simulation; goal error 0.8 mm)",
        f"final hand error {s['final_error_vs_query_mm_mean']:.2f} mm vs query, tracking <= "
        f"{s['hand_tracking_max_mm']:.2f} mm, RTF >= {s['realtime_factor_min']:.1f}",
        f"N={out['n_basis']}, {out['n_queries']} cell-centre queries, HOAP-3 arm model, 1 kHz impedance control")
    report.add_results(RESULTS_KEY, out)


def _figures(setup: sg.Setup, report: "Report", out: dict, runs: list[QueryRun]) -> None:
    colors = [QUERY_COLORS[k % len(QUERY_COLORS)] for k in range(len(runs))]
    # Joints: measured vs desired vs true, and the tracking error.
    fig = figure(figsize=(13, 9))
    for j in range(4):
        ax = fig.add_subplot(4, 2, 2 * j + 1)
        axe = fig.add_subplot(4, 2, 2 * j + 2)
        for k, r in enumerate(runs):
            ax.plot(r.reach.t, np.rad2deg(r.reach.theta[:, j]), color="tab:blue", lw=2.5, alpha=0.35,
                    label="true reach (IK)" if k == 0 else None)
            ax.plot(r.t, np.rad2deg(r.q_desired[:, j]), "--", color="k", lw=1.0,
                    label="DMP desired" if k == 0 else None)
            ax.plot(r.t, np.rad2deg(r.q[:, j]), color=colors[k], lw=1.0, label=f"measured, query {k + 1}")
            axe.plot(r.t, 1e3 * (r.q[:, j] - r.q_desired[:, j]), color=colors[k], lw=1.0)
        ax.set_ylabel("deg")
        ax.set_title(f"({'aceg'[j]}) {sg.JOINT_NAMES[j]}", fontsize=9)
        axe.set_ylabel("mrad")
        axe.set_title(f"({'bdfh'[j]}) tracking error q - q_d", fontsize=9)
        if j == 0:
            ax.legend(fontsize=7, ncol=2)
        if j == 3:
            ax.set_xlabel("t (s)")
            axe.set_xlabel("t (s)")
    fig.tight_layout()
    report.add_figure("sim_drake_joints", fig, caption=(
        "Drake run of the generalized reaches: measured joints (colour, one per query) against the DmpSystem's "
        "desired joints (black, dashed) and the true minimum-jerk reach through IK (thick blue) (a, c, e, g); "
        "joint tracking error q - q_d (b, d, f, h)."))

    # Hand paths in 3-D and the Cartesian errors over time.
    fig = figure(figsize=(13, 6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts = [setup.start, setup.box_lo, setup.box_hi]
    for k, r in enumerate(runs):
        ax.plot(*r.reach.p.T, color="tab:blue", lw=2.5, alpha=0.5, label="true minimum-jerk path" if k == 0 else None)
        ax.plot(*r.p.T, color=colors[k], lw=1.2, label=f"measured hand, query {k + 1}")
        ax.scatter(*r.query, color="k", marker="x", s=30)
        pts.append(r.query)
    ax.scatter(*setup.start, color="k", s=20)
    draw_box(ax, setup.box_lo, setup.box_hi, color="0.7", lw=0.5)
    set_equal_3d(ax, np.vstack(pts))
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("(a) hand paths (frame R); x = queries")
    ax2 = fig.add_subplot(2, 2, 2)
    ax3 = fig.add_subplot(2, 2, 4)
    for k, r in enumerate(runs):
        ax2.plot(r.t, 1e3 * np.linalg.norm(r.p - r.p_desired, axis=1), color=colors[k], lw=1.0)
        ax3.plot(r.t, 1e3 * np.linalg.norm(r.p - r.p_true, axis=1), color=colors[k], lw=1.0)
        ax3.axvline(r.params.tau, color=colors[k], lw=0.5, ls=":")
    ax2.set_ylabel("mm")
    ax2.set_title("(b) hand tracking error |p(q) - p(q_d)|", fontsize=9)
    ax3.set_ylabel("mm")
    ax3.set_xlabel("t (s)")
    ax3.set_title("(c) measured hand vs true minimum-jerk path at equal times (dotted: tau)", fontsize=9)
    fig.tight_layout()
    report.add_figure("sim_drake_hand_paths", fig, caption=(
        "Hand paths of the Drake runs against the true minimum-jerk reaches (a); Cartesian tracking error (b) "
        "and distance to the true path at equal times (c)."))

    # Error bars per query.
    kinds = (("hand_tracking_max_mm", "hand tracking max"), ("path_error_vs_true_max_mm", "vs true path, max"),
             ("final_error_vs_query_mm", "final vs query"), ("goal_error_mm", "goal error |p(g) - q|"),
             ("final_error_vs_dmp_final_mm", "final vs DMP final"))
    fig = figure(figsize=(10, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / len(kinds)
    x = np.arange(len(runs))
    for i, (key, name) in enumerate(kinds):
        values = [max(p[key], 1e-9) for p in out["queries"]]
        ax.bar(x + (i - 0.5 * (len(kinds) - 1)) * width, values, width, label=name)
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels([f"query {k + 1}\n{sg._v(r.query, 2)}" for k, r in enumerate(runs)], fontsize=8)
    ax.set_ylabel("mm")
    ax.legend(fontsize=8)
    ax.set_title("Drake run: Cartesian errors per query")
    fig.tight_layout()
    report.add_figure("sim_drake_errors", fig, caption=(
        "Per-query Cartesian errors of the Drake runs (log scale): largest tracking error, largest distance to "
        "the true path, final hand error against the query and against the DMP's final point, and the MPG's "
        "goal error."))
