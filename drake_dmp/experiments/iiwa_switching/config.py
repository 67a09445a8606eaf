"""The configuration of the Sec. 3.3 experiment and the names it uses (sides, scenarios,
variants)."""


from dataclasses import dataclass, field
from pathlib import Path

from drake_dmp._validate import check_fields, is_integer

__all__ = ["SIDES", "RIGHT", "LEFT", "SCENARIOS", "SCENARIO_TITLES", "VARIANTS", "RandomPushRanges", "IiwaSwitchingConfig",
           "config_from_dict", "default_config_path", "load_config", "side_sign"]

SIDES = ("right", "left")
"""Primitive index 0 is the right side of the object (y < 0 in the object frame O, whose axes
are the world's: the robot's right when it faces +x), 1 the left side."""
RIGHT, LEFT = 0, 1

SCENARIOS = ("no_push", "same_side", "cross_side", "two_pushes", "final_approach")
"""The scripted pushes (:func:`drake_dmp.experiments.iiwa_switching.loop.scenario_pushes`)."""

SCENARIO_TITLES = {
    "no_push": "no push",
    "same_side": "a push that stays on the same side",
    "cross_side": "a push across to the other side",
    "two_pushes": "two pushes in a row",
    "final_approach": "a push during the final approach",
}

VARIANTS = ("generalized", "single_restart", "single_continue")
"""``generalized``: the paper's scheme (new movement every query period while pushed, from the
side's MPG; restart from the measured configuration on release). ``single_restart``: one DMP,
the plan generalized at the start, never recomputed; held while pushed and restarted on release
from the measured configuration. ``single_continue``: the same plan, never held: it keeps
running while the arm is pushed (the compliant arm is pulled towards it) and the stiff arm is
pulled back onto it after the release."""


def side_sign(side: int) -> float:
    """-1 for the right side (y < 0 in O), +1 for the left."""
    return -1.0 if side == RIGHT else 1.0


def _l(*values):
    return field(default_factory=lambda: list(values))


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
    scenarios: list[str] = _l(*SCENARIOS)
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
        import numpy as np

        kind = "IiwaSwitchingConfig"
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
            raise ValueError(f"{kind}.region_lo[1] (the |y| nearest the object) must exceed "
                             "selector_hysteresis")
        if not 0 < self.approach_angle_deg < 90:
            raise ValueError(f"{kind}.approach_angle_deg must be in (0, 90)")
        if not self.n_basis or not all(is_integer(n) and n >= 2 for n in self.n_basis):
            raise ValueError(f"{kind}.n_basis must be integers >= 2, got {self.n_basis}")
        bad = [s for s in self.scenarios if s not in SCENARIOS]
        if bad:
            raise ValueError(f"{kind}.scenarios: unknown {bad}; choose from {list(SCENARIOS)}")
        r = self.random_push
        for name in ("force_n", "duration_s", "t_start_s"):
            lo_hi = getattr(r, name)
            if len(lo_hi) != 2 or not 0 <= lo_hi[0] <= lo_hi[1]:
                raise ValueError(f"RandomPushRanges.{name} must be [lo, hi] with 0 <= lo <= hi")
        if 2 * r.ramp_s > r.duration_s[0]:
            raise ValueError("RandomPushRanges.ramp_s must be at most half the shortest duration")


def config_from_dict(data: dict) -> IiwaSwitchingConfig:
    """The config back from ``dataclasses.asdict`` (an :class:`ExperimentResult`'s ``config``)."""
    data = dict(data)
    push = RandomPushRanges(**data.pop("random_push", {}))
    return IiwaSwitchingConfig(**data, random_push=push)


def default_config_path():
    """``scenarios/configs/iiwa_switching.yaml`` of the checkout this module is in (None if
    there is none, e.g. installed)."""
    path = Path(__file__).resolve().parents[3] / "scenarios" / "configs" / "iiwa_switching.yaml"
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
