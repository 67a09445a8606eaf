"""Robot models of drake_dmp: where the files are, how to load them, their frame names, and
the numpy kinematics of the HOAP-3 arm.

Two robots live in ``models/`` (installed as ``drake_dmp.models``, ROS package ``drake_dmp``):

* ``package://drake_dmp/iiwa14/iiwa14.urdf``: KUKA LBR iiwa 14 with a rigid gripper
  (:func:`add_iiwa`).
* ``package://drake_dmp/hoap3/hoap3.urdf``: a HOAP-3-like humanoid, a planar
  (x, y, yaw) base carrying a torso and two 4-joint arms (:func:`add_hoap3`,
  :func:`make_hoap3_arm_plant`).

:func:`hoap3_arm_fk` and :func:`hoap3_arm_jacobian` are pure numpy and are the source of truth
for the HOAP-3 arm (inverse kinematics, Cartesian errors); the URDF agrees with them to
round-off (``tests/test_models.py``).

Reading of the HOAP-3 modified DH table
----------------------------------------
(ROBOT_FACTS.md, from the HOAP-3 manual; checked numerically in ``tests/test_models.py``.)
Each row is ``T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)``, the
chain starting at the CHEST frame C (x forward, y left, z up):

====== ====== ============ ============== ===================
frame  a      alpha        d              theta
====== ====== ============ ============== ===================
base   0      -90 deg      -ARM_LINK1     0
1      0      0            0              th1 (shoulder pitch)
2      0      90 deg       0              th2 + 90 deg (roll)
3      0      90 deg       ARM_LINK2      th3 + 90 deg (torsion)
4      0      90 deg       0              th4 (elbow)
====== ====== ============ ============== ===================

* RotX(-90 deg) turns the arm base z axis into +y_C, so ``d = -ARM_LINK1`` puts the right
  shoulder at (0, -0.111, 0) in C, as stated.
* At theta = 0 the joint axes are, in C: pitch +y_C, roll +z_C, torsion +x_C (the upper-arm
  axis), elbow +y_C. The origin of frame 3 (``d_3 = ARM_LINK2`` along z_3) is the elbow, at
  (0.111, -0.111, 0).
* The table does not say along which axis of frame 4 the hand lies. At theta = 0 frame 4 has
  x_4 = +z_C, y_4 = +x_C, z_4 = +y_C (z_4 is the elbow axis), so the statement "at theta = 0
  the right arm points straight forward, horizontal" fixes the forearm along **+y_4**: the
  hand is at ``p_4H = (0, ARM_LINK3, 0)``, i.e. at (0.282, -0.111, 0) in C for theta = 0.
  (x_4 would point the forearm up, z_4 is the elbow axis itself.)
* Sign conventions that follow, consistent with the joint ranges of the manual: positive
  pitch lowers the arm (th1 = +90 deg hangs it down; -91 .. 151 deg spans from straight up
  to 61 deg behind the body); negative roll abducts the right arm (-96 .. 1 deg); negative
  elbow flexes it (-115 .. 1 deg). Example: th4 = -90 deg raises the forearm vertically and
  puts the hand at (0.111, -0.111, 0.171).
* The left arm is the mirror image across the x-z plane of C: with M = diag(1, -1, 1),
  ``p_CH_left(-theta) = M p_CH_right(theta)``, so the right arm's joint trajectories with all
  signs changed drive the left arm (as in the paper). Its limits are the right limits
  negated and swapped (:data:`HOAP3_LEFT_ARM_LIMITS`).

Frames of the HOAP-3 model: with the base joints at zero the waist (body ``base``) is at
(0, 0, 0.30) m in world, the chest at (0.035, 0, 0.425) m with the world's orientation, and
the feet touch z = 0. ``hoap3_base_x`` and ``hoap3_base_y`` translate the waist along the
world x and y axes, ``hoap3_base_yaw`` turns it about the vertical through the waist.
"""

from __future__ import annotations

import pathlib
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_dmp import resources
from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.gpr import GprHyperparams
from drake_dmp.minjerk import minimum_jerk
from drake_dmp.mpg import MPG

__all__ = [
    "PACKAGE_NAME",
    "models_dir",
    "add_package_paths",
    "IIWA_URL",
    "IIWA_NUM_JOINTS",
    "IIWA_JOINTS",
    "IIWA_BASE_FRAME",
    "IIWA_EE_FRAME",
    "IIWA_GRASP_FRAME",
    "IIWA_GRIPPER_LINKS",
    "IIWA_NOMINAL_POSITIONS",
    "IIWA_STIFFNESS_HIGH",
    "IIWA_STIFFNESS_LOW",
    "IIWA_DAMPING_HIGH",
    "IIWA_DAMPING_LOW",
    "IIWA_OBSERVER_GAIN",
    "iiwa_two_side_mpgs",
    "add_iiwa",
    "IIWA_GRIPPER_URL",
    "IIWA_PALM_LINK",
    "IIWA_FINGER_LINKS",
    "IIWA_FINGER_JOINTS",
    "IIWA_GRIPPER_MOUNT_XYZ",
    "IIWA_GRIPPER_MAX_WIDTH",
    "add_iiwa_gripper",
    "make_iiwa_control_plant",
    "HOAP3_URL",
    "HOAP3_ARM_LINK1",
    "HOAP3_ARM_LINK2",
    "HOAP3_ARM_LINK3",
    "HOAP3_WAIST_HEIGHT",
    "HOAP3_P_WAIST_CHEST",
    "HOAP3_BASE_JOINTS",
    "HOAP3_RIGHT_ARM_JOINTS",
    "HOAP3_LEFT_ARM_JOINTS",
    "HOAP3_BASE_FRAME",
    "HOAP3_CHEST_FRAME",
    "HOAP3_RIGHT_HAND_FRAME",
    "HOAP3_LEFT_HAND_FRAME",
    "HOAP3_ARM_LIMITS",
    "HOAP3_LEFT_ARM_LIMITS",
    "HOAP3_ARM_EFFORT_LIMIT",
    "HOAP3_NOMINAL_POSITIONS",
    "HOAP3_STIFFNESS",
    "add_hoap3",
    "make_hoap3_arm_plant",
    "hoap3_arm_joints",
    "hoap3_arm_limits",
    "hoap3_arm_fk",
    "hoap3_arm_jacobian",
    "hoap3_chest_and_point_in_world",
    "HOAP3_MIRROR",
    "mirror_database",
    "ARM_FILE_SUFFIXES",
    "add_arm_from_file",
    "check_fully_actuated_arm",
]

PACKAGE_NAME = "drake_dmp"
"""Name of the ROS package (``models/package.xml``) that holds the model files."""

_DRAKE_XMLNS = "http://drake.mit.edu"
ET.register_namespace("drake", _DRAKE_XMLNS)

# --------------------------------------------------------------------------------------------
# Model files
# --------------------------------------------------------------------------------------------


def models_dir() -> pathlib.Path:
    """Returns the folder that holds ``package.xml`` and the robot model files (the package
    data ``drake_dmp.models``; :func:`drake_dmp.resources.models_dir`).

    Raises:
        FileNotFoundError: the installed package has no ``drake_dmp/models/package.xml``.
    """
    return resources.models_dir()


def add_package_paths(parser: Parser) -> None:
    """Adds the package ``drake_dmp`` (the models folder) to ``parser``'s package map.

    Afterwards ``package://drake_dmp/iiwa14/iiwa14.urdf`` and
    ``package://drake_dmp/hoap3/hoap3.urdf`` resolve. Calling it again is a no-op.

    Raises:
        ValueError: the package map already maps ``drake_dmp`` to a different folder.
    """
    package_map = parser.package_map()
    path = models_dir()
    if package_map.Contains(PACKAGE_NAME):
        existing = pathlib.Path(package_map.GetPath(PACKAGE_NAME)).resolve()
        if existing != path.resolve():
            raise ValueError(
                f"package map already maps {PACKAGE_NAME!r} to {existing}, not to {path}"
            )
        return
    package_map.AddPackageXml(str(path / "package.xml"))


def _read_urdf(relative_path: str) -> ET.Element:
    return ET.parse(models_dir() / relative_path).getroot()


def _remove_links(root: ET.Element, links: set[str]) -> None:
    """Removes ``links`` from a URDF tree, with the joints, transmissions and collision filter
    memberships that refer to them."""
    present = {link.get("name") for link in root.findall("link")}
    missing = links - present
    if missing:
        raise RuntimeError(f"model has no links {sorted(missing)}; the model file changed")
    removed_joints = set()
    for joint in root.findall("joint"):
        if joint.find("parent").get("link") in links or joint.find("child").get("link") in links:
            removed_joints.add(joint.get("name"))
            root.remove(joint)
    for link in root.findall("link"):
        if link.get("name") in links:
            root.remove(link)
    for transmission in root.findall("transmission"):
        if transmission.find("joint").get("name") in removed_joints:
            root.remove(transmission)
    for group in root.findall(f"{{{_DRAKE_XMLNS}}}collision_filter_group"):
        for member in group.findall(f"{{{_DRAKE_XMLNS}}}member"):
            if member.get("link") in links:
                group.remove(member)


def _parse_urdf(plant: MultibodyPlant, root: ET.Element, *, name: str) -> ModelInstanceIndex:
    if plant.is_finalized():
        raise ValueError("plant is already finalized; add the robot before plant.Finalize()")
    if not isinstance(name, str) or not name or "::" in name:
        raise ValueError(f"name must be a non-empty string without '::', got {name!r}")
    root.set("name", name)
    parser = Parser(plant)
    add_package_paths(parser)
    (instance,) = parser.AddModelsFromString(ET.tostring(root, encoding="unicode"), "urdf")
    return instance


# --------------------------------------------------------------------------------------------
# KUKA LBR iiwa 14
# --------------------------------------------------------------------------------------------

IIWA_URL = f"package://{PACKAGE_NAME}/iiwa14/iiwa14.urdf"
IIWA_NUM_JOINTS = 7
IIWA_JOINTS = tuple(f"iiwa_joint_{i}" for i in range(1, IIWA_NUM_JOINTS + 1))
"""Joint names in order; joint i joins ``iiwa_link_{i-1}`` to ``iiwa_link_i``."""
IIWA_BASE_FRAME = "iiwa_link_0"
IIWA_EE_FRAME = "iiwa_link_ee"
"""Tool flange on ``iiwa_link_7`` (xyz 0 0 0.045, rpy 0 -pi/2 0); its +x is the tool axis."""
IIWA_GRASP_FRAME = "grasp_frame"
"""Grasp point between the fingers, 0.10 m beyond the flange along the tool axis, oriented
like :data:`IIWA_EE_FRAME` (+x = approach direction). Only present with the gripper."""
IIWA_GRIPPER_LINKS = (
    "gripper_palm",
    "gripper_left_finger",
    "gripper_right_finger",
    "grasp_frame",
)
"""Bodies of the rigid gripper (palm 0.10 kg, two fingers 0.02 kg each; total 0.14 kg)."""
_IIWA_FILE = "iiwa14/iiwa14.urdf"

#: Nominal iiwa configuration for the gains: the arm bent forward over a table.
IIWA_NOMINAL_POSITIONS = (0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0)
#: HIGH (reaching) joint stiffness of the iiwa, N m/rad.
IIWA_STIFFNESS_HIGH = (800.0, 800.0, 600.0, 600.0, 250.0, 150.0, 50.0)
#: LOW (compliant) joint stiffness, 10x lower.
IIWA_STIFFNESS_LOW = (80.0, 80.0, 60.0, 60.0, 25.0, 15.0, 5.0)
#: Damping from ``impedance_damping(iiwa, stiffness=..., damping_ratio=1,
#: q_nominal=IIWA_NOMINAL_POSITIONS, q_stability=[zeros], time_step=0.001)``, rounded down
#: (:func:`drake_dmp.systems.control.impedance_damping`).
IIWA_DAMPING_HIGH = (29.0, 109.0, 10.0, 44.0, 3.8, 3.1, 0.44)
IIWA_DAMPING_LOW = (29.0, 34.0, 10.0, 14.0, 1.3, 1.0, 0.14)
#: External-torque observer gain for the iiwa, 1/s (time constant 20 ms).
IIWA_OBSERVER_GAIN = 50.0


def iiwa_two_side_mpgs(kin, *, goals) -> list:
    """A small two-MPG database of the iiwa (the one of tests/test_switching_builder.py, tests/test_lcm.py and
    bench/bench_lcm.py): per side (0 right, joint 1 negative; 1 left) 12 minimum-jerk joint reaches (1.5 s, 151
    samples) from starts around :data:`IIWA_NOMINAL_POSITIONS` (joint 1 at -+0.05, 0.15, 0.25 rad, joints 2 and
    4 at +-0.1 rad) to ``goals[side]`` (7 joint positions each), the query the grasp point ``kin.fk`` (a
    ``SerialChainKinematics``) of the start; each MPG 6 basis functions, GPR length scales 0.15, sigma_f 1,
    sigma_n 0.01. Returns [MPG right, MPG left]."""
    if len(goals) != 2:
        raise ValueError(f"iiwa_two_side_mpgs: goals must be two joint goals (right, left), got {len(goals)}")
    nominal = np.array(IIWA_NOMINAL_POSITIONS)
    t = np.linspace(0.0, 1.5, 151)
    mpgs = []
    for side, sign in ((0, -1.0), (1, 1.0)):
        examples = []
        for j1 in (0.05, 0.15, 0.25):
            for d2 in (-0.1, 0.1):
                for d4 in (-0.1, 0.1):
                    q0 = nominal + [sign * j1, d2, 0, d4, 0, 0, 0]
                    y, yd, ydd = minimum_jerk(q0, goals[side], duration=1.5, t=t)
                    examples.append(Example(query=kin.fk(q0), t=t, y=y, yd=yd, ydd=ydd))
        mpgs.append(MPG.fit(TrajectoryDatabase(examples), n_basis=6, hyperparams=GprHyperparams(
            length_scales=np.full(3, 0.15), sigma_f=1.0, sigma_n=0.01)))
    return mpgs


def add_iiwa(
    plant: MultibodyPlant,
    *,
    weld_to_world: bool = True,
    X_WBase: RigidTransform | None = None,
    with_gripper: bool = True,
    name: str = "iiwa",
) -> ModelInstanceIndex:
    """Adds a KUKA LBR iiwa 14 to ``plant`` (not yet finalized) and returns its model instance.

    The arm has 7 revolute joints :data:`IIWA_JOINTS`, each with an actuator, joint damping
    0.5 N m s/rad and the position, velocity and effort limits of the KUKA data sheet. Its 8
    links weigh 30.61 kg; the optional gripper adds 0.14 kg (:data:`IIWA_GRIPPER_LINKS`).

    Args:
        plant: the plant to add to. Geometry is registered if the plant has a SceneGraph.
        weld_to_world: weld ``iiwa_link_0`` to the world at ``X_WBase``; otherwise the base is
            left free (a floating body).
        X_WBase: pose of ``iiwa_link_0`` in world (identity if None). Only with
            ``weld_to_world``.
        with_gripper: include the palm, the two fingers and :data:`IIWA_GRASP_FRAME`.
        name: model instance name.

    Raises:
        ValueError: finalized plant, bad ``X_WBase`` or ``name``.
    """
    if X_WBase is not None:
        if not weld_to_world:
            raise ValueError("X_WBase is only used with weld_to_world=True")
        if not isinstance(X_WBase, RigidTransform):
            raise ValueError(f"X_WBase must be a RigidTransform, got {type(X_WBase).__name__}")
    root = _read_urdf(_IIWA_FILE)
    if not with_gripper:
        _remove_links(root, set(IIWA_GRIPPER_LINKS))
    instance = _parse_urdf(plant, root, name=name)
    if weld_to_world:
        plant.WeldFrames(
            plant.world_frame(),
            plant.GetFrameByName(IIWA_BASE_FRAME, instance),
            X_WBase if X_WBase is not None else RigidTransform(),
        )
    return instance


#: The actuated parallel gripper (``models/iiwa14/gripper.urdf``): a palm and two prismatic fingers.
IIWA_GRIPPER_URL = f"package://{PACKAGE_NAME}/iiwa14/gripper.urdf"
_IIWA_GRIPPER_FILE = "iiwa14/gripper.urdf"
IIWA_PALM_LINK = "gripper_palm"
#: Finger bodies and joints in the order of Drake's Schunk WSG controllers (q0, q1): width = q1 - q0.
IIWA_FINGER_LINKS = ("gripper_left_finger", "gripper_right_finger")
IIWA_FINGER_JOINTS = ("gripper_left_finger_joint", "gripper_right_finger_joint")
#: Pose of the palm frame in ``iiwa_link_7``: 0.06 m along its z (the approach axis), no rotation.
IIWA_GRIPPER_MOUNT_XYZ = (0.0, 0.0, 0.06)
#: The widest the finger joints allow (m; each finger travels 0.055 m).
IIWA_GRIPPER_MAX_WIDTH = 0.11


def add_iiwa_gripper(plant: MultibodyPlant, *, arm_instance: ModelInstanceIndex,
                     name: str = "gripper") -> ModelInstanceIndex:
    """Adds the actuated gripper of ``models/iiwa14/gripper.urdf`` to ``plant`` (not finalized),
    its palm welded to ``iiwa_link_7`` of ``arm_instance`` (an iiwa added with
    ``add_iiwa(with_gripper=False)``) at :data:`IIWA_GRIPPER_MOUNT_XYZ`; returns its model instance.

    The instance has the two prismatic finger joints :data:`IIWA_FINGER_JOINTS` (q0 <= 0 <= q1,
    width between the pads q1 - q0, Drake's Schunk WSG convention), one actuator each, and the
    frame :data:`IIWA_GRASP_FRAME` midway between the pads, where ``add_iiwa``'s rigid gripper has
    it. Palm 0.10 kg, fingers 0.02 kg each: the masses of the rigid gripper.

    Raises:
        ValueError: finalized plant, bad ``name``, or ``arm_instance`` without ``iiwa_link_7`` or
            with a gripper already (``grasp_frame``).
    """
    if plant.is_finalized():
        raise ValueError("add_iiwa_gripper: the plant is already finalized")
    if not plant.HasBodyNamed("iiwa_link_7", arm_instance):
        raise ValueError("add_iiwa_gripper: arm_instance has no body iiwa_link_7")
    if plant.HasFrameNamed(IIWA_GRASP_FRAME, arm_instance):
        raise ValueError("add_iiwa_gripper: the arm has a gripper already; add it with add_iiwa(with_gripper=False)")
    instance = _parse_urdf(plant, _read_urdf(_IIWA_GRIPPER_FILE), name=name)
    plant.WeldFrames(plant.GetFrameByName("iiwa_link_7", arm_instance),
                     plant.GetFrameByName(IIWA_PALM_LINK, instance), RigidTransform(list(IIWA_GRIPPER_MOUNT_XYZ)))
    return instance


def make_iiwa_control_plant(*, time_step: float = 0.001, link_mass_factors=None,
                            gripper_mass_factor: float = 1.0, name: str = "iiwa") -> MultibodyPlant:
    """The control model of the iiwa: a finalized plant (no SceneGraph) of the arm with the rigid
    gripper of ``add_iiwa`` (the actuated gripper lumped at a fixed opening, so the 7-joint
    kinematics, :data:`IIWA_GRASP_FRAME` included, are those of ``add_iiwa``), welded at the origin.

    Args:
        time_step: the plant's time step (it is never stepped; the builders read it as the loop's).
        link_mass_factors: None, or 7 factors > 0 for ``iiwa_link_1`` .. ``iiwa_link_7``: each link's
            mass and rotational inertia are multiplied by its factor (a density error; centres of
            mass unchanged). ``iiwa_link_0`` is welded, its mass never matters.
        gripper_mass_factor: the same for the palm and fingers together; 0 leaves them massless
            (a controller that does not know the gripper's mass).

    Raises:
        ValueError: factors of the wrong length, not finite or not > 0 (>= 0 for the gripper).
    """
    factors = np.ones(IIWA_NUM_JOINTS) if link_mass_factors is None else np.asarray(link_mass_factors, float)
    if factors.shape != (IIWA_NUM_JOINTS,) or not np.all(np.isfinite(factors)) or np.any(factors <= 0):
        raise ValueError(f"make_iiwa_control_plant: link_mass_factors must be {IIWA_NUM_JOINTS} finite numbers > 0 "
                         f"(iiwa_link_1 .. iiwa_link_7), got {link_mass_factors!r}")
    if not (np.isfinite(gripper_mass_factor) and gripper_mass_factor >= 0):
        raise ValueError(f"make_iiwa_control_plant: gripper_mass_factor must be finite and >= 0, "
                         f"got {gripper_mass_factor!r}")
    if not (np.isfinite(time_step) and time_step >= 0):
        raise ValueError(f"make_iiwa_control_plant: time_step must be finite and >= 0, got {time_step!r}")
    root = _read_urdf(_IIWA_FILE)
    scale = {f"iiwa_link_{i + 1}": float(f) for i, f in enumerate(factors)}
    scale.update({link: float(gripper_mass_factor) for link in IIWA_GRIPPER_LINKS})
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None or link.get("name") not in scale:
            continue
        f = scale[link.get("name")]
        mass = inertial.find("mass")
        mass.set("value", repr(f * float(mass.get("value"))))
        inertia = inertial.find("inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            inertia.set(key, repr(f * float(inertia.get(key))))
    plant = MultibodyPlant(time_step)
    instance = _parse_urdf(plant, root, name=name)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(IIWA_BASE_FRAME, instance))
    plant.Finalize()
    return plant


# --------------------------------------------------------------------------------------------
# HOAP-3
# --------------------------------------------------------------------------------------------

HOAP3_URL = f"package://{PACKAGE_NAME}/hoap3/hoap3.urdf"
HOAP3_ARM_LINK1 = 0.111
"""Chest centre to shoulder, sideways (m)."""
HOAP3_ARM_LINK2 = 0.111
"""Shoulder to elbow (m)."""
HOAP3_ARM_LINK3 = 0.171
"""Elbow to hand (m)."""
HOAP3_WAIST_HEIGHT = 0.30
"""Height of the waist (body ``base``) above the floor, chosen so that the feet touch z = 0."""
HOAP3_P_WAIST_CHEST = (0.035, 0.0, 0.125)
"""Position of the chest frame in the waist frame (m), from the manual."""

HOAP3_BASE_JOINTS = ("hoap3_base_x", "hoap3_base_y", "hoap3_base_yaw")
HOAP3_RIGHT_ARM_JOINTS = ("r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_torsion", "r_elbow")
HOAP3_LEFT_ARM_JOINTS = ("l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_torsion", "l_elbow")
HOAP3_BASE_FRAME = "base"
"""The waist body, moved by :data:`HOAP3_BASE_JOINTS`."""
HOAP3_CHEST_FRAME = "chest"
"""The CHEST frame of the DH table: x forward, y left, z up; shoulders on its y axis."""
HOAP3_RIGHT_HAND_FRAME = "right_hand"
"""Hand point, ARM_LINK3 from the elbow along the forearm; orientation of DH frame 4."""
HOAP3_LEFT_HAND_FRAME = "left_hand"

HOAP3_ARM_LIMITS = np.deg2rad([[-91.0, 151.0], [-96.0, 1.0], [-91.0, 91.0], [-115.0, 1.0]])
"""Right-arm joint ranges (rad), shape (4, 2): rows pitch, roll, torsion, elbow; [lower, upper]."""
HOAP3_LEFT_ARM_LIMITS = -HOAP3_ARM_LIMITS[:, ::-1]
"""Left-arm joint ranges (rad), shape (4, 2): the right ranges negated and swapped."""
HOAP3_ARM_LIMITS.setflags(write=False)
HOAP3_LEFT_ARM_LIMITS.setflags(write=False)
HOAP3_ARM_EFFORT_LIMIT = 3.0
"""Peak joint torque of the arm servos (N m)."""

_HOAP3_FILE = "hoap3/hoap3.urdf"
_HOAP3_SIDES = ("right", "left")


def _check_side(side: str) -> None:
    if side not in _HOAP3_SIDES:
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")


def hoap3_arm_joints(side: str = "right") -> tuple[str, ...]:
    """Returns the four joint names of one arm: pitch, roll, torsion, elbow."""
    _check_side(side)
    return HOAP3_RIGHT_ARM_JOINTS if side == "right" else HOAP3_LEFT_ARM_JOINTS


def hoap3_arm_limits(side: str = "right") -> np.ndarray:
    """Returns the joint ranges of one arm (rad), shape (4, 2) [lower, upper]."""
    _check_side(side)
    return HOAP3_ARM_LIMITS if side == "right" else HOAP3_LEFT_ARM_LIMITS


#: Right-arm configuration for the HOAP-3 gains (inside the joint limits): the arm lowered
#: forward, slightly abducted, elbow bent. The left arm uses it negated.
HOAP3_NOMINAL_POSITIONS = (0.3, -0.3, 0.0, -0.8)
#: HOAP-3 arm joint stiffness, N m/rad (pitch, roll, torsion, elbow): 0.1 rad of error asks
#: 2 N m of the 3 N m servos on the shoulder.
HOAP3_STIFFNESS = (20.0, 20.0, 8.0, 10.0)


def add_hoap3(plant: MultibodyPlant, *, name: str = "hoap3") -> ModelInstanceIndex:
    """Adds the HOAP-3-like humanoid to ``plant`` (not yet finalized); returns its instance.

    The model is attached to the world through the base joints :data:`HOAP3_BASE_JOINTS`
    (prismatic x, prismatic y, revolute yaw at the waist); the chest is fixed on the waist and
    carries two arms (:data:`HOAP3_RIGHT_ARM_JOINTS`, :data:`HOAP3_LEFT_ARM_JOINTS`). All 11
    joints are actuated: arms with a 3 N m effort limit, the base with large limits so that a
    walking pattern can drive it by position control. Total mass 8.0 kg.

    Args:
        plant: the plant to add to. Geometry is registered if the plant has a SceneGraph.
        name: model instance name (use different names to add several robots).

    Raises:
        ValueError: finalized plant or bad ``name``.
    """
    return _parse_urdf(plant, _read_urdf(_HOAP3_FILE), name=name)


def add_hoap3_arm(plant: MultibodyPlant, *, side: str = "right", name: str = "hoap3") -> ModelInstanceIndex:
    """Adds the chest, welded to the plant's world, with one HOAP-3 arm (no base, no other arm).

    The world frame of ``plant`` becomes the CHEST frame. The model instance has 4 positions,
    4 velocities and 4 actuators in the order of :func:`hoap3_arm_joints`.
    """
    _check_side(side)
    other = "l" if side == "right" else "r"
    root = _read_urdf(_HOAP3_FILE)
    drop = {"base_x_link", "base_y_link", HOAP3_BASE_FRAME}
    links = [link.get("name") for link in root.findall("link")]
    drop |= {link for link in links if link.startswith(f"{other}_")}
    drop.add(HOAP3_LEFT_HAND_FRAME if side == "right" else HOAP3_RIGHT_HAND_FRAME)
    _remove_links(root, drop)
    instance = _parse_urdf(plant, root, name=name)
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName(HOAP3_CHEST_FRAME, instance), RigidTransform()
    )
    return instance


def make_hoap3_arm_plant(*, side: str = "right", time_step: float = 0.0) -> MultibodyPlant:
    """Returns a finalized plant that holds only the chest (welded) and one HOAP-3 arm.

    Meant for controllers that need a model of the arm alone (e.g.
    ``JointStiffnessController``) and for fast tests. The world frame of this plant IS the
    CHEST frame, the model instance is named ``"hoap3"`` and the plant has 4 positions, 4
    velocities and 4 actuators in the order of :func:`hoap3_arm_joints`. No SceneGraph.

    Raises:
        ValueError: bad ``side`` or negative ``time_step``.
    """
    _check_side(side)
    if not np.isfinite(time_step) or time_step < 0:
        raise ValueError(f"time_step must be finite and >= 0, got {time_step!r}")
    plant = MultibodyPlant(time_step)
    add_hoap3_arm(plant, side=side)
    plant.Finalize()
    return plant


# --------------------------------------------------------------------------------------------
# HOAP-3 arm kinematics (numpy; the source of truth)
# --------------------------------------------------------------------------------------------


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[0:2, 0:2] = [[c, -s], [s, c]]
    return T


def _trans_z(d: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = d
    return T


_HALF_PI = 0.5 * np.pi
# Fixed part of each row of the right arm's DH chain, F_i = RotX(alpha_{i-1}) TransZ(d_i)
# RotZ(offset_i) (a = 0 everywhere; TransZ commutes with RotZ), so that
# T_{i-1,i}(theta_i) = F_i RotZ(theta_i). The arm base row (theta = 0) is folded into F_1.
_RIGHT_ARM_FIXED = np.stack(
    [
        _rot_x(-_HALF_PI) @ _trans_z(-HOAP3_ARM_LINK1),
        _rot_x(_HALF_PI) @ _rot_z(_HALF_PI),
        _rot_x(_HALF_PI) @ _trans_z(HOAP3_ARM_LINK2) @ _rot_z(_HALF_PI),
        _rot_x(_HALF_PI),
    ]
)
_P_4H = np.array([0.0, HOAP3_ARM_LINK3, 0.0])  # hand in DH frame 4: along +y_4, the forearm
_MIRROR = np.array([1.0, -1.0, 1.0])  # M = diag(1, -1, 1), reflection across the C x-z plane


def _check_theta(theta) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    if theta.ndim == 0 or theta.shape[-1] != 4:
        raise ValueError(
            f"theta must have shape (..., 4) (pitch, roll, torsion, elbow), got {theta.shape}"
        )
    if not np.all(np.isfinite(theta)):
        raise ValueError("theta must be finite")
    return theta


def _right_arm_frames(theta: np.ndarray) -> np.ndarray:
    """Poses X_C1 .. X_C4 of the DH frames in CHEST, shape (..., 4, 4, 4)."""
    c, s = np.cos(theta), np.sin(theta)
    joint = np.zeros(theta.shape + (4, 4))
    joint[..., 0, 0] = c
    joint[..., 0, 1] = -s
    joint[..., 1, 0] = s
    joint[..., 1, 1] = c
    joint[..., 2, 2] = 1.0
    joint[..., 3, 3] = 1.0
    frames = np.empty_like(joint)
    X = np.broadcast_to(np.eye(4), theta.shape[:-1] + (4, 4))
    for i in range(4):
        X = X @ _RIGHT_ARM_FIXED[i] @ joint[..., i, :, :]
        frames[..., i, :, :] = X
    return frames


def _right_arm_fk(theta: np.ndarray) -> np.ndarray:
    X_C4 = _right_arm_frames(theta)[..., 3, :, :]
    return X_C4[..., :3, :3] @ _P_4H + X_C4[..., :3, 3]


def _right_arm_jacobian(theta: np.ndarray) -> np.ndarray:
    frames = _right_arm_frames(theta)
    X_C4 = frames[..., 3, :, :]
    p_CH = X_C4[..., :3, :3] @ _P_4H + X_C4[..., :3, 3]
    axes = frames[..., :3, 2]  # (..., 4, 3): z axis of each joint frame
    origins = frames[..., :3, 3]  # (..., 4, 3)
    columns = np.cross(axes, p_CH[..., None, :] - origins)  # (..., 4, 3)
    return np.swapaxes(columns, -1, -2)


def hoap3_arm_fk(theta, *, side: str = "right") -> np.ndarray:
    """Position of the hand in the CHEST frame, ``p_CH``, from the modified DH table.

    Args:
        theta: joint angles (rad), shape (..., 4): shoulder pitch, shoulder roll, shoulder
            torsion, elbow (the order of :func:`hoap3_arm_joints`). Any leading batch shape.
        side: ``"right"`` or ``"left"``; the left arm is the mirror image of the right one,
            ``hoap3_arm_fk(-theta, side="left") == M @ hoap3_arm_fk(theta)``, M = diag(1,-1,1).

    Returns:
        p_CH (m), shape (..., 3). At theta = 0 the right hand is at (0.282, -0.111, 0).

    Raises:
        ValueError: bad shape, non-finite angles or bad ``side``.

    Joint limits are not enforced here; see :func:`hoap3_arm_limits`.
    """
    _check_side(side)
    theta = _check_theta(theta)
    if side == "right":
        return _right_arm_fk(theta)
    return _MIRROR * _right_arm_fk(-theta)


def hoap3_arm_jacobian(theta, *, side: str = "right") -> np.ndarray:
    """Translational Jacobian ``d p_CH / d theta`` of the hand in the CHEST frame.

    Exact (geometric: column i is ``z_i x (p_CH - o_i)`` for the axis z_i and origin o_i of
    joint i, expressed in CHEST).

    Args:
        theta: joint angles (rad), shape (..., 4), as in :func:`hoap3_arm_fk`.
        side: ``"right"`` or ``"left"``.

    Returns:
        J (m/rad), shape (..., 3, 4), such that ``d p_CH = J @ d theta``.

    Raises:
        ValueError: bad shape, non-finite angles or bad ``side``.
    """
    _check_side(side)
    theta = _check_theta(theta)
    if side == "right":
        return _right_arm_jacobian(theta)
    # p_L(theta) = M p_R(-theta)  =>  J_L(theta) = -M J_R(-theta).
    return -_MIRROR[:, None] * _right_arm_jacobian(-theta)


def hoap3_chest_and_point_in_world(q_base, p_C) -> tuple[np.ndarray, np.ndarray]:
    """The chest origin p_WC (n, 3) and the points p_C (n, 3) of the CHEST frame in world (m),
    from the planar base joints (x m, y m, yaw rad) = ``q_base[:, :3]`` (:data:`HOAP3_BASE_JOINTS`;
    extra columns, e.g. the arms', are ignored): the waist at (x, y, :data:`HOAP3_WAIST_HEIGHT`)
    turned by yaw about z, the chest at :data:`HOAP3_P_WAIST_CHEST` in it (e.g. the hand's
    :func:`hoap3_arm_fk` along a walk)."""
    q_base, p_C = np.asarray(q_base, dtype=float), np.asarray(p_C, dtype=float)
    if q_base.ndim != 2 or q_base.shape[1] < 3 or p_C.shape != (q_base.shape[0], 3):
        raise ValueError(f"hoap3_chest_and_point_in_world: q_base must be (n, >= 3) and p_C (n, 3), got "
                         f"{q_base.shape} and {p_C.shape}")
    x, y, yaw = q_base[:, 0], q_base[:, 1], q_base[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    w = np.asarray(HOAP3_P_WAIST_CHEST)
    chest = np.column_stack([x + c * w[0] - s * w[1], y + s * w[0] + c * w[1],
                             np.full_like(x, HOAP3_WAIST_HEIGHT + w[2])])
    return chest, chest + np.column_stack([c * p_C[:, 0] - s * p_C[:, 1], s * p_C[:, 0] + c * p_C[:, 1], p_C[:, 2]])


# ---------------------------------------------------------------------------------------------
# The other arm's database (Sec. 3.2: "the right arm's database for the left arm").

#: M = diag(1, -1, 1) as a vector: the reflection across the x-z plane of the HOAP-3 CHEST frame,
#: which maps the right arm's workspace onto the left arm's (``p_left(-theta) = M p_right(theta)``).
HOAP3_MIRROR = _MIRROR.copy()
HOAP3_MIRROR.setflags(write=False)


def mirror_database(db, *, query_reflection=HOAP3_MIRROR, joint_signs=-1.0):
    """The database of the mirror-image arm: every example's query multiplied component-wise by
    ``query_reflection`` and its joint trajectories y (and yd, ydd when present) by
    ``joint_signs``; times and labels unchanged.

    With the defaults this is the HOAP-3 right arm -> left arm transform of Sec. 3.2 (the paper:
    "changing the signs of all joints"): the left arm is the right arm reflected across the CHEST
    x-z plane, ``hoap3_arm_fk(-theta, side="left") = M hoap3_arm_fk(theta)`` with
    M = :data:`HOAP3_MIRROR`, so the demonstration reaching p with the right arm, negated, reaches
    M p with the left arm, and its query (a point in the CHEST frame) becomes M q. Applying it
    twice gives the database back.

    Args:
        db: a :class:`~drake_dmp.database.TrajectoryDatabase`.
        query_reflection: one factor per query component (usually +-1).
        joint_signs: a scalar or one factor per joint (e.g. the iiwa's alternating signs).

    Raises:
        ValueError: factors of the wrong length or not finite.
    """
    if not isinstance(db, TrajectoryDatabase):
        raise TypeError(f"mirror_database: db must be a TrajectoryDatabase, got {type(db).__name__}")
    reflection = np.asarray(query_reflection, dtype=float).reshape(-1)
    if reflection.shape != (db.query_dim,) or not np.all(np.isfinite(reflection)):
        raise ValueError(f"mirror_database: query_reflection must be {db.query_dim} finite numbers (one per "
                         f"query component), got {query_reflection!r}")
    signs = np.asarray(joint_signs, dtype=float)
    if signs.ndim > 1 or (signs.ndim == 1 and signs.shape != (db.dof,)) or not np.all(np.isfinite(signs)):
        raise ValueError(f"mirror_database: joint_signs must be a finite number or {db.dof} of them (one per "
                         f"joint), got {joint_signs!r}")

    def flip(a):
        return None if a is None else signs * a

    return TrajectoryDatabase([Example(query=reflection * ex.query, t=ex.t, y=signs * ex.y, yd=flip(ex.yd),
                                       ydd=flip(ex.ydd), label=ex.label) for ex in db])


# ---------------------------------------------------------------------------------------------
# The user's own arm (a URDF or SDF file).

#: File suffixes :func:`add_arm_from_file` reads.
ARM_FILE_SUFFIXES = (".urdf", ".sdf")


def add_arm_from_file(plant: MultibodyPlant, path, *, X_WRoot: RigidTransform | None = None) -> ModelInstanceIndex:
    """Adds the arm model in the URDF or SDF file ``path`` to ``plant`` (not yet finalized),
    welded to the world at its root body, and returns its model instance.

    The root body is the one body of the model that is no joint's child; if the file already
    welds it to the world (a joint with parent ``world``), nothing is added. ``X_WRoot`` is the
    pose of the root body in world (identity if None). ``package://drake_dmp/...`` URLs inside
    the file resolve to our models. After ``plant.Finalize()`` call
    :func:`check_fully_actuated_arm`: the impedance controller and the observers need q̇ = v and
    one actuator per joint.

    Raises:
        FileNotFoundError: no such file.
        ValueError: another suffix than :data:`ARM_FILE_SUFFIXES`, a finalized plant, a file
            with more than one model or more than one root body, or a parser error (the
            parser's message, naming the file).
    """
    path = pathlib.Path(path)
    if path.suffix.lower() not in ARM_FILE_SUFFIXES:
        raise ValueError(f"add_arm_from_file: {path} must be a {' or '.join(ARM_FILE_SUFFIXES)} file")
    if not path.is_file():
        raise FileNotFoundError(f"add_arm_from_file: no such model file: {path}")
    if plant.is_finalized():
        raise ValueError("add_arm_from_file: the plant is already finalized")
    parser = Parser(plant)
    add_package_paths(parser)
    try:
        instances = parser.AddModels(str(path))
    except RuntimeError as err:
        raise ValueError(f"add_arm_from_file: {path}: {err}") from None
    if len(instances) != 1:
        raise ValueError(f"add_arm_from_file: {path} holds {len(instances)} models; an arm file holds one")
    instance = instances[0]
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    roots = [b for b in bodies if b.index() not in children]
    if len(roots) > 1:
        raise ValueError(f"add_arm_from_file: {path} has {len(roots)} root bodies "
                         f"({', '.join(b.name() for b in roots)}); an arm is one kinematic chain")
    if roots:
        X = RigidTransform() if X_WRoot is None else X_WRoot
        plant.WeldFrames(plant.world_frame(), roots[0].body_frame(), X)
    elif X_WRoot is not None:
        raise ValueError(f"add_arm_from_file: {path} welds its root to the world already; X_WRoot is not used")
    return instance


def check_fully_actuated_arm(plant: MultibodyPlant, *, where: str = "arm") -> None:
    """Raises ValueError (naming ``where``) unless the finalized ``plant`` is a fixed-base arm
    with q̇ = v (nq = nv, no floating or ball joints) and exactly one actuator per velocity."""
    if not plant.is_finalized():
        raise ValueError(f"{where}: the plant must be finalized")
    nq, nv, nu = plant.num_positions(), plant.num_velocities(), plant.num_actuated_dofs()
    if nv == 0:
        raise ValueError(f"{where}: the model has no joints")
    if nq != nv:
        raise ValueError(f"{where}: nq = {nq} but nv = {nv}: a floating base or a ball joint; weld the "
                         "base and use revolute or prismatic joints")
    if nu != nv:
        raise ValueError(f"{where}: {nu} actuators for {nv} joints; every joint needs a transmission/"
                         "actuator (fully actuated)")
