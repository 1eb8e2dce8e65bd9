"""Tests of ingress_addon.core.map.gplvm (the GPLVM map, docs/method.md §5-6).

Known answers use the oil-flow data in ``tests/data/oilflow`` (PROVENANCE.md there). The full GPLVM
on the 1000-point set takes minutes, not seconds, so it is not here: benchmarks/bench_gplvm.py runs
it and records its 1-NN errors in benchmarks/results/gplvm.md. Measured here (oil_100, default
settings): relative error of a training row reproduced by the smoothing weights at its own latent
point ~0.1 (the fitted noise, 0.081 vs sqrt(w D)/|y| = 0.105), by the interpolating weights ~0.01:
the crowded map's noise-free K is numerically singular, so the eigenvalue floor cannot be exact
there. On a small map (10 motions x 144 features, the synthesis case) the interpolating weights
reproduce each row to ~5e-13 (asserted < 1e-6) and smoothing to ~5e-3 (the fitted noise).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ingress_addon.core.map import gplvm
from ingress_addon.core.map.gplvm import GPLVM, Cancelled, loo_nn_errors, pca, variance_grid

OIL = Path(__file__).resolve().parents[1] / "data" / "oilflow"


def _need(name: str) -> Path:
    return OIL / name


@pytest.fixture(scope="module")
def oil100() -> tuple[np.ndarray, np.ndarray]:
    data = np.load(_need("oil_100.npz"))
    return data["Y"], data["labels"]


@pytest.fixture(scope="module")
def oil100_model(oil100) -> GPLVM:
    return GPLVM.fit(oil100[0], max_iters=3000)


def _structured(n: int = 30, d: int = 8, seed: int = 1) -> np.ndarray:
    """Rows on a noisy 2-D curved sheet in d dimensions (a stand-in for motion features)."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(-1.0, 1.0, (n, 2))
    basis = rng.standard_normal((4, d))
    feats = np.column_stack([t[:, 0], t[:, 1], np.sin(2 * t[:, 0]), t[:, 0] * t[:, 1]])
    return feats @ basis + 0.02 * rng.standard_normal((n, d))


# ------------------------------------------------------------------------- gradients


def test_gradient_matches_central_differences() -> None:
    rng = np.random.default_rng(0)
    n, q, d = 15, 2, 4
    yn = rng.standard_normal((n, d))
    x = rng.standard_normal((n, q))
    theta = np.log([1.3, 0.8, 0.2, 0.1])  # rbf variance, lengthscale, bias, white
    _, gx, gt = gplvm._neg_log_posterior(x, theta, yn, 1.0)
    h = 1e-5

    def f(xx: np.ndarray, tt: np.ndarray) -> float:
        return gplvm._neg_log_posterior(xx, tt, yn, 1.0)[0]

    num_x = np.zeros_like(x)
    for i in range(n):
        for k in range(q):
            e = np.zeros_like(x)
            e[i, k] = h
            num_x[i, k] = (f(x + e, theta) - f(x - e, theta)) / (2 * h)
    rel_x = np.abs(num_x - gx) / np.maximum(np.abs(gx), 1e-3 * np.abs(gx).max())
    assert rel_x.max() < 1e-4
    for j, name in enumerate(["rbf variance", "lengthscale", "bias", "white"]):
        e = np.zeros(4)
        e[j] = h
        num = (f(x, theta + e) - f(x, theta - e)) / (2 * h)
        assert abs(num - gt[j]) / max(abs(gt[j]), 1e-8) < 1e-4, name


def test_robust_cholesky_falls_back_and_rejects_nan() -> None:
    v = np.arange(5.0)[:, None]
    singular = v @ v.T  # rank 1
    chol, jitter = gplvm.robust_cholesky(singular)
    assert jitter != 0.0
    assert np.allclose(chol @ chol.T, singular, atol=1e-3 * singular.max())
    with pytest.raises(ValueError, match="NaN"):
        gplvm.robust_cholesky(np.full((3, 3), np.nan))


# ------------------------------------------------------------------------- known answers


def test_pca_loo_errors_oil100(oil100) -> None:
    y, labels = oil100
    assert loo_nn_errors(pca(y, 2), labels) == 20  # Lawrence (2005), table 2


def test_pca_loo_errors_oil1000() -> None:
    y = np.loadtxt(_need("DataTrn.txt"))
    labels = np.loadtxt(_need("DataTrnLbls.txt")).argmax(axis=1)
    assert y.shape == (1000, 12)
    assert loo_nn_errors(pca(y, 2), labels) == 162  # Lawrence (2005), table 3


def test_gplvm_loo_errors_oil100(oil100, oil100_model) -> None:
    _, labels = oil100
    m = oil100_model
    assert loo_nn_errors(m.latent, labels) <= 4  # measured 3; Lawrence (2005), table 2: 4
    # the optimisation did something: far better likelihood than at the PCA start
    start = GPLVM.fit(oil100[0], max_iters=0)
    assert m.log_posterior() > start.log_posterior() + 100.0
    # and it reached an optimum, whatever the optimiser's own stopping verdict or iteration count
    # (a newer scipy may take a few more iterations): the gradient has all but vanished
    assert _grad_norm(m) < 1e-3 * _grad_norm(start)


def _grad_norm(m: GPLVM) -> float:
    """Norm of the gradient of -log posterior over the latent points and the fitted log-parameters."""
    _, gx, gt = gplvm._neg_log_posterior(m.latent, m.log_hyper, m.train, m.prior_precision)
    return float(np.sqrt(np.sum(gx**2) + np.sum(gt[[0, 2, 3]] ** 2)))


def test_seeded_restarts_keep_the_best_fit(oil100) -> None:
    """The seed chooses the perturbed restarts; the PCA start is always one of them; same seed, same map."""
    y, labels = oil100
    one = GPLVM.fit(y, max_iters=400)
    a = GPLVM.fit(y, max_iters=400, restarts=3, seed=1)
    b = GPLVM.fit(y, max_iters=400, restarts=3, seed=1)
    c = GPLVM.fit(y, max_iters=400, restarts=3, seed=2)
    assert np.array_equal(a.latent, b.latent) and a.info == b.info
    nlps_a, nlps_c = a.info["start_neg_log_posteriors"], c.info["start_neg_log_posteriors"]
    assert nlps_a[0] == nlps_c[0] == pytest.approx(one.info["neg_log_posterior"], abs=1e-9)  # the PCA start
    assert nlps_a[1:] != nlps_c[1:]  # other seeds, other starts
    for m in (a, c):
        assert m.info["neg_log_posterior"] == min(m.info["start_neg_log_posteriors"])
        assert -m.log_posterior() == pytest.approx(m.info["neg_log_posterior"], rel=1e-9)
        assert m.log_posterior() >= one.log_posterior() - 1e-9
    print(f"oil_100, 400 iterations: 1 start {one.info['neg_log_posterior']:.1f} "
          f"({loo_nn_errors(one.latent, labels)} 1-NN errors); 3 starts seed 1 {nlps_a} "
          f"({loo_nn_errors(a.latent, labels)}); seed 2 {nlps_c} ({loo_nn_errors(c.latent, labels)})")
    with pytest.raises(ValueError, match="restarts"):
        GPLVM.fit(y, restarts=0)


def test_degenerate_data_refused_or_flagged_in_words() -> None:
    rng = np.random.default_rng(5)
    with pytest.raises(gplvm.DegenerateDataError, match="only 2 data rows: a 2-D map needs at least 3"):
        GPLVM.fit(rng.standard_normal((2, 6)))
    with pytest.raises(ValueError, match="at least 2 rows"):
        GPLVM.fit(rng.standard_normal((1, 6)))
    with pytest.raises(gplvm.DegenerateDataError, match="all 6 data rows are identical"):
        GPLVM.fit(np.tile(rng.standard_normal(4), (6, 1)) * 1e3)
    assert GPLVM.fit(rng.standard_normal((3, 4)), max_iters=50).n == 3  # three points are enough
    # rank 1: the rows lie on a line in 6-D; a 2-D map of them has one meaningless axis
    line = np.outer(rng.standard_normal(12), rng.standard_normal(6)) + 3.0
    m = GPLVM.fit(line, max_iters=200)
    assert any("vary along only 1 direction" in w and "1 of the map's 2 axes" in w
               for w in m.info["warnings"])
    assert not any("direction" in w for w in GPLVM.fit(line, 1, max_iters=50).info["warnings"])  # 1-D map
    # stopped at the cap: said so, with what to do
    capped = GPLVM.fit(_structured(), max_iters=5)
    assert not capped.info["converged"]
    assert any("did not converge" in w and "cap of 5 iterations" in w for w in capped.info["warnings"])
    assert GPLVM.from_dict(capped.to_dict()).info["warnings"] == capped.info["warnings"]
    # a well-posed fit carries no warning (the map's tolerance, motion_map.MAP_FTOL)
    assert GPLVM.fit(_structured(), max_iters=3000, ftol=1e-7).info["warnings"] == []


# ------------------------------------------------------------------------- robustness


def test_deterministic() -> None:
    y = _structured()
    a = GPLVM.fit(y, max_iters=200)
    b = GPLVM.fit(y, max_iters=200)
    assert np.array_equal(a.latent, b.latent)
    assert a.log_hyper.tolist() == b.log_hyper.tolist()
    r1 = GPLVM.fit(y, max_iters=50, init="random", seed=3)
    r2 = GPLVM.fit(y, max_iters=50, init="random", seed=3)
    r3 = GPLVM.fit(y, max_iters=50, init="random", seed=4)
    assert np.array_equal(r1.latent, r2.latent)
    assert not np.array_equal(r1.latent, r3.latent)


def test_identical_rows_do_not_crash() -> None:
    rng = np.random.default_rng(2)
    y = np.vstack([np.tile(rng.standard_normal(6), (10, 1)), rng.standard_normal((5, 6))])
    m = GPLVM.fit(y, max_iters=300)
    assert np.all(np.isfinite(m.latent)) and np.isfinite(m.log_likelihood())
    for smoothing in (True, False):
        s = m.weights(m.latent, smoothing=smoothing)
        assert np.all(np.isfinite(s))
        assert np.allclose(s.sum(axis=1), 1.0)
    # the copies share one latent point; interpolation there gives back the common row
    mean, _ = m.predict(m.latent[0])
    s = m.weights(m.latent[0], smoothing=False)
    assert np.allclose(s @ y, y[0], atol=1e-5 * np.abs(y).max())
    assert np.all(np.isfinite(mean))
    # all rows identical: refused in words (test_degenerate_data_refused_or_flagged_in_words)
    with pytest.raises(gplvm.DegenerateDataError, match="identical"):
        GPLVM.fit(np.ones((6, 3)), max_iters=20)


def test_nan_and_bad_shapes_raise() -> None:
    y = _structured()
    y[3, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        GPLVM.fit(y)
    with pytest.raises(ValueError, match="2-D"):
        GPLVM.fit(np.ones(5))
    m = GPLVM.fit(_structured(), max_iters=20)
    with pytest.raises(ValueError, match="NaN"):
        m.project(np.full(8, np.nan))
    with pytest.raises(ValueError, match="columns"):
        m.predict(np.zeros((2, 3)))


def test_data_scaling_is_stored_and_undone() -> None:
    units = np.array([1, 10, 100, 1, 1, 1, 1, 1e-3])
    y = _structured() * units
    m = GPLVM.fit(y, scale=True, max_iters=300)
    assert np.allclose(m.scale, (y - y.mean(0)).std(0))
    assert np.allclose(m.mean, y.mean(0))
    mean, _ = m.predict(m.latent)
    # scaled, the fit cannot depend on the columns' units: it is the fit of the data in one unit,
    # converted (to 1 % of each column's spread: the optimiser's path differs by rounding only)
    plain = GPLVM.fit(_structured(), scale=True, max_iters=300)
    same, _ = plain.predict(plain.latent)
    assert (np.abs(mean / units - same) / _structured().std(0)).max() < 0.01
    # and the scaling is what makes that so: unscaled, the x100 column dominates and some other
    # column is fitted far worse than 1 % of its spread
    raw = GPLVM.fit(y, scale=False, max_iters=300)
    raw_mean, _ = raw.predict(raw.latent)
    assert (np.abs(raw_mean - y) / y.std(0)).max() > 0.05
    s = m.weights(m.latent, smoothing=True)
    assert np.allclose(s @ y, mean)


# ------------------------------------------------------------------------- prediction / weights


def test_weights_sum_to_one_and_match_predict(oil100, oil100_model) -> None:
    m = oil100_model
    rng = np.random.default_rng(5)
    pts = m.latent[rng.choice(m.n, 20)] + 0.3 * rng.standard_normal((20, 2))
    for smoothing in (True, False):
        s = m.weights(pts, smoothing=smoothing)
        assert s.shape == (20, m.n)
        assert np.allclose(s.sum(axis=1), 1.0, atol=1e-10)
    mean, _ = m.predict(pts)
    assert np.allclose(m.weights(pts, smoothing=True) @ oil100[0], mean, atol=1e-10)
    single = m.weights(pts[0])
    assert single.shape == (m.n,) and np.isclose(single.sum(), 1.0)


def _row_errors(m: GPLVM, y: np.ndarray, smoothing: bool) -> np.ndarray:
    """Relative error of each training row rebuilt from the weights at its own latent point."""
    norm = np.linalg.norm(y - y.mean(0), axis=1)
    return np.linalg.norm(m.weights(m.latent, smoothing=smoothing) @ y - y, axis=1) / norm


def test_weights_reproduce_rows_on_a_small_map() -> None:
    # 10 motions of one group (the synthesis case): interpolation is exact, smoothing is not
    rng = np.random.default_rng(10)
    t = rng.uniform(-1.0, 1.0, (10, 2))
    feats = np.column_stack([t, np.sin(t[:, 0]), np.cos(t[:, 1]), t[:, 0] * t[:, 1], t[:, 0] ** 2])
    y = feats @ rng.standard_normal((6, 144)) + 0.05 * rng.standard_normal((10, 144))
    m = GPLVM.fit(y)
    interp = _row_errors(m, y, smoothing=False)
    smooth = _row_errors(m, y, smoothing=True)
    assert interp.max() < 1e-6  # measured ~1e-12
    assert np.median(smooth) > 1e-3  # measured ~5e-3: the fitted noise
    # between neighbouring motions the interpolating weights stay moderate
    d = np.linalg.norm(m.latent[:, None] - m.latent[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    mid = 0.5 * (m.latent + m.latent[d.argmin(1)])
    assert np.abs(m.weights(mid, smoothing=False)).max() < 2.0  # measured ~0.96


def test_weights_on_a_crowded_map(oil100, oil100_model) -> None:
    # 100 oil-flow points crowd the map: noise-free K is numerically singular (cond ~1e15), so
    # the floored interpolation cannot be exact; smoothing reproduces up to the fitted noise
    y = oil100[0]
    m = oil100_model
    interp = _row_errors(m, y, smoothing=False)
    smooth = _row_errors(m, y, smoothing=True)
    norm = np.linalg.norm(y - y.mean(0), axis=1)
    noise_rel = np.sqrt(m.white_variance * y.shape[1]) / np.median(norm)
    assert 0.3 * noise_rel < np.median(smooth) < 3.0 * noise_rel  # measured 0.081 vs 0.105
    assert np.median(interp) < 0.5 * np.median(smooth)  # measured ~0.011
    d = np.linalg.norm(m.latent[:, None] - m.latent[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    mid = 0.5 * (m.latent + m.latent[d.argmin(1)])
    assert np.abs(m.weights(mid, smoothing=True)).max() < 2.0  # measured ~1.4
    assert np.abs(m.weights(mid, smoothing=False)).max() > 5.0  # measured ~64: ill-conditioned


def test_predict_at_training_points(oil100, oil100_model) -> None:
    y = oil100[0]
    m = oil100_model
    mean, var = m.predict(m.latent)
    assert mean.shape == y.shape and var.shape == (m.n,)
    resid = np.mean((mean - y) ** 2)
    assert resid < 2.0 * m.white_variance  # the posterior mean fits the data up to the noise
    assert np.all(var < m.white_variance)  # certain at the data ...
    _, far = m.predict(np.array([[50.0, 50.0]]))
    assert np.isclose(far[0], m.rbf_variance + m.bias_variance, rtol=1e-6)  # ... not far away
    _, var_n = m.predict(m.latent[:3], include_noise=True)
    assert np.allclose(var_n, var[:3] + m.white_variance)


def test_variance_grid_matches_predict(oil100_model) -> None:
    m = oil100_model
    lo, hi = m.latent.min(0) - 0.5, m.latent.max(0) + 0.5
    grid = variance_grid(m, (lo[0], hi[0], lo[1], hi[1]), (7, 5))
    assert grid.shape == (5, 7)
    gx, gy = np.linspace(lo[0], hi[0], 7), np.linspace(lo[1], hi[1], 5)
    pts = np.array([[x, y] for y in gy for x in gx])
    assert np.allclose(grid.ravel(), m.predict(pts)[1], rtol=1e-8, atol=1e-12)


def test_project_training_row_lands_near_its_point(oil100, oil100_model) -> None:
    y = oil100[0]
    m = oil100_model
    idx = [0, 17, 42, 77]
    z = m.project(y[idx])
    assert z.shape == (4, 2)
    dist = np.linalg.norm(z - m.latent[idx], axis=1)
    spread = np.linalg.norm(m.latent.std(0))
    assert dist.max() < 0.05 * spread, dist
    one = m.project(y[5])
    assert one.shape == (2,)


# ------------------------------------------------------------------------- serialisation, cancel


def test_to_dict_round_trip(oil100_model) -> None:
    m = oil100_model
    text = json.dumps(m.to_dict())
    back = GPLVM.from_dict(json.loads(text))
    pts = m.latent[:5] + 0.1
    for a, b in zip(m.predict(pts), back.predict(pts), strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(m.weights(pts), back.weights(pts))
    assert back.log_likelihood() == m.log_likelihood()
    with pytest.raises(ValueError, match="format"):
        GPLVM.from_dict({"format": "something else"})


def test_cancel_leaves_nothing_half_done() -> None:
    y = _structured()
    seen: list[tuple[int, float]] = []

    def stop_at_5(it: int, nll: float) -> bool:
        seen.append((it, nll))
        return it < 5

    model = None
    with pytest.raises(Cancelled):
        model = GPLVM.fit(y, callback=stop_at_5)
    assert model is None
    assert [s[0] for s in seen] == [1, 2, 3, 4, 5]
    # the reported objective is the optimiser's accepted iterate: a line search only accepts a
    # decrease, so it never goes up (isfinite alone would pass on any number)
    nll = [s[1] for s in seen]
    assert all(b <= a for a, b in zip(nll, nll[1:])), nll
    assert nll[-1] < nll[0]

    def boom(it: int, nll: float) -> bool:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        GPLVM.fit(y, callback=boom)
    # a callback returning None or True does not cancel; max_iters caps the iterations
    calls: list[int] = []
    m = GPLVM.fit(y, callback=lambda it, nll: calls.append(it), max_iters=7)
    assert 1 <= m.info["iterations"] <= 7 and max(calls) <= 7


def test_loo_nn_errors_small_case() -> None:
    x = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 5.0], [5.1, 5.0], [0.05, 0.05]])
    assert loo_nn_errors(x, [0, 0, 1, 1, 0]) == 0
    assert loo_nn_errors(x, [0, 1, 1, 1, 0]) == 1  # point 1's nearest neighbour is point 4


# ------------------------------------------------------------------------- sparse (DTC) model


def test_sparse_gradient_matches_central_differences() -> None:
    rng = np.random.default_rng(3)
    n, q, d, m = 25, 2, 4, 7
    yn = rng.standard_normal((n, d))
    x, z = rng.standard_normal((n, q)), rng.standard_normal((m, q))
    theta = np.log([1.3, 0.8, 0.2, 0.1])
    yy = float(np.sum(yn * yn))

    def f(xx: np.ndarray, zz: np.ndarray, tt: np.ndarray) -> float:
        return gplvm._sparse_neg_log_posterior(xx, zz, tt, yn, yy, 0.5)[0]

    _, gx, gz, gt = gplvm._sparse_neg_log_posterior(x, z, theta, yn, yy, 0.5)
    h = 1e-6
    for arr, grad in ((x, gx), (z, gz), (theta, gt)):
        num = np.zeros_like(arr)
        for idx in np.ndindex(arr.shape):
            e = np.zeros_like(arr)
            e[idx] = h
            args = [x, z, theta]
            k = [a is arr for a in args].index(True)
            hi, lo = list(args), list(args)
            hi[k], lo[k] = arr + e, arr - e
            num[idx] = (f(*hi) - f(*lo)) / (2 * h)
        assert np.max(np.abs(num - grad)) < 1e-5 * max(1.0, np.abs(grad).max())


def test_sparse_likelihood_with_every_point_inducing_is_the_full_one() -> None:
    """Z = X makes the DTC covariance F U^-1 F^T + w I the full K (up to the inducing jitter)."""
    rng = np.random.default_rng(4)
    yn = rng.standard_normal((30, 5))
    x = rng.standard_normal((30, 2))
    theta = np.log([1.1, 1.0, 0.3, 0.2])
    full = gplvm._neg_log_posterior(x, theta, yn, 0.01)[0]
    sparse = gplvm._sparse_neg_log_posterior(x, x, theta, yn, float(np.sum(yn * yn)), 0.01)[0]
    assert sparse == pytest.approx(full, rel=1e-4)
    few = gplvm._sparse_neg_log_posterior(x, x[:5], theta, yn, float(np.sum(yn * yn)), 0.01)[0]
    assert few > full + 1.0  # 5 inducing points explain less: a worse (higher) -log p


@pytest.fixture(scope="module")
def oil1000() -> tuple[np.ndarray, np.ndarray]:
    return np.loadtxt(_need("DataTrn.txt")), np.loadtxt(_need("DataTrnLbls.txt")).argmax(axis=1)


@pytest.fixture(scope="module")
def sparse1000(oil1000) -> GPLVM:
    """One BLAS thread, as train_map fits: a second thread changes the rounding and so the path to
    one of the many local optima (measured: 2 errors with one thread, 4 with two)."""
    from ingress_addon.core.map.blas import limit_blas_threads

    restore = limit_blas_threads(1)
    try:
        return GPLVM.fit(oil1000[0], inducing=gplvm.SPARSE_INDUCING, max_iters=1000)
    finally:
        restore()


def test_sparse_map_of_oil1000_separates_the_classes(oil1000, sparse1000) -> None:
    """The full map has 1 latent 1-NN error here (benchmarks/results/gplvm.md): within 1 of it."""
    m = sparse1000
    assert m.sparse and m.inducing.shape == (gplvm.SPARSE_INDUCING, 2)
    errors = loo_nn_errors(m.latent, oil1000[1])
    print(f"sparse oil 1000: {errors} latent 1-NN errors, {m.info['iterations']} iterations")
    assert errors <= 2
    start = GPLVM.fit(oil1000[0], inducing=gplvm.SPARSE_INDUCING, max_iters=0)
    assert m.log_posterior() > start.log_posterior() + 1000.0


def test_sparse_model_weights_variance_image_projection_and_file(oil1000, sparse1000) -> None:
    m = sparse1000
    y = oil1000[0]
    lo, hi = m.latent.min(0) - 1.0, m.latent.max(0) + 1.0
    pts = np.column_stack([np.linspace(lo[0], hi[0], 7), np.linspace(hi[1], lo[1], 7)])
    s = m.weights(pts)
    assert s.shape == (7, 1000) and np.allclose(s.sum(axis=1), 1.0)
    mean, var = m.predict(pts)
    assert np.allclose(s @ y, mean, atol=1e-8 * np.abs(y).max())  # weights blend the posterior mean
    # the variance image is the predictive variance on the grid, low on the data, high off it
    bounds = (lo[0], hi[0], lo[1], hi[1])
    grid = variance_grid(m, bounds, (9, 8))
    gx, gy = np.linspace(lo[0], hi[0], 9), np.linspace(lo[1], hi[1], 8)
    at = np.array([[gx[i], gy[j]] for j in range(8) for i in range(9)])
    # (the same a + b - k C k^T summed in another order: C = U^-1 - w A^-1 has large entries)
    tol = 1e-6 * (m.rbf_variance + m.bias_variance)
    assert np.allclose(grid.ravel(), m.predict(at)[1], rtol=0.0, atol=tol)
    on_data = m.predict(m.latent[:50])[1]
    far = m.predict(m.latent.max(0) + 10.0)[1]
    assert far > 10 * np.median(on_data) and far <= m.rbf_variance + m.bias_variance + 1e-12
    # a training row projects back near its own latent point
    back = m.project(y[:5])
    spread = np.ptp(m.latent, axis=0).max()
    assert np.max(np.linalg.norm(back - m.latent[:5], axis=1)) < 0.05 * spread
    # the file keeps the inducing points; a reloaded model predicts the same
    again = GPLVM.from_dict(json.loads(json.dumps(m.to_dict())))
    assert again.sparse and np.array_equal(again.inducing, m.inducing)
    assert np.allclose(again.predict(pts)[0], mean, rtol=1e-12, atol=1e-12)
    assert again.log_posterior() == pytest.approx(m.log_posterior(), rel=1e-12)


def test_the_sparse_model_is_chosen_above_the_measured_size() -> None:
    rng = np.random.default_rng(6)
    above = _structured(n=gplvm.SPARSE_ABOVE + 1, d=6, seed=2)
    m = GPLVM.fit(above, max_iters=3)
    assert m.sparse and m.info["inducing"] == gplvm.SPARSE_INDUCING
    small = GPLVM.fit(rng.standard_normal((40, 6)), max_iters=3)
    assert not small.sparse and small.info["inducing"] == 0
    assert small.to_dict()["version"] == 1  # a full map's file is readable by the previous version
    assert not GPLVM.fit(above, max_iters=1, inducing=None).sparse
    with pytest.raises(ValueError, match="inducing"):
        GPLVM.fit(above, inducing="many")
