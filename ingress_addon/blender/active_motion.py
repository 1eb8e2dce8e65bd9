"""The motion shown in the scene: on its armature, placed, with the scene's frame rate, range and
markers (``set_active_motion``), and its placement relative to the door (``set_motion_offset``).
"""

from __future__ import annotations

import json

import bpy
from mathutils import Matrix

from ..core.io.units import Offset
from ..core.io.units import placement_matrix as core_placement
from . import compat
from .library import library_actions, library_settings, motion_and_armature, placement_matrix
from .motion_events import redetect_events, sync_markers_from_events


def set_active_motion(scene: bpy.types.Scene, action: bpy.types.Action) -> None:
    """Show a motion: on its armature, placed, with the scene's frame rate, range and markers.

    The library's other armatures are hidden (viewport and render), so that one person gets into
    the car at a time; the user's own objects are not touched.
    """
    ing, ob = motion_and_armature(action)
    for other in {a.ingress.armature for a in library_actions()} - {ob, None}:
        other.hide_viewport = other.hide_render = True
    ob.hide_viewport = ob.hide_render = False
    compat.assign_action(ob, action)
    ob.matrix_world = Matrix(placement_matrix(action).tolist())
    fps = ing.fps
    if fps > 0:
        scene.render.fps = max(1, int(round(fps)))
        scene.render.fps_base = scene.render.fps / fps
    scene.frame_start = ing.frame_start
    scene.frame_end = ing.frame_start + max(ing.frames - 1, 0)
    library_settings(scene).active_action = action
    sync_markers_from_events(scene)


def set_motion_offset(action: bpy.types.Action, offset, redetect: bool = True):
    """Change one motion's placement relative to the door (replaces its offset; facing and ground
    stay as detected) and detect its events again (they depend on the door plane)."""
    offset = Offset.parse(offset)
    ing = action.ingress
    conv = json.loads(ing.conversion_json or "{}")
    conv["offset"] = [offset.x, offset.y, offset.z, offset.yaw]
    matrix = core_placement(int(conv.get("facing_turns", 0)), float(conv.get("ground_shift", 0.0)), offset)
    ing.conversion_json = json.dumps(conv)
    ing.placement = tuple(matrix.ravel())
    for scene in bpy.data.scenes:
        if hasattr(scene, "ingress") and scene.ingress.library.active_action == action and ing.armature:
            ing.armature.matrix_world = Matrix(matrix.tolist())
    return redetect_events(action) if redetect else None
