"""(Private) What the scenario command lines share: argument checks that fail as usage errors (exit 2,
one line, no traceback) before any work starts, and the run -> save -> report step.

Used by the ``drake-dmp`` subcommands (:mod:`drake_dmp.cli`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from drake_dmp.report import Report
from drake_dmp.results import ExperimentResult, load_result, save_result

__all__ = ["check_config_dir", "check_config_file", "check_out_dir", "headless_figures", "load_config_or_exit",
           "load_report_or_exit", "progress", "report_only", "save_and_report"]


def headless_figures() -> None:
    """Figures without a display: matplotlib's Agg backend."""
    import matplotlib  # optional: the plots extra

    matplotlib.use("Agg")


def progress(line: str) -> None:
    """A command's progress line, printed at once."""
    print(line, flush=True)


def check_out_dir(parser: argparse.ArgumentParser, out: Path) -> Path:
    """``out`` may be created or is a directory; a path through or onto a file is a usage error."""
    out = Path(out)
    for part in [out, *out.parents]:
        if part.exists() and not part.is_dir():
            parser.error(f"--out {out}: {part} is a file, not a directory")
    return out


def check_config_dir(parser: argparse.ArgumentParser, path: Path | None, *, flag: str = "--config-dir"):
    """``path`` (given on the command line) must be an existing directory."""
    if path is not None and not Path(path).is_dir():
        parser.error(f"{flag} {path}: no such directory")
    return path


def check_config_file(parser: argparse.ArgumentParser, path: Path | None, *, flag: str = "--config"):
    """``path`` (given on the command line) must be an existing file."""
    if path is not None and not Path(path).is_file():
        parser.error(f"{flag} {path}: no such file")
    return path


def load_config_or_exit(parser: argparse.ArgumentParser, load, *args, what: str, **kwargs):
    """``load(*args, **kwargs)`` then ``validate()``; any error of the file or of a value is a
    usage error naming ``what`` (e.g. the file) and the message (which names the key)."""
    try:
        config = load(*args, **kwargs)
        if hasattr(config, "validate"):
            config.validate()
    except (ValueError, TypeError, RuntimeError, FileNotFoundError, OSError) as err:
        message = " ".join(str(err).split())
        parser.error(f"{what}: {message}")
    return config


def load_report_or_exit(parser: argparse.ArgumentParser, out: Path):
    """``Report.load(out)``; a corrupt or foreign ``summary.json`` there is a usage error."""
    try:
        return Report.load(out)
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        parser.error(f"--out {out}: {err}")


def save_and_report(module, result: ExperimentResult, *, report, progress=None) -> ExperimentResult:
    """Saves ``result`` under the report's directory (:func:`save_result`), lets ``module``
    write its report sections from it, and writes the report (so each finished section is on
    disk even if a later one fails)."""
    progress = progress or (lambda line: None)
    save_result(result, report.out_dir)
    t0 = time.perf_counter()
    module.write_report(report, result)
    report.write()
    progress(f"[{result.section}] report and figures ... {time.perf_counter() - t0:.1f} s")
    return result


def report_only(parser: argparse.ArgumentParser, directory: Path, modules, *, require_all: bool = True) -> list:
    """``--report-only DIR``: writes the report sections of ``modules`` (experiment packages,
    each with ``SECTION`` and ``write_report``) in ``directory`` again from the results saved
    there (:func:`~drake_dmp.results.load_result`), without simulating; returns the
    results. A missing directory, a corrupt saved result or report, or (``require_all``) a
    section without a saved result is a usage error; otherwise sections without one are skipped."""
    directory = Path(directory)
    if not directory.is_dir():
        parser.error(f"--report-only {directory}: no such directory")
    report = load_report_or_exit(parser, directory)
    results = []
    for module in modules:
        try:
            result = load_result(directory, module.SECTION)
        except FileNotFoundError as err:
            if require_all:
                parser.error(f"--report-only {directory}: {err}")
            continue
        except ValueError as err:
            parser.error(f"--report-only {directory}: {err}")
        module.write_report(report, result)
        results.append(result)
    if not results:
        parser.error(f"--report-only {directory}: no saved results there")
    md, js = report.write()
    print(f"report (from the saved results of {', '.join(r.section for r in results)}): {md}  summary: {js}",
          flush=True)
    return results

