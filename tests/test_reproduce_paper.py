"""drake-dmp reproduce (drake_dmp.cli.reproduce; smoke test at a tiny size) and drake_dmp.report.Report."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from drake_dmp.report import Report, atomic_write_text, to_jsonable

REPO = Path(__file__).resolve().parents[1]

TINY_YAML = """
train_spacing: 0.06
test_spacing: 0.02
extension_margin: 0.02
n_basis: [6, 10]
compare_n_basis: 10
compare_all_parameter_ml: false
timing_repeats_mpg: 10
timing_repeats_rtg: 2
"""


# Section 3.2 at a tiny size (30 demonstrations), one behaviour: the wiring, not the numbers
# (tests/test_hoap3_vision.py tests those).
TINY_VISION_YAML = """
lattice_shape: [2, 4, 4]
n_demos: 30
loo_n_basis: [6, 10]
loo_approximation: false
compare_filters: false
compare_hyperparams_from: ""
behaviours: [static]
"""


# Section 3.3 at a tiny size (2 x 24 demonstrations), one push-free run of the paper's scheme in this process.
TINY_SWITCHING_YAML = """
grid_shape: [2, 4, 3]
n_basis: [10]
processes: 0
campaign: {variants: [generalized], cross_side_runs: 0, same_side_runs: 0, no_push_runs: 1, demo_replays: 0}
"""


@pytest.fixture(scope="module")
def scenario(load_scenario):
    return load_scenario("reproduce_paper")


def test_main_tiny(scenario, tmp_path, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY_YAML)
    out = tmp_path / "paper"
    # A section another program added earlier must survive the run.
    earlier = Report(out)
    earlier.add_section("3.2 HOAP-3 reaching (Drake)", "kept", key="3.2")
    earlier.add_comparison_row("vision error", "1.8 cm", "1.7 cm")
    earlier.write()

    configs = tmp_path / "configs"
    configs.mkdir()
    (configs / "hoap3_vision.yaml").write_text(TINY_VISION_YAML)
    (configs / "iiwa_switching.yaml").write_text(TINY_SWITCHING_YAML)
    result = scenario.main(["--out", str(out), "--config", str(config), "--config-dir", str(configs)])
    printed = capsys.readouterr().out
    assert "[3.1b] goal error on 196 queries" in printed
    assert result["size"] == "quick"
    sim = result["sim_generalization"]
    assert set(sim) >= {"training", "goal_error", "trajectory_error", "query_time", "loo", "goal_only"}
    assert sim["goal_error"]["n_basis"] == 10
    md = (out / "report.md").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert md.startswith("# Reproduction of Forte")
    assert "## Paper vs. ours" in md and "| 3.1b | mean goal error inside the box" in md
    assert "| 3.2 | vision error | 1.8 cm | 1.7 cm |" in md
    titles = [s["title"] for s in summary["report"]["sections"]]
    assert titles[0].startswith("3.2") and any(t.startswith("3.1f") for t in titles)
    assert summary["meta"]["size"] == "quick"
    assert summary["meta"]["sim_generalization_config"]["train_spacing"] == 0.06
    # 7 figures of 3.1 and 3 of the Drake run, whose Meshcat replay is linked from the report.
    assert len([p for p in (out / "figures").glob("*.png") if not p.name.startswith("hoap3")]) >= 10
    assert "hoap3_vision" in result and "static" in result["hoap3_vision"]
    assert any(s["key"].startswith("3.2a") for s in summary["report"]["sections"])
    assert "iiwa_switching" in result
    assert any(s["key"].startswith("3.3") for s in summary["report"]["sections"])
    assert result["sim_drake_run"]["summary"]["final_error_vs_query_mm_mean"] > 0
    if result["sim_drake_run"]["meshcat"]["available"]:
        assert (out / "meshcat_sim_reaches.html").stat().st_size > 10_000
        assert "meshcat_sim_reaches.html" in md
    assert summary["results"]["3.1b"]["mean_mm"] == pytest.approx(sim["goal_error"]["mean_mm"])

    # Re-running a subset replaces this program's sections in place and keeps the others.
    scenario.main(["--out", str(out), "--config", str(config), "--experiments", "goal_error",
                   "--sections", "3.1"])
    summary2 = json.loads((out / "summary.json").read_text())
    keys = [s["key"] for s in summary2["report"]["sections"]]
    assert keys.count("3.1b") == 1 and "3.2" in keys and "3.1e" in keys
    assert summary2["results"]["3.1b"]["mean_mm"] == pytest.approx(sim["goal_error"]["mean_mm"])


def test_load_config_default_file(scenario):
    from drake_dmp.experiments.sim_generalization import SimGeneralizationConfig
    assert scenario.load_config(None, full=False) == SimGeneralizationConfig()
    assert scenario.load_config(None, full=True) == SimGeneralizationConfig.full()
    with pytest.raises(FileNotFoundError):
        scenario.load_config(Path("/nonexistent.yaml"), full=False)


def test_report_sections_rows_and_reload(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    report = Report(tmp_path / "r", intro="intro text")
    with pytest.raises(ValueError, match="section"):
        report.add_text("no section yet")
    report.add_section("3.1a First", "alpha", key="3.1a")
    fig = Figure()
    fig.add_subplot().plot([0, 1], [1, 0])
    path = report.add_figure("f1", fig, caption="a | b")
    assert path == tmp_path / "r" / "figures" / "f1.png" and path.stat().st_size > 1000
    report.add_comparison_row("q1", "1 mm", "2 mm", "n")
    report.add_results("3.1a", {"x": np.float64(1.5), "arr": np.arange(3), "bad": float("nan")})
    report.add_section("3.1b Second", "beta", key="3.1b")
    report.add_comparison_row("q2", "p", "o")
    md, js = report.write()
    text = md.read_text()
    assert text.index("## 3.1a First") < text.index("## 3.1b Second")
    assert "![a \\| b](figures/f1.png)" in text
    data = json.loads(js.read_text())
    assert data["results"]["3.1a"] == {"x": 1.5, "arr": [0, 1, 2], "bad": None}

    # Reload, replace 3.1a (its rows and results go), append 3.3.
    again = Report.load(tmp_path / "r")
    assert again.intro == "intro text" and [s.key for s in again.sections] == ["3.1a", "3.1b"]
    again.add_section("3.1a First, again", "gamma", key="3.1a")
    again.add_section("3.3 KUKA", "delta", key="3.3")
    again.write()
    data = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert [s["key"] for s in data["report"]["sections"]] == ["3.1a", "3.1b", "3.3"]
    assert [r["quantity"] for r in data["comparison"]] == ["q2"]
    assert "3.1a" not in data["results"]
    text = (tmp_path / "r" / "report.md").read_text()
    assert "gamma" in text and "alpha" not in text
    with pytest.raises(ValueError, match="figure name"):
        again.add_figure("../escape", Figure())


def test_report_load_rejects_foreign_json(tmp_path):
    (tmp_path / "summary.json").write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match="not a drake_dmp.Report"):
        Report.load(tmp_path)
    assert Report.load(tmp_path / "empty").sections == []


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "report.md"
    atomic_write_text(target, "old")

    def broken_replace(src, dst):
        raise OSError("disk full")
    monkeypatch.setattr("drake_dmp._io.os.replace", broken_replace)
    with pytest.raises(OSError):
        atomic_write_text(target, "new")
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


def test_to_jsonable():
    assert to_jsonable({"a": np.int64(3), "b": (np.float32(0.5), math.inf), "c": np.bool_(True)}) == {
        "a": 3, "b": [0.5, None], "c": True}
    with pytest.raises(TypeError):
        to_jsonable(object())


@pytest.mark.parametrize("make_args, message", [
    (lambda tmp: ["--out", str(_file(tmp, "a_file"))], "is a file, not a directory"),
    (lambda tmp: ["--out", str(_file(tmp, "a_file") / "sub")], "is a file, not a directory"),
    (lambda tmp: ["--config-dir", str(tmp / "missing")], "--config-dir .*missing: no such directory"),
    (lambda tmp: ["--config", str(tmp / "missing.yaml")], "--config .*missing.yaml: no such file"),
    (lambda tmp: ["--config", str(_file(tmp, "bad.yaml", "train_spacing: abc\n"))],
     r"bad\.yaml: SimGeneralizationConfig\.train_spacing: "),
    (lambda tmp: ["--config", str(_file(tmp, "typo.yaml", "train_spacng: 0.03\n"))],
     r"typo\.yaml: SimGeneralizationConfig\.train_spacng: .*unknown"),
    (lambda tmp: ["--out", str(_corrupt_summary(tmp))], "--out .*: .*summary.json"),
    (lambda tmp: ["--experiments", "goal_eror"], r"--experiments: unknown \['goal_eror'\]"),
    (lambda tmp: ["--sections", "3.4"], r"--sections: unknown \['3.4'\]"),
    (lambda tmp: ["--report-only", str(tmp / "missing")], "--report-only .*missing: no such directory"),
    (lambda tmp: ["--report-only", str(tmp)], "--report-only .*: no saved results there"),
])
def test_cli_errors_are_usage_errors_before_any_work(scenario, tmp_path, capsys, make_args, message):
    """Issue 15: every argument and config error is exit 2 with one line, no traceback, before
    any experiment starts (each case returns in well under a second)."""
    import re
    import time

    start = time.perf_counter()
    with pytest.raises(SystemExit) as info:
        scenario.main(make_args(tmp_path))
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and re.search(message, err), err
    assert time.perf_counter() - start < 5.0


def _file(tmp: Path, name: str, text: str = "x\n") -> Path:
    path = tmp / name
    path.write_text(text)
    return path


def _corrupt_summary(tmp: Path) -> Path:
    out = tmp / "out"
    out.mkdir()
    (out / "summary.json").write_text("{not json")
    return out
