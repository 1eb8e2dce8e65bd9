"""`synthesize MODEL (--point X,Y | --group NAME) [--stature M] --out FILE.bvh|FILE.blend`.

MODEL is a file written by ``train --out`` (the map with its motions embedded).  The motion is
synthesised in the core (core.synthesis.synthesizer.synthesize_at) for a manikin of the given stature (or sex
and percentile), in the layout most training motions were captured in unless ``--layout`` names a
preset.  ``.bvh`` output needs only numpy/scipy and writes a JSON sidecar beside it (events,
layout, point, variance); ``.blend`` output needs Blender (the bpy module or ``blender -b``) and
holds the mock-up, the manikin with the motion as its action, and the event markers.
The output (with its sidecar) is written to temporary files and renamed at the end
(core.atomic): nothing half-written is left and an existing file is untouched on failure.  An
output, or the sidecar it would write, that is the model file is refused, and so is a sidecar
name that belongs to a file other than an earlier output's sidecar.  The stature must be an
adult's (core.limits.STATURE), the map point inside core.limits.MAP_COORDINATE.
"""

from __future__ import annotations

import argparse
import os

from ..core import limits
from ..core.atomic import bvh_sidecar, probe_writable, refuse_clobber, refuse_foreign_sidecar, replacing
from ..core.body.manikin import SEXES, Manikin, ManikinError
from ..core.car import layout as core_layout
from ..core.synthesis.synthesizer import SynthesisError, load_model, synthesize_at
from . import CliError, warn

OUT_TYPES = (".bvh", ".blend", ".fbx", ".glb")
""".fbx / .glb go through Blender's own exporters (need Blender, as .blend does)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("model", metavar="MODEL", help="model file written by `train --out`")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--point", metavar="X,Y", help="map point (latent coordinates)")
    where.add_argument("--group", metavar="NAME", help="a strategy group: its centre on the map")
    parser.add_argument("--stature", type=float, default=None, metavar="M",
                        help="standing height of the manikin in metres (default: from --sex/--percentile)")
    parser.add_argument("--sex", default="male", choices=SEXES, help="manikin sex (default male)")
    parser.add_argument("--percentile", type=float, default=50.0, help="stature percentile (default 50)")
    parser.add_argument("--layout", default=None, choices=tuple(core_layout.PRESETS),
                        help="car layout (default: the one most training motions were captured in)")
    parser.add_argument("--out", required=True, metavar="FILE.bvh|FILE.blend|FILE.fbx|FILE.glb",
                        help="output file (.blend, .fbx and .glb need Blender)")
    parser.add_argument("--quiet", action="store_true", help="print nothing but warnings and errors")


def parse_point(text: str) -> tuple[float, float]:
    parts = text.replace(" ", "").split(",")
    try:
        x, y = (float(v) for v in parts)
    except ValueError:
        raise CliError(f"--point {text!r}: expected two numbers X,Y") from None
    lim = limits.MAP_COORDINATE
    if not (lim.contains(x) and lim.contains(y)):
        raise CliError(f"--point {text!r}: expected two map coordinates of {lim.describe()}")
    return x, y


def resolve_point(model, point: str | None, group: str | None) -> tuple[tuple[float, float], str]:
    """(point, name for the motion) from --point or --group."""
    if group is not None:
        centres = model.map.group_centres("label")
        if group not in centres:
            raise CliError(f"--group {group!r}: no such group on the map (groups: "
                           f"{', '.join(centres) or 'none'})")
        return centres[group], f"Synth {group}"
    p = parse_point(point)
    return p, f"Synth ({p[0]:+.2f}, {p[1]:+.2f})"


def run(args: argparse.Namespace) -> int:
    out = os.path.abspath(args.out)
    ext = os.path.splitext(out)[1].lower()
    if ext not in OUT_TYPES:
        raise CliError(f"{args.out}: the output must be a .bvh, .blend, .fbx or .glb file")
    if not os.path.isdir(os.path.dirname(out)):
        raise CliError(f"{args.out}: the folder for the output does not exist")
    if os.path.isdir(out):
        raise CliError(f"{args.out}: is a folder, expected a file name for the output")
    probe_writable(args.out)
    outputs = {f"--out {args.out}": out}
    if ext == ".bvh":
        outputs[f"--out {args.out}: its sidecar {bvh_sidecar(args.out)}"] = bvh_sidecar(out)
    refuse_clobber(outputs, [args.model], motion_inputs=False)
    if ext == ".bvh":
        refuse_foreign_sidecar(f"--out {args.out}", out)
    if args.stature is not None:
        limits.STATURE.check(args.stature, "--stature")
    limits.PERCENTILE.check(args.percentile, "--percentile")
    try:
        model = load_model(args.model)
        point, name = resolve_point(model, args.point, args.group)
        target = Manikin.from_stature(args.stature, args.sex, args.percentile)
        layout = core_layout.preset(args.layout) if args.layout else model.default_layout()
        result = synthesize_at(model, point, target, layout, name=name)
    except (SynthesisError, ManikinError) as exc:
        raise CliError(str(exc)) from None
    for w in result.warnings:
        warn("synthesize", w)
    if ext == ".bvh":
        _write_bvh(out, result, target, layout, point)
    elif ext in (".fbx", ".glb"):
        _write_exchange(out, result, target, layout, point)
    else:
        _write_blend(out, result, target, layout, point)
    if not args.quiet:
        ev = ", ".join(f"{k} {v}" for k, v in result.event_frames.items())
        print(f"synthesised '{name}' at ({point[0]:.3f}, {point[1]:.3f}) for a {target.stature:.2f} m "
              f"manikin in {layout.name}: {result.motion.frames} frames at {result.motion.fps:g} fps, "
              f"{len(result.taking_part)} motions took part, predictive variance {result.variance:.3f}")
        print(f"events: {ev}")
        print(f"written: {args.out}")
    return 0


def _write_bvh(out: str, result, target: Manikin, layout, point) -> None:
    from ..core.io.bvh_export import synthesis_sidecar, write_bvh

    # write_bvh writes the BVH and its sidecar as one atomic pair (core.atomic.write_all)
    write_bvh(out, result.motion.positions, result.motion.fps, target,
              synthesis_sidecar(result, target, layout, point))


def _write_exchange(out: str, result, target: Manikin, layout, point) -> None:
    from . import blender_session

    with blender_session():
        from ..blender import export_formats

        try:
            export_formats.export_synthesis(out, result, target, layout, point)
        except export_formats.ExportError as exc:
            raise CliError(str(exc)) from None


def _write_blend(out: str, result, target: Manikin, layout, point) -> None:
    from . import blender_session

    with blender_session() as bpy:
        from ..blender import ops_synthesis

        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        ops_synthesis.scene_for_result(scene, result, target, layout)
        with replacing(out, ".blend") as tmp:
            try:
                bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True)
            finally:
                if os.path.exists(tmp + "1"):  # Blender's backup of the empty placeholder
                    os.unlink(tmp + "1")
