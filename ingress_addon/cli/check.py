"""`check FILE_OR_DIR... [--json] [--layout PRESET]`: physical checks of motions in their mock-up.

Each BVH file is read as the importer reads it (core.io.capture: mapping, units, sidecar layout, event
detection) and checked with core.review.checks: body volumes against every solid mock-up part (seat cushion,
backrest, car floor, sill, door frame, roof, ground; 5 mm tolerance), headroom under the roof, rigid
links, smoothness, planted feet that do not slide, seated at the end.  The stature for the body
volumes is the sidecar's subject stature, else the skeleton's standing height.
Exit status 0 when every file passes, 1 when a file fails a check or cannot be read.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from ..core.car import layout as core_layout
from ..core.io.capture import CaptureError, list_motion_files, load_capture
from ..core.review import checks
from . import error_line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="BVH files or folders of BVH files")
    parser.add_argument("--json", action="store_true", help="print one JSON document for all files")
    parser.add_argument("--layout", default=None, choices=tuple(core_layout.PRESETS),
                        help="car layout for files without a sidecar")


def check_file(path: str, layout: core_layout.Layout | None = None) -> dict:
    """The check results of one motion file (raises CaptureError naming the file)."""
    capture = load_capture(path, layout=layout)
    subject = (capture.sidecar or {}).get("subject")
    stature = subject.get("stature") if isinstance(subject, dict) else None
    stature = float(stature) if isinstance(stature, (int, float)) else float(capture.conversion.stature)
    ev = capture.events
    res = checks.check_motion(capture.motion.positions, stature, capture.layout, capture.motion.fps,
                              None if ev is None else ev.frames, None if ev is None else ev.first_foot)
    return {"file": path, "layout": capture.layout.name, "stature": stature, "ok": all(r["ok"] for r in
                                                                                        res.values()),
            "failures": checks.failures(res), "results": res}


def _line(rec: dict) -> str:
    r = rec["results"]
    parts = [f"{os.path.basename(rec['file'])}: {'ok' if rec['ok'] else 'FAIL'}",
             f"deepest {r['body']['volume']}->{r['body']['part']} {r['body']['min_m'] * 1000:+.1f} mm",
             f"headroom {r['headroom']['min_m'] * 1000:+.1f} mm "
             f"(seated {r['headroom']['seated_m'] * 1000:+.1f})",
             f"accel {r['smooth']['max_accel']:.0f} m/s^2"]
    text = ", ".join(parts)
    for f in rec["failures"]:
        text += f"\n  {f}"
    return text


def run(args: argparse.Namespace) -> int:
    layout = core_layout.preset(args.layout) if args.layout else None
    try:
        files = list_motion_files(args.files)
    except CaptureError as exc:
        print(error_line("check", str(exc)), file=sys.stderr)
        return 1
    status, records = 0, []
    for path in files:
        try:
            rec = check_file(path, layout)
        except (CaptureError, ValueError, OSError) as exc:
            text, name = str(exc), os.path.basename(path)
            named = text.startswith((name, os.path.splitext(name)[0] + "."))  # the file or its sidecar
            print(error_line("check", text if named else f"{name}: {text}"), file=sys.stderr)
            status = 1
            continue
        status = status or (0 if rec["ok"] else 1)
        records.append(rec)
        if not args.json:
            print(_line(rec))
    if args.json:
        json.dump({"files": records}, sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    else:
        bad = sum(not r["ok"] for r in records)
        print(f"{len(records)} file(s) checked, {bad} failed")
    return status
