"""Files shipped inside the package: the robot models, the experiments' configs and the
example data, found through :mod:`importlib.resources` so that an installed wheel and an
editable checkout resolve them the same way.

    config_path("iiwa_switching")      # drake_dmp/configs/iiwa_switching.yaml
    data_path("arm3_demos.npz")        # the own-robot example's demonstrations
    scene_path("grasp_station")        # drake_dmp/scenes/grasp_station.yaml (a Drake scenario)
    models_dir()                       # the ROS package ``drake_dmp`` (package.xml, *.urdf)
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

__all__ = ["CONFIG_NAMES", "config_path", "config_text", "data_path", "models_dir", "scene_path"]

#: The experiments' shipped configs (``drake_dmp/configs/<name>.yaml``), each with ``quick``
#: and ``full`` entries.
CONFIG_NAMES = ("sim_generalization", "sim_drake_run", "hoap3_vision", "iiwa_switching")


def _package_file(package: str, *parts: str) -> Path:
    root = importlib.resources.files(package)
    path = Path(str(root.joinpath(*parts)))
    if not path.exists():
        raise FileNotFoundError(f"{'/'.join(parts)} is not in the installed package {package} "
                                f"(looked at {path}); reinstall drake_dmp")
    return path


def config_path(name: str) -> Path:
    """The shipped YAML config of experiment ``name`` (one of :data:`CONFIG_NAMES`)."""
    if name not in CONFIG_NAMES:
        raise ValueError(f"no shipped config {name!r}; the configs are {', '.join(CONFIG_NAMES)}")
    return _package_file("drake_dmp", "configs", f"{name}.yaml")


def config_text(name: str) -> str:
    """The text of :func:`config_path` (``drake-dmp config NAME`` prints it)."""
    return config_path(name).read_text(encoding="utf-8")


def scene_path(name: str) -> Path:
    """The shipped scenario ``drake_dmp/scenes/<name>.yaml`` (:func:`drake_dmp.station.load_scenario`)."""
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise ValueError(f"scene_path takes a bare scenario name, got {name!r}")
    return _package_file("drake_dmp", "scenes", f"{name}.yaml")


def data_path(name: str) -> Path:
    """A file of ``drake_dmp/data/`` (e.g. ``arm3_demos.npz``, the own-robot example's demonstrations)."""
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise ValueError(f"data_path takes a bare file name, got {name!r}")
    return _package_file("drake_dmp", "data", name)


def models_dir() -> Path:
    """The folder of the ROS/Drake package ``drake_dmp`` (``package.xml`` and the model files),
    installed as the package data ``drake_dmp.models``."""
    path = _package_file("drake_dmp.models", "package.xml")
    return path.parent
