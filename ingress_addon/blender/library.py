"""The motion library: what a library motion is and what it holds (read side, no bpy.ops).

A library motion is an armature action with ``Action.ingress.is_motion`` set (INGRESS_PG_motion,
library_props.py); the scene's library state is ``scene.ingress.library``.  Event frames are 0-based
frame indices of the motion (as in the core and the sidecars); the action's keys and the markers
start at ``frame_start`` (1).  The library's other jobs live beside it, each in one module:

- library_import.py: ``import_motions`` / ``check_files`` / ``remove_motion`` (motions in and out);
- motion_read.py: ``motion_positions`` / ``pose_points`` (joint positions by the core's FK);
- motion_events.py: ``set_event`` / ``redetect_events`` and the events <-> timeline markers sync;
- active_motion.py: ``set_active_motion`` / ``set_motion_offset`` (the motion shown in the scene);
- library_props.py: the property groups and their registration.

This module imports none of them, so each of them can use it.
"""

from __future__ import annotations

import json
from collections.abc import Iterable

import bpy
import numpy as np

from ..core.body.skeleton import EVENTS
from ..core.car import layout as core_layout
from ..core.car.layout import Layout
from ..core.io.units import Offset

SOURCE_PROP = "ingress_source"
"""Custom property on C3D / scene-action motions: JSON of the marker set and joint-centre methods."""
SKELETON_PROP = "ingress_skeleton"
"""Custom property on library armature objects: hash of the skeleton they were built for."""


class LibraryError(ValueError):
    """An import or library operation that cannot be done; the message names the file."""


class _Guard:
    """Set while the add-on itself writes events, so that the update callbacks and the marker
    handlers do not take the write for a user's edit."""

    busy = False


edit_guard = _Guard()


def library_settings(scene: bpy.types.Scene):
    return scene.ingress.library


def is_motion(action) -> bool:
    return action is not None and getattr(action, "ingress", None) is not None and action.ingress.is_motion


def library_actions() -> list[bpy.types.Action]:
    """All library motions in the file, by name."""
    return [a for a in bpy.data.actions if is_motion(a)]


def usable_actions() -> list[bpy.types.Action]:
    """Library motions without problems (the ones training may use)."""
    return [a for a in library_actions() if not a.ingress.problems]


def action_layout(action: bpy.types.Action) -> Layout:
    data = json.loads(action.ingress.layout_json) if action.ingress.layout_json else None
    if not data:
        return next(iter(core_layout.PRESETS.values()))
    return core_layout.from_dict(data, source=f"action '{action.name}'")


def placement_matrix(action: bpy.types.Action) -> np.ndarray:
    return np.array(action.ingress.placement, dtype=float).reshape(4, 4)




def event_frames(action: bpy.types.Action) -> dict[str, int | None]:
    """{event id: 0-based frame or None} of a library motion."""
    stored = {e.name: e.frame for e in action.ingress.events}
    return {e: (stored.get(e, -1) if stored.get(e, -1) >= 0 else None) for e in EVENTS}


def motion_offset(action: bpy.types.Action) -> Offset:
    """The rigid placement correction of a motion (x, y, z metres, yaw degrees)."""
    data = json.loads(action.ingress.conversion_json or "{}")
    return Offset.parse(data.get("offset") or None)


def motion_and_armature(action: bpy.types.Action):
    """(action.ingress, its armature object); LibraryError when it is not a usable library motion."""
    if not is_motion(action):
        raise LibraryError(f"'{getattr(action, 'name', action)}' is not a library motion")
    ob = action.ingress.armature
    if ob is None:
        raise LibraryError(f"motion '{action.name}' has lost its armature")
    return action.ingress, ob


def source_lines(action: bpy.types.Action) -> list[str]:
    """What a C3D trial or scene action came from, for the panel: marker set and hip / knee method,
    or the armature and action (the full record is the `ingress_source` custom property)."""
    try:
        info = json.loads(action.get(SOURCE_PROP, "") or "{}")
    except (TypeError, ValueError):
        return []
    if info.get("source") == "scene action":
        return [f"Scene action '{info.get('action')}' of '{info.get('armature')}' "
                f"({info.get('methods', {}).get('joints', '')})"]
    if not info.get("marker_set"):
        return []
    methods = info.get("methods", {})
    out = [f"C3D: {info['marker_set']} markers"]
    out += [f"{k}: {methods[k]}" for k in ("hip", "knee", "ankle") if k in methods]
    return out


def motions_by_name(names: Iterable[str]) -> list[bpy.types.Action]:
    return [bpy.data.actions[n] for n in names if n in bpy.data.actions and is_motion(bpy.data.actions[n])]


def snapshot_data() -> dict[str, set]:
    """The objects, armatures and actions there are now: what an import or export may add to."""
    return {"objects": set(bpy.data.objects), "armatures": set(bpy.data.armatures),
            "actions": set(bpy.data.actions)}


def remove_new_data(before: dict[str, set]) -> None:
    """Remove every object, armature and action made since ``snapshot_data()`` (a rollback)."""
    for ob in set(bpy.data.objects) - before["objects"]:
        bpy.data.objects.remove(ob, do_unlink=True)
    for arm in set(bpy.data.armatures) - before["armatures"]:
        bpy.data.armatures.remove(arm)
    for act in set(bpy.data.actions) - before["actions"]:
        bpy.data.actions.remove(act)
