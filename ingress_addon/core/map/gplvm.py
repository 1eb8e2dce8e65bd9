"""Gaussian-process latent variable model (Lawrence 2004/2005): the 2-D map of docs/method.md §5.

Pure numpy/scipy (never imports bpy) and works on any N x D array.

Model
-----
The rows of Y (N x D) are centred (the column mean is stored in ``mean``) and, only if
``scale=True``, divided by the column standard deviation (stored in ``scale``; columns with zero
spread keep scale 1).  Default ``scale=False``: the motion features share units, and PCA of the
centred, unscaled oil-flow data reproduces Lawrence's reference (20 / 162 latent 1-NN errors),
while scaling it does not (38 / 264).  Every column of the normalised data Yn is an independent
GP over the latent points X (N x q) with the kernel::

    k(x, x') = a exp(-|x - x'|^2 / (2 l^2)) + b + w [x is x']      (RBF + bias + white)

The fit maximises log p(Yn | X, theta) + log N(X | 0, I / prior_precision) jointly over X and the
log-parametrised hyper-parameters theta = (log a, log b, log w) -- and log l if
``fit_lengthscale=True`` -- with L-BFGS-B (unbounded, in log space) and analytic gradients.

Why the lengthscale is fixed by default: K depends on X only through X / l, so with any prior on X
the joint optimum does not exist -- the prior keeps rewarding a smaller map, X and l shrink together
without end (measured on oil_100 with l free and X ~ N(0, I): l = 0.36, 0.05, 0.02, 0.009 after
100, 1000, 3000, 10000 iterations, never converging).  Fixing l = 1 removes exactly that redundant
direction: the latent unit is the lengthscale and the prior's width is measured in lengthscales.
The gradient with respect to log l is still implemented (and tested) for ``fit_lengthscale=True``.

Fixed global settings (chosen once, the same for every data set; benchmarks/results/gplvm.md lists
what else was tried): l = 1; prior_precision = 0.01, i.e. X ~ N(0, 10^2 I), a weak prior that only
stops points drifting away; X starts at the PCA projection scaled so that the first component has
unit standard deviation (the components' aspect ratio is kept); initial a = mean column variance
of Yn, b = w = 0.1 a; L-BFGS-B memory 10, ftol 1e-10, gtol 1e-6, max_iters 1000.  On oil-flow this
gives 3 latent 1-NN errors on 100 points (Lawrence: 4) and 1 on 1000 (Lawrence: 1); a stronger
prior (0.1, 1) or starting at the prior's scale did worse on the 1000 points.  The objective has
many local optima: which one L-BFGS-B reaches depends on the path, so results are deterministic
(PCA signs fixed by convention) but not stable under tiny changes of the input.  ``restarts`` > 1
also fits from the PCA start plus seeded perturbations of it (``RESTART_PERTURBATION``) and keeps
the best log posterior: that is what ``seed`` chooses (and the draw of ``init="random"``).

Robustness: NaN / inf in Y raises ValueError; the Cholesky factorisation falls back to a
geometrically increasing jitter (1e-10 .. 1e-1 of the mean diagonal) and then to an eigenvalue
clip; some identical rows are fine (the white term keeps K positive definite); the log-parameters
are clipped to +-40 around their start inside the objective as an overflow guard.  Degenerate data
is refused or flagged in plain words (``check_data``): fewer rows than the map has dimensions + 1,
all rows identical (refused), rows on a line for a 2-D map, a fit that did not converge (warnings
in ``info["warnings"]``).

Blend weights for synthesis (docs/method.md §6)
-------------------------------------------------
``weights(r, smoothing)`` returns s = w + (1 - sum w) / N with w = K^-1 k(r), k(r) the noise-free
cross-covariance (RBF + bias).  With centred features, s @ Y equals the posterior mean ``predict``.

* ``smoothing=True`` (default): K includes the white term.  At a training point r_i the blend
  reproduces row i up to the fitted noise: measured relative error 5e-3 (10 x 144 synthetic
  motions, 5 % noise), 2e-2 (40 x 144, four groups), 8e-2 (oil_100); weights at the midpoints
  between neighbouring points stay below 1.5 in magnitude in all three.
* ``smoothing=False`` (interpolating): K excludes the white term and is inverted through its
  eigen-decomposition with the eigenvalues floored at ``interp_floor`` (default 1e-9) times the
  largest -- a pseudo-inverse, so coincident points get the average of their rows instead of an
  infinite weight.  Exact only where the noise-free K is well conditioned: relative error 4e-13 on
  the 10-motion map (midpoint weights < 1), but on crowded maps the noise-free K is numerically
  singular (condition ~1e16) and the floored inverse is neither exact (1e-2 on 40 x 144 and
  oil_100) nor tame (midpoint weights up to 64 on oil_100).  A larger floor tames the weights but
  then reproduces no better than smoothing (floor 1e-6 on 40 x 144: the same 1e-2 as smoothing).

Recommendation: synthesis should use the smoothing weights (the default).  They are the GP
posterior mean, bounded and smooth everywhere on the map, and they reproduce a motion at its own
point up to what the 2-D map cannot explain (the fitted noise; ~0.5-2 % of a motion's deviation from
the mean on synthesis-sized data).  Interpolation with a conditioning floor does give exact motions
on small, well-separated maps, but its weights blow up as soon as motions crowd, and the same
floor cannot serve both cases.  If exact reproduction at the measured motions is required, add a
local correction on top of the smoothing weights (e.g. s + sum_i c_i(r) (e_i - s(r_i)) with a
compact bump c_i, c_i(r_i) = 1, which keeps sum s = 1) rather than dropping the noise term.

Sparse model (many motions)
---------------------------
``fit(inducing=M)`` replaces the N x N covariance by the DTC approximation through M inducing points
(Lawrence 2007) plus Titsias' (2009) trace term, optimised together with the latent points: one step
costs N M^2 + N M D instead of N^3 (7x cheaper at 1000 rows, 20x at 2000 with M = 150; measured in
benchmarks/results/gplvm.md).  ``inducing="auto"`` (the default) keeps the exact
model up to ``SPARSE_ABOVE`` rows.  predict, weights (the DTC posterior mean), variance_grid,
project and the file (version 2, with ``inducing``) all work on it.

References: N. D. Lawrence, NIPS 2004; JMLR 6 (2005) 1783-1816; "Learning for larger datasets with the
Gaussian process latent variable model", AISTATS 2007; M. Titsias, AISTATS 2009.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import linalg, optimize
from scipy.linalg import blas, lapack
from scipy.spatial.distance import cdist

from .gp import LOG_2PI as _LOG_2PI
from .gp import chol_inverse as _chol_inverse
from .gp import factor_inverse, gaussian_nll, robust_cholesky
from .gp import sqdist as _sqdist

__all__ = [
    "Cancelled",
    "DegenerateDataError",
    "check_data",
    "GPLVM",
    "loo_nn_errors",
    "pca",
    "variance_grid",
]

FORMAT_NAME = "ingress_addon.gplvm"
FORMAT_VERSION = 2
"""2 adds ``inducing`` (a sparse model); a full model is still written as version 1."""

ProgressCallback = Callable[[int, float], bool | None]


RESTART_PERTURBATION = 0.15
"""Standard deviation (latent units, i.e. lengthscales) of the noise added to the start of the
restarts after the first: it moves points within their neighbourhood and keeps the PCA start's
global layout (0.5 scrambled it: on the sample set every perturbed start ended 200-700 nats worse).
Measured on oil_100 (4 starts, seed 1): a perturbed start wins, 1 latent 1-NN error instead of 3."""
IDENTICAL_TOL = 1e-12
"""Rows whose spread is below this times their magnitude count as identical (round-off)."""
RANK_TOL = 1e-9
"""A singular value below this times the largest counts as zero (the data's rank)."""


class DegenerateDataError(ValueError):
    """Data no map can be fitted to (too few rows, all rows identical); the message says why."""


def check_data(y: Any, latent_dim: int = 2) -> list[str]:
    """Refuse data a latent_dim-D map cannot be fitted to; return warnings for doubtful data.

    * fewer than latent_dim + 1 rows: DegenerateDataError (two points in a 2-D map always fall on
      one line and the fit pulls them together into one spot: the map shows nothing);
    * all rows identical (to round-off): DegenerateDataError (there is nothing to lay out);
    * rows spanning fewer than latent_dim directions (e.g. all on one line): a warning, since the
      extra map axes then carry only noise.
    """
    arr = _as_data(y)
    n = arr.shape[0]
    if n < latent_dim + 1:
        raise DegenerateDataError(
            f"only {n} data rows: a {latent_dim}-D map needs at least {latent_dim + 1} "
            f"(with fewer, the points collapse onto one spot and the map says nothing)")
    yc = arr - arr.mean(axis=0)
    spread = float(np.abs(yc).max())
    if spread <= IDENTICAL_TOL * max(float(np.abs(arr).max()), 1e-300):
        raise DegenerateDataError(f"all {n} data rows are identical: there is nothing to lay out on a map")
    sv = np.linalg.svd(yc, compute_uv=False)
    rank = int(np.count_nonzero(sv > RANK_TOL * sv[0]))
    if rank < latent_dim:
        return [f"the data vary along only {rank} direction{'s' if rank != 1 else ''} (the rows lie on "
                f"{'a line' if rank == 1 else 'a flat subspace'}): {latent_dim - rank} of the map's "
                f"{latent_dim} axes carry no information"]
    return []


class Cancelled(Exception):  # noqa: N818 (the name callers catch: "fit was cancelled")
    """Raised by ``GPLVM.fit`` when the progress callback asks to stop; no model is returned."""


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _as_data(y: Any, name: str = "Y") -> np.ndarray:
    """Validate an N x D float array (N >= 2, finite) and return a float64 copy."""
    arr = np.array(y, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array (N x D), got shape {arr.shape}")
    if arr.shape[0] < 2 or arr.shape[1] < 1:
        raise ValueError(f"{name} needs at least 2 rows and 1 column, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        rows = np.unique(np.nonzero(bad)[0])
        shown = ", ".join(str(r) for r in rows[:10]) + (" ..." if rows.size > 10 else "")
        raise ValueError(f"{name} contains NaN or infinite values (rows {shown})")
    return arr


def pca(y: Any, q: int = 2) -> np.ndarray:
    """Project the centred (unscaled) rows of y onto their q principal components (N x q).

    Sign convention: the largest-magnitude loading of every component is positive, so the result
    does not depend on the LAPACK build.  Components beyond rank(y) are zero.
    """
    arr = _as_data(y)
    if q < 1:
        raise ValueError(f"q must be >= 1, got {q}")
    yc = arr - arr.mean(axis=0)
    _, _, vt = np.linalg.svd(yc, full_matrices=False)
    vt = vt[:q]
    sign = np.sign(vt[np.arange(vt.shape[0]), np.argmax(np.abs(vt), axis=1)])
    sign[sign == 0] = 1.0
    proj = yc @ (vt * sign[:, None]).T
    if proj.shape[1] < q:
        proj = np.hstack([proj, np.zeros((proj.shape[0], q - proj.shape[1]))])
    return proj


def loo_nn_errors(x: Any, labels: Any) -> int:
    """Leave-one-out 1-nearest-neighbour classification errors in latent space (Euclidean).

    Ties go to the lowest index.  This is the metric of Lawrence (2005), tables 2 and 3.
    """
    pts = np.asarray(x, dtype=float)
    lab = np.asarray(labels)
    if pts.ndim != 2 or lab.shape != (pts.shape[0],):
        raise ValueError(f"need x (N x q) and labels (N,), got {pts.shape} and {lab.shape}")
    d = _sqdist(pts, pts)
    np.fill_diagonal(d, np.inf)
    return int(np.count_nonzero(lab[np.argmin(d, axis=1)] != lab))


# --------------------------------------------------------------------------------------------
# objective
# --------------------------------------------------------------------------------------------


def _neg_log_posterior(
    x: np.ndarray, log_theta: np.ndarray, yn: np.ndarray, prior_precision: float
) -> tuple[float, np.ndarray, np.ndarray]:
    """-log p(Yn | X, theta) - log N(X | 0, I/prior_precision), and its gradients (X, log theta).

    With K = a E + b + w I, E_ij = exp(-r_ij^2 / 2 l^2) and G = dL/dK = (alpha alpha^T - D K^-1) / 2
    (alpha = K^-1 Yn): dL/dlog a = sum(G * aE), dL/dlog l = sum(G * aE * r^2) / l^2,
    dL/dlog b = b sum(G), dL/dlog w = w tr(G), dL/dx_i = -2/l^2 sum_j (G * aE)_ij (x_i - x_j).
    """
    n, d = yn.shape
    q = x.shape[1]
    a, ell, b, w = np.exp(log_theta)
    r2 = cdist(x, x, "sqeuclidean") if x.shape[0] > 1 else np.zeros((1, 1))
    krbf = np.multiply(r2, -0.5 / (ell * ell))
    np.exp(krbf, out=krbf)
    krbf *= a
    k = krbf + b
    k.flat[:: n + 1] += w
    nll, g, _ = gaussian_nll(k, yn)
    nll += 0.5 * prior_precision * float(np.vdot(x, x))
    nll += 0.5 * n * q * (_LOG_2PI - math.log(prior_precision))
    g *= -1.0  # G = -dL/dK
    m = g * krbf
    msum = m.sum(axis=1)
    grad_log = -np.array(
        [
            float(msum.sum()),
            float(np.vdot(m, r2)) / (ell * ell),
            b * float(g.sum()),
            w * float(np.trace(g)),
        ]
    )
    grad_x = (2.0 / (ell * ell)) * (msum[:, None] * x - m @ x)
    grad_x += prior_precision * x
    return nll, grad_x, grad_log


SPARSE_ABOVE = 1000
"""``GPLVM.fit(inducing="auto")`` fits the sparse model to more rows than this (the full model up to
it).  Measured (benchmarks/results/gplvm.md): the full model's cost per iteration grows as N^3 (65 ms
at N = 1000 on one core), the sparse one's as N M^2 (M = SPARSE_INDUCING); on oil-flow's 1000 rows the
sparse map's latent 1-NN errors are within 1 of the full map's, so up to 1000 rows the exact model is
affordable and kept, above it the full one stops being interactive (minutes per fit)."""
SPARSE_INDUCING = 150
"""Inducing points of an automatically chosen sparse model."""
INDUCING_JITTER = 1e-6
"""Kuu gets (a + b) times this on its diagonal (part of the model, so the gradient is exact)."""


def farthest_points(x: np.ndarray, m: int) -> np.ndarray:
    """Indices of m rows of x spread over its extent (greedy farthest-point order, deterministic:
    the first is the row nearest the centroid).  The inducing points start there."""
    n = x.shape[0]
    m = min(m, n)
    first = int(np.argmin(np.sum((x - x.mean(axis=0)) ** 2, axis=1)))
    idx = [first]
    dist = np.sum((x - x[first]) ** 2, axis=1)
    for _ in range(m - 1):
        nxt = int(np.argmax(dist))
        idx.append(nxt)
        dist = np.minimum(dist, np.sum((x - x[nxt]) ** 2, axis=1))
    return np.array(idx)


def _sparse_neg_log_posterior(
    x: np.ndarray, z: np.ndarray, log_theta: np.ndarray, yn: np.ndarray, yy: float, prior_precision: float
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """The sparse -log posterior and its gradients (X, Z, log theta): the DTC likelihood
    (deterministic training conditional, Lawrence 2007) plus Titsias' (2009) trace term
    D/2w tr(K - F U^-1 F^T), which makes it a lower bound of the exact likelihood and keeps the
    inducing points where the data are (without it, on 10,000 x 144 motions the rbf variance ran
    off to 5e7 within 54 iterations and the inducing points degenerated).

    The training covariance is approximated through M inducing points Z: C = F U^-1 F^T + w I with
    F = k(X, Z), U = k(Z, Z) (RBF + bias, plus jitter), w the white variance.  Written in the
    whitened, well-conditioned form (U = Lu Lu^T, V = Lu^-1 F^T, S = (I + V V^T / w)^-1, H = V Y),
    so nothing large cancels: -log p = D/2 (N log w - log|S|) + (tr Y^T Y - tr H^T S H / w) / 2w
    + N D/2 log 2 pi, and with B = Lu^-T S H / w (= A^-1 F^T Y, A = w U + F^T F), R = Lu^-1:
    dL/dF = D V^T S R / w + (F B - Y) B^T / w,  dL/dU = -D R^T S V V^T R / 2w + B B^T / 2.
    One evaluation costs N M^2 + N M D.
    """
    n, d = yn.shape
    m, q = z.shape
    a, ell, b, w = np.exp(log_theta)
    inv_l2 = 1.0 / (ell * ell)
    r2f = cdist(x, z, "sqeuclidean")
    r2u = cdist(z, z, "sqeuclidean")
    frbf = np.exp(r2f * (-0.5 * inv_l2))
    frbf *= a
    urbf = np.exp(r2u * (-0.5 * inv_l2))
    urbf *= a
    f = frbf + b
    u = urbf + b
    u.flat[:: m + 1] += INDUCING_JITTER * (a + b)
    lu, info = lapack.dpotrf(u, lower=1, clean=1)
    if info != 0:
        lu, _ = robust_cholesky(u)
    rinv, info = lapack.dtrtri(lu, lower=1)
    if info != 0:  # pragma: no cover - only on a singular factor
        raise linalg.LinAlgError(f"dtrtri failed (info={info})")
    rinv = np.tril(rinv)
    v = rinv @ f.T  # M x N
    vvt = v @ v.T
    sig = vvt / w
    sig.flat[:: m + 1] += 1.0
    logdet_sig, smat, _ = factor_inverse(sig)
    h = v @ yn  # M x D
    sh = smat @ h
    e2 = float(np.vdot(h, sh))
    fit = yy - e2 / w
    trace_gap = n * (a + b) - float(np.vdot(v, v))  # tr(K - F U^-1 F^T) >= 0
    nll = 0.5 * (d * (n * math.log(w) + logdet_sig) + fit / w + n * d * _LOG_2PI)
    nll += 0.5 * d * trace_gap / w
    nll += 0.5 * prior_precision * float(np.vdot(x, x))
    nll += 0.5 * n * q * (_LOG_2PI - math.log(prior_precision))
    bm = rinv.T @ sh / w  # M x D
    svr = smat @ rinv  # S R
    gf = v.T @ svr
    gf *= d / w
    gf += (f @ bm - yn) @ bm.T / w
    gf -= (d / w) * (v.T @ rinv)  # the trace term: -(D / 2w) tr(F U^-1 F^T)
    gu = rinv.T @ (smat @ vvt) @ rinv
    gu -= rinv.T @ vvt @ rinv  # the trace term's D/2w R^T V V^T R
    gu *= -0.5 * d / w
    gu += 0.5 * (bm @ bm.T)
    gu = 0.5 * (gu + gu.T)
    vts = v.T @ sh  # N x D: V^T S H
    ds = 0.5 * (d * n / w - d * float(np.vdot(smat, vvt)) / (w * w) - fit / (w * w) + e2 / w**3
                - float(np.vdot(vts, vts)) / w**4 - d * trace_gap / (w * w))
    mf = gf * frbf
    mu = gu * urbf
    mf_rows, mf_cols, mu_rows = mf.sum(axis=1), mf.sum(axis=0), mu.sum(axis=1)
    grad_x = -inv_l2 * (mf_rows[:, None] * x - mf @ z)
    grad_x += prior_precision * x
    grad_z = inv_l2 * (mf.T @ x - mf_cols[:, None] * z)
    grad_z -= 2.0 * inv_l2 * (mu_rows[:, None] * z - mu @ z)
    tr_gu = float(np.trace(gu))
    grad_log = np.array(
        [
            float(mf_rows.sum() + mu_rows.sum()) + INDUCING_JITTER * a * tr_gu + 0.5 * d * n * a / w,
            inv_l2 * (float(np.vdot(mf, r2f)) + float(np.vdot(mu, r2u))),
            b * (float(gf.sum()) + float(gu.sum())) + INDUCING_JITTER * b * tr_gu + 0.5 * d * n * b / w,
            w * ds,
        ]
    )
    return nll, grad_x, grad_z, grad_log


# --------------------------------------------------------------------------------------------
# model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GPLVM:
    """A fitted GPLVM.  Build one with ``GPLVM.fit(Y)``; treat it as immutable.

    Attributes: ``latent`` (N x q latent points), ``rbf_variance`` a, ``lengthscale`` l,
    ``bias_variance`` b, ``white_variance`` w, ``mean`` (D,), ``scale`` (D,), ``train`` (the
    normalised training rows Yn = (Y - mean) / scale), ``prior_precision``, ``interp_floor``
    (relative eigenvalue floor of the interpolating weights) and ``info`` (optimiser report).
    """

    latent: np.ndarray
    train: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    rbf_variance: float
    lengthscale: float
    bias_variance: float
    white_variance: float
    prior_precision: float = 0.01
    interp_floor: float = 1e-9
    info: dict[str, Any] = field(default_factory=dict)
    inducing: np.ndarray | None = None
    """M x q inducing points of a sparse (DTC) model; None for the full GPLVM."""
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # private read-only copies: the cached factorisations must never go stale
        for name in ("latent", "train", "mean", "scale"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        if self.inducing is not None:
            arr = np.array(self.inducing, dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, "inducing", arr)

    # ---------------------------------------------------------------- fitting
    @classmethod
    def fit(
        cls,
        y: Any,
        latent_dim: int = 2,
        *,
        max_iters: int = 1000,
        prior_precision: float = 0.01,
        scale: bool = False,
        init: str = "pca",
        init_latent: Any = None,
        seed: int = 0,
        restarts: int = 1,
        perturbation: float = RESTART_PERTURBATION,
        callback: ProgressCallback | None = None,
        interp_floor: float = 1e-9,
        fit_lengthscale: bool = False,
        lengthscale: float = 1.0,
        gtol: float = 1e-6,
        ftol: float = 1e-10,
        maxcor: int = 10,
        inducing: int | str | None = "auto",
    ) -> GPLVM:
        """Fit a GPLVM to the rows of y (N x D) and return a new model (see the module docstring).

        ``scale``: also divide the centred columns by their standard deviation (default: centre
        only).  ``prior_precision``: p of the latent prior N(0, I / p), in lengthscale units.
        ``init``: "pca" (default) or "random" (N(0, I) drawn with ``seed``); ``init_latent``
        (N x q) overrides both.  ``restarts``: fit from that many starts and keep the one with the
        best log posterior: the first is the start above, the others add N(0, perturbation^2)
        noise to it (in latent units) drawn with ``seed`` -- so the seed matters exactly when
        restarts > 1 (or init="random"), and the result is deterministic for a seed.
        ``fit_lengthscale``: optimise l too (then X and l shrink together under the prior until
        ``max_iters``); ``lengthscale``: its (initial) value.
        ``max_iters`` caps the L-BFGS-B iterations; ``gtol``, ``ftol``, ``maxcor`` are passed to
        it.  ``interp_floor`` is stored for ``weights(smoothing=False)``.
        ``inducing``: M > 0 fits the sparse DTC model with M inducing points (optimised with the
        latent points, starting at M of them spread by ``farthest_points``); 0 or None the full
        model; "auto" (default) the full model up to ``SPARSE_ABOVE`` rows and the sparse one with
        ``SPARSE_INDUCING`` points above.

        ``callback(iteration, neg_log_posterior)`` is called after every L-BFGS-B iteration
        (iterations counted over all restarts);
        returning False raises ``Cancelled``, and an exception raised by the callback propagates
        unchanged.  Either way nothing is returned, so no half-fitted model can exist.
        Raises ValueError on NaN / inf or badly shaped input and DegenerateDataError (a ValueError)
        on data no map can be fitted to (see ``check_data``); ``info["warnings"]`` lists, in plain
        words, what makes a fitted map doubtful (rank-deficient data, no convergence).
        """
        arr = _as_data(y)
        n, d = arr.shape
        if latent_dim < 1:
            raise ValueError(f"latent_dim must be >= 1, got {latent_dim}")
        if restarts < 1:
            raise ValueError(f"restarts must be >= 1, got {restarts}")
        warnings = check_data(arr, latent_dim)
        if inducing == "auto":
            m_ind = SPARSE_INDUCING if n > SPARSE_ABOVE else 0
        elif inducing is None:
            m_ind = 0
        elif isinstance(inducing, (int, np.integer)) and not isinstance(inducing, bool) and inducing >= 0:
            m_ind = min(int(inducing), n)
        else:
            raise ValueError(f"inducing must be 'auto', None or a count >= 0, got {inducing!r}")
        if not prior_precision > 0.0:
            raise ValueError(f"prior_precision must be > 0, got {prior_precision}")
        if max_iters < 0:
            raise ValueError(f"max_iters must be >= 0, got {max_iters}")
        mean = arr.mean(axis=0)
        yc = arr - mean
        col_scale = np.ones(d)
        if scale:
            sd = yc.std(axis=0)
            col_scale = np.where(sd > 0.0, sd, 1.0)
        yn = yc / col_scale
        q = latent_dim

        rng = np.random.default_rng(seed)
        if init_latent is not None:
            x0 = np.array(init_latent, dtype=float)
            if x0.shape != (n, q) or not np.all(np.isfinite(x0)):
                raise ValueError(f"init_latent must be a finite {n} x {q} array")
        elif init == "pca":
            x0 = pca(yn, q)
            sd0 = float(x0[:, 0].std())
            x0 = x0 / sd0 if sd0 > 0.0 else x0
        elif init == "random":
            x0 = rng.standard_normal((n, q))
        else:
            raise ValueError(f"init must be 'pca' or 'random', got {init!r}")
        starts = [x0] + [x0 + perturbation * rng.standard_normal((n, q)) for _ in range(restarts - 1)]

        var0 = float(np.mean(yn * yn))
        var0 = var0 if var0 > 0.0 else 1.0
        theta0 = np.log([var0, lengthscale, 0.1 * var0, 0.1 * var0])
        # Unbounded L-BFGS-B in log space: bounds, even inactive ones, change the L-BFGS-B path
        # (measured on oil_100, prior 0.1: a worse optimum, 600.5 vs 628.4 nats).  A fixed
        # lengthscale is left out of the vector.  The log-parameters are clipped inside the
        # objective to +-40 around their start, only as a guard against overflow.
        free = np.array([True, fit_lengthscale, True, True])
        lo, hi = theta0 - 40.0, theta0 + 40.0
        nx = n * q
        nz = m_ind * q
        yy = float(np.vdot(yn, yn))

        def unpack(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            theta = theta0.copy()
            theta[free] = p[nx + nz:]
            return p[:nx].reshape(n, q), np.clip(theta, lo, hi)

        last: dict[str, Any] = {}

        def fun(p: np.ndarray) -> tuple[float, np.ndarray]:
            if nz:
                x, theta = unpack(p)
                f, gx, gz, gt = _sparse_neg_log_posterior(x, p[nx:nx + nz].reshape(m_ind, q), theta, yn, yy,
                                                          prior_precision)
                last["p"], last["f"] = p.copy(), f
                return f, np.concatenate([gx.ravel(), gz.ravel(), gt[free]])
            f, gx, gt = _neg_log_posterior(*unpack(p), yn, prior_precision)
            last["p"], last["f"] = p.copy(), f
            return f, np.concatenate([gx.ravel(), gt[free]])

        counter = [0]

        def on_iter(p: np.ndarray) -> None:
            counter[0] += 1
            if callback is None:
                return
            f = last["f"] if np.array_equal(last.get("p"), p) else fun(p)[0]
            if callback(counter[0], float(f)) is False:
                raise Cancelled(f"GPLVM fit cancelled at iteration {counter[0]}")

        results = []
        for start in starts:
            z0 = start[farthest_points(start, m_ind)] if nz else np.zeros((0, q))
            p0 = np.concatenate([start.ravel(), z0.ravel(), theta0[free]])
            if max_iters == 0:  # scipy would still take one step
                res = optimize.OptimizeResult(
                    x=p0, fun=fun(p0)[0], nit=0, nfev=1, success=False, message="max_iters=0"
                )
            else:
                res = optimize.minimize(
                    fun,
                    p0,
                    jac=True,
                    method="L-BFGS-B",
                    callback=on_iter,
                    options={
                        "maxiter": int(max_iters),
                        "maxfun": max(15000, 4 * int(max_iters)),
                        "gtol": gtol,
                        "ftol": ftol,
                        "maxcor": maxcor,
                    },
                )
            results.append(res)
        best = min(range(len(results)), key=lambda k: (float(results[k].fun), k))
        res = results[best]
        if max_iters > 0 and not res.success:
            if int(res.nit) >= int(max_iters):
                warnings.append(f"the fit did not converge: it stopped at the cap of {max_iters} iterations, "
                                "so the map may still move; allow more iterations")
            else:
                warnings.append(f"the fit did not converge (the optimiser stopped: {res.message}); "
                                "the map may be a poor one")
        x_opt, theta_opt = unpack(res.x)
        z_opt = res.x[nx:nx + nz].reshape(m_ind, q).copy() if nz else None
        a, ell, b, w = (float(v) for v in np.exp(theta_opt))
        info = {
            "iterations": int(res.nit),
            "evaluations": int(res.nfev),
            "converged": bool(res.success),
            "message": str(res.message),
            "neg_log_posterior": float(res.fun),
            "max_iters": int(max_iters),
            "init": "given" if init_latent is not None else init,
            "seed": int(seed),
            "restarts": int(restarts),
            "best_start": int(best),
            "start_neg_log_posteriors": [float(r.fun) for r in results],
            "total_iterations": int(counter[0]) if max_iters > 0 else 0,
            "warnings": list(warnings),
            "inducing": int(m_ind),
        }
        return cls(
            latent=x_opt,
            train=yn,
            mean=mean,
            scale=col_scale,
            rbf_variance=a,
            lengthscale=ell,
            bias_variance=b,
            white_variance=w,
            prior_precision=float(prior_precision),
            interp_floor=float(interp_floor),
            info=info,
            inducing=z_opt,
        )

    # ---------------------------------------------------------------- basics
    @property
    def n(self) -> int:
        """Number of training rows."""
        return int(self.latent.shape[0])

    @property
    def latent_dim(self) -> int:
        """Dimension q of the latent space."""
        return int(self.latent.shape[1])

    @property
    def log_hyper(self) -> np.ndarray:
        """(log a, log l, log b, log w), the optimised parametrisation."""
        return np.log(
            [self.rbf_variance, self.lengthscale, self.bias_variance, self.white_variance]
        )

    def kernel(self, x1: Any, x2: Any | None = None) -> np.ndarray:
        """Noise-free covariance a exp(-r^2 / 2 l^2) + b; with x2 None the white term is added."""
        a = np.atleast_2d(np.asarray(x1, dtype=float))
        same = x2 is None
        b = a if same else np.atleast_2d(np.asarray(x2, dtype=float))
        k = self.rbf_variance * np.exp(-0.5 / self.lengthscale**2 * _sqdist(a, b))
        k += self.bias_variance
        if same:
            k.flat[:: a.shape[0] + 1] += self.white_variance
        return k

    def _factor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cached (Cholesky of K, K^-1, K^-1 Yn) with the white term included."""
        if "kinv" not in self._cache:
            chol, _ = robust_cholesky(self.kernel(self.latent))
            kinv = _chol_inverse(chol)
            self._cache.update(chol=chol, kinv=kinv, alpha=kinv @ self.train)
        return self._cache["chol"], self._cache["kinv"], self._cache["alpha"]

    @property
    def sparse(self) -> bool:
        """True for a sparse (DTC) model with inducing points."""
        return self.inducing is not None

    def _basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(basis points B, C, alpha, W) such that at latent points r, with k = k(r, B) (RBF + bias):
        mean = k alpha, variance = a + b - k C k^T, blend weights before the sum-to-one shift = k W.

        Full model: B = X, C = K^-1, alpha = K^-1 Yn, W = K^-1.  Sparse (DTC): B = Z,
        C = U^-1 - w A^-1, alpha = A^-1 F^T Yn, W = A^-1 F^T (A = w U + F^T F, F = k(X, Z), U = k(Z, Z)).
        """
        if not self.sparse:
            _, kinv, alpha = self._factor()
            return self.latent, kinv, alpha, kinv
        if "basis" not in self._cache:
            z = self.inducing
            a, b, w = self.rbf_variance, self.bias_variance, self.white_variance
            f = self.kernel(self.latent, z)
            u = self.kernel(z, z)
            u.flat[:: z.shape[0] + 1] += INDUCING_JITTER * (a + b)
            _, uinv, _ = factor_inverse(u)
            amat = f.T @ f + w * u
            _, ainv, _ = factor_inverse(amat)
            wmap = ainv @ f.T
            self._cache["basis"] = (z, uinv - w * ainv, wmap @ self.train, wmap)
        return self._cache["basis"]

    def _chol_inv(self) -> np.ndarray:
        """Cached inverse of the lower Cholesky factor of K (Fortran order, for BLAS trmm)."""
        if "rinv" not in self._cache:
            chol = np.asfortranarray(self._factor()[0])
            rinv, info = lapack.dtrtri(chol, lower=1)
            if info != 0:  # pragma: no cover - only on a singular factor
                raise linalg.LinAlgError(f"dtrtri failed (info={info})")
            self._cache["rinv"] = np.asfortranarray(np.tril(rinv))
        return self._cache["rinv"]

    def _interp_inverse(self) -> np.ndarray:
        """Cached floored pseudo-inverse of the noise-free K (eigenvalues >= floor * max)."""
        if "kinv0" not in self._cache:
            k0 = self.kernel(self.latent, self.latent)
            lam, vec = linalg.eigh(0.5 * (k0 + k0.T))
            lam = np.maximum(lam, self.interp_floor * max(float(lam.max()), 1e-300))
            self._cache["kinv0"] = (vec / lam) @ vec.T
        return self._cache["kinv0"]

    def _points(self, x_star: Any) -> tuple[np.ndarray, bool]:
        pts = np.asarray(x_star, dtype=float)
        single = pts.ndim == 1
        pts = np.atleast_2d(pts)
        if pts.ndim != 2 or pts.shape[1] != self.latent_dim:
            raise ValueError(f"latent points must have {self.latent_dim} columns, got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("latent points contain NaN or infinite values")
        return pts, single

    def log_likelihood(self) -> float:
        """log p(Yn | X, theta) of the normalised training data (Gaussian constants included; the DTC
        approximation of it for a sparse model)."""
        if self.sparse:
            nlp = _sparse_neg_log_posterior(self.latent, self.inducing, self.log_hyper, self.train,
                                            float(np.vdot(self.train, self.train)), self.prior_precision)[0]
            return -nlp - self.log_prior()
        chol, _, alpha = self._factor()
        n, d = self.train.shape
        logdet = 2.0 * float(np.sum(np.log(np.diag(chol))))
        return -0.5 * (d * logdet + float(np.sum(alpha * self.train)) + n * d * _LOG_2PI)

    def log_prior(self) -> float:
        """log N(X | 0, I / prior_precision) of the latent points."""
        p = self.prior_precision
        return -0.5 * (
            p * float(np.sum(self.latent**2)) + self.latent.size * (_LOG_2PI - math.log(p))
        )

    def log_posterior(self) -> float:
        """The maximised objective: log_likelihood() + log_prior()."""
        return self.log_likelihood() + self.log_prior()

    # ---------------------------------------------------------------- prediction
    def predict(self, x_star: Any, *, include_noise: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean in data space (M x D) and predictive variance (M,) at latent points.

        The variance is that of the noise-free function f in normalised units (the same for every
        column; multiply by scale**2 for a column's data units); ``include_noise`` adds w.  It is
        what the map shading shows (docs/method.md §5).  A 1-D x_star gives (D,) and a float.
        """
        pts, single = self._points(x_star)
        basis, kinv, alpha, _ = self._basis()
        ks = self.kernel(pts, basis)
        mean = (ks @ alpha) * self.scale + self.mean
        var = self.rbf_variance + self.bias_variance - np.einsum("ij,ij->i", ks @ kinv, ks)
        var = np.maximum(var, 0.0)
        if include_noise:
            var = var + self.white_variance
        return (mean[0], float(var[0])) if single else (mean, var)

    def weights(self, x_star: Any, smoothing: bool = True) -> np.ndarray:
        """Blend weights s(r) over the training rows (docs/method.md §6); each set sums to 1.

        w = K^-1 k(r) and s = w + (1 - sum w) / N.  smoothing=True (default, recommended for
        synthesis, see the module docstring) uses K with the white term, so s @ Y is the posterior
        mean and a row is reproduced at its own point up to the fitted noise.  smoothing=False
        uses the noise-free K through an eigenvalue-floored pseudo-inverse (floor
        ``interp_floor`` x largest eigenvalue): exact at the data only where that K is well
        conditioned, and large weights where points crowd.  Weights may be negative.  Returns
        (M, N), or (N,) for a single 1-D point.  A sparse model's weights are those of its DTC
        posterior mean, s @ Yn = ``predict``'s mean, whatever ``smoothing`` says.
        """
        pts, single = self._points(x_star)
        if self.sparse:  # the DTC posterior mean; a sparse model has no interpolating variant
            basis, _, _, wmap = self._basis()
            w = self.kernel(pts, basis) @ wmap
            s = w + (1.0 - w.sum(axis=1, keepdims=True)) / self.n
            return s[0] if single else s
        kinv = self._factor()[1] if smoothing else self._interp_inverse()
        ks = self.kernel(pts, self.latent)
        w = ks @ kinv
        s = w + (1.0 - w.sum(axis=1, keepdims=True)) / self.n
        return s[0] if single else s

    # ---------------------------------------------------------------- back-projection
    def project(self, y_new: Any, *, max_iters: int = 200) -> np.ndarray:
        """Latent point(s) of new data row(s): maximise the predictive likelihood of the row.

        Minimises D/2 log s2(x) + |y - mu(x)|^2 / (2 s2(x)) + prior_precision |x|^2 / 2 over x
        (mu, s2 the predictive mean and variance including noise, in normalised units), starting
        at the latent point of the nearest training row.  (D,) gives (q,); (M, D) gives (M, q).
        """
        rows = np.asarray(y_new, dtype=float)
        single = rows.ndim == 1
        rows = np.atleast_2d(rows)
        d = self.train.shape[1]
        if rows.ndim != 2 or rows.shape[1] != d:
            raise ValueError(f"rows must have {d} columns, got shape {rows.shape}")
        if not np.all(np.isfinite(rows)):
            raise ValueError("rows to project contain NaN or infinite values")
        yn = (rows - self.mean) / self.scale
        basis, kinv, alpha, _ = self._basis()
        s0 = self.rbf_variance + self.bias_variance + self.white_variance
        inv_l2 = 1.0 / self.lengthscale**2
        nearest = np.argmin(_sqdist(yn, self.train), axis=1)
        out = np.empty((rows.shape[0], self.latent_dim))

        for i, y in enumerate(yn):

            def fun(xv: np.ndarray, y: np.ndarray = y) -> tuple[float, np.ndarray]:
                diff = xv[None, :] - basis  # N (or M inducing) x q
                kr = self.rbf_variance * np.exp(-0.5 * inv_l2 * np.sum(diff * diff, axis=1))
                k = kr + self.bias_variance
                dk = -(kr * inv_l2)[:, None] * diff  # dk/dx, N x q
                mu = alpha.T @ k
                v = kinv @ k
                s2 = max(s0 - float(k @ v), 1e-12 * s0)
                res = y - mu
                rr = float(res @ res)
                f = 0.5 * d * math.log(s2) + 0.5 * rr / s2
                f += 0.5 * self.prior_precision * float(xv @ xv)
                ds2 = -2.0 * (dk.T @ v)
                g = (0.5 * d / s2 - 0.5 * rr / (s2 * s2)) * ds2 - (dk.T @ (alpha @ res)) / s2
                return f, g + self.prior_precision * xv

            r = optimize.minimize(
                fun,
                self.latent[nearest[i]].copy(),
                jac=True,
                method="L-BFGS-B",
                options={"maxiter": max_iters},
            )
            out[i] = r.x
        return out[0] if single else out

    # ---------------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, Any]:
        """Plain lists / floats (JSON-able, exact float round trip) for a .blend or a file."""
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION if self.sparse else 1,
            "latent": self.latent.tolist(),
            "train": self.train.tolist(),
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "rbf_variance": float(self.rbf_variance),
            "lengthscale": float(self.lengthscale),
            "bias_variance": float(self.bias_variance),
            "white_variance": float(self.white_variance),
            "prior_precision": float(self.prior_precision),
            "interp_floor": float(self.interp_floor),
            **({"inducing": self.inducing.tolist()} if self.sparse else {}),
            "info": {k: v for k, v in self.info.items() if isinstance(v, (int, float, str, bool))
                     or (isinstance(v, list) and all(isinstance(e, (int, float, str)) for e in v))},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GPLVM:
        """Rebuild a model saved by ``to_dict``; raises ValueError on a foreign or broken dict."""
        if data.get("format") != FORMAT_NAME:
            raise ValueError(f"not a saved GPLVM (format {data.get('format')!r})")
        if int(data.get("version", -1)) > FORMAT_VERSION:
            raise ValueError(f"saved GPLVM version {data.get('version')} is newer than supported")
        try:
            latent = np.array(data["latent"], dtype=float)
            train = np.array(data["train"], dtype=float)
            mean = np.array(data["mean"], dtype=float)
            scale = np.array(data["scale"], dtype=float)
            hyper = [
                float(data[k])
                for k in ("rbf_variance", "lengthscale", "bias_variance", "white_variance")
            ]
            inducing = np.array(data["inducing"], dtype=float) if "inducing" in data else None
        except (KeyError, TypeError) as exc:
            raise ValueError(f"saved GPLVM is incomplete: {exc}") from exc
        n = train.shape[0] if train.ndim == 2 else -1
        if (
            latent.ndim != 2
            or latent.shape[0] != n
            or mean.shape != (train.shape[1],)
            or scale.shape != mean.shape
            or min(hyper) <= 0.0
            or (inducing is not None and (inducing.ndim != 2 or inducing.shape[1] != latent.shape[1]))
        ):
            raise ValueError("saved GPLVM has inconsistent shapes or non-positive parameters")
        return cls(
            latent=latent,
            train=train,
            mean=mean,
            scale=scale,
            rbf_variance=hyper[0],
            lengthscale=hyper[1],
            bias_variance=hyper[2],
            white_variance=hyper[3],
            prior_precision=float(data.get("prior_precision", 1.0)),
            interp_floor=float(data.get("interp_floor", 1e-9)),
            info=dict(data.get("info", {})),
            inducing=inducing,
        )


# --------------------------------------------------------------------------------------------
# map raster
# --------------------------------------------------------------------------------------------


def variance_grid(
    model: GPLVM,
    bounds: tuple[float, float, float, float],
    size: int | tuple[int, int] = 150,
) -> np.ndarray:
    """Predictive variance of f on a regular grid over a 2-D map, vectorised (for the shading).

    bounds = (xmin, xmax, ymin, ymax); size = n or (nx, ny).  Returns a (ny, nx) array whose row j
    is y = linspace(ymin, ymax, ny)[j] and column i is x = linspace(xmin, xmax, nx)[i] (image
    origin at the bottom left).  The RBF factorises over the two axes, so only (nx + ny) N
    exponentials are evaluated; the rest is |L^-1 k|^2 through a triangular matrix product (BLAS
    trmm, half the flops of k K^-1 k), in blocks that stay in cache.
    """
    if model.latent_dim != 2:
        raise ValueError(f"variance_grid needs a 2-D latent space, got q={model.latent_dim}")
    nx, ny = (size, size) if isinstance(size, (int, np.integer)) else size
    if nx < 1 or ny < 1:
        raise ValueError(f"grid size must be positive, got {size}")
    xmin, xmax, ymin, ymax = (float(v) for v in bounds)
    gx = np.linspace(xmin, xmax, nx)
    gy = np.linspace(ymin, ymax, ny)
    c = -0.5 / model.lengthscale**2
    if model.sparse:
        return _sparse_variance_grid(model, gx, gy)
    ex = np.exp(c * (gx[:, None] - model.latent[None, :, 0]) ** 2)  # nx x N
    ey = np.exp(c * (gy[:, None] - model.latent[None, :, 1]) ** 2)  # ny x N
    rinv = model._chol_inv()  # L^-1 (lower), K^-1 = L^-T L^-1
    a, b = model.rbf_variance, model.bias_variance
    out = np.empty(ny * nx)
    rows = max(1, 1024 // nx)  # ~1024 grid points per block: temporaries stay in cache
    for y0 in range(0, ny, rows):
        nr = min(rows, ny - y0)
        k = np.empty((nr * nx, model.n), order="F")  # row r * nx + i: (x_i, y_(y0 + r))
        np.multiply(ex[:, None, :], ey[None, y0 : y0 + nr, :], out=k.reshape(nx, nr, -1, order="F"))
        k *= a
        k += b
        v = blas.dtrmm(1.0, rinv, k, side=1, lower=1, trans_a=1, overwrite_b=1)  # k L^-T
        out[y0 * nx : y0 * nx + k.shape[0]] = np.einsum("ij,ij->i", v, v)
    var = (a + b) - out
    return np.maximum(var, 0.0).reshape(ny, nx)


def _sparse_variance_grid(model: GPLVM, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """variance_grid of a sparse model: a + b - k C k^T over its M inducing points (see _basis)."""
    z, cvar, _, _ = model._basis()
    c = -0.5 / model.lengthscale**2
    ex = np.exp(c * (gx[:, None] - z[None, :, 0]) ** 2)  # nx x M
    ey = np.exp(c * (gy[:, None] - z[None, :, 1]) ** 2)  # ny x M
    a, b = model.rbf_variance, model.bias_variance
    nx, ny = gx.size, gy.size
    out = np.empty(ny * nx)
    rows = max(1, 4096 // nx)
    for y0 in range(0, ny, rows):
        nr = min(rows, ny - y0)
        k = (ey[y0 : y0 + nr, None, :] * ex[None, :, :]).reshape(nr * nx, -1)  # row r * nx + i
        k *= a
        k += b
        out[y0 * nx : y0 * nx + k.shape[0]] = np.einsum("ij,ij->i", k @ cvar, k)
    return np.maximum((a + b) - out, 0.0).reshape(ny, nx)
