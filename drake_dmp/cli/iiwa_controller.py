"""The Sec. 3.3 controller alone, over Drake's iiwa LCM interface: against a real iiwa (the iiwa driver of
drake-iiwa-driver) or a simulated station in another process (docs/LCM.md).

    drake-dmp iiwa-controller --lcm-url URL --model DIR [--duration 10] [--variant generalized]
        [--status-period 0.005] [--wait 10] [--realtime-rate 1] [--out DIR]
    drake-dmp iiwa-controller --train-model DIR [--config FILE]      # once: train and save the model
    drake-dmp iiwa-controller --lcm-url URL --model DIR --half station [--family cross_side --index 0]

The controller waits (``--wait`` s) for the first ``lcmt_iiwa_status`` on IIWA_STATUS, starts the movement from the
measured configuration (the query: the grasp point there), and then sends ``lcmt_iiwa_command`` (position and
torque: the switched impedance law; the robot compensates gravity) and ``lcmt_schunk_wsg_command`` once per status
period, at ``--realtime-rate`` (1: wall-clock time; a robot needs it). When status messages stop for more than 3
periods it holds the last measured position (logged). It stops after ``--duration`` s or on Ctrl-C, sending a last
command: the measured position with zero torque. Logs and a summary go to ``--out``.

``--train-model DIR`` trains the two MPGs of the Sec. 3.3 scene (the config of ``drake-dmp iiwa-switching``,
about 40 s) and saves them with the scene's numbers (``model.json``: object position, query boxes and period, the
selector's hysteresis, the grasp sequence). ``--half station`` runs the simulated grasp station instead (it
publishes IIWA_STATUS / SCHUNK_WSG_STATUS and applies the commands, starting at the start of the campaign run
``--family`` / ``--index`` with its push), for a controller in another process.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import time
from pathlib import Path

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp import robots
from drake_dmp.analysis import switch_times
from drake_dmp.cli._common import progress
from drake_dmp.controller import DmpControllerConfig, StatusHoldConfig, connect_by_name, make_dmp_controller
from drake_dmp.experiments import iiwa_switching
from drake_dmp.experiments.iiwa_switching.campaign import sample_run
from drake_dmp.experiments.iiwa_switching.training import Model
from drake_dmp.grasp_outcome import classify_grasp
from drake_dmp.kinematics import SerialChainKinematics
from drake_dmp.mpg import MPG
from drake_dmp.station import load_scenario, make_hardware_sim, make_station, seed_station_noise, set_arm_positions
from drake_dmp.systems.builders import make_simulator
from drake_dmp.systems.builders.lcm import IiwaLcmConfig
from drake_dmp.systems.control import StiffnessSwitcherConfig
from drake_dmp.systems.gains import default_iiwa_switcher_config
from drake_dmp.systems.grasp_sequence import GraspSequenceConfig
from drake_dmp.systems.sources import PerturbationSource

VARIANTS = ("generalized", "single_restart", "single_continue", "goal_only")
MODEL_FILES = ("mpg_right.npz", "mpg_left.npz", "model.json")


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The command line of ``drake-dmp iiwa-controller``."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lcm-url", default=None, metavar="URL",
                        help="the LCM of the robot's driver or the station (e.g. udpm://239.255.76.67:7667?ttl=0)")
    parser.add_argument("--model", type=Path, default=None, metavar="DIR",
                        help=f"the trained model ({', '.join(MODEL_FILES)}; made by --train-model)")
    parser.add_argument("--train-model", type=Path, default=None, metavar="DIR",
                        help="train the Sec. 3.3 model (about 40 s) and save it in DIR, then exit")
    parser.add_argument("--config", type=Path, default=None, help="the 3.3 YAML config for --train-model")
    parser.add_argument("--half", choices=("controller", "station"), default="controller",
                        help="which half to run (default: the controller)")
    parser.add_argument("--variant", choices=VARIANTS, default="generalized")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds to run (default 10)")
    parser.add_argument("--status-period", type=float, default=0.005,
                        help="s between status messages (the driver's FRI period: 0.005; 0.001 for "
                             "DrakeFRITorqueOnlyDriver's 1 ms)")
    parser.add_argument("--wait", type=float, default=10.0, help="s to wait for the first status (default 10)")
    parser.add_argument("--realtime-rate", type=float, default=1.0,
                        help="simulated seconds per wall-clock second (1 against a robot; 0: as fast as possible)")
    parser.add_argument("--family", default="cross_side", help="--half station: the campaign family of the run")
    parser.add_argument("--index", type=int, default=0, help="--half station: the run's index in its family")
    parser.add_argument("--out", type=Path, default=None, help="where to write logs.npz and summary.json")
    return parser


def train_and_save(directory: Path, *, config_path: Path | None = None) -> Path:
    """Trains the Sec. 3.3 model (``iiwa_switching.train``) and saves the two MPGs and ``model.json``."""
    config = iiwa_switching.load_config(config_path)
    training = iiwa_switching.train(config, progress=progress)
    directory.mkdir(parents=True, exist_ok=True)
    for mpg, name in zip(training.model.mpgs, MODEL_FILES[:2]):
        mpg.save(directory / name)
    c = training.scene.config
    meta = {"p_WO": [float(v) for v in training.scene.p_WO],
            "query_bounds": [[[float(v) for v in bound] for bound in side] for side in training.model.query_bounds],
            "query_period": float(c.query_period), "hysteresis": float(c.selector_hysteresis),
            "grasp_sequence": dataclasses.asdict(c.grasp), "switcher": dataclasses.asdict(c.switcher),
            "scenario": str(c.scenario), "config": str(config_path or "built-in")}
    (directory / MODEL_FILES[2]).write_text(json.dumps(meta, indent=1))
    return directory


def load_model(directory: Path):
    """(mpgs, meta) of a model saved by :func:`train_and_save`."""
    missing = [name for name in MODEL_FILES if not (directory / name).is_file()]
    if missing:
        raise FileNotFoundError(f"--model {directory}: missing {missing} (make it with --train-model {directory})")
    meta = json.loads((directory / MODEL_FILES[2]).read_text())
    return [MPG.load(directory / name) for name in MODEL_FILES[:2]], meta


def wait_for_status(lcm, *, channel: str, timeout: float, num_joints: int = 7):
    """The first ``lcmt_iiwa_status`` on ``channel`` within ``timeout`` s of wall-clock time (its joint count
    checked), or None."""
    received = []
    subscription = lcm.Subscribe(channel=channel, handler=lambda data: received.append(lcmt_iiwa_status.decode(data)))
    deadline = time.monotonic() + timeout
    while not received and time.monotonic() < deadline:
        lcm.HandleSubscriptions(10)
    del subscription
    if not received:
        return None
    status = received[0]
    if status.num_joints != num_joints:
        raise ValueError(f"the first {channel} message has num_joints = {status.num_joints}, expected {num_joints}")
    return status


def _send_final_command(lcm, config, q) -> None:
    """The last command: the measured position, zero torque (the robot's gravity compensation only)."""
    command = lcmt_iiwa_command()
    command.utime = int(time.time() * 1e6)
    command.num_joints, command.joint_position = len(q), [float(v) for v in q]
    command.num_torques, command.joint_torque = len(q), [0.0] * len(q)
    lcm.Publish(channel=config.command_channel, buffer=command.encode())


def run_controller(args, *, lcm, mpgs, meta) -> dict:
    """The controller alone on ``lcm``: the station's LCM interface (``make_station(scenario, hardware=True)``) and
    :func:`drake_dmp.controller.make_dmp_controller` on the nominal iiwa model, connected by port names; returns
    the summary."""
    period = args.status_period
    config = IiwaLcmConfig(status_period=period, command_offset=min(0.001, 0.5 * period), wait_for_status=args.wait)
    status = wait_for_status(lcm, channel=config.status_channel, timeout=args.wait)
    if status is None:
        raise SystemExit(f"iiwa_controller: no lcmt_iiwa_status on {config.status_channel} at {args.lcm_url} within "
                         f"{args.wait} s: is the driver (kuka_driver --lcm_url ...) or the station running?")
    q_start = np.asarray(status.joint_position_measured, dtype=float)
    control_plant = robots.make_iiwa_control_plant(time_step=period)  # the nominal model: the real arm's
    p_start = SerialChainKinematics(control_plant, frame_name=robots.IIWA_GRASP_FRAME).fk(q_start)
    switcher = StiffnessSwitcherConfig(**meta["switcher"]) if "switcher" in meta else default_iiwa_switcher_config()
    controller_config = DmpControllerConfig(
        frame_name=robots.IIWA_GRASP_FRAME, variant=args.variant, p_WO=list(meta["p_WO"]),
        hysteresis=meta["hysteresis"], query_period=meta["query_period"], initial_query=p_start.tolist(),
        q_start=q_start.tolist(), switcher=dataclasses.replace(switcher, period=period),
        grasp=GraspSequenceConfig(**meta["grasp_sequence"]),
        status_hold=StatusHoldConfig(period=period, timeout_periods=config.timeout_periods,
                                     recovery_periods=config.recovery_periods))
    builder = DiagramBuilder()
    interface = builder.AddNamedSystem("station_interface", make_station(
        load_scenario(meta.get("scenario", "grasp_station")), hardware=True, lcm=lcm, lcm_config=config))
    controller = builder.AddNamedSystem("controller", make_dmp_controller(
        controller_config, mpgs=mpgs, control_plant=control_plant,
        query_bounds=[np.asarray(b, dtype=float) for b in meta["query_bounds"]]))
    connect_by_name(builder, controller, interface)
    logged = {name: LogVectorOutput(controller.GetOutputPort(name), builder, period)
              for name in ("mode", "hold", "stale", "q_desired", "stiffness", "primitive", "phase", "stage",
                           "iiwa.feedforward_torque", "wsg.position")}
    logged["state"] = LogVectorOutput(interface.GetOutputPort("iiwa.state_estimated"), builder, period)
    logged["tau_external"] = LogVectorOutput(interface.GetOutputPort("iiwa.torque_external"), builder, period)
    simulator = make_simulator(builder.Build())
    simulator.set_target_realtime_rate(args.realtime_rate)
    context = simulator.get_mutable_context()
    print(f"iiwa_controller: first status at q = {np.round(q_start, 3).tolist()} (grasp point "
          f"{np.round(p_start, 3).tolist()} m); running {args.duration} s at realtime rate {args.realtime_rate}",
          flush=True)
    start, interrupted = time.perf_counter(), False
    stopped = SystemExit(f"iiwa_controller: the status stopped after the first message ({args.wait} s without "
                         "another): nothing was commanded")
    try:
        simulator.Initialize()  # waits (--wait s) for the next status; Drake raises on the timeout
    except RuntimeError as error:
        if "Timed out" not in str(error):
            raise
        raise stopped from error
    if interface.GetOutputPort("iiwa.status_received").Eval(interface.GetMyContextFromRoot(context))[0] < 0.5:
        raise stopped
    try:
        simulator.AdvanceTo(args.duration)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        _send_final_command(lcm, config, interface.GetOutputPort("iiwa.position_measured").Eval(
            interface.GetMyContextFromRoot(context)))
    logs = {name: sink.FindLog(context) for name, sink in logged.items()}
    mode, hold = logs["mode"], logs["hold"]
    summary = {"lcm_url": args.lcm_url, "variant": args.variant, "t_end": float(context.get_time()),
               "wall_s": time.perf_counter() - start, "interrupted": interrupted, "q_start": q_start.tolist(),
               "mode_switches": [[t, a, b] for t, a, b in switch_times(mode.sample_times(), mode.data()[0])],
               "holds": [[t, a, b] for t, a, b in switch_times(hold.sample_times(), hold.data()[0])]}
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        np.savez(args.out / "logs.npz", **{f"{name}_t": log.sample_times() for name, log in logs.items()},
                 **{name: log.data() for name, log in logs.items()})
        (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(f"iiwa_controller: {summary['t_end']:.2f} s; stiffness switches {summary['mode_switches']}; holds "
          f"{summary['holds']}", flush=True)
    return summary


def run_station(args, *, lcm, mpgs, meta) -> dict:
    """The simulated grasp station alone on ``lcm`` (:func:`drake_dmp.station.make_hardware_sim`), starting at the
    start of campaign run --family / --index with its push."""
    config = iiwa_switching.load_config(args.config)
    scene = iiwa_switching.Scene(config)
    model = Model(mpgs=mpgs, query_bounds=[np.asarray(b, dtype=float) for b in meta["query_bounds"]], demo_paths=[])
    run = sample_run(scene, model, args.family, args.index, switcher=config.switcher)
    builder = DiagramBuilder()
    sim = builder.AddNamedSystem("hardware_sim", make_hardware_sim(
        scene.scenario, lcm=lcm, lcm_config=IiwaLcmConfig(status_period=args.status_period)))
    source = builder.AddNamedSystem("perturbation_source", PerturbationSource(
        plant=sim.GetSubsystemByName("station").GetSubsystemByName("plant"), pushes=list(run.pushes)))
    builder.Connect(source.GetOutputPort("spatial_forces"), sim.GetInputPort("applied_spatial_force"))
    if source.HasInputPort("body_poses"):
        builder.Connect(sim.GetOutputPort("body_poses"), source.GetInputPort("body_poses"))
    simulator = make_simulator(builder.Build())
    simulator.set_target_realtime_rate(args.realtime_rate)
    context = simulator.get_mutable_context()
    set_arm_positions(sim, context, q=run.q_start)
    seed_station_noise(sim, context, seed=scene.scenario.arm.torque_noise.seed)
    print(f"iiwa_controller --half station: {args.family} {args.index}, {len(run.pushes)} push(es); "
          f"{args.duration} s", flush=True)
    simulator.AdvanceTo(args.duration)
    outcome = sim.GetOutputPort("outcome").Eval(sim.GetMyContextFromRoot(context))
    cause = classify_grasp(outcome, config=scene.scenario.grasp.outcome)
    print(f"iiwa_controller --half station: outcome {cause}", flush=True)
    return {"cause": cause}


def main(argv=None, *, lcm=None, prog: str | None = None) -> dict:
    """Command line entry point. ``lcm``: an LCM to use instead of ``DrakeLcm(--lcm-url)`` (tests: one memq://
    shared with the caller)."""
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    if args.train_model is not None:
        if args.config is not None and not args.config.is_file():
            parser.error(f"--config {args.config}: no such file")
        train_and_save(args.train_model, config_path=args.config)
        return {"model": str(args.train_model)}
    if not args.lcm_url:
        parser.error("give --lcm-url URL (or --train-model DIR)")
    if args.model is None:
        parser.error("give --model DIR (make one with --train-model DIR)")
    for name in ("duration", "status_period"):
        if not getattr(args, name) > 0:
            parser.error(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    if not (args.wait >= 0 and args.realtime_rate >= 0):
        parser.error("--wait and --realtime-rate must be >= 0")
    try:
        mpgs, meta = load_model(args.model)
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    if lcm is None:
        lcm = DrakeLcm(args.lcm_url)
    if args.half == "station":
        return run_station(args, lcm=lcm, mpgs=mpgs, meta=meta)
    return run_controller(args, lcm=lcm, mpgs=mpgs, meta=meta)


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    main()
