"""The grasp station of Sec. 3.3 as a physical task: the iiwa with an actuated gripper, a table and
a free object in one simulation plant, and the arm's controller and observer on a separate control
plant, as in Drake's manipulation station.

::

    builder = DiagramBuilder()
    station = add_grasp_station(builder, config=GraspStationConfig(), q_start=q0, constant_gains=False)
    loop = add_switching_primitives(builder, arm=station.arm, ...)      # or add_dmp_chain(arm=station.arm)
    builder.Connect(loop.gripper_command_port, station.gripper_command_input)   # a width, m
    diagram = builder.Build()
    simulator = make_simulator(diagram)
    station.seed_noise(simulator.get_mutable_context())                  # the torque noise's seed
    simulator.AdvanceTo(t_end)
    outcome = station.outcome_port.Eval(station.monitor.GetMyContextFromRoot(simulator.get_context()))
    cause = classify_grasp(outcome, config=station.config.outcome)      # drake_dmp.grasp_outcome

Wiring (names of the systems in quotes)::

    plant (arm instance).state ----------> "controller".state (CppImpedanceController), "state_demux", [observer]
    "controller".actuation --------------> plant (arm instance).actuation
    plant (gripper instance).state ------> "gripper_controller".state
    "gripper_command" (PassThrough, m) --> "gripper_controller".desired_position, "outcome_monitor"
    "gripper_controller".generalized_force -> plant (gripper instance).actuation
    plant (arm).net_actuation + "torque_noise_gain"("torque_noise_source") -> "measured_torque" -> observer
    plant.contact_results, plant (object instance).state -> "outcome_monitor".outcome, .contact_forces

Contact: discrete SAP at 1 ms with POINT contact. Point contact is what the grasp needs and
holds the object in a lift (tests/test_station.py). Compliant hydroelastic contact would
resolve the pads' and the table's flat faces better, but needs hydroelastic properties (modulus,
mesh resolution) on every geometry that may touch; with the models as they are,
``contact_model="hydroelastic_with_fallback"`` falls back to point contact for every pair
(the same cost; the monitor reads contact surfaces too). Point contact gives one point for a
flat face on a box, which lets a standing cylinder rock; the object therefore stands on four
1 mm spheres on its bottom rim (``ObjectConfig.rim_spheres``). SAP's near-rigid regularization
makes the pad contact softer than its 1e5 N/m, more so without the finger joints' damping (which
adds to the fingers' effective inertia in SAP). docs/ARCHITECTURE.md and bench/README.md have
the measurements.

Cost: SAP has a fixed overhead per step as soon as any contact or constraint is active (the
standing object always touches the table; the finger coupler is a constraint): most of the
station's step is the simulation plant's (``bench/bench_station.py``).

Collisions among the robot's own bodies (arm and gripper) are all filtered, as ``iiwa14.urdf`` does
for the arm: with Drake's default (only bodies joined by a joint) link 6's sphere overlaps the palm by
5 mm in every posture. The robot collides with the object and the table.

The control plant (:func:`drake_dmp.robots.make_iiwa_control_plant`) is the 7-joint arm with the
rigid gripper of :func:`drake_dmp.robots.add_iiwa` (the gripper lumped at its open width): the
controller's gravity compensation, the observer's inverse dynamics and the kinematics
(:data:`~drake_dmp.robots.IIWA_GRASP_FRAME`) use it. It never holds the object: a grasped object,
like a push, is an external torque to the observer. :class:`ControlModelError` makes the model
inexact (seeded link-mass factors, a gripper of unknown mass) and :class:`TorqueNoiseConfig` adds
white noise to the joint torques the observer measures (Drake's ``RandomSource``; seed it with
:meth:`GraspStationHandles.seed_noise`).
"""

import copy
import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.geometry import CollisionFilterDeclaration
from pydrake.manipulation import SchunkWsgPositionController
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (Adder, ConstantVectorSource, Demultiplexer, MatrixGain, PassThrough, RandomSource,
                                        SharedPointerSystem)

from drake_dmp import robots
from drake_dmp.grasp_outcome import GraspOutcomeConfig
from drake_dmp.systems.control import VariableImpedanceController
from drake_dmp.systems.gains import JointGains, default_joint_gains
from drake_dmp.systems.grasping import GraspOutcomeMonitor
from drake_dmp.systems.impedance import CppImpedanceController
from drake_dmp.systems.handles import ArmHandles

__all__ = ["CONTACT_MODELS", "IMPEDANCE_CONTROLLERS", "ObjectConfig", "TableConfig", "GripperConfig", "ControlModelError",
           "TorqueNoiseConfig", "GraspStationConfig", "GraspStationHandles", "add_grasp_station"]

#: The contact models :class:`GraspStationConfig` accepts (Drake's names).
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
#: The arm's impedance controllers: ``"cpp"`` (:class:`~drake_dmp.systems.impedance.CppImpedanceController`,
#: Drake's C++ systems) or ``"python"`` (:class:`~drake_dmp.systems.control.VariableImpedanceController`); the
#: same law and ports.
IMPEDANCE_CONTROLLERS = ("cpp", "python")

_DRAKE = "{http://drake.mit.edu}"


def _l(*values):
    return dataclasses.field(default_factory=lambda: list(values))


@dataclasses.dataclass
class ObjectConfig:
    """The object: a solid vertical cylinder standing on the table (m, kg).

    ``position_xy``: its axis in world x, y. ``color``: RGBA. ``friction``: mu of its surface
    (Drake combines two surfaces' mu as 2 mu1 mu2 / (mu1 + mu2): 1.0 against the pads).
    ``rim_spheres``: how many 1 mm spheres on the bottom rim it stands on (>= 3; see the module
    docstring; each is a contact pair of every step while it stands)."""

    position_xy: list[float] = _l(0.55, 0.0)
    radius: float = 0.03
    height: float = 0.12
    mass: float = 0.3
    color: list[float] = _l(0.85, 0.1, 0.1, 1.0)
    friction: float = 1.0
    rim_spheres: int = 4


@dataclasses.dataclass
class TableConfig:
    """A pedestal table: a box from the floor (z = 0) to ``top_z``, centred at ``center_xy``,
    ``size_xy`` wide (m); mu ``friction``. Small by default: the iiwa reaches the object (centre
    0.25 m above its base) from the side with the forearm low, and over a 0.4 x 0.6 m table top
    link 5 struck the table's edge (450 N for one step) on a side approach."""

    center_xy: list[float] = _l(0.55, 0.0)
    size_xy: list[float] = _l(0.16, 0.16)
    top_z: float = 0.19
    friction: float = 0.5


@dataclasses.dataclass
class GripperConfig:
    """The gripper and its controller (Drake's ``SchunkWsgPositionController``).

    Attributes:
        open_width: m between the pads at the start (and the ``gripper_command`` that keeps it
            open; the joints allow up to 0.11 m).
        squeeze_force: N, the normal force on each pad when closed on an object: the WSG
            controller's force limit bounds -f0 + f1 (the two fingers' forces), i.e. twice this.
        kp_command, kd_command: the width PD gains (N/m, N s/m); the force saturates at the
            limit once the width error exceeds 2 squeeze_force / kp_command. The closing speed is
            set by the finger joints' damping in ``gripper.urdf`` (100 N s/m: 0.2 m/s per finger at
            20 N), which SAP treats implicitly; a large kd_command would be explicit and unstable on
            the 0.02 kg fingers.
        kp_constraint, kd_constraint: the PD that keeps the fingers centred (redundant with the
            coupler; Drake's defaults).
        command_period: s, the controller's sampling of the command (a discrete derivative gives
            the desired width rate; the WSG firmware's 0.05 s by default).
        coupler: add ``AddCouplerConstraint`` q1 = -q0 (SAP only): with two independently
            controlled fingers an object held off-centre drags both sideways (DRAKE_FACTS).
    """

    open_width: float = 0.10
    squeeze_force: float = 20.0
    kp_command: float = 2000.0
    kd_command: float = 5.0
    kp_constraint: float = 2000.0
    kd_constraint: float = 5.0
    command_period: float = 0.05
    coupler: bool = True


@dataclasses.dataclass
class ControlModelError:
    """How the control plant (controller and observer) differs from the simulated arm.

    Attributes:
        link_mass_error: each link's mass and inertia (``iiwa_link_1`` .. ``_7``) times a factor
            drawn uniformly from [1 - e, 1 + e] (numpy ``default_rng(seed)``, in link order).
        gripper_mass_known: False: the gripper's 0.14 kg are not in the model (massless links).
        seed: of the factors.
    """

    link_mass_error: float = 0.0
    gripper_mass_known: bool = True
    seed: int = 0

    def link_mass_factors(self) -> np.ndarray:
        """The 7 factors (all 1 when ``link_mass_error`` is 0)."""
        e = float(self.link_mass_error)
        if not (math.isfinite(e) and 0.0 <= e < 1.0):
            raise ValueError(f"ControlModelError.link_mass_error must be in [0, 1), got {self.link_mass_error!r}")
        if e == 0.0:
            return np.ones(robots.IIWA_NUM_JOINTS)
        return np.random.default_rng(int(self.seed)).uniform(1.0 - e, 1.0 + e, robots.IIWA_NUM_JOINTS)


@dataclasses.dataclass
class TorqueNoiseConfig:
    """White Gaussian noise on the joint torques the observer measures: ``std`` N m on every
    joint, a new sample every plant step (0 = none); ``seed`` of the RandomSource."""

    std: float = 0.0
    seed: int = 0


@dataclasses.dataclass
class GraspStationConfig:
    """The whole station (loads with ``yaml_load_typed``).

    Attributes:
        time_step: the simulation plant's discrete step, s (SAP).
        contact_model: one of :data:`CONTACT_MODELS`.
        point_stiffness: N/m, the point-contact stiffness of the object and the table (the pads'
            is 1e5 in ``gripper.urdf``; two surfaces combine in series); the arm links use
            Drake's default from the penetration allowance.
        impedance_controller: one of :data:`IMPEDANCE_CONTROLLERS` (the C++ one runs no Python
            in the loop).
    """

    time_step: float = 0.001
    contact_model: str = "point"
    point_stiffness: float = 1.0e5
    impedance_controller: str = "cpp"
    object: ObjectConfig = dataclasses.field(default_factory=ObjectConfig)
    table: TableConfig = dataclasses.field(default_factory=TableConfig)
    gripper: GripperConfig = dataclasses.field(default_factory=GripperConfig)
    model_error: ControlModelError = dataclasses.field(default_factory=ControlModelError)
    torque_noise: TorqueNoiseConfig = dataclasses.field(default_factory=TorqueNoiseConfig)
    outcome: GraspOutcomeConfig = dataclasses.field(default_factory=GraspOutcomeConfig)

    def validate(self) -> None:
        where = "GraspStationConfig"

        def positive(obj, name, prefix):
            value = getattr(obj, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{where}.{prefix}{name} must be a finite number > 0, got {value!r}")

        def vector(obj, name, n, prefix):
            value = np.asarray(getattr(obj, name), dtype=float)
            if value.shape != (n,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{where}.{prefix}{name} must be {n} finite numbers, got {getattr(obj, name)!r}")
            return value

        for name in ("time_step", "point_stiffness"):
            positive(self, name, "")
        if self.contact_model not in CONTACT_MODELS:
            raise ValueError(f"{where}.contact_model must be one of {CONTACT_MODELS}, got {self.contact_model!r}")
        if self.impedance_controller not in IMPEDANCE_CONTROLLERS:
            raise ValueError(f"{where}.impedance_controller must be one of {IMPEDANCE_CONTROLLERS}, got "
                             f"{self.impedance_controller!r}")
        for name in ("radius", "height", "mass", "friction"):
            positive(self.object, name, "object.")
        vector(self.object, "position_xy", 2, "object.")
        if not (isinstance(self.object.rim_spheres, int) and self.object.rim_spheres >= 3):
            raise ValueError(f"{where}.object.rim_spheres must be an integer >= 3, got {self.object.rim_spheres!r}")
        color = vector(self.object, "color", 4, "object.")
        if np.any(color < 0) or np.any(color > 1):
            raise ValueError(f"{where}.object.color must be RGBA in [0, 1], got {self.object.color}")
        for name in ("top_z", "friction"):
            positive(self.table, name, "table.")
        center, size = vector(self.table, "center_xy", 2, "table."), vector(self.table, "size_xy", 2, "table.")
        if np.any(size <= 0):
            raise ValueError(f"{where}.table.size_xy must be > 0, got {self.table.size_xy}")
        margin = 0.5 * size - np.abs(np.asarray(self.object.position_xy) - center)
        if np.any(margin < self.object.radius):
            raise ValueError(f"{where}: the object at {self.object.position_xy} (radius {self.object.radius}) does "
                             f"not stand on the table (centre {self.table.center_xy}, size {self.table.size_xy})")
        g = self.gripper
        for name in ("open_width", "squeeze_force", "kp_command", "kd_command", "kp_constraint", "kd_constraint",
                     "command_period"):
            positive(g, name, "gripper.")
        if g.open_width > robots.IIWA_GRIPPER_MAX_WIDTH:
            raise ValueError(f"{where}.gripper.open_width must be at most {robots.IIWA_GRIPPER_MAX_WIDTH} m, "
                             f"got {g.open_width}")
        if 2 * self.object.radius >= g.open_width:
            raise ValueError(f"{where}: the object's diameter {2 * self.object.radius} m does not fit in the open "
                             f"gripper ({g.open_width} m)")
        self.model_error.link_mass_factors()
        if not (math.isfinite(self.torque_noise.std) and self.torque_noise.std >= 0):
            raise ValueError(f"{where}.torque_noise.std must be >= 0, got {self.torque_noise.std!r}")
        self.outcome.validate()

    @property
    def object_rest_position(self) -> np.ndarray:
        """p_WO of the object's centre standing on the table, m."""
        return np.array([*self.object.position_xy, self.table.top_z + 0.5 * self.object.height])


@dataclasses.dataclass
class GraspStationHandles:
    """What :func:`add_grasp_station` added.

    ``arm``: the arm's :class:`~drake_dmp.systems.handles.ArmHandles` (``arm.plant`` the control
    plant, ``arm.sim_plant`` the simulation plant; pass it to ``add_dmp_chain``,
    ``add_interaction_control``, ``add_switching_primitives``, ``add_loggers``). ``plant`` /
    ``scene_graph``: the simulation plant and its SceneGraph; ``control_plant``: the model (not in
    the diagram); the model instances ``arm_instance``, ``gripper_instance``, ``object_instance``,
    ``table_instance`` of ``plant``; ``object_body``; ``gripper_controller`` (the
    SchunkWsgPositionController); ``gripper_command`` (the PassThrough whose input is the station's
    command); ``monitor`` (:class:`~drake_dmp.systems.grasping.GraspOutcomeMonitor`);
    ``noise_source`` (the torque noise's RandomSource, None without noise);
    ``link_mass_factors`` (of the control plant).
    """

    config: GraspStationConfig
    arm: ArmHandles
    plant: object
    scene_graph: object
    control_plant: object
    arm_instance: object
    gripper_instance: object
    object_instance: object
    table_instance: object
    object_body: object
    gripper_controller: object
    gripper_command: PassThrough
    monitor: GraspOutcomeMonitor
    noise_source: object = None
    link_mass_factors: np.ndarray = None

    @property
    def gripper_command_input(self):
        """Connect the command here: the width between the pads, m (``config.gripper.open_width``
        keeps it open, 0.0 closes it: the fingers stop on the object and squeeze it with
        ``squeeze_force``)."""
        return self.gripper_command.get_input_port()

    @property
    def outcome_port(self):
        """The monitor's outcome vector (:data:`~drake_dmp.grasp_outcome.OUTCOME_FIELDS`)."""
        return self.monitor.GetOutputPort("outcome")

    @property
    def object_state_port(self):
        """The object's state (13: quaternion, p_WO, w_WO, v_WO)."""
        return self.plant.get_state_output_port(self.object_instance)

    @property
    def gripper_state_port(self):
        """The finger joints' state [q0, q1, v0, v1] (width q1 - q0)."""
        return self.plant.get_state_output_port(self.gripper_instance)

    @property
    def grip_force_port(self):
        """The gripper controller's |f0 - f1| (twice the squeeze when saturated), N."""
        return self.gripper_controller.GetOutputPort("grip_force")

    @property
    def contact_forces_port(self):
        """The monitor's ``contact_forces`` (4, N): |f| on the object from the left finger, the right
        finger, the palm, the other robot bodies, at its last sample."""
        return self.monitor.GetOutputPort("contact_forces")

    def extra_log_ports(self) -> dict:
        """Signals to log with ``add_loggers(..., extra=...)``: ``outcome``, ``object_state``,
        ``gripper_state``, ``grip_force``, ``contact_forces``."""
        return {"outcome": self.outcome_port, "object_state": self.object_state_port,
                "gripper_state": self.gripper_state_port, "grip_force": self.grip_force_port,
                "contact_forces": self.contact_forces_port}

    def seed_noise(self, root_context, *, seed: int | None = None) -> None:
        """Seeds the torque noise (``config.torque_noise.seed`` by default) in ``root_context``,
        before ``Simulator.Initialize``: a default Context's RandomSource seed depends on how many
        sources the process made. No-op without noise."""
        if self.noise_source is None:
            return
        generator = RandomGenerator(int(self.config.torque_noise.seed if seed is None else seed))
        self.noise_source.SetRandomContext(self.noise_source.GetMyMutableContextFromRoot(root_context), generator)

    def set_object_pose(self, root_context, X_WO: RigidTransform) -> None:
        """Puts the object at ``X_WO`` (at rest) in ``root_context``."""
        context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetFreeBodyPose(context, self.object_body, X_WO)
        self.plant.SetFreeBodySpatialVelocity(context, self.object_body, _zero_velocity())

    def object_pose(self, root_context) -> RigidTransform:
        return self.plant.GetFreeBodyPose(self.plant.GetMyContextFromRoot(root_context), self.object_body)


def _zero_velocity():
    from pydrake.multibody.math import SpatialVelocity

    return SpatialVelocity(np.zeros(3), np.zeros(3))


# ---------------------------------------------------------------------------------------------
# The scene's models (files in models/scene/, sizes from the config).


def _set_text(element, path, text):
    found = element.find(path)
    if found is None:
        raise RuntimeError(f"model file has no element {path!r}; the model file changed")
    found.text = text


def _proximity(collision, *, friction, stiffness):
    props = collision.find(f"{_DRAKE}proximity_properties")
    for key, value in (("mu_dynamic", friction), ("mu_static", friction), ("point_contact_stiffness", stiffness)):
        _set_text(props, f"{_DRAKE}{key}", repr(float(value)))


def _parse_sdf(plant, root) -> object:
    parser = Parser(plant)
    robots.add_package_paths(parser)
    (instance,) = parser.AddModelsFromString(ET.tostring(root, encoding="unicode"), "sdf")
    return instance


def _add_table(plant, config: GraspStationConfig):
    t = config.table
    root = ET.parse(robots.models_dir() / "scene" / "table.sdf").getroot()
    link = root.find("model/link")
    size = f"{t.size_xy[0]!r} {t.size_xy[1]!r} {t.top_z!r}"
    for kind in ("visual", "collision"):
        element = link.find(kind)
        _set_text(element, "pose", f"0 0 {-0.5 * t.top_z!r} 0 0 0")
        _set_text(element, "geometry/box/size", size)
    _proximity(link.find("collision"), friction=t.friction, stiffness=config.point_stiffness)
    instance = _parse_sdf(plant, root)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", instance),
                     RigidTransform([*t.center_xy, t.top_z]))
    return instance


#: Radius of the spheres on the object's bottom rim that it stands on (see the module docstring), m.
_RIM_RADIUS = 0.001


def _add_object(plant, config: GraspStationConfig):
    o = config.object
    r, h, m = float(o.radius), float(o.height), float(o.mass)
    root = ET.parse(robots.models_dir() / "scene" / "grasp_object.sdf").getroot()
    link = root.find("model/link")
    ixx, izz = m * (3 * r * r + h * h) / 12.0, 0.5 * m * r * r
    _set_text(link, "inertial/mass", repr(m))
    for key, value in (("ixx", ixx), ("iyy", ixx), ("izz", izz)):
        _set_text(link, f"inertial/inertia/{key}", repr(value))
    visual = link.find("visual")
    _set_text(visual, "geometry/cylinder/radius", repr(r))
    _set_text(visual, "geometry/cylinder/length", repr(h))
    _set_text(visual, "material/diffuse", " ".join(repr(float(c)) for c in o.color))
    collision = link.find("collision")
    # The collision cylinder stops 2 rim radii above the bottom face; the rim spheres reach it.
    lift = 2 * _RIM_RADIUS
    _set_text(collision, "pose", f"0 0 {0.5 * lift!r} 0 0 0")
    _set_text(collision, "geometry/cylinder/radius", repr(r))
    _set_text(collision, "geometry/cylinder/length", repr(h - lift))
    _proximity(collision, friction=o.friction, stiffness=config.point_stiffness)
    for k in range(o.rim_spheres):
        sphere = copy.deepcopy(collision)
        sphere.set("name", f"object_rim_{k}")
        angle = 2 * math.pi * k / o.rim_spheres
        rho = r - _RIM_RADIUS
        _set_text(sphere, "pose", f"{rho * math.cos(angle)!r} {rho * math.sin(angle)!r} "
                                  f"{-0.5 * h + _RIM_RADIUS!r} 0 0 0")
        geometry = sphere.find("geometry")
        geometry.remove(geometry.find("cylinder"))
        ET.SubElement(ET.SubElement(geometry, "sphere"), "radius").text = repr(_RIM_RADIUS)
        link.append(sphere)
    instance = _parse_sdf(plant, root)
    return instance, plant.GetBodyByName("object", instance)


# ---------------------------------------------------------------------------------------------
# The station.


def add_grasp_station(builder: DiagramBuilder, *, config: GraspStationConfig | None = None, q_start=None,
                      constant_gains: bool = True, gains: JointGains | None = None,
                      arm_controller: bool = True) -> GraspStationHandles:
    """Adds the simulation plant (arm + gripper + table + free object), the arm's impedance
    controller on the control plant, the gripper's controller, the torque measurement (with
    noise) and the outcome monitor; returns a :class:`GraspStationHandles`.

    The arm's references (``controller.q_desired`` / ``v_desired``) and, with
    ``constant_gains=False``, its gains are left for the caller (``add_dmp_chain``,
    ``add_interaction_control``, ``add_switching_primitives`` with ``arm=station.arm``), as
    :func:`~drake_dmp.systems.builders.add_arm_with_impedance_control` does; so is the
    ``gripper_command_input``. The object starts standing on the table at
    ``config.object_rest_position``, the fingers open at ``config.gripper.open_width``.

    Args:
        config: a :class:`GraspStationConfig` (validated).
        q_start: the arm's start (default positions of the simulated arm; None: zeros).
        constant_gains: constant impedance gains (``gains``, default: the iiwa's HIGH gains);
            False leaves them to ``add_interaction_control``.
        arm_controller: False adds no impedance controller (``arm.controller`` is None) and leaves
            the simulated arm's actuation input (``arm.actuation_input_port``) for the caller, e.g. an
            LCM driver; ``constant_gains`` and ``gains`` are then not used.
    """
    config = GraspStationConfig() if config is None else copy.deepcopy(config)
    config.validate()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=config.time_step, discrete_contact_approximation="sap", contact_model=config.contact_model),
        builder)
    arm_instance = robots.add_iiwa(plant, with_gripper=False)
    gripper_instance = robots.add_iiwa_gripper(plant, arm_instance=arm_instance)
    table_instance = _add_table(plant, config)
    object_instance, object_body = _add_object(plant, config)
    left, right = (plant.GetJointByName(name, gripper_instance) for name in robots.IIWA_FINGER_JOINTS)
    if config.gripper.coupler:
        plant.AddCouplerConstraint(joint0=left, joint1=right, gear_ratio=-1.0, offset=0.0)
    plant.Finalize()
    robot_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(arm_instance) + plant.GetBodyIndices(
        gripper_instance)]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(robot_bodies)))
    half = 0.5 * config.gripper.open_width
    plant.SetDefaultPositions(gripper_instance, [-half, half])
    plant.SetDefaultFloatingBaseBodyPose(object_body, RigidTransform(config.object_rest_position))

    # The arm: controller and measured state on the control plant's model.
    factors = config.model_error.link_mass_factors()
    control_plant = robots.make_iiwa_control_plant(
        time_step=config.time_step, link_mass_factors=factors,
        gripper_mass_factor=1.0 if config.model_error.gripper_mass_known else 0.0)
    # The control plant is in no diagram; the C++ systems built on it (the observer's InverseDynamics)
    # keep only a pointer to it: the diagram holds it, so it lives as long as the diagram does.
    SharedPointerSystem.AddToBuilder(builder, control_plant)
    state, controller = plant.get_state_output_port(arm_instance), None
    if arm_controller:
        kind = CppImpedanceController if config.impedance_controller == "cpp" else VariableImpedanceController
        controller = builder.AddNamedSystem("controller", kind(control_plant))
        builder.Connect(state, controller.GetInputPort("state"))
        builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port(arm_instance))
    elif gains is not None:
        raise ValueError("add_grasp_station: gains need the arm controller (arm_controller=True)")
    n = robots.IIWA_NUM_JOINTS
    demux = builder.AddNamedSystem("state_demux", Demultiplexer([n, n]))
    builder.Connect(state, demux.get_input_port(0))
    noise_source, measured = None, None
    if config.torque_noise.std > 0:
        noise_source = builder.AddNamedSystem("torque_noise_source", RandomSource(
            RandomDistribution.kGaussian, n, sampling_interval_sec=config.time_step))
        gain = builder.AddNamedSystem("torque_noise_gain", MatrixGain(config.torque_noise.std * np.eye(n)))
        adder = builder.AddNamedSystem("measured_torque", Adder(2, n))
        builder.Connect(noise_source.get_output_port(0), gain.get_input_port())
        builder.Connect(plant.get_net_actuation_output_port(arm_instance), adder.get_input_port(0))
        builder.Connect(gain.get_output_port(), adder.get_input_port(1))
        measured = adder.get_output_port()
    arm = ArmHandles(robot="iiwa", plant=control_plant, scene_graph=scene_graph,
                     model_instance=control_plant.GetModelInstanceByName("iiwa"), controller=controller,
                     state_demux=demux, sim_plant=plant, sim_model_instance=arm_instance, measured_torque=measured)
    if constant_gains and arm_controller:
        values = default_joint_gains(control_plant, robot="iiwa") if gains is None else gains
        for name in ("stiffness", "damping"):
            value = np.asarray(getattr(values, name), dtype=float)
            if value.shape != (n,) or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise ValueError(f"add_grasp_station: gains.{name} must be {n} finite numbers >= 0, got {value}")
            source = builder.AddNamedSystem(f"{name}_source", ConstantVectorSource(value))
            builder.Connect(source.get_output_port(), controller.GetInputPort(name))
            setattr(arm, f"{name}_source", source)
    elif gains is not None and arm_controller:
        raise ValueError("add_grasp_station: gains are only used with constant_gains=True")
    if q_start is not None:
        from drake_dmp.systems.builders.closed_loop import start_plant_at

        start_plant_at(arm, q=q_start)

    # The gripper.
    g = config.gripper
    wsg = builder.AddNamedSystem("gripper_controller", SchunkWsgPositionController(
        time_step=g.command_period, kp_command=g.kp_command, kd_command=g.kd_command,
        kp_constraint=g.kp_constraint, kd_constraint=g.kd_constraint, default_force_limit=2.0 * g.squeeze_force))
    command = builder.AddNamedSystem("gripper_command", PassThrough(1))
    builder.Connect(command.get_output_port(), wsg.GetInputPort("desired_position"))
    builder.Connect(plant.get_state_output_port(gripper_instance), wsg.GetInputPort("state"))
    builder.Connect(wsg.GetOutputPort("generalized_force"), plant.get_actuation_input_port(gripper_instance))

    # The outcome monitor.
    fingers = [plant.GetBodyByName(name, gripper_instance) for name in robots.IIWA_FINGER_LINKS]
    monitor = builder.AddNamedSystem("outcome_monitor", GraspOutcomeMonitor(
        plant=plant, object_body=object_body, finger_bodies=fingers,
        palm_body=plant.GetBodyByName(robots.IIWA_PALM_LINK, gripper_instance), robot_bodies=robot_bodies,
        table_body=plant.GetBodyByName("table", table_instance), open_width=g.open_width, config=config.outcome))
    builder.Connect(plant.get_contact_results_output_port(), monitor.GetInputPort("contact_results"))
    builder.Connect(plant.get_state_output_port(object_instance), monitor.GetInputPort("object_state"))
    builder.Connect(command.get_output_port(), monitor.GetInputPort("gripper_command"))
    return GraspStationHandles(
        config=config, arm=arm, plant=plant, scene_graph=scene_graph, control_plant=control_plant,
        arm_instance=arm_instance, gripper_instance=gripper_instance, object_instance=object_instance,
        table_instance=table_instance, object_body=object_body, gripper_controller=wsg, gripper_command=command,
        monitor=monitor, noise_source=noise_source, link_mass_factors=factors)
