"""Cost of one 1 ms step of the grasp station (``drake_dmp.station.make_station``), alone.

The station of the ``grasp_station`` scenario (simulation plant with arm + gripper + pedestal + free object, SAP
point contact, the iiwa driver with its gravity compensation and the observer on the arm's control model, the WSG
gripper controller, the outcome monitor) holds the arm still over the standing object: the joint impedance law
(``CppImpedanceController(gravity_by_driver=True)``, the iiwa's constant HIGH gains) on ``iiwa.feedforward_torque``,
the gripper open. The base is the shipped scenario without its torque noise; each variant is one edit of the
scenario (``plant_config.contact_model``, ``arm.torque_noise``, ``gripper.coupler``, ``grasp.outcome.period``) or of
the initial state. Simulated with ``make_simulator`` (explicit Euler at 1 ms, as the closed loops). CPU time
(``time.process_time``) of ``AdvanceTo`` over ``--seconds`` simulated seconds,
after 0.05 s of warm-up, median of ``--repeats`` rounds run interleaved (the variants see the same
machine load). Prints a markdown table: us per step and real-time factor per CPU second.

Rows of the old station builder that have no scenario edit are gone: the Python impedance controller (the law is
the caller's, outside the station; ``VariableImpedanceController`` has no driver-side gravity compensation) and the
8 rim spheres (the object's 4 rim spheres are in its model file, ``grasp_cylinder.sdf``, now).

The plant rows are the floor of every diagram built on the station: with the object resting on the table (or
the open fingers at their joint limits) SAP builds and solves a constrained problem at every step, and the
controllers, the monitor and any Python loop come on top of that.

    python bench/bench_station.py [--seconds 1.0] [--repeats 3]
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np
from _common import environment_info, loadavg, markdown_table, print_header, station_holding

from pydrake.math import RigidTransform
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dmp import robots
from drake_dmp.station import grasp_object, load_scenario, set_arm_positions
from drake_dmp.systems.simulation import make_simulator


def base_scenario():
    """The shipped grasp station without torque noise."""
    scenario = load_scenario("grasp_station")
    scenario.arm.torque_noise.std = 0.0
    return scenario


def station_simulator(scenario, *, object_in_air=False, loggers=False):
    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    diagram, station = station_holding(scenario, q0, log_period=0.01 if loggers else None)
    simulator = make_simulator(diagram)  # explicit Euler at 1 ms, as the closed loops
    context = simulator.get_mutable_context()
    set_arm_positions(station, context, q=q0)
    if object_in_air:  # 5 m up: it falls for 1 s without touching anything
        plant = station.GetSubsystemByName("plant")
        (body,) = [plant.get_body(i) for i in plant.GetBodyIndices(plant.GetModelInstanceByName(scenario.grasp.object))]
        plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), body,
                              RigidTransform(grasp_object(scenario).p_WO + [0, 0, 5]))
    return simulator


def arm_only_simulator(scenario):
    """The iiwa alone in a SAP plant (no gripper, no scene), under the same law and gains (gravity in the law)."""
    from drake_dmp.systems.builders import add_arm_with_impedance_control

    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="iiwa", time_step=scenario.plant_config.time_step)
    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    for name, value in (("q_desired", q0), ("v_desired", np.zeros(7))):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), arm.controller.GetInputPort(name))
    simulator = make_simulator(builder.Build())
    arm.plant.SetPositions(arm.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), q0)
    return simulator


def plant_only_simulator(scenario, *, parts=("gripper", "coupler", "table", "object")):
    """The scenario's simulation plant with its actuation fixed to gravity compensation (no controller
    systems): what SAP contact alone costs. ``parts`` leaves pieces out (their directives): without the gripper it
    is the iiwa alone (no constraint: SAP only computes the free motion); the gripper alone already makes SAP
    solve at every step (its open fingers rest at their joint limits, which are SAP constraints)."""
    names = {"gripper": scenario.gripper.model_instance, "table": scenario.grasp.table,
             "object": scenario.grasp.object}
    left_out = {name for part, name in names.items() if part not in parts}

    def kept(directive):
        if directive.add_model is not None:
            return directive.add_model.name not in left_out
        if directive.add_weld is not None:
            return directive.add_weld.child.split("::")[0] not in left_out
        return True

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    robots.add_package_paths(parser)
    ProcessModelDirectives(ModelDirectives(directives=[d for d in scenario.directives if kept(d)]), plant, parser)
    arm = plant.GetModelInstanceByName(scenario.arm.model_instance)
    gripper = plant.GetModelInstanceByName(names["gripper"]) if "gripper" in parts else None
    if gripper is not None and "coupler" in parts:
        left, right = (plant.GetJointByName(n, gripper) for n in robots.IIWA_FINGER_JOINTS)
        plant.AddCouplerConstraint(joint0=left, joint1=right, gear_ratio=-1.0, offset=0.0)
    plant.Finalize()
    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    plant.SetDefaultPositions(arm, q0)
    context = plant.CreateDefaultContext()
    tau = -plant.CalcGravityGeneralizedForces(context)
    u = np.array([tau[plant.GetJointByName(j, arm).velocity_start()] for j in robots.IIWA_JOINTS])
    for instance, value in ((arm, u), (gripper, np.zeros(2))):
        if instance is None:
            continue
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), plant.get_actuation_input_port(instance))
    return make_simulator(builder.Build())


def cpu_per_step(make, seconds, time_step):
    simulator = make()
    simulator.Initialize()
    simulator.AdvanceTo(0.05)
    t0 = time.process_time()
    simulator.AdvanceTo(0.05 + seconds)
    return (time.process_time() - t0) / (seconds / time_step)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print_header("Grasp station: CPU per 1 ms step", environment_info(), {"load average at start": loadavg(),
                 "simulated seconds per sample": args.seconds, "rounds (median)": args.repeats})
    base = base_scenario()

    def variant(edit):
        scenario = copy.deepcopy(base)
        edit(scenario)
        return scenario

    def contact(model):
        return lambda s: setattr(s.plant_config, "contact_model", model)

    cases = {
        "station (default: point contact, coupler, driver + observer, C++ law, monitor 10 ms)":
            lambda: station_simulator(base),
        "  + loggers of the sim-only outputs at 10 ms": lambda: station_simulator(base, loggers=True),
        "  object in the air (no contact)": lambda: station_simulator(base, object_in_air=True),
        "  object in the air, no coupler (left: the open fingers' joint limits)":
            lambda: station_simulator(variant(lambda s: setattr(s.gripper, "coupler", False)), object_in_air=True),
        "  monitor every 1 ms": lambda: station_simulator(variant(lambda s: setattr(s.grasp.outcome, "period", 0.001))),
        "  torque noise (RandomSource + gain + adder)":
            lambda: station_simulator(variant(lambda s: setattr(s.arm.torque_noise, "std", 0.5))),
        "  hydroelastic_with_fallback": lambda: station_simulator(variant(contact("hydroelastic_with_fallback"))),
        "simulation plant alone (constant gravity-compensation actuation)": lambda: plant_only_simulator(base),
        "  plant: iiwa + gripper only (no table, no object, no coupler; fingers at their limits)":
            lambda: plant_only_simulator(base, parts=("gripper",)),
        "  plant: iiwa only (no constraint at all: SAP does not solve)":
            lambda: plant_only_simulator(base, parts=()),
        "iiwa alone (add_arm_with_impedance_control, no contact)": lambda: arm_only_simulator(base),
    }
    time_step = base.plant_config.time_step
    samples = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, make in cases.items():
            samples[name].append(cpu_per_step(make, args.seconds, time_step))
    rows = []
    for name, values in samples.items():
        us = 1e6 * float(np.median(values))
        rows.append([name, f"{us:.0f}", f"{1e6 * time_step / us:.2f}"])
    print(markdown_table(["variant", "us per 1 ms step (CPU)", "x real time per CPU s"], rows))


if __name__ == "__main__":
    main()
