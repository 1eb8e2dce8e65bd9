"""`report MOTION... --out DIR`: clearance and joint-angle report of motions in their mock-up.

Per motion: clearance.csv (every mock-up part, mm, with the closest body part), angles.csv
(degrees), PNG plots over normalised time with the events, summary.json; with --model, the map
picture with the motions' points; an index.html that shows it all from disk.  MOTION as for
`render` (cli._sources).  Pure numpy for BVH files and synthesised motions; a library motion
(--blend) needs Blender.  The folder is written under a temporary name and renamed at the end.
"""

from __future__ import annotations

import argparse
import json
import os

from ..core import limits
from ..core.plot import map_raster
from ..core.review.report import DEFAULT_MARGIN, ReportError, write_report
from . import CliError, _sources, blender_session
from ._progress import ProgressLine


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _sources.add_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="report folder to write")
    parser.add_argument("--margin", type=float, default=DEFAULT_MARGIN * 1000, metavar="MM",
                        help="clearance margin in mm: frames below it are flagged "
                             f"(default {DEFAULT_MARGIN * 1000:g})")
    parser.add_argument("--title", default=None, help="report title")
    parser.add_argument("--clip", action="append", default=[], metavar="MOTION=CLIP.mp4",
                        help="show this review clip with the motion (repeatable)")
    parser.add_argument("--map-size", type=int, default=480, help="map picture size in pixels (default 480)")
    parser.add_argument("--quiet", action="store_true", help="print only the index path")


def map_figure(model_path: str, motions, size: int):
    """The map picture with the motions' points, from a model file (train --out)."""
    from ..core.map.motion_map import MotionMap

    try:
        with open(model_path, encoding="utf-8") as fh:
            mmap = MotionMap.from_dict(json.load(fh))
    except (OSError, ValueError) as exc:
        raise CliError(f"{model_path}: cannot read the map ({exc})") from None
    points = {}
    for m in motions:
        p = m.point
        if p is None:
            for key in (m.name + ".bvh", m.name):
                if key in mmap.ids:
                    p = tuple(float(v) for v in mmap.latent[mmap.index(key)])
                    m.point = p
                    break
        if p is not None:
            points[f"{m.layout.name} {m.what}"] = p
    return map_raster.render_map_figure(mmap, size, points=points)


def run(args: argparse.Namespace) -> int:
    if not 64 <= args.map_size <= 2048:
        raise CliError(f"--map-size {args.map_size}: expected 64 .. 2048")
    limits.MARGIN.check(args.margin, "--margin", scale=1000.0, unit="mm")
    clips = {}
    for item in args.clip:
        name, sep, path = item.partition("=")
        if not sep or not path:
            raise CliError(f"--clip {item!r}: expected MOTION=CLIP.mp4")
        if not os.path.isfile(path):
            raise CliError(f"{path}: no such clip")
        clips[name] = path
    _sources.refuse_outputs_in(args.out, "--out", args, list(clips.values()))
    if os.path.isfile(args.out):
        raise CliError(f"--out {args.out}: is a file, expected a folder for the report")

    def work() -> str:
        motions = _sources.resolve(args)
        image = map_figure(args.model, motions, args.map_size) if args.model else None
        title = args.title or f"Ingress review: {', '.join(sorted({m.layout.name for m in motions}))}"
        try:
            result = write_report(args.out, motions, margin=args.margin / 1000.0, title=title, map_rgba=image,
                                  clips=clips, progress=ProgressLine("report", quiet=args.quiet))
        except ReportError as exc:
            raise CliError(str(exc)) from None
        if not args.quiet:
            for rec in result["motions"]:
                mc = rec["min_clearance"]
                print(f"{rec['motion']}: min clearance {mc['mm']:.1f} mm "
                      f"({mc['body_part']} / {mc['mock_up_part']}, "
                      f"frame {mc['frame']}), {rec['frames_below_margin']} frames below {args.margin:g} mm, "
                      f"peak trunk flexion {rec['peak_trunk_flexion']['deg']} deg")
        return result["index"]

    if _sources.needs_blender(args):
        with blender_session():
            index = work()
    else:
        index = work()
    print(index)
    return 0
