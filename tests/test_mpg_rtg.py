"""MPG (GPR over DMP parameters) and the RTG baseline generalize minimum-jerk reaches."""

import numpy as np
import pytest

import drake_dmp as dd

from conftest import reach


@pytest.fixture(scope="module")
def mpg(grid_db):
    return dd.MPG.fit(grid_db, n_basis=18)


@pytest.fixture(scope="module")
def rtg(grid_db):
    return dd.RTG.fit(grid_db, n_basis=18)


def test_mpg_generalizes_between_training_points(mpg, cell_centres):
    # Training reaches are 3 cm apart; the queries are the centres of the grid cells.
    for q in cell_centres:
        t, y, _, _ = reach(q)
        params = mpg.query(q)
        error, _ = dd.trajectory_error(params, t, y)
        # Measured: at most 0.26 mm mean path error, 3 um goal error, 0.15 ms duration error.
        assert error < 1e-3
        assert np.linalg.norm(params.g - y[-1]) < 2e-5
        assert abs(params.tau - t[-1]) < 1e-3


def test_rtg_generalizes_between_training_points(rtg, cell_centres):
    for q in cell_centres:
        t, y, _, _ = reach(q)
        params = rtg.query(q)
        error, _ = dd.trajectory_error(params, t, y)
        assert error < 1.5e-3  # measured at most 0.47 mm
        # RTG's GPR sees only (tau, g): other hyperparameters than MPG's; measured 52 um.
        assert np.linalg.norm(params.g - y[-1]) < 1e-4


def test_constant_start_is_reproduced_exactly(mpg, grid_db, cell_centres):
    # Every demonstration starts at the same point: y0 is a constant, not a GPR output.
    np.testing.assert_array_equal(mpg.query(cell_centres[0]).y0, grid_db[0].y[0])


def test_predictive_variance_grows_away_from_the_data(mpg, grid_db, cell_centres):
    _, var_train = mpg.query(grid_db[0].query, return_var=True)
    _, var_inside = mpg.query(cell_centres[0], return_var=True)
    _, var_far = mpg.query(cell_centres[0] + np.array([0.3, 0.0, 0.0]), return_var=True)
    assert 0 <= var_train.normalized <= 1
    assert var_far.normalized > 100 * var_inside.normalized
    assert var_far.w.shape == (18, 3) and var_far.g.shape == (3,)
    np.testing.assert_array_equal(var_far.y0, 0.0)  # constants have no variance
    assert var_far.tau > var_inside.tau > 0


def test_query_vector_and_batch_agree_with_query(mpg, cell_centres):
    batch = mpg.query_batch(cell_centres)
    for q, params in zip(cell_centres, batch):
        single = mpg.query(q).to_vector()
        # The batch path computes kernel rows with cdist: round-off differs, measured 4e-11 of
        # the largest parameter.
        np.testing.assert_allclose(params.to_vector(), single, rtol=0, atol=1e-9 * np.abs(single).max())
        np.testing.assert_array_equal(mpg.query_vector(q), single)


def test_query_of_the_wrong_dimension_is_rejected(mpg, rtg):
    with pytest.raises(ValueError, match="3"):
        mpg.query([0.1, 0.2])
    with pytest.raises(ValueError, match="query_batch"):
        mpg.query(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="shape"):
        rtg.query([0.1, 0.2])
    with pytest.raises(ValueError, match="finite"):
        rtg.query([0.1, np.nan, 0.2])


def test_mpg_save_load_needs_no_training_data(mpg, cell_centres, tmp_path):
    path = mpg.save(tmp_path / "mpg.npz")
    loaded = dd.MPG.load(path)
    assert (loaded.n_basis, loaded.dof, loaded.query_dim) == (18, 3, 3)
    for q in cell_centres:
        np.testing.assert_array_equal(loaded.query_vector(q), mpg.query_vector(q))
    data = path.read_bytes()
    path.write_bytes(data[:100])
    with pytest.raises(dd.FormatError):
        dd.MPG.load(path)
    with pytest.raises(dd.FormatError, match="TrajectoryDatabase"):
        dd.MPG.load(dd.TrajectoryDatabase([dd.Example(query=[0], t=[0, 1, 2], y=[0, 1, 2])]).save(
            tmp_path / "db.npz"))


def test_fixed_hyperparameters_are_used_as_given(grid_db, mpg):
    again = dd.MPG.fit(grid_db, n_basis=18, hyperparams=mpg.hyperparams)
    assert again.hyperparams == mpg.hyperparams
    np.testing.assert_allclose(again.query_vector(grid_db[3].query), mpg.query_vector(grid_db[3].query))


def test_rtg_normal_equations_variant_matches_lstsq(grid_db, rtg, cell_centres):
    fast = dd.RTG.fit(grid_db, n_basis=18, solver="normal_equations", hyperparams=rtg.head_gpr.hyperparams)
    for q in cell_centres[:3]:
        w = rtg.weights(q)
        np.testing.assert_allclose(fast.weights(q), w, rtol=0, atol=1e-9 * np.abs(w).max())


def test_rtg_regresses_over_every_raw_sample(grid_db, rtg):
    assert rtg.n_rows == sum(ex.n_samples for ex in grid_db)
    # The default influence radius is half the 3 cm training spacing.
    assert rtg.influence_radius == pytest.approx(0.015)
    a = rtg.example_weights(grid_db[4].query, exclude=4)
    assert a[4] == 0 and np.all(a >= 0)
    with pytest.raises(ValueError, match="solver"):
        dd.RTG.fit(grid_db, n_basis=10, solver="magic")


def test_rtg_with_one_dominant_neighbour_copies_its_shape(grid_db):
    # A tiny radius makes RTG reproduce the nearest example's weights exactly.
    tiny = dd.RTG.fit(grid_db, n_basis=12, influence_radius=1e-3)
    reference = dd.fit_dmp(grid_db[7].t, grid_db[7].y, n_basis=12)
    np.testing.assert_allclose(tiny.weights(grid_db[7].query + 1e-4), reference.w, rtol=1e-6,
                               atol=1e-6 * np.abs(reference.w).max())


def test_mpg_rejects_a_database_it_cannot_encode():
    db = dd.TrajectoryDatabase([dd.Example(query=[0.0], t=[0, 1, 2], y=[0, 1, 2])])
    with pytest.raises(ValueError, match="n_basis"):
        dd.MPG.fit(db, n_basis=1)
    with pytest.raises(TypeError, match="TrajectoryDatabase"):
        dd.MPG.fit([1, 2, 3], n_basis=5)


def test_hyperparameters_from_the_goals_are_shared_by_all_parameters(grid_db):
    hp = dd.goal_hyperparams(grid_db)
    goal_based = dd.MPG.fit(grid_db, n_basis=12, hyperparams_from="goal")
    assert goal_based.hyperparams == hp
    # The same kernel, given explicitly, gives the same model.
    explicit = dd.MPG.fit(grid_db, n_basis=12, hyperparams=hp)
    q = grid_db[5].query + 0.01
    np.testing.assert_array_equal(goal_based.query_vector(q), explicit.query_vector(q))
    with pytest.raises(ValueError, match="hyperparams_from"):
        dd.MPG.fit(grid_db, n_basis=12, hyperparams_from="weights")
