"""Benchmark of the closest approach (core.car.clearance.min_clearance) on the sample clips; writes
benchmarks/results/clearance.md.

    python benchmarks/bench_clearance.py [--runs 5] [--clips 12]

Compares the bounded ``min_clearance`` (exact distances only on the frames its per-frame lower bound
cannot rule out) with the exact table over every frame (``clearance_table(...).worst()``), per clip,
median of --runs; checks on the way that both give the same answer.  Core venv, no Blender.
"""

from __future__ import annotations

import argparse
import datetime
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from ingress_addon.core.car.clearance import clearance_bound, clearance_table, min_clearance  # noqa: E402
from ingress_addon.core.io.capture import load_capture  # noqa: E402


def _median_ms(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--clips", type=int, default=12)
    args = ap.parse_args()
    clips = sorted((ROOT / "sample_data" / "clips").glob("*.bvh"))[: args.clips]
    if not clips:
        print("no sample clips")
        return 1
    rows, full_total, bounded_total, frames_total, measured_total = [], 0.0, 0.0, 0, 0
    for path in clips:
        cap = load_capture(str(path), detect=False)
        m, h, lay = cap.motion, cap.conversion.stature, cap.layout
        full = clearance_table(m.positions, h, lay, m.joints).worst()
        bounded = min_clearance(m.positions, h, lay, m.joints)
        assert bounded == full, (path.name, bounded, full)
        bound = clearance_bound(m.positions, h, lay, m.joints)
        kept = int(np.sum(bound <= full[0] + 1e-9))
        t_full = _median_ms(lambda: clearance_table(m.positions, h, lay, m.joints).worst(), args.runs)
        t_bounded = _median_ms(lambda: min_clearance(m.positions, h, lay, m.joints), args.runs)
        full_total += t_full
        bounded_total += t_bounded
        frames_total += m.frames
        measured_total += kept
        rows.append(f"| {path.stem} | {m.frames} | {kept} | {t_full:.1f} | {t_bounded:.1f} | "
                    f"{t_full / t_bounded:.1f} |")
        print(rows[-1])
    lines = [
        "# Closest approach: bounded min_clearance vs the exact table over every frame",
        "",
        f"{datetime.date.today()}, {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.machine()}; median of {args.runs} runs per clip; the same answer on every clip.",
        "",
        "| clip | frames | frames the bound keeps | every frame (ms) | bounded (ms) | speed-up |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
        *rows,
        "",
        f"**All {len(rows)} clips: {full_total:.0f} ms -> {bounded_total:.0f} ms "
        f"({full_total / bounded_total:.1f}x); the bound leaves {measured_total} of {frames_total} frames "
        "to measure exactly** (the first pass also measures those within BOUND_BAND of the smallest "
        "bound).",
        "",
    ]
    out = ROOT / "benchmarks" / "results" / "clearance.md"
    out.write_text("\n".join(lines))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
