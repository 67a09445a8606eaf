"""Drake LeafSystems and diagram builders of drake_dmp (they call the numerical core).

Everything is importable from here, e.g. ``from drake_dmp.systems import DmpSystem``; each
system's docstring shows its ports and state.
"""

from drake_dmp.systems.control import *  # noqa: F401,F403
from drake_dmp.systems.dmp_system import *  # noqa: F401,F403
from drake_dmp.systems.gpr_query import *  # noqa: F401,F403
from drake_dmp.systems.sources import *  # noqa: F401,F403
from drake_dmp.systems.vision import *  # noqa: F401,F403
from drake_dmp.systems.supervision import *  # noqa: F401,F403
from drake_dmp.systems.builders import *  # noqa: F401,F403
from drake_dmp.systems import builders as _b, control as _c, dmp_system as _d, gpr_query as _g
from drake_dmp.systems import sources as _s, supervision as _u, vision as _v

__all__ = [*_c.__all__, *_d.__all__, *_g.__all__, *_s.__all__, *_u.__all__, *_v.__all__, *_b.__all__]
