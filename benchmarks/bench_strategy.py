"""How well the motion map separates the strategies of sample_data/, next to trivial baselines;
writes benchmarks/results/strategy.md.

    python benchmarks/bench_strategy.py [--data sample_data] [--seed 0]

* leave-one-out 1-NN accuracy of the strategy label (the sidecar's, i.e. the strategy each trial
  is closest to): in the 2-D GPLVM map (motion_map.train_map, detected events as the importer
  makes them), in the 2-D and 1-D PCA of the same scaled 144-D features, in the full 144-D feature
  space, on the START POSE ALONE (first frame: pelvis x, y and heading as a unit vector, each
  standardised) and the majority class;
* the latent ordering of the trials by their continuous style value (sidecar "style": 0 = pure head
  first ... 1 = pure hips first): Spearman correlation of the style with each map coordinate and with
  the position along the straight line between the two group centres in the map, over all trials
  and over the in-between trials only.  The same for the 1st PCA coordinate.

Nothing is tuned here: the map is trained with its defaults (seed 0) and the numbers are whatever
they are.  No Blender needed.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

from ingress_addon.core.io.capture import load_capture, read_sidecar  # noqa: E402
from ingress_addon.core.map import gplvm  # noqa: E402
from ingress_addon.core.map import motion_map as mm  # noqa: E402
from ingress_addon.core.map.training import load_entries  # noqa: E402


def loo_1nn(x: np.ndarray, labels: list[str]) -> float:
    """Leave-one-out 1-NN accuracy (Euclidean)."""
    return 1.0 - gplvm.loo_nn_errors(np.asarray(x, float), labels) / len(labels)


def start_pose(path: str) -> np.ndarray:
    """First frame: pelvis x, y and heading (unit vector) from the hip joints, as imported."""
    motion = load_capture(path, detect=False).motion
    p0 = motion.joint("pelvis")[0]
    r = motion.joint("hip_r")[0] - motion.joint("hip_l")[0]
    phi = np.arctan2(r[0], -r[1])  # the right-hand side of a heading phi is (sin phi, -cos phi)
    return np.array([p0[0], p0[1], np.cos(phi), np.sin(phi)])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT / "sample_data")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "strategy.md")
    args = ap.parse_args()
    files = sorted(glob.glob(str(args.data / "clips" / "*.bvh")))
    entries = load_entries(files, events="detect")
    ts = mm.build_training_set(entries)
    mmap = mm.train_map(ts, seed=args.seed)
    by_id = {e.id: e for e in entries}
    side = {e.id: read_sidecar(e.source) or {} for e in entries}
    labels = [by_id[i].label for i in ts.ids]
    style = np.array([float(side[i].get("style", np.nan)) for i in ts.ids])
    kind = [side[i].get("kind", "typical") for i in ts.ids]
    mean, scale = mm.feature_scaling(ts.features)
    scaled = (ts.features - mean) / scale
    pca2 = gplvm.pca(scaled, 2)
    starts = np.array([start_pose(by_id[i].source) for i in ts.ids])
    starts = (starts - starts.mean(0)) / np.maximum(starts.std(0), 1e-12)
    majority = max(labels.count(v) for v in set(labels)) / len(labels)
    rows = [
        ("GPLVM map, 2-D", loo_1nn(mmap.latent, labels)),
        ("PCA, 2-D (same scaled features)", loo_1nn(pca2, labels)),
        ("PCA, 1-D", loo_1nn(pca2[:, :1], labels)),
        ("all 144 features", loo_1nn(scaled, labels)),
        ("start pose alone (pelvis x, y, heading)", loo_1nn(starts, labels)),
        ("majority class", majority),
    ]
    centres = mmap.group_centres()
    names = sorted(centres)
    order: list[tuple[str, str, float, float]] = []
    if len(names) == 2:
        ca, cb = (np.asarray(centres[n]) for n in names)
        along = (mmap.latent - ca) @ (cb - ca) / float((cb - ca) @ (cb - ca))
        between = np.array([k == "in_between" for k in kind])
        for what, coord in (("along the line between the group centres", along),
                            ("map coordinate 1", mmap.latent[:, 0]), ("map coordinate 2", mmap.latent[:, 1]),
                            ("PCA coordinate 1", pca2[:, 0])):
            r_all = spearmanr(coord, style).statistic
            r_mid = spearmanr(coord[between], style[between]).statistic if between.sum() > 2 else float("nan")
            order.append((what, names[1], float(r_all), float(r_mid)))
    lines = [
        "# Strategy separation on sample_data/ (benchmarks/bench_strategy.py)",
        "",
        f"{datetime.date.today().isoformat()}, {len(ts.ids)} clips ({sum(k == 'in_between' for k in kind)} "
        f"in-between), events detected, map seed {args.seed}, {os.cpu_count()} CPUs.",
        "",
        "Leave-one-out 1-NN accuracy of the strategy label (the strategy each trial is closest to):",
        "",
        "| space | accuracy |",
        "|---|---|",
        *[f"| {name} | {acc * 100:.1f} % |" for name, acc in rows],
        "",
        "Spearman correlation with the style value (0 = pure head first, 1 = pure hips first), all clips / "
        "in-between clips only (sign depends on which way the axis points):",
        "",
        "| coordinate | all | in-between |",
        "|---|---|---|",
        *[f"| {what} (towards {to}) | {r_all:+.2f} | {r_mid:+.2f} |" for what, to, r_all, r_mid in order],
        "",
    ]
    text = "\n".join(lines)
    print(text)
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
