"""`sweep`: predicted ingress over a grid of layouts x strategies x statures -> CSV and heat maps.

    sweep --out DIR --grid d=0.78:1.10:9 --grid s=-0.06:0.09:6 [--base car1_small_wagon]
          [--strategy A_head_first ...] [--stature 1.52,1.75,1.86] [--chunk-size 100] [--jobs 2]
          [--margin 0.02] [--heatmap d,s] [--metric head_clearance_m ...] [--motions sample_data/clips]
          [--scheduler tcp://HOST:PORT]   # the chunks on a Dask cluster instead of --jobs processes
    sweep --out DIR --plan-only          # write DIR/sweep.json + predictor.npz, print the chunk count
    sweep --out DIR --chunk K [K ...]    # run only these chunks (a farm task), no merge
    sweep --merge DIR [--heatmap d,s]    # build DIR/sweep.csv and the heat maps from finished chunks
    sweep --out DIR --review N [N ...] [--clip]   # per design: predicted BVH + report (+ clip, Blender)

Pure Python (numpy/scipy).  A plain run plans, runs every unfinished chunk with --jobs processes
(progress on stderr) and merges; run it again after an interrupt and only unfinished chunks are done.
A folder that already holds a plan is reused as planned (its sweep.json wins; differing options are
refused).  Folder layout: core/review/sweep.py.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from ..core.car import layout as core_layout
from ..core.review import sweep as core_sweep
from . import CliError

DEFAULT_MOTIONS = os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "sample_data", "clips"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", help="sweep folder (plan, chunks, CSV, heat maps)")
    parser.add_argument("--merge", metavar="DIR", help="only merge the finished chunks of DIR")
    parser.add_argument(
        "--motions",
        nargs="+",
        default=None,
        metavar="FILES_OR_DIR",
        help="captured motions to predict from (default: the repository's sample_data/clips)",
    )
    parser.add_argument(
        "--base",
        default="car1_small_wagon",
        help="layout preset the grid varies, or a JSON layout file (default car1_small_wagon)",
    )
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="PARAM=VALUES",
        help="a layout parameter and its values in metres: START:STOP:COUNT or a,b,c",
    )
    parser.add_argument(
        "--layouts",
        default=None,
        metavar="LAYOUTS.json",
        help="a JSON list of layout records to sweep instead of a grid",
    )
    parser.add_argument(
        "--strategy",
        action="append",
        default=None,
        help="strategy label(s) to predict (default: every strategy in the motions)",
    )
    parser.add_argument("--stature", default="1.75", help="manikin stature(s) in metres, comma list (1.75)")
    parser.add_argument("--chunk-size", type=int, default=100, help="designs per chunk (default 100)")
    parser.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run the chunks on the Dask cluster of this scheduler (tcp://host:port; needs the optional "
        "dask.distributed), instead of --jobs local processes; resumable like a local run",
    )
    parser.add_argument(
        "--chunk",
        type=int,
        nargs="+",
        default=None,
        metavar="K",
        help="run only these chunks of the planned sweep in --out (farm tasks)",
    )
    parser.add_argument("--plan-only", action="store_true", help="write the plan and stop")
    parser.add_argument("--margin", type=float, default=0.02, help="clearance margin in metres (0.02)")
    parser.add_argument(
        "--heatmap",
        action="append",
        default=None,
        metavar="P,Q",
        help="heat map over two grid parameters (default: the first two grid parameters)",
    )
    parser.add_argument(
        "--metric",
        action="append",
        default=None,
        choices=core_sweep.HEATMAP_METRICS,
        help="heat-map metric(s) (default head_clearance_m)",
    )
    parser.add_argument(
        "--review",
        type=int,
        nargs="+",
        default=None,
        metavar="DESIGN",
        help="per-design review of the sweep in --out: the predicted motion (BVH) and the report "
        "(clearance, angles, plots) in OUT/review/design_N/",
    )
    parser.add_argument("--clip", action="store_true", help="with --review: render the review clip too "
                        "(needs Blender)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def _spec(args: argparse.Namespace, strategies: list[str]) -> core_sweep.SweepSpec:
    import json

    if args.base.endswith(".json"):
        try:
            with open(args.base, encoding="utf-8") as fh:
                base = core_layout.from_dict(json.load(fh), source=args.base)
        except (OSError, ValueError) as exc:
            raise CliError(f"{args.base}: {exc}") from None
    else:
        base = core_layout.preset(args.base)
    grid: dict[str, list[float]] = {}
    for item in args.grid:
        name, sep, values = item.partition("=")
        if not sep:
            raise CliError(f"--grid {item!r}: expected PARAM=VALUES, e.g. d=0.80:1.10:7")
        grid[name.strip()] = core_sweep.parse_values(values, f"--grid {name}")
    layouts = []
    if args.layouts:
        try:
            with open(args.layouts, encoding="utf-8") as fh:
                records = json.load(fh)
            layouts = [
                core_layout.from_dict({**base.to_dict(), **rec}, source=args.layouts) for rec in records
            ]
        except (OSError, ValueError, TypeError) as exc:
            raise CliError(f"{args.layouts}: {exc}") from None
    statures = core_sweep.parse_values(args.stature, "--stature")
    return core_sweep.SweepSpec(
        base=base,
        grid=grid,
        layouts=layouts,
        strategies=strategies,
        statures=statures,
        chunk_size=args.chunk_size,
        margin=args.margin,
    )


def _heatmaps(args: argparse.Namespace, spec: core_sweep.SweepSpec) -> list[tuple[str, str]]:
    if args.heatmap:
        out = []
        for item in args.heatmap:
            parts = [p.strip() for p in item.split(",")]
            if len(parts) != 2:
                raise CliError(f"--heatmap {item!r}: expected two grid parameters, e.g. d,s")
            out.append((parts[0], parts[1]))
        return out
    names = list(spec.grid)
    return [(names[0], names[1])] if len(names) >= 2 else []


def _progress(quiet: bool):
    start = time.perf_counter()
    first: list[int] = []

    def show(chunks_done: int, chunks: int, done: int, total: int) -> None:
        if quiet:
            return
        if not first:
            first.append(done)
        rate = (done - first[0]) / max(time.perf_counter() - start, 1e-9) * 60.0
        end = "\n" if chunks_done == chunks else ""
        print(
            f"\rsweep: {chunks_done}/{chunks} chunks, {done}/{total} designs, {rate:.0f} designs/min",
            end=end,
            file=sys.stderr,
            flush=True,
        )

    return show


def _plan(args: argparse.Namespace, out: str) -> core_sweep.SweepSpec:
    from ..core.io.capture import CaptureError
    from ..core.synthesis.predict import Library, PredictionError, load_captured

    if os.path.exists(core_sweep.spec_path(out)) and not (args.grid or args.layouts):
        return core_sweep.load_spec(out)
    try:
        library = Library.from_captured(load_captured(args.motions or [DEFAULT_MOTIONS]))
    except (CaptureError, PredictionError) as exc:
        raise CliError(str(exc)) from None
    strategies = args.strategy or sorted({lab for lab in library.labels if lab})
    spec = _spec(args, strategies)
    core_sweep.plan(spec, library, out)
    return spec


def run(args: argparse.Namespace) -> int:
    if args.merge:
        out = args.merge
        spec = core_sweep.load_spec(out)
        csv_path, pngs = core_sweep.merge(out, args.metric or ["head_clearance_m"], _heatmaps(args, spec))
        if not args.quiet:
            print(f"sweep: {spec.count} designs -> {csv_path}" + "".join(f"\nheat map: {p}" for p in pngs))
        return 0
    if not args.out:
        raise CliError("give --out DIR (or --merge DIR)")
    if args.jobs < 1:
        raise CliError(f"--jobs {args.jobs}: expected at least 1")
    out = args.out
    if args.review is not None:
        return _review(args, out)
    if args.chunk is not None:
        spec = core_sweep.load_spec(out)
        for k in args.chunk:
            spec.chunk_range(k)  # refuses a chunk outside the plan, naming it
        _run_chunks(args, out, args.chunk)
        return 0
    spec = _plan(args, out)
    if args.plan_only:
        print(f"sweep: planned {spec.count} designs in {spec.chunks} chunks of {spec.chunk_size} in {out}")
        return 0
    _run_chunks(args, out, None)
    csv_path, pngs = core_sweep.merge(out, args.metric or ["head_clearance_m"], _heatmaps(args, spec))
    if not args.quiet:
        print(f"sweep: {spec.count} designs -> {csv_path}" + "".join(f"\nheat map: {p}" for p in pngs))
    return 0


def _run_chunks(args: argparse.Namespace, out: str, chunks: list[int] | None) -> None:
    """The pending chunks: on the Dask cluster of --scheduler, else in --jobs local processes."""
    if not args.scheduler:
        core_sweep.run_local(out, jobs=args.jobs, chunks=chunks, progress=_progress(args.quiet))
        return
    from . import _dask_sweep

    try:
        client = _dask_sweep.connect(args.scheduler)
    except _dask_sweep.DaskUnavailableError as exc:
        raise CliError(str(exc)) from None
    try:
        _dask_sweep.run_dask(out, client, progress=_progress(args.quiet), chunks=chunks)
    finally:
        client.close()


def _review(args: argparse.Namespace, out: str) -> int:
    """The per-design review: the predicted motion (BVH + sidecar) and issue 11's report, per design.

    The clip is the `render` command's (Blender): run here when this process has Blender, else printed
    (on a farm it is its own task, see farm/flamenco/ingress-sweep.js)."""
    from ..core.review.report import ReportError

    spec = core_sweep.load_spec(out)
    bad = [k for k in args.review if not 0 <= k < spec.count]
    if bad:
        raise CliError(f"--review {bad[0]}: the sweep in {out} has designs 0..{spec.count - 1}")
    predictor = core_sweep.load_predictor(core_sweep.predictor_path(out))
    for k in args.review:
        try:
            paths = core_sweep.review(spec, predictor, out, k)
        except ReportError as exc:
            raise CliError(str(exc)) from None
        if not args.quiet:
            print(f"sweep: design {k}: {paths['bvh']}, report {os.path.join(paths['report'], 'index.html')}")
        if args.clip:
            if "bpy" not in sys.modules:
                try:
                    import bpy  # noqa: F401
                except ImportError:
                    raise CliError("--clip: the review clip needs Blender (blender -b --python "
                                   "tools/blender_batch.py -- sweep ... --review N --clip)") from None
            from . import main

            code = main(core_sweep.render_args(out, k))
            if code:
                return code
            core_sweep.review(spec, predictor, out, k)  # the report again, now with its clip
        elif not args.quiet:
            command = " ".join(core_sweep.render_args(out, k))
            print(f"  clip: python -m ingress_addon {command} (Blender)")
    return 0
