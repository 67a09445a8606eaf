"""The fixed geometry of Sec. 3.3 (:class:`Scene`) and the synthesized demonstrations.

The object O is a vertical cylinder centred at the grasp point ``p_WO`` (world axes); right: y < 0 in
O (primitive 0). A demonstration (seeded by (seed, side, index)): a Bezier path with a smooth random
deviation around the object, the straight final approach, minimum-jerk timing, the IK of
:mod:`drake_dmp.kinematics` with a posture rule towards the side's grasp posture, a cubic spline.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from scipy.interpolate import CubicSpline

from drake_dmp import robots, station
from drake_dmp.database import Example, TrajectoryDatabase
from drake_dmp.experiments.iiwa_switching.config import LEFT, RIGHT, SIDES, IiwaSwitchingConfig, side_sign
from drake_dmp.grids import lattice
from drake_dmp.kinematics import SerialChainKinematics, grasp_posture_ik, solve_position_ik, track_path_ik
from drake_dmp.minjerk import minimum_jerk_profile
from drake_dmp.systems.sources import PushConfig

__all__ = ["PUSH_BODY", "PUSH_POINT", "SCENARIO_START_O", "Demonstration", "Scene", "database", "make_push",
           "scenario_start", "start_configuration"]

#: Pushes act on the last link at the gripper's palm (8 cm along its axis), as a person would push the hand.
PUSH_BODY, PUSH_POINT = "iiwa_link_7", (0.0, 0.0, 0.08)
#: The scenarios start at this point of the right side's training region (in O).
SCENARIO_START_O = (-0.05, -0.30, 0.30)


def make_push(*, t_start: float, duration: float, force_W, ramp: float = 0.05, point=PUSH_POINT,
              body: str = PUSH_BODY, end_normal_W=(0.0, 0.0, 0.0), end_offset: float = 0.0,
              follows_previous: bool = False):
    """A push at ``point`` of ``body`` (default the last link's palm: :data:`PUSH_BODY`, :data:`PUSH_POINT`), force in
    world (N); with a unit ``end_normal_W`` it ends once that point is beyond the plane n . p_W >= ``end_offset``
    (``duration``: the timeout); ``follows_previous``: it moves with the end of the previous push
    (:class:`~drake_dmp.systems.sources.PushConfig`)."""
    return PushConfig(body_name=str(body), t_start=float(t_start), duration=float(duration),
                      force_W=[float(f) for f in force_W], p_BoBq_B=[float(v) for v in point], ramp=float(ramp),
                      end_normal_W=[float(v) for v in end_normal_W], end_offset=float(end_offset),
                      follows_previous=bool(follows_previous))


@dataclass
class Demonstration:
    """The start point (query) and the joint trajectory at the sample rate."""

    side: int
    start: np.ndarray
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    ik_residual: float  # m, of the IK along the path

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
    """The ``scenario`` (the station, :func:`drake_dmp.station.load_scenario` of ``config.scenario`` unless given)
    and what the demonstrations need of it: the ``object`` (:class:`~drake_dmp.station.GraspObject`), its centre
    ``p_WO`` (the grasp point), each side's grasp posture, approach axis, pre-grasp point, waypoint and start
    region, and ``kin``: the grasp point's :class:`~drake_dmp.kinematics.SerialChainKinematics`."""

    def __init__(self, config: IiwaSwitchingConfig, *, scenario=None):
        self.config, self.plant = config, MultibodyPlant(0.0)
        self.scenario = station.load_scenario(config.scenario) if scenario is None else scenario
        self.object = station.grasp_object(self.scenario)
        robots.add_iiwa(self.plant)
        self.plant.Finalize()
        self.kin = SerialChainKinematics(self.plant, frame_name=robots.IIWA_GRASP_FRAME)
        self.p_WO, self.grasp_point = self.object.p_WO.copy(), self.object.p_WO.copy()
        # Closest to the nominal posture, the approach axis within approach_angle_deg of +y (right) / -y (left).
        self.grasp_postures = [grasp_posture_ik(
            self.plant, frame_name=robots.IIWA_GRASP_FRAME, p_WQ=self.p_WO, axis_F=[1.0, 0.0, 0.0],
            direction_W=[0.0, -side_sign(s), 0.0], max_angle=math.radians(config.approach_angle_deg),
            q_nominal=robots.IIWA_NOMINAL_POSITIONS, kin=self.kin) for s in (RIGHT, LEFT)]
        self.grasp_postures = [self._level_fingers(q) for q in self.grasp_postures]
        self.approach_axes = [self.kin.frame_axis(q) for q in self.grasp_postures]
        self.fixed_joints = np.flatnonzero(np.abs(self.kin.jacobian(self.grasp_postures[RIGHT])).max(axis=0) < 1e-12)
        self.pregrasp = [self.grasp_point - config.pregrasp_distance * a for a in self.approach_axes]
        w = np.asarray(config.side_waypoint, dtype=float)
        self.waypoints = [self.p_WO + w * [1.0, side_sign(s), 1.0] for s in (RIGHT, LEFT)]
        lo, hi, y = np.asarray(config.region_lo, float), np.asarray(config.region_hi, float), [False, True, False]
        self.regions = [(self.p_WO + np.where(y, -hi, lo), self.p_WO + np.where(y, -lo, hi)),  # (lo, hi) per side
                        (self.p_WO + lo, self.p_WO + hi)]

    def _level_fingers(self, q) -> np.ndarray:
        """``q`` with the last joint (a roll about the approach axis: it does not move the grasp point) turned so that
        the fingers close horizontally (the grasp frame's y, the closing axis, has no world-z component): they
        straddle the vertical cylinder. Of the two solutions the one nearer q7 = 0."""
        q = np.array(q, dtype=float)

        def closing_z(q7):
            return float(self.kin.frame_axis(np.r_[q[:6], q7], axis=(0.0, 1.0, 0.0))[2])

        # The closing axis turns about the approach axis with q7: its z is A cos(q7 - q7_0) + B sin(q7 - q7_0).
        a, b = closing_z(q[6]), closing_z(q[6] + 0.5 * math.pi)
        theta = math.atan2(-a, b)
        lo, hi = self.kin.lower[6], self.kin.upper[6]
        options = [q[6] + theta + k * math.pi for k in (-2, -1, 0, 1, 2)]
        q[6] = min((v for v in options if lo <= v <= hi), key=abs)
        if abs(closing_z(q[6])) > 1e-9:  # pragma: no cover (a revolute last joint about the approach axis)
            raise ValueError(f"Scene: the last joint cannot level the fingers (closing axis z = {closing_z(q[6])})")
        return q

    def summary(self) -> dict:
        """What a report needs of the scene (saved with the results): the scenario's name, the object, the
        station's time step and contact model, the gripper, the arm's model error and torque noise, the outcome
        rules."""
        s, pads = self.scenario, station.gripper_open_width(self.scenario)
        return {"scenario": str(self.config.scenario), "p_WO": self.p_WO.tolist(), "object_radius": self.object.radius,
                "object_height": self.object.height, "object_mass": self.object.mass,
                "time_step": s.plant_config.time_step, "contact_model": s.plant_config.contact_model,
                "gripper_open_width": pads, "squeeze_force": s.gripper.squeeze_force,
                "link_mass_error": s.arm.control_model.link_mass_error,
                "gripper_mass_known": s.arm.control_model.gripper_mass_known,
                "torque_noise_std": s.arm.torque_noise.std, "outcome": dataclasses.asdict(s.grasp.outcome)}

    def side_of(self, p_W) -> np.ndarray:
        """RIGHT (0) where y < 0 in O, else LEFT (1); vectorized over (..., 3)."""
        return np.where(np.asarray(p_W)[..., 1] - self.p_WO[1] < 0.0, RIGHT, LEFT)

    def start_points(self, side: int) -> np.ndarray:
        lo, hi = self.regions[side]
        return lattice(lo, hi, self.config.grid_shape)

    def path(self, side: int, start, *, rng) -> tuple[np.ndarray, np.ndarray]:
        """(points (n, 3), arc length (n,)): a Bezier from ``start`` by the side waypoint to the pre-grasp point
        along the approach axis, a smooth deviation (zero value and slope at the ends), the final approach."""
        c, pre = self.config, self.pregrasp[side]
        u = np.linspace(0.0, 1.0, 2001)
        curve = _bezier(np.stack([np.asarray(start, float), self.waypoints[side],
                                  pre - c.approach_blend * self.approach_axes[side], pre]), u)
        if c.deviation > 0:
            a1, a2 = rng.uniform(-1.0, 1.0, size=(2, 3)) * c.deviation
            window = np.sin(np.pi * u) ** 2
            curve = curve + window[:, None] * (a1 + np.sin(2 * np.pi * u)[:, None] * a2)
        line = pre + np.linspace(0.0, 1.0, 201)[1:, None] * (self.grasp_point - pre)
        points = np.vstack([curve, line])
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
        return points, arc

    def demonstration(self, side: int, start, *, rng) -> Demonstration:
        """Min-jerk timing of :meth:`path`; IK at ``ik_rate`` (the side's posture rule, warm-started
        along the path); a clamped cubic spline at ``sample_rate``."""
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
        # Joints that do not move the grasp point (joint 7) stay at the posture exactly: the IK's
        # 1e-10 rad round-off would be pure noise in the GPR's standardized outputs.
        q_ik[:, self.fixed_joints] = rest[self.fixed_joints]
        spline = CubicSpline(t_ik, q_ik, bc_type="clamped")
        t = np.linspace(0.0, duration, int(round(duration * c.sample_rate)) + 1)
        residual = float(np.max(np.linalg.norm(self.kin.fk(q_ik) - path, axis=1)))
        return Demonstration(side=side, start=path[0].copy(), t=t, q=spline(t), qd=spline(t, 1),
                             qdd=spline(t, 2), ik_residual=residual)

    def demonstrations(self, side: int) -> list[Demonstration]:
        """The side's demonstrations, each with its own generator seeded by (seed, side, i)."""
        return [self.demonstration(side, start, rng=np.random.default_rng([self.config.seed, side, i]))
                for i, start in enumerate(self.start_points(side))]


def database(demos: list[Demonstration]) -> TrajectoryDatabase:
    """Joint-space examples; the query of each is its Cartesian start point."""
    return TrajectoryDatabase([Example(query=d.start, t=d.t, y=d.q, yd=d.qd, ydd=d.qdd,
                                       label=SIDES[d.side]) for d in demos])


def scenario_start(scene: Scene) -> np.ndarray:
    """Where the scenarios start (:data:`SCENARIO_START_O`, in world)."""
    return scene.p_WO + np.asarray(SCENARIO_START_O)


def start_configuration(scene: Scene, p_start) -> np.ndarray:
    """The arm's start: the posture rule of the start's side at ``p_start`` (as the demonstrations)."""
    rest = scene.grasp_postures[int(scene.side_of(p_start))]
    q = solve_position_ik(np.asarray(p_start, float), fk=scene.kin.fk, jacobian=scene.kin.jacobian,
                          theta_init=rest, theta_rest=rest, limits=scene.kin.limits,
                          posture_gain=scene.config.ik_posture_gain)
    q[scene.fixed_joints] = rest[scene.fixed_joints]
    return q
