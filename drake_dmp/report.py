"""The paper-reproduction report: a Markdown page with figures, and a JSON summary of numbers.

A :class:`Report` lives in a results directory::

    results/paper/
        report.md        the report: a "paper vs. ours" table, then one section per experiment
        summary.json     every number (``results``), the comparison rows, and the report's
                         sections (so that a later run can append to the same report)
        figures/*.png    the figures embedded in report.md

Experiments add to it and never need to know about each other::

    report = Report("results/paper")                      # or Report.load(...) to extend
    report.add_section("3.1b Goal error", "text ...", key="3.1b")
    report.add_figure("fig2_goal_error", fig, caption="Goal error per z-plane")
    report.add_comparison_row("mean goal error", "0.8 mm", "0.71 mm", note="1 cm grid")
    report.add_results("3.1b", {"goal_error_mean_mm": 0.71})
    report.write()

Sections have keys (default: derived from the title); adding a section with an existing key
replaces it in place together with its comparison rows and results, so re-running one
experiment updates the report without touching the others. :meth:`Report.load` restores a
report written earlier from its ``summary.json``, so later sections (e.g. a Drake run of 3.1,
the HOAP-3 experiment of 3.2, the KUKA experiment of 3.3) can be appended by another program.

Every file is written atomically (a temporary file in the same directory, then
``os.replace``): an interrupted run never destroys an existing report or figure.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_dmp._io import as_path, atomic_write
from drake_dmp._validate import is_integer

__all__ = ["Report", "Section", "ComparisonRow", "atomic_write_text", "to_jsonable"]

FORMAT_NAME = "drake_dmp.Report"
FORMAT_VERSION = 1
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def to_jsonable(value):
    """Plain JSON types for numbers, arrays, dicts and lists; non-finite floats become None."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot store {type(value).__name__} in summary.json: {value!r}")


def _atomic_replace(path: Path, write) -> Path:
    """:func:`drake_dmp._io.atomic_write` (symlinks written through, long names), creating the
    folder first."""
    path = as_path(path)
    if not path.is_symlink():
        path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, write)


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` via a temporary file and ``os.replace``
    (:func:`drake_dmp._io.atomic_write`: a symlink is written through to its target)."""
    if not isinstance(text, str):
        raise TypeError(f"atomic_write_text: text must be a str, got {type(text).__name__}")
    return _atomic_replace(path, lambda f: f.write(text.encode("utf-8")))


@dataclass
class ComparisonRow:
    """One line of the paper-vs-ours table."""

    section: str
    quantity: str
    paper: str
    ours: str
    note: str = ""


@dataclass
class Section:
    """A report section: a title and Markdown blocks (text and figure references)."""

    key: str
    title: str
    blocks: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        return "\n\n".join(b.strip("\n") for b in self.blocks if b.strip())


def _check_str(value, where: str) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{where} must be a str, got {type(value).__name__}: {value!r}"[:200])
    return value


def _json_field(data: dict, key: str, kind: type, default):
    value = data.get(key, default)
    return _json_item(value, kind, key)


def _json_item(value, kind: type, where: str):
    if not isinstance(value, kind):
        raise ValueError(f"'{where}' must be a JSON {kind.__name__}, got {type(value).__name__}")
    return value


def _cell(value) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


class Report:
    """A Markdown report with figures and a JSON summary in ``out_dir`` (module docstring)."""

    def __init__(self, out_dir, *, title: str = "Reproduction of Forte, Gams, Morimoto, Ude (2012)",
                 intro: str = "", figures_dir: str = "figures"):
        self.out_dir = as_path(out_dir, "Report: out_dir")
        for name, value in (("title", title), ("intro", intro), ("figures_dir", figures_dir)):
            if not isinstance(value, str):
                raise TypeError(f"Report: {name} must be a str, got {type(value).__name__}")
        self.title = title
        self.intro = intro
        if not _NAME_RE.match(figures_dir):
            raise ValueError(f"figures_dir must be a plain folder name, got {figures_dir!r}")
        self.figures_dir = figures_dir
        self.sections: list[Section] = []
        self.rows: list[ComparisonRow] = []
        self.results: dict = {}
        self.meta: dict = {}
        self._current: str | None = None

    # ---------------------------------------------------------------- building
    @staticmethod
    def _slug(title: str) -> str:
        slug = re.sub(r"[^A-Za-z0-9.]+", "-", title).strip("-").lower()
        return slug or "section"

    def section(self, key: str) -> Section:
        _check_str(key, "Report.section: key")
        for s in self.sections:
            if s.key == key:
                return s
        raise KeyError(f"report has no section {key!r}; sections: {[s.key for s in self.sections]}")

    def add_section(self, title: str, markdown: str = "", *, key: str | None = None) -> Section:
        """Start (or replace, if ``key`` exists) a section; it becomes the current section.

        Replacing keeps the section's position and drops its old blocks, comparison rows and
        results.
        """
        _check_str(title, "Report.add_section: title")
        _check_str(markdown, "Report.add_section: markdown")
        if key is not None:
            _check_str(key, "Report.add_section: key")
        key = self._slug(title) if key is None else str(key)
        new = Section(key=key, title=title, blocks=[markdown] if markdown else [])
        for i, s in enumerate(self.sections):
            if s.key == key:
                self.sections[i] = new
                self.rows = [r for r in self.rows if r.section != key]
                self.results.pop(key, None)
                break
        else:
            self.sections.append(new)
        self._current = key
        return new

    def _target(self, section: str | None) -> Section:
        if section is not None:
            _check_str(section, "section")
            return self.section(section)
        if self._current is None:
            raise ValueError("add a section first (add_section) or name one with section=")
        return self.section(self._current)

    def add_text(self, markdown: str, *, section: str | None = None) -> None:
        """Append a Markdown block to ``section`` (default: the current section)."""
        _check_str(markdown, "Report.add_text: markdown")
        self._target(section).blocks.append(markdown)

    def add_figure(self, name: str, fig, *, caption: str = "", section: str | None = None,
                   dpi: int = 110, close: bool = True) -> Path:
        """Save a matplotlib figure as ``figures/<name>.png`` (atomically) and embed it.

        Returns the PNG path. ``close`` closes the figure afterwards.
        """
        _check_str(name, "Report.add_figure: name")
        _check_str(caption, "Report.add_figure: caption")
        if not callable(getattr(fig, "savefig", None)):
            raise TypeError(f"Report.add_figure: fig must be a matplotlib figure, got {type(fig).__name__}")
        if not (is_integer(dpi) and isinstance(dpi, (int, np.integer)) and 1 <= dpi <= 10_000):
            raise ValueError(f"Report.add_figure: dpi must be an integer in [1, 10000], got {dpi!r}")
        if not isinstance(close, (bool, np.bool_)):
            raise TypeError(f"Report.add_figure: close must be True or False, got {close!r}")
        if name.endswith(".png"):
            name = name[:-4]
        if not _NAME_RE.match(name):
            raise ValueError(f"figure name must be a plain file name, got {name!r}")
        target = self._target(section)
        path = self.out_dir / self.figures_dir / f"{name}.png"
        _atomic_replace(path, lambda f: fig.savefig(f, format="png", dpi=dpi, bbox_inches="tight"))
        if close:
            import matplotlib.pyplot as plt  # optional: the plots extra
            plt.close(fig)
        rel = f"{self.figures_dir}/{name}.png"
        block = f"![{_cell(caption) or name}]({rel})"
        if caption:
            block += f"\n\n*{caption}*"
        target.blocks.append(block)
        if rel not in target.figures:
            target.figures.append(rel)
        return path

    def add_comparison_row(self, quantity: str, paper, ours, note: str = "", *,
                           section: str | None = None) -> None:
        """A row of the paper-vs-ours table (belongs to ``section``, default the current one).
        ``paper``, ``ours`` and ``note`` are printed with ``str()``."""
        _check_str(quantity, "Report.add_comparison_row: quantity")
        key = self._target(section).key if (section is not None or self._current) else "general"
        self.rows.append(ComparisonRow(section=key, quantity=str(quantity), paper=str(paper),
                                       ours=str(ours), note=str(note)))

    def add_results(self, key: str, numbers: dict) -> None:
        """Store numbers (a dict) under ``summary.json["results"][key]`` (replacing earlier ones)."""
        _check_str(key, "Report.add_results: key")
        if not isinstance(numbers, dict):
            raise TypeError(f"Report.add_results: numbers must be a dict, got {type(numbers).__name__}")
        self.results[str(key)] = to_jsonable(numbers)

    # ---------------------------------------------------------------- output
    def markdown(self) -> str:
        lines = [f"# {self.title}", ""]
        if self.intro:
            lines += [self.intro.strip("\n"), ""]
        if self.rows:
            titles = {s.key: s.title for s in self.sections}
            lines += ["## Paper vs. ours", "",
                      "| section | quantity | paper | ours | note |", "|---|---|---|---|---|"]
            for r in self.rows:
                sec = titles.get(r.section, r.section).split(" ")[0]
                lines.append(f"| {_cell(sec)} | {_cell(r.quantity)} | {_cell(r.paper)} | "
                             f"{_cell(r.ours)} | {_cell(r.note)} |")
            lines.append("")
        for s in self.sections:
            lines += [f"## {s.title}", ""]
            body = s.markdown()
            if body:
                lines += [body, ""]
        return "\n".join(lines)

    def summary(self) -> dict:
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "title": self.title,
            "written": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "meta": to_jsonable(self.meta),
            "comparison": [to_jsonable(r.__dict__) for r in self.rows],
            "results": self.results,
            "report": {
                "intro": self.intro,
                "figures_dir": self.figures_dir,
                "sections": [{"key": s.key, "title": s.title, "blocks": s.blocks,
                              "figures": s.figures} for s in self.sections],
            },
        }

    def write(self) -> tuple[Path, Path]:
        """Write ``report.md`` and ``summary.json`` atomically; returns their paths."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        summary = json.dumps(self.summary(), indent=2, allow_nan=False)
        json_path = atomic_write_text(self.out_dir / "summary.json", summary + "\n")
        md_path = atomic_write_text(self.out_dir / "report.md", self.markdown())
        return md_path, json_path

    @classmethod
    def load(cls, out_dir, **kwargs) -> "Report":
        """The report previously written to ``out_dir`` (a new empty one if there is none).

        Raises:
            ValueError: ``summary.json`` exists but is not a report summary of a known version.
        """
        out_dir = as_path(out_dir, "Report.load: out_dir")
        path = out_dir / "summary.json"
        if not path.is_file():
            return cls(out_dir, **kwargs)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ValueError(f"{path}: not a readable report summary: {err}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT_NAME or data.get("version") != FORMAT_VERSION:
            raise ValueError(f"{path}: not a {FORMAT_NAME} summary of version {FORMAT_VERSION}")
        try:
            state = _json_field(data, "report", dict, {})
            report = cls(out_dir, title=kwargs.get("title", _json_field(data, "title", str, "")),
                         intro=kwargs.get("intro", _json_field(state, "intro", str, "")),
                         figures_dir=_json_field(state, "figures_dir", str, "figures"))
            report.sections = []
            for i, sec in enumerate(_json_field(state, "sections", list, [])):
                where = f"report.sections[{i}]"
                sec = _json_item(sec, dict, where)
                report.sections.append(Section(
                    key=_json_item(sec.get("key"), str, f"{where}.key"),
                    title=_json_item(sec.get("title"), str, f"{where}.title"),
                    blocks=[_json_item(b, str, f"{where}.blocks[]") for b in _json_item(sec.get("blocks"), list, f"{where}.blocks")],
                    figures=[_json_item(f, str, f"{where}.figures[]") for f in _json_item(sec.get("figures", []), list, f"{where}.figures")]))
            report.rows = []
            for i, row in enumerate(_json_field(data, "comparison", list, [])):
                row = _json_item(row, dict, f"comparison[{i}]")
                names = {f.name for f in dataclasses.fields(ComparisonRow)}
                if not {"section", "quantity", "paper", "ours"} <= set(row) <= names:
                    raise ValueError(f"comparison[{i}] must have the keys {sorted(names)}, got {sorted(row)}")
                report.rows.append(ComparisonRow(**{k: _json_item(v, str, f"comparison[{i}].{k}") for k, v in row.items()}))
            report.results = dict(_json_field(data, "results", dict, {}))
            report.meta = dict(_json_field(data, "meta", dict, {}))
        except (TypeError, ValueError) as err:
            raise ValueError(f"{path}: not a valid report summary: {err}") from None
        return report
