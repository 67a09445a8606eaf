"""Tests of drake_dmp.gpr against scikit-learn, finite differences, explicit refits and invariances."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from threadpoolctl import threadpool_limits

from drake_dmp.gpr import GPR, GprHyperparams, GprWarning


def _data(n=30, m=3, p=6, seed=0, noise=0.02):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, size=(n, m))
    W = rng.normal(size=(m, p))
    Y = np.sin(X @ W) + 0.3 * np.cos(2.0 * X[:, :1]) + noise * rng.normal(size=(n, p))
    Y = Y * rng.uniform(0.1, 10.0, size=p) + rng.normal(size=p) * 5.0  # varied column scales/offsets
    return X, Y


HP = GprHyperparams(length_scales=np.array([0.7, 1.1, 0.5]), sigma_f=1.3, sigma_n=0.05)


def _sk_theta_to_ours(theta_sk, m):
    # sklearn: [log sf^2, log l_1..l_m, log sn^2]; ours: [log l_1..l_m, log sf, log sn]
    return np.concatenate([theta_sk[1 : 1 + m], [0.5 * theta_sk[0], 0.5 * theta_sk[-1]]])


# ------------------------------------------------------------------------------- vs scikit-learn


def _sk_fixed(X, Y, hp, *, white):
    fixed = (1e-8, 1e8)  # optimizer=None keeps the values; non-"fixed" bounds keep theta settable
    k = ConstantKernel(hp.sigma_f**2, constant_value_bounds=fixed) * RBF(hp.length_scales, length_scale_bounds=fixed)
    if white:
        k = k + WhiteKernel(hp.sigma_n**2, noise_level_bounds=fixed)
        alpha = 0.0
    else:
        alpha = hp.sigma_n**2
    return GaussianProcessRegressor(kernel=k, optimizer=None, normalize_y=True, alpha=alpha).fit(X, Y)


def test_matches_sklearn_fixed_kernel_mean_var_lml():
    X, Y = _data()
    g = GPR.fit(X, Y, hyperparams=HP)
    Xt = np.random.default_rng(5).uniform(-1.2, 1.2, size=(17, 3))  # not training points

    # (a) kernel with WhiteKernel: sklearn's predictive variance uses kernel.diag(X*), which includes
    #     the white noise level at ANY point (k(X*, X) has no white part because X* is not X).  So
    #     sklearn var = (s + sn^2) * y_std^2; ours is latent: s * y_std^2.
    sk = _sk_fixed(X, Y, HP, white=True)
    mu_sk, std_sk = sk.predict(Xt, return_std=True)
    mu, var = g.predict(Xt, return_var=True)
    assert mu.shape == (17, 6) and var.shape == (17, 6) and std_sk.shape == (17, 6)
    np.testing.assert_allclose(mu, mu_sk, rtol=1e-8, atol=1e-8 * np.abs(Y).max())
    ystd2 = Y.std(axis=0) ** 2
    np.testing.assert_allclose(var, std_sk**2 - HP.sigma_n**2 * ystd2, rtol=1e-8, atol=1e-10 * ystd2.max())
    lml_sk = sk.log_marginal_likelihood_value_
    assert g.log_marginal_likelihood() == pytest.approx(lml_sk, rel=1e-10)

    # (b) the noise as alpha (no WhiteKernel): sklearn's variance is then the latent one directly.
    sk2 = _sk_fixed(X, Y, HP, white=False)
    mu2, std2 = sk2.predict(Xt, return_std=True)
    np.testing.assert_allclose(mu, mu2, rtol=1e-8, atol=1e-8 * np.abs(Y).max())
    np.testing.assert_allclose(var, std2**2, rtol=1e-8)
    assert g.log_marginal_likelihood() == pytest.approx(sk2.log_marginal_likelihood_value_, rel=1e-10)

    # single-query path equals batch path and sklearn
    for i in range(3):
        m1, v1 = g.predict(Xt[i], return_var=True)
        assert m1.shape == (6,) and v1.shape == (6,)
        np.testing.assert_allclose(m1, mu[i], rtol=1e-12, atol=1e-12 * np.abs(Y).max())
        np.testing.assert_allclose(v1, var[i], rtol=1e-10)
        np.testing.assert_allclose(m1, mu_sk[i], rtol=1e-8, atol=1e-8 * np.abs(Y).max())


def test_lml_and_gradient_match_sklearn_at_other_theta():
    X, Y = _data(n=25)
    g = GPR.fit(X, Y, hyperparams=HP)
    sk = _sk_fixed(X, Y, HP, white=True)
    theta_sk = np.array([math.log(0.8**2), math.log(0.4), math.log(2.0), math.log(0.9), math.log(0.1**2)])
    lml_sk, grad_sk = sk.log_marginal_likelihood(theta_sk, eval_gradient=True, clone_kernel=True)
    lml, grad = g.log_marginal_likelihood(_sk_theta_to_ours(theta_sk, 3), eval_gradient=True)
    assert lml == pytest.approx(lml_sk, rel=1e-10)
    # chain rule: d/dlog sf = 2 d/dlog sf^2, d/dlog sn = 2 d/dlog sn^2
    expected = np.concatenate([grad_sk[1:4], [2.0 * grad_sk[0], 2.0 * grad_sk[4]]])
    np.testing.assert_allclose(grad, expected, rtol=1e-8, atol=1e-8 * np.abs(expected).max())


# ------------------------------------------------------------------------------- gradient, LOO


@pytest.mark.parametrize("theta", [
    np.log([0.3, 0.9, 2.0, 0.7, 0.05]),
    np.log([1.5, 0.2, 0.6, 2.5, 0.3]),
])
def test_lml_gradient_matches_central_differences(theta):
    X, Y = _data(n=40)
    g = GPR.fit(X, Y, hyperparams=HP)
    lml, grad = g.log_marginal_likelihood(theta, eval_gradient=True)
    assert lml == pytest.approx(g.log_marginal_likelihood(theta), rel=1e-14)
    h = 1e-5
    fd = np.empty_like(theta)
    for j in range(theta.size):
        e = np.zeros_like(theta)
        e[j] = h
        fd[j] = (g.log_marginal_likelihood(theta + e) - g.log_marginal_likelihood(theta - e)) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-7 * np.linalg.norm(grad))
    assert np.all(np.abs(grad) > 1e-3)  # the comparison is not vacuous


def test_loo_equals_explicit_refits():
    X, Y = _data(n=20, p=4)
    g = GPR.fit(X, Y, hyperparams=HP)
    mu, var = g.loo()
    assert mu.shape == (20, 4) and var.shape == (20, 4)
    # the closed form keeps the full-data standardization, so refit on standardized outputs
    ym, ys = Y.mean(axis=0), Y.std(axis=0)
    Ys = (Y - ym) / ys
    fixed = "fixed"
    kern = (ConstantKernel(HP.sigma_f**2, constant_value_bounds=fixed) * RBF(HP.length_scales, length_scale_bounds=fixed)
            + WhiteKernel(HP.sigma_n**2, noise_level_bounds=fixed))
    sf2, sn2 = HP.sigma_f**2, HP.sigma_n**2
    for i in range(20):
        keep = np.arange(20) != i
        # (a) sklearn refit: its std includes the white noise, i.e. the variance of the noisy y_i
        sk = GaussianProcessRegressor(kernel=kern, optimizer=None, normalize_y=False, alpha=0.0).fit(X[keep], Ys[keep])
        m_i, s_i = sk.predict(X[i : i + 1], return_std=True)
        np.testing.assert_allclose(mu[i], m_i[0] * ys + ym, rtol=1e-8, atol=1e-9 * np.abs(Y).max())
        np.testing.assert_allclose(var[i], s_i[0] ** 2 * ys**2, rtol=1e-8)
        # (b) plain numpy refit
        D = (X[keep][:, None, :] - X[keep][None, :, :]) / HP.length_scales
        K = sf2 * np.exp(-0.5 * np.sum(D**2, axis=-1)) + sn2 * np.eye(19)
        k = sf2 * np.exp(-0.5 * np.sum(((X[keep] - X[i]) / HP.length_scales) ** 2, axis=1))
        m_np = k @ np.linalg.solve(K, Ys[keep])
        v_np = sf2 + sn2 - k @ np.linalg.solve(K, k)
        np.testing.assert_allclose(mu[i], m_np * ys + ym, rtol=1e-8, atol=1e-9 * np.abs(Y).max())
        np.testing.assert_allclose(var[i], v_np * ys**2, rtol=1e-8)


# ------------------------------------------------------------------------------- fitting


def test_recovers_sin_and_cos():
    x = np.linspace(0.0, 2.0 * np.pi, 25)
    Y = np.column_stack([np.sin(x), 3.0 * np.cos(x) + 1.0])
    g = GPR.fit(x, Y)  # 1-D X is (n, 1)
    assert g.input_dim == 1 and g.output_dim == 2 and g.n_examples == 25
    xt = np.linspace(0.1, 2.0 * np.pi - 0.1, 101)
    mu = g.predict(xt[:, None])
    err = np.abs(mu - np.column_stack([np.sin(xt), 3.0 * np.cos(xt) + 1.0]))
    assert err[:, 0].max() < 1e-3 and err[:, 1].max() < 3e-3
    assert g.hyperparams.sigma_n < 1e-2  # noise-free data: small noise
    # scalar query for m = 1
    np.testing.assert_allclose(g.predict(1.0), [math.sin(1.0), 3.0 * math.cos(1.0) + 1.0], atol=1e-3)
    # variance small inside, large far away
    assert g.normalized_variance(1.0) < 1e-3
    assert g.normalized_variance(100.0) == pytest.approx(1.0, abs=1e-12)


def test_metres_vs_millimetres_equivalent():
    rng = np.random.default_rng(3)
    X = 0.5 + 0.1 * rng.uniform(size=(40, 3))  # metres, a 10 cm box
    Y = np.column_stack([np.sin(20 * X[:, 0]) + X[:, 1] * 5, np.cos(15 * X[:, 2]), 30 * X[:, 0] * X[:, 1]])
    Y = Y + 0.01 * rng.normal(size=Y.shape)
    g_m = GPR.fit(X, Y)
    g_mm = GPR.fit(1000.0 * X, Y)
    np.testing.assert_allclose(g_mm.hyperparams.length_scales, 1000.0 * g_m.hyperparams.length_scales, rtol=1e-6)
    assert g_mm.hyperparams.sigma_f == pytest.approx(g_m.hyperparams.sigma_f, rel=1e-6)
    assert g_mm.hyperparams.sigma_n == pytest.approx(g_m.hyperparams.sigma_n, rel=1e-6)
    Xt = 0.5 + 0.12 * rng.uniform(size=(10, 3)) - 0.01
    mu_m, var_m = g_m.predict(Xt, return_var=True)
    mu_mm, var_mm = g_mm.predict(1000.0 * Xt, return_var=True)
    np.testing.assert_allclose(mu_mm, mu_m, rtol=1e-6)
    np.testing.assert_allclose(var_mm, var_m, rtol=1e-6)
    assert g_mm.log_marginal_likelihood() == pytest.approx(g_m.log_marginal_likelihood(), rel=1e-8)


def test_optimum_at_least_as_good_as_sklearn():
    X, Y = _data(n=40, m=2, p=5, seed=7, noise=0.05)
    noise_floor = 1e-6
    g = GPR.fit(X, Y, noise_floor=noise_floor)
    scale = np.ptp(X, axis=0)
    kern = (ConstantKernel(1.0, constant_value_bounds=(1e-4, 1e4))
            * RBF(np.std(X, axis=0), length_scale_bounds=np.column_stack([1e-2 * scale, 1e2 * scale]))
            + WhiteKernel(1e-2, noise_level_bounds=(noise_floor**2, 1.0)))
    with threadpool_limits(limits=1, user_api="blas"):  # small matrices: threads only slow it down
        sk = GaussianProcessRegressor(kernel=kern, normalize_y=True, alpha=0.0, n_restarts_optimizer=8,
                                      random_state=0).fit(X, Y)
    lml_sk_at_ours = g.log_marginal_likelihood(_sk_theta_to_ours(sk.kernel_.theta, 2))
    assert lml_sk_at_ours == pytest.approx(sk.log_marginal_likelihood_value_, rel=1e-9)
    lml = g.log_marginal_likelihood()
    assert lml >= lml_sk_at_ours - 1e-6 * abs(lml_sk_at_ours)
    # and it is a stationary point within the bounds: small gradient on interior coordinates
    _, grad = g.log_marginal_likelihood(eval_gradient=True)
    assert np.abs(grad).max() < 1e-2 * Y.shape[1] * X.shape[0]


def test_fit_is_deterministic_and_keeps_given_hyperparams():
    X, Y = _data(n=25)
    a = GPR.fit(X, Y, seed=3)
    b = GPR.fit(X, Y, seed=3)
    assert a.hyperparams == b.hyperparams
    np.testing.assert_array_equal(a.predict(X[:4] + 0.01), b.predict(X[:4] + 0.01))
    g = GPR.fit(X, Y, hyperparams=HP)
    assert g.hyperparams == HP
    assert g.log_marginal_likelihood() <= a.log_marginal_likelihood() + 1e-9


def test_more_restarts_never_worse():
    X, Y = _data(n=30, seed=11, noise=0.1)
    l0 = GPR.fit(X, Y, n_restarts=0).log_marginal_likelihood()
    l6 = GPR.fit(X, Y, n_restarts=6).log_marginal_likelihood()
    assert l6 >= l0 - 1e-9 * abs(l0)


# ------------------------------------------------------------------------------- special outputs


def test_constant_column_predicted_exactly():
    X, Y = _data(n=20, p=3)
    Y = np.column_stack([Y[:, 0], np.full(20, 0.1), Y[:, 1], np.zeros(20)])
    g = GPR.fit(X, Y, hyperparams=HP)
    assert list(g.constant_outputs) == [False, True, False, True]
    Xt = np.random.default_rng(1).uniform(-3, 3, size=(5, 3))
    mu, var = g.predict(Xt, return_var=True)
    assert np.all(mu[:, 1] == 0.1) and np.all(mu[:, 3] == 0.0)
    assert np.all(var[:, 1] == 0.0) and np.all(var[:, 3] == 0.0)
    m1 = g.predict(Xt[0])
    assert m1[1] == 0.1 and m1[3] == 0.0
    mu_loo, var_loo = g.loo()
    assert np.all(mu_loo[:, 1] == 0.1) and np.all(var_loo[:, 1] == 0.0)
    # the other columns are as without the constant ones
    g2 = GPR.fit(X, Y[:, [0, 2]], hyperparams=HP)
    np.testing.assert_allclose(mu[:, [0, 2]], g2.predict(Xt), rtol=1e-12, atol=1e-12 * np.abs(Y).max())
    # all columns constant: the optimizer copes
    gc = GPR.fit(X, np.ones((20, 2)))
    assert np.all(gc.predict(Xt) == 1.0)


def test_single_example():
    g = GPR.fit(np.array([[0.1, 0.2, 0.3]]), np.array([[1.0, 2.0]]))
    np.testing.assert_array_equal(g.predict([0.5, 0.5, 0.5]), [1.0, 2.0])


def test_latent_and_normalized_variance():
    X, Y = _data(n=30)
    g = GPR.fit(X, Y, hyperparams=HP)
    Xt = np.random.default_rng(2).uniform(-1, 1, size=(8, 3))
    s = g.latent_variance(Xt)
    assert s.shape == (8,)
    _, var = g.predict(Xt, return_var=True)
    np.testing.assert_allclose(var, s[:, None] * Y.std(axis=0) ** 2, rtol=1e-12)
    assert isinstance(g.latent_variance(Xt[0]), float)
    assert g.latent_variance(Xt[0]) == pytest.approx(s[0], rel=1e-10)
    nv = g.normalized_variance(Xt)
    np.testing.assert_allclose(nv, s / HP.sigma_f**2, rtol=1e-14)
    assert np.all((nv >= 0) & (nv <= 1))
    assert g.normalized_variance(np.array([50.0, 50.0, 50.0])) == 1.0


# ------------------------------------------------------------------------------- robustness


def test_exact_duplicates_warn_and_predict_finite():
    X, Y = _data(n=20)
    Xd = np.vstack([X, X[:5]])
    Yd = np.vstack([Y, Y[:5] + 0.01])
    with pytest.warns(GprWarning, match="duplicate"):
        g = GPR.fit(Xd, Yd)
    mu, var = g.predict(X[:5], return_var=True)
    assert np.all(np.isfinite(mu)) and np.all(np.isfinite(var))
    np.testing.assert_allclose(mu, Y[:5] + 0.005, atol=0.2 * np.abs(Y).max())


def test_near_duplicates_get_jitter_with_warning():
    rng = np.random.default_rng(0)
    X = 0.3 + 1e-9 * rng.normal(size=(30, 2))  # 30 nearly identical queries
    Y = rng.normal(size=(30, 3))
    hp = GprHyperparams(length_scales=np.array([1.0, 1.0]), sigma_f=1.0, sigma_n=0.0)
    with pytest.warns(GprWarning, match=r"jitter (\S+) \(= 1e-\d\d sigma_f\^2\)"):
        g = GPR.fit(X, Y, hyperparams=hp)
    assert g.jitter >= 1e-10
    mu, var = g.predict([0.3, 0.3], return_var=True)
    assert np.all(np.isfinite(mu)) and np.all(np.isfinite(var))
    np.testing.assert_allclose(mu, Y.mean(axis=0), atol=1e-3)
    # exact duplicates with no noise: both warnings, still finite
    Xe = np.repeat([[0.1, 0.2]], 6, axis=0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ge = GPR.fit(Xe, rng.normal(size=(6, 2)), hyperparams=hp)
    msgs = [str(x.message) for x in w if issubclass(x.category, GprWarning)]
    assert any("duplicate" in s for s in msgs) and any("jitter" in s for s in msgs)
    assert np.all(np.isfinite(ge.predict([0.1, 0.2])))


def test_optimizer_survives_duplicates():
    X, Y = _data(n=15, m=2, p=2)
    X = np.vstack([X, X])
    Y = np.vstack([Y, Y])  # exact duplicate examples: the noise goes to the floor
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GprWarning)
        g = GPR.fit(X, Y)
    assert np.all(np.isfinite(g.predict(X[:3] + 0.01)))
    np.testing.assert_allclose(g.predict(X[:15]), Y[:15], atol=1e-3 * np.abs(Y).max())


def test_invalid_inputs():
    X, Y = _data(n=10)
    Xn = X.copy()
    Xn[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"X\[2, 1\] is nan"):
        GPR.fit(Xn, Y)
    Yi = Y.copy()
    Yi[3, 4] = np.inf
    with pytest.raises(ValueError, match=r"Y\[3, 4\] is inf"):
        GPR.fit(X, Yi)
    Yi[3, 4] = -np.inf
    with pytest.raises(ValueError, match=r"Y\[3, 4\] is -inf"):
        GPR.fit(X, Yi)
    with pytest.raises(ValueError, match=r"X has 10 rows .* Y has 9"):
        GPR.fit(X, Y[:9])
    with pytest.raises(ValueError, match="2-D"):
        GPR.fit(X, Y[:, 0])
    with pytest.raises(ValueError, match="2-D"):
        GPR.fit(X[None], Y)
    with pytest.raises(ValueError, match="at least one example"):
        GPR.fit(np.zeros((0, 3)), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="at least one output"):
        GPR.fit(X, np.zeros((10, 0)))
    with pytest.raises(ValueError, match="expected m = 3"):
        GPR.fit(X, Y, hyperparams=GprHyperparams(np.ones(2), 1.0, 0.1))
    with pytest.raises(ValueError, match="output_names"):
        GPR.fit(X, Y, hyperparams=HP, output_names=["a"])
    with pytest.raises(ValueError, match=r"length_scales\[1\]"):
        GprHyperparams(np.array([1.0, -1.0]), 1.0, 0.1)
    with pytest.raises(ValueError, match="sigma_f"):
        GprHyperparams(np.array([1.0]), 0.0, 0.1)

    g = GPR.fit(X, Y, hyperparams=HP)
    for bad in ([0.1, 0.2], np.zeros((4, 2)), np.zeros((2, 2, 3)), [0.1, 0.2, 0.3, 0.4], 0.5):
        with pytest.raises(ValueError, match="expected m = 3|m = 3"):
            g.predict(bad)
    with pytest.raises(ValueError, match=r"q\[1\] is not finite"):
        g.predict([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match=r"q\[2, 0\] is not finite"):
        g.predict(np.vstack([np.zeros((2, 3)), [[np.inf, 0, 0]]]))
    with pytest.raises(ValueError, match="expected m = 3"):
        g.latent_variance([0.0, 0.0])
    with pytest.raises(ValueError, match="m \\+ 2 = 5"):
        g.log_marginal_likelihood(np.zeros(3))


def test_round_trip_arrays(tmp_path):
    X, Y = _data(n=30)
    names = [f"y{j}" for j in range(Y.shape[1])]
    g = GPR.fit(X, Y, output_names=names)
    path = tmp_path / "gpr.npz"
    np.savez(path, **g.to_arrays())
    with np.load(path, allow_pickle=False) as f:
        h = GPR.from_arrays(f)
    Xt = np.random.default_rng(4).uniform(-1, 1, size=(6, 3))
    for q in (Xt, Xt[0]):
        m1, v1 = g.predict(q, return_var=True)
        m2, v2 = h.predict(q, return_var=True)
        np.testing.assert_array_equal(m1, m2)
        np.testing.assert_array_equal(v1, v2)
    assert h.hyperparams == g.hyperparams
    assert h.output_names == tuple(names)
    assert h.log_marginal_likelihood() == g.log_marginal_likelihood()
    for a, b in zip(g.loo(), h.loo()):
        np.testing.assert_array_equal(a, b)
    # predict-only: the standardized training outputs are optional
    arrays = g.to_arrays()
    del arrays["y_standardized"]
    h2 = GPR.from_arrays(arrays)
    np.testing.assert_array_equal(h2.predict(Xt), g.predict(Xt))
    with pytest.raises(ValueError, match="y_standardized"):
        h2.loo()
    bad = g.to_arrays()
    del bad["z"]
    with pytest.raises(ValueError, match="'z'"):
        GPR.from_arrays(bad)
    bad = g.to_arrays()
    bad["y_mean"] = bad["y_mean"][:-1]
    with pytest.raises(ValueError, match="'y_mean'"):
        GPR.from_arrays(bad)


def test_stored_arrays_layout():
    X, Y = _data(n=12)
    g = GPR.fit(X, Y, hyperparams=HP)
    assert g.z_scaled.flags.c_contiguous and g.z.flags.c_contiguous and g.X.flags.c_contiguous
    np.testing.assert_allclose(g.z_scaled, g.z * g.y_std, rtol=1e-15)
    Ky = g.cholesky @ g.cholesky.T
    np.testing.assert_allclose(Ky @ g.z, (Y - Y.mean(0)) / Y.std(0), atol=1e-10)
    assert not g.z.flags.writeable


# ------------------------------------------------------------------------------- property test


@st.composite
def _problems(draw):
    m = draw(st.integers(1, 3))
    n = draw(st.integers(2, 12))
    p = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 1.0, size=(n, m))
    Y = rng.normal(size=(n, p)) * rng.uniform(0.01, 100.0, size=p) + rng.normal(size=p) * 10.0
    dmin = min(np.linalg.norm(X[i] - X[j]) for i in range(n) for j in range(i))
    assume(dmin > 0.05)
    ls = dmin * np.array([draw(st.floats(0.1, 0.7)) for _ in range(m)])
    sigma_f = draw(st.floats(0.1, 10.0))
    q = rng.uniform(-0.5, 1.5, size=(5, m))
    return X, Y, GprHyperparams(length_scales=ls, sigma_f=sigma_f, sigma_n=1e-4 * sigma_f), q


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(_problems())
def test_property_variance_bounds_and_interpolation(problem):
    X, Y, hp, q = problem
    g = GPR.fit(X, Y, hyperparams=hp)
    ystd = Y.std(axis=0)
    upper = hp.sigma_f**2 * ystd**2 * (1 + 1e-12) + 1e-300
    for Q in (q, X):
        mu, var = g.predict(Q, return_var=True)
        assert np.all(var >= 0.0) and np.all(var <= upper)
        assert np.all(np.isfinite(mu))
    mu, var = g.predict(X, return_var=True)
    np.testing.assert_allclose(mu, Y, atol=1e-4 * ystd.max())
    assert np.all(var <= 1e-6 * hp.sigma_f**2 * ystd**2 + 1e-300)  # small at the data
    m0, v0 = g.predict(X[0], return_var=True)
    np.testing.assert_allclose(m0, Y[0], atol=1e-4 * ystd.max())
    assert np.all((v0 >= 0) & (v0 <= upper))


def test_lml_at_fitted_values_with_zero_noise():
    X, Y = _data(n=15)
    hp = GprHyperparams(length_scales=np.array([0.3, 0.3, 0.3]), sigma_f=1.0, sigma_n=0.0)
    g = GPR.fit(X, Y, hyperparams=hp)
    tiny = GprHyperparams(length_scales=hp.length_scales, sigma_f=1.0, sigma_n=1e-150)
    assert g.log_marginal_likelihood() == pytest.approx(GPR.fit(X, Y, hyperparams=tiny).log_marginal_likelihood(),
                                                        rel=1e-12)
    np.testing.assert_allclose(g.predict(X), Y, rtol=1e-9, atol=1e-9 * np.abs(Y).max())
