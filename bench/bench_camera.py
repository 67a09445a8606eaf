"""Benchmark of the Sec. 3.2 camera chain: render + detect + triangulate per stereo
frame, and the accuracy of the rendered chain against the geometry of drake_dmp.stereo.

    python bench/bench_camera.py [--quick] [--frames 200] [--sizes 320x240,640x480]
                                 [--out bench/results/camera.json]

The scene: the full-body HOAP-3 (arms hanging down, out of view), the stereo head of
``add_stereo_head`` at the default gaze, a red sphere of 1.5 cm radius. Each frame moves the
sphere to a new point of the right-arm training box (so no cache serves a frame) and times

* ``render``: both ``RgbdSensor`` colour images (Drake's VTK, headless);
* ``detect``: both ``BlobDetector`` outputs on the rendered images (segmentation, connected
  components, centroid), without and with image noise;
* ``triangulate``: ``StereoTriangulator.triangulate`` of the two detections;

per frame, median and p90 (ms), after a warm-up; the VTK start-up (first render) is reported
apart. Accuracy (``--quick``: a 3 cm grid; else the 1 cm grid of the box, 2527 points):
centroid minus the centre of the sphere's image and minus the projection of its centre (px);
the estimate error with the TRUE calibration and with the default calibration error (seed 0)
against what the geometry predicts (mm); and, from the geometry alone, the systematic error over
the grid for calibration seeds 0-9. Speed is printed, never asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from _common import REPO_ROOT, environment_info, loadavg, markdown_table, print_header, write_json

from drake_dmp import robots, stereo  # noqa: E402  (after _common put the repository on sys.path)

BOX_LO, BOX_HI = np.array([0.175, -0.22, -0.09]), np.array([0.235, -0.04, 0.09])
RADIUS = 0.015
ARMS_DOWN = (1.5, -0.2, 0.0, 0.0)


def grid(step: float) -> np.ndarray:
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in zip(BOX_LO, BOX_HI)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def build(width: int, height: int, *, noise_std: float = 0.0):
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.systems.builders import StereoHeadConfig, add_scene_objects, add_stereo_head
    from drake_dmp.systems.camera import BlobDetectorConfig

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    robots.add_hoap3(plant)
    plant.Finalize()
    config = StereoHeadConfig(width=width, height=height, detector=BlobDetectorConfig(noise_std=noise_std))
    head = add_stereo_head(builder, plant=plant, scene_graph=scene_graph, config=config)
    objects = add_scene_objects(builder, scene_graph=scene_graph, radius=RADIUS, occluder=False, distractor=False)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for side, sign in (("right", 1.0), ("left", -1.0)):
        for joint, angle in zip(robots.hoap3_arm_joints(side), ARMS_DOWN):
            plant.GetJointByName(joint).set_angle(plant_context, sign * angle)
    obj = objects["object"]
    chest = np.array(robots.HOAP3_P_WAIST_CHEST) + [0.0, 0.0, robots.HOAP3_WAIST_HEIGHT]

    def place(p_C):
        obj.set_position(obj.GetMyMutableContextFromRoot(context), np.asarray(p_C) + chest)

    return head, context, place


def time_frames(head, context, place, points, *, key=0.0) -> dict:
    """Per-frame stage times (ms) over ``points``."""
    cams = [(cam, cam.GetMyContextFromRoot(context)) for cam in head.cameras]
    dets = [(det, det.GetMyMutableContextFromRoot(context)) for det in head.detectors]
    samples = {"render": [], "detect": [], "triangulate": [], "total": []}
    for p in points:
        place(p)
        t0 = time.perf_counter()
        for cam, c in cams:
            cam.color_image_output_port().Eval(c)
        t1 = time.perf_counter()
        out = [det.GetOutputPort("detection").Eval(c) for det, c in dets]
        t2 = time.perf_counter()
        head.triangulator.triangulate(out[0], out[1])
        t3 = time.perf_counter()
        for name, dt in (("render", t1 - t0), ("detect", t2 - t1), ("triangulate", t3 - t2), ("total", t3 - t0)):
            samples[name].append(dt * 1e3)
    return {name: {"median_ms": float(np.median(v)), "p90_ms": float(np.percentile(v, 90)), "n": len(v)}
            for name, v in samples.items()}


def speed(sizes, frames: int, noise_std: float) -> list:
    rng = np.random.default_rng(0)
    rows = []
    for size in sizes:
        width, height = (int(s) for s in size.split("x"))
        for noise in (0.0, noise_std):
            head, context, place = build(width, height, noise_std=noise)
            place((BOX_LO + BOX_HI) / 2)
            t0 = time.perf_counter()
            head.color_images(context)
            start_up = time.perf_counter() - t0
            points = BOX_LO + (BOX_HI - BOX_LO) * rng.uniform(size=(frames + 10, 3))
            time_frames(head, context, place, points[:10])  # warm-up
            stats = time_frames(head, context, place, points[10:])
            rows.append({"size": size, "noise_std": noise, "first_render_s": start_up, **stats})
    return rows


def accuracy(step: float) -> dict:
    from drake_dmp.systems.builders import StereoHeadConfig, hoap3_head_rigs

    head, context, place = build(320, 240)
    true_rig, believed = head.true_rig, head.believed_rig
    points = grid(step)
    centroid_vs_centre, centroid_vs_projection, fills = [], [], []
    err_true, err_believed, err_pred, diff = [], [], [], []
    for p in points:
        place(p)
        left, right = head.detections(context)
        for camera, d in zip((true_rig.left, true_rig.right), (left, right)):
            centroid_vs_centre.append(np.linalg.norm(d[:2] - stereo.sphere_image_center(camera, p, RADIUS)))
            centroid_vs_projection.append(np.linalg.norm(d[:2] - camera.project(p)))
            fills.append(d[3] / stereo.sphere_image_area(camera, p, RADIUS))
        err_true.append(np.linalg.norm(true_rig.triangulate(left[:2], right[:2]).p_CO - p))
        estimate, _, status, _ = head.estimate_now(context)
        predicted = stereo.systematic_errors(true_rig, believed, p, radius=RADIUS)
        err_believed.append(np.linalg.norm(estimate - p))
        err_pred.append(np.linalg.norm(predicted))
        diff.append(np.linalg.norm((estimate - p) - predicted))
    one_cm = grid(0.01)
    seeds = []
    for seed in range(10):
        t, b = hoap3_head_rigs(StereoHeadConfig(calibration_seed=seed))
        e = np.linalg.norm(stereo.systematic_errors(t, b, one_cm, radius=RADIUS), axis=-1)
        seeds.append({"seed": seed, "mean_mm": 1e3 * e.mean(), "max_mm": 1e3 * e.max()})
    bias = np.linalg.norm(stereo.systematic_errors(true_rig, true_rig, one_cm, radius=RADIUS), axis=-1)
    bound = stereo.quantization_error_bound(true_rig, one_cm)

    def stats(values, scale=1.0):
        v = np.asarray(values) * scale
        return {"mean": float(v.mean()), "p99": float(np.percentile(v, 99)), "max": float(v.max())}

    return {
        "grid_step_m": step, "points": int(points.shape[0]),
        "centroid_minus_sphere_image_centre_px": stats(centroid_vs_centre),
        "centroid_minus_projection_px": stats(centroid_vs_projection),
        "fill": {"min": float(np.min(fills)), "mean": float(np.mean(fills)), "max": float(np.max(fills))},
        "true_calibration_error_mm": stats(err_true, 1e3),
        "sphere_bias_mm_1cm_grid": stats(bias, 1e3),
        "quantization_bound_half_px_mm_1cm_grid": stats(bound, 1e3),
        "default_calibration_seed0_error_mm": stats(err_believed, 1e3),
        "default_calibration_seed0_predicted_mm": stats(err_pred, 1e3),
        "rendered_minus_predicted_mm": stats(diff, 1e3),
        "systematic_error_by_seed_1cm_grid": seeds,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="320x240 only, 60 frames, a 3 cm accuracy grid")
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--sizes", default="320x240,640x480")
    parser.add_argument("--noise-std", type=float, default=5.0, help="image noise of the second speed row")
    parser.add_argument("--out", default=str(REPO_ROOT / "bench/results/camera.json"))
    args = parser.parse_args(argv)
    sizes = ["320x240"] if args.quick else args.sizes.split(",")
    frames = 60 if args.quick else args.frames
    info = environment_info()
    print_header("Camera chain: render + detect + triangulate per stereo frame", info,
                 {"load average": loadavg(), "frames per row": frames})
    rows = speed(sizes, frames, args.noise_std)
    print()
    print(markdown_table(
        ["image", "noise", "VTK start s", "render ms", "p90", "detect ms", "p90", "triangulate ms", "total ms",
         "p90"],
        [[r["size"], r["noise_std"], r["first_render_s"], r["render"]["median_ms"], r["render"]["p90_ms"],
          r["detect"]["median_ms"], r["detect"]["p90_ms"], r["triangulate"]["median_ms"], r["total"]["median_ms"],
          r["total"]["p90_ms"]] for r in rows]))
    acc = accuracy(0.03 if args.quick else 0.01)
    print()
    print(f"Accuracy over the training box ({acc['points']} points, {acc['grid_step_m'] * 100:.0f} cm grid, "
          f"320x240, sphere r {RADIUS} m):")
    print()
    table = []
    for key, unit in (("centroid_minus_sphere_image_centre_px", "px"), ("centroid_minus_projection_px", "px"),
                      ("true_calibration_error_mm", "mm"), ("sphere_bias_mm_1cm_grid", "mm"),
                      ("quantization_bound_half_px_mm_1cm_grid", "mm"),
                      ("default_calibration_seed0_error_mm", "mm"), ("default_calibration_seed0_predicted_mm", "mm"),
                      ("rendered_minus_predicted_mm", "mm")):
        s = acc[key]
        table.append([key, unit, s["mean"], s["p99"], s["max"]])
    print(markdown_table(["quantity", "unit", "mean", "p99", "max"], table))
    print()
    print(f"blob fill of the expected sphere image: {acc['fill']['min']:.3f} .. {acc['fill']['max']:.3f} "
          f"(mean {acc['fill']['mean']:.3f})")
    print()
    print("Systematic error over the 1 cm grid (geometry, perfect detector), default CalibrationErrorConfig:")
    print()
    seeds = acc["systematic_error_by_seed_1cm_grid"]
    print(markdown_table(["calibration seed", "mean mm", "max mm"], [[str(s["seed"]), s["mean_mm"], s["max_mm"]]
                                                                      for s in seeds]))
    print(f"\nmean over seeds: {np.mean([s['mean_mm'] for s in seeds]):.1f} mm (grid mean), "
          f"{np.mean([s['max_mm'] for s in seeds]):.1f} mm (grid max)")
    path = write_json(args.out, {"environment": info, "load_average": loadavg(), "speed": rows, "accuracy": acc,
                                 "quick": bool(args.quick)})
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
