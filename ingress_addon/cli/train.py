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
import json
import os

from ..core import limits
from ..core.atomic import probe_writable, refuse_clobber, write_all
from ..core.car import layout as core_layout
from ..core.io.capture import CaptureError, list_motion_files
from ..core.map.motion_map import DEFAULT_MAX_ITERS, DEFAULT_RESTARTS, MotionMap
from ..core.map.training import EVENT_SOURCES, model_record, train_files
from ..core.plot import map_raster
from . import CliError, warn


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


def _check_output(path: str, what: str) -> str:
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise CliError(f"{path}: the folder for the {what} does not exist")
    if os.path.isdir(path):
        raise CliError(f"{path}: is a folder, expected a file name for the {what}")
    probe_writable(path)
    return os.path.abspath(path)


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
