"""Section 3.3 of Forte et al. (2012): on-line switching between two movement primitives of a
7-joint arm pushed by a person, on our iiwa 14 model.

The experiment, as in the paper:

* Training. 144 demonstrations of reaching for and grasping one object, 72 from its right side
  and 72 from its left, encoded as joint-space DMPs; one MPG per side whose queries are the
  Cartesian start points of the demonstrations. N by leave-one-out.
* Behaviour. The arm reaches with high joint stiffness. An observer estimates the external
  joint torques (:class:`~drake_dmp.systems.control.InverseDynamicsTorqueEstimator`, from the
  plant's last step); above a threshold the stiffness switcher goes to low stiffness and
  the arm is pushed around. While it is (mode LOW) a new movement is generalized every 0.03 s
  from the current end-effector position (the query) and the DMP is held at the measured
  configuration; when the push ends (torque below the lower threshold for the dwell time) the
  newest movement starts from the current state. The side of the end effector relative to the
  object selects the primitive: pushed across, the other side's MPG is used and the arm
  reshapes its joint configuration. The gripper closes at the end of the reach.

The diagram (:func:`build_closed_loop`)::

    PerturbationSource --------------------------------------------> plant (iiwa + gripper)
    plant.state, acceleration, net_actuation -> InverseDynamicsTorqueEstimator
                 -> StiffnessSwitcher -> VariableImpedanceController
    plant.state -> EndEffectorPoint.p_WE -> PrimitiveSelector.p_WE        (enable = mode,
                                                                 1 ms before each query)
                                         -> SwitchingGprQuerySystem.query (enable = mode,
                   PrimitiveSelector.primitive -> .primitive               every 0.03 s)
    SwitchingGprQuerySystem.dmp_params -> DmpSystem (restart = mode, y_start = measured q)
    DmpSystem.y_desired / yd_desired -> controller.q_desired / v_desired
    EndEffectorPoint.p_WE, v_WE, mode -> GraspMonitor.gripper_closed

Scene (:class:`Scene`). The object O is a vertical cylinder whose centre ``p_WO`` is the grasp
point (the iiwa's base at the world origin); its frame has the world's axes. Right = y < 0 in
O (primitive 0), left = y > 0 (primitive 1). Each side's grasp posture is solved once by
Drake's InverseKinematics: the grasp point at p_WO, the gripper's approach axis within
``approach_angle_deg`` of +y (right) / -y (left), closest to the iiwa's nominal posture
(the two come out mirror images). The pre-grasp point is ``pregrasp_distance`` back along the
approach axis.

Demonstrations (:meth:`Scene.demonstration`, seeded by (seed, side, index)). From every point
of a 4 x 6 x 3 grid per side (``region_lo`` .. ``region_hi`` in O, above and beside the
object, y mirrored) the grasp point follows a cubic Bezier curve towards the side waypoint,
arriving at the pre-grasp point along the approach axis, with a smooth random deviation
(``deviation``, zero value and slope at both ends), then the straight final approach;
minimum-jerk time scaling over the arc length, duration (offset + per_metre x length) with a
small random factor. Joint space: the position-only damped-least-squares IK of
:mod:`drake_dmp.kinematics` with the null-space posture rule towards the side's grasp
posture, warm-started from the rule's solution at the start point along the path, at
``ik_rate``; a clamped cubic spline in joint space gives the samples at ``sample_rate`` and
their exact derivatives. The rule makes one consistent solution per side: the goal of every
demonstration of a side is its grasp posture, the start configuration a smooth function of
the start point. The grasp orientation is exact at the grasp only (position IK); joint 7, which
does not move the grasp point, stays at the posture. The forward kinematics and Jacobian are
:class:`IiwaKinematics`, numpy read from the plant's joint frames.

GPR hyperparameters: estimated by marginal likelihood on (tau, y0) of each side and shared by
every DMP parameter (:func:`start_hyperparams`; as Sec. 3.1 does with (tau, g)); the
likelihood over all parameters is reported beside it in leave-one-out.

Scenarios (:data:`SCENARIOS`, each a function ``scenario_*``), single-DMP baselines
(:data:`VARIANTS`), randomized pushes (:func:`random_run`, run by :mod:`drake_dmp.batch`
across the cores), figures (analogs of the paper's Figs. 14-17) and the report section "3.3"
(:func:`run`).
"""


import math
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import (
    BasicVector,
    EventStatus,
    LeafSystem,
    ValueProducer,
)

from drake_dmp.experiments._plotting import figure as _figure
from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.kinematics import solve_position_ik, track_path_ik
from drake_dmp.minjerk import minimum_jerk

if typing.TYPE_CHECKING:  # pragma: no cover
    from drake_dmp.report import Report

SIDES = ("right", "left")
"""Primitive index 0 is the right side of the object (y < 0 in the object frame O, whose axes
are the world's: the robot's right when it faces +x), 1 the left side."""
RIGHT, LEFT = 0, 1


def _l(*values):
    return field(default_factory=lambda: list(values))


# ============================================================================================
# Kinematics of the grasp point (numpy, from the plant's joint frames)
# ============================================================================================


def _rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about the unit ``axis`` by ``angle`` (...) (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    R = np.empty(np.shape(angle) + (3, 3))
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


class IiwaKinematics:
    """Vectorized forward kinematics and translational Jacobian of a point of the iiwa (by
    default the grasp point, the origin of :data:`drake_dmp.robots.IIWA_GRASP_FRAME`), for
    :func:`drake_dmp.kinematics.solve_position_ik` / ``track_path_ik``.

    The chain is read once from a finalized plant holding the arm (welded base, seven revolute
    joints in series, as :func:`drake_dmp.robots.add_iiwa` builds it): each joint's fixed
    frames on its parent and child body and its axis, and the fixed pose of the tool frame on
    the last link. ``fk`` / ``jacobian`` then cost a few matrix products per configuration
    and agree with the plant's ``CalcPointsPositions`` / ``CalcJacobianTranslationalVelocity``
    to round-off (tests).
    """

    def __init__(self, plant, *, frame_name: str | None = None):
        from pydrake.multibody.tree import RevoluteJoint

        from drake_dmp import robots

        frame_name = robots.IIWA_GRASP_FRAME if frame_name is None else frame_name
        context = plant.CreateDefaultContext()
        joints = [plant.get_joint(i) for i in plant.GetJointIndices(plant.GetModelInstanceByName("iiwa"))
                  if isinstance(plant.get_joint(i), RevoluteJoint)]
        if len(joints) != plant.num_positions():
            raise ValueError("IiwaKinematics: expected a plant holding only a welded serial arm")
        self.dof = len(joints)
        base = joints[0].parent_body()
        self._X_WBase = base.body_frame().CalcPoseInWorld(context).GetAsMatrix4()
        self._X_PF, self._X_MC, self._axes = [], [], []
        previous = base
        for joint in joints:
            if joint.parent_body().index() != previous.index():
                raise ValueError("IiwaKinematics: the joints do not form a chain")
            self._X_PF.append(joint.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix4())
            self._X_MC.append(joint.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4())
            self._axes.append(np.asarray(joint.revolute_axis(), dtype=float))
            previous = joint.child_body()
        tool = plant.GetFrameByName(frame_name)
        X_LastT = plant.CalcRelativeTransform(context, previous.body_frame(), tool)
        self._p_LastT = X_LastT.translation().copy()
        self._tool_rotation = X_LastT.rotation().matrix().copy()
        self._z_sign = [float(a[2]) if np.allclose(a[:2], 0.0) else 0.0 for a in self._axes]
        self._cache_key, self._cache = None, None
        self.lower = plant.GetPositionLowerLimits().copy()
        self.upper = plant.GetPositionUpperLimits().copy()

    @property
    def limits(self) -> np.ndarray:
        """Joint position limits (dof, 2) [lower, upper], rad."""
        return np.column_stack([self.lower, self.upper])

    def _chain(self, q):
        q = np.asarray(q, dtype=float)
        key = (q.shape, q.tobytes())
        if self._cache_key == key:
            return self._cache
        X = np.broadcast_to(self._X_WBase, q.shape[:-1] + (4, 4)).copy()
        axes_W, origins_W = [], []
        for i in range(self.dof):
            X = X @ self._X_PF[i]  # joint frame F_i on the parent (= its mobilizer frame)
            axes_W.append(X[..., :3, :3] @ self._axes[i])
            origins_W.append(X[..., :3, 3].copy())
            sign = self._z_sign[i]
            if sign != 0.0:
                # Rotation about +-z: only the first two columns of X change.
                c, s = np.cos(q[..., i])[..., None], sign * np.sin(q[..., i])[..., None]
                x0, x1 = X[..., :, 0].copy(), X[..., :, 1]
                X[..., :, 0] = c * x0 + s * x1
                X[..., :, 1] = c * x1 - s * x0
            else:
                J = np.zeros(q.shape[:-1] + (4, 4))
                J[..., :3, :3] = _rotation_about(self._axes[i], q[..., i])
                J[..., 3, 3] = 1.0
                X = X @ J
            X = X @ self._X_MC[i]
        p = X[..., :3, :3] @ self._p_LastT + X[..., :3, 3]
        self._cache_key = key
        self._cache = (p, X, np.stack(axes_W, axis=-2), np.stack(origins_W, axis=-2))
        return self._cache

    def fk(self, q) -> np.ndarray:
        """Point position p_WT (..., 3) for joints q (..., dof)."""
        return self._chain(q)[0].copy()

    def pose(self, q) -> np.ndarray:
        """Pose X_W,last (..., 4, 4) of the last link."""
        return self._chain(q)[1].copy()

    def tool_axis(self, q, axis=(1.0, 0.0, 0.0)) -> np.ndarray:
        """A direction fixed in the last link, expressed in W (default: the tool frame's +x,
        the approach direction of :data:`~drake_dmp.robots.IIWA_GRASP_FRAME`, whose axes are
        the flange's)."""
        return self._chain(q)[1][..., :3, :3] @ self._tool_rotation @ np.asarray(axis, dtype=float)

    def jacobian(self, q) -> np.ndarray:
        """Translational Jacobian dp_WT/dq (..., 3, dof)."""
        p, _, axes, origins = self._chain(q)
        return np.swapaxes(np.cross(axes, p[..., None, :] - origins), -1, -2)


# ============================================================================================
# Configuration
# ============================================================================================


@dataclass
class RandomPushRanges:
    """The randomized pushes of the batch (uniform in each range).

    A run starts from a random point of a random side's training region (``start_inset`` inside
    it), is pushed once at the gripper by a force whose horizontal direction is uniform in the
    full circle and whose elevation is within +-``elevation_deg``, of magnitude in
    ``force_n``, lasting ``duration_s`` (ramps of ``ramp_s``), starting ``t_start_s`` after the
    start."""

    force_n: list[float] = _l(15.0, 30.0)
    duration_s: list[float] = _l(0.3, 0.8)
    t_start_s: list[float] = _l(0.2, 1.6)
    elevation_deg: float = 20.0
    ramp_s: float = 0.05
    start_inset: float = 0.03


@dataclass
class IiwaSwitchingConfig:
    """Sizes and settings of the Sec. 3.3 experiment (loads with ``yaml_load_typed``;
    ``scenarios/configs/iiwa_switching.yaml`` holds ``quick`` and ``full``).

    Lengths in metres, angles in degrees, times in seconds. Points given "in O" are in the
    object frame O (origin ``p_WO``, the world's axes); y values of the training regions are
    distances from the object's x-z plane, mirrored for the right side (y < 0).
    """

    # ---- scene
    p_WO: list[float] = _l(0.55, 0.0, 0.25)
    """The object O, whose centre is the grasp point, in world (the iiwa's base frame)."""
    object_radius: float = 0.035
    object_height: float = 0.14
    """The object is a vertical cylinder centred at p_WO (figures and the clearance metric)."""
    approach_angle_deg: float = 45.0
    """Largest angle between the gripper's approach axis at the grasp and the side's
    horizontal direction (+y from the right side, -y from the left)."""
    pregrasp_distance: float = 0.10
    """The final approach is a straight line of this length along the approach axis."""
    side_waypoint: list[float] = _l(0.0, 0.20, 0.15)
    """The waypoint (in O; y mirrored per side) that shapes the path around the object."""
    approach_blend: float = 0.08
    # ---- demonstrations
    grid_shape: list[int] = _l(4, 6, 3)
    """Start points per side: a grid of 4 x 6 x 3 = 72 (x, |y|, z) in the region below."""
    region_lo: list[float] = _l(-0.15, 0.05, 0.15)
    region_hi: list[float] = _l(0.15, 0.40, 0.35)
    """The start region of one side in O (x, |y|, z)."""
    duration_offset: float = 1.6
    duration_per_metre: float = 2.5
    duration_jitter: float = 0.03
    """Demo duration T = (offset + per_metre * path length) * (1 + U(-jitter, jitter))."""
    deviation: float = 0.005
    """Amplitude (m) of the smooth random deviation of each demonstrated path."""
    sample_rate: float = 500.0
    """Samples per second of the joint trajectories (the DMPs are encoded from them)."""
    ik_rate: float = 100.0
    """IK is solved at this rate along each path; a clamped cubic spline in joint space gives
    the samples (and their exact derivatives) at ``sample_rate``."""
    ik_posture_gain: float = 0.8
    ik_coarse_step: float = 0.02
    seed: int = 0
    """Seed of the demonstrations' deviations and durations (and of the GPR restarts)."""
    # ---- DMP and GPR
    n_basis: list[int] = _l(10, 18, 27)
    """Candidate N for leave-one-out (the first one whose score is within loo_tolerance of
    the best is used); one value = fixed N (its LOO score is still reported)."""
    loo_tolerance: float = 0.05
    gpr_restarts: int = 2
    # ---- closed loop
    query_period: float = 0.03
    selector_hysteresis: float = 0.03
    """The side changes only when the end effector is this far past the object's x-z plane."""
    query_margin: float = 0.05
    """Queries are clamped to the side's training region grown by this margin."""
    grasp_tolerance: float = 0.01
    grasp_speed: float = 0.02
    """The gripper closes when the grasp point is within grasp_tolerance of the grasp pose,
    slower than grasp_speed (m/s), in HIGH mode."""
    settle_time: float = 1.0
    """A run ends settle_time after the grasp, or at max_time."""
    max_time: float = 12.0
    log_period: float = 0.002
    # ---- scenarios and batch
    scenarios: list[str] = _l("no_push", "same_side", "cross_side", "two_pushes",
                              "final_approach")
    baseline: bool = True
    """Also run the single-DMP baselines on the cross-side and same-side pushes."""
    batch_runs: int = 12
    processes: int = 2
    batch_seed: int = 1
    random_push: RandomPushRanges = field(default_factory=RandomPushRanges)

    @classmethod
    def full(cls) -> "IiwaSwitchingConfig":
        return cls(n_basis=[6, 10, 14, 18, 22, 27, 34], batch_runs=60)

    def validate(self) -> None:
        def vec(name, n):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ValueError(f"IiwaSwitchingConfig.{name} must be {n} finite numbers, got "
                                 f"{getattr(self, name)!r}")
            return v
        for name in ("p_WO", "side_waypoint", "region_lo", "region_hi"):
            vec(name, 3)
        if len(self.grid_shape) != 3 or any(int(k) != k or k < 1 for k in self.grid_shape):
            raise ValueError(f"IiwaSwitchingConfig.grid_shape must be 3 positive integers, got "
                             f"{self.grid_shape}")
        if np.any(np.asarray(self.region_hi) < np.asarray(self.region_lo)):
            raise ValueError("IiwaSwitchingConfig.region_hi must be >= region_lo")
        if self.region_lo[1] <= self.selector_hysteresis:
            raise ValueError("IiwaSwitchingConfig.region_lo[1] (the |y| nearest the object) must "
                             "exceed selector_hysteresis")
        for name in ("object_radius", "object_height", "pregrasp_distance", "approach_blend",
                     "duration_per_metre", "sample_rate", "ik_rate", "ik_coarse_step",
                     "query_period", "grasp_tolerance", "grasp_speed", "max_time",
                     "log_period"):
            if not getattr(self, name) > 0:
                raise ValueError(f"IiwaSwitchingConfig.{name} must be positive")
        for name in ("duration_offset", "duration_jitter", "deviation", "selector_hysteresis",
                     "query_margin", "settle_time"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"IiwaSwitchingConfig.{name} must be >= 0")
        if not 0 < self.approach_angle_deg < 90:
            raise ValueError("IiwaSwitchingConfig.approach_angle_deg must be in (0, 90)")
        if not self.n_basis or any(int(n) != n or n < 2 for n in self.n_basis):
            raise ValueError(f"IiwaSwitchingConfig.n_basis must be integers >= 2, got {self.n_basis}")
        bad = [s for s in self.scenarios if s not in SCENARIOS]
        if bad:
            raise ValueError(f"IiwaSwitchingConfig.scenarios: unknown {bad}; choose from "
                             f"{list(SCENARIOS)}")
        if self.batch_runs < 0 or self.processes < 0:
            raise ValueError("IiwaSwitchingConfig.batch_runs and processes must be >= 0")
        r = self.random_push
        for name in ("force_n", "duration_s", "t_start_s"):
            lo_hi = getattr(r, name)
            if len(lo_hi) != 2 or not 0 <= lo_hi[0] <= lo_hi[1]:
                raise ValueError(f"RandomPushRanges.{name} must be [lo, hi] with 0 <= lo <= hi")
        if 2 * r.ramp_s > r.duration_s[0]:
            raise ValueError("RandomPushRanges.ramp_s must be at most half the shortest duration")


# ============================================================================================
# Demonstrations
# ============================================================================================


def side_sign(side: int) -> float:
    """-1 for the right side (y < 0 in O), +1 for the left."""
    return -1.0 if side == RIGHT else 1.0


def _grid(lo, hi, shape) -> np.ndarray:
    axes = [np.linspace(lo[i], hi[i], int(shape[i])) if shape[i] > 1 else np.array([0.5 * (lo[i] + hi[i])])
            for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass
class Demonstration:
    """One synthesized demonstration: the start point (query), the designed Cartesian path
    sampled at the IK rate, and the joint trajectory at the sample rate."""

    side: int
    start: np.ndarray
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    path_t: np.ndarray
    path: np.ndarray
    ik_residual: float

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def _bezier(points: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Cubic Bezier curve of 4 control points at parameters u (n,): (n, 3)."""
    p0, p1, p2, p3 = points
    u = u[:, None]
    v = 1.0 - u
    return v ** 3 * p0 + 3 * v * v * u * p1 + 3 * v * u * u * p2 + u ** 3 * p3


class Scene:
    """The fixed geometry: object, grasp point, the two sides' grasp postures, approach axes,
    pre-grasp points and waypoints, and the arm's kinematics."""

    def __init__(self, config: IiwaSwitchingConfig):
        from pydrake.multibody.plant import MultibodyPlant

        from drake_dmp import robots

        self.config = config
        self.plant = MultibodyPlant(0.0)
        robots.add_iiwa(self.plant)
        self.plant.Finalize()
        self.kin = IiwaKinematics(self.plant)
        self.p_WO = np.asarray(config.p_WO, dtype=float)
        self.grasp_point = self.p_WO.copy()
        self.grasp_postures = [self._grasp_posture(side) for side in (RIGHT, LEFT)]
        self.approach_axes = [self.kin.tool_axis(q) for q in self.grasp_postures]
        J = self.kin.jacobian(self.grasp_postures[RIGHT])
        self.fixed_joints = np.flatnonzero(np.abs(J).max(axis=0) < 1e-12)
        self.pregrasp = [self.grasp_point - config.pregrasp_distance * a for a in self.approach_axes]
        w = np.asarray(config.side_waypoint, dtype=float)
        self.waypoints = [self.p_WO + w * [1.0, side_sign(s), 1.0] for s in (RIGHT, LEFT)]
        lo, hi = np.asarray(config.region_lo, float), np.asarray(config.region_hi, float)
        self.regions = []
        for side in (RIGHT, LEFT):
            a, b = lo.copy(), hi.copy()
            if side == RIGHT:
                a[1], b[1] = -hi[1], -lo[1]
            self.regions.append((self.p_WO + a, self.p_WO + b))

    def _grasp_posture(self, side: int) -> np.ndarray:
        """Drake InverseKinematics: the grasp point at the object, the approach axis within
        approach_angle_deg of the side's direction (+y from the right), closest to the iiwa's
        nominal posture (SNOPT)."""
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import Solve

        from drake_dmp import robots
        from drake_dmp.systems.control import IIWA_NOMINAL_POSITIONS

        plant = self.plant
        nominal = np.asarray(IIWA_NOMINAL_POSITIONS)
        ik = InverseKinematics(plant)
        frame = plant.GetFrameByName(robots.IIWA_GRASP_FRAME)
        p = np.asarray(self.config.p_WO, dtype=float)
        ik.AddPositionConstraint(frame, np.zeros(3), plant.world_frame(), p, p)
        direction = np.array([0.0, -side_sign(side), 0.0])
        ik.AddAngleBetweenVectorsConstraint(frame, [1.0, 0.0, 0.0], plant.world_frame(), direction,
                                            0.0, math.radians(self.config.approach_angle_deg))
        prog = ik.get_mutable_prog()
        prog.AddQuadraticErrorCost(np.eye(7), nominal, ik.q())
        prog.SetInitialGuess(ik.q(), nominal)
        result = Solve(prog)
        if not result.is_success():
            raise ValueError(f"no grasp posture for the {SIDES[side]} side of the object at "
                             f"{p} (InverseKinematics: {result.get_solution_result()})")
        q = result.GetSolution(ik.q())
        # Polish the position to the DLS tolerance with the same posture (the null-space rule
        # then returns exactly this configuration at the grasp point).
        return solve_position_ik(p, fk=self.kin.fk, jacobian=self.kin.jacobian, theta_init=q,
                                 theta_rest=q, limits=self.kin.limits)

    def side_of(self, p_W) -> np.ndarray:
        """RIGHT (0) where y < 0 in O, else LEFT (1); vectorized over (..., 3)."""
        return np.where(np.asarray(p_W)[..., 1] - self.p_WO[1] < 0.0, RIGHT, LEFT)

    def start_points(self, side: int) -> np.ndarray:
        c = self.config
        lo, hi = self.regions[side]
        return _grid(lo, hi, c.grid_shape)

    def path(self, side: int, start, *, rng) -> tuple[np.ndarray, float]:
        """A dense (arc-length resolved) path from ``start`` around the object to the grasp:
        a cubic Bezier from the start towards the side waypoint, arriving at the pre-grasp
        along the approach axis, with a smooth random deviation (zero value and slope at both
        of its ends), then the straight final approach to the grasp point. Returns (points
        (n, 3), length)."""
        c = self.config
        a = self.approach_axes[side]
        pre = self.pregrasp[side]
        controls = np.stack([np.asarray(start, float), self.waypoints[side],
                             pre - c.approach_blend * a, pre])
        u = np.linspace(0.0, 1.0, 2001)
        curve = _bezier(controls, u)
        if c.deviation > 0:
            a1, a2 = rng.uniform(-1.0, 1.0, size=(2, 3)) * c.deviation
            window = np.sin(np.pi * u) ** 2
            curve = curve + window[:, None] * (a1 + np.sin(2 * np.pi * u)[:, None] * a2)
        line = pre + np.linspace(0.0, 1.0, 201)[1:, None] * (self.grasp_point - pre)
        points = np.vstack([curve, line])
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
        return points, arc

    def demonstration(self, side: int, start, *, rng) -> Demonstration:
        """Min-jerk time scaling of :meth:`path` over its arc length; IK at ``ik_rate`` from
        the side's posture rule, warm-started along the path; a clamped cubic spline in joint
        space at ``sample_rate``."""
        from scipy.interpolate import CubicSpline

        c = self.config
        points, arc = self.path(side, start, rng=rng)
        length = float(arc[-1])
        duration = (c.duration_offset + c.duration_per_metre * length) * (
            1.0 + rng.uniform(-c.duration_jitter, c.duration_jitter))
        n_ik = max(4, int(round(duration * c.ik_rate)) + 1)
        t_ik = np.linspace(0.0, duration, n_ik)
        s, _, _ = minimum_jerk([0.0], [length], duration=duration, t=t_ik)
        path = np.column_stack([np.interp(s[:, 0], arc, points[:, j]) for j in range(3)])
        rest = self.grasp_postures[side]
        q_start = solve_position_ik(path[0], fk=self.kin.fk, jacobian=self.kin.jacobian,
                                    theta_init=rest, theta_rest=rest, limits=self.kin.limits,
                                    posture_gain=c.ik_posture_gain)
        q_ik = track_path_ik(path, fk=self.kin.fk, jacobian=self.kin.jacobian, theta_start=q_start,
                             theta_rest=rest, limits=self.kin.limits, posture_gain=c.ik_posture_gain,
                             coarse_step=c.ik_coarse_step)
        # Joints that do not move the grasp point (the wrist roll, joint 7: the grasp point is
        # on its axis) stay at the rest posture; the IK leaves them there up to round-off
        # (1e-10 rad), which would be pure noise in the GPR's standardized outputs.
        q_ik[:, self.fixed_joints] = rest[self.fixed_joints]
        spline = CubicSpline(t_ik, q_ik, bc_type="clamped")
        n = int(round(duration * c.sample_rate)) + 1
        t = np.linspace(0.0, duration, n)
        q = spline(t)
        residual = float(np.max(np.linalg.norm(self.kin.fk(q_ik) - path, axis=1)))
        return Demonstration(side=side, start=path[0].copy(), t=t, q=q, qd=spline(t, 1),
                             qdd=spline(t, 2), path_t=t_ik, path=path, ik_residual=residual)

    def demonstrations(self, side: int) -> list[Demonstration]:
        """The side's demonstrations, each with its own generator seeded by (seed, side, i)."""
        out = []
        for i, start in enumerate(self.start_points(side)):
            rng = np.random.default_rng([self.config.seed, side, i])
            out.append(self.demonstration(side, start, rng=rng))
        return out


def database(demos: list[Demonstration]) -> TrajectoryDatabase:
    """Joint-space examples; the query of each is its Cartesian start point."""
    return TrajectoryDatabase([Example(query=d.start, t=d.t, y=d.q, yd=d.qd, ydd=d.qdd,
                                       label=SIDES[d.side]) for d in demos])


SCENARIOS = ("no_push", "same_side", "cross_side", "two_pushes", "final_approach")


# ============================================================================================
# Drake systems: end-effector point, primitive selector, switching GPR query, grasp monitor
# ============================================================================================


class EndEffectorPoint(LeafSystem):
    """Position and velocity of a point of the arm (the grasp point) from the plant state.

    .. pydrake_system::

        name: EndEffectorPoint
        input_ports:
        - state
        output_ports:
        - p_WE
        - v_WE

    ``p_WE`` (3): the position of the origin of ``frame`` in world; ``v_WE`` (3) its
    translational velocity J(q) v. A cache entry holds a plant context set from ``state``
    (once per state); each output is computed from it only when evaluated (the Jacobian only
    for ``v_WE``). No state.
    """

    def __init__(self, plant, frame_name: str):
        super().__init__()
        self._plant = plant
        self._frame = plant.GetFrameByName(frame_name)
        nx = plant.num_positions() + plant.num_velocities()
        self._nq = plant.num_positions()
        self._state = self.DeclareVectorInputPort("state", nx)
        self._cache = self.DeclareCacheEntry(
            "plant context at the state input",
            ValueProducer(allocate=lambda: AbstractValue.Make(plant.CreateDefaultContext()),
                          calc=self._calc_context),
            {self._state.ticket()})
        tickets = {self._cache.ticket()}
        self.DeclareVectorOutputPort("p_WE", 3, self._calc_p, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("v_WE", 3, self._calc_v, prerequisites_of_calc=tickets)

    def _calc_context(self, context, value):
        self._plant.SetPositionsAndVelocities(value.get_mutable_value(), self._state.Eval(context))

    def _calc_p(self, context, output):
        plant = self._plant
        output.SetFromVector(plant.CalcPointsPositions(
            self._cache.Eval(context), self._frame, np.zeros(3), plant.world_frame())[:, 0])

    def _calc_v(self, context, output):
        plant = self._plant
        plant_context = self._cache.Eval(context)
        world = plant.world_frame()
        J = plant.CalcJacobianTranslationalVelocity(
            plant_context, JacobianWrtVariable.kV, self._frame, np.zeros(3), world, world)
        output.SetFromVector(J @ plant.GetVelocities(plant_context))


class PrimitiveSelector(LeafSystem):
    """Which movement primitive is active: the side of the object the end effector is on.

    .. pydrake_system::

        name: PrimitiveSelector
        input_ports:
        - p_WE
        - <span style="color:gray">enable</span>
        output_ports:
        - primitive
        - switch_count

    Discrete state [primitive, switch_count]; ``primitive`` is 0 (right: y < 0 in the
    object frame O) or 1 (left). At initialization it is the side of ``p_WE``; then, at
    t = offset + k ``period``, while ``enable`` > 0.5 (unconnected: always), it changes to the other side
    once the end effector is more than ``hysteresis`` past the object's x-z plane
    (y_O > hysteresis from the right, y_O < -hysteresis from the left). With the stiffness
    switcher's mode as ``enable`` the side is decided only while the arm is pushed, i.e.
    when a new movement is being computed: while reaching, the plan is fixed (the grasp
    point ends at the object, on the plane) and so is the primitive.

    Only a query reads ``primitive``, so the closed loop of :func:`build_closed_loop` decides
    once per query, one plant step before it (``period`` = the query period, ``offset`` = the
    query period - 1 ms): the query at t = k 0.03 s then sees the side at t - 1 ms, as it
    would with a check every step, for one Python call per query instead of one per step.
    """

    def __init__(self, *, p_WO, hysteresis: float = 0.01, period: float = 0.001,
                 offset: float = 0.0, initial_primitive: int = RIGHT):
        super().__init__()
        self._y_O = float(np.asarray(p_WO, dtype=float)[1])
        self._h = float(hysteresis)
        if not (self._h >= 0 and period > 0 and offset >= 0):
            raise ValueError("PrimitiveSelector: hysteresis must be >= 0, period > 0 and "
                             "offset >= 0")
        self._p = self.DeclareVectorInputPort("p_WE", 3)
        self._enable = self.DeclareVectorInputPort("enable", 1)
        # The default is the start's side: other systems' initialization events read it
        # before this system's own one has run.
        self._xd = self.DeclareDiscreteState(BasicVector([float(initial_primitive), 0.0]))
        self.DeclareVectorOutputPort(
            "primitive", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._xd)[0]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "switch_count", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._xd)[1]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=float(period), offset_sec=float(offset),
                                                update=self._update)

    def side(self, p_WE) -> int:
        """The side of ``p_WE`` without hysteresis."""
        return RIGHT if p_WE[1] - self._y_O < 0.0 else LEFT

    def _initialize(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            [float(self.side(self._p.Eval(context))), 0.0])
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        enable = self._enable
        if enable.HasValue(context) and not enable.Eval(context)[0] > 0.5:
            return EventStatus.DidNothing()
        index, count = context.get_discrete_state(self._xd).get_value()
        y = self._p.Eval(context)[1] - self._y_O
        if index == RIGHT and y > self._h:
            index = LEFT
        elif index == LEFT and y < -self._h:
            index = RIGHT
        else:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._xd).SetFromVector([float(index), count + 1.0])
        return EventStatus.Succeeded()

class SwitchingGprQuerySystem(LeafSystem):
    """Samples the prediction of the selected MPG at a fixed period and holds it.

    .. pydrake_system::

        name: SwitchingGprQuerySystem
        input_ports:
        - query
        - primitive
        - <span style="color:gray">enable</span>
        output_ports:
        - dmp_params
        - variance
        - active
        - query_used

    Like :class:`~drake_dmp.systems.gpr_query.SampledGprQuerySystem` with several MPGs:
    at t = offset + k period, if ``enable`` > 0.5 (unconnected: always), it calls
    ``mpgs[i].query_vector(q)`` once, i = ``primitive``, and holds the result. The query is first clamped to ``query_bounds[i]`` (the box of MPG i's training
    queries, grown by a margin), if given: far from its data a GPR returns its prior mean,
    an average of all examples, and may even predict a negative duration; the clamped
    query gives the movement of the nearest demonstrated starts (the DMP starts from the
    measured configuration anyway). An initialization event samples regardless of
    ``enable``.

    Discrete state, each group copied to the output of the same name: ``dmp_params``
    (p = 1 + 2 dof + N dof, [tau, g, y0, w]), ``active`` (1, the MPG the held parameters
    came from), ``query_used`` (3, the clamped query). ``variance`` (1) is the normalized
    GPR variance of the active MPG at the held query, a diagnostic computed only when read
    (e.g. by a logger), outside the sample. All MPGs must have the same N, dof and DMP
    constants.

    Timing (instrumentation only: lists on the system, not state in the context):
    ``sample_ns`` receives the wall time of every sample's whole callback (port evaluations,
    clamp, MPG call, state writes), ``sample_cpu_ns`` its thread CPU time, ``mpg_ns`` the
    wall time of its MPG call alone, in nanoseconds: the real cost of the 0.03 s query loop.
    ``clear_timings()`` empties them.
    """

    def __init__(self, mpgs, *, period: float = 0.03, offset: float = 0.0, query_bounds=None):
        super().__init__()
        mpgs = list(mpgs)
        if not mpgs:
            raise ValueError("SwitchingGprQuerySystem: needs at least one MPG")
        first = mpgs[0]
        for i, m in enumerate(mpgs):
            if (m.n_basis, m.dof, m.query_dim, m.config) != (first.n_basis, first.dof,
                                                             first.query_dim, first.config):
                raise ValueError(f"SwitchingGprQuerySystem: MPG {i} has n_basis={m.n_basis}, "
                                 f"dof={m.dof}, query_dim={m.query_dim}; MPG 0 has "
                                 f"{first.n_basis}, {first.dof}, {first.query_dim}")
        if not (math.isfinite(period) and period > 0 and offset >= 0):
            raise ValueError("SwitchingGprQuerySystem: period must be > 0 and offset >= 0")
        self._mpgs = mpgs
        self._bounds = None
        if query_bounds is not None:
            self._bounds = [(np.asarray(lo, float), np.asarray(hi, float)) for lo, hi in query_bounds]
            if len(self._bounds) != len(mpgs):
                raise ValueError("SwitchingGprQuerySystem: one (lo, hi) per MPG")
        self.sample_ns: list[int] = []
        self.sample_cpu_ns: list[int] = []
        self.mpg_ns: list[int] = []
        p, m = first.param_size, first.query_dim
        self._query = self.DeclareVectorInputPort("query", m)
        self._primitive = self.DeclareVectorInputPort("primitive", 1)
        self._enable = self.DeclareVectorInputPort("enable", 1)
        self._groups = [self.DeclareDiscreteState(BasicVector(np.full(n, np.nan)))
                        for n in (p, 1, m)]
        for name, index in zip(("dmp_params", "active", "query_used"), self._groups):
            self.DeclareStateOutputPort(name, index)
        # A diagnostic, evaluated only when something reads it (a logger): the control path
        # needs the mean alone.
        self.DeclareVectorOutputPort("variance", 1, self._calc_variance,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=float(period), offset_sec=float(offset),
                                                update=self._on_period)

    @property
    def mpgs(self) -> list:
        return list(self._mpgs)

    def clear_timings(self) -> None:
        self.sample_ns.clear()
        self.sample_cpu_ns.clear()
        self.mpg_ns.clear()

    def _sample(self, context, discrete_state):
        start, start_cpu = time.perf_counter_ns(), time.thread_time_ns()
        i = int(round(self._primitive.Eval(context)[0]))
        q = self._query.Eval(context)
        if self._bounds is not None:
            lo, hi = self._bounds[i]
            q = np.minimum(np.maximum(q, lo), hi)
        start_mpg = time.perf_counter_ns()
        mean = self._mpgs[i].query_vector(q)
        end_mpg = time.perf_counter_ns()
        params, active, used = self._groups
        discrete_state.get_mutable_vector(params).SetFromVector(mean)
        discrete_state.get_mutable_vector(active).SetFromVector([float(i)])
        discrete_state.get_mutable_vector(used).SetFromVector(q)
        self.mpg_ns.append(end_mpg - start_mpg)
        self.sample_ns.append(time.perf_counter_ns() - start)
        self.sample_cpu_ns.append(time.thread_time_ns() - start_cpu)
        return EventStatus.Succeeded()

    def _calc_variance(self, context, output):
        active = context.get_discrete_state(self._groups[1]).get_value()[0]
        if not np.isfinite(active):
            output.SetAtIndex(0, np.nan)
            return
        q = context.get_discrete_state(self._groups[2]).get_value()
        output.SetAtIndex(0, float(self._mpgs[int(active)].normalized_variance(q)))

    def _on_period(self, context, discrete_state):
        enable = self._enable
        if enable.HasValue(context) and not enable.Eval(context)[0] > 0.5:
            return EventStatus.DidNothing()
        return self._sample(context, discrete_state)

class GraspMonitor(LeafSystem):
    """Closes the gripper at the end of the reach.

    .. pydrake_system::

        name: GraspMonitor
        input_ports:
        - p_WE
        - v_WE
        - mode
        output_ports:
        - gripper_closed
        - grasp

    Every ``period``: if the gripper is open, the stiffness mode is HIGH (0), the grasp
    point is within ``tolerance`` of ``p_grasp`` and slower than ``speed``, the gripper
    closes (and stays closed). Discrete state [closed, t_closed, error_at_close (m)];
    ``gripper_closed`` is the flag, ``grasp`` the whole state (NaN until closed).
    """

    def __init__(self, *, p_grasp, tolerance: float, speed: float, period: float = 0.01):
        super().__init__()
        self._p_grasp = np.asarray(p_grasp, dtype=float)
        self._tol, self._speed = float(tolerance), float(speed)
        self._p = self.DeclareVectorInputPort("p_WE", 3)
        self._v = self.DeclareVectorInputPort("v_WE", 3)
        self._mode = self.DeclareVectorInputPort("mode", 1)
        self._xd = self.DeclareDiscreteState(BasicVector([0.0, np.nan, np.nan]))
        self.DeclareVectorOutputPort(
            "gripper_closed", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._xd)[0]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareStateOutputPort("grasp", self._xd)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=float(period), offset_sec=0.0,
                                                update=self._update)

    def _update(self, context, discrete_state):
        if context.get_discrete_state(self._xd)[0] > 0.5 or self._mode.Eval(context)[0] > 0.5:
            return EventStatus.DidNothing()
        error = float(np.linalg.norm(self._p.Eval(context) - self._p_grasp))
        if error > self._tol or np.linalg.norm(self._v.Eval(context)) > self._speed:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            [1.0, context.get_time(), error])
        return EventStatus.Succeeded()


# ============================================================================================
# The closed loop
# ============================================================================================

VARIANTS = ("generalized", "single_restart", "single_continue")
"""``generalized``: the paper's scheme (new movement every query period while pushed, from the
side's MPG; restart from the measured configuration on release). ``single_restart``: one DMP,
the plan generalized at the start, never recomputed; held while pushed and restarted on release
from the measured configuration. ``single_continue``: the same plan, never held: it keeps
running while the arm is pushed (the compliant arm is pulled towards it) and the stiff arm is
pulled back onto it after the release."""

PUSH_BODY = "iiwa_link_7"
PUSH_POINT = (0.0, 0.0, 0.08)
"""Pushes act on the last link at the gripper's palm (8 cm along its axis), as a person would
push the hand."""


@dataclass
class Model:
    """What the closed loop needs from training: one MPG per side (same N), the boxes the
    queries are clamped to, and the demonstrations' Cartesian paths (for the metrics)."""

    mpgs: list
    query_bounds: list
    demo_paths: list

    @property
    def n_basis(self) -> int:
        return self.mpgs[0].n_basis


def make_push(*, t_start: float, duration: float, force_W, ramp: float = 0.05):
    from drake_dmp.systems.sources import PushConfig
    return PushConfig(body_name=PUSH_BODY, t_start=float(t_start), duration=float(duration),
                      force_W=[float(f) for f in force_W], p_BoBq_B=list(PUSH_POINT), ramp=float(ramp))


@dataclass
class ClosedLoop:
    diagram: object
    handles: object
    loggers: dict
    gpr: object
    selector: object
    monitor: object
    dmp: object


def build_closed_loop(scene: Scene, model: Model, *, p_start, q_start, pushes=(),
                      variant: str = "generalized") -> ClosedLoop:
    """The diagram of the paper's Sec. 3.3 on the iiwa (module docstring), or a baseline."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from drake_dmp import robots
    from drake_dmp.systems.builders import (
        ClosedLoopHandles,
        DmpChain,
        add_arm_with_impedance_control,
        add_interaction_control,
        add_loggers,
    )
    from drake_dmp.systems.dmp_system import DmpSystem
    from drake_dmp.systems.sources import add_perturbation_source

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    c = scene.config
    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="iiwa", time_step=0.001,
                                         constant_gains=False)
    interaction = add_interaction_control(builder, arm=arm)
    mode = interaction.mode_port
    ee = builder.AddNamedSystem("end_effector", EndEffectorPoint(arm.plant, robots.IIWA_GRASP_FRAME))
    builder.Connect(arm.state_port, ee.GetInputPort("state"))
    side0 = int(scene.side_of(p_start))
    selector = builder.AddNamedSystem("primitive_selector", PrimitiveSelector(
        p_WO=scene.p_WO, hysteresis=c.selector_hysteresis, period=c.query_period,
        offset=max(0.0, c.query_period - arm.time_step), initial_primitive=side0))
    builder.Connect(ee.GetOutputPort("p_WE"), selector.GetInputPort("p_WE"))
    gpr = builder.AddNamedSystem("gpr_query", SwitchingGprQuerySystem(
        model.mpgs, period=c.query_period, query_bounds=model.query_bounds))
    builder.Connect(ee.GetOutputPort("p_WE"), gpr.GetInputPort("query"))
    builder.Connect(selector.GetOutputPort("primitive"), gpr.GetInputPort("primitive"))
    if variant == "generalized":
        builder.Connect(mode, gpr.GetInputPort("enable"))
        builder.Connect(mode, selector.GetInputPort("enable"))
    else:
        never = builder.AddNamedSystem("never", ConstantVectorSource([0.0]))
        builder.Connect(never.get_output_port(), gpr.GetInputPort("enable"))
        builder.Connect(never.get_output_port(), selector.GetInputPort("enable"))
    mpg = model.mpgs[side0]
    lo, hi = model.query_bounds[side0]
    initial = mpg.query(np.clip(np.asarray(p_start, float), lo, hi)).replace(y0=np.asarray(q_start))
    restart = variant != "single_continue"
    dmp = builder.AddNamedSystem("dmp", DmpSystem(
        n_basis=mpg.n_basis, dof=mpg.dof, config=mpg.config, initial_params=initial,
        start_from_params_y0=False, restart_period=arm.time_step if restart else None))
    builder.Connect(gpr.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    builder.Connect(dmp.GetOutputPort("y_desired"), arm.controller.GetInputPort("q_desired"))
    builder.Connect(dmp.GetOutputPort("yd_desired"), arm.controller.GetInputPort("v_desired"))
    if restart:
        builder.Connect(mode, dmp.GetInputPort("restart"))
        builder.Connect(arm.measured_positions, dmp.GetInputPort("y_start"))
    source = add_perturbation_source(builder, plant=arm.plant, pushes=list(pushes))
    monitor = builder.AddNamedSystem("grasp_monitor", GraspMonitor(
        p_grasp=scene.grasp_point, tolerance=c.grasp_tolerance, speed=c.grasp_speed))
    builder.Connect(ee.GetOutputPort("p_WE"), monitor.GetInputPort("p_WE"))
    builder.Connect(ee.GetOutputPort("v_WE"), monitor.GetInputPort("v_WE"))
    builder.Connect(mode, monitor.GetInputPort("mode"))
    handles = ClosedLoopHandles(arm=arm, chain=DmpChain(gpr_query=gpr, dmp=dmp,
                                                        query_port=ee.GetOutputPort("p_WE")),
                                interaction=interaction)
    # The query (p_WE) is computed in Python; only the queries, the selector and the grasp
    # monitor need it, every 10 to 30 ms. Its log is recomputed from the logged state by
    # simulate() (IiwaKinematics.fk, equal to the plant's to round-off) instead of evaluating
    # it at every log.
    loggers = add_loggers(builder, handles, publish_period=c.log_period, exclude=("query",))
    extra = {"primitive": selector.GetOutputPort("primitive"),
             "active": gpr.GetOutputPort("active"),
             "query_used": gpr.GetOutputPort("query_used"),
             "gripper_closed": monitor.GetOutputPort("gripper_closed"),
             "force_W": source.GetOutputPort("force_W")}
    for name, port in extra.items():
        loggers[name] = LogVectorOutput(port, builder, c.log_period)
    handles.loggers.update(loggers)
    diagram = builder.Build()
    return ClosedLoop(diagram=diagram, handles=handles, loggers=loggers, gpr=gpr,
                      selector=selector, monitor=monitor, dmp=dmp)


@dataclass
class RunResult:
    """One simulated run: the logs (name -> (times (n,), data (k, n))), its numbers and
    what it was."""

    name: str
    variant: str
    p_start: np.ndarray
    pushes: list
    logs: dict
    metrics: dict


def start_configuration(scene: Scene, p_start) -> np.ndarray:
    """The arm's start: the posture rule of the start's side at the start point (how the
    demonstrations start)."""
    rest = scene.grasp_postures[int(scene.side_of(p_start))]
    q = solve_position_ik(np.asarray(p_start, float), fk=scene.kin.fk, jacobian=scene.kin.jacobian,
                          theta_init=rest, theta_rest=rest, limits=scene.kin.limits,
                          posture_gain=scene.config.ik_posture_gain)
    q[scene.fixed_joints] = rest[scene.fixed_joints]
    return q


def simulate(scene: Scene, model: Model, *, p_start, pushes=(), variant: str = "generalized",
             name: str = "", max_time: float | None = None, keep_logs: bool = True) -> RunResult:
    """Builds the closed loop, starts the arm at rest at ``p_start`` (its side's posture) and
    simulates until ``settle_time`` after the grasp or ``max_time``."""
    from drake_dmp.systems.builders import make_simulator, set_arm_state

    c = scene.config
    max_time = c.max_time if max_time is None else float(max_time)
    p_start = np.asarray(p_start, dtype=float)
    q0 = start_configuration(scene, p_start)
    loop = build_closed_loop(scene, model, p_start=p_start, q_start=q0, pushes=pushes,
                             variant=variant)
    simulator = make_simulator(loop.diagram)
    context = simulator.get_mutable_context()
    set_arm_state(loop.handles.arm, context, q=q0)
    monitor_context = loop.monitor.GetMyContextFromRoot(context)
    wall = cpu = 0.0
    start, start_cpu = time.perf_counter(), time.process_time()
    simulator.Initialize()
    wall += time.perf_counter() - start
    cpu += time.process_time() - start_cpu
    t = 0.0
    last_push = max([p.t_start + p.duration for p in pushes], default=0.0)
    while t < max_time - 1e-9:
        t = min(t + 0.1, max_time)
        start, start_cpu = time.perf_counter(), time.process_time()
        simulator.AdvanceTo(t)
        wall += time.perf_counter() - start
        cpu += time.process_time() - start_cpu
        closed, t_closed, _ = monitor_context.get_discrete_state_vector().get_value()
        if closed > 0.5 and t >= t_closed + c.settle_time and t >= last_push:
            break
    logs = {name_: (log.sample_times().copy(), log.data().copy())
            for name_, log in loop.handles.logs(context).items()}
    t_state, x_state = logs["state"]
    logs["query"] = (t_state.copy(), scene.kin.fk(x_state[:scene.kin.dof].T).T)
    grasp = monitor_context.get_discrete_state_vector().CopyToVector()
    timing = np.asarray(loop.gpr.sample_ns, dtype=float)
    cpu_timing = np.asarray(loop.gpr.sample_cpu_ns, dtype=float)
    mpg_timing = np.asarray(loop.gpr.mpg_ns, dtype=float)
    metrics = run_metrics(scene, model, logs, pushes=pushes, grasp=grasp)
    metrics.update({
        "variant": variant, "sim_time_s": float(context.get_time()), "wall_s": wall,
        "real_time_factor": float(context.get_time()) / wall if wall > 0 else float("nan"),
        "cpu_s": cpu,
        "real_time_factor_cpu": float(context.get_time()) / cpu if cpu > 0 else float("nan"),
        "query_samples": int(timing.size),
        "query_us_mean": float(timing.mean() / 1e3) if timing.size else float("nan"),
        "query_us_median": float(np.median(timing) / 1e3) if timing.size else float("nan"),
        "query_us_max": float(timing.max() / 1e3) if timing.size else float("nan"),
        "query_ns": timing.tolist(),
        "query_mpg_ns": mpg_timing.tolist(),
        "query_cpu_ns": cpu_timing.tolist(),
    })
    return RunResult(name=name, variant=variant, p_start=p_start, pushes=list(pushes),
                     logs=logs if keep_logs else {}, metrics=metrics)


def _transitions(t, values):
    changes = np.flatnonzero(np.diff(values) != 0.0) + 1
    return [(float(t[i]), float(values[i])) for i in changes]


def push_point_jacobians(scene: Scene, q: np.ndarray) -> np.ndarray:
    """Translational Jacobians (n, 3, 7) of the push point for joint samples q (n, 7)."""
    plant = scene.plant
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName(PUSH_BODY)
    out = np.empty((len(q), 3, plant.num_velocities()))
    for i, qi in enumerate(q):
        plant.SetPositions(context, qi)
        out[i] = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, frame, np.asarray(PUSH_POINT), plant.world_frame(),
            plant.world_frame())
    return out


def object_clearance(scene: Scene, p) -> float:
    """Smallest signed distance (m, negative inside) of the grasp point to the object's
    cylinder, over the samples farther than ``pregrasp_distance`` from the grasp point (the
    final approach ends inside the object by design). The grasp point only: not the fingers
    or the links."""
    c = scene.config
    p = np.asarray(p, dtype=float)
    far = np.linalg.norm(p - scene.grasp_point, axis=1) > c.pregrasp_distance
    if not far.any():
        return float("nan")
    d = p[far] - scene.p_WO
    radial = np.hypot(d[:, 0], d[:, 1]) - c.object_radius
    axial = np.abs(d[:, 2]) - 0.5 * c.object_height
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    inside = np.minimum(np.maximum(radial, axial), 0.0)
    return float(np.min(outside + inside))


def run_metrics(scene: Scene, model: Model, logs: dict, *, pushes, grasp) -> dict:
    """The numbers of one run (see the report section for their definitions)."""
    from scipy.spatial import cKDTree

    c = scene.config
    t, mode = logs["mode"][0], logs["mode"][1][0]
    changes = _transitions(t, mode)
    sequence = [float(mode[0])] + [v for _, v in changes]
    lows = [tt for tt, v in changes if v == 1.0]
    releases = [tt for tt, v in changes if v == 0.0]
    x = logs["state"][1]
    q, v = x[:7], x[7:]
    p = scene.kin.fk(q.T)  # grasp point (n, 3), at the log samples
    closed, t_grasp, grasp_error = (float(g) for g in grasp)
    grasped = closed > 0.5
    t_release = releases[-1] if releases else (lows[-1] if lows else float("nan"))
    final_error = float(np.linalg.norm(p[-1] - scene.grasp_point))
    primitive = logs["primitive"][1][0]
    active = logs["active"][1][0]
    tau_norm = np.linalg.norm(logs["tau_external"][1], axis=0)
    force = logs["force_W"][1]
    force_norm = np.linalg.norm(force, axis=0)
    pushing = force_norm > 0.0
    estimated = np.zeros(0)
    if pushing.any():
        idx = np.flatnonzero(pushing)[::5]
        J = push_point_jacobians(scene, q[:, idx].T)
        tau = logs["tau_external"][1][:, idx].T
        # Least-squares force at the push point that explains the estimated joint torques.
        estimated = np.array([np.linalg.norm(np.linalg.lstsq(Ji.T, ti, rcond=None)[0])
                              for Ji, ti in zip(J, tau)])
    u = logs["actuation"][1]
    effort = np.abs(u).max(axis=1) / scene.plant.GetEffortUpperLimits()
    speed_ratio = np.abs(v) / scene.plant.GetVelocityUpperLimits()[:, None]
    speed = speed_ratio.max(axis=1)
    speed_low = float(speed_ratio[:, mode > 0.5].max()) if (mode > 0.5).any() else 0.0
    speed_high = float(speed_ratio[:, mode < 0.5].max())
    # After the (last) release: the path the arm takes to the grasp.
    after = t >= t_release if np.isfinite(t_release) else np.ones_like(t, dtype=bool)
    if grasped:
        after &= t <= t_grasp
    final_side = int(active[-1])
    k_release = min(int(np.searchsorted(t, t_release)), len(t) - 1) if np.isfinite(t_release) else 0
    release_side = int(scene.side_of(p[k_release]))
    deviation = deviation_release = float("nan")
    if after.any() and model.demo_paths:
        deviation = float(cKDTree(model.demo_paths[final_side]).query(p[after])[0].mean())
        deviation_release = float(cKDTree(model.demo_paths[release_side]).query(p[after])[0].mean())
    y_O = p[:, 1] - scene.p_WO[1]
    low = mode > 0.5
    displacement = 0.0
    for t0 in lows:
        k0 = int(np.searchsorted(t, t0))
        k1 = k0 + int(np.argmin(low[k0:])) if not low[k0:].all() else len(t)
        displacement = max(displacement, float(np.max(np.linalg.norm(p[k0:k1] - p[k0], axis=1))))
    seg_path = p[after]
    clearance = object_clearance(scene, p)
    path_length = float(np.sum(np.linalg.norm(np.diff(seg_path, axis=0), axis=1))) if len(seg_path) > 1 else 0.0
    # Crossing the object's x-z plane after the release, farther than the hysteresis from it.
    seg = y_O[after]
    crossed = bool(seg.size and ((seg > c.selector_hysteresis).any() and (seg < -c.selector_hysteresis).any()))
    return {
        "mode_sequence": sequence,
        "n_perturbations": len(lows),
        "t_low": lows, "t_release": releases,
        "grasped": grasped,
        "t_grasp": t_grasp if grasped else float("nan"),
        "grasp_error_m": grasp_error if grasped else float("nan"),
        "final_error_m": final_error,
        "release_to_grasp_s": (t_grasp - t_release) if grasped and releases else float("nan"),
        "start_side": int(primitive[0]),
        "final_primitive": int(primitive[-1]),
        "final_active": final_side,
        "primitive_at_release": int(primitive[k_release]),
        "primitive_switches": int(np.count_nonzero(np.diff(primitive))),
        "peak_tau_ext_nm": float(tau_norm.max()),
        "peak_force_applied_n": float(force_norm.max()),
        "peak_force_estimated_n": float(estimated.max()) if estimated.size else 0.0,
        "peak_effort_ratio": float(effort.max()),
        "peak_speed_ratio": float(speed.max()),
        "peak_speed_joint": int(np.argmax(speed)) + 1,
        "peak_speed_ratio_pushed": speed_low,
        "peak_speed_ratio_executing": speed_high,
        "release_side": release_side,
        "path_deviation_after_release_m": deviation,
        "deviation_from_release_side_demos_m": deviation_release,
        "crossed_object_after_release": crossed,
        "path_length_after_release_m": path_length,
        "push_displacement_m": displacement,
        "object_clearance_m": clearance,
    }


# ============================================================================================
# Training: demonstrations, leave-one-out, the two MPGs
# ============================================================================================


@dataclass
class Training:
    """Everything learned from the demonstrations."""

    scene: Scene
    demos: list
    databases: list
    hyperparams: list
    loo: list
    n_basis: int
    model: Model
    loo_all_parameter_ml: list
    seconds: dict


def start_hyperparams(db: TrajectoryDatabase, *, n_restarts: int, seed: int):
    """Kernel hyperparameters by marginal likelihood on the duration and the start
    configuration (tau, y0) of the examples -- the parts of the DMP that are smooth functions
    of the query -- shared by every DMP parameter (one kernel, Eq. 15). The goal (the grasp
    posture) is the same in every example of a side."""
    from drake_dmp.gpr import GPR

    Y = np.stack([np.concatenate(([ex.duration], ex.y[0])) for ex in db])
    return GPR.fit(db.queries, Y, n_restarts=n_restarts, seed=seed).hyperparams


def train(config: IiwaSwitchingConfig, *, progress: Callable[[str], None] | None = None) -> Training:
    """Synthesizes the demonstrations, chooses N by leave-one-out and fits one MPG per side."""
    from drake_dmp.loo import choose_n_basis, leave_one_out
    from drake_dmp.mpg import MPG

    config.validate()
    progress = progress or (lambda line: None)
    seconds = {}
    t0 = time.perf_counter()
    scene = Scene(config)
    demos = [scene.demonstrations(side) for side in (RIGHT, LEFT)]
    databases = [database(d) for d in demos]
    seconds["demonstrations"] = time.perf_counter() - t0
    progress(f"[3.3] demonstrations: {sum(len(d) for d in demos)} ({len(demos[0])} per side) "
             f"... {seconds['demonstrations']:.1f} s")
    t0 = time.perf_counter()
    hyperparams = [start_hyperparams(db, n_restarts=config.gpr_restarts, seed=config.seed)
                   for db in databases]
    loo = [leave_one_out(db, method="mpg", n_basis=config.n_basis, fk=scene.kin.fk,
                         select_on="cartesian", tolerance=config.loo_tolerance, hyperparams=hp)
           for db, hp in zip(databases, hyperparams)]
    mean_scores = np.mean([r.scores_cartesian for r in loo], axis=0)
    n_basis = choose_n_basis(config.n_basis, mean_scores, tolerance=config.loo_tolerance)
    # The same N with the hyperparameters of the likelihood over all DMP parameters.
    loo_all = [leave_one_out(db, method="mpg", n_basis=[n_basis], fk=scene.kin.fk,
                             select_on="cartesian", n_restarts=config.gpr_restarts, seed=config.seed)
               for db in databases]
    seconds["leave_one_out"] = time.perf_counter() - t0
    progress(f"[3.3] leave-one-out over N = {list(config.n_basis)}: chosen N = {n_basis} "
             f"(Cartesian scores {', '.join(f'{1e3 * s:.2f}' for s in mean_scores)} mm) ... "
             f"{seconds['leave_one_out']:.1f} s")
    t0 = time.perf_counter()
    mpgs = [MPG.fit(db, n_basis=n_basis, hyperparams=hp) for db, hp in zip(databases, hyperparams)]
    bounds = [(lo - config.query_margin, hi + config.query_margin) for lo, hi in scene.regions]
    paths = [np.vstack([scene.kin.fk(d.q[::10]) for d in side]) for side in demos]
    seconds["fit"] = time.perf_counter() - t0
    model = Model(mpgs=mpgs, query_bounds=bounds, demo_paths=paths)
    return Training(scene=scene, demos=demos, databases=databases, hyperparams=hyperparams,
                    loo=loo, n_basis=n_basis, model=model, loo_all_parameter_ml=loo_all,
                    seconds=seconds)


# ============================================================================================
# Scenarios
# ============================================================================================

SCENARIO_START_O = (-0.05, -0.30, 0.30)
"""The scenarios start at this point of the right side's training region (in O)."""


def scenario_pushes(name: str, *, tau: float) -> list:
    """The pushes of scenario ``name`` (forces in N, world frame; ``tau`` = the duration of
    the initial plan, for the push during the final approach)."""
    if name == "no_push":
        return []
    if name == "same_side":  # outwards and up: the arm stays on the right side
        return [make_push(t_start=0.6, duration=0.6, force_W=[0.0, -20.0, 8.0])]
    if name == "cross_side":  # to the left, over the object
        return [make_push(t_start=0.6, duration=0.6, force_W=[0.0, 25.0, 0.0])]
    if name == "two_pushes":  # outwards first, then across
        return [make_push(t_start=0.5, duration=0.4, force_W=[0.0, -15.0, 0.0]),
                make_push(t_start=2.0, duration=0.8, force_W=[0.0, 30.0, 0.0])]
    if name == "final_approach":  # back, out and up, in the last quarter of the reach
        return [make_push(t_start=0.75 * tau, duration=0.5, force_W=[-15.0, -5.0, 15.0])]
    raise ValueError(f"unknown scenario {name!r}; choose from {list(SCENARIOS)}")


SCENARIO_TITLES = {
    "no_push": "no push",
    "same_side": "a push that stays on the same side",
    "cross_side": "a push across to the other side",
    "two_pushes": "two pushes in a row",
    "final_approach": "a push during the final approach",
}


def scenario_start(scene: Scene) -> np.ndarray:
    return scene.p_WO + np.asarray(SCENARIO_START_O)


def initial_tau(scene: Scene, model: Model, p_start) -> float:
    side = int(scene.side_of(p_start))
    lo, hi = model.query_bounds[side]
    return float(model.mpgs[side].query_vector(np.clip(p_start, lo, hi))[0])


def run_scenario(scene: Scene, model: Model, name: str, *, variant: str = "generalized",
                 keep_logs: bool = True) -> RunResult:
    """One of :data:`SCENARIOS` (with the paper's scheme or a baseline variant)."""
    p_start = scenario_start(scene)
    pushes = scenario_pushes(name, tau=initial_tau(scene, model, p_start))
    return simulate(scene, model, p_start=p_start, pushes=pushes, variant=variant, name=name,
                    keep_logs=keep_logs)


def scenario_no_push(scene, model, **kwargs) -> RunResult:
    """Reach and grasp from the right side, undisturbed."""
    return run_scenario(scene, model, "no_push", **kwargs)


def scenario_same_side(scene, model, **kwargs) -> RunResult:
    """Pushed outwards during the reach; stays on the right side."""
    return run_scenario(scene, model, "same_side", **kwargs)


def scenario_cross_side(scene, model, **kwargs) -> RunResult:
    """Pushed across to the left side: the left primitive takes over."""
    return run_scenario(scene, model, "cross_side", **kwargs)


def scenario_two_pushes(scene, model, **kwargs) -> RunResult:
    """Pushed outwards, released, then pushed across."""
    return run_scenario(scene, model, "two_pushes", **kwargs)


def scenario_final_approach(scene, model, **kwargs) -> RunResult:
    """Pushed back, outwards and up in the last quarter of the reach."""
    return run_scenario(scene, model, "final_approach", **kwargs)


SCENARIO_FUNCTIONS = {"no_push": scenario_no_push, "same_side": scenario_same_side,
                      "cross_side": scenario_cross_side, "two_pushes": scenario_two_pushes,
                      "final_approach": scenario_final_approach}


# ============================================================================================
# Randomized pushes, run by drake_dmp.batch
# ============================================================================================


def random_run(scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, list]:
    """A random start (uniform in a random side's region, ``start_inset`` inside it) and one
    random push (:class:`RandomPushRanges`)."""
    r = scene.config.random_push
    side = int(rng.integers(2))
    lo, hi = scene.regions[side]
    inset = np.minimum(r.start_inset, 0.5 * (hi - lo))
    p_start = rng.uniform(lo + inset, hi - inset)
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    elevation = math.radians(rng.uniform(-r.elevation_deg, r.elevation_deg))
    direction = np.array([math.cos(elevation) * math.cos(azimuth),
                          math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    force = rng.uniform(*r.force_n)
    push = make_push(t_start=rng.uniform(*r.t_start_s), duration=rng.uniform(*r.duration_s),
                     force_W=force * direction, ramp=r.ramp_s)
    return p_start, [push]


def _worker_setup(config: IiwaSwitchingConfig, model: Model):
    return Scene(config), model


def _batch_job(spec: dict, seed: int) -> RunResult:
    """A job of :func:`run_jobs`: a scenario (with its logs) or a random push (numbers and the
    end-effector path every 20 ms)."""
    from drake_dmp.batch import worker_state

    scene, model = worker_state()
    if spec["kind"] == "scenario":
        return run_scenario(scene, model, spec["name"], variant=spec.get("variant", "generalized"))
    p_start, pushes = random_run(scene, np.random.default_rng(seed))
    result = simulate(scene, model, p_start=p_start, pushes=pushes, name=f"random {spec['index']}")
    t, x = result.logs["state"]
    step = max(1, int(round(0.02 / scene.config.log_period)))
    result.logs = {"path": (t[::step], scene.kin.fk(x[:7, ::step].T).T),
                   "mode": (t[::step], result.logs["mode"][1][:, ::step])}
    return result


def run_jobs(config: IiwaSwitchingConfig, model: Model, specs: list, *, processes: int | None = None,
             progress: bool | Callable = True):
    """Runs scenario and random-push jobs with :func:`drake_dmp.batch.run_batch` (one Scene and
    one diagram per job in each worker process, the trained model sent once per process)."""
    from drake_dmp.batch import run_batch

    return run_batch(_batch_job, specs, seed=config.batch_seed,
                     processes=config.processes if processes is None else processes,
                     setup=_worker_setup, setup_args=(config, model), progress=progress,
                     label="iiwa 3.3")


# ============================================================================================
# Figures (matplotlib Figure objects, no pyplot state)
# ============================================================================================

SIDE_COLORS = ("tab:blue", "tab:orange")
JOINT_NAMES = tuple(f"joint {i}" for i in range(1, 8))


def _draw_object(ax, scene: Scene, **kwargs):
    c = scene.config
    u = np.linspace(0, 2 * np.pi, 25)
    x = scene.p_WO[0] + c.object_radius * np.cos(u)
    y = scene.p_WO[1] + c.object_radius * np.sin(u)
    for dz in (-0.5 * c.object_height, 0.5 * c.object_height):
        ax.plot(x, y, np.full_like(u, scene.p_WO[2] + dz), color="k", lw=0.8, **kwargs)
    for k in range(0, 25, 6):
        ax.plot([x[k], x[k]], [y[k], y[k]], scene.p_WO[2] + 0.5 * c.object_height * np.array([-1, 1]),
                color="k", lw=0.8, **kwargs)


def _equal_3d(ax, points):
    points = np.asarray(points)
    mid = 0.5 * (points.min(0) + points.max(0))
    half = 0.5 * np.max(points.max(0) - points.min(0)) + 0.02
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def _segments(t, mode):
    """[(k0, k1, mode)] contiguous index ranges of equal mode (k1 exclusive)."""
    edges = np.flatnonzero(np.diff(mode) != 0) + 1
    bounds = np.concatenate(([0], edges, [len(t)]))
    return [(int(a), int(b), float(mode[a])) for a, b in zip(bounds[:-1], bounds[1:])]


def figure_training(training: Training):
    """Fig. 14 analog: the demonstrations' grasp-point paths, starts and ends."""
    scene = training.scene
    fig = _figure(figsize=(11, 5.5))
    pts = []
    for k, (elev, azim) in enumerate(((25, -60), (89, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for side, demos in enumerate(training.demos):
            for i, d in enumerate(demos):
                path = scene.kin.fk(d.q[::10])
                ax.plot(*path.T, color=SIDE_COLORS[side], lw=0.5, alpha=0.6,
                        label=f"{SIDES[side]} side ({len(demos)})" if i == 0 else None)
                pts.append(path)
            starts = np.array([d.start for d in demos])
            ax.scatter(*starts.T, s=5, color="tab:green")
        ax.scatter(*scene.grasp_point, s=25, color="tab:red", label="grasp point")
        _draw_object(ax, scene)
        _equal_3d(ax, np.vstack(pts))
        ax.view_init(elev=elev, azim=azim)
        if k == 0:
            ax.legend(fontsize=8, loc="upper left")
        else:
            ax.set_zticks([])
            ax.set_zlabel("")
        ax.set_title("(a) perspective" if k == 0 else "(b) from above")
    fig.tight_layout()
    return fig


def _nearest_demos(training: Training, side: int, point, k: int = 3) -> list:
    demos = training.demos[side]
    d = np.linalg.norm(np.array([x.start for x in demos]) - point, axis=1)
    return [demos[i] for i in np.argsort(d)[:k]]


def _plot_run_3d(ax, training: Training, run: RunResult, *, reference: RunResult | None = None,
                 legend: bool = True):
    scene = training.scene
    t, x = run.logs["state"]
    p = scene.kin.fk(x[:7].T)
    p_plan = scene.kin.fk(run.logs["q_desired"][1].T)
    mode = run.logs["mode"][1][0]
    active = run.logs["active"][1][0]
    pts = [p]
    labels = set()

    def lab(name):
        if not legend or name in labels:
            return None
        labels.add(name)
        return name

    if reference is not None:
        pr = scene.kin.fk(reference.logs["state"][1][:7].T)
        ax.plot(*pr.T, color="0.75", lw=5.0, alpha=0.7, label=lab("without the push"))
    for k0, k1, m in _segments(t, mode):
        if m > 0.5:
            ax.plot(*p[max(0, k0 - 1):k1].T, color="tab:red", lw=2.0, label=lab("pushed (LOW stiffness)"))
            continue
        side = int(active[k0])
        for demo in _nearest_demos(training, side, p[k0]):
            path = scene.kin.fk(demo.q[::10])
            ax.plot(*path.T, color="tab:blue", lw=0.7, alpha=0.7, label=lab("nearby demonstrations"))
            pts.append(path)
        ax.plot(*p_plan[k0:k1].T, color="tab:green", lw=2.0, label=lab("generalized movement"))
    ax.scatter(*p[0], color="k", s=15)
    _draw_object(ax, scene)
    _equal_3d(ax, np.vstack(pts))
    if legend:
        ax.legend(fontsize=7, loc="upper left")


def figure_scenarios_3d(training: Training, runs: dict):
    """Fig. 15 / 17 analog: every scenario in 3-D."""
    names = [n for n in SCENARIOS if n in runs]
    cols = min(3, len(names))
    rows = int(math.ceil(len(names) / cols))
    fig = _figure(figsize=(5.2 * cols, 5.0 * rows))
    for i, name in enumerate(names):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        _plot_run_3d(ax, training, runs[name], reference=runs.get("no_push") if name != "no_push" else None,
                     legend=i == 0 or (i == 1 and names[0] == "no_push"))
        m = runs[name].metrics
        ax.set_title(f"({'abcdef'[i]}) {SCENARIO_TITLES[name]}\nprimitive "
                     f"{SIDES[m['start_side']]} -> {SIDES[m['final_active']]}, grasp at "
                     f"{m['t_grasp']:.2f} s", fontsize=9)
        ax.view_init(elev=30, azim=-120)
    fig.tight_layout()
    return fig


def figure_joints(training: Training, run: RunResult, *, title: str = ""):
    """Fig. 16 analog: joint positions (measured, desired) with the pushed (LOW) segments
    shaded, the estimated external torque with the thresholds, and the mode, the active
    primitive and the gripper."""
    from drake_dmp.systems.control import default_iiwa_switcher_config

    switcher = default_iiwa_switcher_config()
    scene = training.scene
    t, x = run.logs["state"]
    q, qd = x[:7], run.logs["q_desired"][1]
    mode = run.logs["mode"][1][0]
    fig = _figure(figsize=(12, 11))
    grid = fig.add_gridspec(6, 2, height_ratios=[1, 1, 1, 1, 1.1, 0.9])
    lows = [(t[k0], t[min(k1, len(t) - 1)]) for k0, k1, m in _segments(t, mode) if m > 0.5]

    def shade(ax):
        for a, b in lows:
            ax.axvspan(a, b, color="tab:red", alpha=0.12, lw=0)

    for j in range(7):
        ax = fig.add_subplot(grid[j // 2, j % 2])
        shade(ax)
        ax.plot(t, np.rad2deg(q[j]), color="tab:red", lw=1.2, label="measured")
        ax.plot(t, np.rad2deg(qd[j]), color="tab:green", lw=1.0, ls="--", label="desired (DMP)")
        ax.set_ylabel(f"{JOINT_NAMES[j]} (deg)", fontsize=8)
        if j == 0:
            ax.legend(fontsize=7)
    ax = fig.add_subplot(grid[3, 1])
    shade(ax)
    p = scene.kin.fk(q.T)
    ax.plot(t, 100 * (p[:, 1] - scene.p_WO[1]), color="k", lw=1.2)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_ylabel("y in O (cm)", fontsize=8)
    ax = fig.add_subplot(grid[4, :])
    shade(ax)
    tau = np.linalg.norm(run.logs["tau_external"][1], axis=0)
    ax.plot(t, tau, color="tab:purple", lw=1.2, label="||tau_ext|| estimated (N m)")
    ax.plot(t, np.linalg.norm(run.logs["force_W"][1], axis=0), color="0.4", lw=1.0, ls=":",
            label="applied push |F| (N)")
    ax.axhline(switcher.threshold_high, color="tab:red", lw=0.8, ls="--", label="thresholds")
    ax.axhline(switcher.threshold_low, color="tab:red", lw=0.8, ls="--")
    ax.legend(fontsize=7, ncol=3)
    ax = fig.add_subplot(grid[5, :])
    shade(ax)
    ax.step(t, mode, where="post", color="tab:red", label="stiffness mode (1 = LOW)")
    ax.step(t, run.logs["primitive"][1][0] + 0.03, where="post", color="tab:blue",
            label="active primitive (0 right, 1 left)")
    ax.step(t, run.logs["gripper_closed"][1][0] - 0.03, where="post", color="k", label="gripper closed")
    ax.set_ylim(-0.2, 1.3)
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7, ncol=3, loc="center right")
    for a in fig.axes:
        a.tick_params(labelsize=7)
        a.set_xlim(t[0], t[-1])
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def figure_baseline(training: Training, runs: dict, *, scenario: str):
    """Generalization vs a single DMP: 3-D paths and y(t) / two joints over time."""
    scene = training.scene
    variants = [v for v in VARIANTS if (scenario, v) in runs]
    colors = {"generalized": "tab:green", "single_restart": "tab:purple", "single_continue": "tab:brown"}
    labels = {"generalized": "MPG, new movement from where it is pushed (paper)",
              "single_restart": "single DMP, the original plan restarted",
              "single_continue": "single DMP, the original plan continued"}
    fig = _figure(figsize=(13, 6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts = []
    ref = runs.get(("no_push", "generalized"))
    if ref is not None:
        pr = scene.kin.fk(ref.logs["state"][1][:7].T)
        ax.plot(*pr.T, color="0.75", lw=5.0, alpha=0.7, label="without the push")
        pts.append(pr)
    for v in variants:
        run = runs[(scenario, v)]
        t, x = run.logs["state"]
        p = scene.kin.fk(x[:7].T)
        mode = run.logs["mode"][1][0]
        ax.plot(*p.T, color=colors[v], lw=1.6, label=labels[v])
        ax.plot(*p[mode > 0.5].T, ".", color="tab:red", ms=1.5)
        pts.append(p)
    for side in (RIGHT, LEFT):
        ax.scatter(*np.array([d.start for d in training.demos[side]]).T, s=2,
                   color=SIDE_COLORS[side], alpha=0.4)
    _draw_object(ax, scene)
    _equal_3d(ax, np.vstack(pts))
    ax.view_init(elev=30, azim=-120)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"(a) {SCENARIO_TITLES[scenario]}: grasp-point paths (red dots: pushed)", fontsize=9)
    for k, (key, ylabel) in enumerate((("y", "y in O (cm)"), (0, "joint 1 (deg)"), (4, "joint 5 (deg)"))):
        axk = fig.add_subplot(3, 2, 2 * k + 2)
        for v in variants:
            run = runs[(scenario, v)]
            t, x = run.logs["state"]
            if key == "y":
                val = 100 * (scene.kin.fk(x[:7].T)[:, 1] - scene.p_WO[1])
            else:
                val = np.rad2deg(x[key])
            axk.plot(t, val, color=colors[v], lw=1.2)
            tg = run.metrics["t_grasp"]
            if np.isfinite(tg):
                axk.axvline(tg, color=colors[v], lw=0.7, ls=":")
        axk.set_ylabel(ylabel, fontsize=8)
        axk.tick_params(labelsize=7)
        if k == 0:
            axk.axhline(0.0, color="0.6", lw=0.8)
            axk.set_title("(b) over time (dotted: grasp)", fontsize=9)
        if k == 2:
            axk.set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def figure_batch(scene: Scene, randoms: list):
    """The randomized pushes: outcomes."""
    ok = [r for r in randoms if r is not None]
    fig = _figure(figsize=(13, 8))
    m = {k: np.array([r.metrics[k] for r in ok], dtype=float) for k in (
        "release_to_grasp_s", "grasp_error_m", "peak_force_estimated_n", "push_displacement_m",
        "real_time_factor", "peak_speed_ratio")}
    switched = np.array([r.metrics["primitive_switches"] > 0 for r in ok])
    grasped = np.array([r.metrics["grasped"] for r in ok])
    ax = fig.add_subplot(2, 3, 1, projection="3d")
    for r in ok:
        p = r.logs["path"][1]
        ax.plot(*p, lw=0.6, color="tab:green" if r.metrics["grasped"] else "tab:red", alpha=0.7)
    _draw_object(ax, scene)
    pts = np.hstack([r.logs["path"][1] for r in ok]).T if ok else np.zeros((1, 3))
    _equal_3d(ax, pts)
    ax.set_title(f"(a) {len(ok)} runs: {int(grasped.sum())} grasped", fontsize=9)
    panels = (("release_to_grasp_s", "(b) release -> grasp (s)", 1.0),
              ("grasp_error_m", "(c) grasp-position error at closing (mm)", 1e3),
              ("peak_force_estimated_n", "(d) peak interaction force, estimated (N)", 1.0),
              ("push_displacement_m", "(e) displacement by the push (m)", 1.0),
              ("peak_speed_ratio", "(f) peak joint speed / limit", 1.0))
    for k, (key, title, scale) in enumerate(panels):
        ax = fig.add_subplot(2, 3, k + 2)
        vals = scale * m[key]
        vals = vals[np.isfinite(vals)]
        if vals.size:
            bins = min(20, max(5, vals.size // 3))
            ax.hist([scale * m[key][switched & np.isfinite(m[key])],
                     scale * m[key][~switched & np.isfinite(m[key])]], bins=bins, stacked=True,
                    color=["tab:orange", "tab:blue"], label=["primitive switched", "same primitive"])
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# ============================================================================================
# Driver and report
# ============================================================================================


def _stats(values, scale: float = 1.0) -> dict:
    v = scale * np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": float("nan"), "median": float("nan"), "p90": float("nan"),
                "min": float("nan"), "max": float("nan")}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p90": float(np.percentile(v, 90)), "min": float(v.min()), "max": float(v.max())}


def _public_metrics(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in ("query_ns", "query_mpg_ns", "query_cpu_ns")}


def job_specs(config: IiwaSwitchingConfig) -> list:
    """The jobs of :func:`run`: the scenarios, the single-DMP baselines, the random pushes."""
    specs = [{"kind": "scenario", "name": n, "variant": "generalized"} for n in config.scenarios]
    if config.baseline:
        if "no_push" not in config.scenarios:
            specs.insert(0, {"kind": "scenario", "name": "no_push", "variant": "generalized"})
        for name in ("cross_side", "same_side"):
            if name not in config.scenarios:
                specs.append({"kind": "scenario", "name": name, "variant": "generalized"})
            for variant in ("single_restart", "single_continue"):
                specs.append({"kind": "scenario", "name": name, "variant": variant})
    specs += [{"kind": "random", "index": i} for i in range(config.batch_runs)]
    return specs


def _distance_to_path(points: np.ndarray, path: np.ndarray) -> float:
    from scipy.spatial import cKDTree
    return float(cKDTree(path).query(points)[0].mean()) if len(points) else float("nan")


def _baseline_numbers(scene: Scene, runs: dict) -> dict:
    out = {}
    ref = runs.get(("no_push", "generalized"))
    ref_path = None if ref is None else scene.kin.fk(ref.logs["state"][1][:7].T)
    for (name, variant), run in runs.items():
        if name == "no_push" or (name, "single_restart") not in runs:
            continue
        m = _public_metrics(run.metrics)
        t, x = run.logs["state"]
        p = scene.kin.fk(x[:7].T)
        release = m["t_release"][-1] if m["t_release"] else 0.0
        after = (t >= release) & (t <= (m["t_grasp"] if m["grasped"] else t[-1]))
        m["distance_to_original_path_m"] = (_distance_to_path(p[after], ref_path)
                                            if ref_path is not None else float("nan"))
        out.setdefault(name, {})[variant] = m
    return out


def summarize(training: Training, batch) -> dict:
    """The numbers of :func:`run` from the training and the jobs' results."""
    c = training.scene.config
    runs, randoms, errors = {}, [], []
    for spec, result in zip(job_specs(c), batch):
        if not result.ok:
            errors.append({"job": result.index, "spec": spec, "error": result.error})
            if spec["kind"] == "random":
                randoms.append(None)
            continue
        if spec["kind"] == "scenario":
            runs[(spec["name"], spec["variant"])] = result.value
        else:
            randoms.append(result.value)
    ok = [r for r in randoms if r is not None]
    mets = [r.metrics for r in ok]
    query_ns = [v for r in list(runs.values()) + ok for v in r.metrics["query_ns"][1:]]
    query_mpg_ns = [v for r in list(runs.values()) + ok for v in r.metrics["query_mpg_ns"][1:]]
    query_cpu_ns = [v for r in list(runs.values()) + ok for v in r.metrics["query_cpu_ns"][1:]]
    all_runs = list(runs.values()) + ok
    loo = training.loo
    numbers = {
        "demonstrations": {"per_side": [len(d) for d in training.demos],
                           "duration_s": _stats([d.duration for s in training.demos for d in s]),
                           "ik_max_residual_m": max(d.ik_residual for s in training.demos for d in s),
                           "grasp_postures_rad": [q.tolist() for q in training.scene.grasp_postures],
                           "approach_axes": [a.tolist() for a in training.scene.approach_axes],
                           "joint_limit_margin_deg": float(np.rad2deg(min(
                               np.min(np.minimum(d.q - training.scene.kin.lower,
                                                 training.scene.kin.upper - d.q))
                               for s in training.demos for d in s)))},
        "loo": {"n_basis": list(c.n_basis),
                "cartesian_mm": [(1e3 * r.scores_cartesian).tolist() for r in loo],
                "joint_rad": [r.scores.tolist() for r in loo],
                "mean_cartesian_mm": (1e3 * np.mean([r.scores_cartesian for r in loo], axis=0)).tolist(),
                "chosen_n_basis": training.n_basis,
                "all_parameter_ml_cartesian_mm": [float(1e3 * r.scores_cartesian[0])
                                                  for r in training.loo_all_parameter_ml],
                "hyperparams": [{"length_scales": hp.length_scales.tolist(), "sigma_f": hp.sigma_f,
                                 "sigma_n": hp.sigma_n} for hp in training.hyperparams]},
        "scenarios": {name: _public_metrics(run.metrics) for (name, v), run in runs.items()
                      if v == "generalized"},
        "baseline": _baseline_numbers(training.scene, runs),
        "batch": {
            "runs": len(randoms), "job_errors": errors,
            "grasped": int(sum(m["grasped"] for m in mets)),
            "success_rate": (sum(m["grasped"] for m in mets) / len(randoms)) if randoms else float("nan"),
            "primitive_switched": int(sum(m["primitive_switches"] > 0 for m in mets)),
            "grasp_error_mm": _stats([m["grasp_error_m"] for m in mets], 1e3),
            "final_error_mm": _stats([m["final_error_m"] for m in mets], 1e3),
            "release_to_grasp_s": _stats([m["release_to_grasp_s"] for m in mets]),
            "peak_force_estimated_n": _stats([m["peak_force_estimated_n"] for m in mets]),
            "peak_force_applied_n": _stats([m["peak_force_applied_n"] for m in mets]),
            "peak_tau_ext_nm": _stats([m["peak_tau_ext_nm"] for m in mets]),
            "push_displacement_m": _stats([m["push_displacement_m"] for m in mets]),
            "peak_speed_ratio": _stats([m["peak_speed_ratio"] for m in mets]),
            "peak_speed_ratio_pushed": _stats([m["peak_speed_ratio_pushed"] for m in mets]),
            "peak_speed_ratio_executing": _stats([m["peak_speed_ratio_executing"] for m in mets]),
            "over_speed_limit": int(sum(m["peak_speed_ratio"] > 1.0 for m in mets)),
            "over_speed_limit_executing": int(sum(m["peak_speed_ratio_executing"] > 1.0 for m in mets)),
            "over_speed_limit_executing_switched": int(sum(
                m["peak_speed_ratio_executing"] > 1.0 for m in mets if m["primitive_switches"] > 0)),
            "peak_effort_ratio": _stats([m["peak_effort_ratio"] for m in mets]),
            "object_clearance_mm": _stats([m["object_clearance_m"] for m in mets], 1e3),
            "mode_sequences_ok": int(sum(m["mode_sequence"] == [0.0, 1.0, 0.0] for m in mets)),
            "triggered": int(sum(m["n_perturbations"] > 0 for m in mets)),
            "runs_detail": [None if r is None else {
                "p_start": r.p_start.tolist(),
                "pushes": [{"t_start": p.t_start, "duration": p.duration, "force_W": list(p.force_W)}
                           for p in r.pushes],
                **{k: r.metrics[k] for k in (
                    "mode_sequence", "grasped", "t_grasp", "grasp_error_m", "release_to_grasp_s",
                    "start_side", "final_active", "primitive_switches", "peak_force_estimated_n",
                    "push_displacement_m", "peak_speed_ratio_executing", "real_time_factor")}}
                for r in randoms],
            "seconds": float(batch.seconds), "processes": batch.processes,
        },
        "query_loop_us": {"per_sample": _stats(query_ns, 1e-3), "mpg_call": _stats(query_mpg_ns, 1e-3),
                          "per_sample_cpu": _stats(query_cpu_ns, 1e-3),
                          "p99": float(np.percentile(np.asarray(query_ns) * 1e-3, 99)) if query_ns else float("nan"),
                          "p99_cpu": float(np.percentile(np.asarray(query_cpu_ns) * 1e-3, 99)) if query_cpu_ns else float("nan"),
                          "period_s": c.query_period},
        "real_time_factor": {"wall": _stats([r.metrics["real_time_factor"] for r in all_runs]),
                             "cpu": _stats([r.metrics["real_time_factor_cpu"] for r in all_runs])},
        "training_seconds": dict(training.seconds),
    }
    return numbers, runs, randoms


def hot_query_us(mpg, queries, *, repeats: int = 2000) -> dict:
    """``mpg.query_vector`` timed in a tight loop (warm caches), us: the floor of the in-loop
    cost."""
    queries = np.asarray(queries, dtype=float)
    rng = np.random.default_rng(0)
    Q = queries[rng.integers(0, len(queries), repeats)] + rng.normal(0.0, 0.02, (repeats, 3))
    for q in Q[:50]:
        mpg.query_vector(q)
    ns = np.empty(repeats)
    for i, q in enumerate(Q):
        t0 = time.perf_counter_ns()
        mpg.query_vector(q)
        ns[i] = time.perf_counter_ns() - t0
    return {"median": float(np.median(ns) / 1e3), "p99": float(np.percentile(ns, 99) / 1e3)}


def run(config: IiwaSwitchingConfig | None = None, *, report: "Report | None" = None,
        progress: Callable[[str], None] | None = None, training: Training | None = None) -> dict:
    """Runs the Sec. 3.3 experiment and returns its numbers (and adds the report section
    "3.3 ..." with its figures when ``report`` is given). ``progress`` gets one line per step;
    the batch draws its own progress bar on stderr. ``training``: reuse the result of
    :func:`train` for this config (tests) instead of training again."""
    import os

    config = config or IiwaSwitchingConfig()
    config.validate()
    progress = progress or (lambda line: None)
    start = time.perf_counter()
    load_before = os.getloadavg()
    if training is None:
        training = train(config, progress=progress)
    elif training.scene.config != config:
        raise ValueError("run: training was made with another config")
    specs = job_specs(config)
    progress(f"[3.3] {len(specs)} closed-loop runs ({len(specs) - config.batch_runs} scenario and "
             f"baseline runs, {config.batch_runs} random pushes) on {config.processes or 1} "
             f"process(es)")
    batch = run_jobs(config, training.model, specs)
    if batch.failures:
        progress("[3.3] " + batch.error_summary())
    numbers, runs, randoms = summarize(training, batch)
    numbers["machine_load"] = {"before": list(load_before), "after": list(os.getloadavg()),
                               "cpus": os.cpu_count()}
    numbers["query_loop_us"]["hot_loop_mpg_call"] = hot_query_us(
        training.model.mpgs[RIGHT], training.databases[RIGHT].queries)
    progress(f"[3.3] closed loop ... {batch.seconds:.1f} s; grasped {numbers['batch']['grasped']}"
             f"/{numbers['batch']['runs']} random pushes")
    if report is not None:
        t0 = time.perf_counter()
        _report(report, training, numbers, runs, randoms)
        progress(f"[3.3] report and figures ... {time.perf_counter() - t0:.1f} s")
    numbers["seconds"] = time.perf_counter() - start
    if report is not None:
        report.add_results("3.3", numbers)
    return numbers


def _v(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.ravel(values)) + ")"


def _fmt(x, digits=2, scale=1.0):
    return "n/a" if x is None or not np.isfinite(x) else f"{scale * x:.{digits}f}"


def _report(report: "Report", training: Training, numbers: dict, runs: dict, randoms: list) -> None:
    scene = training.scene
    c = scene.config
    d = numbers["demonstrations"]
    loo = numbers["loo"]
    b = numbers["batch"]
    ql = numbers["query_loop_us"]
    rtf = numbers["real_time_factor"]
    report.add_section("3.3 Switching between two movement primitives (KUKA LWR -> our iiwa 14)",
                       key="3.3", markdown=(
        "The paper's last experiment: a 7-joint arm reaches for an object that it may grasp from "
        "its right or its left side; it is pushed while reaching; while pushed it is compliant and "
        f"a new movement is generalized every {c.query_period:g} s from where its end effector is; "
        "when the push ends the newest movement is executed, from the primitive of the side the "
        "arm is on. Here on our iiwa 14 model in Drake (1 ms plant, external-torque observer "
        "(inverse dynamics of the plant's last step), stiffness "
        "switcher, variable joint impedance, DMP restarted from the measured configuration)."))
    report.add_text(
        "**Diagram.** PerturbationSource -> MultibodyPlant (iiwa, gripper); plant state -> "
        "InverseDynamicsTorqueEstimator -> StiffnessSwitcher (HIGH/LOW, thresholds 8 / 4 N m, 0.2 s "
        "release dwell) -> VariableImpedanceController gains; plant state -> EndEffectorPoint "
        "(grasp point p_WE) -> PrimitiveSelector (side of the object, hysteresis "
        f"{100 * c.selector_hysteresis:.0f} cm, decided while LOW, 1 ms before each query) and -> "
        "SwitchingGprQuerySystem "
        f"(every {c.query_period:g} s while LOW: `mpgs[side].query_vector(p_WE)`, "
        "held) -> DmpSystem (held at the measured q while LOW, restarted from it on release) -> "
        "controller q_desired, v_desired; GraspMonitor closes the gripper when the grasp point is "
        f"within {1e3 * c.grasp_tolerance:.0f} mm of the grasp pose, slower than "
        f"{100 * c.grasp_speed:.0f} cm/s, in HIGH mode.")
    # ---- training
    report.add_text(
        f"**Demonstrations (Fig. 14 analog).** {sum(d['per_side'])} synthesized kinesthetic-like "
        f"reaches, {d['per_side'][0]} from the right side of the object (y < 0 in its frame O) and "
        f"{d['per_side'][1]} from the left, starting from a {' x '.join(str(k) for k in c.grid_shape)} "
        f"grid per side (x in O {_v([c.region_lo[0], c.region_hi[0]], 2)}, |y| "
        f"{_v([c.region_lo[1], c.region_hi[1]], 2)}, z {_v([c.region_lo[2], c.region_hi[2]], 2)} m "
        f"above and beside the object at p_WO = {_v(scene.p_WO, 2)} m). Each grasp-point path is a "
        "cubic Bezier from the start towards a side waypoint "
        f"{_v(c.side_waypoint, 2)} (y mirrored) arriving at the pre-grasp point "
        f"{100 * c.pregrasp_distance:.0f} cm before the grasp along the approach axis, plus a smooth "
        f"seeded random deviation (amplitude {1e3 * c.deviation:.0f} mm, zero at both ends; seed "
        f"{c.seed}), then the straight final approach; minimum-jerk time scaling over the arc length, "
        f"T = ({c.duration_offset:g} s + {c.duration_per_metre:g} s/m x length)(1 +- "
        f"{100 * c.duration_jitter:.0f}%): {d['duration_s']['min']:.2f}-{d['duration_s']['max']:.2f} s. "
        "Joint space: position-only damped-least-squares IK of the grasp point "
        "(drake_dmp.kinematics) at "
        f"{c.ik_rate:g} Hz with the null-space posture rule towards the side's grasp posture, "
        "warm-started along the path from the rule's solution at the start, then a clamped cubic "
        f"spline to {c.sample_rate:g} Hz (exact derivatives for the DMP fit). The grasp postures "
        "come from Drake's InverseKinematics (SNOPT) once per side: the grasp point at the object, "
        f"the gripper's approach axis within {c.approach_angle_deg:g} deg of +y (right) / -y (left), "
        "closest to the iiwa's nominal posture: "
        f"right {_v(np.rad2deg(scene.grasp_postures[0]), 0)} deg, left "
        f"{_v(np.rad2deg(scene.grasp_postures[1]), 0)} deg, approach axes "
        f"{_v(scene.approach_axes[0], 2)} / {_v(scene.approach_axes[1], 2)}. The orientation is "
        "therefore exact at the grasp and only guided by the posture rule along the way; joint 7 "
        "(wrist roll) does not move the grasp point and stays at the posture. IK residual "
        f"{d['ik_max_residual_m']:.1e} m; joints at least {d['joint_limit_margin_deg']:.0f} deg "
        "inside their limits. Queries = the Cartesian start points; goals = the side's grasp "
        "posture (the same in every example of a side).")
    report.add_figure("fig14_iiwa_demonstrations", figure_training(training), caption=(
        "Fig. 14 analog: the 144 demonstrated grasp-point paths (blue: right side, orange: left), "
        "start points (green), the grasp point (red) in the object (black cylinder)."))
    rows = ["| N | right Cart. (mm) | left Cart. (mm) | mean (mm) | right joint (rad) | left joint (rad) |",
            "|---|---|---|---|---|---|"]
    for i, n in enumerate(loo["n_basis"]):
        rows.append(f"| {n} | {loo['cartesian_mm'][0][i]:.2f} | {loo['cartesian_mm'][1][i]:.2f} | "
                    f"{loo['mean_cartesian_mm'][i]:.2f} | {loo['joint_rad'][0][i]:.2e} | "
                    f"{loo['joint_rad'][1][i]:.2e} |")
    report.add_text(
        "**Two MPGs and N by leave-one-out.** Joint-space DMPs; one MPG per side. The kernel "
        "hyperparameters are estimated by marginal likelihood on the duration and start "
        "configuration (tau, y0) of each side's examples and shared by all DMP parameters "
        "(as in Sec. 3.1). Leave-one-out (Eqs. 17-18, closed form, Cartesian error of the grasp "
        "point):\n\n" + "\n".join(rows) + "\n\n"
        f"Chosen N = **{loo['chosen_n_basis']}** (smallest within {100 * c.loo_tolerance:.0f}% of the "
        "best mean score). The scores are dominated by the demonstrations' random deviations "
        f"({1e3 * c.deviation:.0f} mm), which no generalization can predict, so they hardly depend on N. "
        "With the hyperparameters of the likelihood over all DMP parameters (MPG.fit's default) "
        f"the score at N = {loo['chosen_n_basis']} is "
        f"{', '.join(f'{v:.2f}' for v in loo['all_parameter_ml_cartesian_mm'])} mm (right, left): "
        "the many weight columns, noisy by the deviations, push that estimate to a large noise level "
        "and short length scales.")
    # ---- scenarios
    scen = numbers["scenarios"]
    if scen:
        lines = ["| scenario | modes | primitive start -> end | grasped at (s) | release -> grasp (s) | "
                 "grasp error (mm) | peak force est. / applied (N) | pushed by (m) | peak joint speed / limit |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for name in SCENARIOS:
            if name not in scen:
                continue
            m = scen[name]
            modes = " -> ".join("HIGH" if v == 0 else "LOW" for v in m["mode_sequence"])
            lines.append(
                f"| {SCENARIO_TITLES[name]} | {modes} | {SIDES[m['start_side']]} -> "
                f"{SIDES[m['final_active']]} | {_fmt(m['t_grasp'])} | {_fmt(m['release_to_grasp_s'])} | "
                f"{_fmt(m['grasp_error_m'], 2, 1e3)} | {m['peak_force_estimated_n']:.1f} / "
                f"{m['peak_force_applied_n']:.1f} | {m['push_displacement_m']:.2f} | "
                f"{m['peak_speed_ratio']:.2f} (joint {m['peak_speed_joint']}) |")
        report.add_text(
            "**Scenarios.** All start at rest at the right-side point "
            f"{_v(scenario_start(scene), 2)} m (the posture rule's configuration there); pushes at the "
            f"palm of the gripper (link 7, {PUSH_POINT[2] * 100:.0f} cm along its axis), forces in "
            "world: same side [0, -20, 8] N at 0.6 s for 0.6 s; across [0, 25, 0] N at 0.6 s for "
            "0.6 s; two pushes [0, -15, 0] N at 0.5 s for 0.4 s then [0, 30, 0] N at 2.0 s for 0.8 s; "
            "final approach [-15, -5, 15] N at 0.75 tau for 0.5 s.\n\n" + "\n".join(lines))
        report.add_figure("fig15_iiwa_scenarios_3d", figure_scenarios_3d(training, {
            n: runs[(n, "generalized")] for n in SCENARIOS if (n, "generalized") in runs}), caption=(
            "Fig. 15 / 17 analog: grasp-point paths. Green: the generalized movements (the DMP plan "
            "through the forward kinematics), blue: the three demonstrations whose start is nearest "
            "to where each movement starts, red: the arm while pushed (LOW stiffness), wide grey: "
            "the reach without the push. A movement after a switch of primitive starts in the other "
            "side's family of joint configurations: the arm reshapes its configuration at its start."))
        for name in SCENARIOS:
            if (name, "generalized") in runs and name != "no_push":
                report.add_figure(f"fig16_iiwa_{name}", figure_joints(
                    training, runs[(name, "generalized")], title=SCENARIO_TITLES[name]), caption=(
                    f"Fig. 16 analog, {SCENARIO_TITLES[name]}: joint positions (red measured, green "
                    "dashed the DMP's desired), pushed (LOW) segments shaded; the estimated external "
                    "torque norm with the switching thresholds and the applied force; stiffness mode, "
                    "active primitive and gripper."))
    # ---- baseline
    base = numbers["baseline"]
    if base:
        lines = ["| push | variant | pushed by (m) | crossed the object after release | path after release (m) | "
                 "distance to the original path (mm) | distance to the demos of the release side (mm) | "
                 "object clearance (mm) | release -> grasp (s) | grasped from |",
                 "|---|---|---|---|---|---|---|---|---|---|"]
        names = {"generalized": "MPG (paper)", "single_restart": "single DMP, restarted",
                 "single_continue": "single DMP, continued"}
        for push, variants in base.items():
            for v in VARIANTS:
                if v not in variants:
                    continue
                m = variants[v]
                lines.append(
                    f"| {SCENARIO_TITLES[push]} | {names[v]} | {m['push_displacement_m']:.2f} | "
                    f"{'yes' if m['crossed_object_after_release'] else 'no'} | "
                    f"{m['path_length_after_release_m']:.2f} | {_fmt(m['distance_to_original_path_m'], 1, 1e3)} | "
                    f"{_fmt(m['deviation_from_release_side_demos_m'], 1, 1e3)} | "
                    f"{_fmt(m['object_clearance_m'], 0, 1e3)} | "
                    f"{_fmt(m['release_to_grasp_s'])} | {SIDES[m['final_active']]} |")
        cross = base.get("cross_side", {})
        text = (
            "**Why generalization matters (single-DMP baselines).** The same pushes with one DMP, the "
            "plan generalized once at the start and never recomputed: *restarted* (held while pushed, "
            "restarted from the measured configuration on release: the old plan's shape from a new "
            "start) and *continued* (never held: it keeps running while the arm is pushed, the compliant "
            "arm is pulled towards it, the stiff arm back onto it after the release).\n\n"
            + "\n".join(lines) + "\n\n"
            "Object clearance: the smallest distance of the grasp point to the object's cylinder "
            f"before the final approach (farther than {100 * c.pregrasp_distance:.0f} cm from the grasp "
            "point; negative = inside); the fingers and links are not checked.\n\n")
        if {"generalized", "single_restart", "single_continue"} <= set(cross):
            g, r, k = cross["generalized"], cross["single_restart"], cross["single_continue"]
            text += (
                "Pushed across: the generalized movement starts from where the arm was left and follows "
                f"the left side's demonstrations ({_fmt(g['deviation_from_release_side_demos_m'], 0, 1e3)} mm "
                "from them on average) to a grasp from the left. The restarted single DMP is pulled back "
                f"to its old path ({_fmt(r['distance_to_original_path_m'], 0, 1e3)} mm from it on average): it "
                f"travels back across the object ({r['path_length_after_release_m']:.2f} m against "
                f"{g['path_length_after_release_m']:.2f} m) and grasps from the right; the DMP's goal is the "
                "right grasp posture, so it always gets there -- around the object only because its old path "
                "happens to pass above it. The continued single DMP keeps pulling the arm towards its plan "
                f"during the push: the same force moves it {k['push_displacement_m']:.2f} m instead of "
                f"{g['push_displacement_m']:.2f} m, and after the release it is back on the old path "
                f"({_fmt(k['distance_to_original_path_m'], 0, 1e3)} mm from it).")
        report.add_text(text)
        for push in base:
            report.add_figure(f"fig_iiwa_baseline_{push}", figure_baseline(training, runs, scenario=push),
                              caption=(f"{SCENARIO_TITLES[push]}: the paper's scheme (green) against a "
                                       "single DMP restarted (purple) or continued (brown)."))
    # ---- batch
    if b["runs"]:
        r = c.random_push
        report.add_text(
            f"**Randomized pushes.** {b['runs']} runs (batch seed {c.batch_seed}; each job draws from its "
            "own seed): a random start in a random side's region, one push at the palm, horizontal "
            f"direction uniform over the circle, elevation within +-{r.elevation_deg:g} deg, "
            f"{r.force_n[0]:g}-{r.force_n[1]:g} N, {r.duration_s[0]:g}-{r.duration_s[1]:g} s, starting "
            f"{r.t_start_s[0]:g}-{r.t_start_s[1]:g} s into the reach. "
            f"**Grasped: {b['grasped']} / {b['runs']}** (success rate {100 * b['success_rate']:.0f}%); "
            f"{b['triggered']} pushes exceeded the torque threshold (a push along the arm towards its "
            "base makes little joint torque: the stiff arm then just resists it); "
            f"{b['primitive_switched']} runs switched primitive; {b['mode_sequences_ok']} had exactly "
            "HIGH -> LOW -> HIGH"
            + (f"; {len(b['job_errors'])} jobs raised: "
               + "; ".join(f"job {e['job']}: {e['error']}" for e in b['job_errors'])
               if b["job_errors"] else "") + ".\n\n"
            "| quantity | median | mean | 90th pct. | max |\n|---|---|---|---|---|\n"
            + "\n".join(f"| {label} | {_fmt(s['median'], dg)} | {_fmt(s['mean'], dg)} | {_fmt(s['p90'], dg)} | "
                        f"{_fmt(s['max'], dg)} |" for label, s, dg in (
                            ("grasp-position error at closing (mm)", b["grasp_error_mm"], 2),
                            (f"error {c.settle_time:g} s after closing (mm)", b["final_error_mm"], 2),
                            ("push release -> grasp (s)", b["release_to_grasp_s"], 2),
                            ("peak interaction force, observer estimate (N)", b["peak_force_estimated_n"], 1),
                            ("peak applied push force (N)", b["peak_force_applied_n"], 1),
                            ("peak ||tau_ext|| estimate (N m)", b["peak_tau_ext_nm"], 1),
                            ("displacement by the push (m)", b["push_displacement_m"], 2),
                            ("peak joint speed / velocity limit, while pushed", b["peak_speed_ratio_pushed"], 2),
                            ("peak joint speed / velocity limit, while executing (HIGH)",
                             b["peak_speed_ratio_executing"], 2),
                            ("peak actuation / effort limit", b["peak_effort_ratio"], 2),
                            ("object clearance before the final approach (mm)", b["object_clearance_mm"], 0))) + "\n\n"
            "The grasp-position error is that of the grasp point when the gripper closes; after closing "
            "the DMP's tail (the forcing term is not zero yet at t = tau) still moves the point by a "
            "few mm (second row).")
        report.add_figure("fig_iiwa_random_pushes", figure_batch(scene, randoms), caption=(
            "Randomized pushes: grasp-point paths (green: grasped), and the distributions of the time "
            "from the release to the grasp, the grasp error, the estimated peak interaction force, the "
            "displacement by the push and the peak joint speed relative to the iiwa's limits."))
    load = numbers.get("machine_load", {})
    report.add_text(
        f"**Cost.** The {c.query_period:g} s query loop: {_fmt(ql['per_sample']['median'], 1)} us per "
        f"sampled query (median over {ql['per_sample']['n']} samples in all runs; mean "
        f"{_fmt(ql['per_sample']['mean'], 1)}, 99th pct. {_fmt(ql['p99'], 1)} us wall; thread CPU time "
        f"median {_fmt(ql['per_sample_cpu']['median'], 1)}, 99th pct. "
        f"{_fmt(ql['p99_cpu'], 1)} us: the wall-time tail is the process being "
        f"descheduled on the loaded machine), of which the MPG call `query_vector` "
        f"{_fmt(ql['mpg_call']['median'], 1)} us; the same call in a tight loop (warm caches) "
        f"{_fmt(ql['hot_loop_mpg_call']['median'], 1)} us -- once every {c.query_period:g} s the "
        "caches are cold. The whole sample is "
        f"{1e-6 * ql['per_sample']['median'] / c.query_period * 100:.2f}% of the period "
        f"(N = {loo['chosen_n_basis']}, {d['per_side'][0]} examples, 7 joints). Real-time factor of the whole diagram "
        f"(1 ms plant, explicit Euler, {len([k for k in runs]) + b['runs']} runs in "
        f"{b['processes']} processes): median {_fmt(rtf['wall']['median'])} (min "
        f"{_fmt(rtf['wall']['min'])}, max {_fmt(rtf['wall']['max'])}) per wall-clock second, "
        f"{_fmt(rtf['cpu']['median'])} per CPU second; machine load average "
        f"{_fmt(load.get('before', [np.nan])[0], 1)} before, {_fmt(load.get('after', [np.nan])[0], 1)} after "
        f"on {load.get('cpus', '?')} CPUs (other jobs share the machine).")
    _notes(report, numbers, c)
    # ---- comparison rows
    cross = scen.get("cross_side")
    report.add_comparison_row("demonstrations", "144 kinesthetic (72 right, 72 left)",
                              f"{sum(d['per_side'])} synthesized ({d['per_side'][0]} + {d['per_side'][1]})",
                              "joint-space DMPs, queries = Cartesian start points")
    report.add_comparison_row("N (leave-one-out)", "not given for 3.3", str(loo["chosen_n_basis"]),
                              f"LOO over {loo['n_basis']}")
    if cross:
        report.add_comparison_row("pushed across -> other primitive, grasp", "yes (Figs. 15-17)",
                                  f"{SIDES[cross['start_side']]} -> {SIDES[cross['final_active']]}, "
                                  f"grasped {cross['grasped']}", "scenario cross_side")
    if b["runs"]:
        report.add_comparison_row("grasp under random pushes", "grasped (qualitative)",
                                  f"{b['grasped']}/{b['runs']}",
                                  f"median error {_fmt(b['grasp_error_mm']['median'])} mm, release -> grasp "
                                  f"{_fmt(b['release_to_grasp_s']['median'])} s")
    report.add_comparison_row("re-generalization period", "0.03 s", f"{c.query_period:g} s, "
                              f"{_fmt(ql['per_sample']['median'], 1)} us per query", "in the closed loop")
    report.add_comparison_row("real-time factor (3.3 diagram)", "real time on the robot",
                              _fmt(rtf["wall"]["median"]), "simulated s per wall s, median")


def _notes(report: "Report", numbers: dict, config: IiwaSwitchingConfig) -> None:
    b = numbers["batch"]
    items = [
        "**Robot and data.** KUKA LWR with a BarrettHand and 144 kinesthetic demonstrations in the "
        "paper; here our iiwa 14 model with a rigid two-finger gripper and synthesized demonstrations "
        "(the paper's data are not available). The gripper closing is a logged flag: no contact or "
        "object dynamics are simulated, and the object is only geometry for the figures.",
        "**Inverse kinematics.** The demonstrations are converted by position-only IK of the grasp point "
        "with a posture rule per side (the paper's were recorded in joint space). The grasp orientation "
        "is exact only at the grasp (the posture); along the way it follows the posture rule.",
        "**Goals.** Every demonstration of a side ends in the same grasp posture, so the generalized goal "
        "is that posture exactly and a grasp is reached from wherever the arm is released (all runs "
        "grasped). What generalization changes is the path: a movement shaped like the demonstrations "
        "from where the arm is (the single-DMP baselines return to their old path).",
        "**Reshaping.** A movement started in the other side's primitive starts from the measured "
        "configuration, which is in the first side's family; the DMP's critically damped transient "
        "(time constant tau / 24) reshapes it within about 0.3 s. Executing (HIGH), joint speeds "
        f"reached {_fmt(b['peak_speed_ratio_executing']['max'])} x the iiwa's velocity limits "
        f"({b['over_speed_limit_executing']} of {b['runs']} random runs above 1x, "
        f"{b['over_speed_limit_executing_switched']} of them after a switch of primitive; the restart "
        "from a configuration that is not the generalized start y0 makes the same kind of transient "
        "on the same side, smaller). While pushed the push itself moves the free arm at up to "
        f"{_fmt(b['peak_speed_ratio_pushed']['max'])} x. The simulated plant does not enforce velocity "
        "limits; a real arm would need the restart slowed down (e.g. a longer tau for the first "
        "movement after a switch). The paper does not report joint speeds.",
        "**Stiffness while pushed.** While LOW the DMP is held at the measured configuration, so the "
        "arm has no stiffness towards any plan, only damping and gravity compensation (the paper: "
        "'compliant enough to move in the direction of perturbation'); a push therefore moves it "
        "freely, and the displacement depends on the force and its duration only.",
        "**Queries far from the data.** A push can carry the end effector outside the region of the "
        "demonstrated starts; the query is clamped to that region grown by "
        f"{100 * config.query_margin:.0f} cm before the GPR is asked (far from its data a GPR returns its prior mean). The paper does "
        "not say what it does there.",
        "**Interaction force.** The pushes are prescribed forces on the palm (PerturbationSource), "
        "not a position-controlled hand, so the peak interaction force is the push itself; the "
        "observer's estimate (least-squares force at the push point from the estimated joint "
        "torques) recovers it to about 1%. A person who pushes the compliant arm feels only its "
        "damping; a stiff arm (the continued single DMP) moves less under the same force.",
        "**Timing.** The query cost and real-time factor are wall-clock measurements on a shared 2-core "
        "machine; the CPU-time real-time factor is less sensitive to other load.",
    ]
    report.add_text("**Differences from the paper and their reasons.**\n\n"
                    + "\n".join(f"* {item}" for item in items))


def default_config_path():
    """``scenarios/configs/iiwa_switching.yaml`` of the checkout this module is in (None if
    there is none, e.g. installed)."""
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / "scenarios" / "configs" / "iiwa_switching.yaml"
    return path if path.is_file() else None


def load_config(path=None, *, full: bool = False) -> IiwaSwitchingConfig:
    """The config from ``path`` (its ``quick`` / ``full`` entry if it has them, else the whole
    file), by default :func:`default_config_path`; the built-in quick / full defaults when
    there is no file."""
    from drake_dmp.experiments import load_sized_config

    if path is None:
        config = load_sized_config(IiwaSwitchingConfig, default_config_path(), full=full, required=False)
    else:
        config = load_sized_config(IiwaSwitchingConfig, path, full=full)
    config.validate()
    return config
