"""Cost of one 1 ms step of the grasp station (drake_dmp.systems.builders.station), alone.

The station (simulation plant with arm + gripper + table + free object, SAP point contact, the
impedance controller on the control plant, the WSG gripper controller, the outcome monitor) holds the
arm still over the standing object with constant gains and the gripper open; each variant changes
one thing. Simulated with ``make_simulator`` (explicit Euler at 1 ms, as the closed loops). CPU time
(``time.process_time``) of ``AdvanceTo`` over ``--seconds`` simulated seconds,
after 0.05 s of warm-up, median of ``--repeats`` rounds run interleaved (the variants see the same
machine load). Prints a markdown table: us per step and real-time factor per CPU second.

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
from _common import environment_info, loadavg, markdown_table, print_header

from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dmp import robots
from drake_dmp.systems.builders.station import GraspStationConfig, TorqueNoiseConfig, add_grasp_station
from drake_dmp.systems.simulation import make_simulator


def station_simulator(config, *, object_in_air=False, loggers=False):
    builder = DiagramBuilder()
    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    station = add_grasp_station(builder, config=config, q_start=q0)
    for name, value in (("q_desired", q0), ("v_desired", np.zeros(7))):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), station.arm.controller.GetInputPort(name))
    grip = builder.AddSystem(ConstantVectorSource([config.gripper.open_width]))
    builder.Connect(grip.get_output_port(), station.gripper_command_input)
    if loggers:
        from pydrake.systems.primitives import LogVectorOutput

        for port in station.extra_log_ports().values():
            LogVectorOutput(port, builder, 0.01)
    simulator = make_simulator(builder.Build())  # explicit Euler at 1 ms, as the closed loops
    if object_in_air:  # 5 m up: it falls for 1 s without touching anything
        station.set_object_pose(simulator.get_mutable_context(), RigidTransform(config.object_rest_position + [0, 0, 5]))
    station.seed_noise(simulator.get_mutable_context())
    return simulator


def arm_only_simulator(config):
    """The iiwa alone in a SAP plant (no gripper, no scene), under the same controller."""
    from drake_dmp.systems.builders import add_arm_with_impedance_control

    builder = DiagramBuilder()
    arm = add_arm_with_impedance_control(builder, robot="iiwa", time_step=config.time_step)
    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    for name, value in (("q_desired", q0), ("v_desired", np.zeros(7))):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), arm.controller.GetInputPort(name))
    simulator = make_simulator(builder.Build())
    arm.plant.SetPositions(arm.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), q0)
    return simulator


def plant_only_simulator(config, *, parts=("gripper", "coupler", "table", "object")):
    """The station's simulation plant with its actuation fixed to gravity compensation (no controller
    systems): what SAP contact alone costs. ``parts`` leaves pieces out: without the gripper it is the
    iiwa alone (no constraint: SAP only computes the free motion); the gripper alone already makes SAP
    solve at every step (its open fingers rest at their joint limits, which are SAP constraints)."""
    from drake_dmp.systems.builders import station as module

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=config.time_step, discrete_contact_approximation="sap",
                                                      contact_model=config.contact_model), builder)
    arm = robots.add_iiwa(plant, with_gripper=False)
    gripper = robots.add_iiwa_gripper(plant, arm_instance=arm) if "gripper" in parts else None
    if "table" in parts:
        module._add_table(plant, config)
    body = module._add_object(plant, config)[1] if "object" in parts else None
    if gripper is not None and "coupler" in parts:
        left, right = (plant.GetJointByName(n, gripper) for n in robots.IIWA_FINGER_JOINTS)
        plant.AddCouplerConstraint(joint0=left, joint1=right, gear_ratio=-1.0, offset=0.0)
    plant.Finalize()
    q0 = np.array(robots.IIWA_NOMINAL_POSITIONS)
    plant.SetDefaultPositions(arm, q0)
    if gripper is not None:
        plant.SetDefaultPositions(gripper, [-0.05, 0.05])
    if body is not None:
        plant.SetDefaultFloatingBaseBodyPose(body, RigidTransform(config.object_rest_position))
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, arm, q0)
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
    base = GraspStationConfig()

    def variant(**changes):
        config = copy.deepcopy(base)
        for path, value in changes.items():
            target = config
            *parents, leaf = path.split("__")
            for parent in parents:
                target = getattr(target, parent)
            setattr(target, leaf, value)
        return config

    cases = {
        "station (default: point contact, 4 rim spheres, coupler, C++ controller, monitor 10 ms)": lambda: station_simulator(base),
        "  + loggers of extra_log_ports() at 10 ms": lambda: station_simulator(base, loggers=True),
        "  object in the air (no contact)": lambda: station_simulator(base, object_in_air=True),
        "  object in the air, no coupler (left: the open fingers' joint limits)":
            lambda: station_simulator(variant(gripper__coupler=False), object_in_air=True),
        "  Python impedance controller (VariableImpedanceController)":
            lambda: station_simulator(variant(impedance_controller="python")),
        "  8 rim spheres": lambda: station_simulator(variant(object__rim_spheres=8)),
        "  monitor every 1 ms": lambda: station_simulator(variant(outcome__period=0.001)),
        "  torque noise (RandomSource + gain + adder)":
            lambda: station_simulator(variant(torque_noise=TorqueNoiseConfig(std=0.5))),
        "  hydroelastic_with_fallback": lambda: station_simulator(variant(contact_model="hydroelastic_with_fallback")),
        "simulation plant alone (constant gravity-compensation actuation)": lambda: plant_only_simulator(base),
        "  plant: iiwa + gripper only (no table, no object, no coupler; fingers at their limits)":
            lambda: plant_only_simulator(base, parts=("gripper",)),
        "  plant: iiwa only (no constraint at all: SAP does not solve)":
            lambda: plant_only_simulator(base, parts=()),
        "iiwa alone (add_arm_with_impedance_control, no contact)": lambda: arm_only_simulator(base),
    }
    samples = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, make in cases.items():
            samples[name].append(cpu_per_step(make, args.seconds, base.time_step))
    rows = []
    for name, values in samples.items():
        us = 1e6 * float(np.median(values))
        rows.append([name, f"{us:.0f}", f"{1e6 * base.time_step / us:.2f}"])
    print(markdown_table(["variant", "us per 1 ms step (CPU)", "x real time per CPU s"], rows))


if __name__ == "__main__":
    main()
