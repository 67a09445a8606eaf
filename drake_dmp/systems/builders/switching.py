"""The pieces of :func:`~drake_dmp.systems.builders.add_switching_primitives` (the paper's Sec. 3.3 loop) that
are not in :mod:`.closed_loop`: its variants (the paper's scheme and the baselines it is compared with) and the
grasp at the end of the reach (:class:`~drake_dmp.systems.grasp_sequence.GraspSequencer` between the DMP and the
arm controller)."""

import dataclasses

import numpy as np

from drake_dmp.mpg import GoalOnlyMPG
from drake_dmp.systems.grasp_sequence import GraspSequenceConfig, GraspSequencer
from drake_dmp.systems.handles import SwitchingHandles

__all__ = ["SWITCHING_VARIANTS", "SwitchingVariant", "switching_variant", "GraspingSwitchingHandles",
           "add_grasp_sequence_between"]

#: The variants of the Sec. 3.3 loop, all with the same observer, switcher and pushes:
#:
#: * ``generalized`` -- the paper's scheme: while the arm is pushed (LOW) a new movement is generalized every query
#:   period from the MPG of the side the hand is on; on release the newest one starts from the measured
#:   configuration.
#: * ``single_restart`` -- one DMP generalized at the start (its side's MPG), never recomputed; held while pushed,
#:   restarted from the measured configuration on release.
#: * ``single_continue`` -- the same plan, never held: it runs on while the arm is pushed.
#: * ``goal_only`` -- the start's side's MPG with every forcing weight zero (:class:`~drake_dmp.mpg.GoalOnlyMPG`:
#:   the DMP's goal attractor only), generalized at the start, held and restarted on release.
SWITCHING_VARIANTS = ("generalized", "single_restart", "single_continue", "goal_only")


@dataclasses.dataclass(frozen=True)
class SwitchingVariant:
    """What a variant of :data:`SWITCHING_VARIANTS` changes in the loop."""

    name: str
    regenerate: bool  # the query is enabled while LOW (the selector picks the side)
    restart_on_release: bool  # the DMP is held while LOW and restarted from the measured q
    goal_only: bool  # zero forcing weights


def switching_variant(name: str) -> SwitchingVariant:
    """The :class:`SwitchingVariant` named ``name`` (one of :data:`SWITCHING_VARIANTS`)."""
    if name not in SWITCHING_VARIANTS:
        raise ValueError(f"add_switching_primitives: variant must be one of {SWITCHING_VARIANTS}, got {name!r}")
    return SwitchingVariant(name=name, regenerate=name == "generalized",
                            restart_on_release=name != "single_continue", goal_only=name == "goal_only")


def variant_mpgs(variant: SwitchingVariant, mpgs) -> list:
    """The MPGs the variant's query system uses (:class:`GoalOnlyMPG` of each for ``goal_only``)."""
    return [GoalOnlyMPG(m) for m in mpgs] if variant.goal_only else list(mpgs)


@dataclasses.dataclass
class GraspingSwitchingHandles(SwitchingHandles):
    """:class:`~drake_dmp.systems.handles.SwitchingHandles` with the grasp at the end of the reach: ``sequencer``
    (the :class:`~drake_dmp.systems.grasp_sequence.GraspSequencer`, None without one) and the ``variant``."""

    sequencer: object = None
    variant: str = "generalized"

    @property
    def gripper_command_port(self):
        """The sequencer's ``gripper_command`` output (connect it to the gripper)."""
        if self.sequencer is None:
            raise RuntimeError("GraspingSwitchingHandles: the loop has no grasp sequence (give grasp_sequence=)")
        return self.sequencer.GetOutputPort("gripper_command")


def sequencer_arm(builder, *, arm, kin, config: GraspSequenceConfig, fixed_joints) -> tuple:
    """Adds a :class:`GraspSequencer` ("grasp_sequencer") and, per reference input of ``arm``'s controller
    (``q_desired``, ``v_desired``, [``a_desired``]), a Drake ``PortSwitch`` ("<name>_switch") between the DMP's
    reference (its input "dmp") and the sequencer's (its input "sequencer"), selected by the sequencer's
    ``reference_selector``: while reaching the DMP drives the controller through C++ only. Returns the arm as the
    DMP chain must see it (a copy of the ArmHandles whose controller is the switches' "dmp" inputs) and the
    sequencer."""
    from pydrake.systems.primitives import PortSwitch

    controller, n = arm.controller, arm.num_joints
    names = [port for port in ("q_desired", "v_desired", "a_desired") if controller.HasInputPort(port)]
    switches = {}
    for port in names:
        switch = builder.AddNamedSystem(f"{port}_switch", PortSwitch(n))
        switches[port] = (switch, switch.DeclareInputPort("dmp"), switch.DeclareInputPort("sequencer"))
    _, dmp_in, sequence_in = switches[names[0]]
    sequencer = builder.AddNamedSystem("grasp_sequencer", GraspSequencer(
        kin=kin, config=config, fixed_joints=fixed_joints,
        selector_indices=(dmp_in.get_index(), sequence_in.get_index())))
    for port, (switch, _, sequence_in) in switches.items():
        builder.Connect(sequencer.GetOutputPort("reference_selector"), switch.get_port_selector_input_port())
        builder.Connect(sequencer.GetOutputPort(port), sequence_in)
        builder.Connect(switch.get_output_port(), controller.GetInputPort(port))
    inputs = {port: dmp_in for port, (_, dmp_in, _) in switches.items()}
    return dataclasses.replace(arm, controller=_ReferenceInputs(inputs)), sequencer


class _ReferenceInputs:
    """The switches' "dmp" inputs seen as a controller by ``add_dmp_chain`` (under the controller's port names)."""

    def __init__(self, inputs: dict):
        self._inputs = inputs

    def HasInputPort(self, name):
        return name in self._inputs

    def GetInputPort(self, name):
        return self._inputs[name]


def add_grasp_sequence_between(builder, *, sequencer, dmp, point, mode_port) -> dict:
    """Connects the sequencer's inputs: the DMP's references (``q_dmp``, ``v_dmp``, ``a_dmp``: it holds q at the
    close, and passes them on when evaluated while reaching), ``phase``, the grasp point's ``v_WE``, the ``mode``;
    returns the sequencer's signals to log: ``gripper_command``, ``stage`` and ``q_command`` (the controller's
    q_desired: the q switch's output)."""
    for name, port in (("q_dmp", "y_desired"), ("v_dmp", "yd_desired"), ("a_dmp", "ydd_desired"), ("phase", "phase")):
        builder.Connect(dmp.GetOutputPort(port), sequencer.GetInputPort(name))
    builder.Connect(point.GetOutputPort("v_WE"), sequencer.GetInputPort("v_WE"))
    builder.Connect(mode_port, sequencer.GetInputPort("mode"))
    q_switch = builder.GetSubsystemByName("q_desired_switch")
    return {"gripper_command": sequencer.GetOutputPort("gripper_command"), "stage": sequencer.GetOutputPort("stage"),
            "q_command": q_switch.get_output_port()}


def fixed_joints_of(kin, q) -> np.ndarray:
    """The joints that do not move the grasp point at ``q`` (e.g. the iiwa's last joint): their Jacobian columns
    are zero."""
    return np.flatnonzero(np.abs(kin.jacobian(np.asarray(q, dtype=float))).max(axis=0) < 1e-12)
