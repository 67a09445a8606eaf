"""The paper's experiments as library functions; `scenarios/` holds their command lines."""

from pathlib import Path

__all__ = ["load_sized_config"]


def load_sized_config(schema, path, *, full: bool, required: bool = True):
    """A ``schema`` config dataclass from the YAML file ``path``.

    A file with ``quick`` and/or ``full`` entries gives the one selected by ``full``; any other
    file is the config itself. ``yaml_load_typed`` rejects unknown keys. A missing file is a
    ``FileNotFoundError`` if ``required``, else the built-in defaults (``schema.full()`` when
    ``full`` and the schema has it, else ``schema()``).
    """
    from pydrake.common.yaml import yaml_load, yaml_load_typed

    if path is None or not Path(path).is_file():
        if required:
            raise FileNotFoundError(f"no such config file: {path}")
        return schema.full() if full and hasattr(schema, "full") else schema()
    path = Path(path)
    data = yaml_load(filename=str(path)) or {}
    child = "full" if full else "quick"
    if isinstance(data, dict) and ("quick" in data or "full" in data):
        if child not in data:
            raise ValueError(f"{path} has no {child!r} entry (it has {sorted(data)})")
        return yaml_load_typed(schema=schema, filename=str(path), child_name=child)
    return yaml_load_typed(schema=schema, filename=str(path))
