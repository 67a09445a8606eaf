"""drake-dmp own-robot (drake_dmp.cli.own_robot): a user's arm from a URDF, an MPG from a database file, the closed
loop with the switcher, named logs, a Meshcat replay. Runs the example as a
user would, with its defaults (the shipped 3-joint arm and database).

Bounds measured with Drake 1.51.1 (values in the comments).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from drake_dmp.analysis import NamedSignals

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def own_robot(load_scenario):
    return load_scenario("own_robot")


def test_example_runs_with_its_defaults(own_robot, tmp_path, capsys):
    summary = own_robot.main(["--out", str(tmp_path)])
    printed = capsys.readouterr().out
    assert "arm3.urdf: 27 demonstrations" in printed
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["tool_error_m"] == summary["tool_error_m"] and saved["switches"] == summary["switches"]
    # The pushed run: HIGH -> LOW during the 30 N push (0.4-0.7 s), back to HIGH after the
    # release dwell, then the restarted DMP reaches the generalized goal.
    modes = [(s["from"], s["to"]) for s in summary["switches"]]
    assert modes == [(0, 1), (1, 0)]
    t_low, t_high = summary["switches"][0]["t"], summary["switches"][1]["t"]
    # Measured: LOW at 0.467 s (67 ms into the push), HIGH again at 0.880 s (the release dwell).
    assert 0.42 < t_low < 0.5 and 0.85 < t_high < 0.92
    # Measured: the tool ends 1.48 mm from the query (the GPR between 27 demonstrations); the
    # joints track the plan to 0.0132 rad before the push.
    assert summary["tool_error_m"] < 1.8e-3
    assert summary["tracking_error_before_push_rad"] < 0.016
    state = NamedSignals.load(tmp_path / "signals_state.npz")
    assert state.names[:3] == ("joint1", "joint2", "joint3")
    assert (tmp_path / "diagram.dot").read_text().startswith("digraph")
    if "meshcat_bytes" in summary:
        assert (tmp_path / "meshcat_replay.html").stat().st_size == summary["meshcat_bytes"] > 10_000


def test_example_usage_errors(own_robot, tmp_path, capsys):
    for argv, message in ((["--arm", str(tmp_path / "none.urdf")], "no such file"),
                          (["--database", str(tmp_path / "none.npz")], "make one with --make-database"),
                          (["--query", "0.3", "0.1"], "--query has 2 numbers"),
                          (["--frame", "hand"], "no frame 'hand'")):
        with pytest.raises(SystemExit) as info:
            own_robot.main(argv + ["--out", str(tmp_path), "--no-meshcat"])
        assert info.value.code == 2
        assert message in capsys.readouterr().err


def test_example_database_is_what_make_database_writes(own_robot, tmp_path):
    import drake_dmp as dd

    path = own_robot.make_database(arm=own_robot.DEFAULT_ARM, frame="tool", path=tmp_path / "demos.npz")
    made, shipped = dd.TrajectoryDatabase.load(path), dd.TrajectoryDatabase.load(own_robot.DEFAULT_DATABASE)
    assert len(made) == len(shipped) == 27
    for a, b in zip(made, shipped):
        np.testing.assert_allclose(a.query, b.query, atol=1e-12)
        np.testing.assert_allclose(a.y, b.y, atol=1e-9)
