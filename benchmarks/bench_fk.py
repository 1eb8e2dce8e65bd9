"""Speed of the vectorised BVH forward kinematics (BvhClip.world_positions) on the CMU clip in
tests/data; writes benchmarks/results/fk.md.  Moved out of tests/core/test_bvh.py: a test asserts
the positions (against a per-frame loop), a benchmark reports the time.

    python benchmarks/bench_fk.py [--runs 20]

Goal (was the test's bound): under 0.5 s for the clip, so a library of 80 clips imports its
skeletons' positions in well under the import itself (benchmarks/results/import.md).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from ingress_addon.core.io.bvh import read_bvh  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()
    path = REPO / "tests" / "data" / "cmu" / "127_29.bvh"
    clip = read_bvh(path)
    times = []
    for _ in range(args.runs):
        clip._cache.clear()  # the clip caches its transforms: time the computation, not the copy
        t0 = time.perf_counter()
        clip.world_positions()
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    text = (
        "# BVH forward kinematics (benchmarks/bench_fk.py)\n\n"
        f"- Date: {datetime.date.today().isoformat()}; Python {platform.python_version()}, "
        f"{platform.machine()}, {os.cpu_count()} CPUs (shared), load average {load:.1f}\n"
        f"- Clip: tests/data/cmu/{path.name}, {clip.frames} frames x {len(clip.joints)} joints\n"
        f"- Command: `python benchmarks/bench_fk.py --runs {args.runs}`\n\n"
        f"Median {med * 1000:.1f} ms, best {min(times) * 1000:.1f} ms, worst {max(times) * 1000:.1f} ms "
        f"over {args.runs} runs (goal: under 500 ms).\n")
    out = REPO / "benchmarks" / "results" / "fk.md"
    out.write_text(text)
    print(text)
    return 0 if med < 0.5 else 1


if __name__ == "__main__":
    raise SystemExit(main())
