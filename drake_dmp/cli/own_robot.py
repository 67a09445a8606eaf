"""Your own robot, end to end: load an arm from a URDF/SDF file, fit an MPG from a database of
demonstrations, and run the generalized movement under the impedance controller with the
stiffness switcher, pushed once, with logs, a Meshcat replay and a picture of the diagram.

    drake-dmp own-robot                    # the example arm and database (~10 s)
    drake-dmp own-robot --arm my_arm.urdf --frame tool --database my_demos.npz \\
        --query 0.3 -0.1 0.4 --push 0
    drake-dmp own-robot --make-database --database demos.npz   # rebuild the example database (~5 s)

The database (``drake_dmp.TrajectoryDatabase`` npz) holds joint-space demonstrations whose
query is the position of the tool frame at the end (m, world frame); ``--query`` asks for a new
one. Defaults: the example arm ``package://drake_dmp/arm3/arm3.urdf`` (a 3-joint yaw-pitch-pitch arm
standing in for yours) and its database ``arm3_demos.npz`` (27 reaches made by ``--make-database``),
both shipped in the package. Gains:
the documented rule of ``drake_dmp.systems.user_arm_gains`` (4 Hz per joint at the
demonstrations' start posture, capped by the effort limits); LOW stiffness is 10 % of it. Writes into ``--out``:

    summary.json            the query, the goal error of the tool, tracking error, switch times
    signals_<name>.npz      every logged signal with named entries (drake_dmp.analysis.NamedSignals)
    meshcat_replay.html     the replay (where a local Meshcat can start)
    diagram.dot / .svg      the diagram (the SVG needs Graphviz's `dot`)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

import drake_dmp as dd
from drake_dmp import resources, robots
from drake_dmp.analysis import switch_times, tracking_error
from drake_dmp.cli._common import check_out_dir
from drake_dmp.grids import lattice
from drake_dmp.kinematics import SerialChainKinematics, solve_position_ik
from drake_dmp.report import atomic_write_text
from drake_dmp.systems import (ClosedLoopHandles, PushConfig, StiffnessSwitcherConfig, add_arm_with_impedance_control,
                               add_dmp_chain, add_interaction_control, add_loggers, add_meshcat_replay,
                               add_perturbation_source, advance_until, make_simulator, save_diagram_graph,
                               user_arm_gains)

DEFAULT_ARM = resources.models_dir() / "arm3" / "arm3.urdf"
DEFAULT_DATABASE = resources.data_path("arm3_demos.npz")
#: The example arm's demonstrations: from START to tool targets on a 3 x 3 x 3 grid (fewer are too few for the
#: arm's nonlinearity: docs/OWN_ROBOT.md).
START = np.array([0.0, 0.3, 0.6])
TARGETS_LO, TARGETS_HI = np.array([0.28, -0.15, 0.32]), np.array([0.42, 0.15, 0.48])
TARGETS_SHAPE = (3, 3, 3)
PUSH_START = 0.4


def make_database(*, arm: Path, frame: str, path: Path) -> Path:
    """The example database: minimum-jerk joint-space reaches from :data:`START` to the IK
    solutions of the 27 tool targets of :data:`TARGETS_SHAPE` (query = the target, m)."""
    plant = MultibodyPlant(0.0)
    robots.add_arm_from_file(plant, arm)
    plant.Finalize()
    kin = SerialChainKinematics(plant, frame_name=frame)
    examples = []
    for i, target in enumerate(lattice(TARGETS_LO, TARGETS_HI, TARGETS_SHAPE)):
        goal = solve_position_ik(target, fk=kin.fk, jacobian=kin.jacobian, theta_init=START,
                                 limits=kin.limits, index_offset=i)
        duration = 1.0 + 0.5 * float(np.linalg.norm(goal - START))
        t = np.linspace(0.0, duration, int(round(duration * 100)) + 1)  # 100 Hz keeps the file small
        y, yd, ydd = dd.minimum_jerk(START, goal, duration=duration, t=t)
        examples.append(dd.Example(query=target, t=t, y=y, yd=yd, ydd=ydd))
    return dd.TrajectoryDatabase(examples).save(path)


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The command line of ``drake-dmp own-robot``."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arm", type=Path, default=DEFAULT_ARM, help="URDF or SDF of your arm (fixed base, "
                        "fully actuated)")
    parser.add_argument("--frame", default="tool", help="the frame whose position the queries are (default tool)")
    parser.add_argument("--database", type=Path, default=None,
                        help="TrajectoryDatabase npz (default: the example arm's, shipped in the package)")
    parser.add_argument("--query", type=float, nargs="+", default=[0.35, 0.05, 0.42],
                        help="the new query (default 0.35 0.05 0.42, between the demonstrations)")
    parser.add_argument("--n-basis", type=int, default=15, help="basis functions per DOF (default 15)")
    parser.add_argument("--push", type=float, default=30.0,
                        help="a sideways push on the tool's body at 0.4-0.7 s, N (0: none; default 30)")
    parser.add_argument("--out", type=Path, default=Path("results/own_robot"), help="results directory")
    parser.add_argument("--no-meshcat", action="store_true", help="no Meshcat replay")
    parser.add_argument("--make-database", action="store_true",
                        help="write the example database to --database (required) from --arm and exit")
    return parser


def main(argv=None, *, prog: str | None = None) -> dict:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    if not args.arm.is_file():
        parser.error(f"--arm {args.arm}: no such file")
    if args.make_database:
        if args.database is None:
            parser.error("--make-database needs --database PATH (the file to write)")
        path = make_database(arm=args.arm, frame=args.frame, path=args.database)
        print(f"database: {path}")
        return {"database": str(path)}
    if args.database is None:
        args.database = DEFAULT_DATABASE
    if not args.database.is_file():
        parser.error(f"--database {args.database}: no such file (make one with --make-database)")
    out = check_out_dir(parser, args.out)
    if not np.all(np.isfinite(args.query)):
        parser.error(f"--query must be finite numbers, got {args.query}")
    if args.n_basis < 2:
        parser.error(f"--n-basis must be >= 2, got {args.n_basis}")

    db = dd.TrajectoryDatabase.load(args.database)
    if len(args.query) != db.query_dim:
        parser.error(f"--query has {len(args.query)} numbers; the database's queries have {db.query_dim}")
    query = np.asarray(args.query)
    mpg = dd.MPG.fit(db, n_basis=args.n_basis)

    builder = DiagramBuilder()
    try:
        arm = add_arm_with_impedance_control(builder, robot=args.arm, constant_gains=False)
    except ValueError as err:
        parser.error(f"--arm {args.arm}: {err}")
    if mpg.dof != arm.num_joints:
        parser.error(f"the database has {mpg.dof} DOF, the arm {arm.num_joints} joints")
    if not arm.plant.HasFrameNamed(args.frame):
        parser.error(f"--frame: the arm has no frame {args.frame!r}")
    gains = user_arm_gains(arm.plant, q_nominal=db[0].y[0])  # the inertia where the reaches start
    switcher = StiffnessSwitcherConfig(stiffness_high=gains.stiffness, damping_high=gains.damping,
                                       stiffness_low=[0.1 * k for k in gains.stiffness],
                                       damping_low=[0.3 * d for d in gains.damping])
    interaction = add_interaction_control(builder, arm=arm, switcher_config=switcher, observer_gain=50.0)
    chain = add_dmp_chain(builder, arm=arm, mpg=mpg, query=query, restart_port=interaction.mode_port)
    frame = arm.plant.GetFrameByName(args.frame)
    if args.push:
        add_perturbation_source(builder, plant=arm.plant, pushes=[PushConfig(
            body_name=frame.body().name(), t_start=PUSH_START, duration=0.3, force_W=[0.0, args.push, 0.0],
            p_BoBq_B=list(frame.GetFixedPoseInBodyFrame().translation()), ramp=0.05)])
    handles = ClosedLoopHandles(arm=arm, chain=chain, interaction=interaction)
    handles.loggers.update(add_loggers(builder, handles))
    replay = None
    if not args.no_meshcat:
        try:
            replay = add_meshcat_replay(builder, scene_graph=arm.scene_graph)
        except RuntimeError as err:  # no local port for a Meshcat server
            print(f"no Meshcat replay: {err}")
    diagram = builder.Build()
    simulator = make_simulator(diagram)
    plan = mpg.query(query)  # the DMP the chain starts from (the query is constant)
    t_final = plan.tau + 1.0
    run = advance_until(simulator, t_final=t_final)
    context = simulator.get_context()

    out.mkdir(parents=True, exist_ok=True)
    signals = handles.named_signals(context)
    for name, named in signals.items():
        named.save(out / f"signals_{name}.npz")
    joints = signals["q_desired"].names
    error = tracking_error(signals["state"].select(joints), signals["q_desired"])
    # Tracking before the push, and the largest lag after the release: the DMP restarts from
    # where the push left the arm and accelerates back towards the goal (its spring), which the
    # arm follows with a lag. The loggers share the plant's time step.
    t, mode = signals["mode"].t, signals["mode"]["mode"]
    before = t < (PUSH_START if args.push else np.inf)
    lag = np.abs(signals["state"].select(joints).data - signals["q_desired"].data).max(axis=1)
    released = t[mode == 1].max() if np.any(mode == 1) else None
    kin = SerialChainKinematics(arm.plant, frame_name=args.frame)
    q_final = signals["state"].select(joints).data[-1]
    summary = {
        "arm": str(args.arm), "query_m": query.tolist(), "n_basis": args.n_basis, "examples": len(db),
        "simulated_s": run.t, "realtime_factor": run.t / run.wall_seconds,
        "tool_error_m": float(np.linalg.norm(kin.fk(q_final) - query)),
        "goal_error_rad": float(np.max(np.abs(q_final - plan.g))),
        "tracking_error_rad": error.as_dict(),
        "tracking_error_before_push_rad": float(lag[before].max()),
        "lag_after_release_rad": None if released is None else float(lag[t > released].max()),
        "switches": [{"t": t, "from": int(a), "to": int(b)} for t, a, b in switch_times(signals["mode"].t,
                                                                                         signals["mode"]["mode"])],
    }
    if replay is not None:
        replay.publish(context)
        summary["meshcat_bytes"] = replay.save_html(out / "meshcat_replay.html")
    _, _, message = save_diagram_graph(diagram, out / "diagram")
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    print(f"{args.arm.name}: {len(db)} demonstrations, N = {args.n_basis}; query {np.round(query, 3).tolist()} m")
    print(f"  tool ends {1e3 * summary['tool_error_m']:.2f} mm from the query; tracking error "
          f"{summary['tracking_error_before_push_rad']:.4f} rad before the push")
    if summary["lag_after_release_rad"] is not None:
        print(f"  after the release the restarted DMP leads the arm by up to {summary['lag_after_release_rad']:.3f} rad")
    for s in summary["switches"]:
        print(f"  t = {s['t']:.3f} s: stiffness {'HIGH -> LOW' if s['to'] == 1 else 'LOW -> HIGH'}")
    print(f"  {run.t:.2f} s simulated at {summary['realtime_factor']:.1f}x real time; {message}")
    print(f"results: {out}")
    return summary


if __name__ == "__main__":
    main()
