"""The documentation's result tables come from the committed results.

``docs/results/summary.json`` is the ``summary.json`` of ``drake-dmp reproduce`` (the main job,
quick size). Every number in the "ours" column of the README's headline table must appear in it
(to the digits printed, in the unit printed), so the README cannot go stale silently: a re-run
that changes a number fails this test until the README (or the results) are updated. The same
holds for the table of the full Sec. 3.3 campaign in ``docs/RESULTS.md`` and
``docs/results/iiwa_switching_full_summary.json``, the summary of
``drake-dmp iiwa-switching --full``.
"""

import json
import math
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SUMMARY = REPO / "docs" / "results" / "summary.json"
#: The Sec. 3.3 campaign at the full size (``drake-dmp iiwa-switching --full``), its own table.
FULL_3_3 = REPO / "docs" / "results" / "iiwa_switching_full_summary.json"
#: The page that holds that table.
RESULTS_PAGE = REPO / "docs" / "RESULTS.md"
#: Unit conversions between the summary (SI, or as stored) and the README (mm, us, %, ...).
SCALES = (1.0, 1e3, 1e-3, 1e6, 100.0)
_NUMBER = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)(?![\w.]*\d)")


def headline_rows(page: str, header: str = r"^\|\s*\|\s*paper\s*\|\s*ours\s*\|") -> list[list[str]]:
    """The cells of a table of a markdown page (the first table whose header line matches
    ``header``: by default the README's headline table, '| | paper | ours |')."""
    lines = page.splitlines()
    start = next(i for i, line in enumerate(lines) if re.match(header, line))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip().strip("|").split("|")])
    return rows


def numbers_in(cell: str) -> list[str]:
    """Numeric tokens of a table cell, leaving out code spans (`--full`, file names)."""
    text = re.sub(r"`[^`]*`", " ", cell)
    return _NUMBER.findall(text)


def leaves(value) -> list[float]:
    """Every number in a JSON value."""
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [float(value)] if math.isfinite(value) else []
    if isinstance(value, dict):
        return [x for v in value.values() for x in leaves(v)]
    if isinstance(value, list):
        return [x for v in value for x in leaves(v)]
    return []


def appears(token: str, values: list[float]) -> bool:
    """True if some value prints as ``token`` at its digits: as it is, or -- for a value that
    is not a whole number -- in another unit of :data:`SCALES` (m as mm, s as us, ...)."""
    digits = len(token.split(".")[1]) if "." in token else 0
    target = float(token)
    half = 0.5 * 10.0 ** -digits + 1e-9
    for v in values:
        scales = (1.0,) if v == round(v) else SCALES
        if any(abs(v * s - target) <= half for s in scales):
            return True
    return False


#: Row label prefix -> the summary's results and meta keys of that section.
SECTION_KEYS = {"3.1": ("3.1", "sim_drake_run", "sim_generalization"), "3.2": ("3.2", "hoap3_vision"),
                "3.3": ("3.3", "iiwa_switching")}


def section_values(data: dict, label: str) -> list[float]:
    """The numbers of the section a README row's label names (its first word, e.g. "3.2")."""
    prefixes = SECTION_KEYS[label.split()[0]]
    values = []
    for part in ("results", "meta"):
        for key, value in data[part].items():
            if key.startswith(prefixes):
                values += leaves(value)
    return values


@pytest.fixture(scope="module")
def summary():
    data = json.loads(SUMMARY.read_text(encoding="utf-8"))
    assert data["format"] == "drake_dmp.Report" and data["meta"]["size"] == "quick"
    return data


def test_every_headline_number_is_in_the_committed_results(summary):
    rows = headline_rows((REPO / "README.md").read_text(encoding="utf-8"))
    assert len(rows) >= 10
    missing = []
    for row in rows:
        assert len(row) == 3, row
        values = section_values(summary, row[0])
        for token in numbers_in(row[2]):
            if not appears(token, values):
                missing.append(f"{token!r} in the row {row[0]!r}")
    assert not missing, "README numbers not in docs/results/summary.json: " + "; ".join(missing)


def test_the_check_can_fail():
    values = [0.00081, 1349.4, 12.0]
    assert appears("0.81", values)          # m -> mm
    assert appears("1349", values)
    assert not appears("0.82", values)
    assert not appears("2000", values)
    assert not appears("2000", [2.0])       # a whole number is never rescaled
    assert numbers_in("12 of 12 (`--full`), 0.45 mm") == ["12", "12", "0.45"]


def test_every_number_of_the_full_3_3_campaign_table_is_in_its_committed_results():
    """The table of the full 3.3 campaign in docs/RESULTS.md (header '| 3.3 at the full size |
    ...') holds only numbers of ``docs/results/iiwa_switching_full_summary.json`` (the summary of
    ``drake-dmp iiwa-switching --full``)."""
    data = json.loads(FULL_3_3.read_text(encoding="utf-8"))
    assert data["format"] == "drake_dmp.Report"
    assert data["meta"]["iiwa_switching"]["size"] == "full"
    values = leaves(data["results"]["3.3"])
    rows = headline_rows(RESULTS_PAGE.read_text(encoding="utf-8"), header=r"^\|\s*3\.3 at the full size")
    assert len(rows) == 4, rows  # one row per variant
    missing = [f"{token!r} in the row {row[0]!r}" for row in rows for cell in row[1:] for token in numbers_in(cell)
               if not appears(token, values)]
    assert not missing, "docs/RESULTS.md numbers not in " + FULL_3_3.name + ": " + "; ".join(missing)
