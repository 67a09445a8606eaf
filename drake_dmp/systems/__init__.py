"""Drake LeafSystems and diagram builders of drake_dmp (they call the numerical core).

The public names are importable from here, e.g. ``from drake_dmp.systems import DmpSystem``;
each system's docstring shows its ports and state. The modules:

* :mod:`~drake_dmp.systems.dmp_system` (``DmpSystem``), :mod:`~drake_dmp.systems.gpr_query`
  (``GprQuerySystem``, ``SampledGprQuerySystem``): the DMP and the GPR query.
* :mod:`~drake_dmp.systems.control`: the external-torque observer
  (``InverseDynamicsTorqueEstimator``), ``StiffnessSwitcher`` and ``VariableImpedanceController``.
* :mod:`~drake_dmp.systems.vision`, :mod:`~drake_dmp.systems.points`,
  :mod:`~drake_dmp.systems.supervision`, :mod:`~drake_dmp.systems.sources`: vision, points of
  the plant, supervisors, scripted inputs.
* :mod:`~drake_dmp.systems.builders`: the only place that wires diagrams; it returns the
  handles of :mod:`~drake_dmp.systems.handles`, uses the gains of
  :mod:`~drake_dmp.systems.gains` and is simulated with :mod:`~drake_dmp.systems.simulation`.
"""

from drake_dmp.systems.builders import (
    ClosedLoopConfig, add_arm_with_impedance_control, add_dmp_chain, add_hoap3_with_base_control,
    add_interaction_control, add_loggers, add_meshcat_replay, add_robot, build_closed_loop,
    start_plant_at)
from drake_dmp.systems.camera import (BlobDetector, BlobDetectorConfig, PositionedGeometry, StereoTriangulator,
                                      StereoTriangulatorConfig, detect_blob)
from drake_dmp.systems.builders.stereo import (SceneObjectConfig, StereoHeadConfig, StereoHeadHandles,
                                               add_positioned_geometry, add_scene_objects, add_stereo_head)
from drake_dmp.systems.control import (
    InverseDynamicsTorqueEstimator, StiffnessMode, StiffnessSwitcher, StiffnessSwitcherConfig,
    VariableImpedanceController, add_inverse_dynamics_torque_estimator, impedance_damping)
from drake_dmp.systems.dmp_system import DmpSystem
from drake_dmp.systems.grasping import GraspOutcomeMonitor
from drake_dmp.systems.grasp_sequence import GraspSequenceConfig, GraspSequencer, GraspStage, add_grasp_sequencer
from drake_dmp.systems.impedance import CppImpedanceController
from drake_dmp.systems.gains import ROBOTS, JointGains, default_joint_gains, user_arm_gains
from drake_dmp.systems.gpr_query import GprQuerySystem, SampledGprQuerySystem
from drake_dmp.systems.handles import (ArmHandles, ClosedLoopHandles, DmpChain, Hoap3BodyHandles, InteractionHandles,
                                       MeshcatReplay, set_arm_state)
from drake_dmp.systems.points import EndEffectorPoint, add_end_effector_point
from drake_dmp.systems.builders.lcm import IiwaLcmConfig
from drake_dmp.systems.lcm import (HoldReference, IiwaCommandCheck, IiwaStatusCheck, LcmChannelRelay,
                                   LcmMessageError, StatusWatchdog)
from drake_dmp.systems.simulation import AdvanceResult, advance_until, make_simulator, save_diagram_graph
from drake_dmp.systems.sources import (ObjectMotionConfig, ObjectMotionSource, PerturbationSource, PushConfig,
                                       add_perturbation_source)
from drake_dmp.systems.supervision import (GraspMonitor, PointInBodyFrame, PrimitiveSelector, ReachMode,
                                           ReachSupervisor, ReachSupervisorConfig, SteppingPattern,
                                           SteppingPatternConfig, VisionFaultSchedule, add_grasp_monitor,
                                           add_primitive_selector)
from drake_dmp.systems.vision import (BodyPositionExtractor, NoisyVision, SystematicVisionError, VisionConfig,
                                      VisionFaults, add_noisy_vision, seed_vision_noise)

__all__ = [
    # The DMP and the GPR query.
    "DmpSystem", "GprQuerySystem", "SampledGprQuerySystem",
    # Interaction control.
    "InverseDynamicsTorqueEstimator", "StiffnessMode", "StiffnessSwitcher",
    "StiffnessSwitcherConfig", "VariableImpedanceController", "add_inverse_dynamics_torque_estimator",
    "impedance_damping",
    # Vision, points, supervision, scripted inputs.
    "BodyPositionExtractor", "NoisyVision", "SystematicVisionError", "VisionConfig", "VisionFaults",
    "add_noisy_vision", "seed_vision_noise", "EndEffectorPoint", "add_end_effector_point", "GraspMonitor",
    "PointInBodyFrame", "PrimitiveSelector", "ReachMode", "ReachSupervisor", "ReachSupervisorConfig",
    "SteppingPattern", "SteppingPatternConfig", "VisionFaultSchedule", "add_grasp_monitor", "add_primitive_selector",
    "ObjectMotionConfig", "ObjectMotionSource", "PerturbationSource", "PushConfig", "add_perturbation_source",
    # The stereo camera chain.
    "BlobDetector", "BlobDetectorConfig", "PositionedGeometry", "StereoTriangulator", "StereoTriangulatorConfig",
    "detect_blob", "SceneObjectConfig", "StereoHeadConfig", "StereoHeadHandles", "add_positioned_geometry",
    "add_scene_objects", "add_stereo_head",
    # The grasp station.
    "CppImpedanceController", "GraspOutcomeMonitor",
    "GraspSequenceConfig", "GraspSequencer", "GraspStage", "add_grasp_sequencer",
    # The iiwa LCM interface.
    "HoldReference", "IiwaCommandCheck", "IiwaLcmConfig", "IiwaStatusCheck", "LcmChannelRelay", "LcmMessageError",
    "StatusWatchdog",
    # Wiring, handles, gains, simulation.
    "ClosedLoopConfig", "add_arm_with_impedance_control", "add_dmp_chain", "add_hoap3_with_base_control",
    "add_interaction_control", "add_loggers", "add_meshcat_replay", "add_robot",
    "build_closed_loop",
    "start_plant_at", "set_arm_state", "ArmHandles", "ClosedLoopHandles", "DmpChain", "Hoap3BodyHandles",
    "InteractionHandles", "MeshcatReplay", "ROBOTS", "JointGains", "default_joint_gains", "user_arm_gains",
    "AdvanceResult", "advance_until", "make_simulator", "save_diagram_graph",
]
