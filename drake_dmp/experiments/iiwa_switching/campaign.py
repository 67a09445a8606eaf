"""The Sec. 3.3 campaign: random starts and pushes (seeded by (seed, family, index), the same for every variant),
each push sized so that it crosses the switching threshold, and the jobs (one per start/push and variant)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_dmp.dmp import rollout
from drake_dmp.experiments.iiwa_switching.config import FAMILIES, IiwaSwitchingConfig, side_sign
from drake_dmp.experiments.iiwa_switching.scene import PUSH_BODY, Scene, make_push, start_configuration
from drake_dmp.kinematics import point_jacobians

__all__ = ["CampaignRun", "FAMILY_CODES", "sample_run", "planned_configuration", "push_torque_nm", "campaign_specs"]

#: The family's number in the seed sequence (seed, code, index).
FAMILY_CODES = {name: i for i, name in enumerate(FAMILIES)}


@dataclass
class CampaignRun:
    """A start and its pushes (empty for no_push), the torque each push makes at the planned configuration at its
    full force (N m, the switcher's weighted norm) and how much its force was scaled up to reach it."""

    family: str
    index: int
    side: int
    p_start: np.ndarray
    q_start: np.ndarray
    pushes: list
    planned_torque_nm: list
    force_scale: list
    across_m: float = 0.0  # the push ends once its point is this far beyond the object's x-z plane (0: by time)


def planned_configuration(model, scene: Scene, *, p_start, q_start, t) -> np.ndarray:
    """The arm's configuration at time ``t`` of the plan generalized at the start (the side's MPG, query clamped to
    its box, y0 = ``q_start``; :func:`drake_dmp.dmp.rollout`): where a push at ``t`` finds the arm (before it)."""
    side = int(scene.side_of(p_start))
    params = model.mpgs[side].query(np.clip(p_start, *model.query_bounds[side])).replace(y0=np.asarray(q_start))
    ts, y, _, _ = rollout(params, dt=0.005, duration=max(float(t) + 0.01, 0.02))
    return y[min(int(np.searchsorted(ts, t)), len(ts) - 1)]


def push_torque_nm(scene: Scene, q, push, *, weights=None) -> float:
    """||w o J(q)^T F||: the external joint torque (weighted as the switcher does) of ``push`` at its full force at
    configuration ``q`` (the push point's translational Jacobian of the arm-only plant)."""
    J = point_jacobians(scene.plant, np.asarray(q)[None], frame_name=push.body_name, p_FQ=push.p_BoBq_B)[0]
    tau = J.T @ np.asarray(push.force_W, dtype=float)
    w = np.ones_like(tau) if weights is None or not len(weights) else np.asarray(weights, dtype=float)
    return float(np.linalg.norm(w * tau))


def sample_run(scene: Scene, model, family: str, index: int, *, switcher) -> CampaignRun:
    """Run ``index`` of ``family`` (one of :data:`~.config.FAMILIES`), seeded by (campaign seed, family, index): a
    start uniform in a random side's region (``start_inset`` inside) and, unless no_push, one push (a guided one:
    up, the push, down, with the family's ``up_s`` / ``down_s``) at a point of ``config.push_body``;
    with the family's ``across_m`` the push (``duration_s``: its timeout) ends once that point is ``across_m`` (drawn)
    beyond the object's x-z plane on the other side, the down leg following. cross_side: towards the other side (azimuth in ``azimuth_deg`` from
    +-y, positive towards +x); same_side: away from the object's x-z plane. The force is
    drawn from ``force_n`` and then scaled up, if needed, so that the (first leg of the) push makes ``threshold_margin`` x the
    switcher's ``threshold_high`` of external torque at the configuration the plan has at the push's start
    (:func:`push_torque_nm`): every pushed run crosses the threshold unless the arm is far from its plan."""
    c = scene.config.campaign
    if family not in FAMILY_CODES:
        raise ValueError(f"sample_run: family must be one of {FAMILIES}, got {family!r}")
    rng = np.random.default_rng([c.seed, FAMILY_CODES[family], index])
    side = int(rng.integers(2))
    lo, hi = scene.regions[side]
    inset = np.minimum(c.start_inset, 0.5 * (hi - lo))
    p_start = rng.uniform(lo + inset, hi - inset)
    q_start = start_configuration(scene, p_start)
    run = CampaignRun(family=family, index=index, side=side, p_start=p_start, q_start=q_start, pushes=[],
                      planned_torque_nm=[], force_scale=[])
    if family == "no_push":
        return run
    r = getattr(c, family)
    towards = -side_sign(side) if family == "cross_side" else side_sign(side)  # the push's y direction
    azimuth = math.radians(rng.uniform(*r.azimuth_deg))
    elevation = math.radians(rng.uniform(*r.elevation_deg))
    direction = np.array([math.cos(elevation) * math.sin(azimuth), towards * math.cos(elevation) * math.cos(azimuth),
                          math.sin(elevation)])
    force, duration, t_start = rng.uniform(*r.force_n), rng.uniform(*r.duration_s), rng.uniform(*r.t_start_s)
    point = (0.0, 0.0, float(rng.uniform(*r.point_z)))
    up, down = rng.uniform(*r.up_s), rng.uniform(*r.down_s)
    across = float(rng.uniform(*r.across_m))  # drawn last: a family without across_m draws as before
    # The legs (direction, duration): [up], the push, [down]; each starts one ramp before the previous one ends.
    # With across_m the push (its duration: the timeout) ends once the push point is ``across`` beyond the object's
    # x-z plane on the other side, and the down leg follows it (it moves with the push's end).
    legs = [(np.array([0.0, 0.0, 1.0]), up)] * (up > 0) + [(direction, duration)] + [
        (np.array([0.0, 0.0, -1.0]), down)] * (down > 0)
    plane = {} if across <= 0.0 else {"end_normal_W": (0.0, towards, 0.0),
                                      "end_offset": towards * float(scene.p_WO[1]) + across}
    q_push = planned_configuration(model, scene, p_start=p_start, q_start=q_start, t=t_start)
    body = scene.config.push_body
    first = make_push(t_start=t_start, duration=legs[0][1], force_W=force * legs[0][0], ramp=r.ramp_s, point=point,
                      body=body)
    torque = push_torque_nm(scene, q_push, first, weights=switcher.torque_weights)
    scale = max(1.0, c.threshold_margin * switcher.threshold_high / torque) if torque > 0 else float("inf")
    if not math.isfinite(scale):
        raise ValueError(f"sample_run: {family} {index}: the push makes no joint torque at the planned configuration")
    t, after_plane = t_start, False
    for k, (leg_direction, leg_duration) in enumerate(legs):
        main = k == int(up > 0)  # the push itself (not the up / down leg)
        run.pushes.append(make_push(t_start=t, duration=leg_duration, force_W=scale * force * leg_direction,
                                    ramp=r.ramp_s, point=point, body=body, **(plane if main else {}),
                                    follows_previous=after_plane))
        after_plane = after_plane or (main and bool(plane))
        t += leg_duration - r.ramp_s
    run.planned_torque_nm, run.force_scale, run.across_m = [torque * scale], [scale], across
    return run


def campaign_specs(config: IiwaSwitchingConfig) -> list:
    """The campaign's jobs: for every run of every family (cross_side, same_side, no_push counts of the config)
    every variant, in that order; ``keep_logs`` for the cross-side run ``figure_run`` (one per variant)."""
    c = config.campaign
    counts = {"cross_side": c.cross_side_runs, "same_side": c.same_side_runs, "no_push": c.no_push_runs}
    return [{"kind": "campaign", "family": family, "index": i, "variant": variant,
             "keep_logs": family == "cross_side" and i == c.figure_run}
            for family in FAMILIES for i in range(counts[family]) for variant in c.variants]


__all__ += ["PUSH_BODY"]
