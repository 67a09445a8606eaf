"""The camera's render count per simulated second and the render worker (StereoCapture): frames
arrive with the stated latency and carry the same detections as the head rendered in the
diagram (same VTK images, same detectors, same noise keys)."""

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp import robots
from drake_dmp.systems.builders import StereoHeadConfig
from drake_dmp.systems.builders.camera_loop import add_camera, add_camera_scene
from drake_dmp.systems.camera import NO_DETECTION, BlobDetectorConfig, RenderWorker, StereoCapture

PERIOD = 1.0 / 30.0
P0, P1 = np.array([0.19, -0.16, -0.02]), np.array([0.22, -0.10, 0.03])  # inside the default gaze's view
Q_ARM = np.array([0.6, -0.3, 0.0, -0.8])  # the arm raised but below the object's path


def _head(latency: float) -> StereoHeadConfig:
    return StereoHeadConfig(width=160, height=120, render_latency=latency,
                            detector=BlobDetectorConfig(noise_std=5.0, noise_seed=3))


def _loop(latency: float, *, moving: bool = True):
    """The chest-welded right arm (1 ms discrete plant without gravity and actuation: it stays at
    Q_ARM), an object moving from P0 to P1 over 0.5 s (or still at P0), and the head."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    robots.add_hoap3_arm(plant, side="right")
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])  # the arm stays where it is put
    plant.Finalize()
    if moving:
        motion = PiecewisePolynomial.FirstOrderHold([0.0, 0.5], np.column_stack([P0, P1]))
        source = builder.AddSystem(TrajectorySource(motion))
    else:
        source = builder.AddSystem(ConstantVectorSource(P0))
    camera = add_camera(builder, plant=plant, scene_graph=scene_graph, head_config=_head(latency),
                        p_WO_port=source.get_output_port())
    builder.ExportInput(plant.get_actuation_input_port(), "actuation")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.get_input_port(0).FixValue(context, np.zeros(4))
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), Q_ARM)
    return simulator, plant, scene_graph, camera, (motion if moving else None)


def test_in_diagram_head_renders_once_per_camera_and_frame():
    # Nothing evaluates the images or detections at the 1 ms plant steps: over 1 s the two
    # detectors run exactly twice per frame the triangulator takes (31 frames: the
    # initialization frame and the periodic ones at 0, 1/30, ..., 29/30 s).
    simulator, _, _, camera, _ = _loop(0.0)
    calls = []
    for detector in camera.head.detectors:
        detect = detector.detect
        detector.detect = lambda rgb, key=0.0, detect=detect: calls.append(key) or detect(rgb, key)
    simulator.AdvanceTo(1.0)
    tri = camera.head.triangulator
    frames = int(tri.GetOutputPort("frame_index").Eval(tri.GetMyContextFromRoot(simulator.get_context()))[0])
    assert frames == 31
    assert len(calls) == 2 * frames


def test_render_worker_frames_carry_the_scene_of_latency_earlier():
    latency = 0.02
    simulator, plant, scene_graph, camera, motion = _loop(latency)
    capture = camera.head.capture
    assert isinstance(capture, StereoCapture) and camera.head.cameras == () and camera.head.detectors == ()
    # The diagram's SceneGraph neither renders nor holds the object (the worker's scene does).
    assert not scene_graph.HasRenderer("vtk") and camera.objects["object"].source_id is None
    # The render-only reference: the same head rendered in its own diagram (latency 0).
    builder = DiagramBuilder()
    reference = add_camera_scene(builder, side="right", head_config=_head(0.0))
    ref_diagram = builder.Build()
    ref_context = ref_diagram.CreateDefaultContext()
    reference.set_arm(ref_context, Q_ARM)
    ref_detectors = reference.camera.head.detectors
    worker = capture.worker
    requests0 = worker.requests
    context = simulator.get_context()
    tri = camera.head.triangulator
    for k in range(1, 6):
        simulator.AdvanceTo(k * PERIOD + 1e-4)  # just after frame k
        cap_context = capture.GetMyContextFromRoot(context)
        t_capture = float(capture.GetOutputPort("capture_time").Eval(cap_context)[0])
        assert t_capture == pytest.approx(k * PERIOD - latency, abs=1e-9)
        q = plant.GetPositions(plant.GetMyContextFromRoot(context))
        np.testing.assert_allclose(q, Q_ARM, atol=1e-9)  # no gravity, no actuation: the arm stays
        p = motion.value(t_capture).ravel()
        reference.camera.place(ref_context, "object", p)
        images = reference.camera.head.color_images(ref_context)
        key = k  # capture 0 at initialization, then one per frame: frame k's capture has index k
        expected = np.stack([d.detect(image.data, float(key)) for d, image in zip(ref_detectors, images)])
        got = np.stack([capture.GetOutputPort(f"detection_{s}").Eval(cap_context) for s in ("left", "right")])
        np.testing.assert_array_equal(got, expected)  # the same images, detectors and noise
        assert got[0, 2] == 1.0 and got[1, 2] == 1.0
        # The triangulator's frame k took exactly these detections.
        p_tri, _, _ = tri.triangulate(got[0], got[1])
        estimate = tri.GetOutputPort("p_CO_estimated").Eval(tri.GetMyContextFromRoot(context))
        np.testing.assert_array_equal(estimate, p_tri)
    # One render request per capture: the initialization one and those at k / 30 - 0.02 s
    # (k = 1 .. 5), two renders each, nothing per plant step.
    assert worker.requests - requests0 == 6


def test_render_worker_with_one_frame_latency_and_the_first_frame():
    simulator, _, _, camera, _ = _loop(PERIOD, moving=False)
    capture, tri = camera.head.capture, camera.head.triangulator
    context = simulator.get_context()
    simulator.Initialize()
    cap_context = capture.GetMyContextFromRoot(context)
    assert capture.GetOutputPort("capture_time").Eval(cap_context)[0] == 0.0  # capture 0 at initialization
    simulator.AdvanceTo(0.5 * PERIOD)
    # The triangulator's periodic frame at t = 0 saw capture 0 (valid); with latency = period the
    # captures are at k / 30 and frame k + 1 reads capture k.
    assert tri.GetOutputPort("valid").Eval(tri.GetMyContextFromRoot(context))[0] == 1.0
    simulator.AdvanceTo(3 * PERIOD + 1e-4)
    assert capture.GetOutputPort("capture_time").Eval(cap_context)[0] == pytest.approx(3 * PERIOD, abs=1e-9)


def test_render_worker_errors():
    with pytest.raises(ValueError, match="render_latency must be in"):
        _head(0.05).validate()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    robots.add_hoap3_arm(plant, side="right")
    plant.Finalize()
    from drake_dmp.systems.builders.stereo import add_stereo_head

    with pytest.raises(ValueError, match="needs scene_objects"):
        add_stereo_head(builder, plant=plant, scene_graph=scene_graph, config=_head(0.02))
    camera = add_camera(builder, plant=plant, scene_graph=scene_graph, head_config=_head(0.02))
    with pytest.raises(ValueError, match="renders in a render worker"):
        camera.head.color_images(None)
    spec = camera.head.capture.spec
    with pytest.raises(ValueError, match="latency .* must not exceed the period"):
        StereoCapture(spec, expected={}, num_positions=4, state_size=8, object_names=["object"], period=0.03,
                      latency=0.04)
    # A worker scene that is not the diagram's (here: the other arm) is refused at the first frame.
    worker = RenderWorker()
    try:
        wrong = dataclasses.replace(spec, robot="hoap3_left_arm")
        capture = StereoCapture(wrong, expected={"positions": list(plant.GetPositionNames()), "perception": []},
                                num_positions=4, state_size=8, object_names=["object"], period=PERIOD,
                                latency=0.02, worker=worker)
        context = capture.CreateDefaultContext()
        capture.GetInputPort("state").FixValue(context, np.zeros(8))
        capture.GetInputPort("p_WO_object").FixValue(context, P0)
        np.testing.assert_array_equal(capture.detections(context), np.stack([NO_DETECTION, NO_DETECTION]))
        context.SetDiscreteState(0, np.concatenate([[0.0, 0.0], np.zeros(4), P0]))
        with pytest.raises(ValueError, match="render scene's positions differ"):
            capture.detections(context)
    finally:
        worker.close()
