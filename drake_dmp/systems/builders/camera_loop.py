"""The rendered stereo camera in the Sec. 3.2 loops: the HOAP-3 head of
:func:`~drake_dmp.systems.builders.stereo.add_stereo_head` with the scene it looks at (the
object, an occluder, a second object of the same colour), the camera -> GPR -> DMP chain, and a
render-only scene for maps over many object positions.

Wiring::

    p_WO source --> object.p_WO            (PositionedGeometry; SceneGraph renders it)
    [distractor source --> distractor.p_WO]
    scene_graph.query --> stereo head (two RgbdSensors, BlobDetectors, StereoTriangulator)
    stereo head p_CO_estimated --> [FirstOrderLowPassFilter "query_filter"] --> add_dmp_chain

The estimate is in the CHEST frame (the head is fixed on the chest), whatever the base does;
``p_WO`` is in the plant's world (the CHEST frame for a one-arm plant, whose chest is welded at
the origin).
"""

import dataclasses

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import FirstOrderLowPassFilter

from drake_dmp import robots
from drake_dmp.systems.builders.closed_loop import add_dmp_chain
from drake_dmp.systems.builders.stereo import add_scene_objects, add_stereo_head

__all__ = ["CameraHandles", "CameraSceneHandles", "add_camera", "add_camera_dmp_chain", "add_query_filter",
           "add_camera_scene"]


@dataclasses.dataclass
class CameraHandles:
    """What :func:`add_camera` added: the head (``StereoHeadHandles``: cameras, detectors,
    triangulator, the true and believed rigs) and the scene objects (name -> PositionedGeometry:
    ``"object"``, and ``"occluder"`` / ``"distractor"`` when asked for)."""

    head: object
    objects: dict

    @property
    def p_CO_estimated(self) -> OutputPort:
        """The estimate in the CHEST frame (the triangulator's, held over invalid frames)."""
        return self.head.p_CO_estimated

    def set_estimate(self, root_context, p_CO) -> None:
        """The triangulator's held estimate (3, CHEST) in ``root_context``, before the simulator
        initializes (what the GPR reads at t = 0)."""
        triangulator = self.head.triangulator
        triangulator.set_estimate(triangulator.GetMyMutableContextFromRoot(root_context), p_CO)

    @property
    def valid(self) -> OutputPort:
        return self.head.valid

    def place(self, root_context, name: str, p_WO) -> None:
        """Puts the scene object ``name`` at ``p_WO`` (world, m) in ``root_context`` (used while
        its ``p_WO`` input is not connected)."""
        if name not in self.objects:
            raise ValueError(f"CameraHandles.place: no scene object {name!r}; have {sorted(self.objects)}")
        system = self.objects[name]
        system.set_position(system.GetMyMutableContextFromRoot(root_context), p_WO)


def add_camera(builder: DiagramBuilder, *, plant, scene_graph, head_config, object_radius: float = 0.015,
               occluder_size=None, distractor: bool = False, p_WO_port: OutputPort | None = None,
               distractor_port: OutputPort | None = None) -> CameraHandles:
    """Adds the stereo head on ``plant``'s HOAP-3 (its ``head`` body; ``head_config`` a
    ``StereoHeadConfig``) and the scene: a red sphere ``"object"`` of ``object_radius``, a grey
    box ``"occluder"`` of ``occluder_size`` (3 lengths, m; None: none) and a second red sphere
    ``"distractor"`` (with ``distractor``). ``p_WO_port`` / ``distractor_port`` (3, world) drive
    the object / distractor when given; otherwise place them with :meth:`CameraHandles.place`
    (unplaced objects are out of view, under the floor). With ``head_config.render_latency`` > 0
    the images are rendered in a render worker process (the head's ``capture``) that draws the
    objects; the diagram's SceneGraph then has neither them nor a renderer."""
    if distractor_port is not None and not distractor:
        raise ValueError("add_camera: distractor_port given without distractor=True")
    in_worker = head_config.render_latency > 0  # the render worker draws the objects: none in our SceneGraph
    objects = add_scene_objects(builder, scene_graph=None if in_worker else scene_graph, radius=object_radius,
                                occluder=occluder_size is not None, distractor=distractor,
                                **({} if occluder_size is None else {"occluder_size": tuple(occluder_size)}))
    head = add_stereo_head(builder, plant=plant, scene_graph=scene_graph, config=head_config,
                           scene_objects=objects if in_worker else None)
    for port, name in ((p_WO_port, "object"), (distractor_port, "distractor")):
        if port is not None:
            builder.Connect(port, objects[name].GetInputPort("p_WO"))
    return CameraHandles(head=head, objects=objects)


def add_camera_dmp_chain(builder: DiagramBuilder, *, arm, mpg, camera: CameraHandles,
                         query_filter_time_constant: float = 0.0, **chain_options):
    """The camera's estimate -> [FirstOrderLowPassFilter "query_filter", if
    ``query_filter_time_constant`` > 0] -> :func:`~drake_dmp.systems.builders.add_dmp_chain`
    (``chain_options``, e.g. ``initial_query``, ``sampled``, ``period``,
    ``goal_filter_time_constant``). Returns (query_filter or None, chain); set the filter's
    start with ``set_initial_output_value`` and the held estimate with
    ``camera.set_estimate``."""
    query_port, query_filter = add_query_filter(builder, camera.p_CO_estimated, query_filter_time_constant)
    return query_filter, add_dmp_chain(builder, arm=arm, mpg=mpg, query_port=query_port, **chain_options)


def add_query_filter(builder: DiagramBuilder, port: OutputPort, time_constant: float):
    """(the port to read, the filter or None): ``port`` (3) through a FirstOrderLowPassFilter
    named "query_filter" if ``time_constant`` > 0 (s), else ``port`` itself."""
    if not time_constant > 0:
        return port, None
    query_filter = builder.AddNamedSystem("query_filter", FirstOrderLowPassFilter(time_constant, 3))
    builder.Connect(port, query_filter.get_input_port())
    return query_filter.get_output_port(), query_filter


@dataclasses.dataclass
class CameraSceneHandles:
    """What :func:`add_camera_scene` added: the plant (chest welded at the origin, one arm), its
    SceneGraph and the camera (:class:`CameraHandles`)."""

    plant: object
    scene_graph: object
    camera: CameraHandles

    def set_arm(self, root_context, q) -> None:
        """The arm's joint positions (4, rad) in ``root_context`` (what the cameras see of it)."""
        self.plant.SetPositions(self.plant.GetMyMutableContextFromRoot(root_context), np.asarray(q, dtype=float))


def add_camera_scene(builder: DiagramBuilder, *, side: str = "right", head_config, object_radius: float = 0.015,
                     occluder_size=None, distractor: bool = False) -> CameraSceneHandles:
    """A scene to render without simulating (e.g. the object on a grid of positions): the chest
    (welded at the origin) with one HOAP-3 arm (``side``) in a continuous plant that is never
    stepped, and :func:`add_camera` on it."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    robots.add_hoap3_arm(plant, side=side)
    plant.Finalize()
    camera = add_camera(builder, plant=plant, scene_graph=scene_graph, head_config=head_config,
                        object_radius=object_radius, occluder_size=occluder_size, distractor=distractor)
    return CameraSceneHandles(plant=plant, scene_graph=scene_graph, camera=camera)
