"""The Sec. 3.2 closed loops, wired by :mod:`drake_dmp.systems.builders` calls and run by
``advance_until``: :func:`simulate_arm` (``add_arm_with_impedance_control`` +
``add_vision_dmp_chain``) and :func:`simulate_walking` (``add_hoap3_with_base_control`` +
``add_noisy_vision`` + ``add_walk_then_reach``), logged at 1 ms (``add_loggers``)."""

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dmp import robots
from drake_dmp.experiments.hoap3_vision.config import FaultConfig, WalkingConfig
from drake_dmp.experiments.hoap3_vision.demos import Setup
from drake_dmp.robots import (HOAP3_MIRROR, HOAP3_P_WAIST_CHEST, HOAP3_WAIST_HEIGHT, hoap3_arm_fk,
                             hoap3_chest_and_point_in_world)
from drake_dmp.systems.builders import (ClosedLoopHandles, add_arm_with_impedance_control, add_hoap3_with_base_control,
                                        add_loggers, add_vision_dmp_chain, add_walk_then_reach, advance_until,
                                        make_simulator, set_arm_state)
from drake_dmp.systems.sources import ObjectMotionConfig, ObjectMotionSource
from drake_dmp.systems.supervision import PointInBodyFrame, ReachSupervisorConfig, SteppingPatternConfig
from drake_dmp.systems.vision import VisionConfig, VisionFaults, add_noisy_vision, seed_vision_noise

__all__ = ["ArmRun", "WalkRun", "simulate_arm", "simulate_walking"]


class ArmRun(SimpleNamespace):
    """The logs of one arm closed loop (1 ms samples, CHEST frame): t (n,); q, v, and the DMP's q_desired,
    v_desired, a_desired (n, 4); the GPR's query (the vision estimate) and the object p_true (n, 3), vision's
    ``valid``, tau, variance (n,); the goal, ``filtered_goal`` (= goal without filter), actuation (n, 4); the hand
    FK(q) (n, 3); with faults ``uniform`` (n, 2), their draws; q0, ``initial_params`` (the DMP at the start),
    ``side``, ``wall_seconds``."""

    def fk(self, theta):
        return hoap3_arm_fk(theta, side=self.side)

    def arrays(self) -> dict:
        """The arrays of the run (the log group of the behaviour that made it)."""
        out = {k: v for k, v in vars(self).items()
               if k not in ("side", "wall_seconds", "initial_params") and v is not None}
        return {**out, "initial_params": self.initial_params.to_vector()}


def simulate_arm(setup: Setup, *, side: str = "right", motion: ObjectMotionConfig,
                 vision_config: VisionConfig | None = None, seed: int | None = None,
                 faults: FaultConfig | None = None, goal_filter_time_constant: float | None = None,
                 query_filter_time_constant: float | None = None, symmetric_vision: bool = True,
                 t_final: float | None = None) -> ArmRun:
    """One arm closed loop: ObjectMotionSource -> NoisyVision -> [query low-pass] -> GPR ->
    DmpSystem -> impedance controller -> HOAP-3 arm (chest welded: world = CHEST).

    ``side="left"``: the mirrored database (:meth:`Setup.mpg` "left") on the left arm; with
    ``symmetric_vision`` the vision error is the mirror image of the right side's (a stereo
    head symmetric about the sagittal plane). The arm and the DMP start at rest at the start
    configuration (negated on the left). The filter time constants default to the config's;
    ``faults``: the scheduled faults and the random ones (replacing the vision config's
    probabilities). Simulated to ``t_final`` (default: the longest of the initial and final
    generalized durations and the motion, plus ``settle_time``).
    """
    c = setup.config
    if side not in ("right", "left"):
        raise ValueError(f"simulate_arm: side must be 'right' or 'left', got {side!r}")
    vision_config = setup.vision_config if vision_config is None else vision_config
    t_g = c.goal_filter_time_constant if goal_filter_time_constant is None else goal_filter_time_constant
    t_q = c.query_filter_time_constant if query_filter_time_constant is None else query_filter_time_constant
    schedule = None
    if faults is not None:
        vision_config = dataclasses.replace(
            vision_config, dropout_probability=faults.dropout_probability,
            outlier_probability=faults.outlier_probability, outlier_magnitude=faults.outlier_magnitude)
        schedule = VisionFaults(dropped_frames=list(faults.dropped_frames), outlier_frames=list(faults.outlier_frames))
    mpg = setup.mpg("vision" if side == "right" else "left")
    q0 = (1.0 if side == "right" else -1.0) * setup.theta_start
    mirror = side == "left" and symmetric_vision

    def seen(p):  # the noise-free estimate, in the frame of the query
        p = np.asarray(p, dtype=float)
        return HOAP3_MIRROR * setup.vision_error.estimate(HOAP3_MIRROR * p) if mirror else setup.vision_error.estimate(p)

    seen0 = seen(motion.waypoints[0])
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=f"hoap3_{side}_arm", time_step=c.time_step)
    source = builder.AddNamedSystem("object", ObjectMotionSource(motion))
    vision, query_filter, chain = add_vision_dmp_chain(
        builder, arm=arm, mpg=mpg, p_WO_true_port=source.GetOutputPort("p_WO"), vision_config=vision_config,
        seed=c.vision_seed if seed is None else seed, faults=schedule, reflection=HOAP3_MIRROR if mirror else None,
        query_filter_time_constant=t_q, initial_query=seen0, sampled=c.gpr_sampled, period=vision_config.period,
        goal_filter_time_constant=t_g)
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    extra = {"p_true": source.GetOutputPort("p_WO"), "valid": vision.GetOutputPort("valid"),
             "a_desired": chain.dmp.GetOutputPort("ydd_desired")}
    if vision.fault_schedule is not None:
        extra["uniform"] = vision.fault_schedule.GetOutputPort("uniform")
    if t_g > 0:
        extra["filtered_goal"] = chain.dmp.GetOutputPort("filtered_goal")
    handles.loggers.update(add_loggers(builder, handles, extra=extra))
    diagram = builder.Build()

    initial_params = mpg.query(seen0)
    if t_final is None:
        tau_end = mpg.query(seen(motion.waypoints[-1])).tau
        t_final = max(initial_params.tau, float(motion.times[-1]), tau_end) + c.settle_time
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(arm, context, q=q0)
    seed_vision_noise(vision, context)
    vision.set_estimate(vision.GetMyMutableContextFromRoot(context), HOAP3_MIRROR * seen0 if mirror else seen0)
    chain.dmp.SetInitialState(chain.dmp.GetMyMutableContextFromRoot(context), y0=q0)
    if query_filter is not None:
        query_filter.set_initial_output_value(query_filter.GetMyMutableContextFromRoot(context), seen0)
    advanced = advance_until(simulator, t_final=t_final, check_period=max(t_final, 1e-9))  # no stopping rule

    t, data = log_arrays(handles, context)
    nj = arm.num_joints
    q, params = data["state"][:, :nj], data["dmp_params"]
    return ArmRun(side=side, t=t, q=q, v=data["state"][:, nj:],
                  q_desired=data["q_desired"], v_desired=data["v_desired"], a_desired=data["a_desired"],
                  query=data["query"], valid=data["valid"][:, 0], p_true=data["p_true"], goal=params[:, 1:1 + nj],
                  tau=params[:, 0], variance=data["variance"][:, 0], actuation=data["actuation"],
                  hand=hoap3_arm_fk(q, side=side), q0=q0, initial_params=initial_params,
                  wall_seconds=advanced.wall_seconds, uniform=data.get("uniform"),
                  filtered_goal=data.get("filtered_goal", params[:, 1:1 + nj]))


class WalkRun(SimpleNamespace):
    """The logs of the walking behaviour as attributes (1 ms samples): t; q, v, q_desired (n, 11:
    base x, y, yaw, right arm, left arm); the supervisor's ``mode``; the object in the CHEST frame
    (``p_CO_true``, ``p_CO_estimated``); vision's ``valid``, the GPR ``variance``, the DMP
    ``phase``, the stepping pattern's ``step_count`` and ``stepping``; the right hand in CHEST and
    world (``hand_C``, ``hand_W``), ``chest_W``, ``object_W``; the times ``t_reach``, ``t_done``
    (nan if never) and ``wall_seconds``."""

    def arrays(self) -> dict:
        """The arrays of the run (the ``walking`` log group)."""
        return {k: np.asarray(v) for k, v in vars(self).items() if k != "wall_seconds"}


def simulate_walking(setup: Setup, *, walking: WalkingConfig | None = None, seed: int | None = None) -> WalkRun:
    """The full HOAP-3 (base x, y, yaw, both arms under one impedance controller, the base
    position-controlled with ``base_stiffness``) walks towards an object outside the
    workspace, then reaches it with the right arm: plant.body_poses -> PointInBodyFrame(chest)
    -> NoisyVision -> ``add_walk_then_reach`` (ReachSupervisor WALK -> REACH -> DONE, the
    SteppingPattern on the base, the GPR -> DMP chain on the right arm). Simulated until DONE
    + ``settle_time`` (at most ``max_time``)."""
    c = setup.config
    w = c.walking if walking is None else walking
    builder = DiagramBuilder()
    robot, _, in_chest = add_hoap3_and_object(builder, setup=setup, walking=w, source_name="object")
    vcfg = setup.vision_config
    vision = add_noisy_vision(builder, config=vcfg, seed=c.vision_seed if seed is None else seed,
                              p_WO_true_port=in_chest.GetOutputPort("p_BO"))
    supervisor, dmp, handles = add_logged_walk_then_reach(
        builder, setup=setup, walking=w, robot=robot, mpg=setup.mpg("vision"),
        estimate_port=vision.GetOutputPort("p_WO_estimated"), period=vcfg.period,
        p_CO_true_port=in_chest.GetOutputPort("p_BO"), valid_port=vision.GetOutputPort("valid"))
    diagram = builder.Build()

    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    robot.set_state(context, right_arm=setup.theta_start, left_arm=-setup.theta_start)
    seed_vision_noise(vision, context)
    p_CO0 = initial_p_CO(w)
    vision.set_estimate(vision.GetMyMutableContextFromRoot(context), setup.vision_error.estimate(p_CO0))
    dmp.SetInitialState(dmp.GetMyMutableContextFromRoot(context), y0=setup.theta_start)
    return run_walk(simulator, walking=w, robot=robot, supervisor=supervisor, handles=handles)


def log_arrays(handles, context):
    """The sample times (n,) and the arrays (n, size) by name of ``handles``' loggers in ``context``, cut to
    the shortest log's n samples."""
    logs = handles.logs(context)
    n = min(log.sample_times().size for log in logs.values())
    return logs["state"].sample_times()[:n], {name: log.data()[:, :n].T for name, log in logs.items()}


def initial_p_CO(walking: WalkingConfig):
    """The object ``walking.object_W`` in the CHEST frame of the robot at its start (base at the origin)."""
    return np.asarray(walking.object_W) - np.array([HOAP3_P_WAIST_CHEST[0], 0.0,
                                                    HOAP3_WAIST_HEIGHT + HOAP3_P_WAIST_CHEST[2]])


def add_hoap3_and_object(builder, *, setup: Setup, walking: WalkingConfig, source_name: str):
    """The full HOAP-3 (``add_hoap3_with_base_control``, the base at ``walking.base_stiffness``), the object at
    ``walking.object_W`` (a ConstantVectorSource named ``source_name``) and the object in the CHEST frame
    (PointInBodyFrame "object_in_chest" on the plant's body poses); returns (robot, source, in_chest)."""
    c, w = setup.config, walking
    robot = add_hoap3_with_base_control(builder, time_step=c.time_step, base_stiffness=w.base_stiffness)
    plant = robot.plant
    obj = builder.AddNamedSystem(source_name, ConstantVectorSource(np.asarray(w.object_W, dtype=float)))
    in_chest = builder.AddNamedSystem("object_in_chest", PointInBodyFrame(plant, robots.HOAP3_CHEST_FRAME))
    builder.Connect(plant.get_body_poses_output_port(), in_chest.GetInputPort("body_poses"))
    builder.Connect(obj.get_output_port(), in_chest.GetInputPort("p_WO"))
    return robot, obj, in_chest


def add_logged_walk_then_reach(builder, *, setup: Setup, walking: WalkingConfig, robot, mpg, estimate_port, period,
                               p_CO_true_port, valid_port):
    """``add_walk_then_reach`` with the ReachSupervisor and SteppingPattern of ``walking`` (the GPR -> DMP chain
    of the right arm on ``mpg`` from ``estimate_port``, every ``period``) and the loggers of a :class:`WalkRun`
    (the object in CHEST at ``p_CO_true_port``, the estimate's ``valid_port``); returns (supervisor, dmp,
    handles)."""
    c, w = setup.config, walking
    supervisor, stepper, chain = add_walk_then_reach(
        builder, robot=robot, mpg=mpg, estimate_port=estimate_port,
        supervisor_config=ReachSupervisorConfig(box_lo=c.box_lo, box_hi=c.box_hi, inside_margin=w.inside_margin,
                                                variance_threshold=w.variance_threshold, done_phase=w.done_phase),
        stepping_config=SteppingPatternConfig(
            step_duration=w.step_duration, pause_duration=w.pause_duration, step_length=w.step_length,
            max_turn=np.deg2rad(w.max_turn_deg), target_C=setup.box_center.tolist(),
            p_CW=(-np.asarray(HOAP3_P_WAIST_CHEST)).tolist()),
        arm_start=setup.theta_start, sampled=c.gpr_sampled, period=period,
        goal_filter_time_constant=c.goal_filter_time_constant)
    dmp = chain.dmp
    handles = ClosedLoopHandles(arm=robot.body, chain=chain)
    handles.loggers.update(add_loggers(builder, handles, extra={
        "q_desired_body": robot.q_desired, "mode": supervisor.GetOutputPort("mode"),
        "p_CO_true": p_CO_true_port, "valid": valid_port,
        "phase": dmp.GetOutputPort("phase"), "step_count": stepper.GetOutputPort("step_count"),
        "stepping": stepper.GetOutputPort("stepping")}))
    return supervisor, dmp, handles


def run_walk(simulator, *, walking: WalkingConfig, robot, supervisor, handles) -> WalkRun:
    """Simulates the walk (the context of ``simulator`` set to its start) until the ``supervisor`` is DONE +
    ``walking.settle_time`` (at most ``walking.max_time``); the :class:`WalkRun` of ``handles``' logs."""
    w = walking
    context = simulator.get_mutable_context()

    def mode_state(root_context):  # (mode, t_reach, t_done) of the supervisor
        return supervisor.GetMyContextFromRoot(root_context).get_discrete_state(0).CopyToVector()

    def done(root_context):  # the time of DONE, once the supervisor is there
        state = mode_state(root_context)
        return float(state[2]) if state[0] >= 2 else None

    advanced = advance_until(simulator, t_final=w.max_time, done=done, check_period=0.1, settle_time=w.settle_time)
    t, data = log_arrays(handles, context)
    nq = robot.plant.num_positions()
    q = robot.to_parts(data["state"][:, :nq])
    hand_C = hoap3_arm_fk(q[:, 3:7], side="right")
    chest_W, hand_W = hoap3_chest_and_point_in_world(q, hand_C)
    return WalkRun(t=t, q=q, v=robot.to_parts(data["state"][:, nq:]),
                   q_desired=robot.to_parts(data["q_desired_body"]), mode=data["mode"][:, 0],
                   p_CO_true=data["p_CO_true"], p_CO_estimated=data["query"], valid=data["valid"][:, 0],
                   variance=data["variance"][:, 0], phase=data["phase"][:, 0], step_count=data["step_count"][:, 0],
                   stepping=data["stepping"][:, 0], hand_C=hand_C, hand_W=hand_W, chest_W=chest_W,
                   object_W=np.asarray(w.object_W, dtype=float), t_reach=float(mode_state(context)[1]),
                   t_done=advanced.t_done if advanced.stopped else math.nan, wall_seconds=advanced.wall_seconds)
