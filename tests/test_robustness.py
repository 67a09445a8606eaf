"""Bad-input campaign through the public API and the configs (docs/ROBUSTNESS.md lists every case).

Each bad input must give a clear error (the exception type and a message naming what is wrong
and where) or a documented warning and a defined result, and no failed or interrupted save may
change the previous file. numpy, scipy and zipfile exception types must never leak out of the
loaders. Hypothesis generates the inputs (NaN at random positions, random truncation points and
flipped bits, random shapes); examples are few and the whole file runs in well under a minute.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import io
import os
import pkgutil
import re
import subprocess
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import drake_dmp as dd
from drake_dmp import _io, resources
from drake_dmp.gpr import GprWarning

from conftest import reach

REPO = Path(__file__).resolve().parents[1]
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
BAD_VALUES = st.sampled_from([np.nan, np.inf, -np.inf])
FILE_LOADERS = {"database": dd.TrajectoryDatabase.load, "mpg": dd.MPG.load}


# ---------------------------------------------------------------------------------------------
# Shared small data (built once; hypothesis tests cannot use function-scoped fixtures)


@functools.lru_cache(maxsize=None)
def small_db() -> dd.TrajectoryDatabase:
    """8 reaches to the corners of a 3 cm cube, 50 Hz samples (small files, fast fits)."""
    examples = []
    for k, q in enumerate(np.stack(np.meshgrid([0.30, 0.33], [-0.03, 0.0], [0.15, 0.18],
                                               indexing="ij"), -1).reshape(-1, 3)):
        t, y, yd, ydd = reach(q, dt=0.02)
        examples.append(dd.Example(query=q, t=t, y=y, yd=yd if k == 0 else None,
                                   ydd=ydd if k == 0 else None, label="right" if k % 2 else "left"))
    return dd.TrajectoryDatabase(examples)


@functools.lru_cache(maxsize=None)
def small_mpg() -> dd.MPG:
    return dd.MPG.fit(small_db(), n_basis=6)


@functools.lru_cache(maxsize=None)
def file_bytes(kind: str) -> bytes:
    """The bytes of a saved database / MPG model (saved to a throwaway buffer file)."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        obj = small_db() if kind == "database" else small_mpg()
        return obj.save(Path(tmp) / f"{kind}.npz").read_bytes()


def npz_arrays(kind: str) -> dict:
    with np.load(io.BytesIO(file_bytes(kind))) as data:
        return {key: data[key] for key in data.files}


def write_npz(path: Path, arrays: dict) -> Path:
    np.savez(path, **arrays)
    return path


def same_database(a: dd.TrajectoryDatabase, b: dd.TrajectoryDatabase) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x.label != y.label or (x.yd is None) != (y.yd is None) or (x.ydd is None) != (y.ydd is None):
            return False
        for name in ("query", "t", "y", "yd", "ydd"):
            u, v = getattr(x, name), getattr(y, name)
            if u is not None and not np.array_equal(u, v):
                return False
    return True


def load_as(kind: str, path: Path):
    return FILE_LOADERS[kind](path)


# =============================================================================================
# 1. Files: truncated, corrupt, foreign, tampered
# =============================================================================================


@pytest.mark.parametrize("kind", sorted(FILE_LOADERS))
@FAST
@given(data=st.data())
def test_random_truncation_is_a_format_error(kind, data, tmp_path_factory):
    blob = file_bytes(kind)
    cut = data.draw(st.integers(0, len(blob) - 1))
    path = tmp_path_factory.mktemp("cut") / "cut.npz"
    path.write_bytes(blob[:cut])
    with pytest.raises(dd.FormatError, match="npz|format header|missing|truncated"):
        load_as(kind, path)


@pytest.mark.parametrize("kind", sorted(FILE_LOADERS))
def test_every_truncation_point_on_a_coarse_grid_is_a_format_error(kind, tmp_path):
    blob = file_bytes(kind)
    path = tmp_path / "cut.npz"
    for cut in list(range(0, len(blob), 37)) + [len(blob) - 1, len(blob) - 22]:
        path.write_bytes(blob[:cut])
        with pytest.raises(dd.FormatError):
            load_as(kind, path)


@pytest.mark.parametrize("kind", sorted(FILE_LOADERS))
@FAST
@given(data=st.data())
def test_flipped_bit_is_detected_or_harmless(kind, data, tmp_path_factory):
    """A flipped bit anywhere gives FormatError/DatabaseError, or (in zip metadata the CRC does
    not cover, e.g. timestamps) a file whose content is unchanged -- never another exception."""
    blob = bytearray(file_bytes(kind))
    i = data.draw(st.integers(0, len(blob) - 1))
    blob[i] ^= 1 << data.draw(st.integers(0, 7))
    path = tmp_path_factory.mktemp("flip") / "flip.npz"
    path.write_bytes(bytes(blob))
    try:
        loaded = load_as(kind, path)
    except (dd.FormatError, dd.DatabaseError):
        return
    if kind == "database":
        assert same_database(loaded, small_db())
    else:
        q = small_db()[3].query + 0.005
        np.testing.assert_array_equal(loaded.query_vector(q), small_mpg().query_vector(q))


@pytest.mark.parametrize("kind", sorted(FILE_LOADERS))
@pytest.mark.parametrize("field_offset, value", [(10, 99), (8, 1 << 6), (8, 1 << 5), (6, 109)],
                         ids=["unknown compression method", "strong encryption flag",
                              "patched data flag", "zip version 10.9"])
def test_corrupt_zip_header_fields_are_format_errors(kind, field_offset, value, tmp_path):
    """Regression: these made zipfile raise NotImplementedError straight out of load()."""
    blob = bytearray(file_bytes(kind))
    central = blob.index(b"PK\x01\x02")  # the first central-directory entry
    blob[central + field_offset:central + field_offset + 2] = value.to_bytes(2, "little")
    path = tmp_path / "bad.npz"
    path.write_bytes(bytes(blob))
    with pytest.raises(dd.FormatError, match="not a readable npz file"):
        load_as(kind, path)


@pytest.mark.parametrize("kind", sorted(FILE_LOADERS))
def test_non_npz_files(kind, tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_as(kind, tmp_path / "missing.npz")
    with pytest.raises(IsADirectoryError, match="is a directory"):
        load_as(kind, tmp_path)
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "text.npz").write_text("queries,t,y\n1,2,3\n")
    np.save(tmp_path / "array.npy", np.zeros(3))
    cases = {"empty.npz": "not a readable npz", "text.npz": "not a readable npz",
             "array.npy": "single .npy array"}
    for name, message in cases.items():
        with pytest.raises(dd.FormatError, match=message):
            load_as(kind, tmp_path / name)
    write_npz(tmp_path / "foreign.npz", {"a": np.zeros(3)})
    with pytest.raises(dd.FormatError, match="no format header"):
        load_as(kind, tmp_path / "foreign.npz")


def test_model_file_to_database_loader_and_vice_versa(tmp_path):
    (tmp_path / "m.npz").write_bytes(file_bytes("mpg"))
    (tmp_path / "db.npz").write_bytes(file_bytes("database"))
    with pytest.raises(dd.FormatError, match="holds a 'drake_dmp.MPG', expected a 'drake_dmp.TrajectoryDatabase'"):
        dd.TrajectoryDatabase.load(tmp_path / "m.npz")
    with pytest.raises(dd.FormatError, match="holds a 'drake_dmp.TrajectoryDatabase', expected a 'drake_dmp.MPG'"):
        dd.MPG.load(tmp_path / "db.npz")


@pytest.mark.parametrize("kind", sorted(FILE_LOADERS))
@pytest.mark.parametrize("header, value, message", [
    ("__version__", np.array("1"), "'__version__' must be an integer"),
    ("__version__", np.array(1.0), "'__version__' must be an integer"),
    ("__version__", np.array([1, 1]), "'__version__' must be an integer"),
    ("__version__", np.array(7), "format version 7"),
    ("__format__", np.array(["drake_dmp.MPG"]), "'__format__' must be a string"),
    ("__format__", np.array(3), "'__format__' must be a string"),
])
def test_bad_format_header(kind, header, value, message, tmp_path):
    arrays = npz_arrays(kind)
    arrays[header] = value
    with pytest.raises(dd.FormatError, match=message):
        load_as(kind, write_npz(tmp_path / "h.npz", arrays))


def _zip_without(blob: bytes, member: str) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(blob)) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if info.filename != member:
                dst.writestr(info, src.read(info.filename))
    return out.getvalue()


@pytest.mark.parametrize("kind, member, message", [
    *[("database", f"{k}.npy", rf"missing arrays \['{k}'\]")
      for k in ("queries", "offsets", "t", "y", "yd", "ydd", "has_yd", "has_ydd", "labels")],
    ("database", "__version__.npy", "no format header"),
    ("mpg", "__format__.npy", "no format header"),
    ("mpg", "n_basis.npy", "missing array 'n_basis'"),
    ("mpg", "dof.npy", "missing array 'dof'"),
    ("mpg", "dmp_config.npy", "missing array 'dmp_config'"),
    ("mpg", "gpr.z.npy", "GPR arrays lack 'z'"),
    ("mpg", "gpr.cholesky.npy", "GPR arrays lack 'cholesky'"),
])
def test_zip_with_a_missing_member(kind, member, message, tmp_path):
    blob = file_bytes(kind)
    with zipfile.ZipFile(io.BytesIO(blob)) as z:
        assert member in z.namelist()
    path = tmp_path / "partial.npz"
    path.write_bytes(_zip_without(blob, member))
    with pytest.raises(dd.FormatError, match=message):
        load_as(kind, path)


def _db_tamper_cases():
    a = npz_arrays("database")
    E, S = a["queries"].shape[0], a["t"].shape[0]
    return [
        ("queries", a["queries"].astype(str), "'queries' has dtype <U32, expected a real number type"),
        ("queries", a["queries"] + 1j, "'queries' has dtype complex128"),
        ("queries", a["queries"][:, 0], r"'queries' has shape \(8,\), expected 2-D"),
        ("queries", np.array(1.0), r"'queries' has shape \(\), expected 2-D"),
        ("offsets", a["offsets"].astype(float) + 0.5, "'offsets' has dtype float64, expected an integer type"),
        ("offsets", a["offsets"][None], "'offsets' has shape"),
        ("offsets", a["offsets"][:-1], "inconsistent sample offsets"),
        ("offsets", a["offsets"][::-1].copy(), "inconsistent sample offsets"),
        ("t", np.array(0.5), r"'t' has shape \(\), expected 1-D"),
        ("t", a["t"][:, None], r"'t' has shape \(%d, 1\), expected 1-D" % S),
        ("t", a["t"].astype(str), "'t' has dtype"),
        ("y", a["y"][:, 0], "'y' has shape"),
        ("y", a["y"] > 0.1, "'y' has dtype bool"),
        ("y", a["y"][:-1], r"'y' has shape \(%d, 3\), expected \(%d, dof\)" % (S - 1, S)),
        ("yd", a["yd"][:, :2], r"'yd' has shape \(%d, 2\), expected the shape of 'y'" % S),
        ("ydd", a["ydd"].astype(object), "not a readable npz|'ydd' has dtype object"),
        ("has_yd", np.array(["True"] * E), "'has_yd' has dtype <U4, expected bool"),
        ("has_ydd", np.ones(E), "'has_ydd' has dtype float64, expected bool"),
        ("has_yd", np.array(True), r"'has_yd' has shape \(\)"),
        ("has_yd", np.ones(E + 1, bool), r"'has_yd' has shape \(9,\), expected \(8,\)"),
        ("labels", np.arange(E), "'labels' has dtype int64, expected a unicode string type"),
        ("labels", a["labels"][:, None], "'labels' has shape"),
    ]


@pytest.mark.parametrize("key, value, message", _db_tamper_cases(),
                         ids=lambda v: v if isinstance(v, str) and len(v) < 12 else None)
def test_database_arrays_of_wrong_dtype_or_shape(key, value, message, tmp_path):
    arrays = npz_arrays("database")
    arrays[key] = value
    path = write_npz(tmp_path / "db.npz", arrays)
    with pytest.raises(dd.FormatError, match=message) as info:
        dd.TrajectoryDatabase.load(path)
    assert str(path) in str(info.value)


@FAST
@given(data=st.data())
def test_non_finite_sample_in_a_database_file_names_path_example_and_index(data, tmp_path_factory):
    arrays = npz_arrays("database")
    key = data.draw(st.sampled_from(["t", "y", "queries"]))
    value = data.draw(BAD_VALUES)
    offsets = arrays["offsets"]
    example = data.draw(st.integers(0, len(offsets) - 2))
    arrays[key] = arrays[key].copy()
    if key == "queries":
        j = data.draw(st.integers(0, 2))
        arrays[key][example, j] = value
        pattern = rf"example {example}: query\[{j}\] is not finite"
    else:
        sample = data.draw(st.integers(0, offsets[example + 1] - offsets[example] - 1))
        if key == "t":
            arrays[key][offsets[example] + sample] = value
            pattern = rf"example {example}: t\[{sample}\] is not finite"
        else:
            j = data.draw(st.integers(0, 2))
            arrays[key][offsets[example] + sample, j] = value
            pattern = rf"example {example}: y\[{sample}, {j}\] is not finite"
    path = write_npz(tmp_path_factory.mktemp("nan") / "db.npz", arrays)
    with pytest.raises(dd.DatabaseError, match=re.escape(str(path)) + ": " + pattern):
        dd.TrajectoryDatabase.load(path)


def _mpg_tamper_cases():
    a = npz_arrays("mpg")
    n, p = a["gpr.z"].shape
    upper = a["gpr.cholesky"].T.copy()
    return [
        ("n_basis", np.array("6"), "'n_basis' has dtype <U1, expected an integer type"),
        ("n_basis", np.array([6, 6]), r"'n_basis' has shape \(2,\), expected a scalar"),
        ("n_basis", np.array(6.5), "'n_basis' has dtype float64"),
        ("n_basis", np.array(1), "n_basis must be an integer >= 2, got 1"),
        ("n_basis", np.array(7), "the GPR predicts %d values, but n_basis=7" % p),
        ("dof", np.array(0), "dof must be an integer >= 1, got 0"),
        ("dmp_config", np.array([48.0, 12.0]), r"'dmp_config' has shape \(2,\), expected \(3,\)"),
        ("dmp_config", np.array(2.0), r"'dmp_config' has shape \(\), expected 1-D"),
        ("dmp_config", np.array([-48.0, 12.0, 2.0]), "DmpConfig.alpha_z must be a positive finite number"),
        ("gpr.gpr_format_version", np.array("1"), "'gpr_format_version' has dtype"),
        ("gpr.gpr_format_version", np.array(2), "GPR arrays have format version 2"),
        ("gpr.x_train", a["gpr.x_train"][:, 0], r"'x_train' has shape \(%d,\), expected 2-D" % n),
        ("gpr.x_train", a["gpr.x_train"][:, :2], r"'length_scales' has shape \(3,\), expected \(2,\)"),
        ("gpr.length_scales", a["gpr.length_scales"][None], "'length_scales' has shape"),
        ("gpr.length_scales", -a["gpr.length_scales"], r"length_scales\[0\] = .* must be finite and > 0"),
        ("gpr.sigma_f", np.array([1.0, 2.0]), r"'sigma_f' has shape \(2,\), expected a scalar"),
        ("gpr.sigma_f", np.array("x"), "'sigma_f' has dtype"),
        ("gpr.sigma_n", np.array(-1.0), "sigma_n = -1.0 must be finite and >= 0"),
        ("gpr.jitter", np.array(np.nan), "jitter.* is nan"),
        ("gpr.jitter", np.array(-1.0), "'jitter' = -1.0 must be >= 0"),
        ("gpr.cholesky", np.zeros_like(a["gpr.cholesky"]), "'cholesky' is not a lower-triangular factor"),
        ("gpr.cholesky", upper, "'cholesky' is not a lower-triangular factor"),
        ("gpr.cholesky", a["gpr.cholesky"][:-1], r"'cholesky' has shape \(%d, %d\), expected \(%d, %d\)"
         % (n - 1, n, n, n)),
        ("gpr.z", a["gpr.z"][:, 0], r"'z' has shape \(%d,\), expected 2-D" % n),
        ("gpr.z", a["gpr.z"].astype(str), "'z' has dtype"),
        ("gpr.z", np.where(np.arange(n * p).reshape(n, p) == p + 3, np.inf, a["gpr.z"]),
         r"z\[1, 3\] is inf"),
        ("gpr.y_mean", a["gpr.y_mean"][:-1], r"'y_mean' has shape \(%d,\), expected \(%d,\)" % (p - 1, p)),
        ("gpr.y_std", 0 * a["gpr.y_std"], r"'y_std'\[0\] = 0.0 must be > 0"),
        ("gpr.constant_outputs", a["gpr.constant_outputs"].astype(int), "'constant_outputs' has dtype"),
        ("gpr.y_standardized", a["gpr.y_standardized"].T.copy(), "'y_standardized' has shape"),
        ("gpr.output_names", np.array(["a", "b"]), "'output_names' has 2 entries"),
    ]


@pytest.mark.parametrize("key, value, message", _mpg_tamper_cases(),
                         ids=lambda v: v if isinstance(v, str) and len(v) < 24 else None)
def test_mpg_arrays_of_wrong_dtype_shape_or_value(key, value, message, tmp_path):
    arrays = npz_arrays("mpg")
    arrays[key] = value
    path = write_npz(tmp_path / "m.npz", arrays)
    with pytest.raises(dd.FormatError, match="incomplete or inconsistent MPG model: .*" + message):
        dd.MPG.load(path)


def test_gpr_from_arrays_names_the_wrong_key():
    """Regression: a 1-D 'z' was reported as "'length_scales' has shape (3,), expected (3,)"."""
    arrays = small_mpg().gpr.to_arrays()
    arrays["z"] = arrays["z"][:, 0]
    with pytest.raises(ValueError, match=r"'z' has shape \(8,\), expected 2-D"):
        dd.GPR.from_arrays(arrays)


# =============================================================================================
# 2. Saves: a failed or interrupted save leaves the previous file byte-identical
# =============================================================================================


class _Boom(Exception):
    pass


def _fail_during_write(monkeypatch, exc):
    real = np.savez

    def partial_savez(file, **arrays):
        buffer = io.BytesIO()
        real(buffer, **arrays)
        file.write(buffer.getvalue()[: len(buffer.getvalue()) // 2])  # half the archive, then fail
        raise exc

    monkeypatch.setattr(np, "savez", partial_savez)


def _fail_during_fsync(monkeypatch, exc):
    def fsync(fd):
        raise exc

    monkeypatch.setattr(_io.os, "fsync", fsync)


def _fail_during_replace(monkeypatch, exc):
    def replace(src, dst):
        raise exc

    monkeypatch.setattr(_io.os, "replace", replace)


def _fail_during_flush(monkeypatch, exc):
    real_fdopen = os.fdopen

    class Failing(io.BufferedWriter):
        def flush(self):
            raise exc

    def fdopen(fd, mode="r", *args, **kwargs):
        return Failing(io.FileIO(fd, "wb"))

    monkeypatch.setattr(_io.os, "fdopen", fdopen)
    assert real_fdopen is not fdopen


FAILURE_POINTS = {"write": _fail_during_write, "flush": _fail_during_flush,
                  "fsync": _fail_during_fsync, "replace": _fail_during_replace}


@pytest.mark.parametrize("kind", sorted(FILE_LOADERS))
@pytest.mark.parametrize("point", sorted(FAILURE_POINTS))
@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()],
                         ids=["OSError", "KeyboardInterrupt"])
def test_failed_or_interrupted_save_keeps_the_previous_file(kind, point, exc, tmp_path, monkeypatch):
    path = tmp_path / f"{kind}.npz"
    original = small_db() if kind == "database" else small_mpg()
    original.save(path)
    before = path.read_bytes()
    replacement = small_db()[:3] if kind == "database" else dd.MPG.fit(small_db()[:4], n_basis=4)
    FAILURE_POINTS[point](monkeypatch, exc)
    with pytest.raises(type(exc)):
        replacement.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == [path.name]  # no temporary file left behind
    load_as(kind, path)
    replacement.save(path)  # and the next save works
    assert path.read_bytes() != before and sorted(os.listdir(tmp_path)) == [path.name]


def test_save_into_a_missing_directory_and_onto_a_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        small_mpg().save(tmp_path / "no" / "m.npz")
    (tmp_path / "taken").mkdir()
    with pytest.raises(IsADirectoryError):
        small_db().save(tmp_path / "taken")
    assert sorted(os.listdir(tmp_path)) == ["taken"] and not os.listdir(tmp_path / "taken")


def test_saved_file_has_the_usual_permissions(tmp_path):
    """Regression: files were created by mkstemp with mode 0600 and kept it after the rename."""
    old = os.umask(0o022)
    try:
        path = small_db().save(tmp_path / "db.npz")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644


# =============================================================================================
# 3. Demonstrations, DMPs: NaN/inf anywhere, shapes, lengths, durations
# =============================================================================================


@st.composite
def demonstration_with_one_bad_value(draw):
    n = draw(st.integers(3, 12))
    dof = draw(st.integers(1, 4))
    t = np.cumsum(np.full(n, 0.01))
    arrays = {"t": t, "y": np.sin(t)[:, None] * np.arange(1, dof + 1),
              "yd": np.ones((n, dof)), "ydd": np.zeros((n, dof))}
    field = draw(st.sampled_from(["t", "y", "yd", "ydd"]))
    value = draw(BAD_VALUES)
    i = draw(st.integers(0, n - 1))
    arrays[field] = arrays[field].copy()
    if field == "t":
        arrays[field][i] = value
        index = f"[{i}]"
    else:
        j = draw(st.integers(0, dof - 1))
        arrays[field][i, j] = value
        index = f"[{i}, {j}]"
    return arrays, field, index


@FAST
@given(case=demonstration_with_one_bad_value())
def test_non_finite_sample_is_named_by_field_and_index(case):
    arrays, field, index = case
    pattern = re.escape(f"{field}{index} is not finite")
    with pytest.raises(dd.DatabaseError, match=pattern):
        dd.Example(query=[0.1, 0.2], **arrays)
    with pytest.raises(ValueError, match=pattern):
        dd.fit_dmp(n_basis=5, **arrays)
    if field in ("t", "y"):
        with pytest.raises(ValueError, match="estimate_derivatives: " + pattern):
            dd.estimate_derivatives(arrays["t"], arrays["y"])
    with pytest.raises(dd.DatabaseError, match=re.escape(f"example 1: {field}{index} is not finite")):
        good = {k: np.linspace(0, 1, 3)[:, None] * np.ones(arrays["y"].shape[1]) for k in ("y",)}
        dd.TrajectoryDatabase.from_arrays(
            queries=[[0.0], [1.0]], t=[np.arange(3.0), arrays["t"]], y=[good["y"], arrays["y"]],
            yd=[np.zeros_like(good["y"]), arrays["yd"]], ydd=[np.zeros_like(good["y"]), arrays["ydd"]])


@FAST
@given(m=st.integers(1, 5), data=st.data())
def test_non_finite_query_entry_is_named(m, data):
    q = np.linspace(0.1, 0.5, m)
    i = data.draw(st.integers(0, m - 1))
    q[i] = data.draw(BAD_VALUES)
    with pytest.raises(dd.DatabaseError, match=re.escape(f"query[{i}] is not finite")):
        dd.Example(query=q, t=[0, 1, 2], y=[0, 1, 2])


@pytest.mark.parametrize("n", [0, 1, 2])
def test_zero_length_and_too_short_demonstrations(n):
    t, y = np.arange(n) * 0.1, np.zeros((n, 2))
    with pytest.raises(dd.DatabaseError, match=f"at least 3 samples, got {n}"):
        dd.Example(query=[0.0], t=t, y=y)
    with pytest.raises(ValueError, match=f"at least 3 samples, got {n}"):
        dd.fit_dmp(t, y, n_basis=5)
    with pytest.raises(ValueError, match=f"estimate_derivatives: a demonstration needs at least 3 samples, got {n}"):
        dd.estimate_derivatives(t, y)
    with pytest.raises(ValueError, match=f"estimate_derivatives: a demonstration needs at least 3 samples, got {n}"):
        dd.estimate_derivatives(t, y, method="savgol")
    if n:
        with pytest.raises(ValueError, match="trajectory_error: the reference trajectory: .*at least 3"):
            dd.trajectory_error(small_mpg().query(small_db()[0].query), t, np.zeros((n, 3)))


@pytest.mark.parametrize("kwargs, message", [
    (dict(t=np.zeros((5, 1)), y=np.zeros((5, 2))), r"t must be 1-D \(n samples\), got shape \(5, 1\)"),
    (dict(t=np.arange(5.0), y=np.zeros((5, 2, 1))), r"y must have shape \(n, dof\), got shape \(5, 2, 1\)"),
    (dict(t=np.arange(5.0), y=np.zeros((4, 2))), "y has 4 samples but t has 5"),
    (dict(t=np.arange(5.0), y=np.zeros((5, 0))), "y must have at least one DOF column"),
    (dict(t=np.arange(5.0), y=np.zeros((5, 2)), yd=np.zeros((5, 3))), r"yd must have the shape of y \(5, 2\), got \(5, 3\)"),
    (dict(t=np.array([0, 1, 1, 2.0]), y=np.zeros((4, 1))),
     r"times must be strictly increasing: t\[2\] = 1.0 <= t\[1\] = 1.0"),
    (dict(t=np.array([0, 2, 1, 3.0]), y=np.zeros((4, 1))),
     r"times must be strictly increasing: t\[2\] = 1.0 <= t\[1\] = 2.0"),
])
def test_demonstration_shapes_and_times(kwargs, message):
    with pytest.raises(ValueError, match=message):
        dd.fit_dmp(n_basis=4, **kwargs)
    if "yd" not in kwargs:
        with pytest.raises(ValueError, match="estimate_derivatives: " + message):
            dd.estimate_derivatives(kwargs["t"], kwargs["y"])
    with pytest.raises(dd.DatabaseError, match=message):
        dd.Example(query=[1.0], **kwargs)


@pytest.mark.parametrize("value", [1, 0, -3, 2.5, np.nan, np.inf, None, "6", True, np.float64(1.0)],
                         ids=repr)
def test_bad_n_basis_everywhere(value):
    """Regression: MPG.fit blamed "example 0", nan/inf/None leaked int() errors, 5.5 became 5."""
    t, y = np.linspace(0, 1, 20), np.linspace(0, 1, 20)
    pattern = re.escape(f"n_basis must be an integer >= 2, got {value!r}")
    with pytest.raises(ValueError, match=pattern):
        dd.fit_dmp(t, y, n_basis=value)
    with pytest.raises(ValueError, match="^" + pattern):
        dd.MPG.fit(small_db(), n_basis=value)
    with pytest.raises(ValueError, match=pattern):
        dd.RTG.fit(small_db(), n_basis=value)
    with pytest.raises(ValueError, match=pattern):
        dd.basis_centers_widths(value)
    with pytest.raises(ValueError, match="leave_one_out: every " + pattern):
        dd.leave_one_out(small_db(), n_basis=[6, value])
    from drake_dmp.systems import DmpSystem
    with pytest.raises(ValueError, match="DmpSystem: " + pattern):
        DmpSystem(n_basis=value, dof=3)


@FAST
@given(data=st.data())
def test_non_finite_dmp_parameter_is_named(data):
    n_basis, dof = data.draw(st.integers(2, 6)), data.draw(st.integers(1, 3))
    w, g, y0 = np.ones((n_basis, dof)), np.zeros(dof), np.zeros(dof)
    field = data.draw(st.sampled_from(["w", "g", "y0"]))
    arrays = {"w": w, "g": g, "y0": y0}
    if field == "w":
        i, j = data.draw(st.integers(0, n_basis - 1)), data.draw(st.integers(0, dof - 1))
        w[i, j], index, flat = data.draw(BAD_VALUES), f"[{i}, {j}]", 1 + 2 * dof + i * dof + j
    else:
        i = data.draw(st.integers(0, dof - 1))
        arrays[field][i], index = data.draw(BAD_VALUES), f"[{i}]"
        flat = 1 + i + (dof if field == "y0" else 0)
    with pytest.raises(ValueError, match=re.escape(f"DmpParams.{field}{index} is not finite")):
        dd.DmpParams(tau=1.0, **arrays)
    vector = np.concatenate(([1.0], g, y0, w.ravel()))
    message = re.escape(f"DMP parameter vector[{flat}] ({field}{index}) is not finite")
    with pytest.raises(ValueError, match=message):
        dd.DmpParams.from_vector(vector, n_basis=n_basis, dof=dof)
    with pytest.raises(ValueError, match=message):
        dd.DmpParams._from_trusted_vector(vector, n_basis=n_basis, dof=dof, config=dd.DmpConfig())


@pytest.mark.parametrize("tau, message", [
    (0.0, "must be a positive finite duration, got 0.0"), (-1.0, "must be a positive finite duration, got -1.0"),
    (np.nan, "must be a positive finite duration, got nan"), (np.inf, "must be a positive finite duration, got inf"),
    (None, "must be a positive finite duration, got None"),
    ("1 s", "must be a positive finite duration, got '1 s'"),
    (np.array([1.0, 2.0]), r"must be a scalar duration, got shape \(2,\)"),
])
def test_bad_dmp_duration(tau, message):
    with pytest.raises(ValueError, match="DmpParams.tau " + message):
        dd.DmpParams(w=np.zeros((3, 1)), g=[0.0], y0=[0.0], tau=tau)


@pytest.mark.parametrize("kwargs, message", [
    (dict(w=np.zeros(3), g=[0.0], y0=[0.0]), r"DmpParams.w must have shape \(n_basis, dof\), got shape \(3,\)"),
    (dict(w=np.zeros((1, 2)), g=[0.0, 0], y0=[0.0, 0]), r"w rows \(n_basis\) must be an integer >= 2, got 1"),
    (dict(w=np.zeros((3, 0)), g=[], y0=[]), "at least one DOF column"),
    (dict(w=np.zeros((3, 2)), g=[0.0], y0=[0.0, 0]), r"DmpParams.g must have shape \(2,\) to match w, got \(1,\)"),
    (dict(w=np.zeros((3, 2)), g=[0.0, 0], y0=[0.0, 0, 0]), r"DmpParams.y0 must have shape \(2,\) to match w, got \(3,\)"),
    (dict(w=np.zeros((3, 2)), g=[0.0, 0], y0=[0.0, 0], config="fast"), "DmpParams.config must be a DmpConfig, got str"),
])
def test_dmp_params_shapes(kwargs, message):
    with pytest.raises(ValueError, match=message):
        dd.DmpParams(tau=1.0, **kwargs)


@FAST
@given(n_basis=st.integers(2, 8), dof=st.integers(1, 4), delta=st.integers(-5, 5).filter(bool))
def test_parameter_vector_of_the_wrong_size(n_basis, dof, delta):
    size = 1 + 2 * dof + n_basis * dof
    vector = np.ones(max(size + delta, 0))
    with pytest.raises(ValueError, match=f"n_basis={n_basis}, dof={dof} must have {size} entries, "
                                         f"got {vector.size}"):
        dd.DmpParams.from_vector(vector, n_basis=n_basis, dof=dof)
    mpg = small_mpg()
    vector = np.ones(max(mpg.param_size + delta, 0))
    with pytest.raises(ValueError, match=re.escape(f"must have shape ({mpg.param_size},) for n_basis=6, "
                                                   f"dof=3, got ({vector.size},)")):
        mpg.params_from_vector(vector)


@pytest.mark.parametrize("config, message", [
    (dict(alpha_z=0.0), "DmpConfig.alpha_z must be a positive finite number, got 0.0"),
    (dict(beta_z=-12.0), "DmpConfig.beta_z must be a positive finite number"),
    (dict(alpha_x=np.nan), "DmpConfig.alpha_x must be a positive finite number, got nan"),
    (dict(alpha_x="2"), "DmpConfig.alpha_x must be a positive finite number, got '2'"),
])
def test_bad_dmp_config(config, message):
    with pytest.raises(ValueError, match=message):
        dd.DmpConfig(**config)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt=0.0), "rollout: dt must be positive and finite, got 0.0"),
    (dict(dt=-0.002), "rollout: dt must be positive and finite, got -0.002"),
    (dict(dt=np.nan), "rollout: dt must be positive and finite, got nan"),
    (dict(dt="2 ms"), "rollout: dt must be positive and finite, got '2 ms'"),
    (dict(duration=-1.0), "rollout: duration must be non-negative and finite, got -1.0"),
    (dict(duration=np.inf), "rollout: duration must be non-negative and finite, got inf"),
    (dict(y0=[0.0, 0.0]), r"y0 must have shape \(3,\), got \(2,\)"),
    (dict(y0=[0.0, np.nan, 0.0]), r"y0\[1\] is not finite"),
    (dict(goal=[0.0, 0.0, -np.inf]), r"goal\[2\] is not finite"),
])
def test_bad_rollout_arguments(kwargs, message):
    params = small_mpg().query(small_db()[0].query)
    with pytest.raises(ValueError, match=message):
        dd.rollout(params, **kwargs)


def test_zero_duration_rollout_is_the_start_sample():
    params = small_mpg().query(small_db()[0].query)
    t, y, yd, ydd = dd.rollout(params, duration=0.0)
    assert t.tolist() == [0.0]
    np.testing.assert_array_equal(y[0], params.y0)
    np.testing.assert_array_equal(yd[0], 0.0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(ridge=np.nan), "ridge must be finite and >= 0, got nan"),
    (dict(ridge=-1e-3), "ridge must be finite and >= 0, got -0.001"),
    (dict(derivative_method="spline"), "unknown method 'spline'"),
    (dict(config=dd.DmpConfig(), n_basis=3, derivative_method="savgol"), "too few for a Savitzky-Golay"),
])
def test_bad_fit_options(kwargs, message):
    t = np.linspace(0, 1, 5)
    kwargs = {"n_basis": 4, **kwargs}
    with pytest.raises(ValueError, match=message):
        dd.fit_dmp(t, t ** 2, **kwargs)


def test_basis_with_a_non_positive_phase_constant():
    for alpha_x in (0.0, -2.0, np.nan):
        with pytest.raises(ValueError, match="alpha_x must be a positive finite number"):
            dd.basis_centers_widths(5, alpha_x=alpha_x)


# =============================================================================================
# 4. GPR, MPG, RTG: NaN/inf, wrong dimensions, duplicates, far queries, hyperparameters
# =============================================================================================


@FAST
@given(n=st.integers(2, 8), m=st.integers(1, 3), p=st.integers(1, 3), data=st.data())
def test_gpr_fit_names_the_non_finite_entry(n, m, p, data):
    X, Y = np.arange(n * m, dtype=float).reshape(n, m), np.ones((n, p))
    which = data.draw(st.sampled_from(["X", "Y"]))
    A = X if which == "X" else Y
    i, j = data.draw(st.integers(0, n - 1)), data.draw(st.integers(0, A.shape[1] - 1))
    value = data.draw(BAD_VALUES)
    A[i, j] = value
    word = "nan" if np.isnan(value) else ("inf" if value > 0 else "-inf")
    with pytest.raises(ValueError, match=re.escape(f"{which}[{i}, {j}] is {word} (row {i} of {which})")):
        dd.GPR.fit(X, Y, n_restarts=0)


@FAST
@given(data=st.data())
def test_query_names_the_non_finite_entry(data):
    mpg = small_mpg()
    q = small_db()[2].query.copy()
    i = data.draw(st.integers(0, 2))
    q[i] = data.draw(BAD_VALUES)
    pattern = re.escape(f"query q[{i}] is not finite")
    for call in (mpg.query, mpg.query_vector, mpg.normalized_variance, mpg.query_vector_with_variance,
                 lambda v: mpg.query(v, return_var=True)):
        with pytest.raises(ValueError, match=pattern):
            call(q)
    Q = np.tile(small_db()[2].query, (4, 1))
    k = data.draw(st.integers(0, 3))
    Q[k, i] = q[i]
    with pytest.raises(ValueError, match=re.escape(f"query q[{k}, {i}] is not finite")):
        mpg.query_batch(Q)
    with pytest.raises(ValueError, match=re.escape(f"RTG query q[{i}] is not finite")):
        rtg().query(q)


@functools.lru_cache(maxsize=None)
def rtg() -> dd.RTG:
    return dd.RTG.fit(small_db(), n_basis=6)


@FAST
@given(shape=st.lists(st.integers(0, 4), min_size=0, max_size=3).filter(lambda s: s not in ([3], [1, 3])))
def test_query_of_a_wrong_shape(shape):
    mpg = small_mpg()
    q = np.full(shape, 0.3)
    if len(shape) == 2 and shape[1] == 3:
        with pytest.raises(ValueError, match=r"use query_batch"):
            mpg.query(q)
        return
    with pytest.raises(ValueError, match=r"expected m = 3 \(the query dimension\)|\(m,\) or \(k, m\) with m = 3"):
        mpg.query(q)
    with pytest.raises(ValueError, match=r"expected m = 3|m = 3"):
        mpg.normalized_variance(q)
    with pytest.raises(ValueError, match=re.escape(f"RTG query must have shape (3,), got {tuple(shape)}")):
        rtg().query(q)


def test_duplicate_queries_warn_and_still_work():
    db = small_db()
    dup = dd.TrajectoryDatabase(list(db) + [db[0], db[5]])
    with pytest.warns(GprWarning, match="2 exact duplicate query row"):
        mpg = dd.MPG.fit(dup, n_basis=6)
    for k in (0, 5, 3):
        params = mpg.query(db[k].query)
        assert abs(params.tau - db[k].duration) < 1e-3 and np.all(np.isfinite(params.w))
        np.testing.assert_allclose(params.g, db[k].y[-1], atol=1e-3)
    # With a fixed zero noise the kernel matrix is singular: jitter, a second warning, still finite.
    with pytest.warns(GprWarning) as record:
        exact = dd.MPG.fit(dup, n_basis=6, hyperparams=dd.GprHyperparams(
            length_scales=[0.03, 0.03, 0.03], sigma_f=1.0, sigma_n=0.0))
    assert any("jitter" in str(w.message) for w in record) and exact.gpr.jitter > 0
    assert np.all(np.isfinite(exact.query_vector(db[0].query)))


@FAST
@given(direction=st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda d: np.linalg.norm(d) > 0.1),
       distance=st.floats(40.0, 1e6))
def test_far_query_reverts_to_the_mean_with_normalized_variance_one(direction, distance):
    """Documented behaviour: far from the data (here >= 40 of the longest length scale) the GPR
    predicts the training mean of every parameter (so tau > 0 and the DMP is valid) and the
    normalized variance is 1."""
    mpg = small_mpg()
    scale = mpg.hyperparams.length_scales.max()
    q = small_db().queries.mean(axis=0) + distance * scale * np.asarray(direction) / np.linalg.norm(direction)
    mean = mpg.gpr.y_mean
    np.testing.assert_allclose(mpg.query_vector(q), mean, rtol=1e-12, atol=1e-12 * np.abs(mean).max())
    params, var = mpg.query(q, return_var=True)
    assert var.normalized == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(params.to_vector(), mean, rtol=1e-12, atol=1e-12 * np.abs(mean).max())
    assert params.tau == pytest.approx(np.mean([ex.duration for ex in small_db()]))
    expected_var = mpg.hyperparams.sigma_f ** 2 * np.where(mpg.gpr.constant_outputs, 0.0, mpg.gpr.y_std ** 2)
    np.testing.assert_allclose(var.vector, expected_var, rtol=1e-12)
    batch_mean, _, batch_normalized = mpg.query_vector_with_variance(np.stack([q, 2 * q]))
    np.testing.assert_allclose(batch_mean, np.stack([mean, mean]), rtol=1e-12, atol=1e-12 * np.abs(mean).max())
    np.testing.assert_allclose(batch_normalized, 1.0, atol=1e-12)


def test_astronomically_far_query_is_still_defined():
    """|q| ~ 1e300 overflows inside numpy (a RuntimeWarning), but the result is still the mean."""
    mpg = small_mpg()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for q in ([1e300, -1e300, 1e300], [1e154, 0.0, 0.0]):
            np.testing.assert_array_equal(mpg.query_vector(q), mpg.gpr.y_mean)
            assert mpg.normalized_variance(q) == 1.0


def test_rtg_far_query_is_an_error():
    """RTG has no prior mean for the shape: far away every example weight underflows to 0."""
    with pytest.raises(ValueError, match="RTG: no example has a non-zero weight at this query"):
        rtg().query(small_db()[0].query + 10.0)
    with pytest.raises(ValueError, match=r"RTG: exclude must be an example index in \[0, 8\), got 8"):
        rtg().weights(small_db()[0].query, exclude=8)


@functools.lru_cache(maxsize=None)
def trend_mpg() -> dd.MPG:
    """1-D queries; the duration grows steeply with q, so the GPR extrapolates it below zero."""
    examples = []
    for q in np.linspace(0.0, 1.0, 6):
        t = np.linspace(0.0, 0.3 + 2.0 * q, 40)
        examples.append(dd.Example(query=[q], t=t, y=np.sin(t)[:, None] * (1 + q)))
    return dd.MPG.fit(dd.TrajectoryDatabase(examples), n_basis=4)


def test_query_outside_the_data_with_a_non_positive_duration():
    mpg = trend_mpg()
    assert mpg.query_vector([-0.5])[0] < 0  # the GPR mean extrapolates the trend ...
    with pytest.raises(ValueError, match=r"generalized duration tau = -[0-9.]+ is not positive; the query "
                                         "is probably far outside the training data"):
        mpg.query([-0.5])
    assert mpg.query([-100.0]).tau == pytest.approx(np.mean(0.3 + 2.0 * np.linspace(0, 1, 6)))  # ... the mean
    vector = mpg.query_vector([0.5])
    vector[0] = np.nan
    with pytest.raises(ValueError, match="tau = nan is not finite"):
        mpg.params_from_vector(vector)


@pytest.mark.parametrize("kwargs, message", [
    (dict(length_scales=[0.1, np.nan], sigma_f=1.0, sigma_n=0.1), r"length_scales\[1\] = nan must be finite and > 0"),
    (dict(length_scales=[np.inf], sigma_f=1.0, sigma_n=0.1), r"length_scales\[0\] = inf"),
    (dict(length_scales=[0.0], sigma_f=1.0, sigma_n=0.1), r"length_scales\[0\] = 0.0"),
    (dict(length_scales=[], sigma_f=1.0, sigma_n=0.1), "length_scales is empty"),
    (dict(length_scales=["a"], sigma_f=1.0, sigma_n=0.1), "length_scales must be numbers"),
    (dict(length_scales=[1.0], sigma_f=np.nan, sigma_n=0.1), "sigma_f = nan must be finite and > 0"),
    (dict(length_scales=[1.0], sigma_f=-1.0, sigma_n=0.1), "sigma_f = -1.0 must be finite and > 0"),
    (dict(length_scales=[1.0], sigma_f=[1.0, 2.0], sigma_n=0.1), r"sigma_f must be a scalar, got shape \(2,\)"),
    (dict(length_scales=[1.0], sigma_f=1.0, sigma_n=np.inf), "sigma_n = inf must be finite and >= 0"),
    (dict(length_scales=[1.0], sigma_f=1.0, sigma_n=-0.1), "sigma_n = -0.1 must be finite and >= 0"),
    (dict(length_scales=[1.0], sigma_f=1.0, sigma_n="x"), "sigma_n must be a real number, got 'x'"),
])
def test_bad_hyperparameters(kwargs, message):
    with pytest.raises(ValueError, match="GprHyperparams." + message):
        dd.GprHyperparams(**kwargs)


def test_bad_hyperparameters_in_fits_and_theta():
    db = small_db()
    with pytest.raises(ValueError, match="length_scales has 2 entries, expected m = 3"):
        dd.MPG.fit(db, n_basis=6, hyperparams=dd.GprHyperparams(length_scales=[1, 1], sigma_f=1, sigma_n=0.1))
    with pytest.raises(ValueError, match="hyperparams must be a GprHyperparams"):
        dd.GPR.fit(db.queries, np.ones((8, 1)), hyperparams={"sigma_f": 1.0})
    with pytest.raises(ValueError, match="needs m \\+ 2 >= 3 entries, got 2"):
        dd.GprHyperparams.from_theta([0.0, 0.0])
    with pytest.raises(ValueError, match=r"length_scales\[0\] = inf"), np.errstate(over="ignore"):
        dd.GprHyperparams.from_theta([1e3, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"theta\[2\] is nan"):
        small_mpg().gpr.log_marginal_likelihood([0, 0, np.nan, 0, 0])
    with pytest.raises(ValueError, match="theta has 2 entries, expected m \\+ 2 = 5"):
        small_mpg().gpr.log_marginal_likelihood([0, 0])
    for noise_floor in (0.0, 1.0, np.nan):
        with pytest.raises(ValueError, match="noise_floor = .* must be in \\(0, 1\\)"):
            dd.GPR.fit(db.queries, np.ones((8, 1)), noise_floor=noise_floor)


@pytest.mark.parametrize("call, message", [
    (lambda: dd.GPR.fit(np.zeros((3, 2, 1)), np.zeros((3, 1))), r"X must be 2-D \(n, m\)"),
    (lambda: dd.GPR.fit(np.zeros((3, 2)), np.zeros(3)), r"Y must be 2-D \(n, p\), got shape \(3,\)"),
    (lambda: dd.GPR.fit(np.zeros((3, 2)), np.zeros((4, 1))), "X has 3 rows .* but Y has 4"),
    (lambda: dd.GPR.fit(np.zeros((0, 2)), np.zeros((0, 1))), "X has no rows"),
    (lambda: dd.MPG.fit(list(small_db()), n_basis=6), "expected a TrajectoryDatabase, got list"),
    (lambda: dd.MPG.fit(small_db(), n_basis=6, config={"alpha_z": 48}), "config must be a DmpConfig, got dict"),
    (lambda: dd.MPG.fit(small_db(), n_basis=6, hyperparams_from="weights"), "hyperparams_from must be 'all' or 'goal'"),
    (lambda: dd.MPG(gpr=small_mpg().gpr, n_basis=6, dof=0), "MPG: dof must be an integer >= 1, got 0"),
    (lambda: dd.MPG(gpr=small_mpg().gpr, n_basis=5, dof=3), "the GPR predicts 25 values, but n_basis=5, dof=3 needs 22"),
    (lambda: dd.MPG(gpr="gpr", n_basis=6, dof=3), "MPG: gpr must be a GPR, got str"),
    (lambda: dd.RTG.fit(small_db()[:1], n_basis=6), "RTG needs at least 2 examples"),
    (lambda: dd.RTG.fit(small_db(), n_basis=6, influence_radius=-0.01), "influence_radius must be positive"),
    (lambda: dd.RTG.fit(dd.TrajectoryDatabase([small_db()[0]] * 3), n_basis=6),
     "the training queries coincide; pass influence_radius explicitly"),
])
def test_bad_model_arguments(call, message):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GprWarning)
        with pytest.raises((ValueError, TypeError), match=message):
            call()


@pytest.mark.parametrize("kwargs, message", [
    (dict(n_basis=[]), "n_basis is empty"),
    (dict(n_basis=[6], tolerance=-0.1), "tolerance must be finite and >= 0, got -0.1"),
    (dict(n_basis=[6], tolerance=np.nan), "tolerance must be finite and >= 0, got nan"),
    (dict(n_basis=[6], dt=0.0), "leave_one_out: dt must be positive and finite, got 0.0"),
    (dict(n_basis=[6], method="gmr"), "method must be one of"),
    (dict(n_basis=[6], select_on="cartesian"), "needs a forward kinematics function"),
])
def test_bad_leave_one_out_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        dd.leave_one_out(small_db(), **kwargs)


def test_bad_leave_one_out_inputs():
    with pytest.raises(ValueError, match="at least 3 examples, got 2"):
        dd.leave_one_out(small_db()[:2], n_basis=[6])
    with pytest.raises(ValueError, match="choose_n_basis: tolerance must be finite and >= 0"):
        dd.choose_n_basis([6, 10], [1.0, 2.0], tolerance=-1)
    with pytest.raises(ValueError, match="choose_n_basis: scores must be finite"):
        dd.choose_n_basis([6, 10], [1.0, np.inf])
    params = small_mpg().query(small_db()[0].query)
    y = small_db()[0].y.copy()
    y[4, 2] = np.nan
    with pytest.raises(ValueError, match=r"trajectory_error: the reference trajectory: y\[4, 2\] is not finite"):
        dd.trajectory_error(params, small_db()[0].t, y)


# =============================================================================================
# 5. Kinematics
# =============================================================================================


def test_ik_bad_inputs_are_named():
    from drake_dmp import kinematics as K
    theta = np.deg2rad([50.0, -45.0, -60.0, -90.0])
    p = K.hoap3_fk(theta)
    cases = [
        (dict(p_CH=np.array([p, [0, np.nan, 0]]), theta_init=theta), r"p_target\[1, 1\] is not finite"),
        (dict(p_CH=p, theta_init=[0, 0, np.inf, 0]), r"theta_init\[2\] is not finite"),
        (dict(p_CH=p, theta_init=theta, limits=np.full((4, 2), np.nan)), "limits row 0 is NaN"),
        (dict(p_CH=p, theta_init=theta, limit_tol=np.nan), "limit_tol must be finite and >= 0, got nan"),
        (dict(p_CH=p, theta_init=theta, damping=-1.0), "damping must be finite and >= 0"),
        (dict(p_CH=p, theta_init=theta, singular_threshold=np.nan), "singular_threshold must be finite"),
        (dict(p_CH=p, theta_init=theta, max_iter=2.5), "max_iter must be an integer >= 1, got 2.5"),
        (dict(p_CH=p[:2], theta_init=theta), r"p_target must have shape \(\.\.\., 3\)"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message):
            K.hoap3_ik(**kwargs)
    path = p + np.linspace(0, 0.01, 6)[:, None] * [1.0, 0.0, 0.0]
    path[4, 0] = np.inf
    with pytest.raises(ValueError, match="path sample 4 is not finite"):
        K.hoap3_track_path(path, theta_start=theta)
    with pytest.raises(ValueError, match=r"theta_start\[0\] is not finite"):
        K.hoap3_track_path(path[:3], theta_start=[np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match=r"path must have shape \(n, 3\), got \(0, 3\)"):
        K.hoap3_track_path(path[:0], theta_start=theta)


# =============================================================================================
# 6. Drake systems: durations and in-loop faults
# =============================================================================================


@pytest.mark.parametrize("value", [0.0, -0.03, np.nan, np.inf])
def test_non_positive_periods_and_durations_of_systems(value):
    from drake_dmp.systems.gains import default_iiwa_switcher_config
    from drake_dmp.systems import DmpSystem, NoisyVision, SampledGprQuerySystem, StiffnessSwitcher, VisionConfig
    with pytest.raises(ValueError, match="VisionConfig.period must be > 0"):
        NoisyVision(VisionConfig(period=value))
    with pytest.raises(ValueError, match="SampledGprQuerySystem: period must be > 0"):
        SampledGprQuerySystem(small_mpg(), period=value)
    with pytest.raises(ValueError, match="DmpSystem: restart_period must be > 0 or None"):
        DmpSystem(n_basis=6, dof=3, restart_period=value)
    with pytest.raises(ValueError, match="StiffnessSwitcherConfig.period must be finite and > 0"):
        StiffnessSwitcher(config=dataclasses.replace(default_iiwa_switcher_config(), period=value), num_joints=7)
    if value != 0.0:
        with pytest.raises(ValueError, match="goal_filter_time_constant must be >= 0 and finite"):
            DmpSystem(n_basis=6, dof=3, goal_filter_time_constant=value if value < 0 or not np.isfinite(value)
                      else -value)
    with pytest.raises(ValueError, match="SampledGprQuerySystem: offset must be >= 0"):
        SampledGprQuerySystem(small_mpg(), offset=-1.0)


@functools.lru_cache(maxsize=None)
def iiwa_plant():
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.systems import builders
    arm = builders.add_arm_with_impedance_control(DiagramBuilder(), robot="iiwa", time_step=0.001)
    return arm.plant


@pytest.mark.parametrize("kwargs, message", [
    (dict(duration=-0.5), r"pushes\[0\].duration must be >= 0, got -0.5"),
    (dict(duration=np.nan), r"pushes\[0\].duration must be >= 0, got nan"),
    (dict(duration=1.0, t_start=np.inf), r"pushes\[0\].t_start must be finite"),
    (dict(duration=1.0, ramp=-0.1), r"pushes\[0\].ramp must be >= 0"),
    (dict(duration=0.1, ramp=0.1), r"pushes\[0\].ramp = 0.1 is more than half the duration"),
])
def test_bad_push_durations(kwargs, message):
    from drake_dmp.systems import PerturbationSource, PushConfig
    with pytest.raises(ValueError, match=message):
        PerturbationSource(plant=iiwa_plant(), pushes=[PushConfig(body_name="iiwa_link_7", **kwargs)])


def test_zero_duration_push_applies_no_force():
    from drake_dmp.systems.sources import PerturbationSource, PushConfig, push_envelope
    push = PushConfig(body_name="iiwa_link_7", t_start=0.5, duration=0.0, force_W=[10.0, 0, 0])
    source = PerturbationSource(plant=iiwa_plant(), pushes=[push])
    context = source.CreateDefaultContext()
    for t in (0.0, 0.5, 1.0):
        assert push_envelope(push, t) == 0.0
        context.SetTime(t)
        np.testing.assert_array_equal(source.GetOutputPort("force_W").Eval(context), 0.0)


def test_object_motion_times():
    from drake_dmp.systems import ObjectMotionConfig, ObjectMotionSource
    with pytest.raises(ValueError, match=r"times must be strictly increasing: times\[0\] = 1.0 >= times\[1\] = 1.0"):
        ObjectMotionSource(ObjectMotionConfig(waypoints=[[0, 0, 0], [1, 1, 1]], times=[1.0, 1.0]))
    with pytest.raises(ValueError, match="times must be finite"):
        ObjectMotionSource(ObjectMotionConfig(waypoints=[[0, 0, 0]], times=[np.nan]))


@FAST
@given(data=st.data())
def test_dmp_system_names_the_bad_entry_of_its_input(data):
    from drake_dmp.systems import DmpSystem
    mpg = small_mpg()
    system = DmpSystem(n_basis=mpg.n_basis, dof=mpg.dof)
    context = system.CreateDefaultContext()
    vector = mpg.query_vector(small_db()[1].query)
    i = data.draw(st.integers(0, vector.size - 1))
    value = data.draw(st.sampled_from([np.nan, np.inf, 0.0, -1.0]) if i == 0 else BAD_VALUES)
    vector[i] = value
    system.GetInputPort("dmp_params").FixValue(context, vector)
    if i == 0 and np.isfinite(value):
        message = "DmpParams.tau must be a positive finite duration"
    else:
        name = "tau" if i == 0 else None
        from drake_dmp.dmp import param_vector_entry_name
        name = param_vector_entry_name(i, dof=mpg.dof)
        message = re.escape(f"DMP parameter vector[{i}] ({name}) is not finite")
    with pytest.raises(ValueError, match="DmpSystem: input 'dmp_params' at t = 0 s is not a valid DMP: " + message):
        system.EvalTimeDerivatives(context)


def test_far_query_in_the_loop_stops_with_a_clear_error():
    """GprQuerySystem -> DmpSystem with a query whose generalized duration is negative."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_dmp.systems import DmpSystem, GprQuerySystem
    mpg = trend_mpg()
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([-0.5]))
    query = builder.AddSystem(GprQuerySystem(mpg))
    dmp = builder.AddSystem(DmpSystem(n_basis=mpg.n_basis, dof=mpg.dof, restart_period=None))
    builder.Connect(source.get_output_port(), query.GetInputPort("query"))
    builder.Connect(query.GetOutputPort("dmp_params"), dmp.GetInputPort("dmp_params"))
    simulator = Simulator(builder.Build())
    with pytest.raises(ValueError, match=r"DmpSystem: input 'dmp_params' at t = 0 s is not a valid DMP: "
                                         r"DmpParams.tau must be a positive finite duration, got -"):
        simulator.AdvanceTo(0.01)


@pytest.mark.parametrize("sampled", [False, True])
def test_non_finite_query_in_the_loop_names_the_system(sampled):
    from drake_dmp.systems import GprQuerySystem, SampledGprQuerySystem
    cls = SampledGprQuerySystem if sampled else GprQuerySystem
    system = cls(small_mpg())
    context = system.CreateDefaultContext()
    system.GetInputPort("query").FixValue(context, [0.3, np.nan, 0.2])
    # The one non-finite input rule (drake_dmp.systems._ports): system, port, entry and time.
    with pytest.raises(ValueError, match=rf"{cls.__name__} '.*': input port 'query' entry 1 is nan at t = 0 s"):
        if sampled:
            system.CalcForcedDiscreteVariableUpdate(context, system.AllocateDiscreteVariables())
        else:
            system.GetOutputPort("dmp_params").Eval(context)


# =============================================================================================
# 7. Configs: an unknown YAML key in every config dataclass, and the scenario config files
# =============================================================================================


def _config_modules() -> list[str]:
    import drake_dmp.experiments
    import drake_dmp.systems
    names = ["drake_dmp.dmp", "drake_dmp.station"]  # the station: the scenario's TorqueNoiseConfig
    for package in (drake_dmp.systems, drake_dmp.experiments):
        # walk_packages: the experiment packages' modules too (iiwa_switching.config, ...).
        names += [m.name for m in pkgutil.walk_packages(package.__path__, prefix=f"{package.__name__}.")]
    return names


def _config_classes() -> dict[str, type]:
    classes = {}
    for module_name in _config_modules():
        module = importlib.import_module(module_name)
        for name, obj in vars(module).items():
            if (inspect.isclass(obj) and dataclasses.is_dataclass(obj) and name.endswith("Config")
                    and obj.__module__ == module_name):
                classes[f"{module_name}.{name}"] = obj
    return classes


CONFIG_CLASSES = _config_classes()


def test_config_classes_are_found():
    names = {name.rsplit(".", 1)[1] for name in CONFIG_CLASSES}
    assert {"DmpConfig", "VisionConfig", "StiffnessSwitcherConfig", "PushConfig", "ObjectMotionConfig",
            "ClosedLoopConfig", "SimGeneralizationConfig"} <= names


@pytest.mark.parametrize("name", sorted(CONFIG_CLASSES))
def test_unknown_yaml_key_is_rejected(name):
    from pydrake.common.yaml import yaml_load_typed
    schema = CONFIG_CLASSES[name]
    with pytest.raises(RuntimeError, match=r"\['robustness_unknown_key'\] were unknown to the schema"):
        yaml_load_typed(schema=schema, data="robustness_unknown_key: 1\n")
    # ... and in every nested config (e.g. ClosedLoopConfig.switcher)
    for field in dataclasses.fields(schema):
        default = getattr(schema(), field.name)
        if dataclasses.is_dataclass(default):
            try:
                with pytest.raises(RuntimeError, match=r"\['robustness_nested_key'\] were unknown"):
                    yaml_load_typed(schema=schema, data=f"{field.name}: {{robustness_nested_key: 1}}\n")
            except AssertionError as err:  # pydrake's own assert: string field types
                _fail_or_xfail(schema, f"{name}.{field.name}: an unknown nested key gives "
                                       f"{type(err).__name__}, not a clear error")


# Known open issues in modules this campaign does not own (docs/ROBUSTNESS.md, "Open issues"):
# the test xfails on them while they fail and passes once they are fixed.
KNOWN_YAML_ISSUES = {}


def _fail_or_xfail(schema, message):
    """Fail, naming the likely cause; xfail for a known open issue or while the config's module
    is not in git yet (work in progress in this checkout)."""
    string_types = [f.name for f in dataclasses.fields(schema) if isinstance(f.type, str)]
    if string_types:
        message += (f"; its field types are strings ({', '.join(string_types[:3])}, ...): remove "
                    "'from __future__ import annotations' from its module")
    full_name = f"{schema.__module__}.{schema.__qualname__}"
    if full_name in KNOWN_YAML_ISSUES:
        pytest.xfail(f"known open issue ({KNOWN_YAML_ISSUES[full_name]}): {message}")
    module_file = Path(inspect.getfile(schema))
    if _untracked(module_file):
        pytest.xfail(f"work in progress ({module_file.name} is not in git yet): {message}")
    pytest.fail(message)


def _untracked(path: Path) -> bool:
    """True if ``path`` is a file git does not track yet (work in progress in this checkout)."""
    try:
        result = subprocess.run(["git", "ls-files", "--error-unmatch", str(path)], cwd=REPO,
                                capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return False
    return result.returncode != 0 and (REPO / ".git").exists()


@pytest.mark.parametrize("name", sorted(CONFIG_CLASSES))
def test_config_defaults_round_trip_through_yaml(name):
    """Every config loads with yaml_load_typed. Two things break that: ``frozen=True`` (pydrake
    assigns the fields) and ``from __future__ import annotations`` in the config's module (the
    field types become strings pydrake cannot read: an AssertionError deep in pydrake)."""
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
    schema = CONFIG_CLASSES[name]
    if schema.__dataclass_params__.frozen and not getattr(schema, "_yaml_loadable_when_frozen", False):
        pytest.skip(f"{name} is frozen (an immutable value type); build it from yaml_load's dict")
    try:
        text = yaml_dump_typed(schema())
        loaded = yaml_load_typed(schema=schema, data=text)
    except Exception as err:
        _fail_or_xfail(schema, f"{name} does not round-trip through YAML ({type(err).__name__}: {err})")
    assert yaml_dump_typed(loaded) == text


def _scenario_config_entries():
    """(file, child or None, schema name) for every shipped experiment config (drake_dmp/configs)."""
    from pydrake.common.yaml import yaml_load
    by_short_name = {}
    for full, cls in CONFIG_CLASSES.items():
        by_short_name.setdefault(full.rsplit(".", 1)[1], []).append(full)
    entries = []
    for path in sorted(resources.config_path(name) for name in resources.CONFIG_NAMES):
        text = path.read_text()
        data = yaml_load(data=text) or {}
        named = [n for n in re.findall(r"drake_dmp\.[\w.]+\.(\w+Config)\b", text) if n in by_short_name]
        children = [None]
        named_fields = {f.name for n in named for f in dataclasses.fields(CONFIG_CLASSES[by_short_name[n][0]])}
        if (isinstance(data, dict) and data and all(isinstance(v, dict) for v in data.values())
                and not set(data) <= named_fields):
            children = sorted(data)  # e.g. quick: {...}, full: {...}
        for child in children:
            keys = set(data if child is None else data[child])
            candidates = [by_short_name[n][0] for n in named] or [
                full for full, cls in CONFIG_CLASSES.items()
                if keys <= {f.name for f in dataclasses.fields(cls)}]
            entries.append((path.name, child, candidates[0] if candidates else None))
    return entries


SCENARIO_ENTRIES = _scenario_config_entries()


def test_scenario_configs_exist():
    assert any(name == "sim_generalization.yaml" for name, _, _ in SCENARIO_ENTRIES)


@pytest.mark.parametrize("filename, child, schema_name", SCENARIO_ENTRIES,
                         ids=[f"{f}:{c}" for f, c, _ in SCENARIO_ENTRIES])
def test_scenario_config_loads_and_rejects_an_unknown_key(filename, child, schema_name, tmp_path):
    from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed
    assert schema_name is not None, f"no config dataclass matches drake_dmp/configs/{filename}"
    schema = CONFIG_CLASSES[schema_name]
    path = resources.config_path(filename.removesuffix(".yaml"))
    kwargs = {} if child is None else {"child_name": child}
    config = yaml_load_typed(schema=schema, filename=str(path), **kwargs)
    if hasattr(config, "validate"):
        config.validate()
    data = yaml_load(filename=str(path))
    target = data if child is None else data[child]
    target["robustness_unknown_key"] = 1
    bad = tmp_path / filename
    bad.write_text(yaml_dump(data))
    with pytest.raises(RuntimeError, match=r"\['robustness_unknown_key'\] were unknown to the schema"):
        yaml_load_typed(schema=schema, filename=str(bad), **kwargs)
