"""Reproduce the experiments of Forte, Gams, Morimoto, Ude (2012) and write the report.

Runs the paper's experiments, each a section of one report:

    3.1        simulated generalization (training set, goal error, trajectory error vs N,
               query time, leave-one-out, goal-only baseline)                     ~60 s quick
    3.1-drake  the generalized 3.1 reaches run through the Drake diagram on the HOAP-3 arm,
               with a Meshcat replay                                              ~10 s quick
    3.2        HOAP-3 vision-guided reaching: 140 demonstrations, vision-estimated queries,
               leave-one-out, accuracy map, static / moving object, walking, left arm, faults
                                                                                  ~50 s quick
    3.3        iiwa switching between two primitives under physical pushes: 144 demonstrations,
               interaction control, scenarios, a randomized push campaign         ~70 s quick

(times on an idle 2-core machine; --full takes about ten times as long) and writes

    <out>/report.md      the paper's numbers beside ours, one section per experiment, figures
    <out>/summary.json   every number
    <out>/figures/*.png
    <out>/logs/<section>/result.json, *.npz   what each experiment's run() returned

Each experiment is compute, then report: the report is written only from what the run returned
(saved under <out>/logs), so ``--report-only DIR`` writes report.md, summary.json and the figures
of DIR again from its saved results without simulating anything.

The default is the quick size (N = 6, 10, 14, 18, 27, 40; a few minutes at most on 2 cores);
--full sweeps N = 6, 8, ..., 40 as the paper's figures do. Sections other programs added to
the same report are kept; re-running replaces only the sections it runs.

    drake-dmp reproduce [--full] [--out results/paper] [--sections 3.1,3.1-drake]
                        [--config FILE] [--config-dir DIR] [--experiments goal_error,loo]
    drake-dmp reproduce --report-only results/paper
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import platform
import time
from pathlib import Path

import numpy as np

import drake_dmp
from drake_dmp import resources
from drake_dmp.batch import dask_client
from drake_dmp.cli._common import (check_config_dir, check_config_file, check_out_dir, headless_figures,
                                   load_config_or_exit, load_report_or_exit, progress, report_only, save_and_report)
from drake_dmp.experiments import load_sized_config
from drake_dmp.experiments.sim_generalization import SimGeneralizationConfig

DEFAULT_CONFIG = resources.config_path("sim_generalization")
SECTIONS = ("3.1", "3.1-drake", "3.2", "3.3")
#: section -> (module under drake_dmp.experiments, config file in --config-dir, results key)
_EXPERIMENTS = {"3.1": ("sim_generalization", "sim_generalization.yaml", "sim_generalization"),
                "3.1-drake": ("sim_drake_run", "sim_drake_run.yaml", "sim_drake_run"),
                "3.2": ("hoap3_vision", "hoap3_vision.yaml", "hoap3_vision"),
                "3.3": ("iiwa_switching", "iiwa_switching.yaml", "iiwa_switching")}
EXPERIMENT_NAMES = ("training", "goal_error", "trajectory_error", "query_time", "loo", "goal_only")


def _module(section: str):
    return importlib.import_module(f"drake_dmp.experiments.{_EXPERIMENTS[section][0]}")


def load_typed_config(schema, path: Path, *, full: bool, required: bool = True):
    """:func:`drake_dmp.experiments.load_sized_config` (the ``quick``/``full`` YAML loader)."""
    return load_sized_config(schema, path, full=full, required=required)


def load_config(path: Path | None, *, full: bool):
    """The Sec. 3.1 SimGeneralizationConfig (``path``, or the shipped sim_generalization.yaml)."""
    if path is None:
        return load_typed_config(SimGeneralizationConfig, DEFAULT_CONFIG, full=full)
    return load_typed_config(SimGeneralizationConfig, path, full=full)


def _intro(size: str, n_basis, seconds: float) -> str:
    return (
        "Reproduction of D. Forte, A. Gams, J. Morimoto, A. Ude, \"On-line motion synthesis and "
        "adaptation using a trajectory database\", Robotics and Autonomous Systems 60 (2012) "
        "1327-1339, with drake_dmp " + drake_dmp.__version__ + ".\n\n"
        f"Written by `drake-dmp reproduce` ({size} size: N in {list(n_basis)}; "
        f"{seconds:.0f} s on {platform.machine()} with Python {platform.python_version()}, numpy "
        f"{np.__version__}). The table lists each of the paper's claims beside our number; the "
        "sections below give the details, the figures (analogs of the paper's) and the "
        "explanation of every difference.")


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The command line of ``drake-dmp reproduce``."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true",
                        help="the paper's full sweeps (about 30 minutes on 2 cores instead of about 3)")
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="results directory")
    parser.add_argument("--config", type=Path, default=None,
                        help="YAML config of 3.1 (default: the shipped one, `drake-dmp config sim_generalization`)")
    parser.add_argument("--experiments", default=None,
                        help="3.1 only: comma-separated subset of " + ",".join(EXPERIMENT_NAMES))
    parser.add_argument("--config-dir", type=Path, default=None,
                        help="folder of the other sections' YAML configs (sim_drake_run.yaml, "
                             "hoap3_vision.yaml, iiwa_switching.yaml; a file missing there means the "
                             "shipped config of that section, `drake-dmp config NAME`)")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help=f"comma-separated subset of {','.join(SECTIONS)} (default: all)")
    cluster = parser.add_mutually_exclusive_group()
    cluster.add_argument("--scheduler", default=None, metavar="ADDRESS",
                         help="run the 3.3 push campaign on the Dask scheduler at ADDRESS (tcp://host:8786; "
                              "needs the [cluster] extra; docs/CLUSTER.md)")
    cluster.add_argument("--workers", type=int, default=None, metavar="N",
                         help="run the 3.3 push campaign on a local Dask cluster of N workers")
    parser.add_argument("--report-only", type=Path, default=None, metavar="DIR",
                        help="write the report of DIR again from the results saved there (no simulation; "
                             "a few seconds)")
    return parser


def _client(parser, args):
    """The Dask client of --scheduler / --workers (Dask is imported only then), or a null context."""
    if args.scheduler is None and args.workers is None:
        return contextlib.nullcontext(None)
    try:
        return dask_client(scheduler=args.scheduler, workers=args.workers)
    except ImportError as err:
        parser.error(str(err))


def main(argv=None, *, prog: str | None = None) -> dict:
    """Command line entry point; returns the numbers (also in summary.json)."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    sections = [x.strip() for x in args.sections.split(",") if x.strip()]
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown or not sections:
        parser.error(f"--sections: unknown {unknown}; choose from {', '.join(SECTIONS)}")
    sections = [s for s in SECTIONS if s in sections]

    headless_figures()

    if args.report_only is not None:
        results = report_only(parser, args.report_only, [_module(s) for s in sections], require_all=False)
        return {"sections": [r.section for r in results]}

    # Every argument and config error is a usage error, found before any work starts.
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    out = check_out_dir(parser, args.out)
    check_config_file(parser, args.config)
    config_dir = check_config_dir(parser, args.config_dir)
    config = load_config_or_exit(parser, load_config, args.config, full=args.full,
                                 what=str(args.config or DEFAULT_CONFIG))
    if args.experiments:
        chosen = [e.strip() for e in args.experiments.split(",") if e.strip()]
        bad = sorted(set(chosen) - set(EXPERIMENT_NAMES))
        if bad or not chosen:
            parser.error(f"--experiments: unknown {bad}; choose from {', '.join(EXPERIMENT_NAMES)}")
        config = dataclasses.replace(config, experiments=chosen)
        config = load_config_or_exit(parser, lambda: config, what="--experiments")
    configs = {"3.1": config}
    for section in sections:
        if section == "3.1":
            continue
        module = _module(section)
        path = None if config_dir is None else config_dir / _EXPERIMENTS[section][1]
        if path is None or not path.is_file():
            path = resources.config_path(_EXPERIMENTS[section][0])
        configs[section] = load_config_or_exit(parser, module.load_config, path, full=args.full, what=str(path))
    report = load_report_or_exit(parser, out)
    size = "full" if args.full else "quick"

    start = time.perf_counter()
    progress(f"reproduce_paper: {size} size, results in {out}")
    results = {}
    setup = None
    if "3.1" in sections or "3.1-drake" in sections:
        setup = _module("3.1").prepare(config, progress=progress)
    titles = {"3.1-drake": "the generalized reaches on the HOAP-3 arm in Drake",
              "3.2": "HOAP-3 vision-guided reaching", "3.3": "iiwa switching between primitives under pushes"}
    for section in sections:
        module = _module(section)
        if section in titles:
            progress(f"[{section}] {titles[section]}:")
        if section == "3.1":
            result = module.run(config, progress=progress, setup=setup)
        elif section == "3.1-drake":
            result = module.run(configs[section], setup=setup, progress=progress, meshcat_dir=out)
        elif section == "3.3":
            with _client(parser, args) as client:
                result = module.run(configs[section], progress=progress, client=client)
        else:
            result = module.run(configs[section], progress=progress)
        save_and_report(module, result, report=report, progress=progress)
        results[_EXPERIMENTS[section][2]] = result.numbers
        report.meta[f"{_EXPERIMENTS[section][2]}_config"] = result.config
    seconds = time.perf_counter() - start
    report.intro = _intro(size, config.n_basis, seconds)
    report.meta.update({"size": size, "seconds": seconds, "sections": sections})
    md, js = report.write()
    progress(f"report: {md}  summary: {js}  ({seconds:.1f} s)")
    return {"size": size, "seconds": seconds, "report": str(md), "summary": str(js), **results}


if __name__ == "__main__":
    main()
