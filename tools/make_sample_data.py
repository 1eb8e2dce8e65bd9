#!/usr/bin/env python3
"""Regenerate sample_data/ (synthetic ingress captures) deterministically.

    python tools/make_sample_data.py                 # writes sample_data/ in the repository
    python tools/make_sample_data.py --out DIR       # somewhere else (the determinism test does this)
    python tools/make_sample_data.py --only car1_small_wagon_A_head_first_F05_t0   # some clips
    python tools/make_sample_data.py --strict        # fail (exit 1) if any clip fails a check

Every clip is drawn with generate_checked: a trial whose motion fails one of the physical checks
(tools/ingress_gen/checks.py, on top of ingress_addon.core.review.checks) is drawn again with the next
seed (at most MAX_ATTEMPTS draws); the draw
used is recorded in the sidecar (plan.attempt) and in index.json.
Needs only numpy and scipy.  Same code + same numpy/scipy -> byte-identical files (also with
--jobs > 1: each clip is computed on its own).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from multiprocessing import Pool
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from ingress_gen import GENERATOR, STRATEGIES, SUBJECTS, generate_checked  # noqa: E402

from ingress_addon.core.car.layout import PRESETS  # noqa: E402

TRIALS = 2


def clip_name(layout: str, strategy: str, subject: str, trial: int) -> str:
    return f"{layout}_{strategy}_{subject}_t{trial}"


def all_clips() -> list[tuple[str, str, str, int]]:
    return [
        (lay, strat, sid, tr)
        for lay in PRESETS
        for strat in STRATEGIES
        for sid in SUBJECTS
        for tr in range(TRIALS)
    ]


def dumps(obj) -> str:
    return json.dumps(obj, indent=1, sort_keys=False) + "\n"


def make_clip(args: tuple[str, str, str, int]) -> tuple[str, str, str, int, object, list[str]]:
    lay, strat, sid, tr = args
    clip, fails = generate_checked(PRESETS[lay], strat, sid, tr)
    return lay, strat, sid, tr, clip, fails


def write_clip(out: Path, lay: str, strat: str, sid: str, tr: int, clip) -> dict:
    name = clip_name(lay, strat, sid, tr)
    clips = out / "clips"
    clips.mkdir(parents=True, exist_ok=True)
    (clips / f"{name}.bvh").write_text(clip.bvh, newline="\n")
    (clips / f"{name}.json").write_text(dumps(clip.truth), newline="\n")
    return {
        "name": name,
        "bvh": f"clips/{name}.bvh",
        "json": f"clips/{name}.json",
        "layout": lay,
        "strategy": strat,
        "subject": sid,
        "trial": tr,
        "frames": clip.truth["frames"],
        "duration_s": clip.truth["duration_s"],
        "first_foot": clip.truth["first_foot"],
        "first_hip": clip.truth["first_hip"],
        "attempt": clip.truth["plan"]["attempt"],
        "kind": clip.truth["kind"],
        "failed_checks": clip.truth["failed_checks"],
        "style": clip.truth["style"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "sample_data")
    ap.add_argument("--only", nargs="*", help="clip names to (re)generate; the index is not rewritten")
    ap.add_argument("--strict", action="store_true",
                    help="exit with status 1 (and write no index) if any clip fails a physical check")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--lenient", action="store_true", help="(default) keep going; kept for compatibility")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    todo = all_clips()
    if args.only:
        want = set(args.only)
        todo = [c for c in todo if clip_name(*c) in want]
    if args.jobs > 1 and len(todo) > 1:
        with Pool(min(args.jobs, len(todo))) as pool:
            made = pool.map(make_clip, todo, chunksize=1)
    else:
        made = [make_clip(c) for c in todo]
    entries, failed = [], []
    for lay, strat, sid, tr, clip, fails in made:
        if fails:
            failed.append(f"{clip_name(lay, strat, sid, tr)}: {', '.join(fails)}")
            if args.strict:
                continue
        entries.append(write_clip(out, lay, strat, sid, tr, clip))
    for f in failed:
        print(f"FAILED CHECKS {f}", file=sys.stderr)
    if failed and args.strict:
        print(f"{len(failed)} clip(s) fail a physical check; index not written", file=sys.stderr)
        return 1
    if not args.only:
        (out / "layouts.json").write_text(dumps({k: v.to_dict() for k, v in PRESETS.items()}), newline="\n")
        index = {
            "synthetic": True,
            "generator": GENERATOR,
            "fps": 60,
            "unit": "cm",
            "up_axis": "Y",
            "trials_per_condition": TRIALS,
            "subjects": {k: s.to_dict() for k, s in SUBJECTS.items()},
            "strategies": list(STRATEGIES),
            "layouts": list(PRESETS),
            "clips": entries,
        }
        (out / "index.json").write_text(dumps(index), newline="\n")
    print(f"wrote {len(entries)} clips to {out} in {time.time() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
