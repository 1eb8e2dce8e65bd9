"""Live path benchmark: a drag on the map, the release, a Predict Live slider step (bpy, 80 clips).

    .venvs/bpy-5.0/bin/python benchmarks/bench_live.py [--step 1] [--moves 40]
    .venvs/bpy-5.0/bin/python benchmarks/bench_live.py --today   # each step uncoalesced (the old path)

The whole sample library (every --step-th clip) is imported into a scene and the map trained by the
operator; the manikin is the target.  Timed, medians over the moves of a random-walk drag:

- drag step: the point set (its update only records it, ops_synthesis.LIVE) and the coalescer's
  timer body (LIVE.tick: the preview, collisions per --collisions, every 3rd frame keyed) --
  pointer move to the updated action;
- release: LIVE.flush(), the full-quality motion for where the mouse let go;
- Predict Live slider step: a Seat Offset step (+2 mm) and the layout channel's tick (preview);
- --today: the same moves with the work done at once at full quality on each step (what every
  MOUSEMOVE and slider step did before this change; also the background-mode path).

Also reported: the preview's largest joint deviation from the full motion at the same point (over all
frames and joints, the preview's skipped frames linearly interpolated as its keys are).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _deviation(full: np.ndarray, keyed: np.ndarray, rows: np.ndarray) -> float:
    """Largest joint distance (m) between the full motion and the preview's keys at full-motion
    frames ``rows`` (linear between keys, as the F-curves play them; held after the last)."""
    frames = np.arange(full.shape[0])
    interp = np.empty_like(full)
    for j in range(full.shape[1]):
        for c in range(3):
            interp[:, j, c] = np.interp(frames, rows, keyed[:, j, c])
    return float(np.linalg.norm(interp - full, axis=2).max())


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--step", type=int, default=1, help="import every STEP-th clip (default all 80)")
    ap.add_argument("--moves", type=int, default=40)
    ap.add_argument("--today", action="store_true", help="time each step uncoalesced, full quality")
    ap.add_argument("--collisions", choices=("none", "keyframes"), default=None,
                    help="the preview's collision passes (default: ops_synthesis.PREVIEW_COLLISIONS)")
    args = ap.parse_args()

    import bpy

    import ingress_addon
    from ingress_addon.blender import library_import, map_model, ops_predict, ops_synthesis, props
    from ingress_addon.core.car.layout import PRESETS

    if args.collisions:
        ops_synthesis.PREVIEW_COLLISIONS = args.collisions
    ingress_addon.register()
    try:
        scene = bpy.context.scene
        files = [str(f) for f in sorted((ROOT / "sample_data" / "clips").glob("*.bvh"))[::args.step]]
        t0 = time.perf_counter()
        library_import.import_motions(scene, files)
        t1 = time.perf_counter()
        assert bpy.ops.ingress.train_map() == {"FINISHED"}
        t2 = time.perf_counter()
        print(f"{len(files)} clips imported in {t1 - t0:.1f} s, map trained in {t2 - t1:.1f} s; load "
              f"average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; bpy {bpy.app.version_string}")
        mmap = map_model.load_map(scene)
        group = ops_synthesis.settings(scene)
        group.live = True
        rng = np.random.default_rng(3)
        lo, hi = mmap.latent.min(0), mmap.latent.max(0)
        p = mmap.latent[0].copy()
        path = []
        for _ in range(args.moves):  # a drag: small steps, as mouse moves are
            p = np.clip(p + rng.normal(0.0, 0.02, 2) * (hi - lo), lo, hi)
            path.append((float(p[0]), float(p[1])))
        synth_live = ops_synthesis.LIVE
        ops_synthesis.synthesize_scene(scene, path[0])  # builds the manikin, prepares the synthesiser

        drag, release, drag_cpu, release_cpu = [], [], [], []
        if args.today:
            synth_live.deferred = False
            for pt in path:
                a, ac = time.perf_counter(), time.process_time()
                map_model.set_point(scene, pt)
                drag.append(time.perf_counter() - a)
                drag_cpu.append(time.process_time() - ac)
        else:
            synth_live.deferred = True
            for k, pt in enumerate(path):
                a, ac = time.perf_counter(), time.process_time()
                map_model.set_point(scene, pt)
                synth_live.tick()
                drag.append(time.perf_counter() - a)
                drag_cpu.append(time.process_time() - ac)
                if k % 10 == 9:  # drags of 10 moves, then the mouse is released
                    a, ac = time.perf_counter(), time.process_time()
                    synth_live.flush()
                    release.append(time.perf_counter() - a)
                    release_cpu.append(time.process_time() - ac)
            synth_live.cancel()

        # the preview's deviation from the full motion at the same points
        model_map = ops_synthesis._checked_map(scene)
        exemplars = ops_synthesis.scene_exemplars(scene, model_map)
        model = ops_synthesis.core_synthesis.SynthesisModel(model_map, exemplars)
        rig = ops_synthesis._target_rig(scene, group, create=False)
        layout = props.layout_from_scene(scene)
        devs = []
        for pt in path[:: max(1, len(path) // 10)]:
            full = ops_synthesis.synthesize_point(model, pt, rig.target, layout, "f").motion.positions
            prev = ops_synthesis.synthesize_point(model, pt, rig.target, layout, "p", True).motion.positions
            rows = ops_synthesis.preview_rows(full.shape[0])
            devs.append(_deviation(full, prev[rows], rows))

        # Predict Live: a layout slider
        side = PRESETS["car4_sedan"]
        props.store_layout(scene, side)
        pgroup = ops_predict.settings(scene)
        pgroup.strategy = "A_head_first"
        pgroup.live = True
        ops_predict.predict_scene(scene)
        plive = ops_predict.LIVE
        plive.deferred = not args.today
        lay = props.settings(scene)
        slider, slider_cpu = [], []
        for _ in range(args.moves // 2):
            a, ac = time.perf_counter(), time.process_time()
            lay.s += 0.002
            if not args.today:
                plive.tick()
            slider.append(time.perf_counter() - a)
            slider_cpu.append(time.process_time() - ac)
        pdev = []
        if not args.today:
            plive.flush()
            predictor = ops_predict.scene_predictor()
            body = ops_predict._target_body(scene)
            lay_now = props.layout_from_scene(scene)
            full = predictor.predict(lay_now, strategy="A_head_first", target=body).positions
            ops_predict._quick(predictor, True)
            try:
                prev = predictor.predict(lay_now, strategy="A_head_first", target=body).positions
            finally:
                ops_predict._quick(predictor, False)
            rows = ops_synthesis.preview_rows(full.shape[0])
            pdev.append(_deviation(full, prev[rows], rows))
        plive.cancel()

        ms = lambda v: 1000 * statistics.median(v)  # noqa: E731
        what = ("today (each step full quality, uncoalesced)" if args.today
                else "coalesced (preview, then full)")
        print(f"mode: {what}; preview collisions: {ops_synthesis.PREVIEW_COLLISIONS}; {len(path)} drag "
              f"moves, {len(slider)} slider steps")
        print(f"drag step, pointer move -> updated action: median {ms(drag):.1f} ms wall, "
              f"{ms(drag_cpu):.1f} ms CPU (p90 {1000 * float(np.percentile(drag, 90)):.1f} ms wall; "
              "target 16 ms)")
        if release:
            print(f"release -> full-quality action: median {ms(release):.1f} ms wall, "
                  f"{ms(release_cpu):.1f} ms CPU (max {1000 * max(release):.1f} ms wall; target 150 ms)")
        print(f"Predict Live slider step: median {ms(slider):.1f} ms wall, {ms(slider_cpu):.1f} ms CPU "
              "(target 33 ms)")
        print(f"preview's largest joint deviation from the full motion: median "
              f"{1000 * statistics.median(devs):.1f} mm, max {1000 * max(devs):.1f} mm "
              f"over {len(devs)} points")
        if pdev:
            print(f"Predict preview's largest joint deviation: {1000 * pdev[0]:.1f} mm")
    finally:
        bpy.ops.wm.read_homefile(app_template="")
        ingress_addon.unregister()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
