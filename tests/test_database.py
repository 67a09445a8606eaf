"""Trajectory database: validation, versioned atomic save and load."""

import os
import zipfile

import numpy as np
import pytest

import drake_dmp as dd
from drake_dmp import database

from conftest import reach


def _example(q=(0.3, 0.0, 0.2), **overrides):
    t, y, yd, ydd = reach(q)
    fields = dict(query=q, t=t, y=y)
    fields.update(overrides)
    return dd.Example(**fields)


def test_round_trip_preserves_everything(tmp_path):
    t, y, yd, ydd = reach([0.3, 0.0, 0.2])
    examples = [dd.Example(query=[0.3, 0.0, 0.2], t=t, y=y, yd=yd, ydd=ydd, label="right"),
                _example((0.33, 0.03, 0.2)), _example((0.36, 0.0, 0.17), label="left")]
    db = dd.TrajectoryDatabase(examples)
    path = db.save(tmp_path / "db.npz")
    loaded = dd.TrajectoryDatabase.load(path)
    assert len(loaded) == 3 and loaded.dof == 3 and loaded.query_dim == 3
    assert loaded.labels == ["right", "", "left"]
    for a, b in zip(db, loaded):
        np.testing.assert_array_equal(a.query, b.query)
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_array_equal(a.y, b.y)
        assert (a.yd is None) == (b.yd is None)
        if a.yd is not None:
            np.testing.assert_array_equal(a.yd, b.yd)
            np.testing.assert_array_equal(a.ydd, b.ydd)
    assert len(loaded.with_label("left")) == 1
    assert len(loaded.without(0)) == 2
    np.testing.assert_array_equal(loaded.subset([2, 0]).queries, db.queries[[2, 0]])


@pytest.mark.parametrize("overrides, message", [
    (dict(t=[0.0, 0.1], y=[[0.0], [1.0]]), "at least 3 samples"),
    (dict(t=[0.0, 0.2, 0.1], y=[[0.0], [1.0], [2.0]]), "strictly increasing"),
    (dict(t=[0.0, 0.1, 0.2], y=[[0.0], [np.inf], [2.0]]), "not finite"),
    (dict(t=[0.0, 0.1, 0.2, 0.3], y=[[0.0], [1.0], [2.0]]), "samples"),
    (dict(query=[0.0, np.nan, 0.0]), r"query\[1\] is not finite"),
    (dict(query=[]), "query is empty"),
])
def test_invalid_examples_raise_database_errors(overrides, message):
    with pytest.raises(dd.DatabaseError, match=message):
        _example(**overrides)


def test_errors_name_the_example_index():
    good = _example()
    with pytest.raises(dd.DatabaseError, match="example 1: has 2 DOF, but example 0 has 3"):
        dd.TrajectoryDatabase([good, _example(y=reach((0.3, 0, 0.2))[1][:, :2])])
    with pytest.raises(dd.DatabaseError, match="example 2: query has dimension 2"):
        dd.TrajectoryDatabase([good, good, _example(query=[0.1, 0.2])])
    t, y, _, _ = reach((0.3, 0.0, 0.2))
    bad_y = y.copy()
    bad_y[5, 1] = np.nan
    with pytest.raises(dd.DatabaseError, match=r"example 1: y\[5, 1\] is not finite"):
        dd.TrajectoryDatabase.from_arrays(queries=[[0, 0, 0], [1, 1, 1]], t=[t, t], y=[y, bad_y])
    with pytest.raises(dd.DatabaseError, match="at least one example"):
        dd.TrajectoryDatabase([])
    with pytest.raises(dd.DatabaseError, match="example 0: expected an Example"):
        dd.TrajectoryDatabase([(1, 2, 3)])


def test_missing_corrupt_and_foreign_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        dd.TrajectoryDatabase.load(tmp_path / "missing.npz")
    good = dd.TrajectoryDatabase([_example(), _example((0.33, 0, 0.2))]).save(tmp_path / "good.npz")
    data = good.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(dd.FormatError, match="truncated or corrupt"):
        dd.TrajectoryDatabase.load(truncated)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.zeros(3))
    with pytest.raises(dd.FormatError, match="no format header"):
        dd.TrajectoryDatabase.load(foreign)


def test_unknown_format_version_is_rejected(tmp_path, monkeypatch):
    db = dd.TrajectoryDatabase([_example()])
    monkeypatch.setattr(database, "FORMAT_VERSION", 99)
    db.save(tmp_path / "future.npz")
    monkeypatch.undo()
    with pytest.raises(dd.FormatError, match="format version 99"):
        dd.TrajectoryDatabase.load(tmp_path / "future.npz")


def test_tampered_file_content_is_validated_on_load(tmp_path):
    path = dd.TrajectoryDatabase([_example(), _example((0.33, 0, 0.2))]).save(tmp_path / "db.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["t"] = arrays["t"].copy()
    arrays["t"][arrays["offsets"][1] + 3] = -1.0  # break example 1's times
    np.savez(path, **arrays)
    with pytest.raises(dd.DatabaseError, match="example 1: times must be strictly increasing"):
        dd.TrajectoryDatabase.load(path)
    arrays["offsets"] = arrays["offsets"][:-1]
    np.savez(path, **arrays)
    with pytest.raises(dd.FormatError, match="offsets"):
        dd.TrajectoryDatabase.load(path)


def test_failed_save_leaves_the_previous_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "db.npz"
    dd.TrajectoryDatabase([_example()]).save(path)
    before = path.read_bytes()

    def exploding_savez(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", exploding_savez)
    with pytest.raises(OSError, match="disk full"):
        dd.TrajectoryDatabase([_example(), _example((0.4, 0, 0.2))]).save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["db.npz"]  # no temporary file left behind
    assert len(dd.TrajectoryDatabase.load(path)) == 1


def test_save_into_missing_directory_fails_clearly(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        dd.TrajectoryDatabase([_example()]).save(tmp_path / "nope" / "db.npz")


def test_saved_file_is_a_plain_npz_without_pickles(tmp_path):
    path = dd.TrajectoryDatabase([_example(label="x")]).save(tmp_path / "db.npz")
    with zipfile.ZipFile(path) as z:
        assert "__version__.npy" in z.namelist()
    with np.load(path, allow_pickle=False) as data:
        assert str(data["__format__"]) == "drake_dmp.TrajectoryDatabase"
