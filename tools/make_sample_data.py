#!/usr/bin/env python3
"""Regenerate sample_data/ (synthetic ingress captures) deterministically.

    python tools/make_sample_data.py                 # writes sample_data/ in the repository
    python tools/make_sample_data.py --out DIR       # somewhere else (the determinism test does this)
    python tools/make_sample_data.py --only car1_small_wagon_A_head_first_F05_t0   # some clips

Needs only numpy and scipy.  Same code + same numpy/scipy -> byte-identical files.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ingress_addon.core.ingress_gen import GENERATOR, STRATEGIES, SUBJECTS, generate_clip  # noqa: E402
from ingress_addon.core.layout import PRESETS  # noqa: E402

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


def write_clip(out: Path, lay: str, strat: str, sid: str, tr: int, strict: bool = True) -> dict:
    clip = generate_clip(PRESETS[lay], strat, sid, tr, strict=strict)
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
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "sample_data")
    ap.add_argument("--only", nargs="*", help="clip names to (re)generate; the index is not rewritten")
    ap.add_argument("--strict", action="store_true",
                    help="stop when the generator cannot keep a clip's head margin under the roof rail")
    ap.add_argument("--lenient", action="store_true", help="(default) keep going; kept for compatibility")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    todo = all_clips()
    if args.only:
        want = set(args.only)
        todo = [c for c in todo if clip_name(*c) in want]
    entries = [write_clip(out, *c, strict=args.strict) for c in todo]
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
