"""Leave-one-car-out validation of the layout prediction (issue 12), with its two baselines.

For each car of sample_data: train on the other cars only (library, GP kernel and motion map), then
for every subject x strategy predict the motion in the held-out car and measure the mean joint-position
error over normalised time (64 samples) against each held-out trial (mean over the trials).
All methods go through the same constraint step for the held-out layout and the subject's own body
(synthesis' Synthesizer, issue 10: retarget, event-aligned blend, contacts, lengths, collisions):

* prediction: the GP over layout space (core.synthesis.predict, default settings), same subject and strategy;
* prediction, linear: the same, but letting the GP weights extrapolate linearly outside the captured
  range (the default blends at the nearest point of the captured range);
* nearest car: the same subject and strategy in the captured car nearest in (scaled) layout space;
* map centre: map synthesis at the strategy's group centre on a map trained without the car,
  ignoring the layout: synthesis.synthesize_weighted with the map's own weights there over all the
  training motions (what synthesize_at does), for the subject's body in the held-out layout.

Writes benchmarks/results/prediction.md.  Run: .venvs/core/bin/python benchmarks/bench_prediction.py
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from ingress_addon.core.body.skeleton import Motion  # noqa: E402
from ingress_addon.core.map.motion_map import build_training_set, entry_from_motion, train_map  # noqa: E402
from ingress_addon.core.synthesis import predict as core_predict  # noqa: E402
from ingress_addon.core.synthesis.synthesizer import synthesize_weighted  # noqa: E402

METHODS = ("prediction", "prediction_linear", "nearest_car", "map_centre")


def main() -> int:
    start = time.perf_counter()
    caps = core_predict.load_captured(os.path.join(ROOT, "sample_data", "clips"))
    lib = core_predict.Library.from_captured(caps)
    cars = sorted({c.layout.name for c in caps})
    rows = []
    per_car: dict[str, dict[str, list[float]]] = {}
    for car in cars:
        lay = next(c.layout for c in caps if c.layout.name == car)
        train = [i for i in range(lib.n) if lib.layout_records[i].name != car]
        pred = core_predict.Predictor(lib.subset(train))
        entries = [
            entry_from_motion(
                caps[i].motion_id,
                Motion(caps[i].positions, caps[i].fps),
                caps[i].events,
                label=caps[i].label,
                layout=caps[i].layout.name,
            )
            for i in train
        ]
        mmap = train_map(build_training_set(entries), seed=0)
        centres = mmap.group_centres()
        per_car[car] = {m: [] for m in METHODS}
        assert list(mmap.ids) == [lib.ids[i] for i in train]
        exemplars = [pred.exemplar(k) for k in range(len(train))]
        for strat in pred.strategies:
            mw = mmap.weights(np.array([centres[strat]]))[0]
            for subj in sorted(set(lib.subjects)):
                held = [c for c in caps if c.layout.name == car and c.subject == subj and c.label == strat]
                if not held:
                    continue
                truth = [core_predict.on_normalised_time(h.positions) for h in held]
                own = next(k for k, i in enumerate(train) if lib.subjects[i] == subj)
                body = pred.exemplar(own).manikin()  # the subject's body, seen in the other cars
                results = {
                    "prediction": pred.predict(lay, strategy=strat, subject=subj, target=body),
                    "prediction_linear": pred.predict(
                        lay, strategy=strat, subject=subj, target=body, extrapolation="linear"
                    ),
                    "nearest_car": pred.predict(
                        lay, strategy=strat, subject=subj, target=body, layout_weighting="nearest"
                    ),
                }
                fps = results["prediction"].fps
                results["map_centre"] = synthesize_weighted(exemplars, mw, body, lay, fps=fps)
                for m, r in results.items():
                    got = core_predict.on_normalised_time(r.motion.positions)
                    err = float(np.mean([core_predict.joint_error(got, t) for t in truth]))
                    per_car[car][m].append(err)
                rows.append((car, strat, subj, results["prediction"].uncertainty_m))
    lines = [
        "# Leave-one-car-out prediction (benchmarks/bench_prediction.py)",
        "",
        f"Sample set: {lib.n} motions, {len(cars)} cars x {len(set(lib.labels))} strategies x "
        f"{len(set(lib.subjects))} subjects x 2 trials.  Mean joint-position error over normalised "
        "time (64 samples, 20 joints) against each held-out trial, in millimetres; one value per "
        "subject x strategy (10 per car).  All methods through the same constraint step (synthesis' "
        "Synthesizer: retarget to the subject's body and the held-out seat, event-aligned blend, "
        "contacts, link lengths, collisions with the held-out door frame and roof).",
        "",
        "| held-out car | method | median (mm) | 90th pct (mm) | beats both baselines on median |",
        "|---|---|---|---|---|",
    ]
    overall = {m: [] for m in METHODS}
    verdicts = []
    for car in cars:
        med = {m: float(np.median(per_car[car][m])) for m in METHODS}
        for m in METHODS:
            overall[m] += per_car[car][m]
            beat = ""
            if m.startswith("prediction"):
                ok = med[m] < med["nearest_car"] and med[m] < med["map_centre"]
                beat = "yes" if ok else "**no**"
                if m == "prediction":
                    verdicts.append((car, ok))
            lines.append(
                f"| {car} | {m} | {med[m] * 1000:.1f} | "
                f"{np.percentile(per_car[car][m], 90) * 1000:.1f} | {beat} |"
            )
    omed = {m: float(np.median(overall[m])) for m in METHODS}
    for m in METHODS:
        beat = ""
        if m.startswith("prediction"):
            beat = "yes" if omed[m] < omed["nearest_car"] and omed[m] < omed["map_centre"] else "**no**"
        lines.append(
            f"| all | {m} | {omed[m] * 1000:.1f} | {np.percentile(overall[m], 90) * 1000:.1f} " f"| {beat} |"
        )
    unc = {car: float(np.median([u for c, _, _, u in rows if c == car])) for car in cars}
    lines += [
        "",
        "Predicted uncertainty (median over subject x strategy, mm): "
        + ", ".join(f"{car} {unc[car] * 1000:.0f}" for car in cars),
        "",
        f"Held-out cars where the prediction beats both baselines on the median: "
        f"{sum(ok for _, ok in verdicts)} of {len(verdicts)} "
        f"({', '.join(c for c, ok in verdicts if not ok) or 'none'} not).",
        "",
        f"Run time: {time.perf_counter() - start:.1f} s (load average at the end "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    out = os.path.join(ROOT, "benchmarks", "results", "prediction.md")
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
