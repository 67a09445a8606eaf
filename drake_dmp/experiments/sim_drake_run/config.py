"""The configuration of the Drake run of Sec. 3.1."""

import re
from dataclasses import dataclass, field

from drake_dmp._validate import check_fields, check_positive, check_vector
from drake_dmp.systems.builders import ClosedLoopConfig

__all__ = ["SimDrakeRunConfig", "ROBOT"]

#: The arm of Sec. 3.1 (its kinematics are the experiment's).
ROBOT = "hoap3_right_arm"
_FILE_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*\.html$")


def _default_loop() -> ClosedLoopConfig:
    return ClosedLoopConfig(robot=ROBOT)


@dataclass
class SimDrakeRunConfig:
    """Settings of the Drake run of Sec. 3.1 (loads with ``yaml_load_typed``).

    Attributes:
        n_basis: N of the MPG (the paper's 18).
        n_queries: how many cell-centre test queries run (well spread: farthest-point
            sampling from the lowest corner); ignored when ``queries`` is given.
        queries: explicit queries in the task frame R (m); empty = chosen from the test queries.
        loop: the closed loop (:class:`~drake_dmp.systems.builders.ClosedLoopConfig`, built by
            ``build_closed_loop``): ``robot`` must be ``"hoap3_right_arm"``, without interaction
            control; ``time_step`` the plant's discrete step; ``gains`` constant joint gains
            (empty = the builders' HOAP-3 defaults); ``sampled_query`` / ``query_period`` the
            GPR (the paper's 30 Hz); ``log_period`` must equal ``time_step`` (every plant step
            logged once); ``simulator`` the integrator (default: fixed explicit-Euler steps of
            1 ms, the scheme of ``dd.rollout``, so that the DmpSystem repeats the core's rollout
            to round-off when the plant step is 1 ms).
        settle_time: simulated time after tau, s.
        meshcat: record a Meshcat replay of the reaches and write it as a static HTML page
            (into the ``meshcat_dir`` given to ``run``).
        meshcat_file: the page's file name.
        meshcat_gap: pause between two reaches in the replay, s (at least; the next reach starts
            on a 0.25 s grid).
    """

    n_basis: int = 18
    n_queries: int = 4
    queries: list[list[float]] = field(default_factory=list)
    loop: ClosedLoopConfig = field(default_factory=_default_loop)
    settle_time: float = 0.5
    meshcat: bool = True
    meshcat_file: str = "meshcat_sim_reaches.html"
    meshcat_gap: float = 0.5

    def validate(self) -> None:
        """ValueError naming the first field that is wrong."""
        where = "SimDrakeRunConfig"
        check_fields(self, non_negative=("settle_time", "meshcat_gap"), at_least={"n_basis": 2})
        if not self.queries:
            check_fields(self, at_least={"n_queries": 1})
        for i, q in enumerate(self.queries):
            check_vector(q, 3, f"{where}.queries[{i}]")
        loop = self.loop
        if not isinstance(loop, ClosedLoopConfig):
            raise ValueError(f"{where}.loop must be a ClosedLoopConfig, got {type(loop).__name__}")
        if loop.robot != ROBOT:
            raise ValueError(f"{where}.loop.robot must be {ROBOT!r} (the arm of Sec. 3.1), got {loop.robot!r}")
        if loop.interaction_control:
            raise ValueError(f"{where}.loop.interaction_control must be false (the 3.1 reaches are unperturbed)")
        for name in ("time_step", "query_period"):
            check_positive(getattr(loop, name), f"{where}.loop.{name}")
        if loop.log_period != loop.time_step:
            raise ValueError(f"{where}.loop.log_period must equal loop.time_step ({loop.time_step!r}: every plant "
                             f"step logged once), got {loop.log_period!r}")
        if not _FILE_RE.match(self.meshcat_file):
            raise ValueError(f"{where}.meshcat_file must be a plain file name ending in .html, "
                             f"got {self.meshcat_file!r}")
