"""classify_grasp (drake_dmp.grasp_outcome) on hand-made outcome vectors: every cause, the order in
which they are checked, the thresholds as config fields, logs as input, and bad input."""

import math

import numpy as np
import pytest

from drake_dmp.grasp_outcome import (GRASP_CAUSES, OUTCOME_FIELDS, OUTCOME_INDEX, GraspOutcomeConfig, classify_grasp,
                                     failure_time, outcome_dict)


def outcome(**values):
    """An outcome vector: a run that never closed and touched nothing, with ``values`` set."""
    x = np.zeros(len(OUTCOME_FIELDS))
    x[OUTCOME_INDEX["closing_time"]] = x[OUTCOME_INDEX["forbidden_contact_time"]] = -1.0
    for name, value in values.items():
        x[OUTCOME_INDEX[name]] = value
    return x


HELD = dict(closing_time=2.0, left_finger_contact=1, right_finger_contact=1, height=0.1, max_height=0.1,
            held_time=1.2, max_held_time=1.2)


def test_each_cause():
    assert classify_grasp(outcome(**HELD)) == "success"
    assert classify_grasp(outcome(displacement_before_close=0.02, **HELD)) == "knocked"
    assert classify_grasp(outcome(tilt_before_close=math.radians(15), **HELD)) == "knocked"
    assert classify_grasp(outcome(forbidden_contact=1, forbidden_contact_time=1.5, **HELD)) == "collided"
    # Closed beside the object / dropped it: not between both fingers at the end.
    assert classify_grasp(outcome(closing_time=2.0)) == "missed"
    assert classify_grasp(outcome(closing_time=2.0, left_finger_contact=1, max_height=0.08)) == "missed"
    # Never closed; or still held but lifted for less than the hold time when the run ended.
    assert classify_grasp(outcome()) == "timeout"
    assert classify_grasp(outcome(**{**HELD, "held_time": 0.6, "max_held_time": 0.6})) == "timeout"
    assert set(GRASP_CAUSES) == {"success", "knocked", "collided", "missed", "timeout"}


def test_order_of_the_causes():
    # A knock before closing wins over a forbidden contact and over a later success.
    both = outcome(displacement_before_close=0.05, forbidden_contact=1, forbidden_contact_time=1.0, **HELD)
    assert classify_grasp(both) == "knocked"
    # A forbidden contact wins over a dropped object.
    assert classify_grasp(outcome(closing_time=2.0, forbidden_contact=1, forbidden_contact_time=2.5)) == "collided"
    # The palm touching and the robot touching the table are allowed.
    assert classify_grasp(outcome(palm_contact=1, table_contact=1, **HELD)) == "success"


def test_thresholds_are_config_fields():
    config = GraspOutcomeConfig()
    assert (config.lift_height, config.hold_time, config.knock_distance) == (0.05, 1.0, 0.01)
    # Displacement just below / above the knock distance.
    assert classify_grasp(outcome(displacement_before_close=0.0099, **HELD)) == "success"
    assert classify_grasp(outcome(displacement_before_close=0.0101, **HELD)) == "knocked"
    lenient = GraspOutcomeConfig(knock_distance=0.02, knock_tilt_deg=20.0, hold_time=0.5)
    assert classify_grasp(outcome(displacement_before_close=0.015, **HELD), config=lenient) == "success"
    assert classify_grasp(outcome(tilt_before_close=math.radians(15), **HELD), config=lenient) == "success"
    short = outcome(**{**HELD, "held_time": 0.6, "max_held_time": 0.6})
    assert classify_grasp(short, config=lenient) == "success"
    # The hold is counted in monitor periods: half a period short still counts (round-off of the sum).
    assert classify_grasp(outcome(**{**HELD, "max_held_time": 1.0 - 0.004})) == "success"
    assert classify_grasp(outcome(**{**HELD, "held_time": 0.0, "max_held_time": 0.98})) == "timeout"


def test_log_input_uses_the_last_sample():
    log = np.column_stack([outcome(), outcome(closing_time=2.0), outcome(**HELD)])
    assert classify_grasp(log) == "success"
    assert outcome_dict(log)["max_held_time"] == pytest.approx(1.2)
    assert classify_grasp(log[:, :2]) == "missed"


def test_bad_input():
    with pytest.raises(ValueError, match="OUTCOME_FIELDS"):
        classify_grasp(np.zeros(5))
    with pytest.raises(ValueError, match="OUTCOME_FIELDS"):
        classify_grasp(np.zeros((len(OUTCOME_FIELDS), 0)))
    bad = outcome(**HELD)
    bad[OUTCOME_INDEX["height"]] = np.nan
    with pytest.raises(ValueError, match="height"):
        classify_grasp(bad)
    with pytest.raises(ValueError, match="hold_time"):
        classify_grasp(outcome(), config=GraspOutcomeConfig(hold_time=0.0))
    with pytest.raises(ValueError, match="knock_distance"):
        GraspOutcomeConfig(knock_distance=float("nan")).validate()


def test_config_loads_from_yaml():
    from pydrake.common.yaml import yaml_load_typed

    config = yaml_load_typed(schema=GraspOutcomeConfig, data="lift_height: 0.08\nhold_time: 2.0\n")
    assert (config.lift_height, config.hold_time, config.knock_distance) == (0.08, 2.0, 0.01)
    with pytest.raises(RuntimeError, match="lift_heigth"):
        yaml_load_typed(schema=GraspOutcomeConfig, data="lift_heigth: 0.08\n")


def _log(samples: dict, n=100, period=0.01):
    """A logged outcome of n samples every period: ``samples`` maps a field to (first sample index, value) from
    which on the field holds the value (latched)."""
    t = period * np.arange(n)
    x = np.repeat(outcome()[:, None], n, axis=1)
    for name, (k, value) in samples.items():
        x[OUTCOME_INDEX[name], k:] = value
    return t, x


def test_failure_time_is_the_first_sample_with_a_latched_failure():
    assert math.isnan(failure_time(*_log({})))  # nothing failed
    assert math.isnan(failure_time(*_log({"displacement_before_close": (30, 0.009)})))  # under the 1 cm
    assert failure_time(*_log({"displacement_before_close": (30, 0.012)})) == pytest.approx(0.30)
    assert failure_time(*_log({"tilt_before_close": (41, math.radians(12))})) == pytest.approx(0.41)
    # An arm link's contact at 0.25 s before a knock at 0.6 s: the earlier one.
    both = _log({"forbidden_contact": (25, 1.0), "displacement_before_close": (60, 0.05)})
    assert failure_time(*both) == pytest.approx(0.25)
    lenient = GraspOutcomeConfig(knock_distance=0.02)
    assert math.isnan(failure_time(*_log({"displacement_before_close": (30, 0.012)}), config=lenient))
    t, x = _log({})
    with pytest.raises(ValueError, match="outcome_log"):
        failure_time(t[:-1], x)
    with pytest.raises(ValueError, match="outcome_log"):
        failure_time(t, x[:-1])
