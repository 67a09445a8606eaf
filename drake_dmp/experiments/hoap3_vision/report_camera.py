"""Section 3.2h (the rendered stereo camera), written from an ExperimentResult only: the accuracy
rows beside the error-field model and the paper, the measured systematic error, the cost per
frame, the closed loops with the camera and their faults. Each sentence stating a finding is
printed only when the numbers support it (the condition is next to it)."""

import numpy as np

from drake_dmp.experiments.hoap3_vision import figures, figures_camera

__all__ = ["write_camera_section", "camera_summary"]

_ON = figures_camera.ON_OBJECT_MM
_LOOPS = (("static", "static"), ("moving", "moving"), ("walking", "walking"), ("left_arm", "left arm"))
_FAULTS = (("reference", "no fault"), ("occlusion", "occluded by a box"), ("distractor", "2nd red object, reject"),
           ("distractor_largest_blob", "2nd red object, largest blob"))


def _table(header, rows) -> str:
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                     + ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]) + "\n\n"


def camera_summary(out: dict) -> dict:
    """The numbers of ``summary.json["results"]["3.2"]["camera"]``: accuracy means,
    the measured systematic error, the cost per frame, the loops' final errors and real-time
    factors."""
    summary = {k: out[k] for k in ("accuracy_mm", "systematic_error_mm", "ms_per_frame") if k in out}
    if "render_latency_s" in out:
        summary["render_latency_ms"] = 1e3 * out["render_latency_s"]
    for name, _ in _LOOPS:
        if name in out:
            summary[f"{name}_final_error_mm"] = out[name]["final_error_mm"]
            summary[f"{name}_realtime_factor"] = out[name]["realtime_factor"]
    for name, _ in _FAULTS[1:]:
        if name in out.get("faults", {}):
            summary[f"{name}_final_error_mm"] = out["faults"][name]["final_error_mm"]
    return summary


def _ends(mm: float) -> str:
    return f"{mm:.1f} mm" + ("" if mm < _ON else " (**FAIL**: off the object)")


def _accuracy_text(c, out) -> str:
    a, cam = out["accuracy"], c.camera
    cases = a["cases_mm"]
    labels = {"learned": "learned: trained and queried with calibration A",
              "not_learned": "not learned: trained on true end points, queried with the camera",
              "recalibrated": "recalibrated: learned with A, queried after a new draw B",
              "gpr_alone": "GPR alone: trained and queried with true positions",
              "learned_noise_free": "learned, queried with the noise-free images",
              "error_field_learned": "error-field model (3.2c), learned, same grid",
              "error_field_not_learned": "error-field model (3.2c), not learned, same grid"}
    rows = [(labels[k], f"{cases[k]['mean']:.2f}", f"{cases[k]['median']:.2f}", f"{cases[k]['max']:.2f}")
            for k in labels if k in cases]
    rows.append(("paper (real data, learned)", "7.3", "", ""))
    sys_, cal = a["systematic_error_mm"], cam.head.calibration_error
    text = (f"Goal error ||FK(g(q)) - p|| at {a['n_valid']} of {a['n_points']} points of a "
            f"{100 * a['spacing_m']:g} cm grid ({' x '.join(map(str, a['grid_shape']))}) of the training box, q the "
            f"rendered camera's estimate of an object at p ({a['ms_per_frame']:.0f} ms per stereo pair: render, "
            f"detect, triangulate).\n\n" + _table(("case", "mean (mm)", "median (mm)", "max (mm)"), rows))
    text += (f"Measured systematic error of the camera chain (noise-free images, calibration A, seed "
             f"{cam.head.calibration_seed}): **{sys_['mean']:.1f} mm mean, {sys_['max']:.1f} mm max** over the grid "
             f"(the paper: 1.8 cm on average); with the image noise {a['camera_error_mm']['mean']:.1f} mm; after the "
             f"recalibration B (seed {cam.recalibration_seed}) {a['recalibrated_camera_error_mm']['mean']:.1f} mm. It "
             f"comes from the calibration errors drawn once per calibration ({cal.rotation_std_deg:g} deg and "
             f"{1e3 * cal.translation_std:g} mm per camera mount, {100 * cal.focal_relative_std:g}% focal length, "
             f"{cal.principal_point_std:g} pixel principal point), the sphere's perspective image and the pixels; "
             f"the exact geometry predicts {a['geometry_systematic_error_mm']['mean']:.1f} mm. ")
    if cases["learned"]["mean"] < cases["not_learned"]["mean"]:
        text += (f"Training on the camera's own queries removes "
                 f"{100 * (1 - cases['learned']['mean'] / cases['not_learned']['mean']):.0f}% of the error. ")
    if cases["recalibrated"]["mean"] > cases["not_learned"]["mean"]:
        text += ("After a recalibration the learned correction is the old calibration's: the error is larger than "
                 "not learning at all, so the demonstrations' queries must be measured again. ")
    if cases["learned"]["mean"] < 7.3:
        text += ("Our learned error is below the paper's 7.3 mm: the rendered chain is deterministic up to the image "
                 "noise (no lighting changes, no segmentation failures, the same calibration for the demonstrations "
                 "and the queries), so the GPR learns nearly all of it. ")
    return text + "\n\n"


def _loops_text(out) -> str:
    parts = [(name, label) for name, label in _LOOPS if name in out]
    if not parts:
        return ""
    row = lambda label, f: (label, *(f(out[n]) for n, _ in parts))  # noqa: E731
    rows = [row("final hand-object distance", lambda m: _ends(m["final_error_mm"])),
            row("final error of the camera estimate (mm)", lambda m: f"{m.get('final_vision_error_mm', np.nan):.1f}"),
            row("invalid frames (longest run)", lambda m: f"{m['frames_invalid']} of {m['frames']} "
                                                          f"({m['longest_invalid_burst']})"),
            row("smooth command (3.2b limits; vs no filter)", lambda m: (
                "" if not m.get("smoothness") else
                ("pass" if m["smoothness"]["goal_and_query_filter"]["smooth"] else "**FAIL**")
                + f" (no filter: {'pass' if m['smoothness']['no_filter']['smooth'] else 'fails'})")),
            row("simulated / wall time", lambda m: f"{m['realtime_factor']:.2f}")]
    text = ("Closed loops with the camera in the diagram (the design: goal filter + query low-pass; the no-filter "
            "baseline in the same run): a run **fails** if the hand ends more than "
            f"{_ON:g} mm from the object, or (smoothness) if its command steps beyond the limits of 3.2b.\n\n"
            + _table(("", *(label for _, label in parts)), rows))
    latency = out.get("render_latency_s", 0.0)
    if latency > 0:
        text += (f"The loops render in a worker process on the second core: at {1e3 * latency:.0f} ms before each "
                 f"frame a StereoCapture sends the robot's joint positions and the objects' positions to it, and it "
                 f"renders the same VTK images with the same BlobDetectors while the simulation goes on; the "
                 f"triangulator takes the detections at the frame, so every estimate is {1e3 * latency:.0f} ms old "
                 f"(a camera's latency) and the loop's wall time is the simulation's plus any wait for the worker. ")
    if "left_arm" in out:
        la = out["left_arm"]
        text += (f"The left arm's MPG is the right camera database mirrored, but the head turned to the left box sees it "
                 f"with another systematic error ({la['systematic_error_left_box_geometry_mm']['mean']:.1f} mm mean "
                 f"there, exact geometry): the mirrored correction does not fit it, the left box's goal error is "
                 f"{la['accuracy_left_box_geometry_mm']['mean']:.1f} mm mean (noise-free estimates). The paper's "
                 f"sign change assumes a symmetric vision; a camera needs the left side's own queries. ")
    late = [(label, out[name]["hidden_at_end_from_s"]) for name, label in parts if out[name].get("ends_invalid")]
    if late:  # the frames are invalid until the end: the hand covers the object
        text += ("The hand hides the object at the end of the reach (invalid frames from "
                 + ", ".join(f"t = {t:.2f} s ({label})" for label, t in late) + " on; the estimate is held). ")
    return text + "\n\n"


def c_end(f) -> list:
    """The moving object's end point of the faults' numbers (the distractor is placed relative to it)."""
    return (np.asarray(f["distractor_W"]) - np.asarray(f["distractor_offset"])).tolist()


def _faults_text(out) -> str:
    f = out.get("faults")
    if not f:
        return ""
    cols = [(k, label) for k, label in _FAULTS if k in f]
    row = lambda label, g: (label, *(g(f[k]) for k, _ in cols))  # noqa: E731
    rows = [row("final hand-object distance", lambda m: _ends(m["final_error_mm"])),
            row("invalid frames (longest run)", lambda m: f"{m['frames_invalid']} ({m['longest_invalid_burst']})"),
            row("largest query jump between samples (mm)", lambda m: f"{m['max_query_jump_mm']:.1f}"),
            row("largest query distance to the fault-free reach (mm)",
                lambda m: f"{m.get('max_query_vs_reference_mm', 0.0):.0f}"),
            row("largest hand distance to the fault-free reach (mm)",
                lambda m: f"{m.get('max_hand_vs_reference_mm', 0.0):.1f}")]
    text = (f"Vision faults during the moving reach: a grey box of {100 * np.asarray(f['occluder_size'])[0]:.0f} cm "
            f"between the cameras and the object's path, and a second red sphere visible from "
            f"{f['distractor_times'][0]:g} to {f['distractor_times'][1]:g} s. A run **fails** if it ends more than "
            f"{_ON:g} mm from the object.\n\n" + _table(("", *(label for _, label in cols)), rows))
    if "distractor" in f and f["distractor"]["frames_invalid"] > f["reference"]["frames_invalid"]:
        text += ("With the 'reject' rule the two blobs make the frames invalid and the estimate is held, never "
                 "averaged between the objects. ")
    if "distractor_largest_blob" in f:
        lb, rj = f["distractor_largest_blob"], f["distractor"]
        p_d = np.asarray(f["distractor_W"])
        if lb["final_error_mm"] >= _ON > rj["final_error_mm"]:  # the baseline fails where 'reject' does not
            text += (f"Taking the largest blob instead (the baseline) fails: the estimate goes to the other object, "
                     f"the hand follows it and hides the real one, and the reach ends {lb['final_error_mm']:.0f} mm "
                     f"off (the second object is {1e3 * np.linalg.norm(p_d - np.asarray(c_end(f))):.0f} mm from it). ")
    return text + "\n\n"


def write_camera_section(report, c, out: dict, logs: dict, box) -> None:
    """Adds section 3.2h, its figures, comparison rows and results (``out`` = numbers["camera"])."""
    head, tr = c.camera.head, out["training"]
    text = (f"The HOAP-3 head (fixed on the chest) carries two RgbdSensors ({head.width} x {head.height}, "
            f"{head.fov_y_deg:g} deg vertical field of view, 6 cm baseline, gaze pan {head.pan_deg:g} deg, tilt "
            f"{head.tilt_deg:g} deg) rendered by Drake's VTK engine at 30 Hz; a BlobDetector per image (red "
            f"segmentation, connected components, centroid, pixel-count and border checks; image noise "
            f"{head.detector.noise_std:g} of 255) and a StereoTriangulator with the believed calibration turn the "
            f"images into the object's position in the CHEST frame. The {tr['n_demos']} demonstrations' queries are "
            f"the camera's estimates of an object placed where each hand ended (the arm back at its start posture); "
            f"their error {tr['query_error_mm']['mean']:.1f} mm mean, {tr['query_error_mm']['max']:.1f} mm max; the "
            f"rendered estimates are {tr['rendered_vs_geometry_mm']['mean']:.2f} mm (max "
            f"{tr['rendered_vs_geometry_mm']['max']:.2f} mm) from what the exact geometry predicts.\n\n")
    if "accuracy" in out:
        text += _accuracy_text(c, out)
    text += _loops_text(out) + _faults_text(out)
    report.add_section("3.2h Rendered stereo camera: queries, accuracy and the loops", key="3.2h", markdown=text)
    if "camera_images" in logs:
        report.add_figure("fig32h_camera_images", figures_camera.images_figure(logs), caption=(
            "A rendered stereo pair (image noise included) with the detected blob centroids (+) and the true "
            "cameras' projections of the object's centre (x); the detection fails if the blob touches the border, "
            "has fewer than the minimum pixels, or a second blob of the colour is in view."))
    if "camera_accuracy" in logs:
        a = out["accuracy"]["cases_mm"]
        report.add_figure("fig32h_camera_accuracy", figures_camera.camera_accuracy_figure(logs), caption=(
            f"Rendered accuracy maps per x plane: learned (mean {a['learned']['mean']:.1f} mm), not learned "
            f"({a['not_learned']['mean']:.1f} mm), recalibrated ({a['recalibrated']['mean']:.1f} mm); the paper's "
            f"learned map averages 7.3 mm."))
    period = head.triangulator.period
    if "camera_static" in logs or "camera_moving" in logs:
        report.add_figure("fig32h_camera_loops", figures_camera.camera_loops_figure(
            out, logs, period=period, acceleration_limit=c.smoothness.acceleration_step_over_peak), caption=(
            f"The camera in the loop, static (a-c) and moving object (d-f): a run fails if it ends more than "
            f"{_ON:g} mm from the object or its commanded acceleration steps beyond the limit at a camera frame."))
    if "camera_walking" in logs:
        report.add_figure("fig32h_camera_walking", figures.walking_figure(
            out["walking"], {"walking": logs["camera_walking"]}, **box), caption=(
            "Walking with the cameras on the moving chest: the run fails if the object is not inside the box at "
            f"REACH, DONE is never reached, or the hand ends more than {_ON:g} mm from the object."))
    if "camera_occlusion" in logs:
        report.add_figure("fig32h_camera_faults", figures_camera.camera_faults_figure(out, logs, period=period),
                          caption="Camera faults during the moving reach: occlusion by a box and a second object "
                                  "of the same colour; a run fails if it ends more than 10 mm from the object.")
    _rows(report, out)
    report.add_results("3.2h", out)
    report.add_results("3.2", {"camera": camera_summary(out)})


def _rows(report, out) -> None:
    if "accuracy_mm" in out:
        a, s = out["accuracy_mm"], out["systematic_error_mm"]
        ef = out["accuracy"]["cases_mm"]["error_field_learned"]["mean"]
        report.add_comparison_row(
            "GPR goal accuracy, rendered stereo camera", "7.3 mm (real data)",
            f"{a['learned']:.1f} mm learned (not learned {a['not_learned']:.1f}, recalibrated {a['recalibrated']:.1f}, "
            f"GPR alone {a['gpr_alone']:.1f})",
            f"{100 * out['accuracy']['spacing_m']:g} cm grid, rendered; error-field model {ef:.1f} mm")
        report.add_comparison_row("systematic vision error, rendered camera (measured)", "1.8 cm",
                                  f"{s['mean'] / 10:.2f} cm mean, {s['max'] / 10:.1f} cm max",
                                  f"{out['ms_per_frame']:.0f} ms per stereo frame")
    loops = [(label, out[name]) for name, label in _LOOPS if name in out]
    if loops:
        report.add_comparison_row("camera in the loop: hand ends on the object", "yes (Fig. 10)",
                                  "; ".join(f"{label} {m['final_error_mm']:.1f} mm" for label, m in loops),
                                  "simulated / wall " + ", ".join(f"{m['realtime_factor']:.2f}" for _, m in loops))
    f = out.get("faults")
    if f:
        report.add_comparison_row("camera faults: occlusion, 2nd object", "(not reported)",
                                  "; ".join(f"{label} {f[k]['final_error_mm']:.1f} mm" for k, label in _FAULTS[1:]
                                            if k in f), "held estimate over invalid frames")
