"""Synthesis benchmark: speed (pure, and point -> action with bpy) and leave-one-out prediction.

    .venvs/core/bin/python benchmarks/bench_synthesis.py [--step 4]     # pure numbers
    .venvs/bpy-5.0/bin/python benchmarks/bench_synthesis.py --blender   # + point -> updated action

Leave-one-out (every --step-th clip held out): train the map without the clip, place the clip on it
from its feature (project), synthesise for its subject (its own rest shape and lengths) in its car,
and measure the mean joint-position error over normalised time (101 samples) against the clip.
Baselines through the same constraint step: the nearest other motion in feature space (one-hot
weights) and the mean motion (uniform weights).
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

from ingress_addon.core.io.capture import load_capture  # noqa: E402
from ingress_addon.core.map.motion_map import build_training_set, entry_from_motion, train_map  # noqa: E402
from ingress_addon.core.review import checks  # noqa: E402
from ingress_addon.core.synthesis.synthesizer import (  # noqa: E402
    SynthesisModel,
    exemplar_from_motion,
    synthesize_at,
    synthesize_weighted,
)


def load(step: int = 1):
    exs, entries = [], []
    for f in sorted((ROOT / "sample_data" / "clips").glob("*.bvh"))[::step]:
        c = load_capture(f, detect=False)
        ev = c.sidecar["events"]
        exs.append(exemplar_from_motion(c.motion, ev, c.layout, motion_id=c.file_name, label=c.strategy,
                                        subject=c.subject, stature=c.sidecar["subject"]["stature"]))
        entries.append(entry_from_motion(c.file_name, c.motion, ev, label=c.strategy, layout=c.layout.name))
    return exs, entries


def normalised(p: np.ndarray, n: int = 101) -> np.ndarray:
    t = np.linspace(0, p.shape[0] - 1, n)
    f0 = np.minimum(np.floor(t).astype(int), p.shape[0] - 2)
    a = (t - f0)[:, None, None]
    return p[f0] * (1 - a) + p[f0 + 1] * a


def error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(normalised(a) - normalised(b), axis=-1).mean())


def speed(exs, entries, repeats: int = 30) -> dict:
    mmap = train_map(build_training_set(entries), seed=0)
    model = SynthesisModel(mmap, exs)
    target = exs[0].manikin()
    synthesize_at(model, mmap.latent[0], target, exs[0].layout)  # prepares
    rng = np.random.default_rng(0)
    lo, hi = mmap.latent.min(0), mmap.latent.max(0)
    times, cpu, depth = [], [], []
    for _ in range(repeats):
        pt = lo + rng.random(2) * (hi - lo)
        t0, c0 = time.perf_counter(), time.process_time()
        res = synthesize_at(model, pt, target, exs[0].layout)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        # what the speed buys: the deepest volume in the mock-up over the motion (checks.body_parts)
        worst = checks.body_parts(res.motion.positions, target.stature, exs[0].layout)["min_m"]
        depth.append(-min(0.0, worst))
    d = np.array(depth)
    return {"median_ms": 1000 * statistics.median(times), "cpu_ms": 1000 * statistics.median(cpu),
            "n": len(exs), "model": model, "target": target, "depth_median": float(np.median(d)),
            "depth_max": float(d.max()), "within": float(np.mean(d <= checks.PENETRATION_MAX))}


def loo(exs, entries, step: int) -> dict:
    rows = []
    feats = np.array([e.feature for e in entries])
    for i in range(0, len(exs), step):
        keep = [j for j in range(len(exs)) if j != i]
        mmap = train_map(build_training_set([entries[j] for j in keep]), seed=0)
        train_ex = [exs[j] for j in keep]
        ex = exs[i]
        target = ex.manikin()
        point = mmap.project(feats[i])[0] if np.ndim(mmap.project(feats[i])) == 2 else mmap.project(feats[i])
        res = synthesize_at(SynthesisModel(mmap, train_ex), point, target, ex.layout)
        d = np.linalg.norm(feats[keep] - feats[i], axis=1)
        one = np.zeros(len(keep))
        one[int(np.argmin(d))] = 1.0
        nn = synthesize_weighted(train_ex, one, target, ex.layout)
        mean = synthesize_weighted(train_ex, np.ones(len(keep)), target, ex.layout)
        rows.append((error(res.motion.positions, ex.positions), error(nn.motion.positions, ex.positions),
                     error(mean.motion.positions, ex.positions)))
    a = np.array(rows)
    return {"n": len(rows), "median": np.median(a, 0), "p90": np.percentile(a, 90, axis=0),
            "wins_nn": float(np.mean(a[:, 0] < a[:, 1])), "wins_mean": float(np.mean(a[:, 0] < a[:, 2]))}


def blender_speed(model, target, repeats: int = 20) -> dict:
    """Point -> updated action on the manikin: median total, and its two parts (synthesis, writing)."""
    import bpy

    import ingress_addon
    from ingress_addon.blender import manikin, rig_writer

    ingress_addon.register()
    try:
        ob = manikin.build_manikin(bpy.context.scene, target.stature)
        rig = rig_writer.rig_target(ob, target.stature)
        mmap = model.map
        lo, hi = mmap.latent.min(0), mmap.latent.max(0)
        rng = np.random.default_rng(1)
        res = synthesize_at(model, mmap.latent[0], rig.target, model.exemplars[0].layout)
        action = rig_writer.write_action(rig, res.motion.positions, "bench")
        total, synth, write = [], [], []
        for _ in range(repeats):
            pt = lo + rng.random(2) * (hi - lo)
            t0 = time.perf_counter()
            res = synthesize_at(model, pt, rig.target, model.exemplars[0].layout)
            t1 = time.perf_counter()
            rig_writer.write_action(rig, res.motion.positions, "bench", action=action)
            t2 = time.perf_counter()
            total.append(t2 - t0)
            synth.append(t1 - t0)
            write.append(t2 - t1)
        return {k: 1000 * statistics.median(v) for k, v in (("total", total), ("synth", synth),
                                                              ("write", write))}
    finally:
        bpy.ops.wm.read_homefile(app_template="")
        ingress_addon.unregister()


def scene_speed(step: int = 4, repeats: int = 20) -> dict:
    """The sidebar's live path, point -> updated action: every step-th clip imported into the
    library, the map trained by the operator, then the point listener (what a drag fires:
    map checks, exemplars, rig mapping, synthesis, writing the action) timed at random points."""
    import bpy

    import ingress_addon
    from ingress_addon.blender import library_import, map_model, ops_synthesis

    ingress_addon.register()
    try:
        scene = bpy.context.scene
        files = [str(f) for f in sorted((ROOT / "sample_data" / "clips").glob("*.bvh"))[::step]]
        library_import.import_motions(scene, files)
        bpy.ops.ingress.train_map()
        mmap = map_model.load_map(scene)
        ops_synthesis.settings(scene).live = True
        lo, hi = mmap.latent.min(0), mmap.latent.max(0)
        rng = np.random.default_rng(2)
        ops_synthesis._on_point(scene, tuple(mmap.latent[0]))  # builds the manikin, prepares
        times = []
        for _ in range(repeats):
            pt = tuple(lo + rng.random(2) * (hi - lo))
            t0 = time.perf_counter()
            ops_synthesis._on_point(scene, pt)
            times.append(time.perf_counter() - t0)
        return {"median": 1000 * statistics.median(times), "n": len(files),
                "message": ops_synthesis.settings(scene).last_message}
    finally:
        bpy.ops.wm.read_homefile(app_template="")
        ingress_addon.unregister()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--step", type=int, default=4, help="hold out every STEP-th clip (default 4)")
    ap.add_argument("--blender", action="store_true", help="also time point -> updated action (needs bpy)")
    ap.add_argument("--no-loo", action="store_true")
    args = ap.parse_args()
    exs, entries = load()
    sp = speed(exs, entries)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"whole motion from a point (pure, {sp['n']} exemplars): median {sp['median_ms']:.1f} ms wall, "
          f"{sp['cpu_ms']:.1f} ms CPU (target 5 ms)")
    print(f"  deepest volume in the mock-up per motion: median {1000 * sp['depth_median']:.1f} mm, max "
          f"{1000 * sp['depth_max']:.1f} mm; {100 * sp['within']:.0f}% of the motions within 5 mm")
    if args.blender:
        ms = blender_speed(sp["model"], sp["target"])
        print(f"point -> updated action on the manikin: median {ms['total']:.1f} ms wall (target 33 ms): "
              f"synthesis {ms['synth']:.1f} ms, writing the action {ms['write']:.1f} ms")
        sc = scene_speed()
        print(f"sidebar live path (point listener, {sc['n']} library motions, manikin): median "
              f"{sc['median']:.1f} ms wall (target 33 ms)")
    if not args.no_loo:
        r = loo(exs, entries, args.step)
        print(f"leave-one-out, {r['n']} clips (mean joint error over normalised time, mm):")
        names = ("map (project + synthesise)", "nearest motion in feature space", "mean motion")
        for k, name in enumerate(names):
            print(f"  {name:34s} median {1000 * r['median'][k]:6.1f}   p90 {1000 * r['p90'][k]:6.1f}")
        print(f"  map better than nearest on {100 * r['wins_nn']:.0f}% of clips, than mean on "
              f"{100 * r['wins_mean']:.0f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
