"""Atomic, versioned npz files shared by the database and the trained models."""

from __future__ import annotations

import errno
import os
import secrets
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["FormatError", "as_path", "atomic_save_npz", "atomic_write", "checked_array", "load_npz"]

# dtype kinds accepted for each kind of stored array (numpy dtype.kind codes).
_KINDS = {"real": "fiu", "int": "iu", "bool": "b", "str": "U"}
_KIND_NAMES = {"real": "a real number type", "int": "an integer type", "bool": "bool",
               "str": "a unicode string type"}


class FormatError(ValueError):
    """A file that is missing, truncated, of another format, or of an unknown version."""


def as_path(path, where: str = "path") -> Path:
    """``path`` (a str or os.PathLike, not empty) as a Path, else TypeError/ValueError naming ``where``."""
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{where} must be a file name (str or os.PathLike), got {type(path).__name__}: {path!r}")
    text = os.fspath(path)
    if not isinstance(text, str) or not text or "\0" in text:
        raise ValueError(f"{where} must be a non-empty file name without NUL characters, got {path!r}")
    return Path(text)


def _write_target(path: Path) -> Path:
    """Where writing ``path`` must go: the final target if ``path`` is a symlink (followed as
    ``open()`` follows it, also when the target does not exist yet), else ``path`` itself."""
    if not path.is_symlink():
        return path
    target = Path(os.path.realpath(path))
    if target.is_symlink():  # realpath gives up on a loop of links
        raise OSError(errno.ELOOP, f"cannot save to {path}: a loop of symbolic links", str(path))
    return target


def _temporary_name(target: Path) -> Path:
    """A fresh hidden name next to ``target`` that fits the file system's name limit."""
    token = secrets.token_hex(8)
    try:
        limit = os.pathconf(target.parent, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        limit = 255
    room = max(limit - len(f"..{token}.tmp"), 1)
    stem = os.fsencode(target.name)[:room].decode(errors="ignore") or "f"
    return target.parent / f".{stem}.{token}.tmp"


def atomic_write(path, write) -> Path:
    """Write a file with ``write(binary_file)`` without ever destroying an existing one.

    The data go to a temporary file in the same directory, are flushed to disk, and then
    replace ``path`` with ``os.replace`` (atomic on POSIX). If anything fails (including an
    interrupt), the temporary file is removed and the previous file at ``path`` is untouched.
    The new file gets the permissions of a plain ``open(path, "w")`` (0666 less the umask).

    A ``path`` that is a symbolic link is written through: its (final) target is replaced
    atomically, in the target's directory, and the link stays a link (as ``open(path, "w")``
    would do, without its truncate-then-write window). Names up to the file system's limit
    (255 bytes) work: the temporary name is shortened to fit. Returns ``path`` as given.
    """
    path = as_path(path)
    target = _write_target(path)
    if not target.parent.exists():
        raise FileNotFoundError(f"cannot save to {path}: directory {target.parent} does not exist")
    if target.is_dir():
        raise IsADirectoryError(f"cannot save to {path}: it is a directory")
    # Like tempfile.mkstemp (O_EXCL, random name) but with mode 0666 & ~umask, not 0600.
    tmp_name = str(_temporary_name(target))
    fd = os.open(tmp_name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except OSError:  # already gone, or not removable: the original error matters
            pass
        raise
    return path


def atomic_save_npz(path, arrays: dict, *, format_name: str, version: int) -> Path:
    """Write ``arrays`` to ``path`` as a versioned npz with :func:`atomic_write`."""
    payload = dict(arrays)
    payload["__format__"] = np.array(format_name)
    payload["__version__"] = np.array(version)
    return atomic_write(path, lambda f: np.savez(f, **payload))


def load_npz(path, *, format_name: str, supported_versions) -> tuple[dict, int]:
    """Load a file written by :func:`atomic_save_npz`; returns (arrays, version).

    Raises FileNotFoundError for a missing file and :class:`FormatError` for anything that is
    not a readable file of ``format_name`` in one of ``supported_versions`` (whatever numpy or
    zipfile raise on a truncated or corrupt file is reported as a FormatError).
    """
    path = as_path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory, not a {format_name} file")
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    try:
        with open(path, "rb") as f:
            data = np.load(f, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise FormatError(f"{path} holds a single .npy array, not an npz archive")
            with data:
                arrays = {key: data[key] for key in data.files}
    except FormatError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError) as err:
        raise FormatError(f"{path} is not a readable npz file (truncated or corrupt?): {err}") from err
    except Exception as err:  # e.g. NotImplementedError (a corrupt compression flag), MemoryError
        raise FormatError(f"{path} is not a readable npz file (truncated or corrupt?): "
                          f"{type(err).__name__}: {err}") from err
    if "__format__" not in arrays or "__version__" not in arrays:
        raise FormatError(f"{path} has no format header; it was not written by drake_dmp")
    fmt = arrays.pop("__format__")
    if fmt.shape != () or fmt.dtype.kind != "U":
        raise FormatError(f"{path}: '__format__' must be a string, got dtype {fmt.dtype}, "
                          f"shape {fmt.shape}")
    found = str(fmt)
    if found != format_name:
        raise FormatError(f"{path} holds a {found!r}, expected a {format_name!r}")
    raw_version = arrays.pop("__version__")
    if raw_version.shape != () or raw_version.dtype.kind not in "iu":
        raise FormatError(f"{path}: '__version__' must be an integer, got dtype {raw_version.dtype}, "
                          f"shape {raw_version.shape}")
    version = int(raw_version)
    if version not in supported_versions:
        raise FormatError(f"{path} has {format_name} format version {version}; this drake_dmp reads "
                          f"versions {sorted(supported_versions)}")
    return arrays, version


def checked_array(arrays, key: str, *, kind: str, ndim: int | None = None, where: str = "",
                  error=FormatError) -> np.ndarray:
    """``arrays[key]`` as an array, checked for presence, dtype kind and number of dimensions.

    ``kind``: "real" (float or integer), "int", "bool" or "str". Raises ``error`` (default
    :class:`FormatError`) naming ``where`` (e.g. the file) and the key.
    """
    prefix = f"{where}: " if where else ""
    if key not in arrays:
        raise error(f"{prefix}missing array '{key}'")
    value = np.asarray(arrays[key])
    if value.dtype.kind not in _KINDS[kind]:
        raise error(f"{prefix}'{key}' has dtype {value.dtype}, expected {_KIND_NAMES[kind]}")
    if ndim is not None and value.ndim != ndim:
        expected = "a scalar" if ndim == 0 else f"{ndim}-D"
        raise error(f"{prefix}'{key}' has shape {value.shape}, expected {expected}")
    return value
