"""Pictures of the Sec. 3.3 scene from logged states: a Drake camera (VTK, headless) on the grasp station's
SceneGraph, and a Meshcat replay page; both set the station's plant from a run's logs (arm, fingers, object), so
neither needs a camera or a visualizer in the simulated loop."""

from __future__ import annotations

import pathlib

import numpy as np
from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera, MakeRenderEngineVtk,
                              MeshcatVisualizer, MeshcatVisualizerParams, RenderCameraCore, RenderEngineVtkParams)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from drake_dmp.report import atomic_write_text
from drake_dmp.station import grasp_object, make_station

__all__ = ["StationRenderer", "key_moments"]


class StationRenderer:
    """The scenario's station (:func:`~drake_dmp.station.make_station`) with a VTK camera on its SceneGraph
    (``width`` x ``height``, looking at the object from ``camera_W``) and optionally a Meshcat visualizer;
    :meth:`image` renders one state, :meth:`replay_html` records a whole run."""

    def __init__(self, scenario, *, width: int = 480, height: int = 360, camera_W=(1.55, -1.05, 1.05),
                 meshcat=None):
        builder = DiagramBuilder()
        self.station = builder.AddNamedSystem("station", make_station(scenario))
        self.plant = plant = self.station.GetSubsystemByName("plant")
        scene_graph = self.station.GetSubsystemByName("scene_graph")
        # A renderer is part of the SceneGraph's model: added before any context of the station exists.
        scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
        self._instances = {key: plant.GetModelInstanceByName(name) for key, name in (
            ("arm", scenario.arm.model_instance), ("gripper", scenario.gripper.model_instance),
            ("object", scenario.grasp.object))}
        target = grasp_object(scenario).p_WO + [-0.15, 0.0, 0.15]  # the object and the arm over it
        eye = np.asarray(camera_W, dtype=float)
        z = (target - eye) / np.linalg.norm(target - eye)  # camera +z forward, +x right, +y down
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        X_WC = RigidTransform(RotationMatrix(np.column_stack([x, np.cross(z, x), z])), eye)
        core = RenderCameraCore("vtk", CameraInfo(width, height, np.radians(50.0)), ClippingRange(0.05, 10.0),
                                RigidTransform())
        self._camera = builder.AddSystem(RgbdSensor(scene_graph.world_frame_id(), X_WC,
                                                    ColorRenderCamera(core, False),
                                                    DepthRenderCamera(core, DepthRange(0.1, 9.0))))
        builder.Connect(self.station.GetOutputPort("query_object"), self._camera.query_object_input_port())
        self._visualizer = None
        if meshcat is not None:
            self._visualizer = MeshcatVisualizer.AddToBuilder(builder, self.station.GetOutputPort("query_object"),
                                                              meshcat, MeshcatVisualizerParams(publish_period=1 / 32))
            self._meshcat = meshcat
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)

    def set_state(self, *, q_arm, q_gripper, object_state, t: float = 0.0) -> None:
        """The arm's 7 positions, the fingers' 2, the object's [quaternion, p_WO] (the first 7 of its state)."""
        self._context.SetTime(float(t))
        for key, q in (("arm", q_arm), ("gripper", q_gripper), ("object", object_state[:7])):
            self.plant.SetPositions(self._plant_context, self._instances[key], np.asarray(q, dtype=float))

    def image(self) -> np.ndarray:
        """The camera's RGB image (height, width, 3) uint8 of the current state."""
        image = self._camera.color_image_output_port().Eval(self._camera.GetMyContextFromRoot(self._context))
        return np.array(image.data[:, :, :3], dtype=np.uint8)

    def replay_html(self, path, samples) -> int:
        """Records ``samples`` (dicts of :meth:`set_state`'s arguments with ``t``) into the Meshcat and writes its
        static page to ``path``; returns the page's size in bytes."""
        if self._visualizer is None:
            raise RuntimeError("StationRenderer: made without a meshcat")
        meshcat, visualizer = self._meshcat, self._visualizer
        meshcat.StartRecording(frames_per_second=32.0, set_visualizations_while_recording=False)
        for sample in samples:
            self.set_state(**sample)
            visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(self._context))
        meshcat.StopRecording()
        meshcat.PublishRecording()
        html = meshcat.StaticHtml()

        atomic_write_text(pathlib.Path(path), html)
        return len(html.encode("utf-8"))


def key_moments(group: dict) -> list:
    """(label, sample index) of a figure run's log group: the start, the push's start, the farthest the push took
    the hand, its release, the gripper's closing, the end (the failure's moment or the held lift)."""
    t, mode, stage = group["t"], group["mode"], group["stage"]
    force, p = group["force_norm"], group["p"]
    out = [("start", 0)]
    pushed = np.flatnonzero(force > 0)
    if pushed.size:
        out.append(("push", int(pushed[0])))
        low = np.flatnonzero(mode > 0.5)
        if low.size:
            k = int(low[np.argmax(np.linalg.norm(p[:, low] - p[:, low[:1]], axis=0))])
            out.append(("pushed farthest", k))
            after = np.flatnonzero((np.arange(len(t)) > low[0]) & (mode < 0.5))
            if after.size:
                out.append(("released", int(after[0])))
                out.append(("0.5 s after release", int(min(np.searchsorted(t, t[after[0]] + 0.5), len(t) - 1))))
    closing = np.flatnonzero(stage >= 1)
    if closing.size:
        out.append(("gripper closes", int(closing[0])))
    out.append(("end", len(t) - 1))
    seen, unique = set(), []
    for label, k in out:  # a run that ends early: one picture per moment
        if k not in seen:
            seen.add(k)
            unique.append((label, k))
    return unique
