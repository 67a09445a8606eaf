"""The outcome of a grasp, from the latched signals of the outcome monitor (pure numpy).

:class:`~drake_dmp.systems.grasping.GraspOutcomeMonitor` watches the simulation plant (contact
results, the object's pose, the gripper command) and keeps in its state the few numbers that
decide a grasp, in the order of :data:`OUTCOME_FIELDS`; :func:`classify_grasp` turns the last
sample of that vector into one of :data:`GRASP_CAUSES`:

* ``"knocked"``: before the fingers were commanded to close the object moved more than
  ``knock_distance`` (1 cm) from where it rested at the start, or tipped more than
  ``knock_tilt_deg``;
* ``"collided"``: a robot body other than the fingers and the palm (an arm link) touched it;
* ``"success"``: it was held between both fingers, at least ``lift_height`` (5 cm) above its rest
  height, for ``hold_time`` (1 s) without a break;
* ``"missed"``: the fingers were commanded to close, but at the end the object is not between
  both fingers (closed beside it, pushed away, dropped);
* ``"timeout"``: none of these: the run ended before the fingers closed, or with the object still
  held but not yet lifted or held long enough.

The causes are checked in that order: a run that knocked the object over before closing is
"knocked" even if the object was then picked up, a run in which an arm link touched the object is
"collided" whatever followed (the issue's rule: it fails when an arm link touches it).
"""

import dataclasses
import math

import numpy as np

from drake_dmp._validate import check_fields

__all__ = ["GRASP_CAUSES", "OUTCOME_FIELDS", "OUTCOME_INDEX", "GraspOutcomeConfig", "classify_grasp",
           "outcome_dict", "failure_time"]

#: The causes :func:`classify_grasp` returns.
GRASP_CAUSES = ("success", "knocked", "collided", "missed", "timeout")

#: The entries of the monitor's ``outcome`` vector (latched = never decreases / never resets):
#:
#: * ``closing_time``: s, when the gripper command first asked for a width more than
#:   ``closing_margin`` below the open width (-1 before);
#: * ``displacement_before_close``: m, latched maximum of |p_WO - p_WO(0)| before closing;
#: * ``tilt_before_close``: rad, latched maximum of the angle between the object's axis and world
#:   z before closing;
#: * ``forbidden_contact``: 1 once a robot body other than the fingers and the palm touched the
#:   object (latched); ``forbidden_contact_time`` s, the first such sample (-1 before);
#: * ``table_contact``: 1 once a robot body touched the table (latched; not a failure cause);
#: * ``palm_contact``: 1 once the palm touched the object (latched; allowed);
#: * ``left_finger_contact``, ``right_finger_contact``: 1 while that finger touches the object;
#: * ``height``: m, the object's height above its rest height now; ``max_height`` its maximum;
#: * ``held_time``: s, how long the object has been between both fingers and at least
#:   ``lift_height`` up without a break (0 when not); ``max_held_time`` its maximum (latched).
OUTCOME_FIELDS = ("closing_time", "displacement_before_close", "tilt_before_close", "forbidden_contact",
                  "forbidden_contact_time", "table_contact", "palm_contact", "left_finger_contact",
                  "right_finger_contact", "height", "max_height", "held_time", "max_held_time")
OUTCOME_INDEX = {name: i for i, name in enumerate(OUTCOME_FIELDS)}


@dataclasses.dataclass
class GraspOutcomeConfig:
    """Thresholds of the outcome (the issue's defaults) and the monitor's period.

    Attributes:
        lift_height: m above the rest height that counts as lifted.
        hold_time: s between the fingers, lifted, for a success.
        knock_distance: m of displacement before closing that counts as knocked.
        knock_tilt_deg: degrees of tilt before closing that count as knocked (tipped).
        closing_margin: m; closing starts when the commanded width is this far below the open one.
        period: s, the monitor's sampling period. A contact shorter than one period between two
            samples is not seen; a knock still is, by the displacement it leaves.
    """

    lift_height: float = 0.05
    hold_time: float = 1.0
    knock_distance: float = 0.01
    knock_tilt_deg: float = 10.0
    closing_margin: float = 0.005
    period: float = 0.01

    def validate(self) -> None:
        check_fields(self, positive=("lift_height", "hold_time", "knock_distance", "knock_tilt_deg", "closing_margin",
                                     "period"))


def _last_sample(outcome) -> np.ndarray:
    x = np.asarray(outcome, dtype=float)
    n = len(OUTCOME_FIELDS)
    if x.ndim == 2 and x.shape[0] == n and x.shape[1] >= 1:
        x = x[:, -1]  # a logged signal (fields x samples): the latched values are the last sample's
    if x.shape != (n,):
        raise ValueError(f"classify_grasp: outcome must be the {n} entries of OUTCOME_FIELDS (or a log of shape "
                         f"({n}, samples)), got shape {np.shape(outcome)}")
    if not np.all(np.isfinite(x)):
        bad = [OUTCOME_FIELDS[i] for i in np.flatnonzero(~np.isfinite(x))]
        raise ValueError(f"classify_grasp: outcome entries {bad} are not finite")
    return x


def outcome_dict(outcome) -> dict:
    """field name -> value of the last sample of ``outcome`` (a vector or a log, as in
    :func:`classify_grasp`)."""
    return {name: float(v) for name, v in zip(OUTCOME_FIELDS, _last_sample(outcome))}


def classify_grasp(outcome, *, config: GraspOutcomeConfig | None = None) -> str:
    """The cause (one of :data:`GRASP_CAUSES`) of a run from the monitor's ``outcome`` vector.

    Args:
        outcome: the :data:`OUTCOME_FIELDS` vector at the end of the run, or the logged signal
            (shape (fields, samples); its last sample is used: every decisive entry is latched).
        config: the thresholds (default :class:`GraspOutcomeConfig`); use the monitor's, since
            ``held_time`` was measured with its ``lift_height``.

    Raises:
        ValueError: wrong shape or non-finite entries.
    """
    config = GraspOutcomeConfig() if config is None else config
    config.validate()
    o = outcome_dict(outcome)
    if (o["displacement_before_close"] > config.knock_distance
            or o["tilt_before_close"] > math.radians(config.knock_tilt_deg)):
        return "knocked"
    if o["forbidden_contact"] > 0.5:
        return "collided"
    # The hold is counted in whole monitor periods; allow half a period of round-off.
    if o["max_held_time"] >= config.hold_time - 0.5 * config.period:
        return "success"
    between = o["left_finger_contact"] > 0.5 and o["right_finger_contact"] > 0.5
    if o["closing_time"] >= 0.0 and not between:
        return "missed"
    return "timeout"


def failure_time(t, outcome_log, *, config: GraspOutcomeConfig | None = None) -> float:
    """When the run failed for good: the time of the first sample of the monitor's logged ``outcome`` (``t`` (n,),
    ``outcome_log`` (fields, n)) at which a latched failure holds -- the object moved more than ``knock_distance``
    or tipped more than ``knock_tilt_deg`` before closing ("knocked"), or an arm link touched it ("collided");
    NaN when none does. Sampled at the monitor's period (a failure latched between two samples is dated by the
    later one)."""
    config = GraspOutcomeConfig() if config is None else config
    config.validate()
    t = np.asarray(t, dtype=float)
    x = np.asarray(outcome_log, dtype=float)
    n = len(OUTCOME_FIELDS)
    if x.ndim != 2 or x.shape[0] != n or t.shape != (x.shape[1],):
        raise ValueError(f"failure_time: outcome_log must be ({n}, samples) with t (samples,), got {x.shape} and "
                         f"{t.shape}")
    failed = ((x[OUTCOME_INDEX["displacement_before_close"]] > config.knock_distance)
              | (x[OUTCOME_INDEX["tilt_before_close"]] > math.radians(config.knock_tilt_deg))
              | (x[OUTCOME_INDEX["forbidden_contact"]] > 0.5))
    k = np.flatnonzero(failed)
    return float(t[k[0]]) if k.size else float("nan")
