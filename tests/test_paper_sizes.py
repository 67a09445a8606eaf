"""The headline numbers at the paper's sizes (slow: ``pytest -m slow``; the default run skips them).

Each test runs one experiment package at its quick size through
``drake_dmp.experiments.<name>.run(load_config())`` -- Sec. 3.1 at the paper's own size (75 reaches
on the 3 cm grid, the goal accuracy on the 1 cm grid) and its Drake run, Sec. 3.2 with the 140
demonstrations and the rendered camera, the Sec. 3.3 grasp campaign of four variants -- writes its report section into a
temporary :class:`~drake_dmp.report.Report` (the path of ``drake-dmp reproduce``), and
checks the numbers of the README's headline table against the committed
``docs/results/summary.json`` (``["results"][key]``): within 10 %, counts and choices (N chosen,
grasps, steps, frames) exactly. Timing numbers (query times, real-time factors) are not compared.
The runs are seeded: a failure is a changed result, not noise.
"""

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SUMMARY = REPO / "docs" / "results" / "summary.json"
REL = 0.10

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def committed() -> dict:
    """``summary.json["results"]`` of the committed main job (skips the tests if there is none)."""
    if not SUMMARY.is_file():
        pytest.skip(f"no committed results to compare with: {SUMMARY.relative_to(REPO)} is missing "
                    f"(written by drake-dmp reproduce --out docs/results)")
    return json.loads(SUMMARY.read_text(encoding="utf-8"))["results"]


def _report_results(tmp_path, package, result) -> dict:
    """The ``results`` the package's write_report stores for ``result`` (what summary.json gets)."""
    import matplotlib

    matplotlib.use("Agg")
    from drake_dmp.report import Report

    report = Report(tmp_path)
    package.write_report(report, result)
    return json.loads(json.dumps(report.results))  # as in summary.json (tuples -> lists)


def _at(numbers: dict, key: str, path: tuple):
    value = numbers[key]
    for part in path:
        value = value[part]
    return value


class Headline:
    """Compares the new results with the committed ones; collects every mismatch, then fails once
    with all of them (each naming the key, the committed and the new value)."""

    def __init__(self, got: dict, want: dict):
        self.got, self.want, self.failures, self.checked = got, want, [], 0

    def close(self, key: str, *path, rel: float = REL):
        want, got = _at(self.want, key, path), _at(self.got, key, path)
        self.checked += 1
        if not (isinstance(got, (int, float)) and abs(got - want) <= rel * abs(want)):
            self.failures.append(f'["{key}"]{list(path)}: committed {want!r}, now {got!r} (tolerance {rel:.0%})')

    def exact(self, key: str, *path):
        want, got = _at(self.want, key, path), _at(self.got, key, path)
        self.checked += 1
        if got != want:
            self.failures.append(f'["{key}"]{list(path)}: committed {want!r}, now {got!r} (must be equal)')

    def check(self):
        assert not self.failures, (f"{len(self.failures)} of {self.checked} headline numbers differ from "
                                   f"{SUMMARY.relative_to(REPO)}:\n" + "\n".join(self.failures))


def test_3_1_paper_size_goal_and_trajectory_errors_and_the_drake_run(committed, tmp_path):
    """README: mean goal error 0.81 mm (max 2.08) on the 1 cm grid; 2.3 / 7.2 / 36 mm at 0-1 / 2-3 /
    6-7 cm outside; N = 10 enough for MPG, leave-one-out picks 14; at N = 18 DMP 0.10 mm, MPG
    0.68 mm, RTG 2.25 mm; goal-only 12.7 mm; on the arm in Drake the final hand error 1.57 mm,
    tracking <= 0.36 mm."""
    from drake_dmp.experiments import sim_drake_run as sdr
    from drake_dmp.experiments import sim_generalization as sg

    config = sg.load_config()
    setup = sg.prepare(config)
    result = sg.run(config, setup=setup)
    got = _report_results(tmp_path / "3.1", sg, result)
    drake = sdr.run(sdr.load_config(), setup=setup)
    got.update(_report_results(tmp_path / "3.1-drake", sdr, drake))
    h = Headline(got, committed)
    h.exact("3.1a", "n_reaches")  # 75 = 3 x 5 x 5 on the 3 cm grid
    h.exact("3.1b", "grid_shape")  # the 1 cm accuracy grid
    h.close("3.1b", "mean_mm")
    h.close("3.1b", "max_mm")
    for i in (1, 3, 7):  # 0-1, 2-3 and 6-7 cm outside the box
        h.exact("3.1b", "outside", "bins", i, "from_m")
        h.close("3.1b", "outside", "bins", i, "mean_error_mm")
    h.exact("3.1c", "n_basis")
    i18 = committed["3.1c"]["n_basis"].index(18)
    for method in ("dmp", "mpg", "rtg"):
        h.close("3.1c", method, "cartesian_mm", i18)
    h.exact("3.1c", "mpg", "enough_n_cartesian")
    h.exact("3.1e", "mpg", "chosen_n_basis")
    h.close("3.1f", "goal_only", "cartesian_mm")
    h.close("3.1f", "mpg", "cartesian_mm")
    h.close("sim_drake_run", "summary", "final_error_vs_query_mm_mean")
    h.close("sim_drake_run", "summary", "hand_tracking_max_mm")
    h.check()


def test_3_2_with_140_demonstrations(committed, tmp_path):
    """README: goal accuracy 4.0 mm with vision-estimated queries (18.5 mm if the vision error is
    not learned; the vision error itself 18.6 mm); systematic vision error 1.9 cm; N = 6 by
    leave-one-out; the moving object reached to 3.4 mm after 124 mm of motion; walk 5 steps,
    then reach to 1.9 mm; the left arm 2.6 mm; with vision faults 12 dropped and 3 rejected frames,
    3.4 mm; the goal filter halves the RMS commanded jerk (2420 -> 1188 rad/s^3)."""
    from drake_dmp.experiments import hoap3_vision as hv

    result = hv.run(hv.load_config())
    h = Headline(_report_results(tmp_path, hv, result), committed)
    h.exact("3.2a", "n_demos")
    h.exact("3.2a", "n_basis_used")
    h.close("3.2a", "vision_systematic_error_mm", "mean_training")
    for case in ("learned", "not_learned"):
        h.close("3.2c", "cases", case, "mean_mm")
    h.close("3.2c", "vision_error_mm", "mean")
    h.close("3.2d", "object_travel_mm")
    h.close("3.2d", "variants", "goal_filter", "final_error_mm")
    h.close("3.2d", "variants", "goal_filter", "max_q_desired_step_mrad")
    for variant in ("goal_filter", "no_filter", "goal_and_query_filter"):
        h.close("3.2d", "variants", variant, "rms_commanded_jerk_rad_s3")
    h.exact("3.2e", "steps")
    h.close("3.2e", "final_error_mm")
    h.close("3.2f", "left_final_error_mm")
    h.exact("3.2g", "faults", "frames_dropped")
    h.exact("3.2g", "faults", "frames_rejected")
    h.close("3.2g", "faults", "final_error_mm")
    for case in ("learned", "not_learned", "recalibrated", "gpr_alone"):  # the rendered stereo camera
        h.close("3.2", "camera", "accuracy_mm", case)
    for stat in ("mean", "max"):
        h.close("3.2", "camera", "systematic_error_mm", stat)
    h.check()


def test_3_3_campaign(committed, tmp_path):
    """README: the grasp campaign on the grasp station (the object in the plant): per variant
    (the paper's scheme, the restarted and the continued single DMP, the goal-only DMP) the runs,
    the pushes that crossed the switching threshold and the successes among them, cross-side,
    same-side and push-free, and the failure causes; N by leave-one-out; every demonstration
    clear of the object."""
    from drake_dmp.experiments import iiwa_switching as isw

    result = isw.run(isw.load_config())
    h = Headline(_report_results(tmp_path, isw, result), committed)
    h.exact("3.3", "loo", "chosen_n_basis")
    for variant in ("generalized", "single_restart", "single_continue", "goal_only"):
        for family in ((), ("same_side",), ("no_push",)):
            for name in ("n_runs", "n_triggered", "n_success", "failure_causes"):
                h.exact("3.3", "campaign", variant, *family, name)
    h.check()
