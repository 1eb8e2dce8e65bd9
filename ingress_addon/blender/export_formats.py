"""Synthesised motions out as FBX or glTF (.glb) through Blender's own exporters.

The motion is first the add-on's BVH (core.io.bvh_export: the target's skeleton, CMU-style
names), brought in by Blender's BVH importer into a scratch scene, then written by
`export_scene.fbx` / `export_scene.gltf` -- so a game engine, a DCC tool or a viewer gets the
same skeleton and keys the BVH has.  Neither format carries timeline markers, so the events go
in the JSON sidecar beside the file (``<stem>.json``, as for BVH).  Blender's BVH importer works
in the active scene only: the armature it makes there is removed after the export, and the
scene's frame range, rate, selection and active object are put back.  The file is written
beside its final name and renamed at the end (a failed export leaves nothing).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from typing import Any

import addon_utils
import bpy

from ..core.atomic import bvh_sidecar, write_all
from ..core.io.bvh_export import bvh_text
from .library import remove_new_data, snapshot_data

FORMATS = {".fbx": "io_scene_fbx", ".glb": "io_scene_gltf2"}
"""Output extension -> the Blender add-on that writes it."""


class ExportError(ValueError):
    """An export that cannot be done; the message names the file."""


def _import_bvh(bvh_path: str) -> bpy.types.Object:
    before = set(bpy.data.objects)
    bpy.ops.import_anim.bvh(filepath=bvh_path, global_scale=0.01, axis_forward="-Z", axis_up="Y",
                            rotate_mode="NATIVE", frame_start=1, use_fps_scale=False,
                            update_scene_fps=False, update_scene_duration=False, target="ARMATURE")
    new = [ob for ob in set(bpy.data.objects) - before if ob.type == "ARMATURE"]
    if len(new) != 1:
        raise ExportError(f"{os.path.basename(bvh_path)}: Blender's BVH importer made no armature")
    return new[0]


def export_motion(path: str | os.PathLike, positions, fps: float, target, sidecar: dict[str, Any],
                  name: str = "Synthesis") -> str:
    """Write a (F, joints, 3) motion on `target`'s skeleton as .fbx or .glb (+ sidecar); the path."""
    path = os.path.abspath(os.fspath(path))
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise ExportError(f"{path}: the output must be one of {', '.join(FORMATS)}")
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise ExportError(f"{path}: the folder does not exist")
    addon_utils.enable(FORMATS[ext], default_set=False)
    work = tempfile.mkdtemp(prefix="ingress-export-")
    stem = os.path.splitext(os.path.basename(path))[0]
    bvh_path = os.path.join(work, f"{name}.bvh")
    with open(bvh_path, "w", encoding="ascii") as fh:
        fh.write(bvh_text(positions, fps, target))
    before = snapshot_data()
    context = bpy.context
    scene, view_layer = context.scene, context.view_layer
    state = (scene.frame_start, scene.frame_end, scene.frame_current, scene.render.fps,
             scene.render.fps_base, view_layer.objects.active,
             [ob for ob in view_layer.objects if ob.select_get()])
    tmp = os.path.join(work, f"{stem}{ext}")  # the exporter's file, moved into place with its sidecar
    try:
        if context.mode != "OBJECT" and view_layer.objects.active is not None:
            bpy.ops.object.mode_set(mode="OBJECT")
        ob = _import_bvh(bvh_path)  # (Blender's importer works in the active scene only)
        scene.render.fps = max(1, int(round(fps)))
        scene.render.fps_base = scene.render.fps / fps
        scene.frame_start, scene.frame_end = 1, len(positions)
        for other in view_layer.objects:
            other.select_set(other == ob)
        view_layer.objects.active = ob
        if ext == ".fbx":
            bpy.ops.export_scene.fbx(filepath=tmp, use_selection=True, object_types={"ARMATURE"},
                                     add_leaf_bones=False, bake_anim=True, bake_anim_use_all_actions=False,
                                     bake_anim_use_nla_strips=False, check_existing=False)
        else:
            bpy.ops.export_scene.gltf(filepath=tmp, export_format="GLB", use_selection=True,
                                      export_animations=True, check_existing=False)
        if not os.path.isfile(tmp):
            raise ExportError(f"{path}: Blender's exporter wrote nothing")
        with open(tmp, "rb") as fh:
            data = fh.read()
        side_text = json.dumps(sidecar, indent=1, default=_json_default) + "\n"
        write_all([(path, data), (bvh_sidecar(path), side_text.encode("utf-8"))])
    finally:
        shutil.rmtree(work, ignore_errors=True)
        remove_new_data(before)
        start, end, current, rate, base, active, selected = state
        scene.frame_start, scene.frame_end, scene.render.fps, scene.render.fps_base = start, end, rate, base
        scene.frame_set(current)
        for other in view_layer.objects:
            other.select_set(other in selected)
        if active is not None and active.name in view_layer.objects:
            view_layer.objects.active = active
    return path


def _json_default(v: Any) -> Any:
    from ..core.io.bvh_export import _json_default as core_default

    return core_default(v)


def export_synthesis(path: str, result, target, layout, point) -> str:
    """A core SynthesisResult as .fbx / .glb with the same sidecar as its BVH export."""
    from ..core.io.bvh_export import synthesis_sidecar as sidecar

    return export_motion(path, result.motion.positions, result.motion.fps, target,
                         sidecar(result, target, layout, point),
                         name=result.motion.name.replace(" ", "_") or "Synthesis")
