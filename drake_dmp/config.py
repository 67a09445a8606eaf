"""Configs from YAML: ``quick`` / ``full`` entries, typed by a dataclass (``yaml_load_typed``)."""

from pathlib import Path

from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed

__all__ = ["load_sized_config"]


def load_sized_config(schema, path, *, full: bool, required: bool = True):
    """A ``schema`` config dataclass from the YAML file ``path``.

    A file with ``quick`` and/or ``full`` entries gives the one selected by ``full``; any other
    file is the config itself. ``yaml_load_typed`` rejects unknown keys and wrong types; every
    such error is a ValueError that names the file (and the loader's message names the key). A
    missing file is a ``FileNotFoundError`` if ``required``, else the built-in defaults
    (``schema.full()`` when ``full`` and the schema has it, else ``schema()``).
    """
    if path is None or not Path(path).is_file():
        if required:
            raise FileNotFoundError(f"no such config file: {path}")
        return schema.full() if full and hasattr(schema, "full") else schema()
    path = Path(path)
    child = "full" if full else "quick"
    try:
        data = yaml_load(filename=str(path)) or {}
    except Exception as err:  # noqa: BLE001 - yaml's parser and scanner errors, RuntimeError
        raise ValueError(f"{path}: not readable YAML: {' '.join(str(err).split())}") from None
    sized = isinstance(data, dict) and ("quick" in data or "full" in data)
    if sized and child not in data:
        raise ValueError(f"{path} has no {child!r} entry (it has {sorted(data)})")
    try:
        if sized:
            return yaml_load_typed(schema=schema, filename=str(path), child_name=child)
        return yaml_load_typed(schema=schema, filename=str(path))
    except (RuntimeError, ValueError, TypeError) as err:
        message = " ".join(str(err).split())
        entry = data[child] if sized else data
        key = _failing_key(schema, entry) if isinstance(entry, dict) else None
        where = f"{path}: {schema.__name__}" + (f".{key}" if key else "")
        raise ValueError(f"{where}: {message}") from None


def _failing_key(schema, entry: dict):
    """The first top-level key of ``entry`` that does not load alone into ``schema`` (the key a
    type error is about; the loader's own message does not always name it), or None."""
    for key, value in entry.items():
        try:
            yaml_load_typed(schema=schema, data=yaml_dump({key: value}))
        except (RuntimeError, ValueError, TypeError):
            return key
    return None
