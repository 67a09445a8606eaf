"""Switching between two movement primitives under physical perturbation on the iiwa (the
paper's Sec. 3.3): train the two MPGs, run the scenarios, the single-DMP baselines and the
randomized pushes, and write the report section "3.3" with its figures.

    python scenarios/iiwa_switching.py [--full] [--out results/paper] [--config FILE]
        [--no-push] [--same-side] [--cross-side] [--two-pushes] [--final-approach]
        [--batch N] [--processes P] [--no-baseline]

Without a scenario flag every scenario runs; with flags, only those. ``--batch N`` sets the
number of randomized pushes (quick default 12, ``--full`` 60; 0 for none). The report in
``--out`` is extended: sections other programs wrote there are kept, this one is replaced.
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

_REPO = Path(__file__).resolve().parents[1]
if str(_REPO) not in sys.path:  # running from a checkout without installing
    sys.path.insert(0, str(_REPO))

DEFAULT_CONFIG = _REPO / "scenarios" / "configs" / "iiwa_switching.yaml"

#: command-line flag -> scenario name
SCENARIO_FLAGS = {"no_push": "--no-push", "same_side": "--same-side", "cross_side": "--cross-side",
                  "two_pushes": "--two-pushes", "final_approach": "--final-approach"}


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="the full size (more N, 60 pushes)")
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="results directory")
    parser.add_argument("--config", type=Path, default=None,
                        help=f"YAML config (default {DEFAULT_CONFIG.relative_to(_REPO)})")
    for name, flag in SCENARIO_FLAGS.items():
        parser.add_argument(flag, dest=name, action="store_true", help=f"run the {name} scenario")
    parser.add_argument("--batch", type=int, default=None, help="number of randomized pushes")
    parser.add_argument("--processes", type=int, default=None,
                        help="worker processes (0: run in this process)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the single-DMP baselines")
    return parser.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")

    from drake_dmp.experiments import iiwa_switching
    from drake_dmp.report import Report

    config = iiwa_switching.load_config(args.config if args.config is not None
                                        else (DEFAULT_CONFIG if DEFAULT_CONFIG.is_file() else None),
                                        full=args.full)
    chosen = [name for name in SCENARIO_FLAGS if getattr(args, name)]
    changes = {}
    if chosen:
        changes["scenarios"] = chosen
    if args.batch is not None:
        changes["batch_runs"] = args.batch
    if args.processes is not None:
        changes["processes"] = args.processes
    if args.no_baseline:
        changes["baseline"] = False
    config = dataclasses.replace(config, **changes)
    config.validate()

    def progress(line: str) -> None:
        print(line, flush=True)

    start = time.perf_counter()
    size = "full" if args.full else "quick"
    progress(f"iiwa_switching: {size} size, scenarios {config.scenarios}, {config.batch_runs} "
             f"random pushes, results in {args.out}")
    report = Report.load(args.out)
    results = iiwa_switching.run(config, report=report, progress=progress)
    report.meta["iiwa_switching"] = {"size": size, "seconds": results["seconds"],
                                     "config": dataclasses.asdict(config)}
    md, js = report.write()
    seconds = time.perf_counter() - start
    progress(f"report: {md}  summary: {js}  ({seconds:.1f} s)")
    return results


if __name__ == "__main__":
    main()
