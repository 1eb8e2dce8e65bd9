"""`render MOTION [MOTION] --out CLIP.mp4`: a review clip of a motion in the car mock-up.

One MOTION gives a clip of it; two or more give a side-by-side clip, the motions in sync on
normalised time (two designs, or two map points).  MOTION: a BVH file, group:NAME / point:X,Y
with --model, or a library motion of --blend (see cli._sources).  The clip: H.264 MP4 through
Blender's FFmpeg; the simple-volume body (the one clearance is measured on) in the mock-up; a
camera framing the door opening and the whole body; a note line on every frame with the layout,
the strategy / map point, the frame and the event just passed.  Workbench by default.
Needs Blender (the bpy module, or `blender -b --python tools/blender_batch.py -- render ...`).
"""

from __future__ import annotations

import argparse
import os
import re
import time

from ..core import limits
from ..core.atomic import refuse_clobber
from ..core.review.clip import VIEWS
from . import CliError, _sources, blender_session
from ._progress import ProgressLine, quiet_stdout

NEEDS_BLENDER = True


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _sources.add_arguments(parser)
    parser.add_argument("--out", required=True, metavar="CLIP.mp4", help="the clip to write (.mp4)")
    parser.add_argument("--resolution", default="640x360", metavar="WxH", help="frame size (default 640x360)")
    parser.add_argument("--fps", type=float, default=30.0, help="clip frame rate (default 30)")
    parser.add_argument("--frames", default=None, metavar="START:END",
                        help="the motion's frames to show, 0-based inclusive (default: all)")
    parser.add_argument("--engine", default="WORKBENCH", type=str.upper,
                        choices=("WORKBENCH", "EEVEE", "CYCLES"),
                        help="render engine (default WORKBENCH: fast on the CPU)")
    parser.add_argument("--camera", default="door", choices=tuple(VIEWS),
                        help="camera view: door (three-quarter, default), side, front or top")
    parser.add_argument("--lens", type=float, default=24.0, help="focal length in mm (default 24)")
    parser.add_argument("--samples", type=int, default=16, help="EEVEE / Cycles samples (default 16)")
    parser.add_argument("--body", default="manikin", choices=("manikin", "volumes"),
                        help="who plays the motion: the manikin (default) or the simple volumes clearance "
                             "is measured on")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def parse_resolution(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise CliError(f"--resolution {text!r}: expected WIDTHxHEIGHT, e.g. 640x360")
    return int(m.group(1)), int(m.group(2))


def parse_frames(text: str | None) -> tuple[int, int | None]:
    if text is None:
        return 0, None
    m = re.fullmatch(r"\s*(\d*)\s*:\s*(\d*)\s*", text)
    if not m:
        raise CliError(f"--frames {text!r}: expected START:END (0-based frames, either may be left out)")
    start, end = int(m.group(1) or 0), (int(m.group(2)) if m.group(2) else None)
    if end is not None and end < start:
        raise CliError(f"--frames {text!r}: END {end} is before START {start} (0-based, inclusive)")
    return start, end


def check_out(path: str, ext: str = ".mp4") -> str:
    out = os.path.abspath(path)
    if not out.lower().endswith(ext):
        raise CliError(f"{path}: the clip must be an {ext} file")
    if not os.path.isdir(os.path.dirname(out)):
        raise CliError(f"{path}: the folder for the clip does not exist")
    if os.path.isdir(out):
        raise CliError(f"{path}: is a folder")
    return out


def check_args(args: argparse.Namespace) -> None:
    """The options, before Blender is looked for: a bad one is refused the same with or without it."""
    out = check_out(args.out)
    parse_resolution(args.resolution)
    parse_frames(args.frames)
    refuse_clobber({f"--out {args.out}": out}, _sources.input_files(args))
    if args.stature is not None:
        limits.STATURE.check(args.stature, "--stature")


def run(args: argparse.Namespace) -> int:
    check_args(args)
    out = check_out(args.out)
    width, height = parse_resolution(args.resolution)
    start, end = parse_frames(args.frames)
    from ..core.review.clip import ReviewError

    with blender_session() as bpy:
        from ..blender import render

        settings = render.ClipSettings(width=width, height=height, fps=args.fps, engine=args.engine,
                                       view=args.camera, lens=args.lens, start=start, end=end,
                                       samples=args.samples, body=args.body)
        try:
            settings.check()
            motions = _sources.resolve(args)
            if len(motions) > 1 and args.frames is not None:
                raise CliError("--frames: a side-by-side clip shows the whole motions (leave --frames out)")
            t0 = time.perf_counter()
            with quiet_stdout(stderr=True) as real:  # Blender's per-frame lines; a progress line instead
                progress = ProgressLine(f"render {os.path.basename(out)}", real, quiet=args.quiet)
                if len(motions) == 1:
                    bpy.ops.wm.read_homefile(use_empty=True)
                    scene = bpy.context.scene
                    notes = render.setup_review(scene, motions[0], settings)
                    render.render_clip(scene, out, notes, progress)
                else:
                    render.render_side_by_side(motions, settings, out, progress)
                progress.close()
        except (ReviewError, render.RenderError) as exc:
            raise CliError(str(exc)) from None
    if not args.quiet:
        what = " | ".join(f"{m.layout.name} {m.what}" for m in motions)
        print(f"wrote {out} ({what}; {time.perf_counter() - t0:.1f} s)")
    return 0
