"""The Sec. 3.3 controller over LCM on the grasp station: the grasp run directly (experiments.iiwa_switching.loop.
simulate: make_station + make_dmp_controller) and with the station behind LCM in lockstep on DrakeLcm("memq://")
(over_lcm.simulate_over_lcm: make_hardware_sim, the simulated station speaking lcmt_iiwa_status / lcmt_iiwa_command
and the WSG messages, and the same controller on make_station(scenario, hardware=True), connected by port names),
side by side (over_lcm.compare_over_lcm: run 0 of the campaign's family, the paper's scheme (generalized), the
campaign's noise seed in both).

The trained small 3.3 config of tests/test_iiwa_switching.py (SMALL: 2 x 24 demonstrations, N = 10), trained once
here (11 s CPU). Measured with Drake 1.51.1, numpy 2.4 (the controller half at the 5 ms status period, the direct
loop's law and switcher every 1 ms):

    run                outcome  LOW / release       primitive switches  closing   grasp error   CPU (load 1-4)
    direct, push-free  success  none                0                   2.822 s   2.72 mm       3.3-4.7 s
    LCM,    push-free  success  none                0                   2.822 s   2.73 mm       4.4-6.4 s
    direct, cross-side success  0.564 / 2.074 s     1 (right -> left)   4.752 s   1.99 mm       4.5-7.0 s
    LCM,    cross-side success  0.572 / 2.076 s     1 (right -> left)   4.752 s   1.95 mm       6.0-9.2 s

(The torque noise's seed changes the estimate, not the arm's path while no switch differs: the same numbers with
the config's seed and the campaign's.) This module costs 23 s CPU in the default run (training + the cross-side
pair), 32 s with the slow push-free pair.

Why the switch times differ by at most two status periods: directly the switcher reads the observer's estimate
every 1 ms; over LCM the estimate reaches the controller in the status, sampled every 5 ms (up to 5 ms after it
crossed the threshold), and the controller's switcher, itself ticking at the status period, reads the message that
arrived at a tick at its next tick (a message published at t is handled after that time's updates): 5 to 10 ms
later, less the direct switcher's own 1 ms (8 ms measured for LOW). The release needs the estimate 0.2 s below
4 N m; it is late by the same chain, but the arm is then compliant and the slightly different trajectory moves the
instant the estimate crosses (2 ms measured), so both bounds are two status periods. The gripper closes at a tick of
the grasp sequencer (every ``grasp.period``) once the restarted DMP's phase has decayed: a release later by up to two
status periods moves it by at most one sequencer tick more (0 measured). The grasp error (the grasp point's distance
from the object's centre when the gripper starts closing) depends on how well the arm tracks the DMP at its end:
the same to 0.04 mm (measured 0.006 and 0.036 mm); bound 0.2 mm.
"""

import pytest
from test_iiwa_switching import SMALL  # the small 3.3 config, as that test builds it

from drake_dmp.experiments import iiwa_switching as isw
from drake_dmp.experiments.iiwa_switching.over_lcm import compare_over_lcm
from drake_dmp.station import load_scenario
from drake_dmp.systems.builders.lcm import IiwaLcmConfig

PERIOD = IiwaLcmConfig().status_period  # 5 ms
HOLD_TIME = load_scenario(SMALL.scenario).grasp.outcome.hold_time  # 1 s


@pytest.fixture(scope="module")
def trained():
    return isw.train(SMALL)


@pytest.fixture(scope="module")
def side_by_side(trained):
    rows = {}

    def get(family):
        if family not in rows:
            (rows[family],) = compare_over_lcm(trained.scene, trained.model, families=(family,), index=0,
                                               progress=lambda line: None)
        return rows[family]
    return get


def _same_grasp(row):
    """The checks both families share: the same outcome, a real grasp in both, no hold over LCM, the closing time and
    the grasp error within the bounds above."""
    direct, lcm = row["direct"], row["lcm"]
    for r in (direct, lcm):
        assert r["cause"] == "success"
        o = r["outcome"]
        assert o["max_height"] > 0.09 and o["max_held_time"] >= HOLD_TIME - 0.005  # lifted 10 cm, held 1 s
        assert o["forbidden_contact"] == 0.0 and o["displacement_before_close"] < 1e-3
        assert 0.0 < r["grasp_error_m"] < 4e-3  # 2.7 / 2.0 mm
    assert lcm["holds"] == 0  # a status every period: the watchdog never held
    assert direct["primitive_switches"] == lcm["primitive_switches"]
    assert direct["final_active"] == lcm["final_active"]
    assert abs(lcm["t_close"] - direct["t_close"]) <= SMALL.grasp.period + 2 * PERIOD + 1e-9  # 0 measured
    assert abs(lcm["grasp_error_m"] - direct["grasp_error_m"]) < 0.2e-3  # 0.006 / 0.036 mm measured


def test_a_cross_side_push_on_the_grasp_station_over_lcm_gives_the_direct_outcome(side_by_side):
    """The guided cross-side push (up, across, down) of run 0: in both, one switch to LOW while pushed and one
    release (no false switch before the push nor while the object is lifted: its weight is in the estimate), the
    primitive switched to the other side's and the object grasped and held."""
    row = side_by_side("cross_side")
    direct, lcm = row["direct"], row["lcm"]
    _same_grasp(row)
    for r in (direct, lcm):
        assert r["triggered"] and len(r["t_low"]) == 1 and len(r["t_release"]) == 1
        assert r["primitive_switches"] == 1 and r["final_active"] != r["start_side"]
    assert 0.0 <= lcm["t_low"][0] - direct["t_low"][0] <= 2 * PERIOD + 1e-9  # 8 ms measured
    # The across leg ends where the hand is (at its plane) in both; the pushes' windows agree to the source's 5 ms
    # plane check plus the status delay.
    assert direct["push_reached_plane"] and lcm["push_reached_plane"]
    assert direct["campaign_cause"] == lcm["campaign_cause"] == "success"
    for (t0_d, t1_d), (t0_l, t1_l) in zip(direct["push_windows"], lcm["push_windows"], strict=True):
        assert abs(t0_l - t0_d) <= 0.005 + 2 * PERIOD + 1e-9 and abs(t1_l - t1_d) <= 0.005 + 2 * PERIOD + 1e-9
    assert abs(lcm["t_release"][0] - direct["t_release"][0]) <= 2 * PERIOD + 1e-9  # 2 ms measured


@pytest.mark.slow
def test_a_push_free_grasp_on_the_grasp_station_over_lcm_gives_the_direct_outcome(side_by_side):
    """Push-free run 0: no stiffness switch in either (the observer's inexact model and noise stay below the
    threshold, through the status too), the start side's primitive throughout, the object grasped and held. Slow
    (11 s CPU on top of the cross-side test): its parts are covered in the default run -- no switch and no hold of
    the LCM loop without a push by tests/test_lcm.py's arm-only push-free case, the grasp over the WSG messages and
    no false switch while the object is lifted by the cross-side case above."""
    row = side_by_side("no_push")
    direct, lcm = row["direct"], row["lcm"]
    _same_grasp(row)
    for r in (direct, lcm):
        assert not r["triggered"] and r["t_low"] == [] and r["t_release"] == []
        assert r["primitive_switches"] == 0 and r["final_active"] == r["start_side"]
        assert r["peak_tau_ext_nm"] < 4.0  # below the release threshold (2.5 N m measured in the campaign's run)
