"""The trajectory database: demonstrated movements with their task parameters (queries).

An :class:`Example` is one demonstration: the query ``q`` (m,), the sample times ``t`` (n,),
the positions ``y`` (n, dof), optional velocities ``yd`` and accelerations ``ydd`` and an
optional ``label`` (e.g. the primitive class, "left" or "right").

File format (``TrajectoryDatabase.save``), version 1: an ``.npz`` (no pickles) with

=================  =========================  ==============================================
key                shape                      meaning
=================  =========================  ==============================================
``__format__``     ()                         ``"drake_dmp.TrajectoryDatabase"``
``__version__``    ()                         1
``queries``        (E, m)                     one query per example
``offsets``        (E + 1,)                   example i owns samples offsets[i]:offsets[i+1]
``t``              (S,)                       all sample times, concatenated
``y``              (S, dof)                   all positions
``yd``, ``ydd``    (S, dof)                   derivatives (zeros where absent)
``has_yd``,        (E,) bool                  which examples carry yd / ydd
``has_ydd``
``labels``         (E,) unicode               labels ("" when none)
=================  =========================  ==============================================

Saving is atomic: an interrupted save never destroys an existing file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from drake_dmp._io import FormatError, atomic_save_npz, checked_array, load_npz
from drake_dmp._validate import check_samples as _check_samples, is_integer

__all__ = ["DatabaseError", "Example", "TrajectoryDatabase"]

FORMAT_NAME = "drake_dmp.TrajectoryDatabase"
FORMAT_VERSION = 1


class DatabaseError(ValueError):
    """Invalid example or database content; the message names the example and the problem."""


@dataclass(frozen=True, eq=False)
class Example:
    """One demonstrated movement. Validated on construction; arrays are stored read-only.

    Args:
        query: task parameters q (m,), e.g. the reach target p_WT (a scalar is m = 1; a 2-D
            query is an error, it is not flattened).
        t: strictly increasing sample times (n,), n >= 3 (need not start at 0), in s.
        y: positions (n, dof) (a 1-D y is one DOF; a (dof, n) y is an error that says to
            transpose it).
        yd, ydd: optional derivatives (n, dof), per s and per s^2.
        label: optional class name (a string).

    Every array must hold finite real numbers: complex, bool and string entries are rejected.
    """

    query: np.ndarray
    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray | None = None
    ydd: np.ndarray | None = None
    label: str = ""

    def __post_init__(self):
        try:
            q = np.asarray(self.query)
        except Exception as err:  # noqa: BLE001 - ragged sequences and odd objects
            raise DatabaseError(f"query must be an array of numbers, got {self.query!r}: {err}") from None
        if q.dtype.kind not in "fiu":
            raise DatabaseError(f"query must be an array of numbers, got {self.query!r} (dtype {q.dtype})")
        if q.ndim > 1:
            raise DatabaseError(f"query must be a vector (m,), got shape {q.shape}")
        q = np.array(q, dtype=float).reshape(-1)  # a scalar is a query of dimension 1
        if q.size == 0:
            raise DatabaseError("query is empty")
        if not np.all(np.isfinite(q)):
            raise DatabaseError(f"query[{int(np.argmax(~np.isfinite(q)))}] is not finite: {q}")
        try:
            _, y, yd, ydd = _check_samples(self.t, self.y, self.yd, self.ydd)
        except ValueError as err:
            raise DatabaseError(str(err)) from None
        if not isinstance(self.label, str):
            raise DatabaseError(f"label must be a string, got {self.label!r}")
        t = np.array(self.t, dtype=float, copy=True)
        arrays = {"query": q, "t": t, "y": np.array(y, copy=True),
                  "yd": None if yd is None else np.array(yd, copy=True),
                  "ydd": None if ydd is None else np.array(ydd, copy=True)}
        for name, arr in arrays.items():
            if arr is not None:
                arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "label", str(self.label))

    @property
    def n_samples(self) -> int:
        return self.t.shape[0]

    @property
    def dof(self) -> int:
        return self.y.shape[1]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


class TrajectoryDatabase(Sequence):
    """An immutable, validated sequence of :class:`Example` with equal dof and query dimension."""

    def __init__(self, examples: Iterable[Example]):
        if isinstance(examples, (Example, str, bytes)) or not hasattr(examples, "__iter__"):
            raise DatabaseError(f"TrajectoryDatabase: examples must be a sequence of Example, got "
                                f"{type(examples).__name__}")
        examples = list(examples)
        if not examples:
            raise DatabaseError("TrajectoryDatabase: examples is empty; a TrajectoryDatabase needs at least one example")
        for i, ex in enumerate(examples):
            if not isinstance(ex, Example):
                raise DatabaseError(f"example {i}: expected an Example, got {type(ex).__name__} (examples[{i}])")
        first = examples[0]
        for i, ex in enumerate(examples):
            if ex.dof != first.dof:
                raise DatabaseError(f"example {i}: has {ex.dof} DOF, but example 0 has {first.dof}")
            if ex.query.size != first.query.size:
                raise DatabaseError(f"example {i}: query has dimension {ex.query.size}, "
                                    f"but example 0 has {first.query.size}")
        self._examples = tuple(examples)
        self._queries = np.ascontiguousarray([ex.query for ex in examples])
        self._queries.setflags(write=False)

    @classmethod
    def from_arrays(cls, *, queries, t, y, yd=None, ydd=None, labels=None) -> "TrajectoryDatabase":
        """Build from per-example sequences; an invalid example is named by its index.

        ``queries`` (E, m) (a 1-D array is E queries of dimension 1); ``t``, ``y`` (and optional
        ``yd``, ``ydd``, ``labels``): length-E sequences of per-example arrays.
        """
        try:
            array = np.asarray(queries)
        except Exception:  # noqa: BLE001 - ragged sequences and odd objects
            raise DatabaseError(f"queries must be an (E, m) array of numbers, got {queries!r}") from None
        if array.dtype.kind not in "fiu" or array.ndim not in (1, 2):
            raise DatabaseError(f"queries must be an (E, m) array of numbers, got dtype {array.dtype}, "
                                f"shape {array.shape}")
        n = len(array)
        for name, seq in (("t", t), ("y", y), ("yd", yd), ("ydd", ydd), ("labels", labels)):
            if name in ("t", "y") and seq is None:
                raise DatabaseError(f"{name} is required: a sequence of {n} per-example arrays")
            if seq is not None and (isinstance(seq, str) or not hasattr(seq, "__len__")):
                raise DatabaseError(f"{name} must be a sequence of {n} per-example entries, got "
                                    f"{type(seq).__name__}")
            if seq is not None and len(seq) != n:
                hint = ""
                if array.ndim == 2 and array.shape[1] == len(seq):
                    hint = (f"; queries looks transposed (m x E = {array.shape}): pass queries.T, of shape "
                            f"(E, m) = {array.shape[::-1]}")
                raise DatabaseError(f"{name} has {len(seq)} entries but there are {n} queries{hint}")
        examples = []
        for i in range(n):
            try:
                examples.append(Example(query=queries[i], t=t[i], y=y[i],
                                        yd=None if yd is None else yd[i],
                                        ydd=None if ydd is None else ydd[i],
                                        label="" if labels is None else labels[i]))
            except DatabaseError as err:
                raise DatabaseError(f"example {i}: {err}") from None
        return cls(examples)

    # Sequence protocol.
    def __len__(self) -> int:
        return len(self._examples)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return TrajectoryDatabase(self._examples[index])
        return self._examples[self._index(index, "index")]

    def _index(self, index, where: str) -> int:
        if not (is_integer(index) and isinstance(index, (int, np.integer))):
            raise TypeError(f"TrajectoryDatabase: {where} must be an integer example index, got {index!r}")
        if not -len(self) <= index < len(self):
            raise IndexError(f"TrajectoryDatabase: {where} {index} is out of range for {len(self)} examples")
        return int(index)

    def __repr__(self) -> str:
        return (f"TrajectoryDatabase({len(self)} examples, dof={self.dof}, "
                f"query_dim={self.query_dim}, labels={sorted(set(self.labels))})")

    @property
    def dof(self) -> int:
        return self._examples[0].dof

    @property
    def query_dim(self) -> int:
        return self._queries.shape[1]

    @property
    def queries(self) -> np.ndarray:
        """All queries, (E, m), read-only."""
        return self._queries

    @property
    def labels(self) -> list[str]:
        return [ex.label for ex in self._examples]

    def subset(self, indices) -> "TrajectoryDatabase":
        """A database of the examples at ``indices`` (a sequence of integers, in that order)."""
        if is_integer(indices) or isinstance(indices, (str, bytes)) or not hasattr(indices, "__iter__"):
            raise TypeError(f"TrajectoryDatabase.subset: indices must be a sequence of example indices, "
                            f"got {indices!r}")
        chosen = [self._examples[self._index(i, "subset: indices[]")] for i in indices]
        if not chosen:
            raise DatabaseError("TrajectoryDatabase.subset: indices is empty; a database needs at least one example")
        return TrajectoryDatabase(chosen)

    def without(self, index: int) -> "TrajectoryDatabase":
        """All examples but one (for leave-one-out)."""
        index = range(len(self))[self._index(index, "without index")]
        return TrajectoryDatabase(self._examples[:index] + self._examples[index + 1:])

    def with_label(self, label: str) -> "TrajectoryDatabase":
        """The examples whose label equals ``label``."""
        if not isinstance(label, str):
            raise TypeError(f"TrajectoryDatabase.with_label: label must be a string, got {label!r}")
        chosen = [ex for ex in self._examples if ex.label == label]
        if not chosen:
            raise DatabaseError(f"no example has label {label!r}; labels are {sorted(set(self.labels))}")
        return TrajectoryDatabase(chosen)

    def save(self, path) -> Path:
        """Write the database atomically (see the module docstring for the format)."""
        lengths = [ex.n_samples for ex in self._examples]
        offsets = np.concatenate(([0], np.cumsum(lengths)))
        zeros = [np.zeros_like(ex.y) for ex in self._examples]
        arrays = {
            "queries": self._queries,
            "offsets": offsets,
            "t": np.concatenate([ex.t for ex in self._examples]),
            "y": np.concatenate([ex.y for ex in self._examples]),
            "yd": np.concatenate([z if ex.yd is None else ex.yd for ex, z in zip(self._examples, zeros)]),
            "ydd": np.concatenate([z if ex.ydd is None else ex.ydd for ex, z in zip(self._examples, zeros)]),
            "has_yd": np.array([ex.yd is not None for ex in self._examples]),
            "has_ydd": np.array([ex.ydd is not None for ex in self._examples]),
            "labels": np.array(self.labels, dtype=str),
        }
        return atomic_save_npz(path, arrays, format_name=FORMAT_NAME, version=FORMAT_VERSION)

    @classmethod
    def load(cls, path) -> "TrajectoryDatabase":
        """Read a database written by :meth:`save`; every example is validated again."""
        arrays, _ = load_npz(path, format_name=FORMAT_NAME, supported_versions={FORMAT_VERSION})
        required = ("queries", "offsets", "t", "y", "yd", "ydd", "has_yd", "has_ydd", "labels")
        missing = [key for key in required if key not in arrays]
        if missing:
            raise FormatError(f"{path}: missing arrays {missing}")
        layout = {"queries": ("real", 2), "offsets": ("int", 1), "t": ("real", 1), "y": ("real", 2),
                  "yd": ("real", 2), "ydd": ("real", 2), "has_yd": ("bool", 1),
                  "has_ydd": ("bool", 1), "labels": ("str", 1)}
        for key, (kind, ndim) in layout.items():
            checked_array(arrays, key, kind=kind, ndim=ndim, where=str(path))
        offsets = arrays["offsets"].astype(int)
        n = len(arrays["queries"])
        if offsets.shape != (n + 1,) or offsets[0] != 0 or offsets[-1] != len(arrays["t"]) \
                or np.any(np.diff(offsets) < 0):
            raise FormatError(f"{path}: inconsistent sample offsets for {n} examples")
        for key in ("has_yd", "has_ydd", "labels"):
            if arrays[key].shape != (n,):
                raise FormatError(f"{path}: '{key}' has shape {arrays[key].shape}, expected ({n},)")
        for key in ("y", "yd", "ydd"):
            if arrays[key].shape[0] != offsets[-1]:
                raise FormatError(f"{path}: '{key}' has shape {arrays[key].shape}, expected "
                                  f"({offsets[-1]}, dof)")
        for key in ("yd", "ydd"):
            if arrays[key].shape != arrays["y"].shape:
                raise FormatError(f"{path}: '{key}' has shape {arrays[key].shape}, expected the "
                                  f"shape of 'y' {arrays['y'].shape}")
        examples = []
        for i in range(n):
            s = slice(offsets[i], offsets[i + 1])
            try:
                examples.append(Example(
                    query=arrays["queries"][i], t=arrays["t"][s], y=arrays["y"][s],
                    yd=arrays["yd"][s] if arrays["has_yd"][i] else None,
                    ydd=arrays["ydd"][s] if arrays["has_ydd"][i] else None,
                    label=str(arrays["labels"][i])))
            except DatabaseError as err:
                raise DatabaseError(f"{path}: example {i}: {err}") from None
        return cls(examples)
