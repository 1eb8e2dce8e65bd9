"""Benchmark: importing the sample clips into the motion library vs Blender's own BVH importer alone.

Run with a bpy environment (one per Blender version)::

    .venvs/bpy-4.5/bin/python benchmarks/bench_import.py [--runs 5] [--folder sample_data/clips]

Both sides import the same files into a fresh factory scene, in the same process, alternating run by
run.  Baseline: `bpy.ops.import_anim.bvh` per file (the settings the library uses: scale 0.01,
Y up, native rotation modes).  Library: `library_import.import_motions(scene, [folder])` -- core checks
of every file first (parse, mapping, units, sidecar, event detection), then the same Blender
importer, armature reuse (duplicate armatures deleted), metadata, events, markers.  The goal of the
issue is a ratio library / baseline <= 1.5 (a benchmark, not a timed test).  Writes
benchmarks/results/import.md (--out to change), and prints the ratio and the medians.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import os
import platform
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import bpy  # noqa: E402


def _quiet():
    """Blender's importer prints a few lines per file; keep the benchmark's output readable."""
    return contextlib.redirect_stdout(io.StringIO())


def baseline(files: list[str], keep_small: bool = False) -> float:
    """Blender's importer on every file; keep_small: delete each new armature object right away
    (the scene stays as small as the library's, which reuses one armature per skeleton)."""
    bpy.ops.wm.read_homefile(app_template="")
    t0 = time.perf_counter()
    with _quiet():
        for path in files:
            bpy.ops.import_anim.bvh(filepath=path, global_scale=0.01, axis_forward="-Z", axis_up="Y",
                                    rotate_mode="NATIVE", use_fps_scale=False, update_scene_fps=False,
                                    update_scene_duration=False)
            if keep_small:
                ob = bpy.context.view_layer.objects.active
                ob.animation_data.action.use_fake_user = True
                data = ob.data
                bpy.data.objects.remove(ob)
                bpy.data.armatures.remove(data)
    return time.perf_counter() - t0


def ours(folder: str) -> tuple[float, float, int]:
    from ingress_addon.blender import library_import

    bpy.ops.wm.read_homefile(app_template="")
    t0 = time.perf_counter()
    with _quiet():
        actions = library_import.import_motions(bpy.context.scene, [folder])
    total = time.perf_counter() - t0
    t1 = time.perf_counter()
    library_import.check_files([folder])
    checks = time.perf_counter() - t1
    return total, checks, len(actions)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--folder", default=str(REPO / "sample_data" / "clips"))
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "import.md"))
    args = ap.parse_args()
    source = os.path.abspath(args.folder)
    names = sorted(f for f in os.listdir(source) if f.endswith(".bvh"))
    if not names:
        print(f"no .bvh files in {source}", file=sys.stderr)
        return 1
    # work on a private copy: the sample data may be regenerated while the benchmark runs
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="bench_import_")
    for name in os.listdir(source):
        if name.endswith((".bvh", ".json")):
            shutil.copy2(os.path.join(source, name), folder)
    files = [os.path.join(folder, f) for f in names]
    import addon_utils

    import ingress_addon
    from ingress_addon.core.io.bvh import read_bvh

    addon_utils.enable("io_anim_bvh", default_set=True)
    ingress_addon.register()
    frames = sum(read_bvh(p).frames for p in files)
    try:
        baseline(files[:2])
        ours(folder)  # warm-up (imports, caches)
        base_t, small_t, our_t, check_t = [], [], [], []
        n = 0
        for run in range(args.runs):
            b = baseline(files)
            o, c, n = ours(folder)
            s = baseline(files, keep_small=True)
            base_t.append(b)
            our_t.append(o)
            check_t.append(c)
            small_t.append(s)
            print(f"run {run + 1}: Blender importer {b:.3f} s ({s:.3f} s deleting each armature), "
                  f"library {o:.3f} s (core checks {c:.3f} s), ratio {o / b:.2f} ({o / s:.2f})")
        bpy.ops.wm.read_homefile(app_template="")
    finally:
        ingress_addon.unregister()
    mb, mo, mc = statistics.median(base_t), statistics.median(our_t), statistics.median(check_t)
    ms = statistics.median(small_t)
    ratio = mo / mb
    shutil.rmtree(folder, ignore_errors=True)
    print(f"{len(files)} clips, {frames} frames: Blender importer median {mb:.3f} s, library median "
          f"{mo:.3f} s (of which core checks {mc:.3f} s): ratio {ratio:.2f} (goal <= 1.5); against the "
          f"importer with each armature deleted ({ms:.3f} s): {mo / ms:.2f}")
    lines = [
        "# Import benchmark: motion library vs Blender's BVH importer alone",
        "",
        f"- Date: {datetime.date.today().isoformat()}; Blender {bpy.app.version_string} (bpy module), "
        f"Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs (shared)",
        f"- Files: {len(files)} sample clips ({frames} frames at 60 Hz, {n} motions imported)",
        f"- Runs: {args.runs}, alternating, each into a fresh factory scene; medians below",
        f"- Load average at the end: {os.getloadavg()[0]:.1f} (other jobs share the machine: single runs "
        "vary by 2x, the ratio of medians much less)",
        "- Command: `" + " ".join([Path(sys.executable).name, "benchmarks/bench_import.py", *sys.argv[1:]])
        + "`",
        "",
        "| | median (s) | per clip (ms) | runs (s) |",
        "|---|---:|---:|---|",
        f"| Blender importer alone (`import_anim.bvh`) | {mb:.3f} | {1000 * mb / len(files):.1f} | "
        + ", ".join(f"{t:.3f}" for t in base_t) + " |",
        f"| library_import.import_motions (all of it) | {mo:.3f} | {1000 * mo / len(files):.1f} | "
        + ", ".join(f"{t:.3f}" for t in our_t) + " |",
        f"| of which: core checks (parse, map, units, sidecar, events) | {mc:.3f} | "
        f"{1000 * mc / len(files):.1f} | " + ", ".join(f"{t:.3f}" for t in check_t) + " |",
        f"| Blender importer, each new armature deleted at once | {ms:.3f} | {1000 * ms / len(files):.1f} | "
        + ", ".join(f"{t:.3f}" for t in small_t) + " |",
        "",
        f"**Ratio library / Blender importer: {ratio:.2f}** (goal: at most 1.5).  Against the importer",
        f"that keeps the scene as small as the library does (one armature per skeleton): {mo / ms:.2f}.",
        "",
        "Blender's importer slows down as armatures pile up in the scene (it walks all objects on every",
        "import); the library deletes the armature of every file whose skeleton it already has, so its",
        "scene stays small.  The second ratio removes that advantage: it is the cost of the library's own",
        "work on top of Blender's importer.",
        "",
        "The library runs the same Blender importer per file; on top of it: the core reading of every",
        "file before anything is created (so a bad file changes nothing), deleting the armature of a",
        "file whose skeleton is already in the library, metadata, events and markers.",
        "",
    ]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # bpy 4.5 can hang at interpreter exit
