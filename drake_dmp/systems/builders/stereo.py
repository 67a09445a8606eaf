"""The stereo head of the HOAP-3 in a diagram: Drake's VTK renderer, two RgbdSensors on the head
(the TRUE calibration), a BlobDetector per camera and a StereoTriangulator with the BELIEVED
calibration; and the coloured scene objects it looks at.

Wiring (``<name>`` = ``config``'s name, default ``stereo_head``)::

    scene_graph.query --> <name>_camera_left / _right (RgbdSensor on the plant's "head" body)
    <name>_camera_left.color_image --> <name>_detector_left.color_image   (same for right)
    <name>_detector_left.detection --> <name>_triangulator.detection_left (same for right)
    <name>_triangulator.frame_index -> <name>_detector_*.noise_key        (image noise keys)
    <name>_triangulator.p_CO_estimated, valid   (the estimate in the CHEST frame C)

The cameras are attached to the ``head`` body of the HOAP-3 model (fixed on the chest), so they
move with the base when the full-body robot walks; the estimate is in the chest frame, whatever
the base does. Render cost: only the triangulator's periodic update (30 Hz) evaluates the
detections, so each camera renders once per frame (``bench/bench_camera.py``).
"""

import collections
import dataclasses
import math
import os
import pickle
import sys

import numpy as np
from pydrake.geometry import (Box, ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera, LightParameter,
                              MakeRenderEngineVtk, RenderCameraCore, RenderEngineVtkParams, Role, Sphere)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from drake_dmp import robots, stereo
from drake_dmp.systems.camera import (BlobDetector, BlobDetectorConfig, PositionedGeometry, StereoCapture,
                                      StereoTriangulator, StereoTriangulatorConfig)

__all__ = [
    "StereoHeadConfig",
    "StereoHeadHandles",
    "SceneObjectConfig",
    "HOAP3_RIGHT_WORKSPACE_GAZE",
    "OBJECT_RGBA",
    "add_stereo_head",
    "make_head_renderer",
    "add_positioned_geometry",
    "add_scene_objects",
    "hoap3_head_rigs",
    "RenderWorkerSpec",
    "RenderWorkerScene",
    "build_render_worker_scene",
]

#: The fixed gaze (pan_deg, tilt_deg) that puts the whole right-arm training box of Sec. 3.2
#: (x 0.175-0.235, y -0.22 to -0.04, z -0.09 to 0.09 m in CHEST) and a 1.5 cm sphere anywhere in
#: it at least 14 pixels inside both 320 x 240 images (fov_y 64 deg); the left arm's is (27, 31).
HOAP3_RIGHT_WORKSPACE_GAZE = (-27.0, 31.0)
#: The object's colour (a saturated red the default BlobDetectorConfig segments).
OBJECT_RGBA = (0.9, 0.1, 0.1, 1.0)


@dataclasses.dataclass
class StereoHeadConfig:
    """The stereo head in a diagram (loadable with ``yaml_load_typed``). Angles in degrees,
    lengths in m, times in s.

    The TRUE cameras are :func:`drake_dmp.stereo.hoap3_stereo_rig` at the gaze with the image
    size and field of view below; the BELIEVED calibration is
    :func:`drake_dmp.stereo.draw_believed_rig` of it with ``calibration_error`` and
    ``calibration_seed`` (one draw = one calibration; all-zero errors: believed = true)."""

    pan_deg: float = HOAP3_RIGHT_WORKSPACE_GAZE[0]
    tilt_deg: float = HOAP3_RIGHT_WORKSPACE_GAZE[1]
    width: int = stereo.HOAP3_HEAD.width
    height: int = stereo.HOAP3_HEAD.height
    fov_y_deg: float = stereo.HOAP3_HEAD.fov_y_deg
    clipping_near: float = 0.01
    clipping_far: float = 5.0
    calibration_error: stereo.CalibrationErrorConfig = dataclasses.field(default_factory=stereo.CalibrationErrorConfig)
    calibration_seed: int = 0
    detector: BlobDetectorConfig = dataclasses.field(default_factory=BlobDetectorConfig)
    triangulator: StereoTriangulatorConfig = dataclasses.field(default_factory=StereoTriangulatorConfig)
    renderer_name: str = "vtk"
    name: str = "stereo_head"
    render_latency: float = 0.0
    """0: the RgbdSensors and BlobDetectors are in the diagram and a frame renders when the
    triangulator takes it (on the simulation's thread). > 0 (s, at most the triangulator's
    period): a :class:`~drake_dmp.systems.camera.StereoCapture` takes the scene ``render_latency``
    before each frame and a render worker process renders the same images with the same
    detectors on another core; the frame sees the world as it was that long before."""

    def validate(self) -> None:
        for field in ("pan_deg", "tilt_deg"):
            value = getattr(self, field)
            if not (math.isfinite(value) and abs(value) < 90):
                raise ValueError(f"StereoHeadConfig.{field} must be in (-90, 90) deg, got {value!r}")
        for field in ("width", "height"):
            value = getattr(self, field)
            if isinstance(value, bool) or int(value) != value or not 8 <= value <= 4096:
                raise ValueError(f"StereoHeadConfig.{field} must be an integer in [8, 4096], got {value!r}")
        if not (math.isfinite(self.fov_y_deg) and 1 <= self.fov_y_deg <= 150):
            raise ValueError(f"StereoHeadConfig.fov_y_deg must be in [1, 150], got {self.fov_y_deg!r}")
        if not (0 < self.clipping_near < self.clipping_far and math.isfinite(self.clipping_far)):
            raise ValueError(f"StereoHeadConfig: need 0 < clipping_near < clipping_far, got {self.clipping_near!r}, "
                             f"{self.clipping_far!r}")
        if isinstance(self.calibration_seed, bool) or int(self.calibration_seed) != self.calibration_seed:
            raise ValueError(f"StereoHeadConfig.calibration_seed must be an integer, got {self.calibration_seed!r}")
        if not self.name or "::" in self.name:
            raise ValueError(f"StereoHeadConfig.name must be a non-empty name without '::', got {self.name!r}")
        self.calibration_error.validate()
        self.detector.validate()
        self.triangulator.validate()
        if not (isinstance(self.render_latency, (int, float)) and math.isfinite(self.render_latency)
                and 0 <= self.render_latency <= self.triangulator.period * (1 + 1e-9)):
            raise ValueError(f"StereoHeadConfig.render_latency must be in [0, triangulator.period = "
                             f"{self.triangulator.period}] s, got {self.render_latency!r}")

    def intrinsics(self) -> stereo.CameraIntrinsics:
        return stereo.CameraIntrinsics.from_fov_y(width=self.width, height=self.height,
                                                  fov_y=math.radians(self.fov_y_deg))


def hoap3_head_rigs(config: StereoHeadConfig) -> tuple[stereo.StereoRig, stereo.StereoRig]:
    """(true_rig, believed_rig) of ``config`` (pure numpy; what :func:`add_stereo_head` renders
    with and triangulates with)."""
    config.validate()
    true_rig = stereo.hoap3_stereo_rig(pan_deg=config.pan_deg, tilt_deg=config.tilt_deg,
                                       intrinsics=config.intrinsics())
    believed = stereo.draw_believed_rig(true_rig, config.calibration_error, seed=config.calibration_seed)
    return true_rig, believed


@dataclasses.dataclass
class StereoHeadHandles:
    """What :func:`add_stereo_head` added. ``true_rig`` / ``believed_rig``: the geometry
    (:class:`drake_dmp.stereo.StereoRig`, CHEST frame) rendered with and triangulated with."""

    config: StereoHeadConfig
    true_rig: stereo.StereoRig
    believed_rig: stereo.StereoRig
    cameras: tuple
    detectors: tuple
    triangulator: StereoTriangulator
    capture: StereoCapture | None = None
    """With ``config.render_latency`` > 0: the StereoCapture (the images are rendered in its
    render worker; ``cameras`` and ``detectors`` are then empty)."""

    @property
    def p_CO_estimated(self) -> OutputPort:
        """The estimate of the object in the CHEST frame (3, m), held over invalid frames."""
        return self.triangulator.GetOutputPort("p_CO_estimated")

    @property
    def valid(self) -> OutputPort:
        return self.triangulator.GetOutputPort("valid")

    def _need_cameras(self, what: str) -> None:
        if not self.cameras:
            raise ValueError(f"StereoHeadHandles.{what}: this head renders in a render worker (render_latency "
                             f"{self.config.render_latency} s); build one with render_latency 0 to render here")

    def color_images(self, root_context) -> tuple:
        """The (left, right) colour images (``ImageRgba8U``) the cameras render in ``root_context``."""
        self._need_cameras("color_images")
        return tuple(camera.color_image_output_port().Eval(camera.GetMyContextFromRoot(root_context))
                     for camera in self.cameras)

    def detections(self, root_context) -> tuple[np.ndarray, np.ndarray]:
        """The (left, right) detection vectors [u, v, valid, n_pixels, n_blobs] in ``root_context``
        (renders both images)."""
        self._need_cameras("detections")
        return tuple(detector.GetOutputPort("detection").Eval(detector.GetMyContextFromRoot(root_context)).copy()
                     for detector in self.detectors)

    def estimate_now(self, root_context):
        """Renders, detects and triangulates in ``root_context`` without a simulation step:
        (p_CO or None, ray_gap, status, (detection_left, detection_right)) -- what the next
        frame would give (e.g. for an accuracy map over a grid of object positions)."""
        left, right = self.detections(root_context)
        p, gap, status = self.triangulator.triangulate(left, right)
        return p, gap, status, (left, right)


def make_head_renderer():
    """Drake's VTK render engine (headless) lit by one point light at the rendering camera.

    The light matters for the centroid: with Drake's default light (directional, along the
    camera's optical axis) the side of an off-axis sphere facing the image centre is unlit and
    black, so the blob loses a crescent and its centroid moves outward at the image edges. A
    point light at the optical centre lights exactly the visible hemisphere, symmetrically about
    the viewing ray: the centroid is then the centre of the sphere's image (tests/test_camera.py)."""
    params = RenderEngineVtkParams(lights=[LightParameter(type="point", frame="camera", position=[0.0, 0.0, 0.0],
                                                          intensity=1.0)])
    return MakeRenderEngineVtk(params)


def add_stereo_head(builder: DiagramBuilder, *, plant, scene_graph, config: StereoHeadConfig | None = None,
                    model_instance=None, head_body: str = "head", scene_objects: dict | None = None) -> StereoHeadHandles:
    """Adds the HOAP-3 stereo head's camera chain to ``builder`` (see the module docstring).

    Args:
        plant: a finalized MultibodyPlant holding a HOAP-3 (full body or one arm, with its
            ``head`` body) and registered with ``scene_graph``.
        scene_graph: the plant's SceneGraph. A VTK renderer named ``config.renderer_name``
            (:func:`make_head_renderer`) is added if it has none of that name; one added by the
            caller must light the scene the same way or the centroids move.
        config: the head (default :class:`StereoHeadConfig`).
        model_instance: the HOAP-3 instance (default: the plant's body named ``head_body``).
        scene_objects: with ``config.render_latency`` > 0 (required then): {name:
            PositionedGeometry} of :func:`add_scene_objects` (``scene_graph=None``), the objects the
            render worker draws; their ``p_WO`` outputs feed the capture. The worker builds the
            same robot (the full HOAP-3 or one arm, from the plant's bodies) and checks that its
            position names and perception geometries are the plant's (ValueError at the first
            frame otherwise); the main SceneGraph then has no renderer.

    Returns the :class:`StereoHeadHandles` (the triangulator's ``p_CO_estimated`` / ``valid``).
    """
    config = StereoHeadConfig() if config is None else config
    if not isinstance(config, StereoHeadConfig):
        raise ValueError(f"add_stereo_head: config must be a StereoHeadConfig, got {type(config).__name__}")
    true_rig, believed_rig = hoap3_head_rigs(config)
    if not plant.is_finalized():
        raise ValueError("add_stereo_head: the plant must be finalized (add the robot, Finalize, then the head)")
    if not plant.geometry_source_is_registered():
        raise ValueError("add_stereo_head: the plant has no SceneGraph (use AddMultibodyPlantSceneGraph)")
    if model_instance is None:
        if not plant.HasBodyNamed(head_body):
            raise ValueError(f"add_stereo_head: the plant has no body named {head_body!r} (a HOAP-3 model with its "
                             f"head, drake_dmp.robots.add_hoap3 / add_hoap3_arm)")
        head = plant.GetBodyByName(head_body)
    else:
        head = plant.GetBodyByName(head_body, model_instance)
    triangulator = builder.AddNamedSystem(f"{config.name}_triangulator", StereoTriangulator(
        believed_rig, config.triangulator, initial_estimate=_workspace_point(true_rig)))
    if config.render_latency > 0:
        capture = _add_capture(builder, plant=plant, scene_graph=scene_graph, config=config, head_body=head_body,
                               scene_objects=scene_objects)
        for side in ("left", "right"):
            builder.Connect(capture.GetOutputPort(f"detection_{side}"), triangulator.GetInputPort(f"detection_{side}"))
        return StereoHeadHandles(config=config, true_rig=true_rig, believed_rig=believed_rig, cameras=(),
                                 detectors=(), triangulator=triangulator, capture=capture)
    if scene_objects is not None and any(o.source_id is None for o in scene_objects.values()):
        raise ValueError("add_stereo_head: scene objects without geometry (scene_graph=None) need render_latency > 0")
    if not scene_graph.HasRenderer(config.renderer_name):
        scene_graph.AddRenderer(config.renderer_name, make_head_renderer())
    head_id = plant.GetBodyFrameIdOrThrow(head.index())
    X_CH = stereo.pose(np.eye(3), stereo.HOAP3_HEAD.p_C_head)
    X_HC = np.linalg.inv(X_CH)
    k = config.intrinsics()
    info = CameraInfo(width=k.width, height=k.height, focal_x=k.fx, focal_y=k.fy, center_x=k.cx, center_y=k.cy)
    clipping = ClippingRange(config.clipping_near, config.clipping_far)
    core = RenderCameraCore(config.renderer_name, info, clipping, RigidTransform())
    color = ColorRenderCamera(core, False)
    depth = DepthRenderCamera(core, DepthRange(config.clipping_near * 1.01, config.clipping_far * 0.99))
    cameras, detectors = [], []
    for camera_id, (side, camera) in enumerate((("left", true_rig.left), ("right", true_rig.right))):
        X_HK = RigidTransform(X_HC @ camera.X_CK)
        sensor = builder.AddNamedSystem(f"{config.name}_camera_{side}", RgbdSensor(head_id, X_HK, color, depth))
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        detector = builder.AddNamedSystem(f"{config.name}_detector_{side}",
                                          BlobDetector(config.detector, camera_id=camera_id,
                                                       image_size=(config.width, config.height)))
        builder.Connect(sensor.color_image_output_port(), detector.GetInputPort("color_image"))
        builder.Connect(triangulator.GetOutputPort("frame_index"), detector.GetInputPort("noise_key"))
        builder.Connect(detector.GetOutputPort("detection"), triangulator.GetInputPort(f"detection_{side}"))
        cameras.append(sensor)
        detectors.append(detector)
    return StereoHeadHandles(config=config, true_rig=true_rig, believed_rig=believed_rig, cameras=tuple(cameras),
                             detectors=tuple(detectors), triangulator=triangulator)


@dataclasses.dataclass
class RenderWorkerSpec:
    """What a render worker builds (:func:`build_render_worker_scene`): the robot (``"hoap3"``,
    the full body; ``"hoap3_right_arm"`` / ``"hoap3_left_arm"``, the chest welded with one arm), the
    head (its ``render_latency`` 0: the worker renders in its own diagram) and the objects."""

    robot: str
    head: StereoHeadConfig
    objects: list
    head_body: str = "head"


_ROBOTS = ("hoap3", "hoap3_right_arm", "hoap3_left_arm")


def _robot_of(plant) -> str:
    right, left = plant.HasBodyNamed("r_forearm_link"), plant.HasBodyNamed("l_forearm_link")
    if right and left:
        return "hoap3"
    if right or left:
        return "hoap3_right_arm" if right else "hoap3_left_arm"
    raise ValueError("add_stereo_head: a render worker draws a HOAP-3 (full body or one arm); the plant has neither "
                     "r_forearm_link nor l_forearm_link")


def _perception_names(scene_graph, exclude=()) -> list:
    inspector = scene_graph.model_inspector()
    return sorted(inspector.GetName(g) for g in inspector.GetAllGeometryIds(Role.kPerception) if g not in exclude)


def _add_capture(builder, *, plant, scene_graph, config, head_body, scene_objects):
    if scene_objects is None:
        raise ValueError("add_stereo_head: render_latency > 0 needs scene_objects (add_scene_objects with "
                         "scene_graph=None): the render worker draws them")
    for name, system in scene_objects.items():
        if system.source_id is not None or getattr(system, "scene_object_config", None) is None:
            raise ValueError(f"add_stereo_head: scene object {name!r} must come from add_positioned_geometry with "
                             f"scene_graph=None (the render worker draws it; the main SceneGraph must not)")
    spec = RenderWorkerSpec(robot=_robot_of(plant), head=dataclasses.replace(config, render_latency=0.0),
                            objects=[scene_objects[n].scene_object_config for n in sorted(scene_objects)],
                            head_body=head_body)
    expected = {"positions": list(plant.GetPositionNames()), "perception": _perception_names(scene_graph)}
    capture = builder.AddNamedSystem(f"{config.name}_capture", StereoCapture(
        spec, expected=expected, num_positions=plant.num_positions(), state_size=plant.num_multibody_states(),
        object_names=sorted(scene_objects), period=config.triangulator.period, latency=config.render_latency))
    builder.Connect(plant.get_state_output_port(), capture.GetInputPort("state"))
    for name in sorted(scene_objects):
        builder.Connect(scene_objects[name].GetOutputPort("p_WO"), capture.GetInputPort(f"p_WO_{name}"))
    return capture


class RenderWorkerScene:
    """The scene of a :class:`RenderWorkerSpec` in one diagram and context (in the render
    worker): :meth:`detect` poses it and returns the two detection vectors."""

    def __init__(self, spec: RenderWorkerSpec):
        if spec.robot not in _ROBOTS:
            raise ValueError(f"RenderWorkerSpec.robot must be one of {_ROBOTS}, got {spec.robot!r}")
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        if spec.robot == "hoap3":
            robots.add_hoap3(plant)
        else:
            robots.add_hoap3_arm(plant, side=spec.robot.split("_")[1])
        plant.Finalize()
        robot_perception = _perception_names(scene_graph)
        self.head = add_stereo_head(builder, plant=plant, scene_graph=scene_graph, config=spec.head,
                                    head_body=spec.head_body)
        self.objects = {c.name: add_positioned_geometry(builder, scene_graph=scene_graph, config=c)
                        for c in spec.objects}
        self.plant = plant
        self._info = {"positions": list(plant.GetPositionNames()), "perception": robot_perception}
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()

    def info(self) -> dict:
        return dict(self._info)

    def detect(self, q, objects: dict, key: int) -> np.ndarray:
        """(2, 5): the left and right detections of the scene with plant positions ``q`` and the
        objects at ``objects`` ({name: p_WO}), image noise of frame ``key``."""
        self.plant.SetPositions(self.plant.GetMyMutableContextFromRoot(self.context), np.asarray(q, dtype=float))
        for name, p in objects.items():
            self.objects[name].set_position(self.objects[name].GetMyMutableContextFromRoot(self.context), p)
        images = self.head.color_images(self.context)
        return np.stack([detector.detect(image.data, float(key)) for detector, image in zip(self.head.detectors, images)])


def build_render_worker_scene(spec: RenderWorkerSpec) -> RenderWorkerScene:
    """The render worker's scene (what :class:`~drake_dmp.systems.camera.RenderWorker` runs)."""
    return RenderWorkerScene(spec)


def render_worker_main(replies_fd: int) -> None:
    """The render process (:class:`~drake_dmp.systems.camera.RenderWorker` starts it): requests from stdin, replies to the file
    descriptor ``replies_fd`` (the original stdout; stdout itself goes to stderr)."""
    out = os.fdopen(replies_fd, "wb")
    scenes = collections.OrderedDict()
    source = sys.stdin.buffer
    while True:
        try:
            message = pickle.load(source)
        except EOFError:
            return
        try:
            if message[0] == "configure":
                _, key, spec = message
                scenes[key] = build_render_worker_scene(spec)
                while len(scenes) > 8:
                    scenes.popitem(last=False)
                reply = ("configured", key, scenes[key].info())
            else:
                _, key, q, objects, frame_key = message
                reply = ("detected", None, scenes[key].detect(q, objects, frame_key))
        except Exception as error:  # noqa: BLE001  (sent back: the caller raises it with the request)
            reply = ("error", f"{type(error).__name__}: {error}")
        pickle.dump(reply, out, protocol=4)
        out.flush()


def _workspace_point(rig: stereo.StereoRig) -> np.ndarray:
    """A point 0.3 m ahead of the rig along the mean optical axis (the default held estimate)."""
    axis = rig.left.X_CK[:3, 2] + rig.right.X_CK[:3, 2]
    return 0.5 * (rig.left.p_CK + rig.right.p_CK) + 0.3 * axis / np.linalg.norm(axis)


@dataclasses.dataclass
class SceneObjectConfig:
    """One coloured shape for the cameras: ``shape`` "sphere" (``size`` = [radius]) or "box"
    (``size`` = [x, y, z] lengths); ``rgba`` in [0, 1]; ``p_WO`` its start position in world (m)."""

    name: str = "object"
    shape: str = "sphere"
    size: list[float] = dataclasses.field(default_factory=lambda: [0.015])
    rgba: list[float] = dataclasses.field(default_factory=lambda: list(OBJECT_RGBA))
    p_WO: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, -10.0])

    def geometry(self):
        size = [float(s) for s in self.size]
        if self.shape == "sphere" and len(size) == 1 and size[0] > 0:
            return Sphere(size[0])
        if self.shape == "box" and len(size) == 3 and min(size) > 0:
            return Box(*size)
        raise ValueError(f"SceneObjectConfig '{self.name}': shape must be 'sphere' with size [radius] or 'box' with "
                         f"size [x, y, z] (all > 0), got {self.shape!r} with {self.size!r}")


def add_positioned_geometry(builder: DiagramBuilder, *, scene_graph, config: SceneObjectConfig) -> PositionedGeometry:
    """Adds a :class:`PositionedGeometry` named ``config.name`` and connects its pose to
    ``scene_graph``. Place it with ``system.set_position(system.GetMyMutableContextFromRoot(root),
    p)`` (no re-rendering cost beyond the next frame), or connect a source to its ``p_WO`` input
    (an object moving at 30 Hz); out of view: a position behind the head, e.g. the default
    (0, 0, -10) under the floor. ``scene_graph`` None: no geometry is registered (the object of a
    render worker's scene, :func:`add_stereo_head` with ``render_latency`` > 0)."""
    system = PositionedGeometry(scene_graph, name=config.name, shape=config.geometry(), rgba=config.rgba,
                                p_WO=config.p_WO)
    system.scene_object_config = dataclasses.replace(config)  # what a render worker draws (scene_graph None)
    builder.AddSystem(system)
    if scene_graph is not None:
        builder.Connect(system.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(system.source_id))
    return system


def add_scene_objects(builder: DiagramBuilder, *, scene_graph, radius: float = 0.015,
                      occluder_size=(0.01, 0.12, 0.12), distractor: bool = True,
                      occluder: bool = True) -> dict:
    """The Sec. 3.2 scene: ``"object"`` (a red sphere of ``radius``), and optionally
    ``"occluder"`` (a grey box of ``occluder_size``) and ``"distractor"`` (a second red sphere of
    the same colour and radius), all out of view (under the floor) until placed. Returns
    {name: PositionedGeometry}."""
    configs = [SceneObjectConfig(name="object", size=[radius])]
    if occluder:
        configs.append(SceneObjectConfig(name="occluder", shape="box", size=list(occluder_size),
                                         rgba=[0.55, 0.55, 0.5, 1.0]))
    if distractor:
        configs.append(SceneObjectConfig(name="distractor", size=[radius]))
    return {c.name: add_positioned_geometry(builder, scene_graph=scene_graph, config=c) for c in configs}
