"""The fixed geometry of Sec. 3.3 and the synthesized demonstrations.

The object O is a vertical cylinder whose centre ``p_WO`` is the grasp point (the iiwa's base
at the world origin); its frame has the world's axes. Right = y < 0 in O (primitive 0), left =
y > 0 (primitive 1). Each side's grasp posture is solved once by Drake's InverseKinematics: the
grasp point at p_WO, the gripper's approach axis within ``approach_angle_deg`` of +y (right) /
-y (left), closest to the iiwa's nominal posture. The pre-grasp point is
``pregrasp_distance`` back along the approach axis.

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
the start point. The grasp orientation is exact at the grasp only (position IK); joint 7,
which does not move the grasp point, stays at the posture. The forward kinematics and Jacobian
are :class:`drake_dmp.kinematics.SerialChainKinematics` of the grasp frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.experiments.iiwa_switching.config import LEFT, RIGHT, SIDES, IiwaSwitchingConfig, side_sign
from drake_dmp.grids import lattice
from drake_dmp.kinematics import SerialChainKinematics, solve_position_ik, track_path_ik
from drake_dmp.minjerk import minimum_jerk_profile

__all__ = ["PUSH_BODY", "PUSH_POINT", "SCENARIO_START_O", "Demonstration", "Scene", "database", "make_push",
           "scenario_start", "start_configuration"]

PUSH_BODY = "iiwa_link_7"
PUSH_POINT = (0.0, 0.0, 0.08)
"""Pushes act on the last link at the gripper's palm (8 cm along its axis), as a person would
push the hand."""

SCENARIO_START_O = (-0.05, -0.30, 0.30)
"""The scenarios start at this point of the right side's training region (in O)."""


def make_push(*, t_start: float, duration: float, force_W, ramp: float = 0.05):
    """A push at the palm (:data:`PUSH_BODY`, :data:`PUSH_POINT`), force in world (N)."""
    from drake_dmp.systems.sources import PushConfig
    return PushConfig(body_name=PUSH_BODY, t_start=float(t_start), duration=float(duration),
                      force_W=[float(f) for f in force_W], p_BoBq_B=list(PUSH_POINT), ramp=float(ramp))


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
    pre-grasp points and waypoints, and the arm's kinematics (``kin``: the grasp point's
    :class:`~drake_dmp.kinematics.SerialChainKinematics`)."""

    def __init__(self, config: IiwaSwitchingConfig):
        from pydrake.multibody.plant import MultibodyPlant

        from drake_dmp import robots

        self.config = config
        self.plant = MultibodyPlant(0.0)
        robots.add_iiwa(self.plant)
        self.plant.Finalize()
        self.kin = SerialChainKinematics(self.plant, frame_name=robots.IIWA_GRASP_FRAME)
        self.p_WO = np.asarray(config.p_WO, dtype=float)
        self.grasp_point = self.p_WO.copy()
        self.grasp_postures = [self._grasp_posture(side) for side in (RIGHT, LEFT)]
        self.approach_axes = [self.kin.frame_axis(q) for q in self.grasp_postures]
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

        plant = self.plant
        nominal = np.asarray(robots.IIWA_NOMINAL_POSITIONS)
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
        lo, hi = self.regions[side]
        return lattice(lo, hi, self.config.grid_shape)

    def path(self, side: int, start, *, rng) -> tuple[np.ndarray, np.ndarray]:
        """A dense (arc-length resolved) path from ``start`` around the object to the grasp:
        a cubic Bezier from the start towards the side waypoint, arriving at the pre-grasp
        along the approach axis, with a smooth random deviation (zero value and slope at both
        of its ends), then the straight final approach to the grasp point. Returns (points
        (n, 3), arc length at each point (n,))."""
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
        s = minimum_jerk_profile(t_ik / duration)[0] * length
        path = np.column_stack([np.interp(s, arc, points[:, j]) for j in range(3)])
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

    def push_point_jacobians(self, q: np.ndarray) -> np.ndarray:
        """Translational Jacobians (n, 3, 7) of the push point for joint samples q (n, 7), from
        the plant."""
        from pydrake.multibody.tree import JacobianWrtVariable

        plant = self.plant
        context = plant.CreateDefaultContext()
        frame = plant.GetFrameByName(PUSH_BODY)
        out = np.empty((len(q), 3, plant.num_velocities()))
        for i, qi in enumerate(q):
            plant.SetPositions(context, qi)
            out[i] = plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kV, frame, np.asarray(PUSH_POINT), plant.world_frame(),
                plant.world_frame())
        return out


def database(demos: list[Demonstration]) -> TrajectoryDatabase:
    """Joint-space examples; the query of each is its Cartesian start point."""
    return TrajectoryDatabase([Example(query=d.start, t=d.t, y=d.q, yd=d.qd, ydd=d.qdd,
                                       label=SIDES[d.side]) for d in demos])


def scenario_start(scene: Scene) -> np.ndarray:
    """Where the scenarios start (:data:`SCENARIO_START_O`, in world)."""
    return scene.p_WO + np.asarray(SCENARIO_START_O)


def start_configuration(scene: Scene, p_start) -> np.ndarray:
    """The arm's start: the posture rule of the start's side at the start point (how the
    demonstrations start)."""
    rest = scene.grasp_postures[int(scene.side_of(p_start))]
    q = solve_position_ik(np.asarray(p_start, float), fk=scene.kin.fk, jacobian=scene.kin.jacobian,
                          theta_init=rest, theta_rest=rest, limits=scene.kin.limits,
                          posture_gain=scene.config.ik_posture_gain)
    q[scene.fixed_joints] = rest[scene.fixed_joints]
    return q
