"""Sec. 3.2 of Forte et al. (2012) in Drake: vision-guided reaching and grasping with the HOAP-3.

Builds 140 synthetic kinesthetic demonstrations of the right arm, their vision-estimated queries
and the MPG (N by leave-one-out), then runs the behaviours (each also a function of
drake_dmp.experiments.hoap3_vision):

    static    a static object in the workspace (closed loop with vision)
    accuracy  accuracy map on a 1 cm grid, the systematic vision error learned or not
    moving    the object moves during the reach (Fig. 10)
    walking   the object is outside the workspace: walk, then reach
    left_arm  the right arm's database with the joint signs changed drives the left arm
    faults    dropped frames and outliers of the vision

and adds sections "3.2a" .. "3.2g" to the report in --out (other sections are kept):

    <out>/report.md, <out>/summary.json, <out>/figures/fig32*.png, <out>/logs/hoap3_vision_*.npz

    python scenarios/hoap3_vision.py [--full] [--out results/paper] [--config FILE]
                                     [--behaviours static,moving] [--static] [--moving] ...
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

_REPO = Path(__file__).resolve().parents[1]
if str(_REPO) not in sys.path:  # running from a checkout without installing
    sys.path.insert(0, str(_REPO))

DEFAULT_CONFIG = _REPO / "scenarios" / "configs" / "hoap3_vision.yaml"
BEHAVIOURS = ("static", "accuracy", "moving", "walking", "left_arm", "faults")


def load_config(path: Path | None = None, *, full: bool = False):
    """The Hoap3VisionConfig from ``path`` (its ``quick``/``full`` entry if it has them, else the
    whole file); the built-in defaults when ``path`` is None and no default file exists."""
    from drake_dmp.experiments import load_sized_config
    from drake_dmp.experiments.hoap3_vision import Hoap3VisionConfig

    if path is None:
        return load_sized_config(Hoap3VisionConfig, DEFAULT_CONFIG, full=full, required=False)
    return load_sized_config(Hoap3VisionConfig, path, full=full)


def main(argv=None) -> dict:
    """Command line entry point; returns the numbers (also in summary.json)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="the full leave-one-out sweep over N")
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="results directory")
    parser.add_argument("--config", type=Path, default=None,
                        help=f"YAML config (default {DEFAULT_CONFIG.relative_to(_REPO)})")
    parser.add_argument("--behaviours", default=None, help="comma-separated subset of " + ",".join(BEHAVIOURS))
    for name in BEHAVIOURS:
        parser.add_argument(f"--{name.replace('_', '-')}", dest=f"only_{name}", action="store_true",
                            help=f"run the {name} behaviour (flags combine; none = all configured)")
    args = parser.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")

    from drake_dmp.experiments import hoap3_vision
    from drake_dmp.report import Report

    config = load_config(args.config, full=args.full)
    chosen = [e.strip() for e in args.behaviours.split(",") if e.strip()] if args.behaviours else []
    chosen += [name for name in BEHAVIOURS if getattr(args, f"only_{name}")]
    if chosen:
        config = dataclasses.replace(config, behaviours=list(dict.fromkeys(chosen)))
    config.validate()
    size = "full" if args.full else "quick"

    def progress(line: str) -> None:
        print(line, flush=True)

    start = time.perf_counter()
    progress(f"hoap3_vision: {size} size, behaviours {config.behaviours}, results in {args.out}")
    report = Report.load(args.out)
    results = hoap3_vision.run(config, report=report, progress=progress)
    seconds = time.perf_counter() - start
    report.meta.update({"hoap3_vision_size": size, "hoap3_vision_seconds": seconds,
                        "hoap3_vision_config": dataclasses.asdict(config)})
    md, js = report.write()
    progress(f"report: {md}  summary: {js}  ({seconds:.1f} s)")
    return {"size": size, "seconds": seconds, "report": str(md), "summary": str(js), "hoap3_vision": results}


if __name__ == "__main__":
    main()
