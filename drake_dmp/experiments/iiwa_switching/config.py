"""The configuration of the Sec. 3.3 experiment and the names it uses (sides, variants, kinds of run)."""

import json
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.yaml import yaml_load_typed

from drake_dmp import resources
from drake_dmp._validate import check_fields, is_integer
from drake_dmp.experiments import load_sized_config
from drake_dmp.systems.control import StiffnessSwitcherConfig
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems.grasp_sequence import GraspSequenceConfig

__all__ = ["SIDES", "RIGHT", "LEFT", "VARIANTS", "FAMILIES", "FAMILY_TITLES", "PushRanges", "CampaignConfig",
           "IiwaSwitchingConfig", "config_from_dict", "load_config", "side_sign"]

#: Primitive 0 is the right side of the object (y < 0 in the object frame O, whose axes are the
#: world's: the robot's right when it faces +x), 1 the left side.
SIDES = ("right", "left")
RIGHT, LEFT = 0, 1

#: The variants of the loop compared in the campaign (``builders.SWITCHING_VARIANTS``): ``generalized`` (the paper's
#: scheme: a new movement every query period while pushed, from the MPG of the side the hand is on; restarted from
#: the measured configuration on release), ``single_restart`` (one DMP generalized at the start, held while pushed,
#: restarted on release), ``single_continue`` (the same plan, never held), ``goal_only`` (that DMP with zero
#: weights: its goal attractor only).
VARIANTS = ("generalized", "single_restart", "single_continue", "goal_only")
#: The kinds of run of the campaign: pushed across to the other side, pushed but staying on the start's side, none.
FAMILIES = ("cross_side", "same_side", "no_push")
FAMILY_TITLES = {"cross_side": "pushed across to the other side", "same_side": "pushed, staying on the same side",
                 "no_push": "no push"}


def side_sign(side: int) -> float:
    """-1 for the right side (y < 0 in O), +1 for the left."""
    return -1.0 if side == RIGHT else 1.0


def _l(*values):
    return field(default_factory=lambda: list(values))


@dataclass
class PushRanges:
    """Random pushes of one family, uniform in each range: ``force_n`` (N; scaled up where needed so that the push
    crosses the switching threshold, see ``CampaignConfig.threshold_margin``), ``duration_s``, ``t_start_s``,
    the direction's azimuth in ``azimuth_deg`` from the family's direction (cross_side: towards the other side,
    same_side: away from the object's x-z plane; positive towards +x, away from the robot) and its elevation in
    ``elevation_deg``, the point on the last link
    ``point_z`` m along its axis (0.08: the palm), ramps ``ramp_s``. With ``across_m`` (> 0) the push is sized by
    distance, not by time: it ends once its point is that far (drawn from the range) beyond the object's x-z plane on
    the side it pushes towards, and ``duration_s`` is its timeout; [0, 0]: it ends at its drawn duration."""

    force_n: list[float] = _l(30.0, 40.0)
    duration_s: list[float] = _l(0.5, 0.8)
    t_start_s: list[float] = _l(0.2, 0.8)
    azimuth_deg: list[float] = _l(-20.0, 20.0)
    elevation_deg: list[float] = _l(0.0, 10.0)
    point_z: list[float] = _l(0.0, 0.08)
    ramp_s: float = 0.05
    up_s: list[float] = _l(0.25, 0.35)  # a guided push: first straight up this long, then the push above,
    down_s: list[float] = _l(0.4, 0.55)  # then straight down this long (the legs overlap by a ramp; 0: no leg)
    across_m: list[float] = _l(0.0, 0.0)  # the push ends this far across (m; 0: at its duration)


@dataclass
class CampaignConfig:
    """The campaign: every variant on the same starts and pushes (seeded by (``seed``, family, index)).
    ``threshold_margin``: each push is scaled so that the external torque it makes at the planned configuration at
    its full force, ||w o J^T F||, is at least this many times the switcher's threshold; ``figure_runs``: the
    cross-side index whose runs keep their full logs (figures, Meshcat replay)."""

    variants: list[str] = _l(*VARIANTS)
    cross_side_runs: int = 4
    same_side_runs: int = 1
    no_push_runs: int = 1
    seed: int = 2  # 1 until the pushes were sized by distance (its runs diagnosed the time-sized pushes)
    start_inset: float = 0.03
    threshold_margin: float = 1.5
    cross_side: PushRanges = field(default_factory=lambda: PushRanges(duration_s=[1.5, 1.5], across_m=[0.15, 0.30]))
    same_side: PushRanges = field(default_factory=lambda: PushRanges(
        force_n=[15.0, 30.0], duration_s=[0.3, 0.6], azimuth_deg=[-45.0, 45.0], elevation_deg=[0.0, 30.0],
        up_s=[0.0, 0.0], down_s=[0.0, 0.0]))
    figure_run: int = 0
    demo_replays: int = 2  # demonstrations replayed in the contact simulation (the others: geometry check only)


@dataclass
class IiwaSwitchingConfig:
    """The Sec. 3.3 experiment (``drake_dmp/configs/iiwa_switching.yaml``: ``quick``, ``full``). Metres, degrees, s;
    "in O": in the object frame (origin ``p_WO``, the object's centre in the scenario, world axes), y the distance
    from its x-z plane (mirrored right). The station -- arm, gripper, table, object, the arm's inexact model and
    torque noise, the grasp's outcome rules -- is the ``scenario`` (:func:`drake_dmp.station.load_scenario`)."""

    # ---- scene
    scenario: str = "grasp_station"  # a shipped scenario's name or the path of a scenario file
    approach_angle_deg: float = 45.0  # gripper approach axis within this of +y (right) / -y (left) at the grasp
    pregrasp_distance: float = 0.10  # length of the straight final approach along that axis
    side_waypoint: list[float] = _l(0.0, 0.20, 0.0)  # in O, y mirrored per side: beside the object, at its height
    approach_blend: float = 0.08
    # ---- demonstrations
    grid_shape: list[int] = _l(4, 6, 3)  # start points per side (x, |y|, z) in region_lo .. region_hi (in O)
    region_lo: list[float] = _l(-0.10, 0.15, 0.0)  # beside the object, from its centre's height to 10 cm above
    region_hi: list[float] = _l(0.10, 0.40, 0.10)
    duration_offset: float = 1.6  # T = (offset + per_metre * path length)(1 + U(-jitter, jitter))
    duration_per_metre: float = 2.5
    duration_jitter: float = 0.03
    deviation: float = 0.005  # amplitude (m) of the smooth random deviation of each path
    sample_rate: float = 500.0  # joint samples per second (the DMPs are encoded from them)
    ik_rate: float = 100.0  # IK along each path at this rate, then a clamped cubic spline
    ik_posture_gain: float = 0.8
    ik_coarse_step: float = 0.02
    seed: int = 0  # of the deviations, durations and GPR restarts
    # ---- DMP and GPR
    n_basis: list[int] = _l(10, 18, 27)  # leave-one-out candidates (smallest within loo_tolerance of the best)
    loo_tolerance: float = 0.05
    gpr_restarts: int = 2
    # ---- closed loop
    query_period: float = 0.03
    selector_hysteresis: float = 0.03  # the side changes this far past the object's x-z plane
    query_margin: float = 0.05  # queries are clamped to the side's region grown by this
    switcher: StiffnessSwitcherConfig = field(default_factory=default_iiwa_switcher_config)
    # Close at the end of the reach (the gripper's command: the width between the pads, m), lift, hold.
    grasp: GraspSequenceConfig = field(default_factory=lambda: GraspSequenceConfig(open_command=0.10,
                                                                                   closed_command=0.0))
    push_body: str = "iiwa_link_7"  # pushes act on this body of the arm ...
    push_point: list[float] = _l(0.0, 0.0, 0.08)  # ... at this point of it (the palm), as a person pushes the hand
    max_time: float = 12.0  # a run without an outcome by then: timeout
    log_period: float = 0.002
    # ---- campaign
    campaign: CampaignConfig = field(default_factory=CampaignConfig)
    processes: int = 2

    @classmethod
    def full(cls) -> "IiwaSwitchingConfig":
        return cls(n_basis=[6, 10, 14, 18, 22, 27, 34], campaign=CampaignConfig(
            cross_side_runs=100, same_side_runs=25, no_push_runs=10, demo_replays=144))

    def validate(self) -> None:
        kind, c = "IiwaSwitchingConfig", self.campaign
        check_fields(
            self, vectors={name: 3 for name in ("side_waypoint", "region_lo", "region_hi", "push_point")},
            positive=("pregrasp_distance", "approach_blend", "duration_per_metre", "sample_rate", "ik_rate",
                      "ik_coarse_step", "query_period", "max_time", "log_period"),
            non_negative=("duration_offset", "duration_jitter", "deviation", "selector_hysteresis",
                          "query_margin"),
            at_least={"processes": 0})
        self.grasp.validate()
        if len(self.grid_shape) != 3 or not all(is_integer(k) and k >= 1 for k in self.grid_shape):
            raise ValueError(f"{kind}.grid_shape must be 3 positive integers, got {self.grid_shape}")
        if np.any(np.asarray(self.region_hi) < np.asarray(self.region_lo)):
            raise ValueError(f"{kind}.region_hi must be >= region_lo")
        if self.region_lo[1] <= self.selector_hysteresis:
            raise ValueError(f"{kind}.region_lo[1] (the |y| nearest the object) must exceed selector_hysteresis")
        if not 0 < self.approach_angle_deg < 90:
            raise ValueError(f"{kind}.approach_angle_deg must be in (0, 90)")
        if not self.n_basis or not all(is_integer(n) and n >= 2 for n in self.n_basis):
            raise ValueError(f"{kind}.n_basis must be integers >= 2, got {self.n_basis}")
        if bad := [v for v in c.variants if v not in VARIANTS] or not c.variants:
            raise ValueError(f"CampaignConfig.variants: unknown or none {bad or c.variants}; choose from {list(VARIANTS)}")
        check_fields(c, positive=("threshold_margin",), non_negative=("start_inset",),
                     at_least={"cross_side_runs": 0, "same_side_runs": 0, "no_push_runs": 0, "figure_run": 0,
                               "demo_replays": 0})
        for family in ("cross_side", "same_side"):
            r = getattr(c, family)
            for name in ("force_n", "duration_s", "t_start_s", "azimuth_deg", "elevation_deg", "point_z", "up_s",
                         "down_s", "across_m"):
                lo_hi = getattr(r, name)
                if len(lo_hi) != 2 or not lo_hi[0] <= lo_hi[1] or (name not in ("azimuth_deg", "elevation_deg") and lo_hi[0] < 0):
                    raise ValueError(f"CampaignConfig.{family}.{name} must be [lo, hi] with lo <= hi (>= 0), "
                                     f"got {lo_hi}")
            shortest = min([r.duration_s[0]] + [leg[0] for leg in (r.up_s, r.down_s) if leg[1] > 0])
            if 2 * r.ramp_s > shortest:
                raise ValueError(f"CampaignConfig.{family}.ramp_s must be at most half the shortest duration (of a leg)")


def config_from_dict(data: dict) -> IiwaSwitchingConfig:
    """The config back from ``dataclasses.asdict`` (an :class:`ExperimentResult`'s ``config``), through pydrake's
    typed YAML loader (nested configs included)."""
    return yaml_load_typed(schema=IiwaSwitchingConfig, data=json.dumps(data))


def load_config(path=None, *, full: bool = False) -> IiwaSwitchingConfig:
    """The config from ``path`` (its ``quick`` / ``full`` entry if it has them), by default this
    shipped ``drake_dmp/configs/iiwa_switching.yaml`` (:func:`drake_dmp.resources.config_path`)."""
    default = resources.config_path("iiwa_switching")
    config = load_sized_config(IiwaSwitchingConfig, default if path is None else path, full=full,
                               required=True)
    config.validate()
    return config
