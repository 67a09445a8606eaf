"""Reproduce the experiments of Forte, Gams, Morimoto, Ude (2012) and write the report.

Runs the paper's experiments, each a section of one report:

    3.1        simulated generalization (training set, goal error, trajectory error vs N,
               query time, leave-one-out, goal-only baseline)
    3.1-drake  the generalized 3.1 reaches run through the Drake diagram on the HOAP-3 arm,
               with a Meshcat replay
    3.2        HOAP-3 vision-guided reaching: 140 demonstrations, vision-estimated queries,
               leave-one-out, accuracy map, static / moving object, walking, left arm, faults
    3.3        iiwa switching between two primitives under physical pushes: 144 demonstrations,
               interaction control, scenarios, a randomized push campaign

and writes

    <out>/report.md      the paper's numbers beside ours, one section per experiment, figures
    <out>/summary.json   every number
    <out>/figures/*.png

The default is the quick size (N = 6, 10, 14, 18, 27, 40; a few minutes at most on 2 cores);
--full sweeps N = 6, 8, ..., 40 as the paper's figures do. Sections other programs added to
the same report are kept; re-running replaces only the sections it runs.

    python scenarios/reproduce_paper.py [--full] [--out results/paper] [--sections 3.1,3.1-drake]
                                        [--config FILE] [--experiments goal_error,loo]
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

CONFIG_DIR = _REPO / "scenarios" / "configs"
DEFAULT_CONFIG = CONFIG_DIR / "sim_generalization.yaml"
SECTIONS = ("3.1", "3.1-drake", "3.2", "3.3")


def load_typed_config(schema, path: Path, *, full: bool, required: bool = True):
    """:func:`drake_dmp.experiments.load_sized_config` (the ``quick``/``full`` YAML loader)."""
    from drake_dmp.experiments import load_sized_config

    return load_sized_config(schema, path, full=full, required=required)


def load_config(path: Path | None, *, full: bool):
    """The Sec. 3.1 SimGeneralizationConfig (``path`` or scenarios/configs/sim_generalization.yaml)."""
    from drake_dmp.experiments.sim_generalization import SimGeneralizationConfig

    if path is None:
        return load_typed_config(SimGeneralizationConfig, DEFAULT_CONFIG, full=full, required=False)
    return load_typed_config(SimGeneralizationConfig, path, full=full)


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
                        help="3.1 only: comma-separated subset of training,goal_error,trajectory_error,"
                             "query_time,loo,goal_only")
    parser.add_argument("--config-dir", type=Path, default=CONFIG_DIR,
                        help="folder of the other sections' YAML configs (sim_drake_run.yaml, "
                             "hoap3_vision.yaml, iiwa_switching.yaml; a missing file means defaults)")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help=f"comma-separated subset of {','.join(SECTIONS)} (default: all)")
    args = parser.parse_args(argv)
    sections = [x.strip() for x in args.sections.split(",") if x.strip()]
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown or not sections:
        parser.error(f"--sections: unknown {unknown}; choose from {', '.join(SECTIONS)}")

    import matplotlib
    matplotlib.use("Agg")

    from drake_dmp.experiments import hoap3_vision, iiwa_switching, sim_drake_run, sim_generalization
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
    results = {}
    setup = None
    if "3.1" in sections or "3.1-drake" in sections:
        setup = sim_generalization.prepare(config, progress=progress)
    if "3.1" in sections:
        results["sim_generalization"] = sim_generalization.run(report=report, progress=progress, setup=setup)
        report.write()  # each finished section is on disk even if a later one fails
    if "3.1-drake" in sections:
        drake_config = load_typed_config(sim_drake_run.SimDrakeRunConfig, args.config_dir / "sim_drake_run.yaml",
                                         full=args.full, required=False)
        progress("[3.1-drake] the generalized reaches on the HOAP-3 arm in Drake:")
        results["sim_drake_run"] = sim_drake_run.run(setup, report=report, progress=progress,
                                                     config=drake_config)
        report.meta["sim_drake_run_config"] = dataclasses.asdict(drake_config)
        report.write()
    if "3.2" in sections:
        vision_config = load_typed_config(hoap3_vision.Hoap3VisionConfig, args.config_dir / "hoap3_vision.yaml",
                                          full=args.full, required=False)
        progress("[3.2] HOAP-3 vision-guided reaching:")
        results["hoap3_vision"] = hoap3_vision.run(vision_config, report=report, progress=progress)
        report.meta["hoap3_vision_config"] = dataclasses.asdict(vision_config)
        report.write()
    if "3.3" in sections:
        switching_config = load_typed_config(iiwa_switching.IiwaSwitchingConfig,
                                             args.config_dir / "iiwa_switching.yaml", full=args.full,
                                             required=False)
        progress("[3.3] iiwa switching between primitives under pushes:")
        results["iiwa_switching"] = iiwa_switching.run(switching_config, report=report, progress=progress)
        report.meta["iiwa_switching_config"] = dataclasses.asdict(switching_config)
        report.write()
    seconds = time.perf_counter() - start
    report.intro = _intro(size, config, seconds)
    report.meta.update({"size": size, "seconds": seconds, "sections": sections,
                        "sim_generalization_config": dataclasses.asdict(config)})
    md, js = report.write()
    progress(f"report: {md}  summary: {js}  ({seconds:.1f} s)")
    return {"size": size, "seconds": seconds, "report": str(md), "summary": str(js), **results}


if __name__ == "__main__":
    main()
