"""Benchmark of the motion map on the sample data; writes benchmarks/results/map.md.

    python benchmarks/bench_map.py [--runs 7] [--raster-runs 50] [--skip-threads]

What it measures (issue 5's numbers), each printed with its ratio to the budget:

* training on the full sample set (all clips, 144-D features, detected events as the importer
  makes them): ``motion_map.train_map`` wall time, median of --runs; budget 1 s.  Reading the BVH
  files, detecting events and computing features is timed separately (it is not training).
* rasterising a 150 x 150 map: ``map_raster.render_motion_map`` (predictive-variance grid,
  shading, dots, marker), median of --raster-runs; budget 20 ms.  Also the "point moved" case the
  sidebar preview uses (grid reused).
* leave-one-out 1-NN classification of the strategy label in the 2-D map: must be 100 %; PCA's
  2-D projection of the same features and the layout labels are printed for comparison.
* how far the ftol=1e-7 stop (motion_map.MAP_FTOL) is from a fully converged fit.
* unless --skip-threads: the same training with the process's default OpenBLAS threads (what
  one would get without ``limit_blas_threads``), to show why training limits them.

Run in the core venv (``.venvs/core/bin/python``) or any env with numpy/scipy; no Blender needed.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import scipy  # noqa: E402

from ingress_addon.core.map import blas, gplvm  # noqa: E402
from ingress_addon.core.map import motion_map as mm  # noqa: E402
from ingress_addon.core.map.training import load_entries  # noqa: E402
from ingress_addon.core.plot import map_raster  # noqa: E402

TRAIN_BUDGET_S = 1.0
RASTER_BUDGET_MS = 20.0


def log(msg: str = "") -> None:
    print(msg, flush=True)


CPU: list[float] = []
"""Process CPU time of each run of the last median_time() call (about the wall time with one BLAS
thread on an idle machine; on the shared machine the wall time also counts waiting for a core)."""


def median_time(fn, runs: int) -> tuple[float, list[float], object]:
    times, out = [], None
    CPU.clear()
    for _ in range(runs):
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
        CPU.append(time.process_time() - c)
    return statistics.median(times), times, out


def cpu_ms() -> str:
    return f"{statistics.median(CPU) * 1000:.2f} ms CPU"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=7, help="training runs (median)")
    ap.add_argument("--raster-runs", type=int, default=50, help="rasterisation runs (median)")
    ap.add_argument("--skip-threads", action="store_true", help="skip the default-BLAS-threads run")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "map.md"))
    args = ap.parse_args()
    load_at_start = os.getloadavg()

    files = sorted(glob.glob(str(ROOT / "sample_data" / "clips" / "*.bvh")))
    if not files:
        log("no sample clips in sample_data/clips")
        return 1
    lines: list[str] = []

    def out(msg: str = "") -> None:
        log(msg)
        lines.append(msg)

    t = time.perf_counter()
    entries = load_entries(files)
    load_s = time.perf_counter() - t
    ts = mm.build_training_set(entries)
    labels = np.array(ts.labels)
    out(f"sample set: {len(files)} clips -> {ts.n} usable motions x {ts.features.shape[1]} features "
        f"({', '.join(f'{k} {int((labels == k).sum())}' for k in sorted(set(ts.labels)))}); "
        f"{len(ts.excluded)} left out")
    for w in ts.warnings:
        out(f"  warning: {w}")
    out(f"reading BVH + events + features (not training): {load_s:.2f} s")
    out()

    # training --------------------------------------------------------------------------------
    med, times, mmap = median_time(lambda: mm.train_map(ts), args.runs)
    info = mmap.info
    out("## Training (motion_map.train_map, one OpenBLAS thread)")
    out(f"median {med:.3f} s wall ({statistics.median(CPU):.3f} s CPU) over {args.runs} runs "
        f"(min {min(times):.3f}, max {max(times):.3f}); "
        f"budget {TRAIN_BUDGET_S:.1f} s: ratio {med / TRAIN_BUDGET_S:.2f} "
        f"({'OK' if med < TRAIN_BUDGET_S else 'OVER'})")
    out(f"{info['iterations']} iterations ({'converged' if info['converged'] else 'cap'}: "
        f"{info['message']}), -log posterior {info['neg_log_posterior']:.3f}")
    scale = mmap.feature_scale
    ref = mm.train_map(ts, max_iters=20000, ftol=1e-12)
    span = float(np.ptp(ref.latent, axis=0).max())
    dev = float(np.abs(mmap.latent - ref.latent).max()) / span
    out(f"vs a fully converged fit (ftol 1e-12: {ref.info['iterations']} iterations, -log posterior "
        f"{ref.info['neg_log_posterior']:.3f}): largest latent difference {dev * 100:.2f} % of the map's "
        f"extent, -log posterior {info['neg_log_posterior'] - ref.info['neg_log_posterior']:+.3f}")
    out(f"feature scale (global RMS column deviation): {scale:.4f}")
    if not args.skip_threads:
        restore_probe = blas._openblas_controls()
        default_threads = [get() for get, _ in restore_probe]
        runs = max(1, min(3, args.runs))
        med2, times2, m2 = median_time(lambda: mm.train_map(ts, blas_threads=None), runs)
        out(f"same training with the process's default OpenBLAS threads {default_threads}: median "
            f"{med2:.3f} s over {runs} runs (max {max(times2):.3f}); ratio to the 1-thread median "
            f"{med2 / med:.1f}x; {m2.info['iterations']} iterations")
    out()

    # rasterisation ----------------------------------------------------------------------------
    point = mmap.group_centres()[mmap.group_labels()[0]]
    mmap.variance_grid(150)  # warm the factor cache
    rmed, rtimes, image = median_time(lambda: map_raster.render_motion_map(mmap, 150, point=point),
                                      args.raster_runs)
    rcpu = cpu_ms()
    grid = mmap.variance_grid(150)
    gmed, _, _ = median_time(lambda: mmap.variance_grid(150), args.raster_runs)
    gcpu = cpu_ms()
    pmed, _, _ = median_time(lambda: map_raster.render_motion_map(mmap, 150, point=point, variance=grid),
                             args.raster_runs)
    out("## Rasterising a 150 x 150 map (map_raster.render_motion_map)")
    out(f"full (variance grid + shading + {mmap.n} dots + marker): median {rmed * 1000:.2f} ms wall "
        f"({rcpu}) over {args.raster_runs} runs (max {max(rtimes) * 1000:.2f}); budget "
        f"{RASTER_BUDGET_MS:.0f} ms: ratio {rmed * 1000 / RASTER_BUDGET_MS:.2f} "
        f"({'OK' if rmed * 1000 < RASTER_BUDGET_MS else 'OVER'})")
    out(f"  of which the variance grid: median {gmed * 1000:.2f} ms wall ({gcpu})")
    out(f"point moved (grid reused, as the sidebar preview does): median {pmed * 1000:.2f} ms wall "
        f"({cpu_ms()})")
    png_dir = ROOT / "benchmarks" / "results"
    png_dir.mkdir(parents=True, exist_ok=True)
    big = map_raster.render_motion_map(mmap, 400, point=point, legend=True)
    map_raster.write_png(png_dir / "map_sample.png", big.rgba)
    out("picture: benchmarks/results/map_sample.png (400 px, legend, point at the first group centre)")
    out()

    # classification -----------------------------------------------------------------------------
    acc = mmap.loo_strategy_accuracy()
    errors = gplvm.loo_nn_errors(mmap.latent, labels)
    pca_errors = gplvm.loo_nn_errors(gplvm.pca((ts.features - ts.features.mean(0)) / scale, 2), labels)
    layout_acc = mmap.loo_strategy_accuracy("layout")
    out("## Leave-one-out 1-NN strategy classification in the 2-D map")
    out(f"GPLVM map: {acc * 100:.1f} % ({errors} errors of {ts.n}); required 100 %: "
        f"{'OK' if errors == 0 else 'FAILED'}")
    out(f"PCA 2-D of the same scaled features: {(1 - pca_errors / ts.n) * 100:.1f} % ({pca_errors} errors)")
    out(f"layout label instead of strategy (not expected to cluster): {layout_acc * 100:.1f} %")
    centres = mmap.group_centres()
    c = np.array(list(centres.values()))
    if len(c) == 2:
        out(f"group centres {', '.join(f'{k} ({v[0]:.2f}, {v[1]:.2f})' for k, v in centres.items())}: "
            f"{np.linalg.norm(c[0] - c[1]):.2f} apart; certainty at each "
            f"{', '.join(f'{mmap.certainty(v):.2f}' for v in centres.values())}")
    out()

    header = [
        "# Motion map benchmark (benchmarks/bench_map.py)",
        "",
        f"Run {datetime.datetime.now().isoformat(timespec='seconds')} on {platform.platform()}, "
        f"{os.cpu_count()} CPUs, Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}.  Load average at the start: "
        f"{', '.join(f'{v:.2f}' for v in load_at_start)} (the machine is shared).",
        "",
        "```",
    ]
    Path(args.out).write_text("\n".join(header + lines + ["```", ""]), encoding="utf-8")
    log(f"results written to {os.path.relpath(args.out, ROOT)}")
    return 0 if errors == 0 and med < TRAIN_BUDGET_S and rmed * 1000 < RASTER_BUDGET_MS else 1


if __name__ == "__main__":
    sys.exit(main())
