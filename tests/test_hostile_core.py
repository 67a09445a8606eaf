"""Hostile input on every public entry point of the numerical core (docs/ROBUSTNESS.md, H*).

The matrix test tries every argument of every public function and method of ``drake_dmp.dmp``,
``gpr``, ``mpg``, ``rtg``, ``loo``, ``database``, ``minjerk`` and ``report`` with the same twelve
hostile values (None, a numeric string, True, a complex number, NaN, inf, -1, 0, an empty list,
a (3, 3) array, 1e300 and a list of 100000 floats). Each case either raises ValueError or
TypeError whose message names the argument, or is listed in ``ok`` with the reason it is a
valid input, and then its result must be finite. ``test_hostile_case_count`` pins the number of
cases and of clear errors that docs/ROBUSTNESS.md reports.

The rest: overflowing data (1e300), transposed arrays, complex values, the raw numpy
errors a user would otherwise see, saves through symbolic links and names near the 255-byte limit, the frozen DmpConfig and
its YAML loading, the units of the leave-one-out summary and corrupt report summaries.
"""

import dataclasses
import functools
import json
import math
import os
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import drake_dmp as dd
from drake_dmp import dmp, gpr, loo, minjerk, mpg, report, rtg
from drake_dmp.gpr import GprWarning

from conftest import reach

HOSTILE = {
    "None": None, "str": "1", "bool": True, "complex": 1 + 2j, "nan": np.nan, "inf": np.inf,
    "neg": -1, "zero": 0, "empty": [], "mat33": np.ones((3, 3)), "huge": 1e300,
    "hugelist": [1.0] * 100_000,
}


# ---------------------------------------------------------------------------------------------
# Small shared data (fits take ~0.1 s)


@functools.lru_cache(maxsize=None)
def data():
    queries = np.stack(np.meshgrid([0.30, 0.33], [-0.03, 0.0], [0.15, 0.18], indexing="ij"), -1).reshape(-1, 3)
    examples = []
    for k, q in enumerate(queries):
        t, y, _, _ = reach(q, dt=0.02)
        examples.append(dd.Example(query=q, t=t, y=y, label="right" if k % 2 else "left"))
    db = dd.TrajectoryDatabase(examples)
    model = dd.MPG.fit(db, n_basis=6, n_restarts=0)
    baseline = dd.RTG.fit(db, n_basis=6, n_restarts=0)
    params = model.query(queries[0])
    return dict(db=db, queries=queries, examples=examples, t=examples[0].t, y=examples[0].y,
                mpg=model, rtg=baseline, params=params, gpr=model.gpr,
                basis=dmp.basis_centers_widths(6))


def _d(key):
    return data()[key]


# Each entry: (call, base keyword arguments (callables are evaluated lazily), argument aliases,
# {argument: hostile values that are valid input}). Aliases: words that name an argument in the
# message when its Python name is not the natural word (q -> "query").
def _entries(tmp: Path):
    D = _d
    cfg = dd.DmpConfig()
    return {
        "DmpConfig": (dd.DmpConfig, dict(alpha_z=48.0, beta_z=12.0, alpha_x=2.0), {},
                      {a: {"huge"} for a in ("alpha_z", "beta_z", "alpha_x")}),
        "DmpParams": (dd.DmpParams, dict(w=lambda: D("params").w, g=lambda: D("params").g, tau=1.0,
                                         y0=lambda: D("params").y0, config=cfg), {},
                      # a (3, 3) w is 3 basis functions for the 3 DOF; a 1e300 duration is valid
                      {"w": {"mat33"}, "tau": {"huge"}}),
        "DmpParams.replace": (lambda **k: D("params").replace(**k), dict(g=lambda: D("params").g), {}, {}),
        "DmpParams.forcing": (lambda **k: D("params").forcing(**k), dict(x=0.5), {},
                              {"x": {"zero", "empty", "hugelist"}}),  # phases in [0, 1]
        "DmpParams.from_vector": (dd.DmpParams.from_vector, dict(vector=lambda: D("params").to_vector(), n_basis=6,
                                                                  dof=3, config=cfg), {}, {}),
        "basis_centers_widths": (dd.basis_centers_widths, dict(n_basis=6, alpha_x=2.0), {}, {}),
        "basis_matrix": (dmp.basis_matrix, dict(x=np.array([1.0, 0.5]), centers=lambda: D("basis")[0],
                                                widths=lambda: D("basis")[1]), {},
                         {"x": {"zero", "empty", "hugelist"}}),
        "param_vector_size": (dmp.param_vector_size, dict(n_basis=6, dof=3), {}, {"dof": {"huge"}}),
        "param_vector_entry_name": (dmp.param_vector_entry_name, dict(i=5, dof=3), {}, {"i": {"zero", "huge"}, "dof": {"huge"}}),
        "rollout": (dd.rollout, dict(params=lambda: D("params"), dt=0.01, duration=None, y0=None, goal=None), {},
                    # defaults; a zero duration is the start sample; dt = 1e300 is one sample
                    {"dt": {"huge"}, "duration": {"None", "zero"}, "y0": {"None"}, "goal": {"None"}}),
        "estimate_derivatives": (dd.estimate_derivatives, dict(t=lambda: D("t"), y=lambda: D("y"),
                                                               method="finite_difference", window=15, polyorder=5),
                                 {}, {"window": {"huge"}, "polyorder": {"zero", "huge"}}),
        "estimate_derivatives(savgol)": (dd.estimate_derivatives, dict(t=lambda: D("t"), y=lambda: D("y"),
                                                                       method="savgol", window=15, polyorder=5),
                                         {}, {"window": {"huge"}, "polyorder": {"zero"}}),  # window clamped
        "fit_dmp": (dd.fit_dmp, dict(t=lambda: D("t"), y=lambda: D("y"), n_basis=6, yd=None, ydd=None, config=cfg,
                                     derivative_method="finite_difference", ridge=0.0), {},
                    {"yd": {"None"}, "ydd": {"None"}, "ridge": {"zero", "huge"}}),
        "dmp_forcing_target": (dmp.dmp_forcing_target, dict(t=lambda: D("t"), y=lambda: D("y"), yd=lambda: D("y"),
                                                            ydd=lambda: D("y"), g=lambda: D("y")[-1], tau=1.0,
                                                            config=cfg), {}, {}),
        "solve_weights": (dmp.solve_weights, dict(X=np.eye(5)[:, :3], F=np.ones((5, 2)), ridge=0.0), {},
                          {"ridge": {"zero", "huge"}}),
        "Example": (dd.Example, dict(query=lambda: D("queries")[0], t=lambda: D("t"), y=lambda: D("y"), yd=None,
                                     ydd=None, label=""), {},
                    # any finite query is a query (its scale is checked by the fits); "1" is a label
                    {"query": {"neg", "zero", "huge", "hugelist"}, "yd": {"None"}, "ydd": {"None"},
                     "label": {"str"}}),
        "TrajectoryDatabase": (dd.TrajectoryDatabase, dict(examples=lambda: D("examples")), {}, {}),
        "TrajectoryDatabase.from_arrays": (dd.TrajectoryDatabase.from_arrays, dict(
            queries=lambda: D("queries")[:2], t=lambda: [D("t"), D("t")], y=lambda: [D("y"), D("y")], yd=None,
            ydd=None, labels=None), {}, {"yd": {"None"}, "ydd": {"None"}, "labels": {"None"}}),
        "TrajectoryDatabase.subset": (lambda **k: D("db").subset(**k), dict(indices=[0, 1]), {}, {}),
        "TrajectoryDatabase.without": (lambda **k: D("db").without(**k), dict(index=0), {},
                                       {"index": {"neg", "zero"}}),
        "TrajectoryDatabase.with_label": (lambda **k: D("db").with_label(**k), dict(label="left"), {}, {}),
        "TrajectoryDatabase[]": (lambda **k: D("db")[k["index"]], dict(index=0), {}, {"index": {"neg", "zero"}}),
        "TrajectoryDatabase.save": (lambda **k: D("db").save(**k), dict(path=lambda: tmp / "db.npz"), {},
                                    {"path": {"str"}}),  # "1" is a file name (in the test's directory)
        "TrajectoryDatabase.load": (dd.TrajectoryDatabase.load, dict(path=lambda: D("db").save(tmp / "db.npz")),
                                    {}, {}),
        "GprHyperparams": (dd.GprHyperparams, dict(length_scales=[1.0, 1.0, 1.0], sigma_f=1.0, sigma_n=0.1), {},
                           {"length_scales": {"huge", "hugelist"}, "sigma_n": {"zero"}}),
        "GprHyperparams.from_theta": (dd.GprHyperparams.from_theta, dict(theta=[0.0, 0.0, 0.0]), {},
                                      {"theta": {"hugelist"}}),
        "GPR.fit": (dd.GPR.fit, dict(X=lambda: D("queries"), Y=lambda: D("queries")[:, :2] ** 2, hyperparams=None,
                                     n_restarts=0, noise_floor=1e-4, seed=0, output_names=None), {},
                    {"hyperparams": {"None"}, "n_restarts": {"zero"}, "seed": {"zero", "huge"},
                     "output_names": {"None"}}),
        # a (3, 3) q is a batch of three queries (k, m) for the functions that take batches
        "GPR.predict": (lambda **k: D("gpr").predict(**k), dict(q=lambda: D("queries")[0], return_var=False),
                        {"q": "query"}, {"q": {"mat33"}, "return_var": {"bool"}}),
        "GPR.predict_with_variance": (lambda **k: D("gpr").predict_with_variance(**k),
                                      dict(q=lambda: D("queries")[0]), {"q": "query"}, {"q": {"mat33"}}),
        "GPR.latent_variance": (lambda **k: D("gpr").latent_variance(**k), dict(q=lambda: D("queries")[0]),
                                {"q": "query"}, {"q": {"mat33"}}),
        "GPR.normalized_variance": (lambda **k: D("gpr").normalized_variance(**k),
                                    dict(q=lambda: D("queries")[0]), {"q": "query"}, {"q": {"mat33"}}),
        "GPR.log_marginal_likelihood": (lambda **k: D("gpr").log_marginal_likelihood(**k),
                                        dict(theta=None, eval_gradient=False), {},
                                        {"theta": {"None"}, "eval_gradient": {"bool"}}),
        "GPR.from_arrays": (dd.GPR.from_arrays, dict(arrays=lambda: D("gpr").to_arrays()), {}, {}),
        "encode_database": (mpg.encode_database, dict(db=lambda: D("db"), n_basis=6, config=cfg,
                                                      derivative_method="finite_difference", ridge=0.0), {},
                            {"ridge": {"zero", "huge"}}),
        "hyperparams_from_outputs": (dd.hyperparams_from_outputs, dict(db=lambda: D("db"), outputs=("tau", "goal"),
                                                                       n_restarts=0, seed=0), {},
                                     {"n_restarts": {"zero"}, "seed": {"zero", "huge"}}),
        "goal_hyperparams": (dd.goal_hyperparams, dict(db=lambda: D("db"), n_restarts=0, seed=0), {},
                             {"n_restarts": {"zero"}, "seed": {"zero", "huge"}}),
        "MPG": (dd.MPG, dict(gpr=lambda: D("gpr"), n_basis=6, dof=3, config=cfg), {}, {}),
        "MPG.fit": (dd.MPG.fit, dict(db=lambda: D("db"), n_basis=6, config=cfg, hyperparams=None,
                                     hyperparams_from="all", n_restarts=0, seed=0,
                                     derivative_method="finite_difference", ridge=0.0), {},
                    {"hyperparams": {"None"}, "n_restarts": {"zero"}, "seed": {"zero", "huge"},
                     "ridge": {"zero", "huge"}}),
        "MPG.query": (lambda **k: D("mpg").query(**k), dict(q=lambda: D("queries")[0], return_var=False),
                      {"q": "query"}, {"return_var": {"bool"}}),
        "MPG.query_vector": (lambda **k: D("mpg").query_vector(**k), dict(q=lambda: D("queries")[0]),
                             {"q": "query"}, {"q": {"mat33"}}),
        "MPG.query_vector_with_variance": (lambda **k: D("mpg").query_vector_with_variance(**k),
                                           dict(q=lambda: D("queries")[0]), {"q": "query"}, {"q": {"mat33"}}),
        "MPG.query_batch": (lambda **k: D("mpg").query_batch(**k), dict(Q=lambda: D("queries")[:2]),
                            {"Q": "quer"}, {"Q": {"mat33"}}),
        "MPG.params_from_vector": (lambda **k: D("mpg").params_from_vector(**k),
                                   dict(vector=lambda: D("params").to_vector()), {}, {}),
        "MPG.normalized_variance": (lambda **k: D("mpg").normalized_variance(**k), dict(q=lambda: D("queries")[0]),
                                    {"q": "query"}, {"q": {"mat33"}}),
        "MPG.save": (lambda **k: D("mpg").save(**k), dict(path=lambda: tmp / "m.npz"), {}, {"path": {"str"}}),
        "MPG.load": (dd.MPG.load, dict(path=lambda: D("mpg").save(tmp / "m.npz")), {}, {}),
        "GoalOnlyMPG": (mpg.GoalOnlyMPG, dict(mpg=lambda: D("mpg")), {}, {}),
        "GoalOnlyMPG.query": (lambda **k: mpg.GoalOnlyMPG(D("mpg")).query(**k),
                              dict(q=lambda: D("queries")[0], return_var=False), {"q": "query"},
                              {"return_var": {"bool"}}),
        "GoalOnlyMPG.query_vector": (lambda **k: mpg.GoalOnlyMPG(D("mpg")).query_vector(**k),
                                     dict(q=lambda: D("queries")[0]), {"q": "query"}, {"q": {"mat33"}}),
        "GoalOnlyMPG.query_vector_with_variance": (
            lambda **k: mpg.GoalOnlyMPG(D("mpg")).query_vector_with_variance(**k), dict(q=lambda: D("queries")[0]),
            {"q": "query"}, {"q": {"mat33"}}),
        "GoalOnlyMPG.query_batch": (lambda **k: mpg.GoalOnlyMPG(D("mpg")).query_batch(**k),
                                    dict(Q=lambda: D("queries")[:2]), {"Q": "quer"}, {"Q": {"mat33"}}),
        "default_influence_radius": (rtg.default_influence_radius, dict(queries=lambda: D("queries")), {}, {}),
        "RTG.fit": (dd.RTG.fit, dict(db=lambda: D("db"), n_basis=6, config=cfg, influence_radius=None,
                                     solver="lstsq", hyperparams=None, n_restarts=0, seed=0,
                                     derivative_method="finite_difference"), {},
                    {"influence_radius": {"None"}, "hyperparams": {"None"}, "n_restarts": {"zero"},
                     "seed": {"zero", "huge"}}),
        "RTG.example_weights": (lambda **k: D("rtg").example_weights(**k), dict(q=lambda: D("queries")[0],
                                                                                exclude=None),
                                {"q": "query"}, {"exclude": {"None", "neg", "zero"}}),
        "RTG.weights": (lambda **k: D("rtg").weights(**k), dict(q=lambda: D("queries")[0], exclude=None),
                        {"q": "query"}, {"exclude": {"None", "neg", "zero"}}),
        "RTG.query_vector": (lambda **k: D("rtg").query_vector(**k), dict(q=lambda: D("queries")[0], exclude=None,
                                                                          head=None),
                             {"q": "query"}, {"exclude": {"None", "neg", "zero"}, "head": {"None"}}),
        "RTG.query": (lambda **k: D("rtg").query(**k), dict(q=lambda: D("queries")[0], exclude=None),
                      {"q": "query"}, {"exclude": {"None", "neg", "zero"}}),
        "choose_n_basis": (dd.choose_n_basis, dict(n_basis=[6, 10], scores=[1.0, 2.0], tolerance=0.05), {},
                           {"tolerance": {"zero", "huge"}}),
        "trajectory_error": (dd.trajectory_error, dict(params=lambda: D("params"), t_ref=lambda: D("t"),
                                                       y_ref=lambda: D("y"), dt=0.01, fk=None),
                             {"t_ref": "reference trajectory", "y_ref": "reference trajectory"},
                             {"fk": {"None"}, "dt": {"huge"}}),  # dt = 1e300: a one-sample rollout
        "leave_one_out": (dd.leave_one_out, dict(db=lambda: D("db"), method="mpg", n_basis=(6,), config=cfg,
                                                 fk=None, dt=0.01, tolerance=0.05, select_on="dof", refit=False,
                                                 progress=None, n_restarts=0),
                          {}, {"fk": {"None"}, "progress": {"None"}, "tolerance": {"zero", "huge"},
                               "n_restarts": {"zero"}, "dt": {"huge"}, "refit": {"bool"}}),
        "minimum_jerk_profile": (minjerk.minimum_jerk_profile, dict(u=np.array([0.2, 0.5])), {},
                                 # any finite u: clamped to [0, 1]
                                 {"u": {"neg", "zero", "empty", "mat33", "huge", "hugelist"}}),
        "minimum_jerk": (dd.minimum_jerk, dict(p_start=[0.0, 0.0], p_end=[1.0, 1.0], duration=1.0,
                                               t=np.array([0.0, 0.5])), {},
                         # p_start/p_end of another d are a shape error; a 1e300 duration is valid;
                         # a scalar t is one sample, any finite t is clamped
                         {"duration": {"huge"}, "t": {"neg", "zero", "empty", "huge", "hugelist"}}),
        "reach_frame": (minjerk.reach_frame, dict(p_start=[0.0, 0.0, 0.0], p_end=[1.0, 0.0, 0.0],
                                                  away_from=[0.0, 0.0, -1.0]), {}, {}),
        "perturbed_minimum_jerk_path": (
            minjerk.perturbed_minimum_jerk_path,
            dict(p_start=[0.0, 0.0, 0.0], p_end=[1.0, 0.0, 0.0], t=np.array([0.0, 0.5, 1.0]), duration=1.0,
                 frame=lambda: minjerk.reach_frame([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], away_from=[0.0, 0.0, -1.0]),
                 arc_amplitude=0.01, perpendicular_coefficients=np.array([[0.1, 0.2], [0.3, 0.1]]),
                 perpendicular_peak=0.01, along_coefficients=np.array([0.1, 0.2]), along_amplitude=0.01), {},
            # t is clamped to [0, T] as in minimum_jerk; None coefficients are "no such deviation";
            # any finite amplitude or peak (a sign flips the bow) and any number of modes are valid
            {"t": {"neg", "zero", "huge", "hugelist"}, "duration": {"huge"},
             "arc_amplitude": {"neg", "zero", "huge"}, "along_amplitude": {"neg", "zero", "huge"},
             "perpendicular_coefficients": {"None"}, "perpendicular_peak": {"zero", "huge"},
             "along_coefficients": {"None", "empty", "hugelist"}}),
        "atomic_write_text": (report.atomic_write_text, dict(path=lambda: tmp / "x.txt", text="hi"), {},
                              {"path": {"str"}, "text": {"str"}}),  # "1" is a file name and a text
        "to_jsonable": (report.to_jsonable, dict(value=1.0), {"value": "summary.json"},
                        # JSON has them all (NaN and inf become null, documented)
                        {"value": {"None", "str", "bool", "nan", "inf", "neg", "zero", "empty", "mat33", "huge",
                                   "hugelist"}}),
        "Report": (report.Report, dict(out_dir=lambda: tmp / "report", title="t", intro="", figures_dir="figures"),
                   {}, {"out_dir": {"str"}, "title": {"str"}, "intro": {"str"}, "figures_dir": {"str"}}),
        "Report.section": (lambda **k: _report(tmp).section(**k), dict(key="a"), {}, {}),
        "Report.add_section": (lambda **k: _report(tmp).add_section(**k), dict(title="T", markdown="", key=None), {},
                               {"title": {"str"}, "markdown": {"str"}, "key": {"None", "str"}}),
        "Report.add_text": (lambda **k: _report(tmp).add_text(**k), dict(markdown="x", section=None), {},
                            {"markdown": {"str"}, "section": {"None"}}),
        "Report.add_figure": (lambda **k: _report(tmp).add_figure(**k), dict(name="f", fig=lambda: _figure(),
                                                                            caption="", section=None, dpi=20,
                                                                            close=False), {},
                              {"name": {"str"}, "caption": {"str"}, "section": {"None"}, "close": {"bool"}}),
        # paper, ours and note are printed with str(): any value is valid
        "Report.add_comparison_row": (lambda **k: _report(tmp).add_comparison_row(**k),
                                      dict(quantity="q", paper="1", ours="2", note="", section=None), {},
                                      {"quantity": {"str"}, "section": {"None"}, "paper": set(HOSTILE),
                                       "ours": set(HOSTILE), "note": set(HOSTILE)}),
        "Report.add_results": (lambda **k: _report(tmp).add_results(**k), dict(key="a", numbers={"x": 1.0}), {},
                               {"key": {"str"}}),
        "Report.load": (report.Report.load, dict(out_dir=lambda: tmp), {}, {"out_dir": {"str"}}),
    }


def _report(tmp: Path) -> report.Report:
    r = report.Report(tmp / "r")
    r.add_section("A", "text", key="a")
    return r


@functools.lru_cache(maxsize=None)
def _figure():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, 1])
    return fig


def _evaluate(base: dict) -> dict:
    return {k: (v() if callable(v) and getattr(v, "__name__", "") == "<lambda>" else v) for k, v in base.items()}


def _finite(value) -> bool:
    """A defined result: every number in it is finite."""
    if value is None or isinstance(value, (str, bool, Path, dd.DmpConfig, dd.TrajectoryDatabase, dd.Example,
                                           report.Report, report.Section, dd.GprHyperparams)):
        return True
    if isinstance(value, dd.DmpParams):
        return _finite(value.to_vector())
    if isinstance(value, dd.MPG):
        return _finite(value.query_vector(_d("queries")[1]))
    if isinstance(value, dd.RTG):
        return _finite(value.query_vector(_d("queries")[1]))
    if isinstance(value, dd.GPR):
        return _finite(value.predict(value.X[0]))
    if isinstance(value, mpg.ParamsVariance):
        return _finite(value.vector) and _finite(value.normalized)
    if isinstance(value, dd.LooResult):
        return _finite(value.scores) and _finite(value.errors)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    if isinstance(value, (int, float, np.number, np.ndarray)):
        return bool(np.all(np.isfinite(np.asarray(value, dtype=float))))
    raise AssertionError(f"unexpected result type {type(value).__name__}")


def _run_case(call, kwargs, arg: str, alias: str | None, ok: set, hostile: str):
    """'error' (a clear error), 'ok' (a defined result), or an AssertionError describing a failure."""
    kwargs = dict(kwargs)
    kwargs[arg] = HOSTILE[hostile]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GprWarning)
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        try:
            result = call(**kwargs)
        except (ValueError, TypeError, FileNotFoundError, KeyError) as err:
            # FileNotFoundError: a file name that does not exist ("no such file: 1"); KeyError: a
            # report section that does not exist ("report has no section '1'")
            words = {arg, alias} - {None} | ({"no such file"} if isinstance(err, FileNotFoundError) else set()) \
                | ({"no section"} if isinstance(err, KeyError) else set())
            assert hostile not in ok, f"{arg}={hostile}: listed as valid input but raised {err!r}"
            assert any(w in str(err) for w in words), f"{arg}={hostile}: the message does not name {words}: {err}"
            return "error"
        except Exception as err:  # noqa: BLE001 - what the test is about
            raise AssertionError(f"{arg}={hostile}: raw {type(err).__name__}: {err}") from None
    assert hostile in ok, f"{arg}={hostile}: accepted silently (result {str(result)[:80]})"
    assert _finite(result), f"{arg}={hostile}: accepted, but the result is not finite"
    return "ok"


ENTRY_NAMES = sorted(_entries(Path("/nonexistent")))


def _arguments():
    entries = _entries(Path("/nonexistent"))
    return [(name, arg) for name in ENTRY_NAMES for arg in entries[name][1]]


ARGUMENTS = _arguments()


@pytest.mark.parametrize("name, arg", ARGUMENTS, ids=[f"{n}:{a}" for n, a in ARGUMENTS])
def test_every_argument_rejects_hostile_values_by_name(name, arg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a relative file name "1" goes there
    call, base, aliases, ok = _entries(tmp_path)[name]
    kwargs = _evaluate(base)
    failures = []
    for hostile in HOSTILE:
        try:
            _run_case(call, kwargs, arg, aliases.get(arg), ok.get(arg, set()), hostile)
        except AssertionError as err:
            failures.append(str(err).split("\n")[0])
    assert not failures, f"{name}: " + "\n".join(failures)


def test_the_matrix_covers_every_public_function_and_method():
    """A new public function or method of the core must be added to the matrix."""
    import inspect
    covered = {name.split("(")[0].rstrip("[]") for name in ENTRY_NAMES}
    missing = []
    for module in (dmp, gpr, mpg, rtg, loo, minjerk, report, dd.database):
        for public in module.__all__:
            obj = getattr(module, public)
            if inspect.isclass(obj) and issubclass(obj, Exception):
                continue
            if inspect.isfunction(obj) or dataclasses.is_dataclass(obj) or public in ("TrajectoryDatabase",):
                if public not in covered:
                    missing.append(public)
            if inspect.isclass(obj):  # methods that take arguments
                for method, member in vars(obj).items():
                    func = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                    if (not method.startswith("_") and inspect.isfunction(func)
                            and set(inspect.signature(func).parameters) - {"self", "cls", "kwargs"}
                            and f"{public}.{method}" not in covered):
                        missing.append(f"{public}.{method}")
    # Not in the matrix: dmp_time_derivatives is the unchecked inner-loop kernel (documented);
    # LooResult, ParamsVariance, Section, ComparisonRow are result records built by the code;
    # GoalOnlyMPG.save always refuses (test_goal_only_mpg_refuses_to_save below).
    assert set(missing) <= {"dmp_time_derivatives", "LooResult", "ParamsVariance", "Section", "ComparisonRow",
                            "GoalOnlyMPG.save"}, missing


HOSTILE_CASES = len(ARGUMENTS) * len(HOSTILE)
VALID_CASES = sum(len(ok.get(arg, set())) for name, arg in ARGUMENTS
                  for ok in [_entries(Path("/nonexistent"))[name][3]])


def test_hostile_case_count():
    """The numbers docs/ROBUSTNESS.md reports (update both together)."""
    assert (len(ENTRY_NAMES), len(ARGUMENTS), HOSTILE_CASES, HOSTILE_CASES - VALID_CASES) == (74, 217, 2604, 2393)


# ---------------------------------------------------------------------------------------------
# The raw numpy errors a user would otherwise see, and complex / bool / string / 2-D input


def test_raw_errors_of_the_issue_are_clear_errors():
    db = _d("db")
    with pytest.raises(ValueError, match="RTG.fit: config must be a DmpConfig, got dict"):
        dd.RTG.fit(db, n_basis=6, config={})
    with pytest.raises(TypeError, match=r"leave_one_out: n_basis must be a sequence of integers >= 2 .*for one N "
                                        r"write \(6,\)\), got 6"):
        dd.leave_one_out(db, n_basis=6)
    with pytest.raises(ValueError, match="leave_one_out: dt must be positive and finite, got '0.002'"):
        dd.leave_one_out(db, n_basis=[6], dt="0.002")
    with pytest.raises(ValueError, match="leave_one_out: tolerance must be finite and >= 0, got None"):
        dd.leave_one_out(db, n_basis=[6], tolerance=None)
    with pytest.raises(ValueError, match="rollout: dt must be positive and finite, got '0.002'"):
        dd.rollout(_d("params"), dt="0.002")
    with pytest.raises(ValueError, match="choose_n_basis: tolerance must be finite and >= 0, got None"):
        dd.choose_n_basis([6, 10], [1.0, 2.0], tolerance=None)
    with pytest.raises(ValueError, match=r"GPR.fit: n_restarts = 1000000 is too many \(at most 1000"):
        dd.GPR.fit(db.queries, np.ones((8, 1)), n_restarts=10 ** 6)
    with pytest.raises(ValueError, match="GPR.fit: n_restarts must be an integer >= 0, got 2.5"):
        dd.GPR.fit(db.queries, np.ones((8, 1)), n_restarts=2.5)  # was truncated to 2


@pytest.mark.parametrize("call, message", [
    (lambda q: _d("mpg").query(q), "query must hold real numbers, got dtype complex128"),
    (lambda q: _d("mpg").query_vector(q), "query must hold real numbers"),
    (lambda q: _d("gpr").predict(q, return_var=True), "query must hold real numbers"),
    (lambda q: _d("rtg").query(q), "RTG query must hold real numbers"),
    (lambda q: dd.Example(query=q, t=_d("t"), y=_d("y")), "query must be an array of numbers"),
    (lambda q: _d("mpg").query_batch(np.stack([q, q])), "query must hold real numbers"),
])
def test_complex_queries_are_rejected_not_truncated(call, message):
    q = _d("queries")[0].astype(complex)  # imaginary part 0: still not a real query
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: nothing is cast
        with pytest.raises(ValueError, match=message):
            call(q)


def test_complex_bool_and_string_samples_are_rejected():
    t, y = _d("t"), _d("y")
    for bad, kind in ((y + 0j, "complex128"), (y > 0.1, "bool"), (y.astype(str), "<U")):
        with pytest.raises(ValueError, match=f"y must hold real numbers, got dtype {re.escape(kind)}"):
            dd.fit_dmp(t, bad, n_basis=6)
        with pytest.raises(dd.DatabaseError, match="y must hold real numbers"):
            dd.Example(query=[0.3], t=t, y=bad)
    with pytest.raises(ValueError, match="DMP parameter vector must hold real numbers, got dtype complex128"):
        dd.DmpParams.from_vector(_d("params").to_vector() + 0j, n_basis=6, dof=3)
    with pytest.raises(ValueError, match="MPG.params_from_vector: the parameter vector must hold real numbers"):
        _d("mpg").params_from_vector(list(_d("params").to_vector() + 0j))
    with pytest.raises(ValueError, match="GprHyperparams.length_scales must be numbers"):
        dd.GprHyperparams(length_scales=["0.1", "0.1", "0.1"], sigma_f=1.0, sigma_n=0.1)
    with pytest.raises(ValueError, match="GprHyperparams.sigma_f must be a real number, got '1.0'"):
        dd.GprHyperparams(length_scales=[0.1], sigma_f="1.0", sigma_n=0.1)  # was parsed as 1.0


def test_two_dimensional_arrays_are_not_flattened():
    p = _d("params")
    with pytest.raises(dd.DatabaseError, match=r"query must be a vector \(m,\), got shape \(3, 3\)"):
        dd.Example(query=np.ones((3, 3)), t=_d("t"), y=_d("y"))
    with pytest.raises(ValueError, match=r"DmpParams.g must have shape \(3,\) to match w, got \(1, 3\)"):
        dd.DmpParams(w=p.w, g=p.g[None, :], tau=1.0, y0=p.y0)
    with pytest.raises(ValueError, match=r"y0 must have shape \(3,\), got \(3, 1\)"):
        dd.rollout(p, y0=p.y0[:, None])
    with pytest.raises(ValueError, match=r"for n_basis=6, dof=3 must have 25 entries, got an array of shape \(1, 25\)"):
        dd.DmpParams.from_vector(p.to_vector()[None, :], n_basis=6, dof=3)
    with pytest.raises(ValueError, match=r"GprHyperparams.length_scales must be a vector \(m,\), got shape \(3, 3\)"):
        dd.GprHyperparams(length_scales=np.ones((3, 3)), sigma_f=1.0, sigma_n=0.1)
    with pytest.raises(ValueError, match=r"minimum_jerk: p_start \(3, 3\) and p_end \(3, 3\) must be vectors"):
        dd.minimum_jerk(np.zeros((3, 3)), np.ones((3, 3)), duration=1.0, t=[0.0])
    # a (3, 3) batch of three queries is a batch, for the batch functions
    assert _d("mpg").query_vector(_d("queries")[:3]).shape == (3, 25)
    with pytest.raises(ValueError, match="use query_batch for several"):
        _d("mpg").query(_d("queries")[:3])


def test_transposed_samples_get_a_hint_to_transpose():
    t, y = _d("t"), _d("y")
    with pytest.raises(ValueError, match=re.escape(f"y has 3 samples but t has {len(t)}; y looks transposed "
                                                   f"(dof x n = (3, {len(t)})): pass y.T, of shape (n, dof) = "
                                                   f"({len(t)}, 3)")):
        dd.fit_dmp(t, y.T, n_basis=6)
    with pytest.raises(dd.DatabaseError, match="y looks transposed"):
        dd.Example(query=[0.3], t=t, y=y.T)
    with pytest.raises(ValueError, match="trajectory_error: the reference trajectory: .*y looks transposed"):
        dd.trajectory_error(_d("params"), t, y.T)
    with pytest.raises(ValueError, match="yd must have the shape of y .*it looks transposed: pass its .T"):
        dd.fit_dmp(t, y, yd=y.T, ydd=y, n_basis=6)
    X = _d("queries")
    with pytest.raises(ValueError, match=r"X has 8 rows \(examples\) but Y has 2; Y looks transposed \(p x n = "
                                         r"\(2, 8\)\): pass Y.T"):
        dd.GPR.fit(X, (X[:, :2] ** 2).T)
    with pytest.raises(dd.DatabaseError, match=r"queries looks transposed \(m x E = \(3, 2\)\): pass queries.T"):
        dd.TrajectoryDatabase.from_arrays(queries=X[:2].T, t=[t, t], y=[y, y])


# ---------------------------------------------------------------------------------------------
# Finite but huge data (1e300): a fit either raises naming the field, or every query is finite
# and the saved file loads


def _scaled_db(*, y_scale=1.0, q_scale=1.0):
    return dd.TrajectoryDatabase([dd.Example(query=ex.query * q_scale, t=ex.t, y=ex.y * y_scale)
                                  for ex in _d("db")])


@pytest.mark.parametrize("y_scale, message", [
    (1e308, r"example 0: cannot encode as a DMP: estimate_derivatives: the estimated velocity overflows \(max \|y\| "
            r"= 3e\+307, shortest time step 0.0201 s\): rescale y or t"),
    (1e306, r"example 0: cannot encode as a DMP: solve_weights: the least-squares weights are not finite"),
    (1e300, r"MPG.fit: the DMP parameters \[tau, g, y0, w\]\[:, 1\] \(g\[0\]\) is too large to standardize: it "
            r"spans 3e\+299 .. 3.3e\+299"),
    (1e-160, r"MPG.fit: the DMP parameters \[tau, g, y0, w\]\[:, \d+\] \((g|y0|w)\[[\d, ]+\]\) is too small to "
             r"standardize"),
    (1e160, r"MPG.fit: the DMP parameters \[tau, g, y0, w\]\[:, \d+\] \((g|y0|w)\[[\d, ]+\]\) is too large to "
            r"standardize"),
])
def test_overflowing_demonstrations_are_rejected_naming_the_field(y_scale, message):
    with pytest.raises(ValueError, match=message):
        dd.MPG.fit(_scaled_db(y_scale=y_scale), n_basis=6, n_restarts=0)


def test_overflowing_queries_are_rejected_naming_the_field():
    with pytest.raises(ValueError, match=r"MPG.fit: the queries\[:, 0\] is too large to standardize: it spans "
                                         r"3e\+299 .. 3.3e\+299"):
        dd.MPG.fit(_scaled_db(q_scale=1e300), n_basis=6, n_restarts=0)
    with pytest.raises(ValueError, match=r"X\[:, 1\] is too large to standardize"):
        dd.GPR.fit(np.array([[0.0, -1e300], [1.0, 1e300], [2.0, 0.0]]), np.ones((3, 1)))
    with pytest.raises(ValueError, match=r"Y\[:, 0\] is too large to standardize"):
        dd.GPR.fit(np.arange(3.0)[:, None], np.array([[-1e300], [1e300], [0.0]]))


@pytest.mark.parametrize("y_scale", [1e-300, 1e-150, 1e50, 1e100, 1e150, 1e154, 1e200, 1e300])
def test_any_scale_fits_defined_models_or_raises(y_scale, tmp_path):
    """The acceptance rule: no scale of finite data gives a NaN query or a file that cannot be loaded."""
    Y = _d("queries")[:, :2] ** 2 * y_scale
    X = _d("queries")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GprWarning)
        try:
            model = dd.GPR.fit(X, Y, n_restarts=0)
        except ValueError as err:
            assert re.search(r"Y\[:, \d\] is too (large|small) to standardize", str(err)), err
            assert y_scale >= 1e154 or y_scale <= 1e-154
            return
    queries = np.vstack([X, X.mean(axis=0), X[0] + 10.0, X[0] + 1e6])
    mean, var, normalized = model.predict_with_variance(queries)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(np.isfinite(normalized))
    np.testing.assert_allclose(mean[:8], Y, rtol=1e-3, atol=1e-3 * np.abs(Y).max())
    arrays = model.to_arrays()
    np.savez(tmp_path / "g.npz", **arrays)
    with np.load(tmp_path / "g.npz") as f:
        loaded = dd.GPR.from_arrays(f)
    np.testing.assert_array_equal(loaded.predict(queries), model.predict(queries))


def test_a_huge_but_representable_model_saves_and_loads(tmp_path):
    """y in units of 1e100: the fit works, every query is finite, the file loads identically."""
    model = dd.MPG.fit(_scaled_db(y_scale=1e100), n_basis=6, n_restarts=0)
    q = _d("queries")
    for query in (q[0], q.mean(axis=0), q[0] + 5.0):
        assert np.all(np.isfinite(model.query_vector(query)))
    loaded = dd.MPG.load(model.save(tmp_path / "huge.npz"))
    np.testing.assert_array_equal(loaded.query_vector(q[3]), model.query_vector(q[3]))


def test_rollout_never_returns_a_non_finite_trajectory():
    p = _d("params")
    with pytest.raises(ValueError, match=r"rollout: the trajectory is not finite from t = [\d.]+ s on .*dt = 0.5 s "
                                         r"may be too large for Euler's method"):
        dd.rollout(p, dt=0.5, duration=2000.0)
    with pytest.raises(ValueError, match=r"rollout: duration / dt = 1 s / 1e-12 s is 1e\+12 steps"):
        dd.rollout(p, dt=1e-12, duration=1.0)
    # the dynamics are stable: weights of 1e307 give a huge but finite movement ...
    _, y, _, ydd = dd.rollout(p.replace(w=p.w * 1e305))
    assert np.all(np.isfinite(y)) and np.abs(ydd).max() > 1e306
    # ... but a start and a goal 3.4e308 apart overflow the spring term
    with pytest.raises(ValueError, match=r"rollout: the trajectory is not finite from t = 0 s on .*max \|g - y0\| = inf"):
        dd.rollout(p, y0=np.full(3, -1.7e308), goal=np.full(3, 1.7e308))
    with pytest.raises(ValueError, match=r"dmp_forcing_target: the forcing target overflows \(max \|y\| = 1e\+307"):
        dmp.dmp_forcing_target(_d("t"), np.full_like(_d("y"), 1e307), _d("y"), _d("y"), g=-np.full(3, 1e307), tau=1.0)


def test_hyperparameters_whose_squares_overflow_are_rejected():
    with pytest.raises(ValueError, match=r"GprHyperparams.sigma_f = 1e\+200 is out of range: sigma_f\^2 over- or "
                                         "underflows"):
        dd.GprHyperparams(length_scales=[1.0], sigma_f=1e200, sigma_n=0.1)
    with pytest.raises(ValueError, match="sigma_f\\^2 over- or underflows"):
        dd.GprHyperparams(length_scales=[1.0], sigma_f=1e-200, sigma_n=0.1)
    with pytest.raises(ValueError, match=r"length_scales\[0\] = 5e-324 is too small"):
        dd.GprHyperparams(length_scales=[5e-324], sigma_f=1.0, sigma_n=0.1)


# ---------------------------------------------------------------------------------------------
# Saves through symbolic links, names near the file-system limit


def _savers():
    return {
        "database": (lambda p: _d("db").save(p), dd.TrajectoryDatabase.load),
        "mpg": (lambda p: _d("mpg").save(p), dd.MPG.load),
        "text": (lambda p: report.atomic_write_text(p, "new text"), lambda p: Path(p).read_text()),
    }


@pytest.mark.parametrize("kind", sorted(_savers()))
@pytest.mark.parametrize("layout", ["absolute", "relative", "chain", "dangling", "other_dir"])
def test_saving_onto_a_symlink_writes_its_target_and_keeps_the_link(kind, layout, tmp_path):
    save, load = _savers()[kind]
    target_dir = tmp_path / "store" if layout == "other_dir" else tmp_path
    target_dir.mkdir(exist_ok=True)
    target = target_dir / "target.bin"
    if layout != "dangling":
        target.write_bytes(b"old content")
    link = tmp_path / "link.bin"
    if layout == "relative":
        link.symlink_to("target.bin")
    elif layout == "chain":
        middle = tmp_path / "middle.bin"
        middle.symlink_to(target)
        link.symlink_to(middle)
    else:
        link.symlink_to(target)
    before = os.readlink(link)
    save(link)
    assert link.is_symlink() and os.readlink(link) == before  # the link is still the same link
    if layout == "chain":
        assert (tmp_path / "middle.bin").is_symlink()
    assert target.is_file() and not target.is_symlink()
    loaded = load(link)
    if kind == "text":
        assert loaded == "new text"
    assert load(target) is not None
    assert sorted(p.name for p in target_dir.iterdir() if p.name.endswith(".tmp")) == []  # no leftovers


def test_a_symlink_loop_is_a_clear_error(tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(OSError, match="a loop of symbolic links"):
        _d("db").save(a)
    assert a.is_symlink() and b.is_symlink()


def test_report_files_are_written_through_symlinks(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    real = tmp_path / "real_summary.json"
    real.write_text("{}")
    (out / "summary.json").symlink_to(real)
    r = report.Report(out)
    r.add_section("A", "text", key="a")
    r.add_results("a", {"x": 1.5})
    r.write()
    assert (out / "summary.json").is_symlink()
    assert json.loads(real.read_text())["results"] == {"a": {"x": 1.5}}
    assert report.Report.load(out).results == {"a": {"x": 1.5}}


@pytest.mark.parametrize("kind", sorted(_savers()))
@pytest.mark.parametrize("name_bytes, char", [(255, "a"), (254, "a"), (255, "\u00e9"), (240, "\u6f22")])
def test_names_at_the_file_system_limit_can_be_saved(kind, name_bytes, char, tmp_path):
    save, load = _savers()[kind]
    width = len(char.encode())
    name = "x" * (name_bytes % width) + char * (name_bytes // width)
    assert len(name.encode()) == name_bytes
    path = tmp_path / name
    save(path)
    save(path)  # and replaced
    assert load(path) is not None
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_a_name_over_the_limit_fails_cleanly(tmp_path):
    path = tmp_path / ("a" * 256)
    with pytest.raises(OSError):
        _d("db").save(path)
    assert list(tmp_path.iterdir()) == []  # the shortened temporary file was removed


def test_save_paths_must_be_file_names(tmp_path):
    for bad, error, message in ((None, TypeError, "path must be a file name"), ("", ValueError, "non-empty"),
                                (b"x.npz", TypeError, "got bytes"), ("a\0b", ValueError, "NUL")):
        with pytest.raises(error, match=message):
            _d("db").save(bad)
        with pytest.raises(error, match=message):
            dd.MPG.load(bad)


# ---------------------------------------------------------------------------------------------
# DmpConfig: immutable, shared safely, still loadable from YAML


def test_dmp_config_is_immutable_and_shared_safely():
    config = dd.DmpConfig()
    with pytest.raises(dataclasses.FrozenInstanceError, match=r"DmpConfig is immutable; build a new one with "
                                                              r"dataclasses.replace\(config, alpha_z=...\)"):
        config.alpha_z = 10.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(config, "beta_z", 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        del config.alpha_x
    assert config == dd.DmpConfig(48.0, 12.0, 2.0) and hash(config) == hash(dd.DmpConfig())
    assert dataclasses.replace(config, alpha_z=40.0).alpha_z == 40.0 and config.alpha_z == 48.0
    with pytest.raises(ValueError, match="DmpConfig.alpha_z must be a positive finite number, got -1.0"):
        dataclasses.replace(config, alpha_z=-1.0)
    # The default argument of every function is one instance, and nothing can change it.
    import inspect
    defaults = {inspect.signature(f).parameters["config"].default
                for f in (dd.fit_dmp, dd.MPG.fit, dd.RTG.fit, dd.leave_one_out, mpg.encode_database)}
    assert len({id(d) for d in defaults}) == 1 and defaults == {dd.DmpConfig()}
    assert _d("mpg").config == config and _d("params").config == config


def test_dmp_config_loads_from_yaml_also_nested():
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
    loaded = yaml_load_typed(schema=dd.DmpConfig, data="alpha_z: 40\nbeta_z: 10.0\n")
    assert loaded == dd.DmpConfig(alpha_z=40.0, beta_z=10.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        loaded.alpha_x = 3.0
    with pytest.raises(ValueError, match="DmpConfig.beta_z must be a positive finite number, got -1.0"):
        yaml_load_typed(schema=dd.DmpConfig, data="beta_z: -1.0\n")

    @dataclasses.dataclass
    class Outer:
        dmp: dd.DmpConfig = dd.DmpConfig()  # a shared, immutable default
        name: str = "x"

    outer = yaml_load_typed(schema=Outer, data="dmp: {alpha_x: 3.0}\n")
    assert outer.dmp == dd.DmpConfig(alpha_x=3.0)
    assert Outer().dmp == dd.DmpConfig()  # the default was not changed by loading
    assert yaml_load_typed(schema=Outer, data=yaml_dump_typed(outer)) == outer


# ---------------------------------------------------------------------------------------------
# Units and messages


def test_leave_one_out_prints_its_scores_with_units():
    lines = []
    result = dd.leave_one_out(_d("db"), n_basis=[6], n_restarts=0, unit="m", unit_cartesian="mm",
                              fk=lambda y: 1e3 * y, progress=lines.append)
    summary = result.summary()
    assert "score (DOF, m)" in summary and "score (Cartesian, mm)" in summary and "mean |tau error| (s)" in summary
    row = summary.splitlines()[-1]
    assert re.fullmatch(r"\s+6\s+[\d.e+-]+ m\s+[\d.e+-]+ mm\s+[\d.e+-]+ s\s+[\d.]+ s", row), row
    np.testing.assert_allclose(float(row.split()[1]), result.scores[0], rtol=1e-5)
    np.testing.assert_allclose(float(row.split()[3]), 1e3 * result.scores[0], rtol=1e-5)
    assert re.search(r"score [\d.e+-]+ m \(Cartesian [\d.e+-]+ mm\)", lines[0]), lines
    default = dd.leave_one_out(_d("db"), n_basis=[6], n_restarts=0).summary()
    assert "score (DOF, units of y)" in default
    with pytest.raises(TypeError, match="leave_one_out: unit must be a string, got 1"):
        dd.leave_one_out(_d("db"), n_basis=[6], unit=1)


def test_units_in_docstrings():
    assert " s," in dd.MPG.load.__doc__ and "units of the demonstrated positions y" in dd.MPG.load.__doc__
    doc = " ".join(dd.trajectory_error.__doc__.split())
    assert "in s" in doc and "in the units of y" in doc and "units of fk's output" in doc


def test_trajectory_error_checks_fk_and_the_dof():
    p, t, y = _d("params"), _d("t"), _d("y")
    with pytest.raises(ValueError, match="y_ref has 2 DOF columns, the DMP has 3"):
        dd.trajectory_error(p, t, y[:, :2])
    with pytest.raises(TypeError, match="trajectory_error: fk must be a function or None, got 'fk'"):
        dd.trajectory_error(p, t, y, fk="fk")
    with pytest.raises(ValueError, match=r"fk must map \(n, dof\) to \(n, k\) with n = \d+, got shape \(3,\)"):
        dd.trajectory_error(p, t, y, fk=lambda q: np.zeros(3))
    with pytest.raises(ValueError, match=r"the output of fk\[0, 0\] is not finite"):
        dd.trajectory_error(p, t, y, fk=lambda q: np.full((len(q), 3), np.nan))


@pytest.mark.parametrize("content, message", [
    ("[]", "not a drake_dmp.Report summary"),
    ("{\"format\": \"drake_dmp.Report\", \"version\": 1, \"report\": []}", "'report' must be a JSON dict, got list"),
    ("{\"format\": \"drake_dmp.Report\", \"version\": 1, \"report\": {\"sections\": [1]}}",
     r"'report.sections\[0\]' must be a JSON dict, got int"),
    ("{\"format\": \"drake_dmp.Report\", \"version\": 1, \"report\": {\"sections\": [{\"key\": 1}]}}",
     r"'report.sections\[0\].key' must be a JSON str, got int"),
    ("{\"format\": \"drake_dmp.Report\", \"version\": 1, \"comparison\": [{\"section\": \"a\"}]}",
     r"comparison\[0\] must have the keys"),
    ("{\"format\": \"drake_dmp.Report\", \"version\": 1, \"results\": 3}", "'results' must be a JSON dict"),
    ("\xff\xfe", "not a readable report summary"),
])
def test_a_corrupt_report_summary_is_a_value_error_naming_the_file(content, message, tmp_path):
    (tmp_path / "summary.json").write_bytes(content.encode("latin-1"))
    with pytest.raises(ValueError, match=re.escape(str(tmp_path / "summary.json")) + ".*" + message):
        report.Report.load(tmp_path)


def test_database_indexing_is_checked():
    db = _d("db")
    with pytest.raises(TypeError, match="subset: indices\\[\\] must be an integer example index, got 1.5"):
        db.subset([0, 1.5])  # was truncated to 1
    with pytest.raises(TypeError, match="indices must be a sequence of example indices, got 3"):
        db.subset(3)
    with pytest.raises(IndexError, match="without index 8 is out of range for 8 examples"):
        db.without(8)
    with pytest.raises(TypeError, match="index must be an integer example index, got True"):
        db[True]
    with pytest.raises(dd.DatabaseError, match="label must be a string, got None"):
        dd.Example(query=[0.3], t=_d("t"), y=_d("y"), label=None)  # was stored as "None"
    with pytest.raises(ValueError, match="RTG: exclude must be an example index in \\[0, 8\\), got True"):
        _d("rtg").weights(_d("queries")[0], exclude=True)  # was example 1
    assert math.isclose(float(db.subset(np.array([2, 0]))[1].duration), db[0].duration)


def test_goal_only_mpg_refuses_to_save(tmp_path):
    """The goal-only baseline is GoalOnlyMPG(mpg) of a saved MPG: saving it is a TypeError that
    says so, and nothing is written; its queries are the MPG's with every weight zero."""
    model = mpg.GoalOnlyMPG(_d("mpg"))
    with pytest.raises(TypeError, match=r"GoalOnlyMPG: save the MPG it was built from"):
        model.save(tmp_path / "g.npz")
    assert not (tmp_path / "g.npz").exists()
    params = model.query(_d("queries")[0])
    assert np.all(params.w == 0.0)
    np.testing.assert_array_equal(params.g, _d("mpg").query(_d("queries")[0]).g)
