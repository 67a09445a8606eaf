"""The configuration of the Sec. 3.3 experiment and the names it uses (sides, scenarios, variants)."""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_dmp._validate import check_fields, is_integer

__all__ = ["SIDES", "RIGHT", "LEFT", "SCENARIOS", "SCENARIO_TITLES", "VARIANTS", "ScenarioPush", "RandomPushRanges",
           "IiwaSwitchingConfig", "config_from_dict", "load_config", "side_sign"]

#: Primitive 0 is the right side of the object (y < 0 in the object frame O, whose axes are the
#: world's: the robot's right when it faces +x), 1 the left side.
SIDES = ("right", "left")
RIGHT, LEFT = 0, 1

#: The scripted scenarios (their pushes: ``IiwaSwitchingConfig.scenario_pushes``).
SCENARIOS = ("no_push", "same_side", "cross_side", "two_pushes", "final_approach")
SCENARIO_TITLES = {"no_push": "no push", "same_side": "a push that stays on the same side",
                   "cross_side": "a push across to the other side", "two_pushes": "two pushes in a row",
                   "final_approach": "a push during the final approach"}

#: ``generalized``: the paper's scheme (a new movement every query period while pushed, from
#: the side's MPG; restarted from the measured configuration on release). ``single_restart``:
#: one DMP generalized at the start, never recomputed, held while pushed and restarted on
#: release. ``single_continue``: the same plan, never held (it runs on while the arm is pushed).
VARIANTS = ("generalized", "single_restart", "single_continue")


def side_sign(side: int) -> float:
    """-1 for the right side (y < 0 in O), +1 for the left."""
    return -1.0 if side == RIGHT else 1.0


def _l(*values):
    return field(default_factory=lambda: list(values))


@dataclass
class ScenarioPush:
    """A scripted push at the palm: ``force_W`` (N, world) from ``t_start`` + ``t_start_tau`` x tau
    (s; tau: the duration of the plan generalized at the start) for ``duration`` s."""

    force_W: list[float] = _l(0.0, 0.0, 0.0)
    t_start: float = 0.0
    duration: float = 0.5
    t_start_tau: float = 0.0


def _pushes(*pushes):  # (force_W, t_start, duration[, t_start_tau]) each
    return [ScenarioPush(list(f), t, d, *tau) for f, t, d, *tau in pushes]


_SCENARIO_PUSHES = {
    "no_push": [], "same_side": [([0.0, -20.0, 8.0], 0.6, 0.6)],  # outwards and up: stays on the right
    "cross_side": [([0.0, 25.0, 0.0], 0.6, 0.6)],  # to the left, over the object
    "two_pushes": [([0.0, -15.0, 0.0], 0.5, 0.4), ([0.0, 30.0, 0.0], 2.0, 0.8)],  # out, then across
    "final_approach": [([-15.0, -5.0, 15.0], 0.0, 0.5, 0.75)]}  # back, out and up near the end


@dataclass
class RandomPushRanges:
    """The randomized pushes, uniform in each range: a start ``start_inset`` inside a random side's region, one push
    at the palm, any azimuth, elevation within +-``elevation_deg``, ``force_n``, ``duration_s`` (ramps ``ramp_s``)."""

    force_n: list[float] = _l(15.0, 30.0)
    duration_s: list[float] = _l(0.3, 0.8)
    t_start_s: list[float] = _l(0.2, 1.6)
    elevation_deg: float = 20.0
    ramp_s: float = 0.05
    start_inset: float = 0.03


@dataclass
class IiwaSwitchingConfig:
    """The Sec. 3.3 experiment (``scenarios/configs/iiwa_switching.yaml``: ``quick``, ``full``). Metres, degrees, s;
    "in O": in the object frame (origin ``p_WO``, world axes), y the distance from its x-z plane (mirrored right)."""

    # ---- scene
    p_WO: list[float] = _l(0.55, 0.0, 0.25)  # the object (a vertical cylinder); its centre is the grasp point
    object_radius: float = 0.035
    object_height: float = 0.14
    approach_angle_deg: float = 45.0  # gripper approach axis within this of +y (right) / -y (left) at the grasp
    pregrasp_distance: float = 0.10  # length of the straight final approach along that axis
    side_waypoint: list[float] = _l(0.0, 0.20, 0.15)  # in O, y mirrored per side: shapes the path around the object
    approach_blend: float = 0.08
    # ---- demonstrations
    grid_shape: list[int] = _l(4, 6, 3)  # start points per side (x, |y|, z) in region_lo .. region_hi (in O)
    region_lo: list[float] = _l(-0.15, 0.05, 0.15)
    region_hi: list[float] = _l(0.15, 0.40, 0.35)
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
    grasp_tolerance: float = 0.01  # the gripper closes within this of the grasp point,
    grasp_speed: float = 0.02  # slower than this (m/s), in HIGH mode
    settle_time: float = 1.0  # a run ends settle_time after the grasp, or at max_time
    max_time: float = 12.0
    log_period: float = 0.002
    # ---- scenarios and batch
    scenarios: list[str] = _l(*SCENARIOS)
    scenario_pushes: dict[str, list[ScenarioPush]] = field(
        default_factory=lambda: {name: _pushes(*p) for name, p in _SCENARIO_PUSHES.items()})
    baseline: bool = True  # also the single-DMP baselines on the cross-side and same-side pushes
    batch_runs: int = 12
    processes: int = 2
    batch_seed: int = 1
    random_push: RandomPushRanges = field(default_factory=RandomPushRanges)

    @classmethod
    def full(cls) -> "IiwaSwitchingConfig":
        return cls(n_basis=[6, 10, 14, 18, 22, 27, 34], batch_runs=60)

    def validate(self) -> None:
        kind, r = "IiwaSwitchingConfig", self.random_push
        check_fields(
            self, vectors={name: 3 for name in ("p_WO", "side_waypoint", "region_lo", "region_hi")},
            positive=("object_radius", "object_height", "pregrasp_distance", "approach_blend",
                      "duration_per_metre", "sample_rate", "ik_rate", "ik_coarse_step", "query_period",
                      "grasp_tolerance", "grasp_speed", "max_time", "log_period"),
            non_negative=("duration_offset", "duration_jitter", "deviation", "selector_hysteresis",
                          "query_margin", "settle_time"),
            at_least={"batch_runs": 0, "processes": 0})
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
        if bad := [s for s in self.scenarios if s not in SCENARIOS]:
            raise ValueError(f"{kind}.scenarios: unknown {bad}; choose from {list(SCENARIOS)}")
        if missing := set(SCENARIOS) - set(self.scenario_pushes):
            raise ValueError(f"{kind}.scenario_pushes: no pushes for {sorted(missing)}")
        for push in (push for pushes in self.scenario_pushes.values() for push in pushes):
            check_fields(push, vectors={"force_W": 3}, positive=("duration",), non_negative=("t_start", "t_start_tau"))
        for name in ("force_n", "duration_s", "t_start_s"):
            if len(getattr(r, name)) != 2 or not 0 <= getattr(r, name)[0] <= getattr(r, name)[1]:
                raise ValueError(f"RandomPushRanges.{name} must be [lo, hi] with 0 <= lo <= hi")
        if 2 * r.ramp_s > r.duration_s[0]:
            raise ValueError("RandomPushRanges.ramp_s must be at most half the shortest duration")


def config_from_dict(data: dict) -> IiwaSwitchingConfig:
    """The config back from ``dataclasses.asdict`` (an :class:`ExperimentResult`'s ``config``)."""
    data = dict(data)
    push = RandomPushRanges(**data.pop("random_push", {}))
    if "scenario_pushes" in data:
        data["scenario_pushes"] = {k: [ScenarioPush(**p) for p in v] for k, v in data["scenario_pushes"].items()}
    return IiwaSwitchingConfig(**data, random_push=push)


def load_config(path=None, *, full: bool = False) -> IiwaSwitchingConfig:
    """The config from ``path`` (its ``quick`` / ``full`` entry if it has them), by default this
    checkout's ``scenarios/configs/iiwa_switching.yaml`` (the built-in defaults if there is none)."""
    from drake_dmp.experiments import load_sized_config

    default = Path(__file__).resolve().parents[3] / "scenarios" / "configs" / "iiwa_switching.yaml"
    config = load_sized_config(IiwaSwitchingConfig, default if path is None else path, full=full,
                               required=path is not None)
    config.validate()
    return config
