"""Sweep speed and memory (issue 12): designs per minute per core without rendering, and peak memory of
a sweep of 100 and of 10,000 designs (each run as `sweep` in a child process; the peak resident set
of the children, from getrusage).  Writes benchmarks/results/sweep.md.

Run: .venvs/core/bin/python benchmarks/bench_sweep.py [--speed-only]   (--speed-only keeps the memory
lines of the last full run: the 10,000-design run takes 20 minutes or more on the shared machine)
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from ingress_addon.core.car import layout as core_layout  # noqa: E402
from ingress_addon.core.review import sweep as core_sweep  # noqa: E402
from ingress_addon.core.synthesis import predict as core_predict  # noqa: E402


def speed(chunk: int = 300) -> tuple[list[float], list[float], list[float]]:
    """Designs per minute of one process (one core) over 3 chunks, as a sweep worker runs them:
    (wall-clock rates, CPU-time rates, load averages at the end of each chunk)."""
    lib = core_predict.Library.from_captured(
        core_predict.load_captured(os.path.join(ROOT, "sample_data", "clips"))
    )
    spec = core_sweep.SweepSpec(
        base=core_layout.preset("car1_small_wagon"),
        grid={"d": core_sweep.parse_values("0.75:1.15:15"), "s": core_sweep.parse_values("-0.08:0.10:10")},
        strategies=["A_head_first", "B_hips_first"],
        statures=[1.52, 1.75, 1.86],
        chunk_size=chunk,
    )
    wall, cpu, load = [], [], []
    with tempfile.TemporaryDirectory() as d:
        core_sweep.plan(spec, lib, d)
        pred = core_sweep.load_predictor(core_sweep.predictor_path(d))
        for k in range(spec.chunks):
            t, c = time.perf_counter(), time.process_time()
            n = core_sweep.run_chunk(spec, pred, d, k)
            wall.append(n / (time.perf_counter() - t) * 60.0)
            cpu.append(n / (time.process_time() - c) * 60.0)
            load.append(os.getloadavg()[0])
    return wall, cpu, load


def memory(designs_d: int, designs_s: int, jobs: int) -> tuple[int, float, float]:
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        cmd = [
            sys.executable,
            "-c",
            "import resource, sys; sys.path.insert(0, sys.argv[1]);"
            "from ingress_addon.cli import main; rc = main(sys.argv[2:]);"
            "r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss;"
            "c = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss; print(max(r, c)); sys.exit(rc)",
            ROOT,
            "sweep",
            "--out",
            os.path.join(d, "sw"),
            "--grid",
            f"d=0.75:1.15:{designs_d}",
            "--grid",
            f"s=-0.08:0.10:{designs_s}",
            "--strategy",
            "A_head_first",
            "--strategy",
            "B_hips_first",
            "--stature",
            "1.52,1.75,1.86,1.95,1.62",
            "--jobs",
            str(jobs),
            "--quiet",
        ]
        res = subprocess.run(cmd, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
        count = designs_d * designs_s * 10
        return count, int(res.stdout.strip().splitlines()[-1]) / 1024.0, wall


def main() -> int:
    from ingress_addon.core.map.motion_map import limit_blas_threads

    limit_blas_threads(1)  # one core, as a sweep worker
    out = os.path.join(ROOT, "benchmarks", "results", "sweep.md")
    wall, cpu, load = speed()
    if "--speed-only" in sys.argv:  # keep the memory lines of the last full run, say so
        with open(out, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
        kept = [ln for ln in lines if ln.startswith(("- 100 designs", "- 10000 designs"))]
        memory_lines = [ln + " (from the last full run)" if "last full run" not in ln else ln for ln in kept]
    else:
        small = memory(2, 5, 1)
        big = memory(40, 25, 2)
        memory_lines = [
            f"- {small[0]} designs, --jobs 1: peak RSS {small[1]:.0f} MB, wall {small[2]:.1f} s",
            f"- {big[0]} designs, --jobs 2: peak RSS per process {big[1]:.0f} MB, wall {big[2]:.1f} s "
            f"({big[0] / big[2] * 60:.0f} designs/min on 2 cores, including planning and merging)",
        ]
    lines = [
        "# Sweep speed and memory (benchmarks/bench_sweep.py)",
        "",
        "Per design: the prediction (GP layout weights over the 40 captured motions of the strategy, stature "
        "as an adverb) through synthesis' constraint step (issue 10's Synthesizer: retarget, event-aligned "
        "blend, contacts, link lengths, collisions with the design's mock-up) at "
        f"{core_sweep.SWEEP_FPS:g} fps; the minimum clearance of every body volume to every obstacle "
        "(core.car.clearance, exact, on the frames a lower bound cannot rule out), the head's clearance to "
        "the roof parts, peak trunk and neck flexion "
        "(core.body.angles).  A worker prepares one synthesiser per strategy x stature and moves it to each "
        "design's layout (core.synthesis.predict.relayout, exact).",
        "",
        f"- speed, one process (one core, BLAS limited to one thread), 3 chunks of 300 designs: median "
        f"{statistics.median(wall):.0f} designs/min by the wall clock (runs: "
        f"{', '.join(f'{r:.0f}' for r in wall)}), "
        f"{statistics.median(cpu):.0f} designs per CPU-minute of the process (runs: "
        f"{', '.join(f'{r:.0f}' for r in cpu)}); target >= 1000 per core",
        f"- load average (1 min) on the {os.cpu_count()}-core machine at the end of each chunk: "
        f"{', '.join(f'{x:.1f}' for x in load)} (other helpers' jobs)",
        *memory_lines,
        "",
        "Memory stays flat: rows go to per-chunk files, the merge streams lines and the heat map keeps one "
        "value per grid cell; a worker's synthesiser cache is bounded (Predictor.CACHE_SIZE).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
