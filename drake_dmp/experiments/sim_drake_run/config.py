"""The configuration of the Drake run of Sec. 3.1."""

import re
from dataclasses import dataclass, field

from drake_dmp._validate import check_fields, check_positive, check_vector
from drake_dmp.systems.builders import ClosedLoopConfig

__all__ = ["SimDrakeRunConfig", "ROBOT"]

#: The arm of Sec. 3.1 (its kinematics are the experiment's).
ROBOT = "hoap3_right_arm"
_FILE_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*\.html$")


@dataclass
class SimDrakeRunConfig:
    """Settings of the Drake run of Sec. 3.1 (loads with ``yaml_load_typed``); seconds, metres."""

    n_basis: int = 18
    n_queries: int = 4
    queries: list[list[float]] = field(default_factory=list)
    """N of the MPG (the paper's 18); the queries in R (empty: ``n_queries`` spread cell centres)."""
    loop: ClosedLoopConfig = field(default_factory=lambda: ClosedLoopConfig(robot=ROBOT))
    """``builders.build_closed_loop``'s config: the HOAP-3 right arm, no interaction control, logs at
    every plant step; the default simulator takes explicit-Euler plant steps, as ``dd.rollout``."""
    settle_time: float = 0.5
    """Simulated time after tau."""
    meshcat: bool = True
    meshcat_file: str = "meshcat_sim_reaches.html"
    meshcat_gap: float = 0.5
    """Write a Meshcat replay page of this name into ``run``'s ``meshcat_dir``, the reaches at least
    ``meshcat_gap`` apart (on a 0.25 s grid)."""

    def validate(self) -> None:
        """ValueError naming the first field that is wrong."""
        where, loop = "SimDrakeRunConfig", self.loop
        check_fields(self, non_negative=("settle_time", "meshcat_gap"),
                     at_least={"n_basis": 2, **({} if self.queries else {"n_queries": 1})})
        for i, q in enumerate(self.queries):
            check_vector(q, 3, f"{where}.queries[{i}]")
        if not isinstance(loop, ClosedLoopConfig):
            raise ValueError(f"{where}.loop must be a ClosedLoopConfig, got {type(loop).__name__}")
        if loop.robot != ROBOT or loop.interaction_control:
            raise ValueError(f"{where}.loop must be robot {ROBOT!r} (the arm of Sec. 3.1) without interaction_control "
                             f"(the 3.1 reaches are unperturbed), got {loop.robot!r}, {loop.interaction_control!r}")
        for name in ("time_step", "query_period"):
            check_positive(getattr(loop, name), f"{where}.loop.{name}")
        if loop.log_period != loop.time_step:
            raise ValueError(f"{where}.loop.log_period must equal loop.time_step ({loop.time_step!r}: every plant "
                             f"step logged once), got {loop.log_period!r}")
        if not _FILE_RE.match(self.meshcat_file):
            raise ValueError(f"{where}.meshcat_file must be a plain file name ending in .html, "
                             f"got {self.meshcat_file!r}")
