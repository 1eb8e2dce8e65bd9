"""Benchmark of ingress_addon.core.map.gplvm against GPy's GPLVM; writes benchmarks/results/gplvm.md.

Run it in a venv with benchmarks/requirements.txt installed (GPy is a benchmark-only dependency;
the add-on and its tests never import it)::

    python benchmarks/bench_gplvm.py [--runs 5] [--cap 5000] [--cap-1000 1000] [--skip-1000]

Same problem for both, in the same process: the oil-flow data centred (not scaled), kernel
RBF + bias + white, the same PCA initial latent points and initial hyper-parameters, latent prior
N(0, I / 0.01), lengthscale fixed at 1 (see gplvm.py: with a prior on X it is not identifiable),
variances optimised in log space (GPy: ``Exponent`` transform instead of its default softplus),
scipy L-BFGS-B with the same m (10), factr and pgtol, and the same iteration cap (GPy's
``optimize(max_iters=...)`` also caps function evaluations at the same number).  GPy has a Gaussian
likelihood on top of its white kernel; its variance is fixed at 1e-8 (so GPy's white noise is
w + 1e-8).  Its final state is re-evaluated with our objective as a cross-check.

Run 0 of oil_100 starts at the exact PCA init; runs 1.. add 0.01 N(0, 1) to it (seeded, same for
both), because the GPLVM objective has many local optima and which one L-BFGS-B reaches depends on
tiny differences in the path: a single run would compare luck, not implementations.

BLAS threads: unless OPENBLAS_NUM_THREADS / OMP_NUM_THREADS / MKL_NUM_THREADS are set, they are set
to 1 before numpy is imported (pass --threads N to change): on the shared 2-core machine two BLAS
threads make N = 100 problems ~10x slower for both libraries.  OPENBLAS_CORETYPE is left alone.
"""

from __future__ import annotations

import argparse
import os
import sys

_ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
_ap.add_argument("--runs", type=int, default=5, help="repeat runs on oil_100 (default 5)")
_ap.add_argument("--cap", type=int, default=5000, help="iteration cap on oil_100 (default 5000)")
_ap.add_argument("--cap-1000", type=int, default=1000, help="iteration cap on the 1000 points")
_ap.add_argument("--skip-1000", action="store_true", help="skip the (slow) 1000-point runs")
_ap.add_argument("--study", action="store_true", help="also run the settings study (~10 min)")
_ap.add_argument("--skip-10k", action="store_true", help="skip the sparse fit of 10,000 x 144 motions")
_ap.add_argument("--sparse-only", type=int, default=None, metavar="FULL_LOO",
                 help="only the sparse sections; FULL_LOO: the full model's 1000-point 1-NN errors "
                 "measured by a full run (the comparison the target needs)")
_ap.add_argument("--threads", type=int, default=1, help="BLAS threads if not set in the env")
_ap.add_argument("--out", default=None, help="results file (default benchmarks/results/gplvm.md)")
ARGS = _ap.parse_args()
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
THREADS_FROM_ENV = {v: os.environ[v] for v in _THREAD_VARS if v in os.environ}
if not THREADS_FROM_ENV:
    for _v in _THREAD_VARS:
        os.environ[_v] = str(ARGS.threads)

import datetime  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from ingress_addon.core.map import gplvm  # noqa: E402
from ingress_addon.core.map.gplvm import GPLVM, loo_nn_errors, pca, variance_grid  # noqa: E402

OIL = ROOT / "tests" / "data" / "oilflow"
PRIOR = 0.01  # the gplvm default prior precision
FTOL, GTOL, MAXCOR = 1e-10, 1e-6, 10  # the gplvm defaults

try:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import GPy  # type: ignore[import-not-found]
        import paramz  # type: ignore[import-not-found]
except ImportError as exc:  # pragma: no cover - depends on the venv
    GPy = None
    GPY_ERROR = str(exc)
else:
    GPY_ERROR = ""


def log(msg: str = "") -> None:
    print(msg, flush=True)


def start_point(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """The normalised data, PCA init and initial (a, b, w) exactly as GPLVM.fit builds them."""
    m0 = GPLVM.fit(y, max_iters=0)
    return (
        np.array(m0.train),
        np.array(m0.latent),
        (
            m0.rbf_variance,
            m0.bias_variance,
            m0.white_variance,
        ),
    )


def run_ours(y: np.ndarray, x0: np.ndarray, cap: int) -> dict:
    t = time.perf_counter()
    m = GPLVM.fit(y, init_latent=x0, max_iters=cap, prior_precision=PRIOR)
    dt = time.perf_counter() - t
    return {
        "time": dt,
        "iters": m.info["iterations"],
        "evals": m.info["evaluations"],
        "status": m.info["message"],
        "log_post": m.log_posterior(),
        "log_lik": m.log_likelihood(),
        "latent": np.array(m.latent),
        "model": m,
    }


def run_gpy(yn: np.ndarray, x0: np.ndarray, hyp0: tuple[float, float, float], cap: int) -> dict:
    a0, b0, w0 = hyp0
    q = x0.shape[1]
    kern = (
        GPy.kern.RBF(q, variance=a0, lengthscale=1.0)
        + GPy.kern.Bias(q, variance=b0)
        + GPy.kern.White(q, variance=w0)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = GPy.models.GPLVM(yn, q, X=x0.copy(), kernel=kern)
        g.likelihood.variance = 1e-8
        g.likelihood.variance.fix()
        g.kern.rbf.lengthscale.fix()
        g.X.set_prior(GPy.priors.Gaussian(0.0, 1.0 / np.sqrt(PRIOR)))
        for p in (g.kern.rbf.variance, g.kern.bias.variance, g.kern.white.variance):
            p.unconstrain()
            p.constrain(paramz.transformations.Exponent())
        t = time.perf_counter()
        g.optimize("lbfgsb", max_iters=cap, gtol=GTOL, bfgs_factor=FTOL / np.finfo(float).eps)
        dt = time.perf_counter() - t
    run = g.optimization_runs[-1]
    latent = np.array(g.X)
    # cross-check: our objective at GPy's solution (its white noise is w + 1e-8)
    theta = np.log(
        [
            float(g.kern.rbf.variance[0]),
            1.0,
            float(g.kern.bias.variance[0]),
            float(g.kern.white.variance[0]) + 1e-8,
        ]
    )
    ours_at_gpy = -gplvm._neg_log_posterior(latent, theta, yn, PRIOR)[0]
    return {
        "time": dt,
        "iters": None,
        "evals": int(run.funct_eval),
        "status": str(run.status),
        "log_post": -float(g.objective_function()),
        "log_lik": float(g.log_likelihood()),
        "ours_at_gpy": float(ours_at_gpy),
        "latent": latent,
    }


def structured_40x144(seed: int = 7) -> np.ndarray:
    """40 'motions' x 144 features: 4 groups of 10, smooth functions of 2 style parameters."""
    rng = np.random.default_rng(seed)
    n, d = 40, 144
    g = np.repeat(np.arange(4), 10)
    z = 2.0 * rng.standard_normal((4, 2))[g] + 0.5 * rng.uniform(-1.0, 1.0, (n, 2))
    feats = np.column_stack(
        [z[:, 0], z[:, 1], np.sin(z[:, 0]), np.cos(z[:, 1]), z[:, 0] * z[:, 1], z[:, 0] ** 2]
    )
    return feats @ rng.standard_normal((6, d)) + 0.05 * rng.standard_normal((n, d))


TARGETS: list[tuple[str, str, bool]] = []


def structured(n: int, d: int, groups: int, seed: int) -> np.ndarray:
    """n 'motions' x d features in ``groups`` groups: smooth functions of 2 style parameters, 5% noise."""
    rng = np.random.default_rng(seed)
    g = rng.integers(0, groups, n)
    z = 2.0 * rng.standard_normal((groups, 2))[g] + 0.5 * rng.uniform(-1.0, 1.0, (n, 2))
    feats = np.column_stack(
        [z[:, 0], z[:, 1], np.sin(z[:, 0]), np.cos(z[:, 1]), z[:, 0] * z[:, 1], z[:, 0] ** 2]
    )
    return feats @ rng.standard_normal((6, d)) + 0.05 * rng.standard_normal((n, d))


def median_time(fn, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def weight_stats(m: GPLVM, y: np.ndarray) -> dict:
    """Reproduction error at training points and weight size between neighbours, both modes."""
    norm = np.linalg.norm(y - y.mean(0), axis=1)
    d = np.linalg.norm(m.latent[:, None] - m.latent[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    mid = 0.5 * (m.latent + m.latent[d.argmin(1)])
    out = {}
    for smoothing in (True, False):
        err = np.linalg.norm(m.weights(m.latent, smoothing=smoothing) @ y - y, axis=1) / norm
        s = m.weights(mid, smoothing=smoothing)
        out[smoothing] = (
            float(np.median(err)),
            float(err.max()),
            float(np.abs(s).max()),
            float(np.abs(s).sum(1).mean()),
        )
    return out


def load_avg() -> str:
    """The machine's load average: the timings are only comparable at similar load."""
    try:
        return ", ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    lines: list[str] = []

    def out(msg: str = "") -> None:
        log(msg)
        lines.append(msg)

    if not OIL.exists():
        sys.exit(f"oil-flow data not found at {OIL}")
    d100 = np.load(OIL / "oil_100.npz")
    y100, lab100 = d100["Y"], d100["labels"]

    out("# GPLVM benchmark (ingress_addon.core.map.gplvm vs GPy)")
    out()
    out(f"- date: {datetime.datetime.now().astimezone().isoformat(timespec='seconds')}")
    out(f"- machine: {cpu_name()}, {os.cpu_count()} cores, {platform.platform()}")
    out(
        f"- python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}"
        + (f", GPy {GPy.__version__}, paramz {paramz.__version__}" if GPy else "")
    )
    thr = THREADS_FROM_ENV or {v: os.environ[v] for v in _THREAD_VARS}
    src = "from the environment" if THREADS_FROM_ENV else "set by this script"
    out(f"- BLAS threads: {thr} ({src})")
    out(f"- OPENBLAS_CORETYPE: {os.environ.get('OPENBLAS_CORETYPE', '(not set)')}")
    out(f"- load average at start (1, 5, 15 min): {load_avg()}")
    out(
        f"- settings: prior precision {PRIOR}, lengthscale fixed at 1, L-BFGS-B m={MAXCOR}, "
        f"ftol={FTOL:g} (GPy bfgs_factor=ftol/eps), gtol={GTOL:g}"
    )
    if not GPy:
        out(f"- GPy not importable ({GPY_ERROR}): only our numbers")
    out(
        "- notes: GPy 1.13.2 needs scipy<=1.12, so this runs in its own venv "
        "(benchmarks/requirements.txt); the add-on's own venv has scipy 1.13.1. GPy's "
        "optimize(max_iters=cap) caps function evaluations too (ours: iterations). Times are "
        "wall-clock on a machine shared with other jobs: per-run ratios vary, medians are the "
        "figures to quote. Same problem for both: see the docstring of benchmarks/bench_gplvm.py."
    )
    out()

    if ARGS.sparse_only is not None:
        sparse_sections(out, ARGS.sparse_only)
        finish(out, lines)
        return
    # ------------------------------------------------------------------ oil_100
    out(f"## oil_100 (100 x 12), {ARGS.runs} runs, iteration cap {ARGS.cap}")
    out()
    out("PCA latent 1-NN LOO errors: " + str(loo_nn_errors(pca(y100, 2), lab100)))
    out()
    yn, x_pca, hyp0 = start_point(y100)
    out(
        "| run | ours s | ours it/ev | ours log post | ours LL | ours LOO | GPy s | GPy ev "
        "| GPy log post | GPy LL | GPy LOO | time ratio GPy/ours |"
    )
    out("|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for r in range(ARGS.runs):
        x0 = (
            x_pca
            if r == 0
            else x_pca + 0.01 * np.random.default_rng(r).standard_normal(x_pca.shape)
        )
        o = run_ours(y100, x0, ARGS.cap)
        g = run_gpy(yn, x0, hyp0, ARGS.cap) if GPy else None
        rows.append((o, g))
        cells = [
            str(r),
            f"{o['time']:.3f}",
            f"{o['iters']}/{o['evals']}",
            f"{o['log_post']:.3f}",
            f"{o['log_lik']:.3f}",
            str(loo_nn_errors(o["latent"], lab100)),
        ]
        if g:
            cells += [
                f"{g['time']:.3f}",
                str(g["evals"]),
                f"{g['log_post']:.3f}",
                f"{g['log_lik']:.3f}",
                str(loo_nn_errors(g["latent"], lab100)),
                f"{g['time'] / o['time']:.2f}",
            ]
        else:
            cells += ["-"] * 6
        out("| " + " | ".join(cells) + " |")
    out()
    med = statistics.median
    o_t = med(o["time"] for o, _ in rows)
    o_lp = med(o["log_post"] for o, _ in rows)
    out(f"Ours: median time {o_t:.3f} s, median final log posterior {o_lp:.3f}")
    per_eval_o = med(o["time"] / o["evals"] for o, _ in rows)
    if GPy:
        g_t = med(g["time"] for _, g in rows)
        g_lp = med(g["log_post"] for _, g in rows)
        per_eval_g = med(g["time"] / g["evals"] for _, g in rows)
        ratio = med(g["time"] / o["time"] for o, g in rows)
        out(f"GPy:  median time {g_t:.3f} s, median final log posterior {g_lp:.3f}")
        out(
            f"Median time ratio GPy/ours {ratio:.2f}; ratio of medians {g_t / o_t:.2f}; "
            f"per function evaluation {per_eval_g * 1e3:.3f} ms vs {per_eval_o * 1e3:.3f} ms "
            f"({per_eval_g / per_eval_o:.2f}x)"
        )
        better = sum(o["log_post"] >= g["log_post"] - 1e-3 for o, g in rows)
        out(f"Runs where ours reached an equal or better log posterior: {better}/{len(rows)}")
        dev = max(abs(g["ours_at_gpy"] - g["log_post"]) for _, g in rows)
        out(f"Cross-check, |our objective at GPy's optimum - GPy's|: max {dev:.2e} nats")
    out()

    # ------------------------------------------------------------------ 1000 points
    y1k = np.loadtxt(OIL / "DataTrn.txt")
    lab1k = np.loadtxt(OIL / "DataTrnLbls.txt").argmax(axis=1)
    out(f"## DataTrn (1000 x 12), iteration cap {ARGS.cap_1000}")
    out()
    out("PCA latent 1-NN LOO errors: " + str(loo_nn_errors(pca(y1k, 2), lab1k)))
    out()
    if ARGS.skip_1000:
        out("(skipped: --skip-1000)")
    else:
        yn1k, x1k, hyp1k = start_point(y1k)
        o = run_ours(y1k, x1k, ARGS.cap_1000)
        out("| | time s | iters/evals | log post | LL | LOO errors | status |")
        out("|---|---|---|---|---|---|---|")
        out(
            f"| ours | {o['time']:.1f} | {o['iters']}/{o['evals']} | {o['log_post']:.2f} "
            f"| {o['log_lik']:.2f} | {loo_nn_errors(o['latent'], lab1k)} | {o['status']} |"
        )
        if GPy:
            g = run_gpy(yn1k, x1k, hyp1k, ARGS.cap_1000)
            out(
                f"| GPy | {g['time']:.1f} | -/{g['evals']} | {g['log_post']:.2f} "
                f"| {g['log_lik']:.2f} | {loo_nn_errors(g['latent'], lab1k)} | {g['status']} |"
            )
            out()
            out(f"Time ratio GPy/ours {g['time'] / o['time']:.2f}")
            TARGETS.append(("full GPLVM, 1000 points: >= 5x faster than GPy, equal or better 1-NN, log post",
                            f"{g['time'] / o['time']:.2f}x ({o['time']:.1f} s vs {g['time']:.1f} s); 1-NN "
                            f"{loo_nn_errors(o['latent'], lab1k)} vs {loo_nn_errors(g['latent'], lab1k)}; "
                            f"log post {o['log_post']:.1f} vs {g['log_post']:.1f}",
                            g["time"] / o["time"] >= 5.0))
        sparse_sections(out, loo_nn_errors(o["latent"], lab1k))
    out()
    rest(out, rows, lines, (y100, lab100, y1k, lab1k))


def sparse_sections(out, full_loo: int) -> None:
    """The sparse model on oil-flow 1000 (against the full model's errors) and at scale."""
    y1k = np.loadtxt(OIL / "DataTrn.txt")
    lab1k = np.loadtxt(OIL / "DataTrnLbls.txt").argmax(axis=1)
    if True:
        t = time.perf_counter()
        sp = GPLVM.fit(y1k, inducing=gplvm.SPARSE_INDUCING, max_iters=ARGS.cap_1000)
        t_sp = time.perf_counter() - t
        sp_loo = loo_nn_errors(sp.latent, lab1k)
        out()
        out(f"Sparse (DTC + trace term, {gplvm.SPARSE_INDUCING} inducing points, PCA start, "
            f"cap {ARGS.cap_1000}): "
            f"{t_sp:.1f} s, {sp.info['iterations']}/{sp.info['evaluations']} iterations/evaluations, "
            f"sparse log post {sp.log_posterior():.2f}, latent 1-NN errors {sp_loo} "
            f"(full model: {full_loo})")
        TARGETS.append(("sparse GPLVM on oil-flow 1000: latent 1-NN errors within 1 of the full model's",
                        f"{sp_loo} vs {full_loo}", sp_loo <= full_loo + 1))
    out()

    # ------------------------------------------------------------------ the sparse model at scale
    now = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    out(f"## Sparse GPLVM (DTC + trace term) at scale, and where it takes over ({now}, load {load_avg()})")
    out()
    out("Time of one evaluation of the objective and its gradient (median of 3), full vs sparse "
        f"({gplvm.SPARSE_INDUCING} inducing points), oil-flow rows repeated with noise, 12-D:")
    out()
    out("| N | full ms | sparse ms | full / sparse |")
    out("|---|---|---|---|")
    rng = np.random.default_rng(0)
    for n in (250, 500, 1000, 2000):
        yy_ = y1k[rng.integers(0, 1000, n)] + 0.01 * rng.standard_normal((n, 12))
        yn_, x_, _ = start_point(yy_)
        th = np.log([1.0, 1.0, 0.1, 0.1])
        z_ = x_[gplvm.farthest_points(x_, gplvm.SPARSE_INDUCING)]
        tf = median_time(lambda: gplvm._neg_log_posterior(x_, th, yn_, PRIOR), 3)
        ts = median_time(lambda: gplvm._sparse_neg_log_posterior(x_, z_, th, yn_, float(np.vdot(yn_, yn_)),
                                                                  PRIOR), 3)
        out(f"| {n} | {tf * 1e3:.1f} | {ts * 1e3:.1f} | {tf / ts:.1f} |")
    out()
    out(f"`GPLVM.fit(inducing=\"auto\")` (the default) fits the full model up to {gplvm.SPARSE_ABOVE} rows "
        f"and the sparse one above (gplvm.SPARSE_ABOVE).")
    out()
    if ARGS.skip_10k:
        out("(10,000 x 144: skipped, --skip-10k)")
    else:
        y10k = structured(10000, 144, groups=20, seed=11)
        t = time.perf_counter()
        m10k = GPLVM.fit(y10k)
        t10k = time.perf_counter() - t
        grid_t = median_time(lambda: variance_grid(m10k, (-3, 3, -3, 3), 150), 5)
        w_t = median_time(lambda: m10k.weights(m10k.latent[:1]), 5)
        out(f"10,000 synthetic motions x 144 features (20 groups, 2 style parameters, 5% noise), defaults "
            f"(sparse chosen: {m10k.sparse}, {m10k.info['inducing']} inducing points): {t10k:.1f} s, "
            f"{m10k.info['iterations']}/{m10k.info['evaluations']} iterations/evaluations "
            f"({m10k.info['message']}); load average after it {load_avg()}")
        out(f"- variance image 150 x 150 on it: {grid_t * 1e3:.1f} ms; blend weights at one point: "
            f"{w_t * 1e3:.2f} ms")
        TARGETS.append(("sparse GPLVM: 10,000 motions x 144-D in under 2 minutes on one core",
                        f"{t10k:.1f} s, {m10k.info['iterations']} iterations ({m10k.info['message']})",
                        t10k < 120.0))
    out()


def rest(out, rows, lines, data) -> None:
    """The synthesis-sized sections, the weights and the settings study."""
    y100, lab100, y1k, lab1k = data

    # ------------------------------------------------------------------ synthesis-sized data
    y40 = structured_40x144()
    out("## Synthesis-sized data: 40 x 144 (4 groups of 10, 2 style parameters, 5% noise)")
    out()
    t40 = median_time(lambda: GPLVM.fit(y40), 5)
    m40 = GPLVM.fit(y40)
    out(
        f"- training (defaults, cap {m40.info['max_iters']}): median {t40:.3f} s over 5 "
        f"({m40.info['iterations']} iterations, {m40.info['message']}) - target < 1 s"
    )
    m100 = rows[0][0]["model"]
    for name, m in (("40-point model", m40), ("oil_100 model", m100)):
        lo, hi = m.latent.min(0) - 0.5, m.latent.max(0) + 0.5
        bounds = (lo[0], hi[0], lo[1], hi[1])
        variance_grid(m, bounds, 150)  # warm the cached factorisation
        tg = median_time(lambda m=m, b=bounds: variance_grid(m, b, 150), 50)
        out(f"- variance_grid 150 x 150, {name}: median {tg * 1e3:.2f} ms over 50 - target < 20 ms")
    out()

    # ------------------------------------------------------------------ weights
    out("## Blend weights (docs/method.md §6)")
    out()
    out("Relative error of a training row rebuilt at its own latent point, and weights at the")
    out("midpoints between each point and its nearest neighbour.")
    out()
    out("| data | weights | err median | err max | max abs s (mid) | mean sum abs s (mid) |")
    out("|---|---|---|---|---|---|")
    rng = np.random.default_rng(10)
    t = rng.uniform(-1.0, 1.0, (10, 2))
    feats = np.column_stack([t, np.sin(t[:, 0]), np.cos(t[:, 1]), t[:, 0] * t[:, 1], t[:, 0] ** 2])
    y10 = feats @ rng.standard_normal((6, 144)) + 0.05 * rng.standard_normal((10, 144))
    for name, m, y in (
        ("10 x 144 (one group)", GPLVM.fit(y10), y10),
        ("40 x 144 (4 groups)", m40, y40),
        ("oil_100", m100, y100),
    ):
        st = weight_stats(m, y)
        for smoothing, label in ((True, "smoothing"), (False, f"interp, floor {m.interp_floor:g}")):
            e_med, e_max, s_max, s_sum = st[smoothing]
            out(f"| {name} | {label} | {e_med:.2e} | {e_max:.2e} | {s_max:.3g} | {s_sum:.3g} |")
    out()

    if ARGS.study:
        out("## Settings study (how the fixed global settings were chosen)")
        out()
        out("Latent 1-NN LOO errors and iterations for the prior precision p, the PCA init")
        out("scale (first component std 1 = one lengthscale, or the prior's std 1/sqrt(p)), and")
        out(f"a free lengthscale.  oil_100: cap {ARGS.cap};")
        out(f"1000 points: cap {ARGS.cap_1000}.  The default is p = 0.01, init std 1, l fixed.")
        out()
        out("| p | init std | lengthscale | oil_100 LOO | oil_100 it | 1000 LOO | 1000 it |")
        out("|---|---|---|---|---|---|---|")
        x100, x1k = pca(y100, 2), pca(y1k, 2)
        x100, x1k = x100 / x100[:, 0].std(), x1k / x1k[:, 0].std()
        combos = [(1.0, "1", False)]  # for p = 1 both init scales coincide
        combos += [(p, s, False) for p in (0.1, 0.01) for s in ("1", "1/sqrt(p)")]
        combos.append((1.0, "1", True))
        for p, s, free in combos:
            f = 1.0 if s == "1" else 1.0 / np.sqrt(p)
            cells = [f"{p:g}", s, "free" if free else "fixed 1"]
            sets = ((y100, x100, lab100, ARGS.cap), (y1k, x1k, lab1k, ARGS.cap_1000))
            for y, x0, lab, cap in sets:
                if ARGS.skip_1000 and y is y1k:
                    cells += ["-", "-"]
                    continue
                m = GPLVM.fit(
                    y, init_latent=f * x0, prior_precision=p, max_iters=cap, fit_lengthscale=free
                )
                conv = "" if m.info["converged"] else " (cap)"
                cells += [str(loo_nn_errors(m.latent, lab)), f"{m.info['iterations']}{conv}"]
            out("| " + " | ".join(cells) + " |")
        out()

    finish(out, lines)


def finish(out, lines) -> None:
    if TARGETS:
        out("## Targets (issue 19), printed by the script")
        out()
        out("| target | measured | met |")
        out("|---|---|---|")
        for what, got, met in TARGETS:
            out(f"| {what} | {got} | {'yes' if met else 'NO'} |")
        out()
    out(f"Load average at the end (1, 5, 15 min): {load_avg()}")
    path = Path(ARGS.out) if ARGS.out else ROOT / "benchmarks" / "results" / "gplvm.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    log(f"wrote {path}")


if __name__ == "__main__":
    main()
