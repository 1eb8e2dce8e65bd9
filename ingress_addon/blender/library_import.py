"""Motions into and out of the library: ``import_motions``, ``check_files``, ``remove_motion``.

``import_motions(context_or_scene, paths, layout=None, unit=None, up=None, offset=None, ...)`` ->
list of new actions.  Every file is first read and checked by the core (parse, skeleton mapping,
units, sidecar, events): one bad file raises LibraryError naming it and nothing is imported.  Then
Blender's own BVH importer builds armature + action per file; a file whose skeleton (names,
hierarchy, channels, offsets in metres, up axis) is already in the library reuses that armature (the
new armature is deleted, its action kept).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence

import bpy
from mathutils import Matrix

from ..core.body.skeleton import EVENTS
from ..core.car import layout as core_layout
from ..core.car.layout import Layout
from ..core.feature.events import check_events
from ..core.io.capture import Capture, CaptureError, list_motion_files, load_capture
from ..core.map.training import check_event_source, chosen_events
from . import compat
from .active_motion import set_active_motion
from .library import (
    SKELETON_PROP,
    SOURCE_PROP,
    LibraryError,
    library_actions,
    placement_matrix,
    remove_new_data,
    snapshot_data,
)
from .motion_events import event_markers, store_detection


def _scene_of(context_or_scene) -> bpy.types.Scene:
    if isinstance(context_or_scene, bpy.types.Scene):
        return context_or_scene
    scene = getattr(context_or_scene, "scene", None)
    if scene is None:
        raise LibraryError("no scene to import into")
    return scene


def _skeleton_hash(capture: Capture) -> str:
    """Which armature a capture plays on: one per subject and skeleton (names, hierarchy, channels,
    offsets in metres, up axis); captures without a subject share armatures by skeleton alone."""
    key = (capture.clip.skeleton_key(scale=capture.conversion.scale), capture.conversion.up, capture.subject)
    return hashlib.sha1(repr(key).encode()).hexdigest()[:16]


def armature_name(capture: Capture) -> str:
    """Name of a new armature: after its subject ("F05 rig"), else after the first clip on it."""
    return f"{capture.subject or capture.clip.name} rig"


def _find_armature(key: str) -> bpy.types.Object | None:
    for ob in bpy.data.objects:
        if ob.type == "ARMATURE" and ob.get(SKELETON_PROP) == key:
            return ob
    return None


def _enable_bvh_importer() -> None:
    import addon_utils

    loaded_default, loaded_state = addon_utils.check("io_anim_bvh")
    if not loaded_state:
        addon_utils.enable("io_anim_bvh", default_set=True)


def _import_one(context, capture: Capture) -> tuple[bpy.types.Object, bpy.types.Action]:
    before = snapshot_data()
    up = capture.conversion.up
    forward, up_axis = ("-Z", "Y") if up == "Y" else ("Y", "Z")
    bvh_path, tmp_dir = capture.path, None
    if capture.bvh_text is not None:  # a C3D trial or a scene action: its canonical-skeleton BVH
        import shutil
        import tempfile

        tmp_dir = tempfile.mkdtemp(prefix="ingress-bvh-")
        bvh_path = os.path.join(tmp_dir, capture.clip.name + ".bvh")
        with open(bvh_path, "w", encoding="ascii") as fh:
            fh.write(capture.bvh_text)
    try:
        result = bpy.ops.import_anim.bvh(
            filepath=bvh_path, global_scale=capture.conversion.scale, axis_forward=forward,
            axis_up=up_axis, rotate_mode="NATIVE", frame_start=1, use_fps_scale=False,
            update_scene_fps=False, update_scene_duration=False, use_cyclic=False, target="ARMATURE",
        )
    except Exception as exc:
        remove_new_data(before)
        raise LibraryError(f"{capture.file_name}: Blender's BVH importer failed ({exc})") from None
    finally:
        if tmp_dir is not None:
            shutil.rmtree(tmp_dir, ignore_errors=True)
    new_objects = [ob for ob in set(bpy.data.objects) - before["objects"] if ob.type == "ARMATURE"]
    new_actions = list(set(bpy.data.actions) - before["actions"])
    if "FINISHED" not in result or len(new_objects) != 1 or len(new_actions) != 1:
        remove_new_data(before)
        raise LibraryError(f"{capture.file_name}: Blender's BVH importer made no armature/action")
    return new_objects[0], new_actions[0]


def _context_for(scene: bpy.types.Scene):
    """A context override dict for running the BVH importer in `scene` (None: use as is)."""
    ctx = bpy.context
    if ctx.scene == scene:
        return None
    view_layer = scene.view_layers[0]
    return {"scene": scene, "view_layer": view_layer, "collection": scene.collection}


def _sidecar_events(capture: Capture, events: str):
    """An EventResult from the file's sidecar when asked for (core.map.training.chosen_events, as
    ``train --events``), else None (the detection is kept); a missing or out-of-range sidecar event
    is a problem, as after a hand edit."""
    chosen = chosen_events(capture, events)
    if not chosen.from_sidecar:
        return None
    from ..core.feature.events import EventResult

    frames = chosen.frames
    problems = [f"{capture.file_name}: {p}" for p in chosen.problems]
    problems += check_events(frames, capture.clip.frames)
    return EventResult(frames, {e: 1.0 for e in EVENTS if frames[e] is not None}, problems,
                       fps=capture.clip.fps)


def _fill_metadata(action: bpy.types.Action, ob: bpy.types.Object, capture: Capture, key: str,
                   strategy: str | None, events: str = "detect") -> None:
    conv = capture.conversion
    ing = action.ingress
    ing.is_motion = True
    ing.source_file = capture.path
    ing.fps = capture.clip.fps
    ing.frames = capture.clip.frames
    ing.frame_start = 1
    ing.strategy = strategy if strategy else capture.strategy
    ing.subject = capture.subject
    ing.layout_name = capture.layout.name
    ing.layout_json = json.dumps(capture.layout.to_dict())
    ing.layout_source = capture.layout_source
    ing.unit = conv.unit
    ing.scale = conv.scale
    ing.up = conv.up
    ing.stature = conv.stature
    ing.conversion_json = json.dumps(conv.to_dict())
    ing.mapping_json = capture.mapping.to_json()
    ing.placement = tuple(conv.placement.ravel())
    ing.skeleton_key = key
    ing.armature = ob
    ing.warnings = "\n".join(capture.warnings)
    if capture.source_info is not None:  # C3D / scene action: marker set and joint-centre methods
        action[SOURCE_PROP] = json.dumps(capture.source_info)
    store_detection(action, _sidecar_events(capture, events) or capture.events)


def check_files(paths, *, layout=None, unit=None, up=None, offset=None, overrides=None,
                facing="auto", marker_map=None) -> list[Capture]:
    """Read and check every file with the core; LibraryError naming the first bad one."""
    try:
        files = list_motion_files(paths)
        return [load_capture(p, layout=layout, unit=unit, up=up, offset=offset, overrides=overrides,
                             facing=facing, marker_map=marker_map) for p in files]
    except CaptureError as exc:
        raise LibraryError(str(exc)) from None


def import_motions(
    context_or_scene,
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    layout: Layout | None = None,
    unit: str | float | None = None,
    up: str | None = None,
    offset=None,
    *,
    overrides: dict[str, str] | str | None = None,
    strategy: str | None = None,
    facing: str = "auto",
    activate: bool = True,
    events: str = "detect",
    progress=None,
    marker_map: str | None = None,
    captures: list[Capture] | None = None,
) -> list[bpy.types.Action]:
    """Import motion files (or folders of them) into the library; returns the new actions.

    All files are checked before anything is created: a bad file raises LibraryError naming it
    and leaves bpy.data as it was.  layout: used for files without a sidecar layout (default:
    the scene's layout).  unit / up: None to detect.  offset: (x, y, z[, yaw]) placement fix
    for every file.  strategy: a label for all of them (default: the sidecar's, if any).
    events: ``detect`` (default), ``sidecar`` (each file's sidecar events, as ``train --events
    sidecar``: what an exported synthesis carries) or ``auto`` (the sidecar's when it gives all 8).
    progress: optional ``progress(done, total)`` called as files are checked (first half of the
    count) and imported (second half).
    """
    try:
        check_event_source(events)
    except ValueError as exc:
        raise LibraryError(str(exc)) from None
    scene = _scene_of(context_or_scene)
    if layout is None and hasattr(scene, "ingress"):
        from . import props

        try:
            layout = props.layout_from_scene(scene)
        except core_layout.LayoutError as exc:
            raise LibraryError(str(exc)) from None
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    if captures is None:  # (captures given: already read and checked, e.g. scene actions)
        captures = check_files(list(paths), layout=layout, unit=unit, up=up, offset=offset,
                               overrides=overrides, facing=facing, marker_map=marker_map)
    total = 2 * len(captures)
    if progress is not None:
        progress(len(captures), total)
    _enable_bvh_importer()

    override = _context_for(scene)
    ctx = bpy.context
    view_layer = override["view_layer"] if override else ctx.view_layer
    prev_active = view_layer.objects.active
    prev_selected = [ob for ob in view_layer.objects if ob.select_get()]
    prev_frame = scene.frame_current
    prev_mode = ctx.mode
    if prev_mode != "OBJECT" and prev_active is not None:
        bpy.ops.object.mode_set(mode="OBJECT")
    before = snapshot_data()
    created: list[bpy.types.Action] = []
    touched: dict[bpy.types.Object, tuple] = {}  # existing armatures: (action, slot, matrix) to restore
    last_for_rig: dict[bpy.types.Object, bpy.types.Action] = {}
    try:
        for capture in captures:
            key = _skeleton_hash(capture)
            if override:
                with ctx.temp_override(**override):
                    ob, action = _import_one(bpy.context, capture)
            else:
                ob, action = _import_one(ctx, capture)
            action.use_fake_user = True
            existing = _find_armature(key)
            if existing is not None and existing != ob:
                if existing not in touched and existing in before["objects"]:
                    adt = existing.animation_data
                    touched[existing] = (adt.action if adt else None, compat.action_slot(existing),
                                         existing.matrix_world.copy())
                data = ob.data
                bpy.data.objects.remove(ob, do_unlink=True)
                if data.users == 0:
                    bpy.data.armatures.remove(data)
                ob = existing
            else:
                ob[SKELETON_PROP] = key
                ob.name = armature_name(capture)
            action.name = capture.clip.name
            _fill_metadata(action, ob, capture, key, strategy, events)
            # no action on the rigs while importing: Blender's importer updates the view layer
            # several times per file, and every animated rig in the scene would be evaluated
            if ob.animation_data is not None and ob.animation_data.action is not None:
                ob.animation_data.action = None
            last_for_rig[ob] = action
            created.append(action)
            if progress is not None:
                progress(len(captures) + len(created), total)
        for ob, action in last_for_rig.items():
            compat.assign_action(ob, action)
            ob.matrix_world = Matrix(placement_matrix(action).tolist())
    except Exception:
        remove_new_data(before)
        for ob, (action, slot, matrix) in touched.items():
            compat.restore_action(ob, action, slot)
            ob.matrix_world = matrix
        raise
    finally:
        scene.frame_current = prev_frame
        for ob in view_layer.objects:
            ob.select_set(ob in prev_selected)
        if prev_active is not None and prev_active.name in view_layer.objects:
            view_layer.objects.active = prev_active
    if activate and created:
        set_active_motion(scene, created[-1])
    return created


def remove_motion(action: bpy.types.Action, scene: bpy.types.Scene | None = None) -> None:
    """Delete a motion; its armature goes too when no other motion uses it."""
    ob = action.ingress.armature
    for sc in bpy.data.scenes:
        if hasattr(sc, "ingress") and sc.ingress.library.active_action == action:
            sc.ingress.library.active_action = None
            for m in event_markers(sc):
                sc.timeline_markers.remove(m)
    bpy.data.actions.remove(action)
    if ob is not None and not any(a.ingress.armature == ob for a in library_actions()):
        data = ob.data
        bpy.data.objects.remove(ob, do_unlink=True)
        if data is not None and data.users == 0:
            bpy.data.armatures.remove(data)
