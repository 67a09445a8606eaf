"""The Sec. 3.2 closed loops with the rendered stereo camera in the diagram, wired by
:mod:`drake_dmp.systems.builders` calls (``add_arm_with_impedance_control`` +
:func:`~drake_dmp.systems.builders.camera_loop.add_camera` + ``add_camera_dmp_chain``; the walk
with ``add_hoap3_with_base_control`` + ``add_camera`` + ``add_walk_then_reach``), and the camera
model of the experiment (:class:`CameraModel`: the rigs, a render-only scene, the estimates of
many object positions)."""

import dataclasses
import time

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp import stereo
from drake_dmp.experiments.hoap3_vision.config import CameraConfig
from drake_dmp.experiments.hoap3_vision.demos import Setup
from drake_dmp.experiments.hoap3_vision.loop import (ArmRun, WalkRun, add_hoap3_and_object, add_logged_walk_then_reach,
                                                     initial_p_CO, log_arrays, run_walk)
from drake_dmp.robots import hoap3_arm_fk
from drake_dmp.systems.builders import (ClosedLoopHandles, add_arm_with_impedance_control, add_loggers, advance_until,
                                        make_simulator, set_arm_state)
from drake_dmp.systems.builders.camera_loop import add_camera, add_camera_dmp_chain, add_camera_scene, add_query_filter
from drake_dmp.systems.builders.stereo import hoap3_head_rigs
from drake_dmp.systems.camera import StereoTriangulator, detect_blob
from drake_dmp.systems.sources import ObjectMotionConfig, ObjectMotionSource

__all__ = ["CameraModel", "head_config", "simulate_arm_camera", "simulate_walking_camera", "HIDDEN_W"]

#: Where a scene object is out of view (under the floor).
HIDDEN_W = (0.0, 0.0, -10.0)


def head_config(cam: CameraConfig, *, side: str = "right", calibration_seed: int | None = None, multiple_blobs=None,
                min_fill: float | None = None):
    """The ``StereoHeadConfig`` of ``cam`` for the arm ``side`` (the left arm: ``left_gaze_deg``),
    with another calibration draw, blob policy or fill threshold if given."""
    head = dataclasses.replace(cam.head)
    if min_fill is not None:
        head.triangulator = dataclasses.replace(head.triangulator, min_fill=float(min_fill))
    if side == "left":
        head.pan_deg, head.tilt_deg = (float(a) for a in cam.left_gaze_deg)
    if calibration_seed is not None:
        head.calibration_seed = int(calibration_seed)
    if multiple_blobs is not None:
        head.detector = dataclasses.replace(head.detector, multiple_blobs=multiple_blobs)
    return head


class CameraModel:
    """The camera of the experiment for one arm ``side``: the true rig, the believed one
    (calibration ``head.calibration_seed``) and the recalibrated one (``recalibration_seed``),
    and one render-only scene (one diagram, one context) to estimate many object positions."""

    def __init__(self, cam: CameraConfig, *, side: str = "right", arm_q=None):
        self.config, self.side = cam, side
        self.head = head_config(cam, side=side)
        self.true_rig, self.believed_rig = hoap3_head_rigs(self.head)
        _, self.recalibrated_rig = hoap3_head_rigs(head_config(cam, side=side, calibration_seed=cam.recalibration_seed))
        self.recalibrated = StereoTriangulator(self.recalibrated_rig, self.head.triangulator)
        builder = DiagramBuilder()  # rendered here, without latency (a still scene per call)
        self.scene = add_camera_scene(builder, side=side, head_config=dataclasses.replace(self.head, render_latency=0.0),
                                      object_radius=cam.object_radius)
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        if arm_q is not None:
            self.scene.set_arm(self.context, arm_q)
        self.render_seconds, self.renders = 0.0, 0

    def predicted(self, p_CO, rig=None) -> np.ndarray:
        """The noise-free estimate of a perfect detector (:func:`drake_dmp.stereo.predicted_estimate`)."""
        rig = self.believed_rig if rig is None else rig
        return stereo.predicted_estimate(self.true_rig, rig, p_CO, radius=self.config.object_radius).p_CO

    def measure(self, points, *, key_offset: int) -> dict:
        """Renders the object at each of ``points`` (n, 3, CHEST) in the one context and returns
        arrays: ``p`` (the estimate with the image noise of frame key ``key_offset + i``, NaN if
        the frame is invalid), ``p_clean`` (the same images without noise: the systematic part),
        ``p_recalibrated`` (the noisy detections triangulated with the recalibrated rig),
        ``status`` (the triangulator's), ``n_pixels`` (left, right), ``fill`` (of the noise-free
        blobs, :meth:`fill`), ``seconds`` (all of it,
        wall) and ``frame_seconds`` (what a loop's frame does: render both images, detect with
        noise, triangulate; wall)."""
        camera = self.scene.camera
        out = {"p": [], "p_clean": [], "p_recalibrated": [], "status": [], "n_pixels": [], "fill": []}
        detectors, triangulator = camera.head.detectors, camera.head.triangulator
        configs = [d.config for d in detectors]
        nan3 = np.full(3, np.nan)
        start, frame_seconds = time.perf_counter(), 0.0
        for i, p in enumerate(np.asarray(points, dtype=float)):
            camera.place(self.context, "object", p)
            t0 = time.perf_counter()  # what a frame of the loop does: render, detect (with noise), triangulate
            images = camera.head.color_images(self.context)
            rgb = [image.data[..., :3] for image in images]
            noisy = [detect_blob(d.noisy_rgb(x, key_offset + i), c).to_vector() if c.noise_std > 0 else
                     detect_blob(x, c).to_vector() for d, x, c in zip(detectors, rgb, configs)]
            p_noisy, _, status = triangulator.triangulate(*noisy)
            frame_seconds += time.perf_counter() - t0
            clean = [detect_blob(x, c).to_vector() for x, c in zip(rgb, configs)]
            p_clean, _, _ = triangulator.triangulate(*clean)
            p_recal, _, _ = self.recalibrated.triangulate(*noisy)
            for key, value in (("p", p_noisy), ("p_clean", p_clean), ("p_recalibrated", p_recal)):
                out[key].append(nan3 if value is None else value)
            out["status"].append(status)
            out["n_pixels"].append((noisy[0][3], noisy[1][3]))
            out["fill"].append(self.fill(clean, p_clean))
        seconds = time.perf_counter() - start
        self.render_seconds, self.renders = self.render_seconds + seconds, self.renders + len(out["p"])
        camera.place(self.context, "object", HIDDEN_W)
        return {**{k: np.asarray(v, dtype=float) for k, v in out.items()}, "seconds": seconds,
                "frame_seconds": frame_seconds}

    def fill(self, detections, p_CO) -> float:
        """The smaller of the two blobs' pixel counts over the pixels of the object's expected image
        at ``p_CO`` (believed cameras; :func:`drake_dmp.stereo.sphere_image_area`); NaN without an
        estimate. What the triangulator's fill check compares with ``min_fill``."""
        if p_CO is None:
            return float("nan")
        rig, r = self.believed_rig, self.config.object_radius
        return min(float(d[3]) / float(stereo.sphere_image_area(camera, p_CO, r))
                   for d, camera in zip(detections, (rig.left, rig.right)))

    def images(self, p_CO) -> tuple:
        """The (left, right) RGB images (height, width, 3) of the object at ``p_CO``, with the
        image noise of frame 0, and their detection vectors [u, v, valid, n_pixels, n_blobs]."""
        camera = self.scene.camera
        camera.place(self.context, "object", p_CO)
        rgb = [image.data[..., :3].copy() for image in camera.head.color_images(self.context)]
        camera.place(self.context, "object", HIDDEN_W)
        noisy = [d.noisy_rgb(x, 0) if d.config.noise_std > 0 else x.astype(float)
                 for d, x in zip(camera.head.detectors, rgb)]
        detections = [detect_blob(x, d.config).to_vector() for x, d in zip(noisy, camera.head.detectors)]
        return [np.clip(x, 0, 255).astype(np.uint8) for x in noisy], detections


def simulate_arm_camera(setup: Setup, model: CameraModel, *, mpg, motion: ObjectMotionConfig, side: str = "right",
                        goal_filter_time_constant: float | None = None, query_filter_time_constant: float | None = None,
                        occluder_W=None, distractor=None, multiple_blobs: str | None = None,
                        min_fill: float | None = None, t_final: float | None = None) -> ArmRun:
    """One arm closed loop with the camera in the diagram: ObjectMotionSource -> the object's
    geometry -> two RgbdSensors -> BlobDetectors -> StereoTriangulator (believed calibration)
    -> [query low-pass] -> GPR -> DmpSystem -> impedance controller -> HOAP-3 arm (chest
    welded: world = CHEST). ``occluder_W``: the grey box's position (static); ``distractor``:
    (times (2,), p_W (3,)), a second red sphere visible between the two times; ``min_fill``:
    another threshold of the triangulator's fill check (0: off). The filters
    default to the config's goal filter and the camera's query low-pass. Simulated to
    ``t_final`` (default: as :func:`~.loop.simulate_arm`). The log ``valid`` is the
    triangulator's, ``status`` its reason code."""
    c, cam = setup.config, model.config
    t_g = c.goal_filter_time_constant if goal_filter_time_constant is None else goal_filter_time_constant
    t_q = cam.query_filter_time_constant if query_filter_time_constant is None else query_filter_time_constant
    head = head_config(cam, side=side, multiple_blobs=multiple_blobs, min_fill=min_fill)
    q0 = (1.0 if side == "right" else -1.0) * setup.theta_start
    seen0 = model.predicted(np.asarray(motion.waypoints[0], dtype=float))
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot=f"hoap3_{side}_arm", time_step=c.time_step)
    source = builder.AddNamedSystem("object_motion", ObjectMotionSource(motion))
    distractor_port = None
    if distractor is not None:
        (t_on, t_off), p_d = distractor
        hidden = np.asarray(HIDDEN_W, dtype=float)
        steps = PiecewisePolynomial.ZeroOrderHold([0.0, t_on, t_off, t_off + 1.0],
                                                  np.column_stack([hidden, p_d, hidden, hidden]))
        distractor_port = builder.AddNamedSystem("distractor_schedule", TrajectorySource(steps)).get_output_port()
    camera = add_camera(builder, plant=arm.plant, scene_graph=arm.scene_graph, head_config=head,
                        object_radius=cam.object_radius, occluder_size=cam.occluder_size if occluder_W is not None
                        else None, distractor=distractor is not None, p_WO_port=source.GetOutputPort("p_WO"),
                        distractor_port=distractor_port)
    query_filter, chain = add_camera_dmp_chain(
        builder, arm=arm, mpg=mpg, camera=camera, query_filter_time_constant=t_q, initial_query=seen0,
        sampled=c.gpr_sampled, period=head.triangulator.period, goal_filter_time_constant=t_g)
    handles = ClosedLoopHandles(arm=arm, chain=chain)
    triangulator = camera.head.triangulator
    extra = {"p_true": source.GetOutputPort("p_WO"), "valid": camera.valid, "estimate": camera.head.p_CO_estimated,
             "status": triangulator.GetOutputPort("status"), "a_desired": chain.dmp.GetOutputPort("ydd_desired")}
    if t_g > 0:
        extra["filtered_goal"] = chain.dmp.GetOutputPort("filtered_goal")
    if triangulator.HasOutputPort("fill"):
        extra["fill"] = triangulator.GetOutputPort("fill")
    handles.loggers.update(add_loggers(builder, handles, extra=extra))
    diagram = builder.Build()

    initial_params = mpg.query(seen0)
    if t_final is None:
        tau_end = mpg.query(model.predicted(np.asarray(motion.waypoints[-1], dtype=float))).tau
        t_final = max(initial_params.tau, float(motion.times[-1]), tau_end) + c.settle_time
    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    set_arm_state(arm, context, q=q0)
    if occluder_W is not None:
        camera.place(context, "occluder", occluder_W)
    camera.set_estimate(context, seen0)
    chain.dmp.SetInitialState(chain.dmp.GetMyMutableContextFromRoot(context), y0=q0)
    if query_filter is not None:
        query_filter.set_initial_output_value(query_filter.GetMyMutableContextFromRoot(context), seen0)
    advanced = advance_until(simulator, t_final=t_final, check_period=max(t_final, 1e-9))

    t, data = log_arrays(handles, context)
    nj = arm.num_joints
    q, params = data["state"][:, :nj], data["dmp_params"]
    return ArmRun(side=side, t=t, q=q, v=data["state"][:, nj:],
                  q_desired=data["q_desired"], v_desired=data["v_desired"], a_desired=data["a_desired"],
                  query=data["query"], valid=data["valid"][:, 0], status=data["status"][:, 0], p_true=data["p_true"],
                  estimate=data["estimate"],
                  fill=data["fill"][:, 0] if "fill" in data else None,
                  goal=params[:, 1:1 + nj], tau=params[:, 0], variance=data["variance"][:, 0],
                  actuation=data["actuation"], hand=hoap3_arm_fk(q, side=side), q0=q0, initial_params=initial_params,
                  wall_seconds=advanced.wall_seconds, filtered_goal=data.get("filtered_goal", params[:, 1:1 + nj]))


def simulate_walking_camera(setup: Setup, model: CameraModel, *, mpg) -> WalkRun:
    """:func:`~.loop.simulate_walking` with the camera: the object is a red sphere at
    ``walking.object_W`` in the world, the head's cameras move with the base, the estimate (in
    the CHEST frame) drives the supervisor, the stepping pattern and the GPR -> DMP chain of the
    right arm (with the camera's query low-pass)."""
    cam, w = model.config, setup.config.walking
    builder = DiagramBuilder()
    robot, obj, in_chest = add_hoap3_and_object(builder, setup=setup, walking=w, source_name="object_position")
    plant = robot.plant
    camera = add_camera(builder, plant=plant, scene_graph=robot.body.scene_graph, head_config=model.head,
                        object_radius=cam.object_radius, p_WO_port=obj.get_output_port())
    estimate, query_filter = add_query_filter(builder, camera.p_CO_estimated, cam.query_filter_time_constant)
    supervisor, dmp, handles = add_logged_walk_then_reach(
        builder, setup=setup, walking=w, robot=robot, mpg=mpg, estimate_port=estimate,
        period=model.head.triangulator.period, p_CO_true_port=in_chest.GetOutputPort("p_BO"), valid_port=camera.valid)
    diagram = builder.Build()

    simulator = make_simulator(diagram)
    context = simulator.get_mutable_context()
    robot.set_state(context, right_arm=setup.theta_start, left_arm=-setup.theta_start)
    p_CO0 = initial_p_CO(w)
    seen0 = model.predicted(p_CO0)
    camera.set_estimate(context, seen0)
    if query_filter is not None:
        query_filter.set_initial_output_value(query_filter.GetMyMutableContextFromRoot(context), seen0)
    dmp.SetInitialState(dmp.GetMyMutableContextFromRoot(context), y0=setup.theta_start)
    return run_walk(simulator, walking=w, robot=robot, supervisor=supervisor, handles=handles)
