"""Reproduce the experiments of Forte, Gams, Morimoto, Ude (2012) and write the report.

Runs the simulated generalization experiment of the paper's Sec. 3.1 (training set, goal
error, trajectory error vs N, query time, leave-one-out, goal-only baseline) and writes

    <out>/report.md      the paper's numbers beside ours, one section per experiment, figures
    <out>/summary.json   every number
    <out>/figures/*.png

The default is the quick size (N = 6, 10, 14, 18, 27, 40; a few minutes at most on 2 cores);
--full sweeps N = 6, 8, ..., 40 as the paper's figures do. Sections other programs added to
the same report (e.g. the Drake runs) are kept; re-running replaces only this program's.

    python scenarios/reproduce_paper.py [--full] [--out results/paper] [--config FILE]
                                        [--experiments goal_error,loo]
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time
from pathlib import Path

import numpy as np

_REPO = Path(__file__).resolve().parents[1]
if str(_REPO) not in sys.path:  # running from a checkout without installing
    sys.path.insert(0, str(_REPO))

DEFAULT_CONFIG = _REPO / "scenarios" / "configs" / "sim_generalization.yaml"


def load_config(path: Path | None, *, full: bool):
    """The SimGeneralizationConfig from ``path`` (its ``quick``/``full`` entry if it has them,
    else the whole file); the built-in defaults when ``path`` is None and no default file exists."""
    from pydrake.common.yaml import yaml_load, yaml_load_typed

    from drake_dmp.experiments.sim_generalization import SimGeneralizationConfig

    if path is None:
        if not DEFAULT_CONFIG.is_file():
            return SimGeneralizationConfig.full() if full else SimGeneralizationConfig()
        path = DEFAULT_CONFIG
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such config file: {path}")
    data = yaml_load(filename=str(path)) or {}
    child = "full" if full else "quick"
    if isinstance(data, dict) and ("quick" in data or "full" in data):
        if child not in data:
            raise ValueError(f"{path} has no {child!r} entry (it has {sorted(data)})")
        return yaml_load_typed(schema=SimGeneralizationConfig, filename=str(path), child_name=child)
    return yaml_load_typed(schema=SimGeneralizationConfig, filename=str(path))


def _intro(size: str, config, seconds: float) -> str:
    import drake_dmp
    return (
        "Reproduction of D. Forte, A. Gams, J. Morimoto, A. Ude, \"On-line motion synthesis and "
        "adaptation using a trajectory database\", Robotics and Autonomous Systems 60 (2012) "
        "1327-1339, with drake_dmp " + drake_dmp.__version__ + ".\n\n"
        f"Written by `scenarios/reproduce_paper.py` ({size} size: N in {list(config.n_basis)}; "
        f"{seconds:.0f} s on {platform.machine()} with Python {platform.python_version()}, numpy "
        f"{np.__version__}). The table lists each of the paper's claims beside our number; the "
        "sections below give the details, the figures (analogs of the paper's) and the "
        "explanation of every difference.")


def main(argv=None) -> dict:
    """Command line entry point; returns the numbers (also in summary.json)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="the paper's full sweeps (slower)")
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="results directory")
    parser.add_argument("--config", type=Path, default=None,
                        help=f"YAML config (default {DEFAULT_CONFIG.relative_to(_REPO)})")
    parser.add_argument("--experiments", default=None,
                        help="comma-separated subset of training,goal_error,trajectory_error,"
                             "query_time,loo,goal_only")
    args = parser.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")

    from drake_dmp.experiments import sim_generalization
    from drake_dmp.report import Report

    config = load_config(args.config, full=args.full)
    if args.experiments:
        chosen = [e.strip() for e in args.experiments.split(",") if e.strip()]
        config = dataclasses.replace(config, experiments=chosen)
    config.validate()
    size = "full" if args.full else "quick"

    def progress(line: str) -> None:
        print(line, flush=True)

    start = time.perf_counter()
    progress(f"reproduce_paper: {size} size, results in {args.out}")
    report = Report.load(args.out)
    results = sim_generalization.run(config, report=report, progress=progress)
    seconds = time.perf_counter() - start
    report.intro = _intro(size, config, seconds)
    report.meta.update({"size": size, "seconds": seconds,
                        "sim_generalization_config": dataclasses.asdict(config)})
    md, js = report.write()
    progress(f"report: {md}  summary: {js}  ({seconds:.1f} s)")
    return {"size": size, "seconds": seconds, "report": str(md), "summary": str(js),
            "sim_generalization": results}


if __name__ == "__main__":
    main()
