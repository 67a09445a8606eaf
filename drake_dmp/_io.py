"""Atomic, versioned npz files shared by the database and the trained models."""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["FormatError", "atomic_save_npz", "load_npz"]


class FormatError(ValueError):
    """A file that is missing, truncated, of another format, or of an unknown version."""


def atomic_save_npz(path, arrays: dict, *, format_name: str, version: int) -> Path:
    """Write ``arrays`` to ``path`` as npz without ever destroying an existing file.

    The data go to a temporary file in the same directory, are flushed to disk, and then
    replace ``path`` with ``os.replace`` (atomic on POSIX). If anything fails, the temporary
    file is removed and the previous file at ``path`` is untouched.
    """
    path = Path(path)
    if not path.parent.exists():
        raise FileNotFoundError(f"cannot save to {path}: directory {path.parent} does not exist")
    payload = dict(arrays)
    payload["__format__"] = np.array(format_name)
    payload["__version__"] = np.array(version)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return path


def load_npz(path, *, format_name: str, supported_versions) -> tuple[dict, int]:
    """Load a file written by :func:`atomic_save_npz`; returns (arrays, version).

    Raises FileNotFoundError for a missing file and :class:`FormatError` for anything that is
    not a readable file of ``format_name`` in one of ``supported_versions``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as err:
        raise FormatError(f"{path} is not a readable npz file (truncated or corrupt?): {err}") from err
    if "__format__" not in arrays or "__version__" not in arrays:
        raise FormatError(f"{path} has no format header; it was not written by drake_dmp")
    found = str(arrays.pop("__format__"))
    if found != format_name:
        raise FormatError(f"{path} holds a {found!r}, expected a {format_name!r}")
    version = int(arrays.pop("__version__"))
    if version not in supported_versions:
        raise FormatError(f"{path} has {format_name} format version {version}; this drake_dmp reads "
                          f"versions {sorted(supported_versions)}")
    return arrays, version
