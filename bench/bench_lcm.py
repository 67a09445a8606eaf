"""The cost of the LCM boundary: the Sec. 3.3 loop as one direct diagram (station + controller) against the same
controller on the station's LCM interface and the simulated station behind Drake's iiwa LCM messages, over
DrakeLcm("memq://") in one diagram, and the status period the switching needs.

    python bench/bench_lcm.py [--seconds 2] [--repeats 3] [--no-grasp] [--no-periods]
                              [--out bench/results/lcm.json]

Scene: the small two-MPG iiwa scene of tests/test_lcm.py (12 minimum-jerk reaches per side, 6 basis functions),
push-free, loggers every 10 ms in both (so that logging is not what is measured). Rows:

* ``direct``: ``make_station(load_scenario("iiwa"))`` + ``make_dmp_controller`` connected by port names (the
  impedance law every 1 ms step).
* ``lcm``: the pattern of ``experiments/iiwa_switching/over_lcm.build_over_lcm`` on the "iiwa" scenario: the hardware
  sim (``make_hardware_sim``: the station, command subscriber + check + receiver, status sender + publisher), the
  robot's LCM interface (``make_station(scenario, hardware=True)``: status subscriber + check + receiver, command
  sender + publisher) and the same controller with a status hold (watchdog + hold reference), one
  ``LcmInterfaceSystem``; the impedance law, the switcher and the DMP's restart check once per 5 ms status period.
* ``direct grasp`` / ``lcm grasp``: the same on the ``grasp_station`` scenario (SAP contact, gripper, object; the
  controller with the grasp sequence, over LCM with the WSG messages).

For each: process CPU microseconds per simulated millisecond (per 1 ms control step; the best of ``--repeats``
runs of ``--seconds``), the simulator steps taken per simulated second (LCM adds a zero-length step whenever a
message arrives) and the difference to the direct row: the LCM boundary per control step.

Then the status period sweep: the cross-side push (30 N across for 0.5 s) over LCM at 1, 2, 5, 10 ms
status periods: the stiffness switches, the primitive switches and the final error to the left goal.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import environment_info, markdown_table, print_header, write_json



def _scene():
    from pydrake.multibody.plant import MultibodyPlant

    from drake_dmp import robots
    from drake_dmp.kinematics import SerialChainKinematics

    nominal = np.array(robots.IIWA_NOMINAL_POSITIONS)
    goals = [nominal + [-0.4, 0, 0, 0, 0, 0, 0], nominal + [0.4, 0, 0, 0, 0, 0, 0]]
    q_start = nominal + [-0.1, 0, 0, 0, 0, 0, 0]
    plant = MultibodyPlant(0.0)
    robots.add_iiwa(plant)
    plant.Finalize()
    kin = SerialChainKinematics(plant, frame_name=robots.IIWA_GRASP_FRAME)
    mpgs = robots.iiwa_two_side_mpgs(kin, goals=goals)
    args = dict(mpgs=mpgs, p_WO=np.array([0.74, 0.0, 0.42]), initial_query=kin.fk(q_start), q_start=q_start)
    return args, goals


def _push():
    from drake_dmp.systems import PushConfig

    return PushConfig(body_name="iiwa_link_7", t_start=0.3, duration=0.5, force_W=[0.0, 30.0, 0.0],
                      p_BoBq_B=[0.0, 0.0, 0.08], ramp=0.05)


def build(kind: str, args: dict, *, pushes=(), config=None, log_period=0.01):
    """(simulator, loggers: name -> LogVectorOutput sink of ``state``, ``mode``, ``primitive``) of ``kind``:
    direct / lcm / direct grasp / lcm grasp."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from drake_dmp import robots
    from drake_dmp.controller import DmpControllerConfig
    from drake_dmp.station import gripper_open_width, load_scenario, prime_hardware_sim, seed_station_noise, \
        set_arm_positions
    from drake_dmp.station_loop import add_station_loop
    from drake_dmp.systems import make_simulator
    from drake_dmp.systems.grasp_sequence import GraspSequenceConfig

    grasp = kind.endswith("grasp")
    scenario = load_scenario("grasp_station" if grasp else "iiwa")
    controller_config = DmpControllerConfig(
        frame_name=robots.IIWA_GRASP_FRAME, p_WO=[float(v) for v in args["p_WO"]],
        initial_query=[float(v) for v in args["initial_query"]], q_start=[float(v) for v in args["q_start"]],
        grasp=GraspSequenceConfig(open_command=gripper_open_width(scenario), closed_command=0.0) if grasp else None)
    builder, lcm = DiagramBuilder(), None if kind.startswith("direct") else DrakeLcm("memq://")
    loop = add_station_loop(builder, scenario=scenario, controller_config=controller_config, mpgs=args["mpgs"],
                            pushes=pushes, lcm=lcm, lcm_config=None if lcm is None else config)
    station, controller = loop.station, loop.controller
    sinks = {"state": LogVectorOutput(station.GetOutputPort("iiwa.state"), builder, log_period)}
    for name in ("mode", "primitive"):
        sinks[name] = LogVectorOutput(controller.GetOutputPort(name), builder, log_period)
    simulator = make_simulator(builder.Build())
    context = simulator.get_mutable_context()
    set_arm_positions(station, context, q=args["q_start"])
    seed_station_noise(station, context, seed=scenario.arm.torque_noise.seed)
    if lcm is not None:
        prime_hardware_sim(station, context, lcm=lcm)
    return simulator, sinks


def cost(kind: str, args: dict, *, seconds: float, repeats: int) -> dict:
    best, steps = np.inf, 0
    for _ in range(repeats):
        simulator, _ = build(kind, args)
        simulator.Initialize()
        start = time.process_time()
        simulator.AdvanceTo(seconds)
        cpu = time.process_time() - start
        if cpu < best:
            best, steps = cpu, simulator.get_num_steps_taken()
    return {"loop": kind, "cpu_us_per_ms": 1e3 * best / seconds, "steps_per_s": steps / seconds}


def period_sweep(args: dict, goals, periods=(0.001, 0.002, 0.005, 0.01), t_final: float = 3.0) -> list:
    from drake_dmp.analysis import switch_times
    from drake_dmp.systems.builders.lcm import IiwaLcmConfig

    rows = []
    for period in periods:
        config = IiwaLcmConfig(status_period=period, command_offset=min(0.001, 0.5 * period) if period > 0.001
                               else 0.0)
        simulator, sinks = build("lcm", args, pushes=[_push()], config=config, log_period=0.001)
        simulator.AdvanceTo(t_final)
        logs = {name: sink.FindLog(simulator.get_context()) for name, sink in sinks.items()}
        mode = switch_times(logs["mode"].sample_times(), logs["mode"].data()[0])
        primitive = switch_times(logs["primitive"].sample_times(), logs["primitive"].data()[0])
        x = logs["state"].data()[:7, -1]
        rows.append({"status_period_ms": 1e3 * period, "stiffness_switches": len(mode),
                     "t_low_s": mode[0][0] if mode else float("nan"),
                     "primitive_switches": len(primitive), "final_error_left_mrad": 1e3 * np.abs(x - goals[1]).max()})
    return rows


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-grasp", action="store_true", help="skip the grasp-station rows")
    parser.add_argument("--no-periods", action="store_true", help="skip the status period sweep")
    parser.add_argument("--out", default="bench/results/lcm.json")
    a = parser.parse_args(argv)
    print_header("LCM boundary", environment_info())
    args, goals = _scene()
    kinds = ["direct", "lcm"] + ([] if a.no_grasp else ["direct grasp", "lcm grasp"])
    rows = [cost(kind, args, seconds=a.seconds, repeats=a.repeats) for kind in kinds]
    for row in rows:
        base = next(r for r in rows if r["loop"] == ("direct grasp" if row["loop"].endswith("grasp") else "direct"))
        row["lcm_boundary_us_per_ms"] = row["cpu_us_per_ms"] - base["cpu_us_per_ms"]
    print(markdown_table(["loop", "CPU us per 1 ms step", "simulator steps per s", "LCM boundary us per step"],
                         [[r["loop"], f"{r['cpu_us_per_ms']:.0f}", f"{r['steps_per_s']:.0f}",
                           f"{r['lcm_boundary_us_per_ms']:+.0f}"] for r in rows]))
    sweep = [] if a.no_periods else period_sweep(args, goals)
    if sweep:
        print()
        print(markdown_table(["status period ms", "stiffness switches", "first LOW s", "primitive switches",
                              "final error to the left goal mrad"],
                             [[f"{r['status_period_ms']:g}", r["stiffness_switches"], f"{r['t_low_s']:.3f}",
                               r["primitive_switches"], f"{r['final_error_left_mrad']:.2f}"] for r in sweep]))
    result = {"cost": rows, "periods": sweep, "seconds": a.seconds, "repeats": a.repeats}
    write_json(a.out, result)
    return result


if __name__ == "__main__":
    main()
