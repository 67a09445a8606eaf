"""Checks of the plants and robot names the systems and builders take, shared by
:mod:`~drake_dmp.systems.control`, :mod:`~drake_dmp.systems.impedance`,
:mod:`~drake_dmp.systems.gains` and the builders (not public API)."""

import os
import pathlib

import numpy as np

from drake_dmp import robots

__all__ = ["ROBOTS", "actuation_permutation", "check_robot", "effort_limits", "hoap3_side", "is_model_file"]

#: Robots the builders know by name (besides a model file of your own).
ROBOTS = ("iiwa", "hoap3_right_arm", "hoap3_left_arm")


def is_model_file(robot) -> bool:
    """True if ``robot`` names a URDF/SDF file (a path, or a string with a model suffix), not a known robot."""
    return isinstance(robot, os.PathLike) or (
        isinstance(robot, str) and robot not in ROBOTS
        and pathlib.Path(robot).suffix.lower() in robots.ARM_FILE_SUFFIXES)


def check_robot(robot) -> None:
    """ValueError unless ``robot`` is one of :data:`ROBOTS` or a model file."""
    if is_model_file(robot):
        return
    if not isinstance(robot, str) or robot not in ROBOTS:
        raise ValueError(f"robot must be one of {ROBOTS} or the path of a URDF/SDF file of your own arm, "
                         f"got {robot!r}")


def hoap3_side(robot: str) -> str:
    """The side, "right" or "left", of a HOAP-3 arm named in :data:`ROBOTS`."""
    return "right" if robot == "hoap3_right_arm" else "left"


def actuation_permutation(plant, who):
    """Checks that ``plant`` is a finalized, fully actuated plant with q̇ = v and returns B.

    B (nv x nu, from ``plant.MakeActuationMatrix()``) must be a permutation matrix: every
    velocity is driven by exactly one single-input actuator. With Drake's joint actuators B is
    the identity when the actuators are declared in joint order (the iiwa URDF); a permutation
    is accepted so that a model whose actuators are declared in another order still works.
    """
    if not plant.is_finalized():
        raise ValueError(f"{who}: the plant must be finalized")
    nq, nv, nu = plant.num_positions(), plant.num_velocities(), plant.num_actuated_dofs()
    if nq != nv:
        raise ValueError(
            f"{who}: needs q̇ = v (num_positions {nq} != num_velocities {nv}); "
            "floating bases and ball joints are not supported")
    if nu != nv:
        raise ValueError(
            f"{who}: needs a fully actuated plant (num_actuated_dofs {nu} != "
            f"num_velocities {nv})")
    B = np.asarray(plant.MakeActuationMatrix())
    is_permutation = (
        np.all((B == 0.0) | (B == 1.0))
        and np.all(B.sum(axis=0) == 1.0)
        and np.all(B.sum(axis=1) == 1.0))
    if not is_permutation:
        raise ValueError(
            f"{who}: the actuation matrix B must be a permutation (one actuator per "
            f"velocity), got\n{B}")
    return B



def effort_limits(plant):
    """Effort limit of every actuation input, in the order of the plant's actuation port."""
    limits = np.full(plant.num_actuated_dofs(), np.inf)
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        start = actuator.input_start()
        limits[start:start + actuator.num_inputs()] = actuator.effort_limit()
    return limits
