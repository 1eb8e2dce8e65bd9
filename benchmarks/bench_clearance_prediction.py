"""Clearance prediction validated against held-out trials (issue 25), with its baselines.

For each held-out trial: predict the motion for its car, strategy and subject (the subject's own body)
without that trial, and compare the predicted motion's minimum clearance to the door frame and roof
(every obstacle of the mock-up: roof rail, pillars, sill, roof, cant rail; core.review.sweep's
core.car.clearance.min_clearance) and the head's (roof rail, cant rail, roof) with the trial's own.

* leave-one-car-out: train on the other cars only (library, GP kernel, motion map); methods:
  prediction (the GP over layout space), nearest captured car, map centre (map synthesis at the
  strategy's group centre on a map trained without the car, ignoring the layout);
* leave-one-out: train on every other trial (the trial's twin in its cell stays); methods:
  prediction and nearest captured car (a map per trial is not trained: the map-centre baseline is
  leave-one-car-out only).

Writes benchmarks/results/clearance_prediction.md.  Run:
    .venvs/core/bin/python benchmarks/bench_clearance_prediction.py [--loo-step 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from ingress_addon.core.body.skeleton import Motion  # noqa: E402
from ingress_addon.core.car.clearance import min_clearance  # noqa: E402
from ingress_addon.core.map.motion_map import build_training_set, entry_from_motion, train_map  # noqa: E402
from ingress_addon.core.review.sweep import head_clearance  # noqa: E402
from ingress_addon.core.synthesis import predict as core_predict  # noqa: E402
from ingress_addon.core.synthesis.synthesizer import synthesize_weighted  # noqa: E402

MEASURES = ("frame_and_roof", "head")


def clearances(positions: np.ndarray, stature: float, layout) -> dict[str, float]:
    return {"frame_and_roof": min_clearance(positions, stature, layout)[0],
            "head": head_clearance(positions, stature, layout)}


def table(title: str, errors: dict[str, dict[str, list[float]]], methods: tuple[str, ...]) -> list[str]:
    lines = [f"### {title}", "", "| clearance | method | median abs error (mm) | 90th pct (mm) | trials |",
             "|---|---|---|---|---|"]
    for m in MEASURES:
        for k in methods:
            e = np.abs(np.array(errors[m][k]))
            lines.append(f"| {m.replace('_', ' ')} | {k.replace('_', ' ')} | {1000 * np.median(e):.1f} | "
                         f"{1000 * np.percentile(e, 90):.1f} | {e.size} |")
    return lines + [""]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--loo-step", type=int, default=2, help="leave out every n-th trial (default 2)")
    args = ap.parse_args()
    start = time.perf_counter()
    caps = core_predict.load_captured(os.path.join(ROOT, "sample_data", "clips"))
    lib = core_predict.Library.from_captured(caps)
    truth = [clearances(c.positions, c.stature, c.layout) for c in caps]
    cars = sorted({c.layout.name for c in caps})

    loco_methods = ("prediction", "nearest_car", "map_centre")
    loco = {m: {k: [] for k in loco_methods} for m in MEASURES}
    infeasible = 0
    for car in cars:
        lay = next(c.layout for c in caps if c.layout.name == car)
        train = [i for i in range(lib.n) if lib.layout_records[i].name != car]
        pred = core_predict.Predictor(lib.subset(train))
        entries = [entry_from_motion(caps[i].motion_id, Motion(caps[i].positions, caps[i].fps),
                                     caps[i].events, label=caps[i].label, layout=caps[i].layout.name)
                   for i in train]
        mmap = train_map(build_training_set(entries), seed=0)
        centres = mmap.group_centres()
        exemplars = [pred.exemplar(k) for k in range(len(train))]
        for strat in pred.strategies:
            mw = mmap.weights(np.array([centres[strat]]))[0]
            for subj in sorted(set(lib.subjects)):
                held = [i for i, c in enumerate(caps) if c.layout.name == car and c.subject == subj
                        and c.label == strat]
                if not held:
                    continue
                own = next(k for k, i in enumerate(train) if lib.subjects[i] == subj)
                body = pred.exemplar(own).manikin()
                got = {"prediction": pred.predict(lay, strategy=strat, subject=subj, target=body),
                       "nearest_car": pred.predict(lay, strategy=strat, subject=subj, target=body,
                                                   layout_weighting="nearest")}
                got["map_centre"] = synthesize_weighted(exemplars, mw, body, lay, fps=got["prediction"].fps)
                infeasible += int(not got["prediction"].feasible)
                for k, r in got.items():
                    c = clearances(r.motion.positions, body.stature, lay)
                    for i in held:
                        for m in MEASURES:
                            loco[m][k].append(c[m] - truth[i][m])

    loo_methods = ("prediction", "nearest_car")
    loo = {m: {k: [] for k in loo_methods} for m in MEASURES}
    for i in range(0, lib.n, max(1, args.loo_step)):
        keep = [k for k in range(lib.n) if k != i]
        pred = core_predict.Predictor(lib.subset(keep))
        c0 = caps[i]
        own = next(k for k, j in enumerate(keep) if lib.subjects[j] == c0.subject)
        body = pred.exemplar(own).manikin()
        for k, how in (("prediction", "gp"), ("nearest_car", "nearest")):
            r = pred.predict(c0.layout, strategy=c0.label, subject=c0.subject, target=body,
                             layout_weighting=how)
            c = clearances(r.motion.positions, body.stature, c0.layout)
            for m in MEASURES:
                loo[m][k].append(c[m] - truth[i][m])

    own = np.array([t["frame_and_roof"] for t in truth])
    lines = [
        "# Clearance prediction against held-out trials (benchmarks/bench_clearance_prediction.py)",
        "",
        f"Sample set: {lib.n} motions, {len(cars)} cars.  Error = predicted minus the held-out trial's own "
        "minimum clearance over the motion (m -> mm), absolute; 'frame and roof' is every obstacle of the "
        "mock-up (roof rail, pillars, sill, roof, cant rail), 'head' the head sphere to the roof rail, cant "
        "rail and roof.  Every method goes through synthesis' constraint step (issue 25: margins kept, "
        "projector's correction spread in time) for the subject's own body.  The trials' own minimum "
        f"clearance to frame and roof: median {1000 * np.median(own):.1f} mm, 10th pct "
        f"{1000 * np.percentile(own, 10):.1f} mm.",
        "",
    ]
    lines += table("Leave one car out", loco, loco_methods)
    lines += table(f"Leave one out (every {args.loo_step}. trial)", loo, loo_methods)
    lines += [f"Leave-one-car-out predictions flagged infeasible: {infeasible}.", "",
              f"Run time: {time.perf_counter() - start:.0f} s (load average at the end "
              f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)."]
    text = "\n".join(lines) + "\n"
    print(text)
    with open(os.path.join(ROOT, "benchmarks", "results", "clearance_prediction.md"), "w",
              encoding="utf-8") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
