"""`convert TRIAL.c3d --out TRIAL.bvh`: a lab trial as the canonical-skeleton BVH the library uses.

With the bpy module, `convert TAKE.fbx|TAKE.glb --out TAKE.bvh` does the same for the animated
armature of a file Blender's own importers read, exactly as *Add Scene Action* takes it (so
`inspect`, `check` and `train` get FBX / glTF motions through the BVH).

The BVH is the one the importer builds from the C3D (core.io.c3d_capture): CMU-style names,
centimetres, Y up, in the lab's own placement (not turned or grounded: the importer does that on
reading, for BVH and C3D alike).  The sidecar ``<out stem>.json`` names the marker set, the
joint-centre method of every joint, the filled gaps and the source file, so the BVH can go to
other tools and still say where it came from; the trial's own sidecar (layout, strategy,
subject, events) is carried over.  Inputs are never overwritten; outputs are written
to a temporary file first and renamed (a failed run leaves nothing half-written).
"""

from __future__ import annotations

import argparse
import json
import os

from ..core.atomic import write_all
from ..core.io.capture import CaptureError, list_motion_files, read_sidecar
from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="TRIAL.c3d",
                        help="C3D files or folders of them; FBX / glTF files (with the bpy module)")
    parser.add_argument(
        "--out",
        required=True,
        metavar="OUT.bvh|FOLDER",
        help="the BVH to write (one input), or a folder (one BVH per trial)",
    )
    parser.add_argument(
        "--marker-map",
        default=None,
        metavar="ROLE=LABEL,...",
        help="marker map for sets that are not recognised (see inspect --help)",
    )
    parser.add_argument("--unit", default=None, help="override POINT:UNITS (mm, cm, m, inch)")
    parser.add_argument(
        "--up",
        default=None,
        type=str.upper,
        choices=("X", "Y", "Z"),
        help="the lab's up axis (detected when omitted)",
    )
    parser.add_argument("--map", dest="joint_map", default=None, metavar="JOINT=BONE,...",
                        help="joint mapping overrides for an FBX / glTF armature's bones")
    parser.add_argument("--force", action="store_true", help="replace existing output files")


SCENE_FORMATS = (".fbx", ".glb", ".gltf")
"""Files read through Blender's own importers (need the bpy module): their animated armature is
taken as Add Scene Action takes it (blender/ops_scene_action.py)."""


def _scene_file_to_bvh(path: str, joint_map: str | None) -> tuple[str, dict]:
    from . import blender_session, require_blender

    name = os.path.basename(path)
    require_blender(f"{name} (an {os.path.splitext(path)[1]} file is read by Blender's importer)")
    with blender_session() as bpy:
        import addon_utils

        from ..blender import library, ops_scene_action

        bpy.ops.wm.read_homefile(use_empty=True)
        ext = os.path.splitext(path)[1].lower()
        addon_utils.enable("io_scene_fbx" if ext == ".fbx" else "io_scene_gltf2", default_set=False)
        try:
            if ext == ".fbx":
                bpy.ops.import_scene.fbx(filepath=os.path.abspath(path))
            else:
                bpy.ops.import_scene.gltf(filepath=os.path.abspath(path))
        except RuntimeError as exc:
            detail = " ".join(str(exc).split())[:160]
            raise CliError(f"{name}: Blender's importer refused it ({detail})") from None
        rigs = [ob for ob in bpy.data.objects if ob.type == "ARMATURE" and ob.animation_data
                and ob.animation_data.action]
        if len(rigs) != 1:
            raise CliError(f"{name}: {len(rigs)} animated armatures in the file (convert takes one)")
        try:
            capture = ops_scene_action.scene_action_capture(bpy.context, rigs[0], overrides=joint_map)
        except (library.LibraryError, ValueError) as exc:
            raise CliError(f"{name}: {exc}") from None
        info = dict(capture.source_info or {})
        info["file"] = os.path.abspath(path)
        return capture.bvh_text, info


def _hip_method(info: dict) -> str:
    methods = info["methods"]
    return (methods.get("hip") or methods.get("hip_l") or "?").split(":")[0]


def run(args: argparse.Namespace) -> int:
    from ..core.io.c3d import C3dError
    from ..core.io.c3d_capture import c3d_to_bvh
    from ..core.io.marker_sets import MarkerSetError

    try:
        files = [f for f in list_motion_files(args.files)]
    except CaptureError as exc:
        raise CliError(str(exc)) from None
    not_c3d = [f for f in files if not f.lower().endswith((".c3d", *SCENE_FORMATS))]
    if not_c3d:
        raise CliError(f"{not_c3d[0]}: not a C3D, FBX or glTF file (convert reads those)")
    to_folder = os.path.isdir(args.out) or len(files) > 1
    if to_folder and not os.path.isdir(args.out):
        raise CliError(f"{args.out}: several trials need an existing output folder")
    if not to_folder and not args.out.lower().endswith(".bvh"):
        raise CliError(f"{args.out}: the output must be a .bvh file or a folder")
    plans = []
    inputs = {os.path.realpath(f) for f in files}
    for path in files:
        out = (
            os.path.join(args.out, os.path.splitext(os.path.basename(path))[0] + ".bvh")
            if to_folder
            else args.out
        )
        side = os.path.splitext(out)[0] + ".json"
        for target in (out, side):
            if os.path.realpath(target) in inputs:
                raise CliError(f"{target}: is an input; choose another --out")
            if os.path.exists(target) and not args.force:
                raise CliError(f"{target}: exists (give --force to replace it)")
        plans.append((path, out, side))
    results = []
    for path, out, side in plans:  # everything is converted before anything is written
        try:  # the trial's own sidecar (layout, strategy, subject, events, marker map) carries over
            own = read_sidecar(path) or {}
        except CaptureError as exc:
            raise CliError(str(exc)) from None
        if path.lower().endswith(SCENE_FORMATS):
            text, info = _scene_file_to_bvh(path, args.joint_map)
            results.append((out, side, text, json.dumps({**own, "source": os.path.abspath(path),
                                                          "converted_by": "ingress_addon convert",
                                                          "scene_action": info}, indent=1) + "\n", info))
            continue
        try:
            text, info = c3d_to_bvh(path, unit=args.unit, up=args.up,
                                    marker_map=args.marker_map or own.get("marker_map") or None)
        except (C3dError, MarkerSetError) as exc:
            raise CliError(str(exc)) from None
        sidecar = {**own, "source": os.path.abspath(path), "converted_by": "ingress_addon convert",
                   "c3d": info}
        results.append((out, side, text, json.dumps(sidecar, indent=1) + "\n", info))
    for out, side, text, side_text, info in results:
        write_all([(out, text.encode("utf-8")), (side, side_text.encode("utf-8"))])  # BVH + sidecar as one
        if "reader" not in info:  # an FBX / glTF armature
            print(f"{out}: armature '{info['armature']}', action '{info['action']}' "
                  f"({info['methods']['joints']}); sidecar {side}")
            continue
        print(
            f"{out}: {info['marker_set']} markers, {info['reader']['frames']} frames at "
            f"{info['reader']['rate']:g} Hz, hip {_hip_method(info)}; sidecar {side}"
        )
    return 0
