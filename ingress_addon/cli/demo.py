"""`demo [--out DIR]`: the product in one command, on sample_data/.

Builds the extension zips (from a source checkout), writes one .blend per layout preset with the
mock-up, then inside Blender: imports every clip into the motion library (events detected, the BVH
importer's chatter silenced, a progress line), trains the motion map (progress), picks the
representative motion of each strategy for each of the four layouts (synthesised at the group's
centre when core.synthesis.synthesizer is there, otherwise the captured motion of that layout nearest the
centre), puts them in one review scene per layout, saves ingress_demo.blend (compressed), renders
a review clip of each and a side-by-side of two designs, writes a report per layout (CSVs, plots,
the map with the chosen points, index.html) and OUT/index.html over all of it.

The pipeline grows by appending steps to STEPS: each step is a function
`step(args, out_dir, report) -> None` that writes its files under out_dir and records them in the
report dict (saved as report.json at the end); `_state` carries Blender-side results between steps
of one run.
"""

from __future__ import annotations

import argparse
import html
import json
import os
import subprocess
import sys
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..core.atomic import write_text
from ..core.car import layout as core_layout
from . import CliError, blender_session
from ._progress import ProgressLine, quiet_stdout

NEEDS_BLENDER = True
QUIET_BLENDER_LOG = True  # stdout is the demo's own lines: Blender's log (5.x) filtered by its format
_state: dict = {}

PACKAGE_DIR = Path(__file__).resolve().parent.parent
SOURCE_ROOT = PACKAGE_DIR.parent
BUILD_SCRIPT = SOURCE_ROOT / "tools" / "build.py"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"),
                        help="output folder (default: out/demo)")
    parser.add_argument("--no-build", action="store_true", help="skip building the extension zips")
    parser.add_argument("--preset", action="append", dest="presets", choices=list(core_layout.PRESETS),
                        help="only this layout preset (repeatable; default: all four)")
    parser.add_argument("--samples",
                        help="folder of clips for the library and map (default: sample_data/clips)")
    parser.add_argument("--no-clips", action="store_true", help="skip the review clips")
    parser.add_argument("--clip-resolution", default="640x360", metavar="WxH",
                        help="review clip size (default 640x360)")
    parser.add_argument("--clip-fps", type=float, default=15.0,
                        help="review clip frame rate (default 15, which halves the demo's render time; "
                             "the render command's default is 30)")
    parser.add_argument("--map-size", type=int, default=480, help="map picture size (default 480)")


def step_extension(args: argparse.Namespace, out: Path, report: dict) -> None:
    """Build and validate the extension zips into OUT/extension (needs the source checkout)."""
    if args.no_build:
        report["extension"] = {"skipped": "--no-build"}
        return
    if not BUILD_SCRIPT.is_file():
        report["extension"] = {"skipped": f"no build script at {BUILD_SCRIPT} (not a source checkout)"}
        return
    target = out / "extension"
    proc = subprocess.run([sys.executable, str(BUILD_SCRIPT), "--out", str(target)], text=True,
                          capture_output=True)
    sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["failed"])[-1]
        raise CliError(f"{BUILD_SCRIPT}: {last}")
    report["extension"] = {"zips": sorted(str(p) for p in target.glob("*.zip"))}


def _add_camera_and_light(bpy, scene) -> None:
    """A camera outside the door looking in, and a sun: enough to look at or render the mock-up."""
    cam_data = bpy.data.cameras.new("Ingress Camera")
    cam_data.lens = 28.0
    cam = bpy.data.objects.new("Ingress Camera", cam_data)
    from mathutils import Vector

    cam.location = Vector((1.9, -2.9, 1.55))
    target = Vector((0.0, 0.25, 0.75))  # middle of the door opening, a little inside
    cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun_data = bpy.data.lights.new("Ingress Sun", type="SUN")
    sun_data.energy = 3.0
    sun = bpy.data.objects.new("Ingress Sun", sun_data)
    sun.rotation_euler = (0.7, 0.2, 0.6)
    scene.collection.objects.link(sun)


def step_mockups(args: argparse.Namespace, out: Path, report: dict) -> None:
    """One .blend per layout preset: the mock-up, the layout stored in the scene, a camera and a sun."""
    names = args.presets or list(core_layout.PRESETS)
    files = {}
    with blender_session() as bpy:
        from ..blender import mockup_scene, props

        for name in names:
            bpy.ops.wm.read_homefile(use_empty=True)
            scene = bpy.context.scene
            scene.name = name
            props.store_layout(scene, core_layout.preset(name))
            layout = props.layout_from_scene(scene)  # the operator's path: scene values -> layout
            mockup_scene.build_mockup(scene, layout)
            _add_camera_and_light(bpy, scene)
            path = (out / f"mockup_{name}.blend").resolve()
            save_blend(bpy, path)
            files[name] = str(path)
            print(f"demo: wrote {path}")
        bpy.ops.wm.read_homefile(use_empty=True)
    report["mockups"] = {"files": files, "layouts_mm": {n: core_layout.preset(n).to_mm_dict() for n in names}}


SAMPLE_DATA = SOURCE_ROOT / "sample_data" / "clips"


def save_blend(bpy, path: Path) -> None:
    """Save the open file compressed, under a temporary name renamed into place at the end."""
    tmp = path.with_name(f".{path.stem}.{uuid.uuid4().hex[:8]}.blend")
    try:
        with quiet_stdout():
            bpy.ops.wm.save_as_mainfile(filepath=str(tmp), check_existing=False, compress=True)
        if not tmp.is_file():
            raise CliError(f"{path}: Blender did not write the file")
        os.replace(tmp, path)
    finally:
        for leftover in (tmp, tmp.with_name(tmp.name + "1")):  # Blender's backup copy
            if leftover.exists():
                leftover.unlink()


def import_with_progress(library_import, scene, files: list[str], progress) -> list:
    """library_import.import_motions with its progress hook (checking, then importing), quietly."""
    with quiet_stdout() as real:
        progress.stream = real
        actions = library_import.import_motions(scene, files, progress=progress)
    return actions


def train_with_progress(ops_train, scene, progress):
    """The sidebar's background training job, polled here with a progress line."""
    job = ops_train.TrainJob(scene, None, None)
    job.start()
    while not job.poll():
        progress(job.iteration, job.max_iters)
        time.sleep(0.2)
    progress(job.max_iters, job.max_iters)
    if job.outcome != "done":
        raise CliError(f"training failed: {job.error or job.outcome}")
    job.finish()
    return job.result


def step_library_map(args: argparse.Namespace, out: Path, report: dict) -> None:
    """Import sample_data into the library and train the map (the sidebar's Import and Train: the same
    API calls), in a scene with the first layout's mock-up; write the map picture."""
    clips = Path(args.samples) if args.samples else SAMPLE_DATA
    if not clips.is_dir():
        raise CliError(f"{clips}: sample clips not found (regenerate with python tools/make_sample_data.py)")
    layout = core_layout.preset((args.presets or list(core_layout.PRESETS))[0])
    from ..core.io.capture import list_motion_files

    files = list_motion_files([str(clips)])
    with blender_session() as bpy:
        from ..blender import library_import, mockup_scene, ops_train, props
        from ..core.plot import map_raster

        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.name = "Ingress demo"
        props.store_layout(scene, layout)
        mockup_scene.build_mockup(scene, props.layout_from_scene(scene))
        _add_camera_and_light(bpy, scene)
        actions = import_with_progress(library_import, scene, files, ProgressLine("demo: import"))
        flagged = {a.name: a.ingress.problems.splitlines() for a in actions if a.ingress.flagged}
        mmap = train_with_progress(ops_train, scene, ProgressLine("demo: train (iterations)"))
        centres = mmap.group_centres()
        accuracy = mmap.loo_strategy_accuracy()
        png = out / "motion_map.png"
        image = map_raster.render_map_figure(mmap, args.map_size,
                                             points={f"centre of {k}": v for k, v in centres.items()})
        map_raster.write_png(png, image)
    _state.update(scene=scene.name, map=mmap, actions=[a.name for a in actions])
    print(f"demo: {len(actions)} motions imported, {len(flagged)} flagged, map trained on {mmap.n}; "
          f"leave-one-out 1-NN strategy accuracy {accuracy:.1%}")
    report["library_map"] = {
        "map_png": str(png), "motions": len(actions), "flagged": flagged,
        "trained_on": mmap.n, "loo_strategy_accuracy": accuracy,
        "group_centres": {k: list(v) for k, v in centres.items()},
    }


def _captured_representatives(bpy, mmap, layouts: list[str]) -> dict:
    """Among the motions captured in a layout with a strategy, the one whose map point is nearest the
    strategy's group centre."""
    from ..blender import ops_review

    centres = mmap.group_centres()
    latent = mmap.latent
    chosen = {}
    for layout in layouts:
        for label, centre in centres.items():
            rows = [i for i in range(mmap.n) if mmap.layouts[i] == layout and mmap.labels[i] == label]
            if not rows:
                continue
            best = min(rows, key=lambda i: float(np.hypot(*(latent[i] - np.asarray(centre)))))
            mid = mmap.ids[best]
            action = bpy.data.actions.get(os.path.splitext(mid)[0]) or bpy.data.actions.get(mid)
            if action is None:
                continue
            rm = ops_review.review_motion(action)
            rm.what = f"{label} (captured, nearest the centre)"
            rm.label = label
            rm.point = tuple(float(v) for v in latent[best])
            rm.name = f"{layout}_{label}"
            chosen[(layout, label)] = rm
    return chosen


def _synthesised_representatives(bpy, scene, mmap, layouts: list[str]) -> dict:
    """The motion synthesised at each strategy's group centre, in each layout, for a 50th-percentile
    man (core.synthesis.synthesizer.synthesize_at with the exemplars of the scene's library)."""
    from ..blender import ops_synthesis
    from ..core.body.manikin import Manikin
    from ..core.review.clip import ReviewMotion
    from ..core.synthesis import synthesizer as synthesis

    model = synthesis.SynthesisModel(mmap, ops_synthesis.scene_exemplars(scene, mmap))
    target = Manikin.from_stature(None, "male", 50.0)
    chosen = {}
    for layout in layouts:
        lay = core_layout.preset(layout)
        for label, centre in mmap.group_centres().items():
            result = synthesis.synthesize_at(model, centre, target, lay, name=f"{layout} {label}")
            m = result.motion
            for w in result.warnings:
                print(f"demo: warning: {layout} {label}: {w}")
            chosen[(layout, label)] = ReviewMotion(
                positions=m.positions, joints=tuple(m.joints), fps=float(m.fps),
                stature=float(target.stature), layout=lay, events=dict(result.event_frames),
                what=f"synth. {label}", name=f"{layout}_{label}", label=label,
                point=tuple(float(v) for v in centre))
    return chosen


def representatives(bpy, scene, mmap, layouts: list[str]) -> tuple[dict, str, bool]:
    """{(layout, strategy): ReviewMotion}, how they were made, and whether they are synthesised.

    Synthesised at the group centres (issue 10) when the synthesis works on this library; otherwise
    (and said so) the captured motion nearest each centre."""
    try:
        reps = _synthesised_representatives(bpy, scene, mmap, layouts)
        return reps, "synthesised at the strategy's group centre for a 50th-percentile man", True
    except ImportError as exc:
        why = f"synthesis not available ({exc})"
    except ValueError as exc:  # SynthesisError, SynthesisSceneError, ManikinError, LayoutError
        why = f"synthesis failed ({exc})"
    print(f"demo: warning: {why}; using the captured motion nearest each group centre")
    how = f"captured motion nearest the group centre: {why}"
    return _captured_representatives(bpy, mmap, layouts), how, False


def step_representatives(args: argparse.Namespace, out: Path, report: dict) -> None:
    """The representative motion of each strategy in each layout, one review scene per layout: the
    mock-up, one rig per strategy (the manikin sized to the motion, the motion one action on it, at
    the motion's own rate; the clip rate is the render's frame step), the first strategy shown and
    its events and worst clearance on the timeline, the others hidden (viewport and render); a
    camera; save the .blend compressed."""
    names = args.presets or list(core_layout.PRESETS)
    with blender_session() as bpy:
        from ..blender import mockup_scene, render

        main = bpy.data.scenes[_state["scene"]]
        reps, how, synthesised = representatives(bpy, main, _state["map"], names)
        settings = render.ClipSettings(fps=args.clip_fps)
        for layout in names:
            mine = {label: rm for (lay, label), rm in reps.items() if lay == layout}
            if not mine:
                continue
            scene = bpy.data.scenes.new(f"Review {layout}")
            mockup_scene.build_mockup(scene, next(iter(mine.values())).layout, label=layout)
            ends, bodies = [], []
            for label, rm in sorted(mine.items()):
                body = f"{layout} {label}"
                render.setup_review(scene, rm, settings, body_name=body, action_name=body)
                ends.append(scene.frame_end)
                bodies.append(body)
            scene.frame_end = max(ends)
            render.show_body(scene, bodies[0])  # one person at a time: the panel's Body switch shows another
        path = (out / "ingress_demo.blend").resolve()
        save_blend(bpy, path)
    _state["reps"] = reps
    print(f"demo: {len(reps)} representatives ({how}); wrote {path} "
          f"({path.stat().st_size / 1e6:.1f} MB, compressed)")
    report["representatives"] = {
        "how": how, "synthesised": synthesised, "blend": str(path),
        "blend_mb": round(path.stat().st_size / 1e6, 1),
        "motions": {f"{lay} {lab}": {"source": rm.what, "point": rm.point}
                    for (lay, lab), rm in reps.items()},
    }


def step_clips(args: argparse.Namespace, out: Path, report: dict) -> None:
    """A review clip of each representative, and a side-by-side of the first strategy in two designs."""
    if args.no_clips:
        report["clips"] = {"skipped": "--no-clips"}
        return
    from .render import parse_resolution

    width, height = parse_resolution(args.clip_resolution)
    reps = _state["reps"]
    folder = out / "clips"
    folder.mkdir(exist_ok=True)
    clips = {}
    with blender_session() as bpy:
        from ..blender import render

        settings = render.ClipSettings(width=width, height=height, fps=args.clip_fps)
        settings.check()
        for (layout, label), rm in sorted(reps.items()):
            path = folder / f"{layout}_{label}.mp4"
            scene = bpy.data.scenes.new("Ingress clip")
            try:
                notes = render.setup_review(scene, rm, settings)
                with quiet_stdout(stderr=True) as real:
                    render.render_clip(scene, str(path), notes, ProgressLine(f"demo: clip {path.name}", real))
            finally:
                render._remove_scene(scene)
            clips[rm.name] = str(path)
        layouts = sorted({lay for lay, _ in reps})
        label = sorted({lab for _, lab in reps})[0] if reps else None
        pair = [reps[(lay, label)] for lay in (layouts[0], layouts[-1]) if (lay, label) in reps]
        if len(pair) == 2 and layouts[0] != layouts[-1]:
            path = folder / f"side_by_side_{label}_{layouts[0]}_vs_{layouts[-1]}.mp4"
            with quiet_stdout(stderr=True) as real:
                progress = ProgressLine(f"demo: clip {path.name}", real)
                render.render_side_by_side(pair, settings, str(path), progress)
            clips["side_by_side"] = str(path)
    _state["clips"] = clips
    report["clips"] = clips


def step_reports(args: argparse.Namespace, out: Path, report: dict) -> None:
    """A report per layout: its representatives' CSVs, plots, the map with their points, the clips."""
    from ..core.plot import map_raster
    from ..core.review.report import write_report

    reps = _state["reps"]
    mmap = _state["map"]
    clips = _state.get("clips", {})
    folder = out / "reports"
    folder.mkdir(exist_ok=True)
    written = {}
    for layout in sorted({lay for lay, _ in reps}):
        mine = [rm for (lay, _), rm in sorted(reps.items()) if lay == layout]
        image = map_raster.render_map_figure(mmap, args.map_size,
                                             points={rm.label: rm.point for rm in mine if rm.point})
        result = write_report(folder / layout, mine, title=f"Ingress review: {layout}", map_rgba=image,
                              clips={rm.name: clips[rm.name] for rm in mine if rm.name in clips},
                              notes=["Representative motion of each strategy: "
                                     f"{report['representatives']['how']}."])
        written[layout] = {"index": result["index"],
                           "min_clearance_mm": {r["label"]: r["min_clearance"]["mm"]
                                                for r in result["motions"]}}
        print(f"demo: report {result['index']}")
    report["reports"] = written


def step_index(args: argparse.Namespace, out: Path, report: dict) -> None:
    """OUT/index.html: the map, the clips and the reports, opening from disk."""
    e = html.escape

    def rel(p: str) -> str:
        return os.path.relpath(p, out).replace(os.sep, "/")

    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Ingress demo</title>",
             "<style>body{font-family:sans-serif;margin:2em;max-width:1100px}img,video{max-width:100%}"
             "td,th{border:1px solid #ccc;padding:4px 8px}table{border-collapse:collapse}</style>",
             "</head><body>",
             "<h1>Ingress demo: sample_data end to end</h1>"]
    lm = report.get("library_map", {})
    n_flagged = len(lm.get("flagged", {}))
    parts.append(f"<p>{lm.get('motions')} motions imported ({n_flagged} flagged), map trained "
                 f"on {lm.get('trained_on')}; leave-one-out 1-NN strategy accuracy on the map "
                 f"{(lm.get('loo_strategy_accuracy') or 0) * 100:.1f}%. The file: "
                 f"<a href='ingress_demo.blend'>ingress_demo.blend</a>.</p>")
    parts.append("<h2>Motion map</h2><img src='motion_map.png' alt='motion map'>")
    parts.append("<h2>Reports</h2><table><tr><th>layout</th><th>min clearance (mm) by strategy</th></tr>")
    for layout, rec in report.get("reports", {}).items():
        mins = ", ".join(f"{k}: {v:.1f}" for k, v in rec["min_clearance_mm"].items())
        parts.append(f"<tr><td><a href='{e(rel(rec['index']))}'>{e(layout)}</a></td><td>{e(mins)}</td></tr>")
    parts.append("</table>")
    clips = report.get("clips", {})
    if isinstance(clips, dict) and clips and "skipped" not in clips:
        parts.append("<h2>Review clips</h2>")
        for name, path in clips.items():
            parts.append(f"<h3>{e(name)}</h3>"
                         f"<video src='{e(rel(path))}' controls muted preload='metadata'></video>")
    parts.append("</body></html>")
    write_text(out / "index.html", "\n".join(parts) + "\n")
    report["index"] = str(out / "index.html")


STEPS: list[tuple[str, Callable[[argparse.Namespace, Path, dict], None]]] = [
    ("extension", step_extension),
    ("mockups", step_mockups),
    ("library_map", step_library_map),
    ("representatives", step_representatives),
    ("clips", step_clips),
    ("reports", step_reports),
    ("index", step_index),
]


def run(args: argparse.Namespace) -> int:
    out: Path = args.out.resolve()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"{out}: cannot create the output folder ({exc.strerror})") from None
    report: dict = {"out": str(out)}
    _state.clear()
    t0 = time.perf_counter()
    with blender_session():  # one session for every step: the library and map stay loaded between them
        for i, (name, step) in enumerate(STEPS, start=1):
            start = time.perf_counter()
            print(f"demo: [{i}/{len(STEPS)}] {name} ...", flush=True)
            step(args, out, report)
            print(f"demo: [{i}/{len(STEPS)}] {name} done in {time.perf_counter() - start:.1f} s", flush=True)
    report["wall_seconds"] = round(time.perf_counter() - t0, 1)
    _state.clear()
    write_text(out / "report.json", json.dumps(report, indent=2, sort_keys=True) + "\n")
    print(f"demo: done; see {out / 'report.json'}")
    return 0
