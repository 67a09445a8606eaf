"""Smoke test of scenarios/demo.py (the one-screen example of the core API)."""

import importlib.util
import json
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_demo_generalizes_between_training_targets(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("demo", REPO / "scenarios" / "demo.py")
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)
    mean = demo.main(["--n-basis", "12", "--out", str(tmp_path)])
    assert "goal error (mm)" in capsys.readouterr().out
    # Measured at N = 12: MPG goal error 0.008 mm and path error 0.23 mm, RTG 0.03 / 0.43 mm.
    assert mean["mpg_goal_error_mm"] < 0.05
    assert mean["mpg_path_error_mm"] < 1.0
    assert mean["rtg_path_error_mm"] < 2.0
    saved = json.loads((tmp_path / "demo.json").read_text())
    assert saved["n_basis"] == 12 and len(saved["rows"]) == 8
