"""`train FILES_OR_DIR... --out MODEL.json [--png MAP.png]`: train a motion map from captured motions.

Pure Python (no Blender): every file is read, mapped, converted to metres / Z up and given its
events exactly as the importer does (core.io.capture.load_capture); the 144-D features go through
core.map.motion_map (validation, scaling, GPLVM) and the map is written as the same JSON record the
.blend keeps (``MotionMap.to_dict``), plus an optional PNG of the map with a legend.

Events (``--events``): ``detect`` (default) uses the automatic detection, as the Blender library
does on import; ``sidecar`` uses the ``events`` of each file's JSON sidecar (hand-marked or ground
truth); ``auto`` takes the sidecar's when it has all eight, else the detected ones.  Motions whose
detection reports a problem, or that lack an event, are left out with a warning naming them.

Seed (``--seed``, ``--restarts``): the map is fitted from the PCA start and from RESTARTS-1 starts
perturbed with the seed; the best log posterior wins, so the same seed and files give the same map.
The map's warnings (motions left out, identical motions, data on a line, a fit that did not
converge) are printed on stderr as ``ingress_addon train: warning: ...``.

Errors (a file that cannot be read, NaN features, fewer than 3 usable motions, all motions
identical, an output folder that does not exist) give one line on stderr naming the file and the
problem and exit status 1;
outputs are written to temporary files and renamed into place only when everything succeeded
(core.atomic.write_all), so nothing half-written is left and an existing model is not touched on
failure; an output that is one of the input files or an input's sidecar is refused.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import time
from dataclasses import dataclass, field

from ..core import limits
from ..core.atomic import probe_writable, refuse_clobber, write_all
from ..core.body.skeleton import EVENTS
from ..core.car import layout as core_layout
from ..core.io.capture import CaptureError, list_motion_files, load_capture
from ..core.map.motion_map import (
    DEFAULT_MAX_ITERS,
    DEFAULT_RESTARTS,
    MotionEntry,
    MotionMap,
    build_training_set,
    entry_from_motion,
)
from ..core.map.motion_map import train_map as core_train_map
from ..core.plot import map_raster
from . import CliError, warn

EVENT_SOURCES = ("detect", "sidecar", "auto")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILES_OR_DIR",
                        help="BVH or C3D files, or folders of them")
    parser.add_argument("--out", required=True, metavar="MODEL.json", help="where to write the trained map")
    parser.add_argument("--png", default=None, metavar="MAP.png", help="also write a picture of the map")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the perturbed restarts (default 0); the same seed and files give "
                             "the same map; with --restarts 1 it changes nothing")
    parser.add_argument("--restarts", type=int, default=DEFAULT_RESTARTS,
                        help=f"fit from the PCA start plus RESTARTS-1 seeded perturbations of it and keep "
                             f"the best fit (default {DEFAULT_RESTARTS})")
    parser.add_argument("--max-iters", type=int, default=DEFAULT_MAX_ITERS,
                        help=f"cap on optimiser iterations (default {DEFAULT_MAX_ITERS})")
    parser.add_argument("--layout", default=None, choices=tuple(core_layout.PRESETS),
                        help="car layout of files whose sidecar names none "
                             f"(default {next(iter(core_layout.PRESETS))})")
    parser.add_argument("--events", default="detect", choices=EVENT_SOURCES,
                        help="where the 8 keyframe events come from (default: detect)")
    parser.add_argument("--unit", default=None, help="length unit of the files; detected when omitted")
    parser.add_argument("--up", default=None, type=str.upper, choices=("Y", "Z"),
                        help="up axis of the files; detected when omitted")
    parser.add_argument("--size", type=int, default=400, help="PNG map size in pixels (default 400)")
    parser.add_argument("--colour-by", default="label", choices=("label", "layout"),
                        help="PNG dot colours: strategy label (default) or layout")
    parser.add_argument("--quiet", action="store_true", help="print nothing but warnings and errors")
    parser.add_argument("--marker-map", default=None, metavar="ROLE=LABEL,...",
                        help="marker map for C3D trials whose marker set is not recognised")


@dataclass
class TrainResult:
    motion_map: MotionMap
    warnings: list[str] = field(default_factory=list)
    read_seconds: float = 0.0
    """Reading the files, detecting events, computing features."""
    train_seconds: float = 0.0
    exemplars: dict = field(default_factory=dict)
    """{motion id: synthesis Exemplar} (None where a motion cannot be synthesised from)."""


def _stamp(events: dict) -> str:
    text = json.dumps({e: events.get(e) for e in EVENTS}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _motion_ids(files: list[str]) -> list[str]:
    """File names as ids; the path as given where two files share a name."""
    names = [os.path.basename(f) for f in files]
    return [n if names.count(n) == 1 else f for n, f in zip(names, files)]


def load_entries(files: list[str], *, layout: core_layout.Layout | None = None, events: str = "detect",
                 unit: str | None = None, up: str | None = None,
                 exemplars: dict | None = None, marker_map: str | None = None) -> list[MotionEntry]:
    """One training candidate per file; CaptureError / MapInputError name the file.

    ``exemplars``: a dict to fill with {motion id: synthesis Exemplar} of the motions that could be
    used (what the model file embeds so that ``synthesize`` works from it)."""
    if events not in EVENT_SOURCES:
        raise CliError(f"--events must be one of {', '.join(EVENT_SOURCES)}, got {events!r}")
    entries = []
    for path, motion_id in zip(files, _motion_ids(files)):
        capture = load_capture(path, layout=layout, unit=unit, up=up, detect=events != "sidecar",
                               marker_map=marker_map)
        side = (capture.sidecar or {}).get("events") or {}
        side_complete = all(side.get(e) is not None for e in EVENTS)
        problems: list[str] = []
        if events == "sidecar" or (events == "auto" and side_complete):
            frames = {e: side.get(e) for e in EVENTS}
            if not side:
                problems.append("its sidecar gives no events")
        else:
            frames = dict(capture.events.frames)
            problems.extend(str(p) for p in capture.events.problems)
        entries.append(entry_from_motion(motion_id, capture.motion, frames, label=capture.strategy,
                                         layout=capture.layout.name, stamp=_stamp(frames),
                                         problems=problems, source=os.path.abspath(path),
                                         car_layout=capture.layout))
        if exemplars is not None and not problems and entries[-1].feature is not None:
            exemplars[motion_id] = synthesis_exemplar(capture, motion_id, frames)
    return entries


def synthesis_exemplar(capture, motion_id: str, frames: dict):
    """The capture as a synthesis exemplar, or None when it lacks a canonical joint (arms, crown)."""
    from ..core.synthesis.synthesizer import SynthesisError, exemplar_from_motion

    stature = ((capture.sidecar or {}).get("subject") or {})
    stature = stature.get("stature") if isinstance(stature, dict) else None
    try:
        return exemplar_from_motion(capture.motion, frames, capture.layout, motion_id=motion_id,
                                    label=capture.strategy, subject=capture.subject, stature=stature)
    except SynthesisError:
        return None


def train_files(files: list[str], *, seed: int = 0, max_iters: int = DEFAULT_MAX_ITERS,
                layout: core_layout.Layout | None = None, events: str = "detect", unit: str | None = None,
                up: str | None = None, callback=None, restarts: int = DEFAULT_RESTARTS,
                marker_map: str | None = None) -> TrainResult:
    """Read the files and train a map (the API behind the command); ``warnings`` are the map's:
    motions left out, identical motions, and the fit's (degenerate data, not converged)."""
    start = time.perf_counter()
    exemplars: dict = {}
    ts = build_training_set(load_entries(files, layout=layout, events=events, unit=unit, up=up,
                                         exemplars=exemplars, marker_map=marker_map))
    read = time.perf_counter()
    mmap = core_train_map(ts, seed=seed, max_iters=max_iters, callback=callback, restarts=restarts)
    return TrainResult(mmap, list(mmap.warnings), read - start, time.perf_counter() - read,
                       exemplars=exemplars)


def _check_output(path: str, what: str) -> str:
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise CliError(f"{path}: the folder for the {what} does not exist")
    if os.path.isdir(path):
        raise CliError(f"{path}: is a folder, expected a file name for the {what}")
    probe_writable(path)
    return os.path.abspath(path)


def model_record(mmap: MotionMap, exemplars: dict | None = None) -> dict:
    """The model file's record: the map, plus its motions for synthesis when all of them have one."""
    record = mmap.to_dict()
    if exemplars and all(exemplars.get(i) is not None for i in mmap.ids):
        from ..core.synthesis.synthesizer import SynthesisModel

        record = SynthesisModel(mmap, [exemplars[i] for i in mmap.ids]).to_dict()
    return record


def write_outputs(mmap: MotionMap, out: str, png: str | None = None, *, size: int = 400,
                  colour_by: str = "label", exemplars: dict | None = None) -> None:
    """Write the model JSON (and PNG) as one atomic group (core.atomic.write_all: all or nothing)."""
    targets = [(out, json.dumps(model_record(mmap, exemplars), indent=1).encode("utf-8") + b"\n")]
    if png:
        # the figure a person reads: axes with ticks, title, legend with counts and the group centres
        centres = None
        if colour_by == "label":
            centres = {f"centre of {k}": v for k, v in mmap.group_centres().items()}
        image = map_raster.render_map_figure(mmap, size, colour_by=colour_by, points=centres)
        targets.append((png, map_raster.encode_png(image)))
    write_all(targets)


def run(args: argparse.Namespace) -> int:
    out = _check_output(args.out, "model")
    png = _check_output(args.png, "map picture") if args.png else None
    if png is not None and png == out:
        raise CliError(f"{args.png}: --png and --out name the same file")
    limits.SEED.check(args.seed, "--seed")
    if args.size < 32 or args.size > 4096:
        raise CliError(f"--size {args.size}: expected 32..4096 pixels")
    if args.max_iters < 1:
        raise CliError(f"--max-iters {args.max_iters}: expected at least 1")
    if args.restarts < 1:
        raise CliError(f"--restarts {args.restarts}: expected at least 1")
    layout = core_layout.preset(args.layout) if args.layout else None
    try:
        files = list_motion_files(args.files)
    except CaptureError as exc:
        raise CliError(str(exc)) from None
    outputs = {f"--out {args.out}": out}
    if png:
        outputs[f"--png {args.png}"] = png
    refuse_clobber(outputs, files)
    result = train_files(files, seed=args.seed, max_iters=args.max_iters, layout=layout, events=args.events,
                         unit=args.unit, up=args.up, restarts=args.restarts,
                         marker_map=getattr(args, "marker_map", None))
    for w in result.warnings:
        warn("train", w)
    mmap = result.motion_map
    write_outputs(mmap, out, png, size=args.size, colour_by=args.colour_by, exemplars=result.exemplars)
    if not args.quiet:
        info = mmap.info
        acc = mmap.loo_strategy_accuracy()
        groups = ", ".join(f"{k} {mmap.labels.count(k)}" for k in mmap.group_labels()) or "no labels"
        print(f"trained a map of {mmap.n} motions ({groups}) in {result.train_seconds:.2f} s "
              f"(files read in {result.read_seconds:.2f} s): best of {info.get('restarts', 1)} start(s), "
              f"{info.get('iterations')} iterations, "
              f"{'converged' if info.get('converged') else 'not converged (see the warning)'}")
        if acc is not None:
            print(f"leave-one-out 1-NN strategy accuracy on the map: {acc * 100:.1f}%")
        print(f"model: {args.out}" + (f"\nmap picture: {args.png}" if png else ""))
    return 0
