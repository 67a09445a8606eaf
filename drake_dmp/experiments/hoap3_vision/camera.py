"""The "camera" behaviour of Sec. 3.2: the same experiment with a rendered stereo camera (the
HOAP-3 head's two RgbdSensors, Drake's VTK renderer, blob detection, triangulation with the
believed calibration; :mod:`drake_dmp.systems.builders.camera_loop`).

* Demonstrations: each one's query is what the camera sees of an object placed where the hand
  ended (the arm moved back to its start posture, out of the way), as in kinesthetic teaching;
  the MPG "camera" is trained on them.
* Accuracy map (``accuracy_spacing``, rendered): learned (trained and queried with calibration
  ``head.calibration_seed``), not learned (trained on the true end points, queried with the
  camera), recalibrated (learned, queried after a new draw ``recalibration_seed``), GPR alone
  (true, true), and the error-field model's rows on the same grid (cheaper, no rendering).
  The systematic error of the chain is measured: the noise-free detections of the rendered
  images, triangulated, against the true positions.
* Loops with the camera in the diagram: static object and moving object (the camera design,
  goal filter + query low-pass, against the no-filter baseline), walking (the cameras move with
  the base), the left arm (the mirrored database of the camera queries; the head turned to the
  left box), vision faults (an occluder hides the moving object for part of the reach; a second
  object of the same colour appears, with the detector's "reject" rule and with "largest").

:func:`camera_behaviour` returns ``(numbers, logs)``; ``numbers`` holds ``accuracy_mm``
(learned, not_learned, recalibrated, gpr_alone: means over the grid), ``systematic_error_mm``
(mean, max over the grid), ``ms_per_frame`` (render + detect + triangulate a stereo pair),
``render_latency_s`` (the loops' render worker latency; 0: rendered in the diagram) and a dict
per part.
"""

import time

import numpy as np

from drake_dmp import stereo
from drake_dmp.analysis import frame_indices
from drake_dmp.experiments.hoap3_vision.behaviours import log_path, smoothness_by_design
from drake_dmp.experiments.hoap3_vision.camera_loop import (CameraModel, head_config, simulate_arm_camera,
                                                            simulate_walking_camera)
from drake_dmp.experiments.hoap3_vision.demos import Setup, fk_left, fk_right
from drake_dmp.experiments.hoap3_vision.metrics import reach_metrics, round_floats, walking_metrics
from drake_dmp.grids import grid_points
from drake_dmp.mpg import MPG
from drake_dmp.robots import HOAP3_MIRROR, mirror_database
from drake_dmp.systems.builders.stereo import hoap3_head_rigs
from drake_dmp.systems.camera import shared_render_worker
from drake_dmp.systems.sources import ObjectMotionConfig

__all__ = ["CameraSetup", "camera_setup", "camera_behaviour", "invalid_bursts"]

#: Noise keys of the rendered maps (the closed loops use the frame index 0, 1, 2, ...).
_DEMO_KEYS, _GRID_KEYS = 1_000_000, 2_000_000


class CameraSetup:
    """What the camera parts share (on ``setup.camera``): the right arm's camera model, the
    demonstrations' camera queries and measurements, the MPGs trained on them (right, and
    mirrored for the left arm)."""

    def __init__(self, setup: Setup):
        c, self.setup = setup.config, setup
        self.config = c.camera
        if c.camera.head.render_latency > 0:  # the loops' render process imports pydrake while the maps render

            shared_render_worker().start()
        self.right = CameraModel(c.camera, side="right", arm_q=setup.theta_start)
        t0 = time.perf_counter()
        self.demos = self.right.measure(setup.targets, key_offset=_DEMO_KEYS)
        bad = np.flatnonzero(~np.all(np.isfinite(self.demos["p"]), axis=1))
        if bad.size:
            raise ValueError(f"3.2 camera: no valid estimate of the object at the end points of demonstrations "
                             f"{bad.tolist()} (triangulator status {self.demos['status'][bad].tolist()}: 1 no blob, 2 "
                             f"ray gap, 3 depth, 5 fill below camera.head.triangulator.min_fill); change the gaze "
                             f"(camera.head pan_deg / tilt_deg), the fill threshold or the workspace")
        self.db = setup._database(self.demos["p"])
        self.hyperparams = setup.estimate_hyperparams(self.db)
        self.mpg = MPG.fit(self.db, n_basis=setup.chosen_n_basis(), hyperparams=self.hyperparams,
                           n_restarts=c.gpr_restarts, seed=c.gpr_seed)
        self.seconds = time.perf_counter() - t0
        self._left = None

    def left(self):
        """(the left arm's camera model, the MPG of the mirrored camera database)."""
        if self._left is None:
            c = self.setup.config
            model = CameraModel(self.config, side="left", arm_q=-self.setup.theta_start)
            db = mirror_database(self.db, query_reflection=HOAP3_MIRROR, joint_signs=-1.0)
            self._left = model, MPG.fit(db, n_basis=self.setup.chosen_n_basis(), hyperparams=self.hyperparams,
                                        n_restarts=c.gpr_restarts, seed=c.gpr_seed)
        return self._left


def camera_setup(setup: Setup) -> CameraSetup:
    """The :class:`CameraSetup` of ``setup`` (made once)."""
    if getattr(setup, "camera", None) is None:
        setup.camera = CameraSetup(setup)
    return setup.camera


def _stats(e) -> dict:
    e = np.asarray(e, dtype=float)
    e = e[np.isfinite(e)]
    return {"mean": 1e3 * float(e.mean()), "median": 1e3 * float(np.median(e)), "max": 1e3 * float(e.max()),
            "n": int(e.size)}


def _training(cs: CameraSetup) -> tuple[dict, dict]:
    s, d = cs.setup, cs.demos
    e = np.linalg.norm(d["p"] - s.targets, axis=1)
    e_sys = np.linalg.norm(d["p_clean"] - s.targets, axis=1)
    e_geo = np.linalg.norm(cs.right.predicted(s.targets) - s.targets, axis=1)
    e_render = np.linalg.norm(d["p_clean"] - cs.right.predicted(s.targets), axis=1)
    out = {"n_demos": int(len(e)), "query_error_mm": _stats(e), "systematic_error_mm": _stats(e_sys),
           "geometry_prediction_error_mm": _stats(e_geo), "rendered_vs_geometry_mm": _stats(e_render),
           "n_pixels": [float(d["n_pixels"].min()), float(d["n_pixels"].max())],
           "fill": [float(np.nanmin(d["fill"])), float(np.nanmean(d["fill"])), float(np.nanmax(d["fill"]))],
           "hyperparams_length_scales_m": np.asarray(cs.hyperparams.length_scales).tolist()
           if cs.hyperparams is not None else None, "seconds": cs.seconds}
    return out, {"queries": d["p"], "queries_clean": d["p_clean"], "targets": s.targets}


def _accuracy(cs: CameraSetup) -> tuple[dict, dict]:
    """The rendered accuracy map (module docstring)."""
    s, c = cs.setup, cs.setup.config
    grid = grid_points(s.box_lo, s.box_hi, cs.config.accuracy_spacing, whole=False)
    m = cs.right.measure(grid, key_offset=_GRID_KEYS)
    ok = np.all(np.isfinite(m["p"]), axis=1) & np.all(np.isfinite(m["p_recalibrated"]), axis=1)

    def goal_error(mpg, queries):
        e = np.full(len(grid), np.nan)
        e[ok] = np.linalg.norm(fk_right(mpg.query_vector(queries[ok])[:, 1:5]) - grid[ok], axis=1)
        return e

    rng = np.random.default_rng([c.query_seed, 4])
    field = s.vision_error.estimate(grid) + s.vision_config.noise_std * rng.standard_normal(grid.shape)
    errors = {"learned": goal_error(cs.mpg, m["p"]), "not_learned": goal_error(s.mpg("true"), m["p"]),
              "recalibrated": goal_error(cs.mpg, m["p_recalibrated"]), "gpr_alone": goal_error(s.mpg("true"), grid),
              "learned_noise_free": goal_error(cs.mpg, m["p_clean"]),
              "error_field_learned": goal_error(s.mpg("vision"), field),
              "error_field_not_learned": goal_error(s.mpg("true"), field)}
    sys_err = np.linalg.norm(m["p_clean"] - grid, axis=1)
    draws = _draws(cs, grid)
    out = {"n_points": int(len(grid)), "n_valid": int(ok.sum()), "spacing_m": cs.config.accuracy_spacing,
           "grid_shape": [int(np.unique(grid[:, i]).size) for i in range(3)],
           "status_counts": {str(int(k)): int(n) for k, n in zip(*np.unique(m["status"], return_counts=True))},
           "cases_mm": {name: _stats(e) for name, e in errors.items()},
           "systematic_error_mm": _stats(sys_err),
           "fill": [float(np.nanmin(m["fill"])), float(np.nanmean(m["fill"])), float(np.nanmax(m["fill"]))],
           "camera_error_mm": _stats(np.linalg.norm(m["p"] - grid, axis=1)),
           "recalibrated_camera_error_mm": _stats(np.linalg.norm(m["p_recalibrated"] - grid, axis=1)),
           "geometry_systematic_error_mm": _stats(np.linalg.norm(cs.right.predicted(grid) - grid, axis=1)),
           "systematic_error_over_draws_mm": draws,
           "ms_per_frame": 1e3 * m["frame_seconds"] / len(grid), "ms_per_point_all": 1e3 * m["seconds"] / len(grid)}
    return out, {"grid": grid, "estimate": m["p"], "estimate_clean": m["p_clean"],
                 "estimate_recalibrated": m["p_recalibrated"], **{f"error_{k}": e for k, e in errors.items()}}


def _draws(cs: CameraSetup, grid, n: int = 10) -> dict:
    """The systematic error over the grid (exact geometry, no rendering) for calibration draws
    0 .. n - 1: how much it depends on the draw."""
    means, maxima = [], []
    for seed in range(n):
        true_rig, believed = hoap3_head_rigs(head_config(cs.config, calibration_seed=seed))
        e = np.linalg.norm(stereo.systematic_errors(true_rig, believed, grid, radius=cs.config.object_radius), axis=1)
        means.append(1e3 * float(e.mean()))
        maxima.append(1e3 * float(e.max()))
    return {"seeds": list(range(n)), "mean": means, "max": maxima}


def invalid_bursts(valid_at_frames, t_frames) -> dict:
    """Counts of invalid frames, the longest run of them (frames), whether the run ends with
    invalid frames and when that last run began (``hidden_at_end_from_s``, nan if it does not)."""
    bad = np.asarray(valid_at_frames) < 0.5
    longest = run = 0
    for b in bad:
        run = run + 1 if b else 0
        longest = max(longest, run)
    start = float(np.asarray(t_frames)[len(bad) - run]) if run else float("nan")
    return {"frames": int(bad.size), "frames_invalid": int(bad.sum()), "longest_invalid_burst": int(longest),
            "ends_invalid": bool(run > 0), "hidden_at_end_from_s": start}


def _arm_numbers(run, c, period) -> dict:
    fr = frame_indices(run.t, period)
    status = run.status[fr]
    return {**round_floats(reach_metrics(run, c.time_step, period=period)), **invalid_bursts(run.valid[fr], run.t[fr]),
            "first_invalid_s": float(run.t[fr][np.argmax(status > 0)]) if np.any(status > 0) else float("nan"),
            "status_counts": {str(int(k)): int(n) for k, n in zip(*np.unique(status, return_counts=True))},
            "max_query_jump_mm": 1e3 * float(np.max(np.linalg.norm(np.diff(run.query, axis=0), axis=1)))}


def _loops(cs: CameraSetup, parts) -> tuple[dict, dict]:
    s, c, cam = cs.setup, cs.setup.config, cs.config
    period = cam.head.triangulator.period
    out, logs, runs = {}, {}, {}

    def arm(name, **kw):
        runs[name] = simulate_arm_camera(s, kw.pop("model", cs.right), mpg=kw.pop("mpg", cs.mpg), **kw)
        return runs[name]

    for part, motion in (("static", ObjectMotionConfig.resting_at(c.static_object)), ("moving", c.moving)):
        if part not in parts and not (part == "moving" and "faults" in parts):
            continue
        metrics = {}
        designs = {"camera_design": {}}
        if part in cam.compare_no_filter:
            designs["no_filter"] = dict(goal_filter_time_constant=0.0, query_filter_time_constant=0.0)
        if part == "static" and cam.compare_without_fill_check:
            designs["no_fill_check"] = dict(min_fill=0.0)
        for design, kw in designs.items():
            if part == "moving" and design != "camera_design" and "moving" not in parts:
                continue
            metrics[design] = _arm_numbers(arm(f"{part}_{design}", motion=motion, **kw), c, period)
        verdict = {("goal_and_query_filter" if k == "camera_design" else k): v
                   for k, v in metrics.items()} if "no_filter" in metrics else {}
        out[part] = {**metrics["camera_design"], "variants": {k: v for k, v in metrics.items() if k != "camera_design"},
                     "smoothness": smoothness_by_design(verdict, c.smoothness),
                     "log": log_path(f"camera_{part}")}
        logs[f"camera_{part}"] = runs[f"{part}_camera_design"].arrays()
        if f"{part}_no_filter" in runs:
            logs[f"camera_{part}_no_filter"] = runs[f"{part}_no_filter"].arrays()
    if "walking" in parts:
        run = simulate_walking_camera(s, cs.right, mpg=cs.mpg)
        fr = frame_indices(run.t, period)
        out["walking"] = {**walking_metrics(run, box_lo=s.box_lo, box_hi=s.box_hi, theta_start=s.theta_start),
                          **invalid_bursts(run.valid[fr], run.t[fr]),
                          "final_vision_error_mm": 1e3 * float(np.linalg.norm(
                              run.p_CO_estimated[-1] - run.p_CO_true[-1])),
                          "log": log_path("camera_walking")}
        logs["camera_walking"] = run.arrays()
    if "left_arm" in parts:
        model, mpg = cs.left()
        p_left = HOAP3_MIRROR * np.asarray(c.left_target_right, dtype=float)
        run = arm("left_arm", model=model, mpg=mpg, motion=ObjectMotionConfig.resting_at(p_left), side="left")
        grid = HOAP3_MIRROR * grid_points(s.box_lo, s.box_hi, 2 * cam.accuracy_spacing, whole=False)
        seen = model.predicted(grid)  # the left box through the left gaze, noise-free, exact geometry (no render)
        goal = np.linalg.norm(fk_left(mpg.query_vector(seen)[:, 1:5]) - grid, axis=1)
        out["left_arm"] = {**_arm_numbers(run, c, period), "target_left": p_left.tolist(),
                           "accuracy_left_box_geometry_mm": _stats(goal),
                           "systematic_error_left_box_geometry_mm": _stats(np.linalg.norm(seen - grid, axis=1)),
                           "log": log_path("camera_left_arm")}
        logs["camera_left_arm"] = run.arrays()
    if "faults" in parts:
        out["faults"], more = _faults(cs, runs["moving_camera_design"], arm, period)
        logs.update(more)
    return out, logs


def _faults(cs: CameraSetup, ref, arm, period) -> tuple[dict, dict]:
    """Occlusion behind a box and a second object of the same colour during the moving reach."""
    c, cam = cs.setup.config, cs.config
    motion = c.moving
    k_occ = int(np.searchsorted(ref.t, cam.occluder_time))
    p_hidden = ref.p_true[min(k_occ, len(ref.t) - 1)]
    rig = cs.right.true_rig
    eyes = 0.5 * (rig.left.p_CK + rig.right.p_CK)
    occluder = eyes + cam.occluder_fraction * (p_hidden - eyes)
    p_d = np.asarray(motion.waypoints[-1], dtype=float) + np.asarray(cam.distractor_offset, dtype=float)
    distractor = (tuple(cam.distractor_times), p_d)
    runs = {"occlusion": arm("occlusion", motion=motion, occluder_W=occluder),
            "distractor": arm("distractor", motion=motion, distractor=distractor)}
    if cam.compare_largest_blob:
        runs["distractor_largest_blob"] = arm("distractor_largest_blob", motion=motion, distractor=distractor,
                                              multiple_blobs="largest")
    out = {"occluder_W": occluder.tolist(), "occluder_size": list(cam.occluder_size), "hidden_point": p_hidden.tolist(),
           "distractor_W": p_d.tolist(), "distractor_offset": list(cam.distractor_offset),
           "distractor_times": list(cam.distractor_times),
           "reference": _arm_numbers(ref, c, period)}
    for name, run in runs.items():
        out[name] = {**_arm_numbers(run, c, period),
                     "final_hand_vs_reference_mm": 1e3 * float(np.linalg.norm(run.hand[-1] - ref.hand[-1])),
                     "max_hand_vs_reference_mm": 1e3 * float(np.max(np.linalg.norm(run.hand - ref.hand, axis=1))),
                     "max_query_vs_reference_mm": 1e3 * float(np.max(np.linalg.norm(run.query - ref.query, axis=1)))}
    out["log"] = log_path("camera_faults")
    return out, {f"camera_{name}": run.arrays() for name, run in runs.items()}


def _images(cs: CameraSetup) -> tuple[dict, dict]:
    """One rendered stereo pair of the object at the static object's position (the figure), with
    its detections, the projections of the centre and the centres of the sphere's images."""
    p = np.asarray(cs.setup.config.static_object, dtype=float)
    (left, right), (det_l, det_r) = cs.right.images(p)
    rig, r = cs.right.true_rig, cs.config.object_radius
    centre = [stereo.sphere_image_center(camera, p, r) for camera in (rig.left, rig.right)]
    out = {"p_CO": p.tolist(), "n_pixels": [float(det_l[3]), float(det_r[3])],
           "centroid_minus_image_centre_px": [float(np.linalg.norm(d[:2] - c)) for d, c in zip((det_l, det_r), centre)]}
    return out, {"image_left": left, "image_right": right, "detection_left": det_l, "detection_right": det_r,
                 "projection_left": rig.left.project(p), "projection_right": rig.right.project(p), "p_CO": p}


def camera_behaviour(setup: Setup, *, progress=None) -> tuple[dict, dict]:
    """Runs the parts of ``config.camera.behaviours`` (module docstring)."""
    progress = progress or (lambda line: None)
    parts = setup.config.camera.behaviours
    t0 = time.perf_counter()
    cs = camera_setup(setup)
    numbers, logs = {}, {}
    numbers["training"], logs["camera_training"] = _training(cs)
    numbers["images"], logs["camera_images"] = _images(cs)
    progress(f"[3.2h] camera: {len(setup.targets)} demonstration queries rendered ... {time.perf_counter() - t0:.1f} s")
    if "accuracy" in parts:
        t0 = time.perf_counter()
        numbers["accuracy"], logs["camera_accuracy"] = _accuracy(cs)
        a = numbers["accuracy"]
        progress(f"[3.2h] camera: accuracy map, {a['n_points']} rendered stereo pairs ... "
                 f"{time.perf_counter() - t0:.1f} s")
        numbers["accuracy_mm"] = {k: a["cases_mm"][k]["mean"] for k in ("learned", "not_learned", "recalibrated",
                                                                        "gpr_alone")}
        numbers["systematic_error_mm"] = {k: a["systematic_error_mm"][k] for k in ("mean", "max")}
        numbers["ms_per_frame"] = a["ms_per_frame"]
    else:
        numbers["systematic_error_mm"] = {k: numbers["training"]["systematic_error_mm"][k] for k in ("mean", "max")}
        numbers["ms_per_frame"] = 1e3 * cs.demos["frame_seconds"] / len(setup.targets)
    t0 = time.perf_counter()
    try:
        loops, more = _loops(cs, [p for p in parts if p != "accuracy"])
    finally:  # the render process is not needed after the loops (it is started again if it is)

        shared_render_worker().close()
    numbers.update(loops)
    numbers["render_latency_s"] = float(cs.config.head.render_latency)  # the loops' (0: rendered in the diagram)
    logs.update(more)
    if loops:
        progress(f"[3.2h] camera: closed loops {sorted(loops)} ... {time.perf_counter() - t0:.1f} s")
    return numbers, logs
