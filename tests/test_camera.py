"""The rendered camera chain: Drake's VTK images of the HOAP-3 stereo head, the blob
detector, the triangulator, compared with the geometry of drake_dmp.stereo.

One diagram serves the module (VTK starts once, ~0.5 s): the full-body HOAP-3 with its arms
hanging down (out of the view), the stereo head at the default gaze with the DEFAULT
calibration error (seed 0: the triangulator's believed rig is perturbed) and the three scene
objects. Objects are placed with ``set_position`` (no rebuild).
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp import robots, stereo
from drake_dmp.systems._ports import NonFiniteInputError
from drake_dmp.systems.builders import (StereoHeadConfig, add_scene_objects, add_stereo_head, hoap3_head_rigs)
from drake_dmp.systems.camera import (TRIANGULATION_STATUS, BlobDetector, BlobDetectorConfig, PositionedGeometry,
                                      StereoTriangulator, StereoTriangulatorConfig, detect_blob)

RADIUS = 0.015
ARMS_DOWN = (1.5, -0.2, 0.0, 0.0)  # right arm; the left arm negated (hands 0.28 m below the shoulders)
BOX_LO, BOX_HI = np.array([0.175, -0.22, -0.09]), np.array([0.235, -0.04, 0.09])
PARKED = (0.0, 0.0, -10.0)
#: Measured: the blob centroid is within 0.15 px of the centre of the sphere's image
#: (stereo.sphere_image_center) over the workspace (pixel-set sampling of the ellipse and the
#: tessellated sphere); 0.25 px is the bound the tests use for the rendered centroids.
CENTROID_TOLERANCE = 0.25


def workspace_points(n=8, seed=0):
    """The 8 corners of the training box pulled 1 cm inwards, the centre, and random points."""
    lo, hi = BOX_LO + 0.01, BOX_HI - 0.01
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    rng = np.random.default_rng(seed)
    return np.concatenate([corners, [(lo + hi) / 2], lo + (hi - lo) * rng.uniform(size=(n, 3))])


class Scene:
    def __init__(self):
        builder = DiagramBuilder()
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
        robots.add_hoap3(self.plant)
        self.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
        self.plant.Finalize()
        self.config = StereoHeadConfig()
        self.head = add_stereo_head(builder, plant=self.plant, scene_graph=self.scene_graph, config=self.config)
        self.objects = add_scene_objects(builder, scene_graph=self.scene_graph, radius=RADIUS)
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.plant.get_actuation_input_port().FixValue(plant_context, np.zeros(self.plant.num_actuators()))
        self.set_base((0.0, 0.0, 0.0))
        for side, sign in (("right", 1.0), ("left", -1.0)):
            for joint, angle in zip(robots.hoap3_arm_joints(side), ARMS_DOWN):
                self.plant.GetJointByName(joint).set_angle(plant_context, sign * angle)

    def set_base(self, q_base):
        plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        for joint, value in zip(robots.HOAP3_BASE_JOINTS, q_base):
            joint = self.plant.GetJointByName(joint)
            (joint.set_angle if joint.type_name() == "revolute" else joint.set_translation)(plant_context, value)
        self.q_base = np.asarray(q_base, dtype=float)

    def world(self, p_C):
        """The world position of the CHEST point p_C with the current base."""
        return robots.hoap3_chest_and_point_in_world(self.q_base[None], np.asarray(p_C, dtype=float)[None])[1][0]

    def place(self, name, p_C=None):
        """Places an object at the CHEST point p_C (None: parked out of view)."""
        system = self.objects[name]
        system.set_position(system.GetMyMutableContextFromRoot(self.context),
                            PARKED if p_C is None else self.world(p_C))

    def only(self, p_C, **others):
        self.place("object", p_C)
        for name in ("occluder", "distractor"):
            self.place(name, others.get(name))


@pytest.fixture(scope="module")
def scene():
    return Scene()


def test_model_camera_frames_are_the_stereo_geometry(scene):
    plant = scene.plant
    context = plant.CreateDefaultContext()
    chest = plant.GetFrameByName(robots.HOAP3_CHEST_FRAME)
    for name, X_CK in zip(("head_camera_left", "head_camera_right"), stereo.hoap3_eye_poses()):
        np.testing.assert_allclose(plant.GetFrameByName(name).CalcPose(context, chest).GetAsMatrix4(), X_CK,
                                   atol=1e-15)
    np.testing.assert_allclose(plant.GetFrameByName("head").CalcPose(context, chest).translation(),
                               stereo.HOAP3_HEAD.p_C_head, atol=1e-15)
    # The believed rig is the seeded draw of the config; the true one renders.
    true_rig, believed = hoap3_head_rigs(scene.config)
    np.testing.assert_array_equal(scene.head.true_rig.left.X_CK, true_rig.left.X_CK)
    np.testing.assert_array_equal(scene.head.triangulator.rig.right.X_CK, believed.right.X_CK)
    assert not np.allclose(believed.left.X_CK, true_rig.left.X_CK)


def test_rendered_centroid_is_within_a_pixel_of_the_projection(scene):
    """The blob centroid against the projection of the centre (the acceptance: within 1 px) and
    against the centre of the sphere's image, which differs from it by perspective (up to 1.1 px
    at the corners of the box) and which the centroid matches to CENTROID_TOLERANCE."""
    rig = scene.head.true_rig
    for p in workspace_points():
        scene.only(p)
        for camera, detection in zip((rig.left, rig.right), scene.head.detections(scene.context)):
            assert detection[2] == 1.0 and detection[4] == 1.0
            uv, centre, projection = detection[:2], stereo.sphere_image_center(camera, p, RADIUS), camera.project(p)
            np.testing.assert_allclose(uv, centre, atol=CENTROID_TOLERANCE)
            # Within a pixel of the projection wherever perspective moves the image centre by less
            # than 0.75 px (all but the box's corners nearest the image border, where the shift
            # reaches 1.1 px and the centroid follows it, as asserted above).
            shift = np.linalg.norm(centre - projection)
            assert np.linalg.norm(uv - projection) <= shift + CENTROID_TOLERANCE
            if shift < 0.75:
                assert np.linalg.norm(uv - projection) < 1.0
            # Its pixel count is 0.89-0.95 of the ellipse's area (measured): VTK's tessellated
            # sphere is a little smaller than the sphere.
            assert 0.87 < detection[3] / stereo.sphere_image_area(camera, p, RADIUS) < 0.97


def test_true_calibration_recovers_the_position_to_the_quantization_limit(scene):
    """Triangulating the rendered centroids with the TRUE rig: the error is the sphere's
    perspective bias (predicted by stereo.predicted_estimate, about 1 mm) plus at most the effect
    of the centroid error, bounded by stereo.quantization_error_bound(pixel_error =
    CENTROID_TOLERANCE). Rounded to whole pixels (an integer detector) the bound is that of
    0.5 + CENTROID_TOLERANCE px per coordinate."""
    rig = scene.head.true_rig
    errors, bounds = [], []
    for p in workspace_points():
        scene.only(p)
        left, right = scene.head.detections(scene.context)
        estimate = rig.triangulate(left[:2], right[:2]).p_CO
        predicted = stereo.predicted_estimate(rig, rig, p, radius=RADIUS).p_CO
        bound = stereo.quantization_error_bound(rig, p, pixel_error=CENTROID_TOLERANCE)
        assert np.linalg.norm(estimate - predicted) <= bound
        assert np.linalg.norm(estimate - p) <= np.linalg.norm(predicted - p) + bound
        rounded = rig.triangulate(stereo.quantize_pixels(left[:2]), stereo.quantize_pixels(right[:2])).p_CO
        assert np.linalg.norm(rounded - p) <= np.linalg.norm(predicted - p) + stereo.quantization_error_bound(
            rig, p, pixel_error=0.5 + CENTROID_TOLERANCE)
        errors.append(np.linalg.norm(estimate - predicted))
        bounds.append(bound)
    # The bounds are a few mm; the measured deviations are well inside (not a vacuous check).
    assert max(bounds) < 0.01 and np.median(errors) < 0.5 * np.median(bounds)


def test_perturbed_calibration_gives_the_error_the_geometry_predicts(scene):
    """The diagram's triangulator (believed rig = the default calibration error, seed 0) on the
    rendered images: its error vector equals stereo.systematic_errors (true rig renders, believed
    rig triangulates) to within the centroid bound, and that error is several mm, so the
    agreement is not the trivial one of a small error."""
    rig, believed = scene.head.true_rig, scene.head.believed_rig
    predicted_sizes = []
    for p in workspace_points():
        scene.only(p)
        estimate, gap, status, _ = scene.head.estimate_now(scene.context)
        assert status == TRIANGULATION_STATUS["ok"]
        predicted = stereo.systematic_errors(rig, believed, p, radius=RADIUS)
        bound = stereo.quantization_error_bound(believed, p, pixel_error=CENTROID_TOLERANCE)
        assert np.linalg.norm((estimate - p) - predicted) <= bound
        predicted_sizes.append(np.linalg.norm(predicted))
    assert np.mean(predicted_sizes) > 0.004


def test_occluded_object_gives_invalid_frames_and_the_held_estimate(scene):
    sim, context, tri = scene.simulator, scene.context, scene.head.triangulator
    tri_context = tri.GetMyContextFromRoot(context)
    p = np.array([0.205, -0.13, 0.0])
    scene.only(p)
    t0 = context.get_time()
    sim.AdvanceTo(t0 + 0.1)
    assert tri.GetOutputPort("valid").Eval(tri_context)[0] == 1.0
    held = tri.GetOutputPort("p_CO_estimated").Eval(tri_context).copy()
    frames = tri.GetOutputPort("frame_index").Eval(tri_context)[0]
    # A grey plate halfway between the eyes and the object hides it from both cameras.
    eyes = 0.5 * (scene.head.true_rig.left.p_CK + scene.head.true_rig.right.p_CK)
    scene.place("occluder", 0.5 * (eyes + p))
    sim.AdvanceTo(t0 + 0.25)
    assert tri.GetOutputPort("valid").Eval(tri_context)[0] == 0.0
    assert tri.GetOutputPort("status").Eval(tri_context)[0] == TRIANGULATION_STATUS["no_detection"]
    np.testing.assert_array_equal(tri.GetOutputPort("p_CO_estimated").Eval(tri_context), held)
    assert tri.GetOutputPort("frame_index").Eval(tri_context)[0] >= frames + 4  # frames kept coming
    for detection in scene.head.detections(context):
        assert detection[2] == 0.0 and detection[3] == 0
    # The object is seen again: the estimate comes back (same place, same value).
    scene.place("occluder", None)
    sim.AdvanceTo(t0 + 0.32)
    assert tri.GetOutputPort("valid").Eval(tri_context)[0] == 1.0
    np.testing.assert_allclose(tri.GetOutputPort("p_CO_estimated").Eval(tri_context), held, atol=1e-12)


def test_a_partly_hidden_object_moves_the_centroid_and_the_fill_check_rejects_it(scene):
    """The top ~third of the sphere behind a plate: both centroids move down by ~3 px and the
    estimate by millimetres, the rays still meet (the ray-gap check cannot see it); the fill check
    (object_radius, min_fill 0.8 of the expected sphere image) makes the frame invalid."""
    head = scene.head
    p = np.array([0.205, -0.13, 0.0])
    checked = StereoTriangulator(head.believed_rig, StereoTriangulatorConfig(object_radius=RADIUS, min_fill=0.8))
    scene.only(p)
    clean = head.detections(scene.context)
    p_clean, _, status, fill = checked._triangulate(*clean)
    assert status == TRIANGULATION_STATUS["ok"] and 0.85 < fill < 1.0
    eyes = 0.5 * (head.true_rig.left.p_CK + head.true_rig.right.p_CK)
    scene.only(p, occluder=0.5 * (eyes + p) + [0.0, 0.0, 0.06 + 0.0075 - 0.35 * RADIUS])  # plate 0.12 m tall
    hidden = head.detections(scene.context)
    for a, b in zip(clean, hidden):
        assert b[2] == 1.0 and b[3] < 0.7 * a[3]
        assert b[1] - a[1] > 2.0  # the visible part is lower in the image
    p_hidden, gap, status, _ = head.estimate_now(scene.context)  # the head's triangulator: no fill check
    assert status == TRIANGULATION_STATUS["ok"] and gap < 0.01
    assert np.linalg.norm(p_hidden - p_clean) > 0.003
    _, _, status, fill = checked._triangulate(*hidden)
    assert status == TRIANGULATION_STATUS["occluded"] and fill < 0.6


def test_two_objects_of_the_same_colour_are_reported_not_averaged(scene):
    rig = scene.head.true_rig
    p, q = np.array([0.2, -0.16, -0.04]), np.array([0.19, -0.07, 0.05])  # q is nearer the cameras
    scene.only(p, distractor=q)
    images = scene.head.color_images(scene.context)
    for camera, detection, image in zip((rig.left, rig.right), scene.head.detections(scene.context), images):
        assert detection[4] == 2.0 and detection[2] == 0.0  # two blobs: reported, frame invalid
        largest = detect_blob(image.data[..., :3], dataclasses.replace(scene.config.detector,
                                                                       multiple_blobs="largest"))
        assert largest.valid and largest.n_blobs == 2
        nearer = q if np.linalg.norm(camera.in_camera(q)) < np.linalg.norm(camera.in_camera(p)) else p
        np.testing.assert_allclose([largest.u, largest.v], stereo.sphere_image_center(camera, nearer, RADIUS),
                                   atol=CENTROID_TOLERANCE)
        average = 0.5 * (camera.project(p) + camera.project(q))
        assert np.linalg.norm([largest.u - average[0], largest.v - average[1]]) > 10.0
    _, _, status, _ = scene.head.estimate_now(scene.context)
    assert status == TRIANGULATION_STATUS["no_detection"]


def test_the_cameras_move_with_the_walking_base(scene):
    p = np.array([0.21, -0.1, 0.02])
    scene.only(p)
    before = scene.head.detections(scene.context)
    scene.set_base((0.3, -0.2, 0.4))
    scene.only(p)  # the same CHEST point, now elsewhere in the world
    after = scene.head.detections(scene.context)
    scene.set_base((0.0, 0.0, 0.0))
    for a, b in zip(before, after):
        np.testing.assert_allclose(a[:2], b[:2], atol=0.05)
        assert a[2] == b[2] == 1.0


def test_image_noise_is_a_function_of_the_frame_key(scene):
    scene.only(np.array([0.2, -0.12, 0.0]))
    image = scene.head.color_images(scene.context)[0]
    clean = scene.head.detections(scene.context)[0]
    with pytest.raises(ValueError, match="image_size"):
        BlobDetector(BlobDetectorConfig(noise_std=20.0))
    detector = BlobDetector(BlobDetectorConfig(noise_std=20.0, noise_seed=3), image_size=(320, 240))
    context = detector.CreateDefaultContext()
    detector.GetInputPort("color_image").FixValue(context, image)
    results = {}
    for key in (1.0, 2.0, 1.0):
        detector.GetInputPort("noise_key").FixValue(context, [key])
        results.setdefault(key, []).append(detector.GetOutputPort("detection").Eval(context).copy())
    np.testing.assert_array_equal(results[1.0][0], results[1.0][1])  # same key, same noise
    assert not np.array_equal(results[1.0][0], results[2.0][0])
    for detection in (results[1.0][0], results[2.0][0]):
        assert detection[2] == 1.0
        assert np.linalg.norm(detection[:2] - clean[:2]) < 0.5  # 20 grey levels move boundary pixels only
    detector.GetInputPort("noise_key").FixValue(context, [np.nan])
    with pytest.raises(NonFiniteInputError, match="input port 'noise_key' entry 0"):
        detector.GetOutputPort("detection").Eval(context)


def test_triangulator_alone_gate_hold_and_non_finite_detections():
    rig = stereo.hoap3_stereo_rig(pan_deg=-27.0, tilt_deg=31.0)
    triangulator = StereoTriangulator(rig, initial_estimate=(0.2, -0.1, 0.0))
    context = triangulator.CreateDefaultContext()
    p = np.array([0.21, -0.12, 0.03])
    uv_l, uv_r = rig.project(p)

    def feed(left, right):
        triangulator.GetInputPort("detection_left").FixValue(context, left)
        triangulator.GetInputPort("detection_right").FixValue(context, right)

    feed([*uv_l, 1, 300, 1], [*uv_r, 1, 300, 1])
    simulator = Simulator(triangulator, context)
    simulator.AdvanceTo(0.1)
    out = {name: triangulator.GetOutputPort(name).Eval(context).copy() for name in
           ("p_CO_estimated", "valid", "frame_index", "ray_gap", "status", "fill")}
    np.testing.assert_allclose(out["p_CO_estimated"], p, atol=1e-12)
    assert out["valid"][0] == 1.0 and out["status"][0] == 0 and out["ray_gap"][0] < 1e-12
    assert out["fill"][0] == -1.0  # no object_radius: not computed
    # The initialization frame and the periodic ones at 0, 1/30, 2/30 (the one at 0.1 s is the
    # next step's: AdvanceTo(t) handles the events at t at the start of the next call).
    assert out["frame_index"][0] == 4
    # A right pixel 60 px lower: rays several cm apart (another object): gated, estimate held.
    feed([*uv_l, 1, 300, 1], [uv_r[0], uv_r[1] + 60.0, 1, 300, 1])
    simulator.AdvanceTo(0.2)
    assert triangulator.GetOutputPort("status").Eval(context)[0] == TRIANGULATION_STATUS["ray_gap"]
    assert triangulator.GetOutputPort("ray_gap").Eval(context)[0] > 0.02
    np.testing.assert_allclose(triangulator.GetOutputPort("p_CO_estimated").Eval(context), p, atol=1e-12)
    # Non-finite detection entries are dropped frames: finite outputs, estimate held.
    for bad in ([np.nan, uv_l[1], 1, 300, 1], [*uv_l, np.inf, 300, 1], [*uv_l, 1, np.nan, np.nan]):
        feed(bad, [*uv_r, 1, 300, 1])
        simulator.AdvanceTo(context.get_time() + 0.05)
        for name in ("p_CO_estimated", "valid", "frame_index", "ray_gap", "status", "fill"):
            assert np.all(np.isfinite(triangulator.GetOutputPort(name).Eval(context)))
        expected_valid = 1.0 if np.isfinite(bad[2]) and bad[2] == 1 and np.all(np.isfinite(bad[:2])) else 0.0
        assert triangulator.GetOutputPort("valid").Eval(context)[0] == expected_valid
        np.testing.assert_allclose(triangulator.GetOutputPort("p_CO_estimated").Eval(context), p, atol=1e-12)
    assert triangulator.get_detection_left_input_port().get_name() == "detection_left"
    assert triangulator.get_p_CO_estimated_output_port().get_name() == "p_CO_estimated"


def test_detector_rules_on_synthetic_images():
    config = BlobDetectorConfig(min_pixels=5)
    image = np.full((40, 60, 3), (204, 229, 255), dtype=np.uint8)  # Drake's background
    assert detect_blob(image, config).reason == "no_blob"
    image[10:14, 20:25] = (200, 30, 30)  # a 4 x 5 red blob: centroid at the centre of its pixels + 0.5
    d = detect_blob(image, config)
    assert (d.valid, d.n_pixels, d.n_blobs, d.u, d.v) == (True, 20, 1, 22.5, 12.0)
    image[30:33, 40:43] = (90, 20, 10)  # a darker red second blob (the hue test keeps it)
    d = detect_blob(image, config)
    assert (d.valid, d.n_blobs, d.reason, d.n_pixels) == (False, 2, "multiple_blobs", 20)
    d = detect_blob(image, dataclasses.replace(config, multiple_blobs="largest"))
    assert (d.valid, d.u, d.v) == (True, 22.5, 12.0)
    image[30:33, 40:43] = (90, 60, 60)  # not red enough (R < 2 G): background
    assert detect_blob(image, config).n_blobs == 1
    image[0:3, 0:3] = (250, 0, 0)  # a blob cut by the border (and a second one)
    d = detect_blob(image, dataclasses.replace(config, multiple_blobs="largest", min_pixels=9))
    assert (d.valid, d.reason) == (True, "")  # the 20-pixel blob is the largest and inside
    image[10:14, 20:25] = (204, 229, 255)
    d = detect_blob(image, dataclasses.replace(config, min_pixels=9))
    assert (d.valid, d.reason, d.n_pixels) == (False, "border", 9)
    quantized = detect_blob(np.pad(np.full((3, 4, 3), 220, np.uint8) * [1, 0, 0], ((5, 5), (5, 5), (0, 0))),
                            dataclasses.replace(config, quantize=True))
    assert (quantized.u, quantized.v) == (7.5, 6.5)  # centroid (7.0, 6.5) -> the centre of pixel (7, 6)
    for bad, match in ((dict(channel=3), "channel"), (dict(min_ratio=1.0), "min_ratio"),
                       (dict(multiple_blobs="mean"), "multiple_blobs"), (dict(min_pixels=0), "min_pixels"),
                       (dict(noise_std=-1.0), "noise_std"), (dict(connectivity=6), "connectivity")):
        with pytest.raises(ValueError, match=match):
            BlobDetector(BlobDetectorConfig(**bad))


def test_builder_and_geometry_errors():
    from pydrake.geometry import SceneGraph, Sphere
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    robots.add_hoap3(plant)
    with pytest.raises(ValueError, match="finalized"):
        add_stereo_head(builder, plant=plant, scene_graph=scene_graph)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    robots.add_iiwa(plant)
    plant.Finalize()
    with pytest.raises(ValueError, match="no body named 'head'"):
        add_stereo_head(builder, plant=plant, scene_graph=scene_graph)
    for bad, match in ((dict(pan_deg=90.0), "pan_deg"), (dict(width=4), "width"),
                       (dict(clipping_near=0.0), "clipping"), (dict(calibration_seed=0.5), "calibration_seed")):
        with pytest.raises(ValueError, match=match):
            hoap3_head_rigs(StereoHeadConfig(**bad))
    scene_graph = SceneGraph()
    with pytest.raises(ValueError, match="rgba"):
        PositionedGeometry(scene_graph, name="x", shape=Sphere(0.01), rgba=(1, 0, 0))
    system = PositionedGeometry(scene_graph, name="ball", shape=Sphere(0.01), rgba=(1, 0, 0, 1), p_WO=(1, 2, 3))
    context = system.CreateDefaultContext()
    np.testing.assert_array_equal(system.position(context), [1, 2, 3])
    system.GetInputPort("p_WO").FixValue(context, [0.5, np.nan, 0.0])
    with pytest.raises(NonFiniteInputError, match="input port 'p_WO' entry 1"):
        system.GetOutputPort("geometry_pose").Eval(context)
    with pytest.raises(ValueError, match="3 finite numbers"):
        system.set_position(context, [0.0, 0.0])
