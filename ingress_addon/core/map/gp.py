"""The Gaussian-process layer shared by the motion map (gplvm.py, full and sparse) and layout
prediction (core/synthesis/predict.py): kernels, a Cholesky factorisation that survives a nearly
singular covariance, and the Gaussian marginal likelihood with its gradient.

Pure numpy/scipy.  One place for these, so the map and prediction cannot drift apart (issue 15:
each used to carry its own kernel, its own Cholesky and its own likelihood).

Every output column of Y (N x D) is an independent draw of one zero-mean GP with covariance C::

    -log p(Y) = D/2 log|C| + 1/2 tr(Y^T C^-1 Y) + N D/2 log 2 pi
    d(-log p)/dC = (D C^-1 - alpha alpha^T) / 2,   alpha = C^-1 Y
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.linalg import lapack

__all__ = [
    "LOG_2PI",
    "LinearRBF",
    "chol_inverse",
    "factor_inverse",
    "gaussian_nll",
    "posterior_mean_weights",
    "rbf",
    "robust_cholesky",
    "sqdist",
]

LOG_2PI = math.log(2.0 * math.pi)


# --------------------------------------------------------------------------------------------
# kernels
# --------------------------------------------------------------------------------------------


def sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between the rows of a and b, summed per axis (exact for small q:
    no |a|^2 + |b|^2 - 2ab cancellation, so a point's distance to itself is exactly 0)."""
    d = np.zeros((a.shape[0], b.shape[0]))
    for k in range(a.shape[1]):
        diff = a[:, k, None] - b[None, :, k]
        d += diff * diff
    return d


def rbf(a: np.ndarray, b: np.ndarray, variance: float, lengthscale: float) -> np.ndarray:
    """Squared-exponential covariance variance * exp(-|a - b|^2 / (2 lengthscale^2))."""
    return variance * np.exp(-0.5 / lengthscale**2 * sqdist(a, b))


@dataclass(frozen=True)
class LinearRBF:
    """Linear + squared-exponential covariance: k(x, x') = linear x.x' + rbf exp(-|x - x'|^2 / 2 l^2).

    The linear term is a Bayesian linear regression: a slope the data do not determine (e.g. across
    three nearly colinear cars) stays near its prior 0 instead of blowing up as a least-squares
    plane would.  Prediction's layout kernel (predict.LayoutKernel is this class).
    """

    linear: float = 0.1
    rbf: float = 0.1
    lengthscale: float = 1.0

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
        return self.linear * (a @ b.T) + self.rbf * np.exp(-0.5 * d2 / self.lengthscale**2)


# --------------------------------------------------------------------------------------------
# factorisations
# --------------------------------------------------------------------------------------------


def robust_cholesky(k: np.ndarray) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor of a symmetric matrix that should be positive definite.

    Tries plain Cholesky, then adds jitter 1e-10, 1e-9, ..., 1e-1 times the mean diagonal, then
    clips the eigenvalues at 1e-6 times the largest.  Returns (L, jitter added) -- jitter is -1.0
    when the eigen-clip was needed.  Raises ValueError if k is not finite.
    """
    if not np.all(np.isfinite(k)):
        raise ValueError("covariance matrix contains NaN or infinite values")
    try:
        return linalg.cholesky(k, lower=True, check_finite=False), 0.0
    except linalg.LinAlgError:
        pass
    scale = float(np.mean(np.abs(np.diag(k))))
    scale = scale if scale > 0.0 else 1.0
    eye = np.eye(k.shape[0])
    for e in range(-10, 0):
        jitter = scale * 10.0**e
        try:
            return linalg.cholesky(k + jitter * eye, lower=True, check_finite=False), jitter
        except linalg.LinAlgError:
            continue
    lam, vec = linalg.eigh(k)
    lam = np.maximum(lam, 1e-6 * max(float(lam.max()), scale))
    k2 = (vec * lam) @ vec.T
    return linalg.cholesky(0.5 * (k2 + k2.T), lower=True, check_finite=False), -1.0


def chol_inverse(chol: np.ndarray) -> np.ndarray:
    """Full symmetric inverse from a lower Cholesky factor (LAPACK dpotri)."""
    inv, info = lapack.dpotri(chol, lower=1)
    if info != 0:  # pragma: no cover - only on a singular factor
        raise linalg.LinAlgError(f"dpotri failed (info={info})")
    return np.tril(inv) + np.tril(inv, -1).T


def factor_inverse(k: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(log det K, K^-1, lower Cholesky factor) of a covariance matrix.

    The fast path is plain LAPACK (potrf + potri, about 4x cheaper than the scipy.linalg wrappers
    at N = 100); if K is not numerically positive definite it falls back to ``robust_cholesky``.
    """
    n = k.shape[0]
    chol, info = lapack.dpotrf(k, lower=1, clean=1, overwrite_a=0)
    if info != 0:
        chol, _ = robust_cholesky(k)
    logdet = 2.0 * float(np.sum(np.log(np.diag(chol))))
    inv, info = lapack.dpotri(chol, lower=1, overwrite_c=0)
    if info != 0:  # pragma: no cover - only on a singular factor
        raise linalg.LinAlgError(f"dpotri failed (info={info})")
    inv = inv + inv.T  # the upper triangle is zero (clean factor)
    inv.flat[:: n + 1] *= 0.5
    return logdet, inv, chol


# --------------------------------------------------------------------------------------------
# marginal likelihood
# --------------------------------------------------------------------------------------------


def gaussian_nll(
    cov: np.ndarray, y: np.ndarray, *, gradient: bool = True, robust: bool = True, constant: bool = True
) -> tuple[float, np.ndarray | None, np.ndarray | None]:
    """-log p(Y | C) of independent columns y (N x D) under N(0, C); optionally its gradient dC.

    Returns (nll, d nll / dC (N x N) or None, alpha = C^-1 Y or None).  ``robust=False`` uses a
    plain Cholesky and raises numpy.linalg.LinAlgError when C is not positive definite (a
    hyper-parameter search can then reject the point instead of silently jittering it);
    ``constant=False`` leaves out N D/2 log 2 pi.
    """
    n, d = y.shape
    const = n * d * LOG_2PI if constant else 0.0
    if gradient:
        if not robust:
            np.linalg.cholesky(cov)  # raises on a non-PD covariance
        logdet, inv, _ = factor_inverse(cov)
        alpha = inv @ y
        nll = 0.5 * (d * logdet + float(np.vdot(alpha, y)) + const)
        grad = alpha @ alpha.T
        grad *= -0.5
        grad += (0.5 * d) * inv
        return nll, grad, alpha
    chol = robust_cholesky(cov)[0] if robust else np.linalg.cholesky(cov)
    half = linalg.solve_triangular(chol, y, lower=True, check_finite=False)
    logdet = 2.0 * float(np.sum(np.log(np.diag(chol))))
    return 0.5 * (d * logdet + float(np.vdot(half, half)) + const), None, None


def posterior_mean_weights(
    kernel: LinearRBF, points: np.ndarray, targets: np.ndarray, noise: float
) -> np.ndarray:
    """Weights (M, n) of the GP posterior mean around the outputs' mean: rows sum to 1.

    prediction = mean + k(t)^T (K + noise I)^-1 (Y - mean), written as weights on the rows of Y.
    """
    x = np.atleast_2d(points)
    t = np.atleast_2d(targets)
    n = x.shape[0]
    if n == 1 or x.shape[1] == 0:
        return np.full((t.shape[0], n), 1.0 / n)
    c = kernel(x, x) + max(noise, 1e-10) * np.eye(n)
    a = np.linalg.solve(c, np.eye(n) - 1.0 / n)
    return kernel(t, x) @ a + 1.0 / n
