"""Benchmark of the closed loops of drake_dmp.systems.builders: real-time factor and profile.

    python bench/bench_closed_loop.py [--seconds 5] [--repeats 3] [--no-profile]
                                      [--loops iiwa,iiwa_push,hoap3,switching,hoap3_camera]
                                      [--out bench/results/closed_loop.json]

Four loops, all on a 1 ms discrete MultibodyPlant (SAP). The first three are built with
``build_closed_loop`` and its default ClosedLoopConfig (explicit Euler for the DMP, loggers
every 1 ms):

* ``iiwa``: KUKA iiwa 14, MPG of 144 examples x 7 DOF x 27 basis functions (the synthetic
  reaches of ``_common.arm7_like_database``, the paper's Sec. 3.3 size), SampledGprQuerySystem
  at 30 Hz, DmpSystem restarted by the switcher's mode, InverseDynamicsTorqueEstimator (C++),
  StiffnessSwitcher, VariableImpedanceController, 10 loggers. The target (5x real time)
  is for this loop.
* ``iiwa_push``: the same, plus a PerturbationSource pushing 20 N at the gripper on [1, 2) s
  (HIGH -> LOW -> HIGH, the DMP held while LOW and restarted on release).
* ``hoap3``: HOAP-3 right arm, MPG of 75 examples x 4 DOF x 27 basis functions (minimum-jerk
  joint-space reaches inside the joint limits, goals a smooth function of a target on the
  paper's 3 x 5 x 5 grid), SampledGprQuerySystem at 30 Hz, DmpSystem, constant gains, loggers.
* ``switching``: the diagram of the Sec. 3.3 campaign itself
  (``drake_dmp.experiments.iiwa_switching.simulate``, the quick config of
  ``drake_dmp/configs/iiwa_switching.yaml``, trained here): the grasp station (one SAP plant
  with the arm, the gripper, the table and the free object, point contact; controller and
  observer on the arm's model; gripper controller; outcome monitor: ``make_station``) and
  ``make_dmp_controller`` (switcher, two MPGs with the primitive selector, DMP, grasp
  sequencer, impedance law) connected by port names, the push source, loggers every 2 ms. The campaign's push-free run 0 and cross-side
  run 0 (the paper's scheme: reach, grasp, lift, hold) are timed, ``--repeats`` runs each;
  ``--seconds`` does not apply. The target (4x per CPU second) is for this loop;
  the station alone (its plant and controllers holding the start, no loop) is its floor.

* ``hoap3_camera``: the HOAP-3 right arm with the rendered stereo camera of Sec. 3.2 in the
  diagram (``builders.camera_loop``: two VTK RgbdSensors on the head, BlobDetectors with image
  noise, the StereoTriangulator with its fill check, query low-pass, GprQuerySystem (every
  1 ms step: its query, the low-passed estimate, changes continuously), DmpSystem, loggers; the ``hoap3`` MPG, a static object at ``HOAP3_QUERY`` with the
  head turned to it), at the experiment's 160 x 120 images and at 320 x 240; the camera's cost
  per frame is the difference to the same diagram without rendering (the object's true
  position as the query), over the frames taken. Its target: faster than real time (1x). The
  same loop at 160 x 120 with the render worker (``render_latency`` 1/30 s, the experiment's
  design: a StereoCapture sends the scene to a render process that renders and detects on the
  other core; the triangulator reads the detections one frame later): this process's cost per
  frame, the render process's CPU per frame and the renders per simulated second (2 x 30).

The Python floor of a callback (an output port whose Calc reads one input, and a periodic
discrete update that reads one input and does nothing, in a loop of the plant under Drake's
C++ controller) is measured too: it bounds what any diagram with k Python callbacks per step
can reach.

For each: the real-time factor (simulated seconds per wall-clock second of ``AdvanceTo``,
best and median of ``--repeats`` runs, and per second of process CPU time, which other load
on the machine disturbs less; the machine's busy fraction during the runs is printed), the
same for the plant alone under Drake's C++ JointStiffnessController (the floor: plant step +
framework), the accuracy of the run, and where the time goes, twice:

1. cProfile of one run, top 15 functions by own and by cumulative time, and grouped:

* plant step + framework (C++): the time inside ``Simulator.AdvanceTo`` itself (the plant's
  SAP step, SceneGraph, event dispatch, loggers, and the C++ side of every Python callback);
* controller Calc, switcher, DMP (derivatives and events), GPR query: the Python code
  of each system plus the numpy / pydrake calls it makes (builtins are charged to their caller);
* Python overhead (bindings): pydrake framework bindings (port ``Eval``, state access, vector
  copies) whoever calls them.

   cProfile inflates every Python call (and charges its hooks' time between C++ and Python to
   ``AdvanceTo``); the table shows each group's share and that share applied to the
   unprofiled wall time per step.
2. Timing wrappers around every Python callback of the systems (exclusive time: a nested
   callback's time is not charged to its caller; ~0.3 us of overhead per call), and the rest
   of the step: plant, SceneGraph, loggers, event dispatch, C++ <-> Python trampolines.

Speed is reported, never asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import functools
import inspect
import os
import pstats
import sys
import time
from pathlib import Path

import numpy as np

from _common import (REPO_ROOT, arm7_like_database, environment_info, fmt, markdown_table,
                     loadavg, print_header, station_holding, time_once, write_json)

import drake_dmp as dd  # noqa: E402  (after _common put the repository on sys.path)
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph  # noqa: E402
from pydrake.systems.controllers import JointStiffnessController  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource  # noqa: E402

from drake_dmp import robots  # noqa: E402
from drake_dmp.systems import builders, control, dmp_system, gpr_query, sources  # noqa: E402
from drake_dmp.systems.builders import (  # noqa: E402
    ClosedLoopConfig, build_closed_loop, make_simulator)
from drake_dmp.systems.sources import PushConfig, add_perturbation_source  # noqa: E402

N_BASIS = 27
TARGET_RTF = {"iiwa": 5.0, "switching": 4.0, "hoap3_camera": 1.0}
LOOPS = ("iiwa", "iiwa_push", "hoap3", "switching", "hoap3_camera")
CAMERA_SIZES = ((160, 120), (320, 240))
CAMERA_LATENCY = 1.0 / 30.0  # the render worker's latency in the hoap3_camera loop (the experiment's)
SWITCHING_SCENARIOS = ("no_push", "cross_side")  # the campaign's run 0 of each family
IIWA_QUERY = np.array([0.55, 0.0, 0.35])  # a start point inside the 4 x 6 x 6 grid
HOAP3_QUERY = np.array([0.125, -0.12, 0.15])  # a target inside the 3 x 5 x 5 grid
IIWA_PUSH = PushConfig(body_name="iiwa_link_7", t_start=1.0, duration=1.0,
                       force_W=[0.0, 20.0, 0.0], p_BoBq_B=[0.0, 0.0, 0.1], ramp=0.02)


# ----------------------------------------------------------------------------------------------
# databases


def hoap3_reach_database(*, rate_hz: float = 500.0):
    """75 joint-space minimum-jerk reaches of the HOAP-3 right arm, inside its joint limits.

    Targets p on the paper's 3 x 5 x 5 grid (x 0.10..0.16, y -0.19..-0.07, z 0.08..0.20 m);
    every reach starts at HOAP3_NOMINAL_POSITIONS; the goal and the duration (1-1.5 s) are
    smooth functions of the target. (``_common.hoap3_like_database`` leaves the elbow's
    [-115, 1] deg range, which the plant enforces.)
    """
    axes = [np.linspace(-1.0, 1.0, k) for k in (3, 5, 5)]
    u = np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)
    lo, hi = np.array([0.10, -0.19, 0.08]), np.array([0.16, -0.07, 0.20])
    targets = lo + (u + 1.0) * 0.5 * (hi - lo)
    start = np.asarray(builders.HOAP3_NOMINAL_POSITIONS)
    examples = []
    for p, (ux, uy, uz) in zip(targets, u):
        goal = np.array([-0.2 + 0.4 * uz + 0.1 * ux * uz + 0.1 * np.sin(uy),
                         -0.5 + 0.2 * np.tanh(1.2 * uy) + 0.1 * ux,
                         0.2 * np.sin(0.8 * uy + 0.4 * uz),
                         -1.2 + 0.3 * ux + 0.1 * uy ** 2 - 0.1 * uz ** 2])
        duration = 1.25 + 0.15 * ux + 0.1 * uy
        t = np.linspace(0.0, duration, int(round(duration * rate_hz)) + 1)
        y, yd, ydd = dd.minimum_jerk(start, goal, duration=duration, t=t)
        examples.append(dd.Example(query=p, t=t, y=y, yd=yd, ydd=ydd))
    return dd.TrajectoryDatabase(examples)


# ----------------------------------------------------------------------------------------------
# loops


def build_loop(name: str, mpg: dd.MPG):
    """(handles, diagram, q0, config) of the benchmark loop ``name``."""
    builder = DiagramBuilder()
    if name.startswith("iiwa"):
        config = ClosedLoopConfig(robot="iiwa", interaction_control=True)
        handles = build_closed_loop(builder, config=config, mpg=mpg, query=IIWA_QUERY)
        if name == "iiwa_push":
            add_perturbation_source(builder, plant=handles.plant, pushes=[IIWA_PUSH])
        query = IIWA_QUERY
    else:
        config = ClosedLoopConfig(robot="hoap3_right_arm")
        handles = build_closed_loop(builder, config=config, mpg=mpg, query=HOAP3_QUERY)
        query = HOAP3_QUERY
    return handles, builder.Build(), mpg.query(query), config


def build_floor(name: str, q0):
    """The plant alone under Drake's C++ JointStiffnessController holding q0 (all C++)."""
    builder = DiagramBuilder()
    robot = "iiwa" if name.startswith("iiwa") else "hoap3_right_arm"
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    builders.add_robot(plant, robot=robot)
    plant.Finalize()
    gains = builders.default_joint_gains(plant, robot=robot)
    cpp = builder.AddSystem(JointStiffnessController(
        plant, kp=np.asarray(gains.stiffness), kd=np.asarray(gains.damping)))
    desired = builder.AddSystem(ConstantVectorSource(np.concatenate([q0, np.zeros(q0.size)])))
    builder.Connect(plant.get_state_output_port(), cpp.get_input_port_estimated_state())
    builder.Connect(desired.get_output_port(), cpp.get_input_port_desired_state())
    builder.Connect(cpp.get_output_port_actuation(), plant.get_actuation_input_port())
    return plant, builder.Build()


def _cpu_jiffies():
    """(busy, total) jiffies of all CPUs from /proc/stat, or None."""
    try:
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    idle = fields[3] + fields[4]  # idle + iowait
    return sum(fields[:8]) - idle, sum(fields[:8])


def run_once(diagram, plant, q0, seconds: float, *, profiler=None):
    """(simulator, timing) of one AdvanceTo(seconds): wall and process CPU seconds, and the
    machine's load during it (busy fraction of all CPUs, all processes)."""
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    simulator.Initialize()
    if profiler is not None:
        profiler.enable()
    jiffies0 = _cpu_jiffies()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(seconds)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    jiffies1 = _cpu_jiffies()
    if profiler is not None:
        profiler.disable()
    busy = None
    if jiffies0 and jiffies1 and jiffies1[1] > jiffies0[1]:
        busy = (jiffies1[0] - jiffies0[0]) / (jiffies1[1] - jiffies0[1])
    return simulator, {"wall": wall, "cpu": cpu, "machine_busy": busy}


def accuracy(name, handles, simulator, params) -> dict:
    logs = handles.logs(simulator.get_context())
    t = logs["state"].sample_times()
    nq = handles.plant.num_positions()
    q = logs["state"].data()[:nq]
    q_desired = logs["q_desired"].data()
    out = {"final_error_vs_goal_rad": float(np.abs(q[:, -1] - params.g).max()),
           "max_tracking_error_rad": float(np.abs(q - q_desired).max())}
    if "mode" in logs:
        mode = logs["mode"].data()[0]
        changes = np.flatnonzero(np.diff(mode) != 0.0) + 1
        out["mode_changes"] = [(round(float(t[i]), 4), float(mode[i])) for i in changes]
    return out


# ----------------------------------------------------------------------------------------------
# profile grouping

GROUPS = ("plant step + framework (C++)", "controller Calc", "switcher",
          "DMP (derivatives, events)", "GPR query", "Python overhead (bindings)", "other")


def _class_ranges():
    """(filename, first line, last line, group) of the code of every system class."""
    classes = [(control.VariableImpedanceController, "controller Calc"),
               (control.StiffnessSwitcher, "switcher"),
               (dmp_system.DmpSystem, "DMP (derivatives, events)"),
               (gpr_query.GprQuerySystem, "GPR query"),
               (gpr_query.SampledGprQuerySystem, "GPR query")]
    ranges = []
    for cls, group in classes:
        lines, start = inspect.getsourcelines(cls)
        ranges.append((inspect.getsourcefile(cls), start, start + len(lines) - 1, group))
    return ranges


def _module_groups():
    return {str(Path(dd.dmp.__file__)): "DMP (derivatives, events)",
            str(Path(dd.mpg.__file__)): "GPR query",
            str(Path(dd.gpr.__file__)): "GPR query",
            str(Path(control.__file__)): "controller Calc"}  # module-level helpers


def group_profile(stats: pstats.Stats) -> dict:
    """Seconds per group: own code by class, builtins and library code charged to callers."""
    ranges, modules = _class_ranges(), _module_groups()
    memo: dict = {}

    def own_group(key):
        filename, line, name = key
        if "AdvanceTo" in name:
            return GROUPS[0]
        if filename == "~" and ("pydrake.systems.framework" in name
                                or "pydrake.common.value" in name):
            return "Python overhead (bindings)"
        for path, first, last, group in ranges:
            if filename == path and first <= line <= last:
                return group
        return modules.get(filename)

    def group_of(key, depth=0):
        """Group of a function; library code and builtins take their heaviest caller's."""
        if key in memo:
            return memo[key]
        group = own_group(key)
        if group is None:
            callers = stats.stats[key][4] if key in stats.stats else {}
            group = "other"
            if callers and depth < 20:
                memo[key] = "other"  # cycle guard
                heaviest = max(callers, key=lambda c: callers[c][2])
                group = group_of(heaviest, depth + 1)
        memo[key] = group
        return group

    seconds = dict.fromkeys(GROUPS, 0.0)
    for key, (_, _, tottime, _, callers) in stats.stats.items():
        if own_group(key) is not None or not callers:
            seconds[group_of(key)] += tottime
            continue
        # Split library / builtin time over its callers.
        for caller, (_, _, caller_tt, _) in callers.items():
            seconds[group_of(caller)] += caller_tt
    return seconds


def top_functions(stats: pstats.Stats, sort: str, n: int = 15):
    index = {"tottime": 2, "cumtime": 3}[sort]
    rows = sorted(stats.stats.items(), key=lambda kv: kv[1][index], reverse=True)[:n]
    out = []
    for (filename, line, name), (_, ncalls, tottime, cumtime, _) in rows:
        where = name if filename == "~" else f"{Path(filename).name}:{line}({name})"
        out.append([where[:70], str(ncalls), tottime, cumtime, 1e6 * tottime / max(ncalls, 1)])
    return out


# Python callbacks of the systems, by group, for the timing wrappers.
CALLBACKS = {
    "controller Calc": (control.VariableImpedanceController, ("_calc_actuation",)),
    "switcher": (control.StiffnessSwitcher, ("_update", "_calc_stiffness", "_calc_damping")),
    "DMP (derivatives, events)": (dmp_system.DmpSystem,
                                  ("_calc_y", "_calc_yd", "_calc_params",
                                   "DoCalcTimeDerivatives", "_on_restart_period")),
    "GPR query": (gpr_query.SampledGprQuerySystem, ("_on_period", "_sample")),
    "push source": (sources.PerturbationSource, ("_calc_spatial_forces", "_calc_force_W")),
}


def switching_callbacks():
    """CALLBACKS plus the systems of the Sec. 3.3 diagram."""
    from drake_dmp.systems import grasp_sequence, grasping, points, supervision
    callbacks = dict(CALLBACKS)
    callbacks.update({
        "end effector": (points.EndEffectorPoint, ("_calc_context", "_calc_p", "_calc_v")),
        "primitive selector": (supervision.PrimitiveSelector, ("_update",)),
        "GPR query": (gpr_query.SampledGprQuerySystem, ("_on_period", "_on_initialize", "_sample", "_predict")),
        "grasp sequencer": (grasp_sequence.GraspSequencer, ("_update", "_calc_q", "_calc_v", "_calc_a",
                                                            "_calc_gripper")),
        "outcome monitor": (grasping.GraspOutcomeMonitor, ("_update",)),
    })
    return callbacks


@contextlib.contextmanager
def timed_callbacks(callbacks=None):
    """Wraps the CALLBACKS (class attributes, so build the loop inside) with timers of their
    exclusive time (a nested wrapped callback's time is charged to it, not to its caller)."""
    exclusive, calls, stack = {}, {}, []
    clock = time.perf_counter_ns
    originals = []

    def wrap(key, method):
        @functools.wraps(method)
        def timed(*args, **kwargs):
            stack.append(0)
            t0 = clock()
            try:
                return method(*args, **kwargs)
            finally:
                elapsed = clock() - t0
                inner = stack.pop()
                exclusive[key] = exclusive.get(key, 0) + elapsed - inner
                calls[key] = calls.get(key, 0) + 1
                if stack:
                    stack[-1] += elapsed
        return timed

    for group, (cls, names) in (callbacks or CALLBACKS).items():
        for name in names:
            originals.append((cls, name, cls.__dict__[name]))
            setattr(cls, name, wrap((group, f"{cls.__name__}.{name}"), cls.__dict__[name]))
    try:
        yield exclusive, calls
    finally:
        for cls, name, method in originals:
            setattr(cls, name, method)


def callback_breakdown(name, mpg, seconds):
    """Exclusive time per Python callback per step, and the rest (C++ and framework)."""
    with timed_callbacks() as (exclusive, calls):
        handles, diagram, params, _ = build_loop(name, mpg)
        _, timing = run_once(diagram, handles.plant, params.y0, seconds)
    steps = seconds / handles.arm.time_step
    rows = [[group, callback, calls[(group, callback)] / steps, 1e-3 * ns / steps]
            for (group, callback), ns in sorted(exclusive.items(), key=lambda kv: -kv[1])]
    total_us = 1e6 * timing["cpu"] / steps
    python_us = sum(row[3] for row in rows)
    return {"rows": rows, "total_cpu_us_per_step": total_us, "python_us_per_step": python_us,
            "rest_us_per_step": total_us - python_us}


def profile_loop(name, mpg, seconds):
    handles, diagram, params, _ = build_loop(name, mpg)
    profiler = cProfile.Profile()
    _, timing = run_once(diagram, handles.plant, params.y0, seconds, profiler=profiler)
    return pstats.Stats(profiler), timing["wall"]


# ----------------------------------------------------------------------------------------------
# main


def bench_loop(name, mpg, *, seconds, repeats, profile) -> dict:
    timings = []
    for _ in range(repeats):
        handles, diagram, params, config = build_loop(name, mpg)
        simulator, timing = run_once(diagram, handles.plant, params.y0, seconds)
        timings.append(timing)
    steps = int(round(seconds / handles.arm.time_step))
    floor_plant, floor_diagram = build_floor(name, params.y0)
    floor = [run_once(floor_diagram, floor_plant, params.y0, seconds)[1] for _ in range(repeats)]
    walls = [t["wall"] for t in timings]
    cpus = [t["cpu"] for t in timings]
    busy = [t["machine_busy"] for t in timings if t["machine_busy"] is not None]
    result = {
        "seconds": seconds, "steps": steps, "repeats": repeats, "timings": timings,
        "rtf_best": seconds / min(walls), "rtf_median": seconds / float(np.median(walls)),
        "rtf_cpu_best": seconds / min(cpus),
        "us_per_step_median": 1e6 * float(np.median(walls)) / steps,
        "cpu_us_per_step_best": 1e6 * min(cpus) / steps,
        "machine_busy_median": float(np.median(busy)) if busy else None,
        "floor_rtf_best": seconds / min(f["wall"] for f in floor),
        "floor_us_per_step_best": 1e6 * min(f["wall"] for f in floor) / steps,
        "log_period": config.log_period, "query_period": config.query_period,
        "integration_scheme": config.simulator.integration_scheme,
        "accuracy": accuracy(name, handles, simulator, params),
    }
    if profile:
        stats, profiled_wall = profile_loop(name, mpg, seconds)
        groups = group_profile(stats)
        total = sum(groups.values())
        result["profile"] = {
            "profiled_wall_s": profiled_wall,
            "groups_s": groups,
            "groups_share": {k: v / total for k, v in groups.items()},
            "top_tottime": top_functions(stats, "tottime"),
            "top_cumtime": top_functions(stats, "cumtime"),
            "callbacks": callback_breakdown(name, mpg, seconds),
        }
    return result


def print_loop(name, r, *, mpg_info):
    print(f"## {name}: {mpg_info}")
    print()
    target = TARGET_RTF.get(name)
    verdict = "-" if target is None else (
        f"{target:g}x: {'met' if r['rtf_best'] >= target else 'NOT met'} (best)")
    rows = [["closed loop", fmt(r["rtf_best"]), fmt(r["rtf_median"]), fmt(r["rtf_cpu_best"]),
             fmt(r["us_per_step_median"]), verdict],
            ["plant + C++ JointStiffnessController (floor)", fmt(r["floor_rtf_best"]), "-", "-",
             fmt(r["floor_us_per_step_best"]), "-"]]
    print(markdown_table(["loop", "RTF best (wall)", "RTF median (wall)", "RTF best (CPU)",
                          "us/step (median wall)", "target"], rows))
    print()
    busy = r["machine_busy_median"]
    if busy is not None:
        print(f"- machine busy (all CPUs, all processes) during the runs: {100 * busy:.0f}% "
              f"(this process alone: ~{100 / (os.cpu_count() or 1):.0f}%); other load slows "
              "the wall-clock RTF, the CPU RTF less so")
    print(f"- {r['seconds']} s simulated, {r['steps']} plant steps of 1 ms, {r['repeats']} runs; "
          f"loggers every {r['log_period']} s, GPR every {r['query_period']} s, "
          f"integrator {r['integration_scheme']}")
    print(f"- accuracy: {r['accuracy']}")
    print()
    if "profile" in r:
        p = r["profile"]
        us = r["us_per_step_median"]
        rows = [[g, fmt(p["groups_s"][g]), f"{100 * p['groups_share'][g]:.1f}%",
                 fmt(p["groups_share"][g] * us)] for g in GROUPS]
        print(f"Profile (cProfile, {fmt(p['profiled_wall_s'])} s wall for {r['seconds']} s; "
              "us/step = share x unprofiled median):")
        print()
        print(markdown_table(["group", "profiled s", "share", "us/step"], rows))
        print()
        b = p["callbacks"]
        print("Python callbacks, exclusive time per step (timing wrappers instead of cProfile, "
              f"which inflates many small calls; total {fmt(b['total_cpu_us_per_step'])} us/step "
              "CPU with the wrappers):")
        print()
        rows = [[g, c, fmt(n), fmt(us)] for g, c, n, us in b["rows"]]
        rows.append(["", "all Python callbacks", "", fmt(b["python_us_per_step"])])
        rows.append(["", "rest: plant step, SceneGraph, loggers, event dispatch, trampolines",
                     "", fmt(b["rest_us_per_step"])])
        print(markdown_table(["group", "callback", "calls/step", "us/step"], rows))
        print()
        for key, title in (("top_tottime", "total (own) time"), ("top_cumtime", "cumulative time")):
            print(f"Top 15 functions by {title}:")
            print()
            print(markdown_table(["function", "calls", "tottime s", "cumtime s", "own us/call"],
                                 p[key]))
            print()
    sys.stdout.flush()


# ----------------------------------------------------------------------------------------------
# the Sec. 3.3 diagram


def callback_floor(*, seconds=2.0, repeats=3) -> dict:
    """us per step of the floor loop (plant + C++ controller) with 0, 1 and 5 trivial Python
    output-port Calcs in series on the actuation path, and with 1 and 5 trivial periodic
    (1 ms) Python discrete updates: the per-callback cost of the pydrake bindings."""
    from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

    class PassThroughPy(LeafSystem):
        def __init__(self, n):
            super().__init__()
            self._u = self.DeclareVectorInputPort("u", n)
            self.DeclareVectorOutputPort("y", n, lambda c, o: o.SetFromVector(self._u.Eval(c)))

    class PeriodicPy(LeafSystem):
        def __init__(self, n):
            super().__init__()
            self._u = self.DeclareVectorInputPort("u", n)
            self.DeclareDiscreteState(BasicVector([0.0]))
            self.DeclarePeriodicDiscreteUpdateEvent(0.001, 0.0, self._update)

        def _update(self, context, state):
            self._u.Eval(context)
            return EventStatus.DidNothing()

    def build(kind, count):
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
        builders.add_robot(plant, robot="iiwa")
        plant.Finalize()
        gains = builders.default_joint_gains(plant, robot="iiwa")
        q0 = np.asarray(robots.IIWA_NOMINAL_POSITIONS)
        cpp = builder.AddSystem(JointStiffnessController(
            plant, kp=np.asarray(gains.stiffness), kd=np.asarray(gains.damping)))
        desired = builder.AddSystem(ConstantVectorSource(np.concatenate([q0, np.zeros(7)])))
        builder.Connect(plant.get_state_output_port(), cpp.get_input_port_estimated_state())
        builder.Connect(desired.get_output_port(), cpp.get_input_port_desired_state())
        actuation = cpp.get_output_port_actuation()
        for _ in range(count):
            if kind == "calc":
                system = builder.AddSystem(PassThroughPy(7))
                builder.Connect(actuation, system.get_input_port(0))
                actuation = system.get_output_port(0)
            else:
                system = builder.AddSystem(PeriodicPy(14))
                builder.Connect(plant.get_state_output_port(), system.get_input_port(0))
        builder.Connect(actuation, plant.get_actuation_input_port())
        return plant, builder.Build(), q0

    out = {}
    for kind, count in (("calc", 0), ("calc", 1), ("calc", 5), ("update", 1), ("update", 5)):
        cpus = []
        for _ in range(repeats):
            plant, diagram, q0 = build(kind, count)
            cpus.append(run_once(diagram, plant, q0, seconds)[1]["cpu"])
        out[f"{kind}_{count}"] = 1e6 * min(cpus) / (seconds / 0.001)
    out["per_calc_us"] = (out["calc_5"] - out["calc_0"]) / 5
    out["per_update_us"] = (out["update_5"] - out["calc_0"]) / 5
    return out


def _switching_setup():
    from drake_dmp.experiments import iiwa_switching as isw
    config = isw.load_config()
    training, fit_s = time_once(isw.train, config)
    return isw, training, fit_s


def _campaign_run(isw, training, family):
    return isw.sample_run(training.scene, training.model, family, 0, switcher=training.scene.config.switcher)


def _station_floor(config, q0, seconds, repeats):
    """CPU us per step of the grasp station alone (``make_station`` of the config's scenario): its plant (contact),
    driver, observer, gripper controller and monitor, the impedance law holding q0 with constant gains."""
    from drake_dmp.station import load_scenario, seed_station_noise, set_arm_positions

    scenario = load_scenario(config.scenario)
    best = float("inf")
    for _ in range(repeats):
        diagram, station = station_holding(scenario, q0)
        simulator = make_simulator(diagram)
        set_arm_positions(station, simulator.get_mutable_context(), q=q0)
        seed_station_noise(station, simulator.get_mutable_context(), seed=scenario.arm.torque_noise.seed)
        simulator.Initialize()
        c0 = time.process_time()
        simulator.AdvanceTo(seconds)
        best = min(best, time.process_time() - c0)
    return 1e6 * best / (seconds / 0.001)


def bench_switching(*, repeats, profile) -> dict:
    """Timing of the Sec. 3.3 campaign's diagram: simulate()'s own wall and CPU clocks around
    Initialize and AdvanceTo (diagram building and metrics excluded)."""
    isw, training, fit_s = _switching_setup()
    scene, model = training.scene, training.model
    result = {"training_s": fit_s, "n_basis": training.n_basis, "scenarios": {},
              "log_period": scene.config.log_period, "query_period": scene.config.query_period}
    for name in SWITCHING_SCENARIOS:
        run = _campaign_run(isw, training, name)
        runs = [isw.simulate(scene, model, p_start=run.p_start, q_start=run.q_start, pushes=run.pushes,
                             keep_logs=False).metrics for _ in range(repeats)]
        sim = runs[0]["sim_time_s"]
        walls = [m["wall_s"] for m in runs]
        cpus = [m["cpu_s"] for m in runs]
        result["scenarios"][name] = {
            "sim_time_s": sim, "steps": int(round(sim / 0.001)),
            "rtf_best": sim / min(walls), "rtf_median": sim / float(np.median(walls)),
            "rtf_cpu_best": sim / min(cpus), "rtf_cpu_median": sim / float(np.median(cpus)),
            "us_per_step_median": 1e6 * float(np.median(walls)) / (sim / 0.001),
            "cpu_us_per_step_best": 1e6 * min(cpus) / (sim / 0.001),
            "causes": [m["cause"] for m in runs],
        }
    q0 = _campaign_run(isw, training, "no_push").q_start
    floor_plant, floor_diagram = build_floor("iiwa", q0)
    floor = [run_once(floor_diagram, floor_plant, q0, 2.0)[1]["cpu"] for _ in range(repeats)]
    result["floor_cpu_us_per_step_best"] = 1e6 * min(floor) / 2000
    result["station_floor_cpu_us_per_step_best"] = _station_floor(scene.config, q0, 2.0, repeats)
    result["callback_floor"] = callback_floor(repeats=repeats)
    if profile:
        run = _campaign_run(isw, training, "cross_side")
        with timed_callbacks(switching_callbacks()) as (exclusive, calls):
            metrics = isw.simulate(scene, model, p_start=run.p_start, q_start=run.q_start, pushes=run.pushes,
                                   keep_logs=False).metrics
        steps = metrics["sim_time_s"] / 0.001
        rows = [[group, callback, calls[(group, callback)] / steps, 1e-3 * ns / steps]
                for (group, callback), ns in sorted(exclusive.items(), key=lambda kv: -kv[1])]
        total_us = 1e6 * metrics["cpu_s"] / steps
        python_us = sum(row[3] for row in rows)
        result["callbacks"] = {"scenario": "cross_side", "rows": rows,
                               "total_cpu_us_per_step": total_us,
                               "python_us_per_step": python_us,
                               "rest_us_per_step": total_us - python_us,
                               "python_calls_per_step": sum(row[2] for row in rows)}
    return result


def print_switching(r) -> None:
    print(f"## switching: the Sec. 3.3 campaign's diagram on the grasp station (quick config, N = {r['n_basis']}, "
          f"trained in "
          f"{fmt(r['training_s'])} s)")
    print()
    target = TARGET_RTF["switching"]
    rows = []
    for name, s in r["scenarios"].items():
        verdict = f"{target:g}x: {'met' if s['rtf_cpu_best'] >= target else 'NOT met'} (CPU best)"
        rows.append([name, fmt(s["sim_time_s"]), fmt(s["rtf_best"]), fmt(s["rtf_median"]),
                     fmt(s["rtf_cpu_best"]), fmt(s["cpu_us_per_step_best"]), verdict])
    rows.append(["arm plant (no contact) + C++ JointStiffnessController (floor)", "2", "-", "-",
                 fmt(1e3 / r["floor_cpu_us_per_step_best"]),
                 fmt(r["floor_cpu_us_per_step_best"]), "-"])
    rows.append(["grasp station alone (contact plant, its controllers, monitor)", "2", "-", "-",
                 fmt(1e3 / r["station_floor_cpu_us_per_step_best"]),
                 fmt(r["station_floor_cpu_us_per_step_best"]), "-"])
    print(markdown_table(["scenario", "simulated s", "RTF best (wall)", "RTF median (wall)",
                          "RTF best (CPU)", "CPU us/step (best)", "target"], rows))
    print()
    f = r["callback_floor"]
    print(f"- loggers every {r['log_period']} s, queries every {r['query_period']} s")
    print(f"- one Python callback costs {fmt(f['per_calc_us'])} us per step as an output-port "
          f"Calc and {fmt(f['per_update_us'])} us as a periodic update (floor loop: "
          f"{fmt(f['calc_0'])} us/step; with 5 Calcs {fmt(f['calc_5'])}, with 5 updates "
          f"{fmt(f['update_5'])})")
    print()
    if "callbacks" in r:
        b = r["callbacks"]
        print(f"Python callbacks of `{b['scenario']}`, exclusive time per step (timing wrappers; "
              f"total {fmt(b['total_cpu_us_per_step'])} us/step CPU with the wrappers, "
              f"{fmt(b['python_calls_per_step'])} Python calls per step):")
        print()
        rows = [[g, c, fmt(n), fmt(us)] for g, c, n, us in b["rows"]]
        rows.append(["", "all Python callbacks", "", fmt(b["python_us_per_step"])])
        rows.append(["", "rest: plant step, C++ observer, SceneGraph, loggers, event dispatch, "
                     "trampolines", "", fmt(b["rest_us_per_step"])])
        print(markdown_table(["group", "callback", "calls/step", "us/step"], rows))
        print()
    sys.stdout.flush()


def _camera_loop(mpg, *, width: int, height: int, render: bool, latency: float = 0.0):
    """(diagram, arm, camera) of the ``hoap3_camera`` loop (module docstring); ``render`` False:
    the same diagram with the object's true position as the query (no camera); ``latency`` > 0:
    the images rendered in the render worker process with that latency."""
    import dataclasses

    from drake_dmp.experiments.hoap3_vision.config import CameraConfig
    from drake_dmp.systems.builders.camera_loop import add_camera, add_camera_dmp_chain

    from drake_dmp.stereo import HOAP3_HEAD

    cam = CameraConfig()
    d = HOAP3_QUERY - np.asarray(HOAP3_HEAD.p_C_eye_left) * [1.0, 0.0, 1.0]  # from the eyes' midpoint
    head = dataclasses.replace(cam.head, width=width, height=height, pan_deg=float(np.degrees(np.arctan2(d[1], d[0]))),
                               tilt_deg=float(np.degrees(np.arctan2(-d[2], np.hypot(d[0], d[1])))),
                               render_latency=latency)
    head.calibration_error = dataclasses.replace(head.calibration_error,
                                                 principal_point_std=0.75 * width / 160)
    builder = DiagramBuilder()
    arm = builders.add_arm_with_impedance_control(builder, robot="hoap3_right_arm", time_step=0.001)
    source = builder.AddSystem(ConstantVectorSource(HOAP3_QUERY))
    options = dict(initial_query=HOAP3_QUERY, sampled=False, period=head.triangulator.period,
                   goal_filter_time_constant=0.1)
    if render:
        camera = add_camera(builder, plant=arm.plant, scene_graph=arm.scene_graph, head_config=head,
                            p_WO_port=source.get_output_port())
        _, chain = add_camera_dmp_chain(builder, arm=arm, mpg=mpg, camera=camera,
                                        query_filter_time_constant=cam.query_filter_time_constant, **options)
    else:
        camera, chain = None, builders.add_dmp_chain(builder, arm=arm, mpg=mpg, query_port=source.get_output_port(),
                                                     **options)
    builders.add_loggers(builder, arm=arm, chain=chain)
    return builder.Build(), arm, camera


def bench_camera_loop(mpg, *, seconds: float, repeats: int) -> dict:
    """The ``hoap3_camera`` loop at each of :data:`CAMERA_SIZES` and without rendering."""
    from drake_dmp.systems.camera import shared_render_worker

    q0 = mpg.query(HOAP3_QUERY).y0
    worker = shared_render_worker()
    worker.start()  # importing pydrake in the render process is not part of a loop's cost
    out = {}
    variants = [("no camera", CAMERA_SIZES[0], False, 0.0)] + [
        (f"camera {w}x{h}", (w, h), True, 0.0) for w, h in CAMERA_SIZES] + [
        (f"camera {w}x{h}, render worker (latency {1e3 * CAMERA_LATENCY:.0f} ms)", (w, h), True, CAMERA_LATENCY)
        for w, h in CAMERA_SIZES[:1]]
    for label, size, render, latency in variants:
        diagram, arm, camera = _camera_loop(mpg, width=size[0], height=size[1], render=render, latency=latency)
        if latency > 0:
            run_once(diagram, arm.plant, q0, 0.1)  # the worker builds this scene (once per scene, not per run)
        runs, frames, worker_cpu, requests = [], None, [], []
        for _ in range(repeats):
            worker0, requests0 = worker.cpu_seconds(), worker.requests
            simulator, timing = run_once(diagram, arm.plant, q0, seconds)
            if camera is not None:
                tri = camera.head.triangulator
                frames = int(tri.GetOutputPort("frame_index").Eval(tri.GetMyContextFromRoot(simulator.get_context()))[0])
            if latency > 0:
                worker_cpu.append(worker.cpu_seconds() - worker0)
                requests.append(worker.requests - requests0)
            runs.append(timing)
        wall = sorted(r["wall"] for r in runs)
        cpu = sorted(r["cpu"] for r in runs)
        out[label] = {"rtf_best": seconds / wall[0], "rtf_median": seconds / wall[len(wall) // 2],
                      "rtf_cpu_best": seconds / cpu[0], "wall_s": wall, "cpu_s": cpu, "frames": frames,
                      "machine_busy": [r["machine_busy"] for r in runs], "latency_s": latency,
                      "worker_cpu_s": worker_cpu, "worker_requests": requests}
    base = out["no camera"]
    for label, r in out.items():
        if r["frames"]:
            r["camera_ms_per_frame_cpu"] = 1e3 * (r["cpu_s"][0] - base["cpu_s"][0]) / r["frames"]
            r["camera_ms_per_frame_wall"] = 1e3 * (r["wall_s"][0] - base["wall_s"][0]) / r["frames"]
        if r["worker_cpu_s"]:
            r["worker_ms_per_frame_cpu"] = 1e3 * min(r["worker_cpu_s"]) / r["frames"]
            r["renders_per_simulated_s"] = 2 * max(r["worker_requests"]) / seconds
    return {"seconds": seconds, "repeats": repeats, "query": HOAP3_QUERY.tolist(), "runs": out,
            "target_rtf": TARGET_RTF["hoap3_camera"]}


def print_camera_loop(r) -> None:
    print(f"## hoap3_camera: HOAP-3 arm with the rendered stereo camera in the loop ({r['seconds']:g} s simulated, "
          f"{r['repeats']} runs; target {r['target_rtf']:g}x)")
    print()
    rows = [[label, v["rtf_best"], v["rtf_median"], v["rtf_cpu_best"], v["frames"] or "-",
             v.get("camera_ms_per_frame_cpu"), v.get("camera_ms_per_frame_wall"), v.get("worker_ms_per_frame_cpu", "-"),
             v.get("renders_per_simulated_s", "-"),
             ", ".join(fmt(b) for b in v["machine_busy"] if b is not None)] for label, v in r["runs"].items()]
    print(markdown_table(["diagram", "RTF best", "RTF median", "RTF per CPU s (this process)", "frames",
                          "camera ms/frame (CPU)", "camera ms/frame (wall)", "render worker ms/frame (CPU)",
                          "renders / simulated s", "machine busy"], rows))
    print()
    sys.stdout.flush()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per loop")
    parser.add_argument("--no-profile", action="store_true", help="skip the cProfile run")
    parser.add_argument("--loops", default=",".join(LOOPS),
                        help=f"comma-separated subset of {', '.join(LOOPS)}")
    parser.add_argument("--out", default=str(REPO_ROOT / "bench/results/closed_loop.json"))
    args = parser.parse_args(argv)
    info = environment_info()
    print_header("drake_dmp closed-loop benchmark (bench/bench_closed_loop.py)", info,
                 extra={"load average": loadavg()})
    payload = {"environment": info, "results": {}}
    mpgs = {}
    for name in args.loops.split(","):
        if name not in LOOPS:
            raise SystemExit(f"unknown loop {name!r}; choose from {LOOPS}")
        if name == "switching":
            result = bench_switching(repeats=args.repeats, profile=not args.no_profile)
            payload["results"][name] = result
            print_switching(result)
            continue
        if name == "hoap3_camera":
            if "hoap3" not in mpgs:
                db = hoap3_reach_database()
                mpg, fit_s = time_once(dd.MPG.fit, db, n_basis=N_BASIS, n_restarts=0)
                mpgs["hoap3"] = mpg, (f"MPG {len(db)} examples x {db.dof} DOF x {N_BASIS} basis "
                                      f"(p = {mpg.param_size}), fit {fit_s:.1f} s")
            result = bench_camera_loop(mpgs["hoap3"][0], seconds=min(args.seconds, 3.0), repeats=args.repeats)
            payload["results"][name] = result
            print_camera_loop(result)
            continue
        robot = "iiwa" if name.startswith("iiwa") else "hoap3"
        if robot not in mpgs:
            db = arm7_like_database() if robot == "iiwa" else hoap3_reach_database()
            # One optimizer start: the fit's quality does not change the cost of a query.
            mpg, fit_s = time_once(dd.MPG.fit, db, n_basis=N_BASIS, n_restarts=0)
            mpgs[robot] = mpg, (f"MPG {len(db)} examples x {db.dof} DOF x {N_BASIS} basis "
                                f"(p = {mpg.param_size}), fit {fit_s:.1f} s")
        mpg, mpg_info = mpgs[robot]
        result = bench_loop(name, mpg, seconds=args.seconds, repeats=args.repeats,
                             profile=not args.no_profile)
        result["mpg"] = mpg_info
        payload["results"][name] = result
        print_loop(name, result, mpg_info=mpg_info)
    path = write_json(args.out, payload)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
