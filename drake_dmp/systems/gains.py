"""Joint impedance gains of the arms the builders know, and the documented rule for an arm
loaded from the user's own URDF/SDF file."""

import dataclasses

import numpy as np

from drake_dmp import robots
from drake_dmp.robots import (HOAP3_NOMINAL_POSITIONS, HOAP3_STIFFNESS, IIWA_DAMPING_HIGH, IIWA_DAMPING_LOW,
                              IIWA_STIFFNESS_HIGH, IIWA_STIFFNESS_LOW)
from drake_dmp.systems._plant_checks import ROBOTS, check_robot, effort_limits, hoap3_side, is_model_file
from drake_dmp.systems.control import StiffnessSwitcherConfig, impedance_damping

__all__ = ["JointGains", "ROBOTS", "USER_ARM_NATURAL_FREQUENCY", "USER_ARM_SATURATION_ERROR", "default_iiwa_switcher_config",
           "default_joint_gains", "user_arm_gains"]


@dataclasses.dataclass
class JointGains:
    """Constant joint impedance gains: stiffness (N m/rad) and damping (N m s/rad), one per
    joint. Empty lists mean the robot's defaults (:func:`default_joint_gains`)."""

    stiffness: list[float] = dataclasses.field(default_factory=list)
    damping: list[float] = dataclasses.field(default_factory=list)


#: The default-gain rule of a user's arm (:func:`user_arm_gains`): natural frequency, Hz ...
USER_ARM_NATURAL_FREQUENCY = 4.0
#: ... and the joint error, rad, at which the stiffness alone asks for the effort limit.
USER_ARM_SATURATION_ERROR = 0.2


def user_arm_gains(plant, *, q_nominal=None) -> JointGains:
    """The default reaching gains of an arm loaded from a file (the documented rule).

    Stiffness: each joint, with the others held, gets the natural frequency
    f = :data:`USER_ARM_NATURAL_FREQUENCY` (4 Hz) at ``q_nominal`` (default: zeros):
    K_i = M_ii(q_nominal) (2 pi f)^2, capped at effort_limit_i / :data:`USER_ARM_SATURATION_ERROR`
    so that a 0.2 rad error alone never asks for more than the joint's effort limit (joints
    without a finite limit are not capped). Damping: the critical damping of
    :func:`~drake_dmp.systems.control.impedance_damping` at ``q_nominal``, capped for the
    plant's time step. On our iiwa the rule gives 4 Hz in the stiffness the paper's HIGH mode
    approaches (tests/test_builders.py compares).
    """
    robots.check_fully_actuated_arm(plant, where="user_arm_gains")
    context = plant.CreateDefaultContext()
    q_nominal = np.zeros(plant.num_positions()) if q_nominal is None else np.asarray(q_nominal, dtype=float)
    plant.SetPositions(context, q_nominal)
    inertia = np.diag(plant.CalcMassMatrix(context))
    stiffness = inertia * (2.0 * np.pi * USER_ARM_NATURAL_FREQUENCY) ** 2
    limits = effort_limits(plant)
    stiffness = np.where(np.isfinite(limits), np.minimum(stiffness, limits / USER_ARM_SATURATION_ERROR), stiffness)
    damping = impedance_damping(plant, stiffness=stiffness, q_nominal=q_nominal, q_stability=[q_nominal],
                                time_step=plant.time_step() or None)
    return JointGains(stiffness=stiffness.tolist(), damping=np.asarray(damping).tolist())


def default_joint_gains(plant, *, robot) -> JointGains:
    """The reaching (HIGH) gains of ``robot`` on ``plant`` (the finalized arm plant).

    iiwa: :data:`~drake_dmp.robots.IIWA_STIFFNESS_HIGH` / ``IIWA_DAMPING_HIGH``.
    HOAP-3 arm: :data:`HOAP3_STIFFNESS` and the critical damping of
    :func:`~drake_dmp.systems.control.impedance_damping` at :data:`HOAP3_NOMINAL_POSITIONS`,
    capped for the plant's time step over the nominal and the zero configuration (the light
    upper-arm torsion, 1e-4 kg m², gets about 0.05 N m s/rad on a 1 ms plant).
    A user's arm (a model file): :func:`user_arm_gains`.
    """
    check_robot(robot)
    if is_model_file(robot):
        return user_arm_gains(plant)
    if robot == "iiwa":
        return JointGains(stiffness=list(IIWA_STIFFNESS_HIGH), damping=list(IIWA_DAMPING_HIGH))
    sign = 1.0 if hoap3_side(robot) == "right" else -1.0
    q_nominal = sign * np.asarray(HOAP3_NOMINAL_POSITIONS)
    damping = impedance_damping(
        plant, stiffness=HOAP3_STIFFNESS, q_nominal=q_nominal, q_stability=[np.zeros(4)],
        time_step=plant.time_step() or None)
    return JointGains(stiffness=list(HOAP3_STIFFNESS), damping=damping.tolist())


def default_iiwa_switcher_config():
    """The iiwa's :class:`~drake_dmp.systems.control.StiffnessSwitcherConfig` (a fresh copy):
    the HIGH / LOW gains of :mod:`drake_dmp.robots`, switch to LOW above 8 N m of ||tau_ext||, back to HIGH after
    0.2 s below 4 N m, checked every 1 ms, gains blended over 0.05 s."""
    return StiffnessSwitcherConfig(
        stiffness_high=list(IIWA_STIFFNESS_HIGH),
        stiffness_low=list(IIWA_STIFFNESS_LOW),
        damping_high=list(IIWA_DAMPING_HIGH),
        damping_low=list(IIWA_DAMPING_LOW),
        threshold_high=8.0,
        threshold_low=4.0,
        release_dwell=0.2,
        period=0.001,
        blend_time=0.05)
