"""What an experiment's ``run(config)`` returns, and how it is saved and read back.

Every experiment package under :mod:`drake_dmp.experiments` follows one contract (compute
apart from report), and so can a user's own study::

    result = experiment.run(config, progress=print)   # -> ExperimentResult, no report involved
    save_result(result, out_dir)                      # summary numbers + logs/<section>/*.npz
    experiment.write_report(report, result)           # sections, figures, rows: reads only result

and a report can be written again from a results directory without simulating::

    result = load_result(out_dir, section="3.3")      # what save_result wrote
    experiment.write_report(report, result)

``numbers`` are JSON-able (they go to ``summary.json["results"][section]``); ``logs`` are named
groups of numpy arrays (the signals and grids that figures are drawn from), saved as one npz
file per group under ``<out_dir>/logs/<section>/<group>.npz``; ``config`` is the experiment's
config as a dict (``dataclasses.asdict``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_dmp._io import atomic_save_npz, load_npz
from drake_dmp.report import atomic_write_text, to_jsonable

__all__ = ["ExperimentResult", "load_result", "log_dir", "save_result"]

_LOG_FORMAT = "drake_dmp.ExperimentLog"
_LOG_VERSION = 1
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass
class ExperimentResult:
    """The output of one experiment's ``run``: ``section`` (the report key, e.g. ``"3.3"``),
    JSON-able ``numbers``, ``logs`` (group name -> {array name -> np.ndarray}) and the
    ``config`` used (a dict)."""

    section: str
    numbers: dict
    logs: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)

    def log(self, group: str) -> dict:
        """The arrays of log group ``group`` (KeyError naming the groups there are)."""
        try:
            return self.logs[group]
        except KeyError:
            raise KeyError(f"{self.section}: no log group {group!r} (have {sorted(self.logs)})") from None


def _check_name(name: str, what: str) -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ValueError(f"{what} must be a file-name-safe string ([A-Za-z0-9_.-], not starting with . or -), "
                         f"got {name!r}")
    return name


def log_dir(out_dir, section: str) -> Path:
    """``<out_dir>/logs/<section>``, where :func:`save_result` writes the section's logs."""
    return Path(out_dir) / "logs" / _check_name(section, "section")


def save_result(result: ExperimentResult, out_dir) -> Path:
    """Writes ``result.logs`` as npz files under :func:`log_dir` (each atomically) and
    ``numbers`` + ``config`` as ``<log_dir>/result.json``; returns that directory. The report
    (``summary.json``) gets the numbers through ``Report.add_results`` in ``write_report``."""
    directory = log_dir(out_dir, result.section)
    directory.mkdir(parents=True, exist_ok=True)
    for group, arrays in result.logs.items():
        _check_name(group, f"{result.section}: log group")
        if not isinstance(arrays, dict):
            raise TypeError(f"{result.section}: log group {group!r} must be a dict of arrays, got "
                            f"{type(arrays).__name__}")
        atomic_save_npz(directory / f"{group}.npz", {str(k): np.asarray(v) for k, v in arrays.items()},
                        format_name=_LOG_FORMAT, version=_LOG_VERSION)

    text = json.dumps({"section": result.section, "numbers": to_jsonable(result.numbers),
                       "config": to_jsonable(result.config), "logs": sorted(result.logs)},
                      indent=1, allow_nan=False)
    atomic_write_text(directory / "result.json", text + "\n")
    return directory


def load_result(out_dir, section: str) -> ExperimentResult:
    """The :class:`ExperimentResult` that :func:`save_result` wrote for ``section`` under
    ``out_dir`` (FileNotFoundError / ValueError naming the file when it is missing or corrupt)."""
    directory = log_dir(out_dir, section)
    path = directory / "result.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no saved result of section {section!r} (run the experiment first)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: not a readable result: {err}") from None
    if not isinstance(data, dict) or data.get("section") != section or not isinstance(data.get("numbers"), dict):
        raise ValueError(f"{path}: not a saved result of section {section!r}")
    logs = {}
    for group in data.get("logs", []):
        arrays, _ = load_npz(directory / f"{_check_name(group, 'log group')}.npz", format_name=_LOG_FORMAT,
                             supported_versions=(_LOG_VERSION,))
        logs[group] = arrays
    return ExperimentResult(section=section, numbers=data["numbers"], logs=logs, config=data.get("config", {}))
