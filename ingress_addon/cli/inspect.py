"""`inspect FILE... [--json] [--unit U] [--up Y|Z]`: what the importer would make of motion files.

Per file: skeleton mapping, unit, up axis, frame rate, frame count, layout and detected events
(with their confidence and any problem).  Pure Python: no Blender needed.  Folders are expanded to
their .bvh files.  A bad file is reported on stderr ("<file>: <problem>") and the others are still
shown; the exit status is 1 if any file could not be read.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from ..core.body.skeleton import EVENT_LABELS, EVENTS, JOINTS
from ..core.car import layout as core_layout
from ..core.io.capture import Capture, CaptureError, list_motion_files, load_capture
from ..core.io.units import UNITS
from . import error_line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="BVH or C3D files, or folders of them")
    parser.add_argument("--json", action="store_true", help="print one JSON document for all files")
    parser.add_argument("--unit", default=None, help=f"length unit of the files ({', '.join(UNITS)}, or "
                                                      "metres per unit); detected when omitted")
    parser.add_argument("--up", default=None, type=str.upper, choices=("Y", "Z"),
                        help="up axis of the files; detected when omitted")
    parser.add_argument("--layout", default=None, choices=tuple(core_layout.PRESETS),
                        help="car layout for the events when a file has no sidecar "
                             f"(default {next(iter(core_layout.PRESETS))})")
    parser.add_argument("--offset", default=None, metavar="X,Y,Z[,YAW]",
                        help="rigid placement correction in metres (and degrees about Z)")
    parser.add_argument("--map", dest="overrides", default=None, metavar="JOINT=NAME,...",
                        help="joint mapping overrides, e.g. 'chest=Spine2,neck=Neck'")
    parser.add_argument("--marker-map", default=None, metavar="ROLE=LABEL,...",
                        help="C3D marker map for sets that are not recognised, "
                             "e.g. 'asis_l=LASIS,knee_l=LKNE+LKNM'")


def describe(capture: Capture) -> dict:
    """A JSON-ready summary of one capture (the --json record)."""
    conv = capture.conversion
    ev = capture.events
    return {
        "file": capture.path,
        "frames": capture.clip.frames,
        "fps": capture.clip.fps,
        "frame_time": capture.clip.frame_time,
        "duration": capture.clip.frames / capture.clip.fps,
        "joints": len(capture.clip.joints),
        "mapping": {"scheme": capture.mapping.scheme, "joints": dict(capture.mapping.joints),
                    "missing_optional": list(capture.mapping.missing_optional)},
        "unit": {"name": conv.unit, "metres_per_unit": conv.scale, "detected": conv.unit_detected},
        "up": {"axis": conv.up, "detected": conv.up_detected},
        "standing_height": round(conv.stature, 4),
        "placement": {"facing_turns": conv.facing_turns, "ground_shift": round(conv.ground_shift, 5),
                      "offset": [conv.offset.x, conv.offset.y, conv.offset.z, conv.offset.yaw]},
        "layout": {"name": capture.layout.name, "source": capture.layout_source},
        "strategy": capture.strategy,
        "subject": capture.subject,
        "events": ev.to_dict() if ev is not None else None,
        "warnings": list(capture.warnings),
        "c3d": capture.source_info,
    }


def _text(capture: Capture) -> str:
    d = describe(capture)
    conv = capture.conversion
    m = capture.mapping
    lines = [capture.path]
    mapped = " ".join(f"{j}={m.joints[j]}" for j in JOINTS if j in m.joints)
    lines.append(f"  skeleton  {len(capture.clip.joints)} joints, {m.scheme} names: {mapped}")
    if m.missing_optional:
        lines.append(f"            not mapped (optional): {', '.join(m.missing_optional)}")
    how = "detected" if conv.unit_detected else "given"
    info = capture.source_info
    if info and "reader" in info:  # a C3D trial: its own unit and lab axes, not the intermediate BVH's
        lines.append(f"  unit      {info['reader']['units']} (POINT:UNITS or given); "
                     f"standing height {conv.stature:.2f} m")
        how = "given" if info.get("lab_up_given") else "detected from the pelvis-neck direction"
        lines.append(f"  up axis   {info['lab_up']} (the lab's, {how})")
    else:
        lines.append(f"  unit      {conv.unit} ({conv.scale:.6g} m per unit, {how}); "
                     f"standing height {conv.stature:.2f} m")
        lines.append(f"  up axis   {conv.up} ({'detected' if conv.up_detected else 'given'})")
    lines.append(f"  frames    {capture.clip.frames} at {capture.clip.fps:g} fps ({d['duration']:.2f} s)")
    lines.append(f"  layout    {capture.layout.name} ({capture.layout_source})"
                 + (f"; strategy {capture.strategy}" if capture.strategy else "")
                 + (f"; subject {capture.subject}" if capture.subject else ""))
    ev = capture.events
    if ev is not None:
        lines.append("  events")
        for k, e in enumerate(EVENTS, 1):
            frame = ev.frames.get(e)
            where = "missing" if frame is None else f"frame {frame:5d}  {frame / capture.clip.fps:6.2f} s"
            lines.append(f"    E{k} {EVENT_LABELS[e][2:]:<30} {where:<22} confidence {ev.confidence[e]:.2f}")
        for p in ev.problems:
            lines.append(f"  PROBLEM   {p}")
    if info and "reader" in info:
        r = info["reader"]
        lines.append(f"  C3D       {info['marker_set']} markers ({r['points']} points, {r['storage']} "
                     f"{r['processor']}, {r['units']}, lab up {info['lab_up']}); skeleton fit "
                     f"{info['fit_mm']['median']:.1f} mm median")
        for joint, how in info["methods"].items():
            lines.append(f"    {joint:<9} {how}")
    for w in capture.warnings:
        lines.append(f"  warning   {w}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    layout = core_layout.preset(args.layout) if args.layout else None
    status = 0
    records = []
    try:
        files = list_motion_files(args.files)
    except CaptureError as exc:
        print(error_line("inspect", str(exc)), file=sys.stderr)
        return 1
    for path in files:
        try:
            capture = load_capture(path, layout=layout, unit=args.unit, up=args.up, offset=args.offset,
                                   overrides=args.overrides, marker_map=args.marker_map)
        except (CaptureError, ValueError, OSError) as exc:
            text = str(exc)
            name = os.path.basename(path)
            named = text.startswith((name, os.path.splitext(name)[0] + "."))  # the file or its sidecar
            text = text if named else f"{name}: {text}"
            print(error_line("inspect", text), file=sys.stderr)
            status = 1
            continue
        if args.json:
            records.append(describe(capture))
        else:
            print(_text(capture))
            print()
    if args.json:
        json.dump({"files": records}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    return status
