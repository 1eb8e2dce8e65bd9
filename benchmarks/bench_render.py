"""Benchmark: a 5-second 640x360 Workbench review clip (the issue's goal: at most 30 s on 2 cores).

Run with a bpy environment::

    .venvs/bpy-5.0/bin/python benchmarks/bench_render.py [--runs 3] [--fps 30] [--out FILE.md]

Review: ``render.setup_review`` (mock-up, simple-volume body keyed per clip frame, camera, stamp)
plus ``render.render_clip`` (Workbench, FXAA, per-frame note, H.264 through Blender's FFmpeg) of
the first 5 s of a sample clip.  Baseline: Blender's floor for the same clip settings, the same
number of frames of a scene holding only one cube and the camera, rendered and encoded the same
way (no body, no mock-up, no note).  Both alternate run by run in one process; medians reported.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import bpy  # noqa: E402

CLIP = REPO / "sample_data" / "clips" / "car1_small_wagon_A_head_first_F05_t0.bvh"


def review_run(motion, settings, out: str) -> tuple[float, int]:
    from ingress_addon.blender import render
    from ingress_addon.cli._progress import quiet_stdout

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    t = time.perf_counter()
    notes = render.setup_review(scene, motion, settings)
    with quiet_stdout():
        render.render_clip(scene, out, notes)
    return time.perf_counter() - t, len(notes)


def baseline_run(frames: int, settings, out: str) -> float:
    from ingress_addon.blender import render
    from ingress_addon.cli._progress import quiet_stdout

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    t = time.perf_counter()
    mesh = bpy.data.meshes.new("cube")
    import bmesh

    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.to_mesh(mesh)
    bm.free()
    cube = bpy.data.objects.new("cube", mesh)
    scene.collection.objects.link(cube)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -6.0, 0.0)
    cam.rotation_euler = (1.5708, 0.0, 0.0)
    scene.camera = cam
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = settings.width, settings.height, 100
    r.fps = int(settings.fps)
    scene.frame_start, scene.frame_end = 1, frames
    render.set_engine(scene, "WORKBENCH", 1)
    r.use_stamp = False
    with quiet_stdout():
        render.render_clip(scene, out, [])
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "render.md"))
    args = ap.parse_args()

    import ingress_addon
    from ingress_addon.blender import render
    from ingress_addon.core.io.capture import load_capture
    from ingress_addon.core.review.clip import ReviewMotion

    ingress_addon.register()
    try:
        motion = ReviewMotion.from_capture(load_capture(CLIP))
        end = int(round(args.seconds * motion.fps))
        settings = render.ClipSettings(width=640, height=360, fps=args.fps, start=0, end=end)
        review, base = [], []
        frames = 0
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.runs):
                seconds, frames = review_run(motion, settings, os.path.join(tmp, "review.mp4"))
                review.append(seconds)
                base.append(baseline_run(frames, settings, os.path.join(tmp, "base.mp4")))
                print(f"run {k + 1}: review {review[-1]:.1f} s, baseline {base[-1]:.1f} s ({frames} frames)",
                      flush=True)
    finally:
        bpy.ops.wm.read_homefile(use_empty=True)
        ingress_addon.unregister()
    med_r, med_b = statistics.median(review), statistics.median(base)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    text = "\n".join([
        "# Review clip render benchmark",
        "",
        f"{datetime.date.today()}, Blender {bpy.app.version_string}, Python {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, load average at the end {load:.1f} (the machine is shared)",
        "",
        f"A {args.seconds:g}-second clip, 640x360, {args.fps:g} fps ({frames} frames), Workbench (FXAA), "
        "H.264 MP4.",
        f"Goal: at most 30 s on 2 cores. {args.runs} runs each, alternating, medians:",
        "",
        "| what | median (s) | per frame (ms) | runs (s) |",
        "| --- | --- | --- | --- |",
        f"| review clip (mock-up, body, camera, per-frame note) | {med_r:.1f} | "
        f"{1000 * med_r / frames:.0f} | "
        f"{', '.join(f'{x:.1f}' for x in review)} |",
        f"| baseline: one cube, same frames and encoding | {med_b:.1f} | {1000 * med_b / frames:.0f} | "
        f"{', '.join(f'{x:.1f}' for x in base)} |",
        "",
        f"Ratio review / baseline: {med_r / med_b:.2f}.",
        "",
        "Run: `.venvs/bpy-5.0/bin/python benchmarks/bench_render.py`",
        "",
    ])
    Path(args.out).write_text(text, encoding="utf-8")
    print(text)
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
