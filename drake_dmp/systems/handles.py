"""The handles the builders return: small dataclasses naming the systems and ports that a
builder function added, so that callers can connect, log and set state without looking systems
up by name. Built by :mod:`drake_dmp.systems.builders`; nothing here adds systems."""

from __future__ import annotations

import dataclasses
import pathlib
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import OutputPort
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer

from drake_dmp.analysis import named_signals
from drake_dmp.dmp import param_vector_entry_name
from drake_dmp.report import atomic_write_text
from drake_dmp.systems.control import InverseDynamicsTorqueEstimator, StiffnessSwitcher, VariableImpedanceController
from drake_dmp.systems.dmp_system import DmpSystem
from drake_dmp.systems.gpr_query import GprQuerySystem, SampledGprQuerySystem

__all__ = ["ArmHandles", "LoggedHandles", "ClosedLoopHandles", "DmpChain", "HOAP3_BODY_PARTS", "Hoap3BodyHandles",
           "InteractionHandles", "LimbHandles", "MeshcatReplay", "set_arm_state"]

#: The parts of the full-body HOAP-3 (:func:`~drake_dmp.systems.builders.add_hoap3_with_base_control`),
#: in the order of the parts' vectors: base (x, y, yaw), right arm, left arm (4 joints each).
HOAP3_BODY_PARTS = ("base", "right_arm", "left_arm")


class LoggedHandles:
    """Mixin of the handles that hold ``loggers`` (name -> VectorLogSink)."""

    def logs(self, root_context) -> dict:
        """name -> VectorLog of every logger, read from the root context."""
        return {name: sink.FindLog(root_context) for name, sink in self.loggers.items()}


@dataclasses.dataclass
class ArmHandles:
    """What :func:`add_arm_with_impedance_control` added.

    ``plant`` is the simulated arm: its kinematics, the controller's and the observer's model.
    ``measured_positions`` / ``measured_velocities`` are its state split into q and v (a
    Demultiplexer); ``stiffness_source`` / ``damping_source`` are the constant gain sources (None
    when the gains are left to :func:`add_interaction_control`). (A station with a separate,
    inexact model of the arm is :func:`drake_dmp.station.make_station`.)
    """

    robot: str
    plant: object
    scene_graph: object
    model_instance: object
    controller: VariableImpedanceController
    state_demux: Demultiplexer
    stiffness_source: ConstantVectorSource | None = None
    damping_source: ConstantVectorSource | None = None

    @property
    def num_joints(self) -> int:
        return self.plant.num_velocities()

    @property
    def time_step(self) -> float:
        return self.plant.time_step()

    @property
    def state_port(self) -> OutputPort:
        """[q; v] of the arm."""
        return self.plant.get_state_output_port()

    @property
    def actuation_input_port(self):
        """The arm's actuation input (the controller drives it)."""
        return self.plant.get_actuation_input_port()

    @property
    def generalized_acceleration_port(self) -> OutputPort:
        return self.plant.get_generalized_acceleration_output_port()

    @property
    def net_actuation_port(self) -> OutputPort:
        """The joint torques the observer reads: the arm's net actuation."""
        return self.plant.get_net_actuation_output_port()

    @property
    def measured_positions(self) -> OutputPort:
        return self.state_demux.get_output_port(0)

    @property
    def measured_velocities(self) -> OutputPort:
        return self.state_demux.get_output_port(1)

    def frame_positions(self, frame_name: str, q) -> np.ndarray:
        """p_WF (n, 3): the origin of the plant frame ``frame_name`` in the plant's world at
        each row of ``q`` (n, num_joints), by the plant's own kinematics (one fresh plant
        context, nothing cached on the handles)."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.num_joints:
            raise ValueError(f"frame_positions: q must be (n, {self.num_joints}), got shape {q.shape}")
        if not self.plant.HasFrameNamed(frame_name):
            raise ValueError(f"frame_positions: the {self.robot} plant has no frame {frame_name!r}")
        context = self.plant.CreateDefaultContext()
        frame = self.plant.GetFrameByName(frame_name)
        out = np.empty((len(q), 3))
        for i, qi in enumerate(q):
            self.plant.SetPositions(context, qi)
            out[i] = frame.CalcPoseInWorld(context).translation()
        return out


@dataclasses.dataclass
class DmpChain:
    """What :func:`add_dmp_chain` added: the GPR query system, the DMP, the port that feeds
    the query and, for a constant query, its source."""

    gpr_query: GprQuerySystem | SampledGprQuerySystem
    dmp: DmpSystem
    query_port: OutputPort
    query_source: ConstantVectorSource | None = None


@dataclasses.dataclass
class InteractionHandles:
    """What :func:`add_interaction_control` added."""

    observer: InverseDynamicsTorqueEstimator
    switcher: StiffnessSwitcher

    @property
    def mode_port(self) -> OutputPort:
        """The switcher's mode (0 HIGH, 1 LOW): the DMP restart signal."""
        return self.switcher.GetOutputPort("mode")


@dataclasses.dataclass
class ClosedLoopHandles(LoggedHandles):
    """The parts of a closed loop and its loggers (name -> VectorLogSink)."""

    arm: ArmHandles
    chain: DmpChain | None = None
    interaction: InteractionHandles | None = None
    loggers: dict = dataclasses.field(default_factory=dict)

    # Shortcuts to the parts (None where the part was not added).

    @property
    def plant(self):
        return self.arm.plant

    @property
    def scene_graph(self):
        return self.arm.scene_graph

    @property
    def model_instance(self):
        return self.arm.model_instance

    @property
    def controller(self) -> VariableImpedanceController:
        return self.arm.controller

    @property
    def dmp(self) -> DmpSystem | None:
        return None if self.chain is None else self.chain.dmp

    @property
    def gpr_query(self):
        return None if self.chain is None else self.chain.gpr_query

    @property
    def observer(self) -> InverseDynamicsTorqueEstimator | None:
        return None if self.interaction is None else self.interaction.observer

    @property
    def switcher(self) -> StiffnessSwitcher | None:
        return None if self.interaction is None else self.interaction.switcher


    def signal_names(self) -> dict:
        """logged signal -> the names of its entries: joints by the plant's joint names
        (``iiwa_joint_1``; the state's velocities ``iiwa_joint_1_dot``), ``query[i]``, the DMP
        parameters as ``tau``, ``g[i]``, ``y0[i]``, ``w[k, i]``, ``variance``, ``mode``; any
        other logged signal ``<name>[i]``."""
        plant = self.arm.plant
        joints = [""] * plant.num_velocities()
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            for k in range(joint.num_velocities()):
                single = joint.num_velocities() == 1
                joints[joint.velocity_start() + k] = joint.name() if single else f"{joint.name()}[{k}]"
        per_joint = {"actuation", "stiffness", "damping", "q_desired", "v_desired", "tau_external"}
        names = {}
        for name, sink in self.loggers.items():
            size = sink.get_input_port().size()
            if name == "state" and size == 2 * len(joints):
                names[name] = joints + [f"{j}_dot" for j in joints]
            elif name in per_joint and size == len(joints):
                names[name] = list(joints)
            elif name == "dmp_params" and joints and (size - 1) % len(joints) == 0:  # the DMP drives every joint
                names[name] = [param_vector_entry_name(i, dof=len(joints)) for i in range(size)]
            elif size == 1 and name in ("variance", "mode"):
                names[name] = [name]
            else:
                names[name] = [f"{name}[{i}]" for i in range(size)]
        return names

    def named_signals(self, root_context) -> dict:
        """logged signal -> :class:`~drake_dmp.analysis.NamedSignals` (entries named by
        :meth:`signal_names`), read from the root context after a simulation::

            signals = handles.named_signals(simulator.get_context())
            signals["state"]["iiwa_joint_1"], signals["mode"].t
        """
        names = self.signal_names()
        return {name: named_signals(sink, root_context, names[name]) for name, sink in self.loggers.items()}


def set_arm_state(arm: ArmHandles, root_context, *, q, v=None) -> None:
    """Sets the arm's positions (and velocities, default 0) in the root context."""
    v = np.zeros(arm.num_joints) if v is None else np.asarray(v, dtype=float)
    plant_context = arm.plant.GetMyMutableContextFromRoot(root_context)
    arm.plant.SetPositions(plant_context, np.asarray(q, dtype=float))
    arm.plant.SetVelocities(plant_context, v)


@dataclasses.dataclass
class LimbHandles:
    """One part of the full-body HOAP-3, seen as an arm by :func:`add_dmp_chain`.

    ``controller`` is the part's reference interface (a small diagram with input ports
    ``q_desired`` / ``v_desired`` that feed the whole-body controller; no ``a_desired``), so a
    GPR -> DMP chain drives the part as it drives an arm; ``measured_positions`` /
    ``measured_velocities`` are the part's joints from the plant state.
    """

    robot: str
    plant: object
    controller: object
    measured_positions: OutputPort
    measured_velocities: OutputPort
    num_joints: int

    @property
    def time_step(self) -> float:
        return self.plant.time_step()

    @property
    def q_desired_input(self):
        return self.controller.GetInputPort("q_desired")

    @property
    def v_desired_input(self):
        return self.controller.GetInputPort("v_desired")


@dataclasses.dataclass
class Hoap3BodyHandles:
    """What :func:`add_hoap3_with_base_control` added.

    ``body`` is the plant (11 joints) with the :class:`VariableImpedanceController` on all of
    them and its constant gain sources (an :class:`ArmHandles`, so :func:`add_loggers` and
    :func:`set_arm_state` take it); ``parts`` maps each of :data:`HOAP3_BODY_PARTS` to its
    :class:`LimbHandles`. ``plant_from_parts`` is the permutation P with plant vector =
    P @ [base, right arm, left arm] (positions or velocities); ``q_desired`` / ``v_desired``
    are the references of all joints in plant order, as the controller gets them.
    """

    body: ArmHandles
    parts: dict
    plant_from_parts: np.ndarray
    q_desired: OutputPort
    v_desired: OutputPort

    @property
    def plant(self):
        return self.body.plant

    @property
    def controller(self) -> VariableImpedanceController:
        return self.body.controller

    def part(self, name: str) -> LimbHandles:
        """The :class:`LimbHandles` of ``name`` (one of :data:`HOAP3_BODY_PARTS`)."""
        if name not in self.parts:
            raise ValueError(f"Hoap3BodyHandles.part: name must be one of {HOAP3_BODY_PARTS}, got {name!r}")
        return self.parts[name]

    def to_parts(self, x_plant) -> np.ndarray:
        """Plant-order vectors (..., 11) as [base, right arm, left arm] (..., 11)."""
        return np.asarray(x_plant, dtype=float) @ self.plant_from_parts

    def set_state(self, root_context, *, base=(0.0, 0.0, 0.0), right_arm, left_arm) -> None:
        """Sets the positions of the parts (velocities 0) in the root context."""
        q = np.concatenate([np.asarray(base, dtype=float), np.asarray(right_arm, dtype=float),
                            np.asarray(left_arm, dtype=float)])
        if q.shape != (self.plant.num_positions(),) or not np.all(np.isfinite(q)):
            raise ValueError(f"Hoap3BodyHandles.set_state: base (3), right_arm (4) and left_arm (4) must be "
                             f"finite numbers, got {q}")
        set_arm_state(self.body, root_context, q=self.plant_from_parts @ q)


@dataclass
class MeshcatReplay:
    """What :func:`add_meshcat_replay` added: the ``meshcat`` (recording), the
    ``visualizer`` (a MeshcatVisualizer of the scene graph) and its ``publish_period``."""

    meshcat: object
    visualizer: object
    publish_period: float

    def publish(self, root_context) -> None:
        """Publishes the visualizer now (e.g. the final pose at the end of a simulation)."""
        self.visualizer.ForcedPublish(self.visualizer.GetMyContextFromRoot(root_context))

    def save_html(self, path) -> int:
        """After the simulation(s): stops the recording, publishes it to the Meshcat and writes
        ``Meshcat.StaticHtml()`` -- a self-contained page that plays the recording without a
        server -- to ``path`` (atomically); returns the page's size in bytes."""
        self.meshcat.StopRecording()
        self.meshcat.PublishRecording()
        html = self.meshcat.StaticHtml()
        atomic_write_text(pathlib.Path(path), html)
        return len(html.encode("utf-8"))
