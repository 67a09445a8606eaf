"""The numbers of Sec. 3.3: of one run (:func:`run_metrics`), of the campaign (:func:`campaign_numbers`), of the
whole experiment (:func:`summarize`), the figures' arrays (:func:`figure_logs`): pure functions of logged arrays,
the outcome monitor's vector and the config."""

from __future__ import annotations

import numpy as np

from drake_dmp.analysis import pack_ragged, switch_times, unpack_ragged
from drake_dmp.analysis import summary_statistics as stats
from drake_dmp.experiments.iiwa_switching.config import FAMILIES, IiwaSwitchingConfig
from drake_dmp.grasp_outcome import GRASP_CAUSES, OUTCOME_INDEX, failure_time

__all__ = ["PUSHED_INTO", "CAMPAIGN_CAUSES", "PUSHED_INTO_AFTER_S", "run_metrics", "campaign_numbers", "summarize", "figure_logs", "run_log_group", "pieces"]

_PRIVATE = ("query_ns", "query_mpg_ns", "query_cpu_ns")  # per run; pooled in query_loop_us


#: The causes of the campaign's records: :data:`~drake_dmp.grasp_outcome.GRASP_CAUSES` and ``pushed_into`` (a
#: knock or a link's contact latched after the push began and before its first release: the push's doing).
PUSHED_INTO = "pushed_into"
CAMPAIGN_CAUSES = (*GRASP_CAUSES, PUSHED_INTO)
#: A failure within this long (s) of the switch to LOW is set up by the motion before it, not by the push: the arm
#: reaches at up to ~1 m/s (docs/RESULTS.md).
PUSHED_INTO_AFTER_S = 0.1


def run_metrics(scene, logs: dict, *, outcome, cause: str, start_side: int,
                pushes=None, plan_held_while_pushed: bool = True) -> dict:
    """The numbers of one run of ``scene`` (a :class:`~.scene.Scene`). ``logs``: name -> (t, data (k, n)) with ``mode``, ``query`` (the grasp point),
    ``primitive``, ``active``, ``tau_external``, ``stage``, ``force_W`` and (for ``pushed_into``) ``outcome`` (the
    monitor's logged vector); ``outcome``: the monitor's final vector as a dict (``grasp_outcome.outcome_dict``);
    ``cause``: ``classify_grasp`` of it; ``pushes``: the run's PushConfigs (the first one's start opens the window
    that decides "triggered"; None: the logged force's, which a run that ended before its push has not).

    The push's end is the last logged sample with a nonzero force (a push that ends at a plane ends earlier than
    planned); without one (the run ended before the push) the pushes' planned end. ``crossed``: the hand (grasp
    point) beyond the selector's hysteresis on the other side at the push's end (or at the run's end if it ended
    during the push), with or without a release. ``pushed_into``: a triggered run whose failure (knocked, collided)
    was latched (:func:`~drake_dmp.grasp_outcome.failure_time`) at least :data:`PUSHED_INTO_AFTER_S` after the push's
    switch to LOW and before its first release (or with none), the object untouched at that switch (moved under 1 mm,
    no arm, palm or finger contact: not already being hit by the plan's own motion): the push's doing, since the
    plan is held while LOW -- not for a
    variant whose plan runs on while pushed (``plan_held_while_pushed`` False: single_continue, whose failures
    while pushed are its plan's); ``campaign_cause`` is then "pushed_into", else ``cause``."""
    c = scene.config
    t, mode = logs["mode"][0], logs["mode"][1][0]
    changes = switch_times(t, mode)
    lows = [tt for tt, _, v in changes if v == 1.0]
    releases = [tt for tt, _, v in changes if v == 0.0]
    p = logs["query"][1].T
    h, y = c.selector_hysteresis, p[:, 1] - scene.p_WO[1]
    towards = 1.0 if start_side == 0 else -1.0  # the other side's sign of y in O
    t_force, force = logs["force_W"]
    pushed = np.flatnonzero(np.linalg.norm(force, axis=0) > 0.0)
    if pushes is not None and len(pushes):
        t_push = (min(q.t_start for q in pushes),
                  float(t_force[pushed[-1]]) if pushed.size else max(q.t_start + q.duration for q in pushes))
    elif pushes is None and pushed.size:
        t_push = (float(t_force[pushed[0]]), float(t_force[pushed[-1]]))
    else:
        t_push = None
    # Triggered: switched to LOW while pushed (up to 0.1 s after the push; not by a contact before it). Without a
    # push any switch counts (a false switch of the observer, or a collision's torque).
    window = None if t_push is None else (t_push[0], t_push[1] + 0.1)
    triggered = bool(lows) if window is None else any(window[0] <= tt <= window[1] for tt in lows)

    def across(tt):  # the hand's distance beyond the object's x-z plane on the other side at time tt
        return float(towards * y[min(int(np.searchsorted(t, tt)), len(t) - 1)])

    across_end = across(t_push[1]) if t_push is not None else float("nan")
    crossed = bool(t_push is not None and across_end > h)
    later = [tt for tt in releases if window is None or tt >= window[0]]
    first_release = later[0] if later else None
    t_fail = (failure_time(*logs["outcome"], config=scene.scenario.grasp.outcome) if "outcome" in logs else float("nan"))
    t_switch = next((tt for tt in lows if window is not None and window[0] <= tt <= window[1]), None)
    untouched = bool(t_switch is not None and "outcome" in logs and _untouched(*logs["outcome"], t_switch))
    pushed_into = bool(plan_held_while_pushed and triggered and untouched and cause in ("knocked", "collided")
                       and np.isfinite(t_fail) and t_fail >= t_switch + PUSHED_INTO_AFTER_S
                       and (first_release is None or t_fail < first_release))
    stage = logs["stage"][1][0]
    stages = switch_times(t, stage)
    t_close = next((tt for tt, _, v in stages if v == 1.0), float("nan"))
    primitive, active = logs["primitive"][1][0], logs["active"][1][0]
    return {
        "cause": cause, "campaign_cause": PUSHED_INTO if pushed_into else cause, "pushed_into": pushed_into,
        "success": cause == "success", "triggered": triggered, "n_perturbations": len(lows),
        "switched_before_push": bool(window is not None and any(tt < window[0] for tt in lows)),
        "t_low": lows, "t_release": releases, "crossed": crossed, "start_side": int(start_side),
        "t_push_end": t_push[1] if t_push is not None else float("nan"), "across_at_push_end_m": across_end,
        "across_at_release_m": across(first_release) if first_release is not None else float("nan"),
        "t_failure": t_fail,
        "mode_sequence": [float(mode[0])] + [v for _, _, v in changes],
        "final_active": int(active[-1]), "primitive_switches": int(np.count_nonzero(np.diff(primitive))),
        "t_close": t_close, "release_to_close_s": (t_close - releases[-1]) if releases and np.isfinite(t_close)
        else float("nan"),
        "peak_tau_ext_nm": float(np.linalg.norm(logs["tau_external"][1], axis=0).max()),
        "peak_tau_ext_before_push_nm": _peak_before(t, logs["tau_external"][1], logs["force_W"][1]),
        "outcome": dict(outcome),
    }


def _untouched(t, outcome_log, t_switch: float) -> bool:
    """The object at rest and untouched at ``t_switch`` by the monitor's logged outcome (the last sample at or before
    it): moved under 1 mm, no arm-link, palm or finger contact latched or current."""
    I = OUTCOME_INDEX
    x = np.asarray(outcome_log)[:, max(int(np.searchsorted(t, t_switch, side="right")) - 1, 0)]
    return bool(x[I["displacement_before_close"]] < 1e-3 and x[I["forbidden_contact"]] < 0.5
                and x[I["palm_contact"]] < 0.5 and x[I["left_finger_contact"]] < 0.5
                and x[I["right_finger_contact"]] < 0.5)


def _peak_before(t, tau, force) -> float:
    """||tau_ext|| peak before the first push starts (the observer's error while reaching, contact of the grasp
    excluded: up to the end of the run when there is no push)."""
    on = np.flatnonzero(np.linalg.norm(force, axis=0) > 0.0)
    end = on[0] if on.size else len(t)
    return float(np.linalg.norm(tau[:, :end], axis=0).max()) if end else 0.0


def _family_numbers(runs: list, *, pushed: bool) -> dict:
    """n_runs, n_triggered, the success rate and causes among the triggered runs (pushed) or all runs (no push):
    ``failure_causes`` by ``campaign_cause`` (``pushed_into`` apart, its physical causes under
    ``pushed_into_causes``), ``success_rate`` counting every run, ``success_rate_excluding_pushed_into`` without the
    pushed_into runs; ``n_crossed`` (hand across at the push's end) and ``n_reached_plane`` (pushes that ended at
    their plane, not at their timeout) among all runs."""
    among = [r for r in runs if r["triggered"]] if pushed else list(runs)
    causes, pushed_into = {}, {}
    for r in among:
        cause = r.get("campaign_cause", r["cause"])
        causes[cause] = causes.get(cause, 0) + 1
        if cause == PUSHED_INTO:
            pushed_into[r["cause"]] = pushed_into.get(r["cause"], 0) + 1
    n_success, n_pushed_into = causes.get("success", 0), causes.get(PUSHED_INTO, 0)
    rest = len(among) - n_pushed_into
    out = {"n_runs": len(runs), "n_triggered": sum(r["triggered"] for r in runs),
           "n_crossed": sum(r["crossed"] for r in runs),
           "n_reached_plane": sum(bool(r.get("push_reached_plane")) for r in runs), "n_success": n_success,
           "success_rate": n_success / len(among) if among else float("nan"),
           "success_among": "triggered runs" if pushed else "all runs",
           "n_pushed_into": n_pushed_into,
           "success_rate_excluding_pushed_into": n_success / rest if rest else float("nan"),
           "failure_causes": {k: v for k, v in sorted(causes.items()) if k != "success"},
           "pushed_into_causes": dict(sorted(pushed_into.items())),
           "untriggered_causes": {}}
    for r in runs:
        if pushed and not r["triggered"]:
            out["untriggered_causes"][r["cause"]] = out["untriggered_causes"].get(r["cause"], 0) + 1
    return out


def campaign_numbers(records: list, variants) -> dict:
    """``numbers["campaign"]``: per variant the cross-side numbers (n_runs, n_triggered, success_rate among the
    triggered runs, failure_causes cause -> count among them with pushed_into apart, n_crossed: hand beyond the
    hysteresis on the other side at the push's end; :func:`_family_numbers`) and the same under ``same_side`` and ``no_push`` (no_push: among all its runs; there
    n_triggered counts false switches). ``records``: dicts with family, variant and :func:`run_metrics`."""
    out = {}
    for variant in variants:
        mine = {f: [r for r in records if r["variant"] == variant and r["family"] == f] for f in FAMILIES}
        entry = _family_numbers(mine["cross_side"], pushed=True)
        entry["same_side"] = _family_numbers(mine["same_side"], pushed=True)
        entry["no_push"] = _family_numbers(mine["no_push"], pushed=False)
        out[variant] = entry
    return out


def _p99(values) -> float:
    return float(np.percentile(np.asarray(values) * 1e-3, 99)) if values else float("nan")


def summarize(training, demo_check: dict, specs: list, batch, samples: dict) -> tuple[dict, list]:
    """The numbers of the experiment from the training, the demonstrations' check, the jobs' results (``batch`` of
    ``specs``) and the sampled runs (``(family, index) -> CampaignRun``); also the records of the runs (None: the job
    failed)."""
    c, scene = training.scene.config, training.scene
    records, errors = [], []
    for spec, result in zip(specs, batch):
        if not result.ok:
            errors.append({"job": result.index, "spec": spec, "error": result.error})
            records.append(None)
            continue
        m = result.value.metrics
        run = samples[(spec["family"], spec["index"])]
        records.append({**{k: v for k, v in m.items() if k not in _PRIVATE}, "family": spec["family"],
                        "index": spec["index"], "variant": spec["variant"], "p_start": run.p_start.tolist(),
                        "pushes": [{"t_start": p.t_start, "duration": p.duration, "force_W": list(p.force_W),
                                    "point": list(p.p_BoBq_B), "end_normal_W": list(p.end_normal_W),
                                    "end_offset": p.end_offset, "follows_previous": p.follows_previous}
                                   for p in run.pushes],
                        "across_m": run.across_m,
                        "planned_torque_nm": list(run.planned_torque_nm), "force_scale": list(run.force_scale)})
    ok = [r for r in records if r is not None]
    values = [result.value for result in batch if result.ok]
    pooled = {k: [v for value in values for v in value.metrics[k][1:]] for k in _PRIVATE}
    loo, demos = training.loo, [d for s in training.demos for d in s]
    numbers = {
        "demonstrations": {"per_side": [len(d) for d in training.demos],
                           "duration_s": stats([d.duration for d in demos]),
                           "ik_max_residual_m": max(d.ik_residual for d in demos),
                           "grasp_postures_rad": [q.tolist() for q in scene.grasp_postures],
                           "approach_axes": [a.tolist() for a in scene.approach_axes],
                           "joint_limit_margin_deg": float(np.rad2deg(min(
                               np.min(np.minimum(d.q - scene.kin.lower, scene.kin.upper - d.q)) for d in demos))),
                           "check": demo_check},
        "loo": {"n_basis": list(c.n_basis),
                "cartesian_mm": [(1e3 * r.scores_cartesian).tolist() for r in loo],
                "joint_rad": [r.scores.tolist() for r in loo],
                "mean_cartesian_mm": (1e3 * np.mean([r.scores_cartesian for r in loo], axis=0)).tolist(),
                "chosen_n_basis": training.n_basis,
                "all_parameter_ml_cartesian_mm": [float(1e3 * r.scores_cartesian[0])
                                                  for r in training.loo_all_parameter_ml],
                "hyperparams": [{"length_scales": hp.length_scales.tolist(), "sigma_f": hp.sigma_f,
                                 "sigma_n": hp.sigma_n} for hp in training.hyperparams]},
        "campaign": campaign_numbers(ok, c.campaign.variants),
        "runs": records,
        "job_errors": errors,
        "switch": {variant: {
            "t_low_after_push_s": stats([r["t_low"][0] - r["pushes"][0]["t_start"] for r in ok
                                         if r["variant"] == variant and r["pushes"] and r["t_low"]]),
            "release_to_close_s": stats([r["release_to_close_s"] for r in ok if r["variant"] == variant]),
            "primitive_switched": sum(r["primitive_switches"] > 0 for r in ok if r["variant"] == variant),
            "peak_tau_ext_no_push_nm": max([r["peak_tau_ext_nm"] for r in ok
                                            if r["variant"] == variant and r["family"] == "no_push"], default=0.0)}
            for variant in c.campaign.variants},
        "query_loop_us": {**{k: stats(pooled[f"query_{n}ns"], scale=1e-3) for k, n in (
                              ("per_sample", ""), ("mpg_call", "mpg_"), ("per_sample_cpu", "cpu_"))},
                          "p99": _p99(pooled["query_ns"]),
                          "p99_cpu": _p99(pooled["query_cpu_ns"]), "period_s": c.query_period},
        "real_time_factor": {"wall": stats([v.metrics["real_time_factor"] for v in values]),
                             "cpu": stats([v.metrics["real_time_factor_cpu"] for v in values])},
        "campaign_seconds": float(batch.seconds), "processes": batch.processes,
        "training_seconds": dict(training.seconds),
    }
    return numbers, records


def run_log_group(variant: str) -> str:
    """The log group of the figure run (the cross-side run ``figure_run``) of ``variant`` in an ExperimentResult."""
    return f"run.cross_side.{variant}"


def _ragged(prefix: str, arrays: list) -> dict:
    return dict(zip((f"{prefix}_rows", f"{prefix}_offsets"), pack_ragged(arrays)))


def pieces(group: dict, prefix: str) -> list:
    """The arrays :func:`_ragged` stored under ``prefix`` in a log group."""
    return unpack_ragged(group[f"{prefix}_rows"], group[f"{prefix}_offsets"])


def figure_logs(training, figure_runs: dict, records: list, *, switcher) -> dict:
    """The figures' log groups: the demonstrations' starts and paths (every 10th sample), each variant's figure run
    (signals, object pose, contact force, rendered frames), the campaign's per-run outcome codes, the switcher."""
    scene = training.scene
    demos = [d for side in training.demos for d in side]
    logs = {"demos": {"start": np.array([d.start for d in demos]), "side": np.array([d.side for d in demos]),
                      **_ragged("path", [scene.kin.fk(d.q[::10]) for d in demos])},
            "switcher": {k: np.array(getattr(switcher, k)) for k in ("threshold_high", "threshold_low",
                                                                     "release_dwell")}}
    for variant, run in figure_runs.items():
        L = run.logs
        t, x = L["state"]
        group = {"t": t, "q": x[:x.shape[0] // 2], "p": L["query"][1],
                 **{k: L[k][1][0] for k in ("mode", "active", "primitive", "stage", "gripper_command")},
                 "tau_external_norm": np.linalg.norm(L["tau_external"][1], axis=0),
                 "force_norm": np.linalg.norm(L["force_W"][1], axis=0)}
        group.update(object_state=L["object_state"][1], q_gripper=L["gripper_state"][1][:2],
                     grip_force=L["grip_force"][1][0], outcome=L["outcome"][1], outcome_t=L["outcome"][0])
        if "contact_forces" in L:  # [left finger, right finger, palm, other robot bodies] on the object, N
            group.update(contact_forces=L["contact_forces"][1], contact_forces_t=L["contact_forces"][0])
        logs[run_log_group(variant)] = group
    ok = [r for r in records if r is not None]
    logs["campaign"] = {
        "family": np.array([list(FAMILIES).index(r["family"]) for r in ok], dtype=int),
        "variant": np.array([list(training.scene.config.campaign.variants).index(r["variant"]) for r in ok], dtype=int),
        "cause": np.array([GRASP_CAUSES.index(r["cause"]) for r in ok], dtype=int),
        "campaign_cause": np.array([CAMPAIGN_CAUSES.index(r.get("campaign_cause", r["cause"])) for r in ok], dtype=int),
        "triggered": np.array([r["triggered"] for r in ok], dtype=bool),
        "crossed": np.array([r["crossed"] for r in ok], dtype=bool)}
    return logs
