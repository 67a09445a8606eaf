"""Do the demonstrations approach the grasp without touching the object? Two checks on the grasp station's own
geometry (the simulation plant's collision shapes, fingers open, the object standing on the table):

* :func:`check_demonstrations` -- every demonstration, kinematically: the smallest signed distance (SceneGraph) from
  the object to the arm links, to the gripper, and from the robot to the table along the demonstrated joint path;
  at its end the fingers must straddle the object (both pads within ``straddle_gap`` of it, neither touching).
* :func:`replay_demonstration` -- one demonstration replayed in the contact simulation (the station, stiff joint
  impedance control on the demonstrated q(t), the gripper open): the same distances along the *simulated* path,
  and the outcome monitor's contacts and the object's displacement.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (ConstantVectorSource, Demultiplexer, LogVectorOutput, SharedPointerSystem,
                                        TrajectorySource)
from pydrake.trajectories import PiecewisePolynomial

from drake_dmp import robots
from drake_dmp.experiments.iiwa_switching.scene import Scene
from drake_dmp.grasp_outcome import outcome_dict
from drake_dmp.station import gripper_open_width, make_arm_control_plant, make_station, set_arm_positions
from drake_dmp.systems.builders import make_simulator
from drake_dmp.systems.impedance import CppImpedanceController

__all__ = ["GeometryProbe", "check_demonstrations", "replay_demonstration", "replay_numbers"]

#: At the end of an approach both pads are within this of the object (m), and none touches it.
STRADDLE_GAP = 0.03


class GeometryProbe:
    """The SceneGraph of the scenario's station (:func:`~drake_dmp.station.make_station`), the arm set from outside:
    :meth:`distances` of one arm configuration."""

    def __init__(self, scenario):
        self._diagram = make_station(scenario)
        self.plant = plant = self._diagram.GetSubsystemByName("plant")
        self.scene_graph = self._diagram.GetSubsystemByName("scene_graph")
        self.arm_instance = plant.GetModelInstanceByName(scenario.arm.model_instance)
        gripper = plant.GetModelInstanceByName(scenario.gripper.model_instance)
        self._context = self._diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._sg_context = self.scene_graph.GetMyContextFromRoot(self._context)

        def ids(bodies):
            return {g for b in bodies for g in plant.GetCollisionGeometriesForBody(b)}

        def bodies(instance):
            return [plant.get_body(i) for i in plant.GetBodyIndices(instance)]

        self._object = ids(bodies(plant.GetModelInstanceByName(scenario.grasp.object)))
        self._table = ids(bodies(plant.GetModelInstanceByName(scenario.grasp.table)))
        self._fingers = [ids([plant.GetBodyByName(n, gripper)]) for n in robots.IIWA_FINGER_LINKS]
        self._gripper = ids(bodies(gripper))
        self._arm = ids(bodies(self.arm_instance))

    def distances(self, q_arm, *, max_distance: float = 0.2) -> dict:
        """Smallest signed distances (m; ``max_distance`` where none is nearer) at arm configuration ``q_arm``:
        object-arm links, object-gripper, each finger-object, robot-table."""
        self.plant.SetPositions(self._plant_context, self.arm_instance, np.asarray(q_arm, dtype=float))
        query = self.scene_graph.get_query_output_port().Eval(self._sg_context)
        out = dict.fromkeys(("object_arm", "object_gripper", "left_finger", "right_finger", "table_robot"),
                            float(max_distance))
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(max_distance=max_distance):
            a, b = pair.id_A, pair.id_B
            for one, other in ((a, b), (b, a)):
                if one in self._object:
                    keys = [k for k, s in (("object_arm", self._arm), ("object_gripper", self._gripper),
                                           ("left_finger", self._fingers[0]), ("right_finger", self._fingers[1]))
                            if other in s]
                elif one in self._table and (other in self._arm or other in self._gripper):
                    keys = ["table_robot"]
                else:
                    continue
                for k in keys:
                    out[k] = min(out[k], float(pair.distance))
        return out


def _path_distances(probe: GeometryProbe, q, *, step: int) -> dict:
    rows = [probe.distances(qi) for qi in q[::step]] + [probe.distances(q[-1])]
    path = {k: float(min(r[k] for r in rows)) for k in ("object_arm", "object_gripper", "table_robot")}
    end = rows[-1]
    path["straddles"] = bool(0.0 < end["left_finger"] < STRADDLE_GAP and 0.0 < end["right_finger"] < STRADDLE_GAP)
    path["end_pad_gaps"] = [end["left_finger"], end["right_finger"]]
    return path


def check_demonstrations(scene: Scene, demos, *, step: int = 10) -> dict:
    """Every demonstration (``demos``: per side) along its joint path (every ``step``-th sample and the last):
    counts of those that touch (a distance <= 0) the object with an arm link, with the gripper, the table with the
    robot, and of those whose fingers straddle the object at the end; the smallest distances."""
    probe = GeometryProbe(scene.scenario)
    rows = [dict(side=d.side, index=i, **_path_distances(probe, d.q, step=step))
            for side in demos for i, d in enumerate(side)]
    return {
        "n": len(rows),
        "touch_object_arm": sum(r["object_arm"] <= 0.0 for r in rows),
        "touch_object_gripper": sum(r["object_gripper"] <= 0.0 for r in rows),
        "touch_table": sum(r["table_robot"] <= 0.0 for r in rows),
        "straddle": sum(r["straddles"] for r in rows),
        "min_object_arm_m": min(r["object_arm"] for r in rows),
        "min_object_gripper_m": min(r["object_gripper"] for r in rows),
        "min_table_robot_m": min(r["table_robot"] for r in rows),
        "worst": sorted(rows, key=lambda r: min(r["object_arm"], r["object_gripper"]))[:3],
    }


def replay_demonstration(scene: Scene, side: int, index: int, *, demo=None) -> dict:
    """Demonstration ``index`` of ``side`` (made again from its seed unless ``demo`` is given) replayed on the
    station (:func:`~drake_dmp.station.make_station`): the joint impedance law
    (:class:`~drake_dmp.systems.impedance.CppImpedanceController` on the arm's control model, constant HIGH gains,
    its torque to ``iiwa.feedforward_torque``, whose driver adds the gravity compensation) tracks its q(t), qd(t)
    (a cubic spline), the gripper stays open, 0.3 s past its end. Returns the smallest distances along the
    simulated path (as :func:`check_demonstrations`), the tracking error and the outcome monitor's latched contacts
    and displacement."""
    c, scenario = scene.config, scene.scenario
    arm, gripper = scenario.arm.model_instance, scenario.gripper.model_instance
    if demo is None:
        start = scene.start_points(side)[index]
        demo = scene.demonstration(side, start, rng=np.random.default_rng([c.seed, side, index]))
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(scenario))
    control_plant = make_arm_control_plant(scenario)
    SharedPointerSystem.AddToBuilder(builder, control_plant)  # the law's InverseDynamics only points to it
    law = builder.AddNamedSystem("controller", CppImpedanceController(control_plant, gravity_by_driver=True))
    builder.Connect(station.GetOutputPort(f"{arm}.state_estimated"), law.GetInputPort("state"))
    builder.Connect(law.GetOutputPort("actuation"), station.GetInputPort(f"{arm}.feedforward_torque"))
    for name, value in (("stiffness", robots.IIWA_STIFFNESS_HIGH), ("damping", robots.IIWA_DAMPING_HIGH)):
        gains = builder.AddNamedSystem(name, ConstantVectorSource(np.array(value, dtype=float)))
        builder.Connect(gains.get_output_port(), law.GetInputPort(name))
    spline = PiecewisePolynomial.CubicHermite(demo.t, demo.q.T, demo.qd.T)
    source = builder.AddSystem(TrajectorySource(spline, output_derivative_order=1, zero_derivatives_beyond_limits=True))
    demux_q = builder.AddSystem(_split(demo.q.shape[1]))
    builder.Connect(source.get_output_port(), demux_q.get_input_port(0))
    builder.Connect(demux_q.get_output_port(0), law.GetInputPort("q_desired"))
    builder.Connect(demux_q.get_output_port(1), law.GetInputPort("v_desired"))
    width = builder.AddSystem(ConstantVectorSource([gripper_open_width(scenario)]))
    builder.Connect(width.get_output_port(), station.GetInputPort(f"{gripper}.position"))
    log = LogVectorOutput(station.GetOutputPort(f"{arm}.state"), builder, 0.01)
    simulator = make_simulator(builder.Build())
    context = simulator.get_mutable_context()
    set_arm_positions(station, context, q=demo.q[0], model_instance=arm)
    simulator.AdvanceTo(demo.duration + 0.3)
    x = log.FindLog(context).data()
    q_sim = x[:demo.q.shape[1]].T
    probe = GeometryProbe(scenario)
    path = _path_distances(probe, q_sim, step=1)
    outcome = outcome_dict(station.GetOutputPort("outcome").Eval(station.GetMyContextFromRoot(context)))
    k = np.minimum(np.searchsorted(demo.t, log.FindLog(context).sample_times()), len(demo.t) - 1)
    return {"side": side, "index": index, **path,
            "tracking_error_rad": float(np.abs(q_sim - demo.q[k]).max()),
            "object_displacement_m": outcome["displacement_before_close"],
            "forbidden_contact": outcome["forbidden_contact"] > 0.5, "palm_contact": outcome["palm_contact"] > 0.5,
            "table_contact": outcome["table_contact"] > 0.5}


def _split(n: int):
    return Demultiplexer([n, n])


def replay_numbers(replays: list) -> dict:
    """Counts over the replays: any contact with the object (a distance <= 0 along the simulated path, a latched
    monitor contact, or a displacement above 1 mm), table contacts, straddles at the end."""
    ok = [r for r in replays if r is not None]
    touched = [r for r in ok if r["object_arm"] <= 0.0 or r["object_gripper"] <= 0.0 or r["forbidden_contact"]
               or r["palm_contact"] or r["object_displacement_m"] > 1e-3]
    return {"n": len(ok), "failed_jobs": len(replays) - len(ok), "touched_object": len(touched),
            "touched": [(r["side"], r["index"]) for r in touched],
            "table_contact": sum(r["table_contact"] or r["table_robot"] <= 0.0 for r in ok),
            "straddle": sum(r["straddles"] for r in ok),
            "min_object_distance_m": min((min(r["object_arm"], r["object_gripper"]) for r in ok), default=float("nan")),
            "max_tracking_error_rad": max((r["tracking_error_rad"] for r in ok), default=float("nan")),
            "max_object_displacement_m": max((r["object_displacement_m"] for r in ok), default=float("nan"))}
