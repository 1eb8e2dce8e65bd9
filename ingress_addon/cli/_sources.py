"""Motions to review, as `render` and `report` name them on the command line.

A MOTION is one of
* a BVH file: a captured motion (its JSON sidecar gives layout, strategy and subject; --layout is
  the car for files without one), events detected as on import;
* ``group:NAME`` or ``point:X,Y`` with ``--model MODEL.json``: a motion synthesised at that group's
  centre or map point (core.synthesis.synthesizer) for a manikin of ``--stature`` (default: 50th-percentile
  man), once per ``--layout`` given (default: the layout most training motions come from);
* otherwise the name of a motion in the library of ``--blend FILE.blend`` (or of the file Blender
  was started with): needs Blender.
"""

from __future__ import annotations

import argparse
import os

from ..core import limits
from ..core.car import layout as core_layout
from ..core.io.capture import CaptureError, load_capture
from ..core.review.clip import ReviewMotion
from . import CliError, require_blender, warn


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("motions", nargs="+", metavar="MOTION",
                        help="a BVH file, group:NAME or point:X,Y (with --model), or a library motion's name "
                             "(with --blend)")
    parser.add_argument("--layout", action="append", default=None, choices=tuple(core_layout.PRESETS),
                        help="car layout: for BVH files without a sidecar layout; for synthesised "
                             "motions one motion per --layout (repeat it to compare designs)")
    parser.add_argument("--model", default=None, metavar="MODEL.json",
                        help="trained map with its motions (train --out) for group:/point: motions")
    parser.add_argument("--stature", type=float, default=None, metavar="M",
                        help="manikin standing height for synthesised motions (default 50th-percentile man)")
    parser.add_argument("--blend", default=None, metavar="FILE.blend",
                        help="a .blend whose motion library holds the named motions")
    parser.add_argument("--unit", default=None, help="length unit of the BVH files (detected when omitted)")


def input_files(args: argparse.Namespace) -> list[str]:
    """The files the command line reads (BVH motions, the model, the .blend): outputs must not be them."""
    files = [m for m in args.motions if not _is_synth(m) and _is_file(m)]
    return files + [p for p in (args.model, args.blend) if p]


def refuse_outputs_in(folder: str, option: str, args: argparse.Namespace, extra: list[str] = ()) -> None:
    """A folder output replaces the folder: refuse one that is, or holds, an input (or its sidecar)."""
    from ..core.atomic import bvh_sidecar

    root = os.path.abspath(folder)
    for path in input_files(args) + list(extra):
        for p in (path, bvh_sidecar(path)) if path.lower().endswith(".bvh") else (path,):
            full = os.path.abspath(p)
            if os.path.exists(full) and (full == root or full.startswith(root + os.sep)):
                raise CliError(f"{option} {folder}: holds the input {p}, which the new output would "
                               "remove; choose another folder")


def _is_synth(spec: str) -> bool:
    return spec.startswith(("group:", "point:"))


def _is_file(spec: str) -> bool:
    return spec.lower().endswith(".bvh") or os.path.sep in spec or os.path.exists(spec)


def needs_blender(args: argparse.Namespace) -> bool:
    return args.blend is not None or any(not _is_synth(m) and not _is_file(m) for m in args.motions)


def _captured(path: str, args: argparse.Namespace) -> ReviewMotion:
    layout = core_layout.preset(args.layout[0]) if args.layout else None
    try:
        capture = load_capture(path, layout=layout, unit=args.unit)
    except CaptureError as exc:
        text = str(exc)
        stem = os.path.splitext(os.path.basename(path))[0]
        named = text.startswith((os.path.basename(path), path, stem + "."))  # the file or its sidecar
        raise CliError(text if named else f"{path}: {text}") from None
    motion = ReviewMotion.from_capture(capture)
    problems = list(capture.events.problems) if capture.events is not None else []
    if problems:
        motion.what += " (events: " + "; ".join(str(p) for p in problems)[:60] + ")"
    return motion


def _synthesised(spec: str, args: argparse.Namespace, cache: dict) -> list[ReviewMotion]:
    if not args.model:
        raise CliError(f"{spec}: a group: or point: motion needs --model MODEL.json")
    try:
        from ..core.synthesis import synthesizer as synthesis
    except ImportError:
        raise CliError(f"{spec}: synthesised motions need core.synthesis, which this build does not have "
                       "yet") from None
    if "model" not in cache:
        cache["model"] = synthesis.load_model(args.model)
    model = cache["model"]
    kind, _, value = spec.partition(":")
    if kind == "group":
        centres = model.map.group_centres()
        if value not in centres:
            groups = ", ".join(centres) or "none"
            raise CliError(f"{args.model}: no group {value!r} on the map (groups: {groups})")
        point, what = centres[value], f"synth. {value}"
    else:
        try:
            point = tuple(float(v) for v in value.split(","))
        except ValueError:
            point = ()
        lim = limits.MAP_COORDINATE
        if len(point) != 2 or not all(lim.contains(v) for v in point):
            raise CliError(f"{spec}: a map point is point:X,Y with two map coordinates of {lim.describe()}")
        what = f"synth. ({point[0]:.2f}, {point[1]:.2f})"
    layouts = [core_layout.preset(n) for n in args.layout] if args.layout else [model.default_layout()]
    out = []
    for layout in layouts:
        result = synthesis.synthesize_at(model, point, args.stature, layout)
        m = result.motion
        stature = float(synthesis.as_target(args.stature).stature)
        name = f"{layout.name}_{what.replace(' ', '_').replace('(', '').replace(')', '').replace(',', '_')}"
        out.append(ReviewMotion(positions=m.positions, joints=tuple(m.joints), fps=float(m.fps),
                                stature=stature, layout=layout, events=dict(result.event_frames), what=what,
                                name=name,
                                label=value if kind == "group" else "", point=tuple(map(float, point))))
        for w in result.warnings:
            warn(getattr(args, "command", None), f"{spec}: {w}")
    return out


def _library(names: list[str], args: argparse.Namespace) -> dict[str, ReviewMotion]:
    require_blender("a library motion")
    import bpy

    from ..blender import ops_review

    if args.blend:
        if not os.path.isfile(args.blend):
            raise CliError(f"{args.blend}: no such .blend file")
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend), load_ui=False)
    elif not bpy.data.filepath:
        raise CliError(f"{names[0]}: not a BVH file, and no .blend to find it in (give --blend FILE.blend)")
    source = args.blend or bpy.data.filepath
    out = {}
    for name in names:
        action = bpy.data.actions.get(name)
        if action is None or not getattr(action, "ingress", None) or not action.ingress.is_motion:
            known = [a.name for a in bpy.data.actions if getattr(a, "ingress", None) and a.ingress.is_motion]
            raise CliError(f"{source}: no library motion {name!r}"
                           + (f" (motions: {', '.join(known[:6])}{', ...' if len(known) > 6 else ''})"
                              if known else " (its library is empty)"))
        out[name] = ops_review.review_motion(action)
    return out


def resolve(args: argparse.Namespace) -> list[ReviewMotion]:
    """The ReviewMotions the command line names, in its order (synthesised ones once per layout)."""
    if args.stature is not None:
        limits.STATURE.check(args.stature, "--stature")
    library_names = [m for m in args.motions if not _is_synth(m) and not _is_file(m)]
    library = _library(library_names, args) if library_names or args.blend else {}
    cache: dict = {}
    out: list[ReviewMotion] = []
    for spec in args.motions:
        if _is_synth(spec):
            out.extend(_synthesised(spec, args, cache))
        elif spec in library:
            out.append(library[spec])
        else:
            if not os.path.isfile(spec):
                raise CliError(f"{spec}: no such file")
            out.append(_captured(spec, args))
    return out
