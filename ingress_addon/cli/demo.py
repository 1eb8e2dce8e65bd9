"""`demo [--out DIR]`: the README's main job.

Builds the extension zips (when run from a source checkout), writes one .blend per layout preset
with the car mock-up, then runs the pipeline on sample_data/ inside Blender: import every clip into
the motion library (events detected), train the motion map, and save the result as
ingress_demo.blend with the map PNG.  The pipeline grows by appending steps to STEPS: each step is a function
`step(args, out_dir, report) -> None` that writes its files under out_dir and records them in the
report dict (saved as report.json at the end).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from ..core import layout as core_layout
from . import CliError, blender_session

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
            bpy.ops.wm.save_as_mainfile(filepath=str(path), check_existing=False)
            if not path.is_file():
                raise CliError(f"{path}: Blender did not write the file")
            files[name] = str(path)
            print(f"demo: wrote {path}")
        bpy.ops.wm.read_homefile(use_empty=True)
    report["mockups"] = {"files": files, "layouts_mm": {n: core_layout.preset(n).to_mm_dict() for n in names}}


SAMPLE_DATA = SOURCE_ROOT / "sample_data" / "clips"


def step_library_map(args: argparse.Namespace, out: Path, report: dict) -> None:
    """Import sample_data into the library, train the map, save ingress_demo.blend + motion_map.png.

    The same API calls as the sidebar's Import and Train buttons (library.import_motions,
    ops_train.train_scene), so the demo exercises what a user clicks.
    """
    clips = Path(args.samples) if args.samples else SAMPLE_DATA
    if not clips.is_dir():
        raise CliError(f"{clips}: sample clips not found (regenerate with python tools/make_sample_data.py)")
    layout = core_layout.preset((args.presets or list(core_layout.PRESETS))[0])
    with blender_session() as bpy:
        from ..blender import library, map_model, mockup_scene, ops_train, props
        from ..core import map_raster

        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.name = "Ingress demo"
        props.store_layout(scene, layout)
        mockup_scene.build_mockup(scene, props.layout_from_scene(scene))
        _add_camera_and_light(bpy, scene)
        actions = library.import_motions(scene, [str(clips)])
        flagged = {a.name: a.ingress.problems.splitlines() for a in actions if a.ingress.flagged}
        mmap = ops_train.train_scene(scene)
        centres = mmap.group_centres()
        accuracy = mmap.loo_strategy_accuracy()
        image = map_raster.render_motion_map(mmap, 300, legend=True, point=map_model.get_point(scene))
        png = out / "motion_map.png"
        map_raster.write_png(png, image.rgba)
        path = (out / "ingress_demo.blend").resolve()
        bpy.ops.wm.save_as_mainfile(filepath=str(path), check_existing=False)
        if not path.is_file():
            raise CliError(f"{path}: Blender did not write the file")
        bpy.ops.wm.read_homefile(use_empty=True)
    print(f"demo: {len(actions)} motions imported, {len(flagged)} flagged, map trained on {mmap.n}; "
          f"leave-one-out 1-NN strategy accuracy {accuracy:.1%}")
    print(f"demo: wrote {path} and {png}")
    report["library_map"] = {
        "blend": str(path), "map_png": str(png), "motions": len(actions), "flagged": flagged,
        "trained_on": mmap.n, "loo_strategy_accuracy": accuracy,
        "group_centres": {k: list(v) for k, v in centres.items()},
    }


STEPS: list[tuple[str, Callable[[argparse.Namespace, Path, dict], None]]] = [
    ("extension", step_extension),
    ("mockups", step_mockups),
    ("library_map", step_library_map),
]


def run(args: argparse.Namespace) -> int:
    out: Path = args.out.resolve()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"{out}: cannot create the output folder ({exc.strerror})") from None
    report: dict = {"out": str(out)}
    for i, (name, step) in enumerate(STEPS, start=1):
        start = time.perf_counter()
        print(f"demo: [{i}/{len(STEPS)}] {name} ...", flush=True)
        step(args, out, report)
        print(f"demo: [{i}/{len(STEPS)}] {name} done in {time.perf_counter() - start:.1f} s", flush=True)
    tmp = out / ".report.json.tmp"
    tmp.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, out / "report.json")
    print(f"demo: done; see {out / 'report.json'}")
    return 0
