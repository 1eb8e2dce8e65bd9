"""C3D joint centres against Vicon's own Plug-in Gait outputs, and C3D vs its converted BVH.

    python benchmarks/bench_c3d.py [EXTRA.c3d ...] [--out benchmarks/results/c3d.md]

1. Joint centres (core/io/marker_sets.py) of every Plug-in Gait trial that stores Vicon Nexus's
   model outputs, per joint, median and max distance in mm over the frames where both exist:
   pelvis (mid hip centres) vs PELO, knee vs LFEO/RFEO, ankle vs LTIO/RTIO, shoulder vs
   LCLO/RCLO, elbow vs LHUO/RHUO, wrist vs LRAO/RRAO.  Both as computed from the markers
   ("centres") and as the library motion holds them after the rigid-skeleton fit ("library":
   forward kinematics of the canonical BVH, core/io/c3d_capture.py).  The trials in tests/data/c3d
   are used, plus any given on the command line (e.g. pyCGM's Movement_trial.c3d, a walk, 2.1 MB,
   too big to keep in the repository).
2. C3D vs BVH: every trial of tests/data/c3d is converted (`convert`'s code) and the BVH is read
   back like any BVH; the 8 detected events and the 144-D pose feature (18-D pose features at 8
   frames) must agree.  These trials are not car ingresses, so most events are missing on both;
   the feature is taken at 8 evenly spaced frames.
3. The same take as BVH and as C3D: no public trial has both, so the sample ingresses' joints are
   written as joint-centre C3D files (tests/c3d_fixtures.py, int16 at 0.1 mm, as a markerless
   system exports joint centres) and imported with a marker map; the C3D motion's joints, 8
   events and 144-D motion feature (core.feature.features.motion_feature at the detected events)
   against the BVH's.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ingress_addon.core.body.skeleton import EVENTS, JOINTS  # noqa: E402
from ingress_addon.core.feature.features import pose_features  # noqa: E402
from ingress_addon.core.io.bvh import parse_bvh  # noqa: E402
from ingress_addon.core.io.bvh_export import C_WORLD_TO_BVH  # noqa: E402
from ingress_addon.core.io.c3d import read_c3d  # noqa: E402
from ingress_addon.core.io.c3d_capture import (  # noqa: E402
    _CANON,
    _UP_TO_Z,
    c3d_to_bvh,
    joints_to_bvh,
    lab_up_axis,
)
from ingress_addon.core.io.capture import load_capture  # noqa: E402
from ingress_addon.core.io.marker_sets import joint_centres  # noqa: E402

PAIRS = [
    ("pelvis", "PELO"),
    ("knee_l", "LFEO"),
    ("knee_r", "RFEO"),
    ("ankle_l", "LTIO"),
    ("ankle_r", "RTIO"),
    ("shoulder_l", "LCLO"),
    ("shoulder_r", "RCLO"),
    ("elbow_l", "LHUO"),
    ("elbow_r", "RHUO"),
    ("wrist_l", "LRAO"),
    ("wrist_r", "RRAO"),
]


def accuracy(path: Path) -> tuple[dict, list[tuple[str, str, float, float, float, float]]]:
    trial = read_c3d(path)
    jc = joint_centres(trial)
    lab = jc.positions
    axis = lab_up_axis(lab, str(path))
    world = np.einsum("ij,fpj->fpi", _UP_TO_Z[axis], lab)
    text, _ = joints_to_bvh(world, trial.rate, trial.file_name)
    clip = parse_bvh(text, str(path))
    fk_world = (clip.world_positions(end_sites=False) / 100.0) @ C_WORLD_TO_BVH
    fk_lab = np.einsum("ji,fpj->fpi", _UP_TO_Z[axis], fk_world)  # back to lab axes
    fk = {(_CANON[n]): fk_lab[:, k] for k, n in enumerate(clip.names)}
    labels = {_l.rsplit(":", 1)[-1]: i for i, _l in enumerate(trial.labels)}
    rows = []
    for ours, theirs in PAIRS:
        if theirs not in labels:
            continue
        vicon = trial.points[:, labels[theirs]] * trial.unit_scale()
        ok = ~np.isnan(vicon).any(axis=1)
        d = np.linalg.norm(lab[ok, JOINTS.index(ours)] - vicon[ok], axis=-1) * 1000.0
        e = np.linalg.norm(fk[ours][ok] - vicon[ok], axis=-1) * 1000.0
        rows.append((ours, theirs, float(np.median(d)), float(d.max()), float(np.median(e)), float(e.max())))
    return jc.to_dict() | {"frames": trial.frames, "rate": trial.rate}, rows


def c3d_vs_bvh(path: Path, tmp: str) -> dict:
    text, info = c3d_to_bvh(str(path))
    bvh = Path(tmp) / (path.stem + ".bvh")
    bvh.write_text(text)
    a, b = load_capture(path), load_capture(bvh)
    frames = np.linspace(0, a.motion.frames - 1, 8).round().astype(int)
    fa = pose_features(a.motion.positions[frames], a.motion.joints).ravel()
    fb = pose_features(b.motion.positions[frames], b.motion.joints).ravel()
    same = sum(a.events.frames[e] == b.events.frames[e] for e in EVENTS)
    found = sum(a.events.frames[e] is not None for e in EVENTS)
    return {
        "marker_set": info["marker_set"],
        "events_equal": same,
        "events_found": found,
        "feature_max": float(np.max(np.abs(fa - fb))),
        "joints_max_mm": float(np.max(np.abs(a.motion.positions - b.motion.positions)) * 1000.0),
    }


def same_take(clips: Path) -> str:
    sys.path.insert(0, str(ROOT / "tests"))
    import c3d_fixtures as cf

    from ingress_addon.core.feature.features import motion_feature

    errs, ev_equal, ev_total, ev_max, f_max, f_rel = [], 0, 0, 0, 0.0, 0.0
    files = sorted(clips.glob("*_t0.bvh"))
    with tempfile.TemporaryDirectory() as tmp:
        for bvh_path in files:
            c3d_path, mmap = cf.joint_centre_c3d(Path(tmp), bvh_path.stem, storage="int", scale=0.1)
            a, b = load_capture(bvh_path), load_capture(c3d_path, marker_map=mmap)
            k = [a.motion.joints.index(j) for j in b.motion.joints]
            errs.append(np.linalg.norm(b.motion.positions - a.motion.positions[:, k], axis=-1).ravel() * 1000)
            for e in EVENTS:
                if a.events.frames[e] is not None and b.events.frames[e] is not None:
                    ev_total += 1
                    ev_equal += a.events.frames[e] == b.events.frames[e]
                    ev_max = max(ev_max, abs(a.events.frames[e] - b.events.frames[e]))
            if all(a.events.frames[e] is not None for e in EVENTS) and all(
                    b.events.frames[e] is not None for e in EVENTS):
                fa = motion_feature(a.motion, a.events.frames, a.layout)
                fb = motion_feature(b.motion, b.events.frames, b.layout)
                f_max = max(f_max, float(np.max(np.abs(fa - fb))))
                f_rel = max(f_rel, float(np.linalg.norm(fa - fb) / np.linalg.norm(fa)))
    e = np.concatenate(errs)
    return (f"| {len(files)} | {np.median(e):.2f} | {e.max():.2f} | {ev_equal} of {ev_total} | {ev_max} | "
            f"{f_max:.3f} | {f_rel:.4f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("extra", nargs="*", help="more Plug-in Gait trials with Vicon model outputs")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "c3d.md"))
    args = parser.parse_args()
    data = ROOT / "tests" / "data" / "c3d"
    lines = [
        "# C3D benchmark: joint centres vs Vicon Plug-in Gait, C3D vs converted BVH",
        "",
        f"- Date: {datetime.date.today()}; command: `python benchmarks/bench_c3d.py "
        + " ".join(os.path.basename(p) for p in args.extra)
        + "`",
        "",
    ]
    lines += [
        "## Joint centres vs Vicon Nexus's own outputs (mm)",
        "",
        "centres: computed from the markers; library: the motion as the library holds it (the "
        "subject's rigid skeleton fitted frame by frame).",
        "",
    ]
    trials = [p for p in sorted(data.glob("*.c3d"))] + [Path(p) for p in args.extra]
    for path in trials:
        t = read_c3d(path)
        if "LFEO" not in {lab.rsplit(":", 1)[-1] for lab in t.labels}:
            continue
        info, rows = accuracy(path)
        lines += [
            f"### {path.name}: {info['frames']} frames at {info['rate']:g} Hz, {info['marker_set']}",
            "",
            f"hip: {info['methods']['hip']}; knee: {info['methods']['knee']}",
            "",
            "| joint | Vicon | centres median | centres max | library median | library max |",
            "|---|---|---:|---:|---:|---:|",
        ]
        lines += [f"| {o} | {v} | {a:.1f} | {b:.1f} | {c:.1f} | {d:.1f} |" for o, v, a, b, c, d in rows]
        lines.append("")
        print(path.name, " ".join(f"{o}={a:.1f}" for o, _, a, *_ in rows))
    lines += [
        "## C3D vs its converted BVH (`convert`), read back as a BVH",
        "",
        "| trial | marker set | events equal (of 8) | events found | 144-D feature max diff | "
        "joints max diff (mm) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for path in sorted(data.glob("*.c3d")):
            r = c3d_vs_bvh(path, tmp)
            lines.append(
                f"| {path.name} | {r['marker_set']} | {r['events_equal']} | {r['events_found']} | "
                f"{r['feature_max']:.2e} | {r['joints_max_mm']:.3f} |"
            )
            print(path.name, r)
    lines += ["", "## The same ingress as BVH and as joint-centre C3D", "",
              "| clips | joints median (mm) | joints max (mm) | events equal | events max diff (frames) | "
              "144-D feature max diff | feature relative diff |", "|---:|---:|---:|---:|---:|---:|---:|"]
    lines.append(same_take(ROOT / "sample_data" / "clips"))
    print(lines[-1])
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
