"""Sec. 3.2 of Forte et al. (2012) in Drake: vision-guided reaching and grasping with the HOAP-3.

A thin command line over ``drake_dmp.experiments.hoap3_vision``: builds 140 synthetic kinesthetic
demonstrations of the right arm, their vision-estimated queries and the MPG (N by leave-one-out),
then runs the behaviours

    static    a static object in the workspace (closed loop with vision)
    accuracy  accuracy map on a 1 cm grid, the systematic vision error learned or not
    moving    the object moves during the reach (Fig. 10)
    walking   the object is outside the workspace: walk, then reach
    left_arm  the right arm's database with the joint signs changed drives the left arm
    faults    dropped frames and outliers of the vision
    camera    the same with a rendered stereo camera (VTK): demonstrations' queries, accuracy map,
              static / moving / walking / left arm, occlusion and a second object of the same colour

and adds sections "3.2a" .. "3.2g" to the report in --out (other sections are kept):

    <out>/report.md, <out>/summary.json, <out>/figures/fig32*.png,
    <out>/logs/3.2/result.json and <group>.npz (what run() returned; --report-only rewrites from them)

    drake-dmp hoap3-vision [--full] [--out results/paper] [--config FILE]
                                     [--behaviours static,moving] [--static] [--moving] ...
                                     [--report-only DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from drake_dmp import resources
from drake_dmp.cli._common import (check_config_file, check_out_dir, headless_figures, load_config_or_exit,
                                   load_report_or_exit, progress, report_only, save_and_report)
from drake_dmp.experiments import hoap3_vision

DEFAULT_CONFIG = resources.config_path("hoap3_vision")
BEHAVIOURS = ("static", "accuracy", "moving", "walking", "left_arm", "faults", "camera")


def load_config(path: Path | None = None, *, full: bool = False):
    """The Hoap3VisionConfig from ``path`` (``drake_dmp.experiments.hoap3_vision.load_config``)."""
    return hoap3_vision.load_config(path, full=full)


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The command line of ``drake-dmp hoap3-vision``."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true",
                        help="the full leave-one-out sweep over N and the rendered 1 cm accuracy map (the quick "
                             "size takes about 110 s on 2 cores: demonstrations 16 s, leave-one-out 31 s, each "
                             "behaviour 1-4 s, the rendered camera 36 s, report 14 s)")
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="results directory")
    parser.add_argument("--config", type=Path, default=None,
                        help="YAML config (default: the shipped one; `drake-dmp config hoap3_vision` prints it)")
    parser.add_argument("--behaviours", default=None, help="comma-separated subset of " + ",".join(BEHAVIOURS))
    for name in BEHAVIOURS:
        parser.add_argument(f"--{name.replace('_', '-')}", dest=f"only_{name}", action="store_true",
                            help=f"run the {name} behaviour (flags combine; none = all configured)")
    parser.add_argument("--report-only", type=Path, default=None, metavar="DIR",
                        help="write the 3.2 sections of DIR's report again from the result saved there")
    return parser


def main(argv=None, *, prog: str | None = None) -> dict:
    """Command line entry point; returns the numbers (also in summary.json)."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)

    headless_figures()

    if args.report_only is not None:
        results = report_only(parser, args.report_only, [hoap3_vision])
        return {"hoap3_vision": results[0].numbers}

    out = check_out_dir(parser, args.out)
    check_config_file(parser, args.config)
    config = load_config_or_exit(parser, load_config, args.config, full=args.full,
                                 what=str(args.config or DEFAULT_CONFIG))
    chosen = [e.strip() for e in args.behaviours.split(",") if e.strip()] if args.behaviours else []
    chosen += [name for name in BEHAVIOURS if getattr(args, f"only_{name}")]
    if chosen:
        config = load_config_or_exit(parser, lambda: dataclasses.replace(config, behaviours=list(dict.fromkeys(chosen))),
                                     what="--behaviours")
    report = load_report_or_exit(parser, out)
    size = "full" if args.full else "quick"

    start = time.perf_counter()
    progress(f"hoap3_vision: {size} size, behaviours {config.behaviours}, results in {out}")
    result = hoap3_vision.run(config, progress=progress)
    report.meta.update({"hoap3_vision_size": size, "hoap3_vision_config": dataclasses.asdict(config)})
    save_and_report(hoap3_vision, result, report=report, progress=progress)
    seconds = time.perf_counter() - start
    report.meta["hoap3_vision_seconds"] = seconds
    md, js = report.write()
    progress(f"report: {md}  summary: {js}  ({seconds:.1f} s)")
    return {"size": size, "seconds": seconds, "report": str(md), "summary": str(js), "hoap3_vision": result.numbers}


if __name__ == "__main__":
    main()
