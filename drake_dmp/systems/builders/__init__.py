"""Builders: the only place that wires diagrams. Each function adds systems and connections to a
caller's DiagramBuilder (none builds the diagram) and returns a small dataclass of handles.

Modules:

- :mod:`.stereo`: the HOAP-3 stereo head (VTK renderer, two RgbdSensors, blob detectors, the
  triangulator) and the coloured scene objects it looks at.
- :mod:`.camera_loop`: the rendered stereo head in the Sec. 3.2 loops (head + scene objects, the
  camera -> GPR -> DMP chain, a render-only scene for maps over many object positions).
- :mod:`.closed_loop`: a robot arm with its impedance controller, the GPR -> DMP chain,
  interaction control (observer + stiffness switcher), the vision chain, the HOAP-3 base, loggers
  and the Meshcat replay. (The Sec. 3.3 controller is :mod:`drake_dmp.controller`, the grasp station
  :func:`drake_dmp.station.make_station` of a scenario.)
- :mod:`.lcm`: ``IiwaLcmConfig``, the channels and periods of Drake's iiwa LCM messages (and the
  Schunk WSG messages for the gripper); the pieces that talk them are ``drake_dmp.station``'s
  ``make_station(scenario, hardware=True)`` and ``make_hardware_sim``.

Everything is importable from ``drake_dmp.systems.builders`` directly.
"""

from drake_dmp.systems.builders.closed_loop import *  # noqa: F401,F403
from drake_dmp.systems.builders.closed_loop import __all__ as _closed_loop_all
from drake_dmp.systems.builders.closed_loop import (  # noqa: F401  (re-exported helpers)
    HOAP3_BODY_PARTS, HOAP3_NOMINAL_POSITIONS, HOAP3_STIFFNESS, ROBOTS, USER_ARM_NATURAL_FREQUENCY,
    USER_ARM_SATURATION_ERROR, AdvanceResult, ArmHandles, ClosedLoopHandles, DmpChain, Hoap3BodyHandles,
    InteractionHandles, JointGains, LimbHandles, MeshcatReplay, advance_until, default_joint_gains,
    make_simulator, user_arm_gains)

from drake_dmp.systems.builders.stereo import *  # noqa: F401,F403  (the HOAP-3 stereo head)
from drake_dmp.systems.builders.stereo import __all__ as _stereo_all

from drake_dmp.systems.builders.camera_loop import *  # noqa: F401,F403  (the camera in the 3.2 loops)
from drake_dmp.systems.builders.camera_loop import __all__ as _camera_loop_all

from drake_dmp.systems.builders.lcm import *  # noqa: F401,F403  (the iiwa LCM config)
from drake_dmp.systems.builders.lcm import __all__ as _lcm_all

__all__ = list(_lcm_all) + list(_closed_loop_all) + list(_stereo_all) + list(_camera_loop_all)
