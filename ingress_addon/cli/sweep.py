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
refused once it has results, and replace a plan that has none).  Every value is checked against
core.limits before the folder is made, so a refused plan leaves nothing behind.  The design count
and an estimated time are printed before the work starts; a sweep of more than
core.limits.SWEEP_CONFIRM designs runs only with --yes.  Folder layout: core/review/sweep.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

from ..core import limits
from ..core.car import layout as core_layout
from ..core.review import sweep as core_sweep
from . import CliError
from ._progress import ProgressLine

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
        "--door-side",
        choices=("left", "right"),
        default=None,
        help="put the base layout's door on this side (a right door is the mirror image of a left one)",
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
    parser.add_argument("--yes", action="store_true",
                        help=f"run a sweep of more than {limits.SWEEP_CONFIRM} designs (hours of work)")
    parser.add_argument("--quiet", action="store_true", help="no progress line and no estimate")


def _spec(args: argparse.Namespace, strategies: list[str]) -> core_sweep.SweepSpec:
    if args.base.endswith(".json"):
        base = _layout_file(args.base)
    else:
        try:
            base = core_layout.preset(args.base)
        except core_layout.LayoutError as exc:
            raise CliError(f"--base: {exc}") from None
    if getattr(args, "door_side", None):
        base = dataclasses.replace(base, door_side=args.door_side)
    grid: dict[str, list[float]] = {}
    for item in args.grid:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep:
            raise CliError(f"--grid {item!r}: expected PARAM=VALUES, e.g. d=0.80:1.10:7")
        if name in grid:
            raise CliError(f"--grid {item!r}: {name} is given twice")
        grid[name] = core_sweep.parse_values(values, f"--grid {name}")
    layouts = []
    if args.layouts:
        records = _json_file(args.layouts)
        if not isinstance(records, list) or not all(isinstance(r, dict) for r in records):
            raise CliError(f"{args.layouts}: expected a JSON list of layout records "
                           f"(objects), got {_json_kind(records)}")
        if not records:
            raise CliError(f"{args.layouts}: the list of layouts is empty")
        for k, rec in enumerate(records):
            try:
                layouts.append(core_layout.from_dict({**base.to_dict(), **rec},
                                                     source=f"{args.layouts} layout {k}"))
            except core_layout.LayoutError as exc:
                raise CliError(str(exc)) from None
    statures = core_sweep.parse_values(args.stature, "--stature")
    if not statures:
        raise CliError(f"--stature {args.stature!r}: no stature given")
    for s in statures:
        limits.STATURE.check(s, "--stature")
    limits.MARGIN.check(args.margin, "--margin", unit="m (metres: 0.02 is 20 mm)")
    limits.CHUNK_SIZE.check(args.chunk_size, "--chunk-size")
    try:
        return core_sweep.SweepSpec(
            base=base,
            grid=grid,
            layouts=layouts,
            strategies=strategies,
            statures=statures,
            chunk_size=args.chunk_size,
            margin=args.margin,
        )
    except core_sweep.SweepError as exc:
        raise CliError(f"{'--layouts ' + args.layouts if args.layouts else '--grid'}: {exc}") from None


def _refuse_inputs_as_outputs(args: argparse.Namespace, out: str) -> None:
    """The files a sweep writes in its folder must not be its inputs (a --layouts file named sweep.json
    in the sweep folder, motions kept there)."""
    from ..core.atomic import refuse_clobber
    from ..core.io.capture import list_motion_files

    inputs = [p for p in (args.layouts, args.base) if p and p.endswith(".json")]
    try:
        inputs += list_motion_files(args.motions or [DEFAULT_MOTIONS])
    except ValueError:
        pass  # already read above; a listing problem is reported there
    outputs = {f"--out {out}: its {name}": os.path.join(out, name)
               for name in ("sweep.json", "predictor.npz", "sweep.csv")}
    refuse_clobber(outputs, inputs)


def _json_kind(value: object) -> str:
    kinds = {dict: "an object", list: "a list", str: "a string", bool: "true/false", type(None): "null"}
    return kinds.get(type(value), "a number")


def _json_file(path: str):
    import json

    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise CliError(f"{path}: no such file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CliError(f"{path}: not valid JSON ({getattr(exc, 'msg', exc)})") from None
    except OSError as exc:
        raise CliError(f"{path}: {exc.strerror or exc}") from None


def _layout_file(path: str) -> core_layout.Layout:
    record = _json_file(path)
    if not isinstance(record, dict):
        raise CliError(f"{path}: expected a layout record (a JSON object), got {_json_kind(record)}")
    try:
        return core_layout.from_dict(record, source=path)
    except core_layout.LayoutError as exc:
        raise CliError(str(exc)) from None


def _heatmaps(args: argparse.Namespace, spec: core_sweep.SweepSpec) -> list[tuple[str, str]]:
    if args.heatmap:
        out = []
        for item in args.heatmap:
            parts = [p.strip() for p in item.split(",")]
            if len(parts) != 2:
                raise CliError(f"--heatmap {item!r}: expected two grid parameters, e.g. d,s")
            if parts[0] == parts[1]:
                raise CliError(f"--heatmap {item!r}: expected two different grid parameters")
            if any(p not in spec.grid for p in parts):
                raise CliError(f"--heatmap {item!r}: the sweep's grid parameters are "
                               f"{', '.join(spec.grid) or 'none (a list of layouts)'}")
            out.append((parts[0], parts[1]))
        return out
    names = list(spec.grid)
    return [(names[0], names[1])] if len(names) >= 2 else []


class _SweepProgress(ProgressLine):
    """"sweep: 3/9 chunks, 300/900 designs, 410 designs/min" on stderr, rewritten in place on a
    terminal (an error or warning ends it first: cli._progress.end_open_lines)."""

    def __init__(self, quiet: bool) -> None:
        super().__init__("sweep", sys.stderr, quiet)
        self._first: int | None = None

    def show(self, chunks_done: int, chunks: int, done: int, total: int) -> None:
        if self.quiet:
            return
        if self._first is None:
            self._first = done
        rate = (done - self._first) / max(time.perf_counter() - self.start, 1e-9) * 60.0
        text = f"sweep: {chunks_done}/{chunks} chunks, {done}/{total} designs, {rate:.0f} designs/min"
        if self._tty:
            self.stream.write("\r" + text + ("\n" if chunks_done >= chunks else ""))
            self._set_open(chunks_done < chunks)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def _progress(quiet: bool):
    return _SweepProgress(quiet).show


def _announce(args: argparse.Namespace, spec: core_sweep.SweepSpec, out: str, running: bool) -> None:
    """The design count and an estimated time, before any work; a big sweep needs --yes."""
    seconds = limits.estimate_seconds(spec.count, args.jobs)
    jobs = f"{args.jobs} job{'s' if args.jobs > 1 else ''}"
    if running and spec.count > limits.SWEEP_CONFIRM and not args.yes:
        raise CliError(f"--yes: {spec.count} designs would take about {limits.format_duration(seconds)} "
                       f"with {jobs}; give --yes to start a sweep of more than {limits.SWEEP_CONFIRM} "
                       "designs, or sweep a smaller grid")
    if not args.quiet:
        print(f"sweep: {spec.count} designs in {spec.chunks} chunks of {spec.chunk_size} in {out}, "
              f"about {limits.format_duration(seconds)} with {jobs}", flush=True)


def _plan(args: argparse.Namespace, out: str) -> core_sweep.SweepSpec:
    from ..core.io.capture import CaptureError
    from ..core.synthesis.predict import Library, PredictionError, load_captured

    if os.path.exists(core_sweep.spec_path(out)) and not (args.grid or args.layouts):
        spec = core_sweep.load_spec(out)
        _heatmaps(args, spec)  # refused now, not after the run
        _announce(args, spec, out, not args.plan_only)
        return spec
    if os.path.exists(out) and not os.path.isdir(out):
        raise CliError(f"--out {out}: is a file, expected a folder for the sweep")
    try:
        library = Library.from_captured(load_captured(args.motions or [DEFAULT_MOTIONS]))
    except (CaptureError, PredictionError) as exc:
        raise CliError(str(exc)) from None
    strategies = args.strategy or sorted({lab for lab in library.labels if lab})
    _refuse_inputs_as_outputs(args, out)
    spec = _spec(args, strategies)
    _heatmaps(args, spec)  # refused now, not after the run
    _announce(args, spec, out, not args.plan_only)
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
        return 0  # the count and estimate are printed before planning (_announce)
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
