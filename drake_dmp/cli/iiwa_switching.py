"""Switching between two movement primitives under physical perturbation on the iiwa (the
paper's Sec. 3.3) as a physical grasp on the grasp station: train the two MPGs, check the
demonstrations against the station, run the campaign (the paper's scheme and the single-DMP and
goal-only baselines on the same pushes) and write the report section "3.3" with its figures.

    drake-dmp iiwa-switching [--full] [--out results/paper] [--config FILE]
        [--no-push] [--same-side] [--cross-side] [--runs N] [--variants V,...]
        [--processes P] [--no-baseline]
        [--scheduler ADDRESS | --workers N] [--report-only DIR] [--lcm memq://]

Without a family flag every kind of run (cross-side, same-side, no push) runs; with flags, only
those. ``--runs N`` sets the number of cross-side runs per variant (quick 4, ``--full`` 100).
The closed-loop runs go to ``--processes`` local worker processes, or to a Dask cluster: ``--scheduler
tcp://host:8786`` (a running scheduler) or ``--workers N`` (a local cluster of N workers;
both need ``dask[distributed]``). The report in ``--out`` is extended: sections other
programs wrote there are kept, this one is replaced; what ``run()`` returned is saved under
``<out>/logs/3.3/`` and ``--report-only DIR`` writes the section again from it.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import time
from pathlib import Path

from drake_dmp import resources
from drake_dmp.batch import dask_client
from drake_dmp.cli._common import (check_config_file, check_out_dir, headless_figures, load_config_or_exit,
                                   load_report_or_exit, progress, report_only, save_and_report)
from drake_dmp.experiments import iiwa_switching
from drake_dmp.experiments.iiwa_switching import train
from drake_dmp.experiments.iiwa_switching.over_lcm import compare_over_lcm

DEFAULT_CONFIG = resources.config_path("iiwa_switching")

#: command-line flag -> scenario name
SCENARIO_FLAGS = {"no_push": "--no-push", "same_side": "--same-side", "cross_side": "--cross-side"}


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The command line of ``drake-dmp iiwa-switching``."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true",
                        help="the full size (more N, 100 cross-side + 25 same-side + 10 push-free runs per variant, "
                             "all 144 demonstrations replayed: about 540 runs at ~3 CPU s each, some 15 minutes on "
                             "2 cores; the quick size about 2 minutes)")
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="results directory")
    parser.add_argument("--config", type=Path, default=None,
                        help="YAML config (default: the shipped one; `drake-dmp config iiwa_switching` prints it)")
    for name, flag in SCENARIO_FLAGS.items():
        parser.add_argument(flag, dest=name, action="store_true",
                            help=f"run the {name} runs of the campaign (with other flags: only those kinds)")
    parser.add_argument("--runs", type=int, default=None,
                        help="cross-side runs per variant (quick 4, full 100; about 3 CPU s each)")
    parser.add_argument("--variants", default=None,
                        help="comma-separated variants (default all: generalized, single_restart, single_continue, "
                             "goal_only)")
    parser.add_argument("--processes", type=int, default=None,
                        help="worker processes (0: run in this process)")
    parser.add_argument("--no-baseline", action="store_true",
                        help="the paper's scheme only (no single-DMP and goal-only baselines)")
    cluster = parser.add_mutually_exclusive_group()
    cluster.add_argument("--scheduler", default=None, metavar="ADDRESS",
                         help="run the closed-loop jobs on the Dask scheduler at ADDRESS (tcp://host:port)")
    cluster.add_argument("--workers", type=int, default=None, metavar="N",
                         help="run the closed-loop jobs on a local Dask cluster of N worker processes")
    parser.add_argument("--report-only", type=Path, default=None, metavar="DIR",
                        help="write the 3.3 section of DIR's report again from the result saved there")
    parser.add_argument("--lcm", default=None, metavar="URL",
                        help="run the chosen scenarios (default: --no-push and --cross-side) directly and "
                             "with the station behind Drake's iiwa LCM messages and the controller on its LCM interface, in "
                             "this process (URL must be memq://), and print them side by side; writes "
                             "<out>/logs/3.3_lcm/comparison.json. docs/LCM.md: the controller alone against a robot")
    return parser


def parse_args(argv=None):
    return build_parser().parse_args(argv)


def _client(args):
    """The Dask client of --scheduler / --workers (drake_dmp.batch.dask_client; Dask is imported
    only then), or a null context (local processes)."""
    if args.scheduler is None and args.workers is None:
        return contextlib.nullcontext(None)

    return dask_client(scheduler=args.scheduler, workers=args.workers)


def _summary_line(numbers: dict) -> str:
    """What ran and what it gave: per variant the successes of each kind of run (of the triggered pushed runs, of
    all push-free runs)."""
    parts = []
    for variant, e in numbers["campaign"].items():
        kinds = [("cross", e), ("same", e["same_side"]), ("no push", e["no_push"])]
        runs = [f"{name} {k['n_success']}/{k['n_triggered'] if name != 'no push' else k['n_runs']}"
                for name, k in kinds if k["n_runs"]]
        if runs:
            parts.append(f"{variant}: " + ", ".join(runs))
    return "iiwa_switching: " + ("; ".join(parts) if parts else "nothing ran")


def _with_options(config, args):
    """The config with the command line's family flags, --runs, --variants, --processes, --no-baseline."""
    k = config.campaign
    changes = {}
    chosen = [name for name in SCENARIO_FLAGS if getattr(args, name)]
    if args.runs is not None:
        changes["cross_side_runs"] = args.runs
    if chosen:
        for name, key in (("cross_side", "cross_side_runs"), ("same_side", "same_side_runs"),
                          ("no_push", "no_push_runs")):
            if name not in chosen:
                changes[key] = 0
    if args.variants is not None:
        changes["variants"] = [v.strip() for v in args.variants.split(",") if v.strip()]
    if args.no_baseline:
        changes["variants"] = ["generalized"]
    top = {"campaign": dataclasses.replace(k, **changes)}
    if args.processes is not None:
        top["processes"] = args.processes
    out = dataclasses.replace(config, **top)
    out.validate()
    return out


def _run_over_lcm(parser, args, config, out: Path) -> dict:
    """--lcm URL: the chosen scenario families (no-push and cross-side by default), run 0 of each, directly and through
    the LCM halves (drake_dmp.experiments.iiwa_switching.over_lcm), side by side."""
    if not args.lcm.startswith("memq://"):
        parser.error(f"--lcm {args.lcm}: both halves run in this process, so the URL must be memq:// (for another "
                     "process run drake-dmp iiwa-controller --lcm-url URL)")

    families = [name for name in ("no_push", "same_side", "cross_side") if getattr(args, name, False)]
    start = time.perf_counter()
    training = train(config, progress=progress)
    rows = compare_over_lcm(training.scene, training.model, families=families or ["no_push", "cross_side"],
                            lcm_url=args.lcm, progress=progress)
    path = out / "logs" / "3.3_lcm" / "comparison.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"lcm_url": args.lcm, "rows": rows}, indent=1, default=float))
    print(f"iiwa_switching --lcm: {len(rows)} scenario(s) direct and over LCM in {time.perf_counter() - start:.1f} s; "
          f"{path}", flush=True)
    return {"lcm": rows}


def main(argv=None, *, prog: str | None = None) -> dict:
    """Command line entry point; returns the numbers (also in summary.json)."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)

    headless_figures()

    if args.report_only is not None:
        results = report_only(parser, args.report_only, [iiwa_switching])
        return results[0].numbers
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    out = check_out_dir(parser, args.out)
    check_config_file(parser, args.config)
    path = args.config if args.config is not None else DEFAULT_CONFIG
    config = load_config_or_exit(parser, iiwa_switching.load_config, path, full=args.full, what=str(path))
    if args.lcm is not None:  # the scenario flags choose the families; the campaign options are not used
        return _run_over_lcm(parser, args, config, out)
    config = load_config_or_exit(parser, lambda: _with_options(config, args), what="the command-line options")
    report = load_report_or_exit(parser, out)

    start = time.perf_counter()
    size = "full" if args.full else "quick"
    where = (f"the Dask scheduler {args.scheduler}" if args.scheduler else
             f"a local Dask cluster of {args.workers} workers" if args.workers else
             f"{config.processes} local processes")
    k = config.campaign
    progress(f"iiwa_switching: {size} size, {k.cross_side_runs} cross-side, {k.same_side_runs} same-side, "
             f"{k.no_push_runs} push-free runs x variants {k.variants}, on {where}, results in {out}")
    with _client(args) as client:
        result = iiwa_switching.run(config, progress=progress, client=client)
    report.meta["iiwa_switching"] = {"size": size, "seconds": result.numbers["seconds"],
                                     "config": dataclasses.asdict(config)}
    save_and_report(iiwa_switching, result, report=report, progress=progress)
    progress(_summary_line(result.numbers))
    md, js = report.write()
    seconds = time.perf_counter() - start
    progress(f"report: {md}  summary: {js}  ({seconds:.1f} s)")
    return result.numbers


if __name__ == "__main__":
    main()
