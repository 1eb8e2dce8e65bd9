"""Agreement of the event detector (core/feature/events.py) with the sample data's ground truth under what
real captures do to the data; writes benchmarks/results/events.md.

    python benchmarks/bench_events.py [--data sample_data] [--every 1]

The truth (sidecar "events", tools/ingress_gen/truth.py) is the foot VOLUME touching its support
(1 mm), a definition the detector does not share: the detector only sees joint heights above their
own flat-foot level (12 mm to call a lift, a 4 mm noise band to time it, 0.25 m/s to call a landing).
Conditions, each on every clip (or every --every-th):

* clean 60 Hz; white noise of 2 and 4 mm on every joint;
* marker offsets: the foot joints 3 cm (ankle) and 1.5 cm (toe) higher, as markers on the shoe are;
* frame rates 30, 120 and 240 Hz (linear resampling);
* a CMU-style skeleton: the ankle joint 1.5 cm higher and 1 cm back, the toe joint at 70 % of the
  way to the ball of the foot, 1 cm higher (joint centres placed differently), plus 2 mm noise.

Errors are in 60 Hz frames (16.7 ms) after converting the detected frame to time.  Printed: % of
events within 1, 2 and 3 frames, worst, missing, and the median signed error per event.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from ingress_addon.core.body.skeleton import EVENTS, Motion  # noqa: E402
from ingress_addon.core.feature.events import detect_events  # noqa: E402
from ingress_addon.core.io.capture import load_capture  # noqa: E402


def resample(pos: np.ndarray, fps: float, rate: float) -> np.ndarray:
    t = np.arange(0.0, (len(pos) - 1) / fps + 1e-9, 1.0 / rate) * fps
    i0 = np.floor(t).astype(int)
    i1 = np.minimum(i0 + 1, len(pos) - 1)
    w = (t - i0)[:, None, None]
    return pos[i0] * (1.0 - w) + pos[i1] * w


def perturb(motion: Motion, cond: dict, rng: np.random.Generator) -> Motion:
    pos = motion.positions.copy()
    j = motion.joints.index
    for s in "lr":
        a, t = j(f"ankle_{s}"), j(f"toe_{s}")
        if cond.get("markers"):
            pos[:, a, 2] += 0.03
            pos[:, t, 2] += 0.015
        if cond.get("cmu"):
            ankle, toe = pos[:, a].copy(), pos[:, t].copy()
            back = ankle - toe
            back[:, 2] = 0.0
            back /= np.maximum(np.linalg.norm(back, axis=1, keepdims=True), 1e-9)
            pos[:, a] = ankle + 0.01 * back + np.array([0.0, 0.0, 0.015])
            pos[:, t] = ankle + 0.7 * (toe - ankle) + np.array([0.0, 0.0, 0.01])
    rate = cond.get("rate", motion.fps)
    if rate != motion.fps:
        pos = resample(pos, motion.fps, rate)
    if cond.get("noise"):
        pos = pos + rng.normal(0.0, cond["noise"], pos.shape)
    return Motion(pos, rate, motion.joints, name=motion.name)


CONDITIONS = [
    ("clean, 60 Hz", {}),
    ("noise 2 mm", {"noise": 0.002}),
    ("noise 4 mm", {"noise": 0.004}),
    ("marker offsets (+3 cm ankle, +1.5 cm toe)", {"markers": True}),
    ("30 Hz", {"rate": 30.0}),
    ("120 Hz", {"rate": 120.0}),
    ("240 Hz + noise 2 mm", {"rate": 240.0, "noise": 0.002}),
    ("CMU-style skeleton + noise 2 mm", {"cmu": True, "noise": 0.002}),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT / "sample_data")
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "events.md")
    args = ap.parse_args()
    caps = [load_capture(p, detect=False) for p in sorted(glob.glob(str(args.data / "clips" / "*.bvh")))]
    caps = caps[:: args.every]
    rng = np.random.default_rng(11)
    lines = [
        "# Event detection vs the sample data's contact truth (benchmarks/bench_events.py)",
        "",
        f"{datetime.date.today().isoformat()}, {len(caps)} clips x 8 events per condition.  Truth: the foot "
        "volume touching its support (tools/ingress_gen/truth.py); detector: core/feature/events.py "
        "(EventParams defaults).  Errors in 60 Hz frames (16.7 ms).",
        "",
        "| condition | within 1 | within 2 | within 3 | worst | missing | median signed error per event "
        "(E1..E8) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, cond in CONDITIONS:
        errs = []
        for c in caps:
            m = perturb(c.motion, cond, rng)
            res = detect_events(m, c.layout)
            truth = c.sidecar["events"]
            row = [np.inf if res.frames[e] is None else res.frames[e] / m.fps * 60.0 - truth[e]
                   for e in EVENTS]
            errs.append(row)
        e = np.array(errs)
        a = np.abs(e)
        finite = np.where(np.isinf(e), np.nan, e)
        med = " ".join(f"{v:+.1f}" for v in np.nanmedian(finite, axis=0))
        lines.append(f"| {name} | {np.mean(a <= 1) * 100:.1f} % | {np.mean(a <= 2) * 100:.1f} % | "
                     f"{np.mean(a <= 3) * 100:.1f} % | {np.nanmax(np.where(np.isinf(a), np.nan, a)):.1f} | "
                     f"{int(np.isinf(a).sum())} | {med} |")
        print(lines[-1], flush=True)
    lines.append("")
    args.out.write_text("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
