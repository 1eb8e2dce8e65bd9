"""The motion library: captured motions as armature actions with their metadata and events.

Public API (used by the import operators, the batch CLI and the tests):

- `import_motions(context_or_scene, paths, layout=None, unit=None, up=None, offset=None, ...)`
  -> list of new actions.  Every file is first read and checked by the core (parse, skeleton
  mapping, units, sidecar, events): one bad file raises LibraryError naming it and nothing is
  imported.  Then Blender's own BVH importer builds armature + action per file; a file whose
  skeleton (names, hierarchy, channels, offsets in metres, up axis) is already in the library
  reuses that armature (the new armature is deleted, its action kept).
- `library_actions()`, `usable_actions()`, `is_motion(action)`
- `set_active_motion(scene, action)`: puts the action on its armature, places the armature
  (`placement` matrix: facing, ground, offset), sets the scene's frame rate and range and
  mirrors the events to timeline markers.
- `motion_positions(action)` -> core Motion (metres, Z up) from the action's F-curves by the core's
  forward kinematics (core/body/kinematics.py, the same code as for BVH files): equal to the core's own
  conversion of the file (tests: 1e-4 m).
- `event_frames(action)`, `set_event(action, event, frame)`, `redetect_events(action)`
- `sync_markers_from_events(scene)`, `sync_events_from_markers(scene)`: the active motion's
  events <-> scene markers named "E1 first foot off ground" ... "E8 ...".  Moving or renaming
  a marker changes the event (module-level handlers and an interactive timer call the sync).

Per-action data lives in `Action.ingress` (INGRESS_PG_motion, saved with the .blend); the
scene's library state in `scene.ingress.library` (INGRESS_PG_library).  Event frames are
0-based frame indices of the motion (as in the core and the sidecars); the action's keys and
the markers start at `frame_start` (1).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterable, Sequence

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)
from mathutils import Matrix

from ..core.body import kinematics
from ..core.body.skeleton import EVENT_LABELS, EVENTS, JOINTS, Motion
from ..core.car import layout as core_layout
from ..core.car.layout import Layout
from ..core.feature.events import check_events, detect_events
from ..core.io.capture import Capture, CaptureError, list_motion_files, load_capture
from ..core.io.units import Offset
from ..core.io.units import placement_matrix as core_placement
from ..core.map.training import check_event_source, chosen_events

MARKER_PATTERN = re.compile(r"^\s*E([1-8])(?![0-9])")
SOURCE_PROP = "ingress_source"
"""Custom property on C3D / scene-action motions: JSON of the marker set and joint-centre methods."""
SKELETON_PROP = "ingress_skeleton"
"""Custom property on library armature objects: hash of the skeleton they were built for."""


class LibraryError(ValueError):
    """An import or library operation that cannot be done; the message names the file."""


def marker_name(event: str) -> str:
    """Timeline marker name of an event: "E1 first foot off ground"."""
    number, text = EVENT_LABELS[event].split(" ", 1)
    return f"E{number} {text}"


# Property groups ---------------------------------------------------------------------------------

def _on_event_frame(self, context) -> None:
    action = self.id_data
    if isinstance(action, bpy.types.Action) and not _guard.busy:
        _guard.busy = True
        try:
            self.edited = True
        finally:
            _guard.busy = False
        _after_event_change(action, edited=True)


class INGRESS_PG_event(bpy.types.PropertyGroup):
    """One keyframe event of a motion (name = event id)"""

    __annotations__ = {
        "frame": IntProperty(name="Frame", description="Frame of the event in the motion, from 0 "
                             "(-1: missing)", default=-1, min=-1, update=_on_event_frame),
        "detected": IntProperty(name="Detected", description="Frame found by the detector (-1: none)",
                                default=-1, min=-1),
        "confidence": FloatProperty(name="Confidence", description="Detector confidence, 0 to 1",
                                    default=0.0, min=0.0, max=1.0),
        "edited": BoolProperty(name="Edited", description="Set by hand (marker or value), not detected",
                               default=False),
    }


def _flagged(self) -> bool:
    return bool(self.problems)


class INGRESS_PG_motion(bpy.types.PropertyGroup):
    """Ingress metadata of an action: source, frame rate, layout, strategy, events and flags"""

    __annotations__ = {
        "is_motion": BoolProperty(name="Library Motion", default=False,
                                  description="This action is a motion of the ingress library"),
        "source_file": StringProperty(name="Source File", subtype="FILE_PATH",
                                      description="File the motion was imported from"),
        "fps": FloatProperty(name="Frame Rate", description="Frames per second of the capture",
                             default=60.0, min=0.0),
        "frames": IntProperty(name="Frames", description="Number of frames", default=0, min=0),
        "frame_start": IntProperty(name="First Frame", default=1,
                                   description="Action frame of the motion's first frame"),
        "strategy": StringProperty(name="Strategy", description="Strategy label, e.g. head first / hips "
                                   "first (optional; colours the map)"),
        "subject": StringProperty(name="Subject", description="Person captured"),
        "layout_name": StringProperty(name="Layout", description="Car layout the motion was captured in"),
        "layout_json": StringProperty(name="Layout Record", description="The layout, JSON (metres)"),
        "layout_source": StringProperty(name="Layout Source", description="sidecar, given or default"),
        "unit": StringProperty(name="Unit", description="Length unit of the file"),
        "scale": FloatProperty(name="Scale", description="Metres per file unit", default=1.0),
        "up": StringProperty(name="Up Axis", description="Up axis of the file"),
        "stature": FloatProperty(name="Standing Height", description="Standing height of the skeleton",
                                 unit="LENGTH", subtype="DISTANCE"),
        "conversion_json": StringProperty(name="Conversion", description="Unit, axes and placement, JSON"),
        "mapping_json": StringProperty(name="Mapping", description="Skeleton mapping, JSON"),
        "placement": FloatVectorProperty(name="Placement", size=16, default=tuple(np.eye(4).ravel()),
                                         description="Armature placement (row-major 4x4): facing, "
                                         "ground and offset"),
        "skeleton_key": StringProperty(name="Skeleton", description="Hash of the skeleton"),
        "armature": PointerProperty(type=bpy.types.Object, name="Armature",
                                    description="Armature object this motion plays on"),
        "events": CollectionProperty(type=INGRESS_PG_event),
        "event_version": IntProperty(name="Event Version", default=0, min=0,
                                     description="Counts every change of the events"),
        "problems": StringProperty(name="Problems", description="Why the motion is flagged (one per "
                                   "line); flagged motions are kept out of training"),
        "warnings": StringProperty(name="Warnings", description="Import warnings, one per line"),
        "flagged": BoolProperty(name="Flagged", get=_flagged,
                                description="Missing or implausible events: kept out of training"),
    }


def _get_active_index(self) -> int:
    action = self.active_action
    return bpy.data.actions.find(action.name) if action is not None else -1


def _set_active_index(self, value: int) -> None:
    actions = bpy.data.actions
    if 0 <= value < len(actions) and is_motion(actions[value]) and actions[value] != self.active_action:
        set_active_motion(self.id_data, actions[value])


def _on_markers_enabled(self, context) -> None:
    sync_markers_from_events(self.id_data)


class INGRESS_PG_library(bpy.types.PropertyGroup):
    """The scene's motion library state: the active motion"""

    __annotations__ = {
        "active_action": PointerProperty(type=bpy.types.Action, name="Active Motion",
                                         description="Motion shown on its armature, with its events "
                                         "as timeline markers"),
        "active_index": IntProperty(name="Active Motion Index", min=-1, get=_get_active_index,
                                    set=_set_active_index,
                                    description="Index of the active motion in the action list (for the "
                                    "sidebar list; setting it shows that motion)"),
        "markers_enabled": BoolProperty(name="Event Markers", default=True, update=_on_markers_enabled,
                                        description="Mirror the active motion's events to timeline markers"),
    }


class _Guard:
    busy = False


_guard = _Guard()


# Helpers -------------------------------------------------------------------------------------------

def _scene_of(context_or_scene) -> bpy.types.Scene:
    if isinstance(context_or_scene, bpy.types.Scene):
        return context_or_scene
    scene = getattr(context_or_scene, "scene", None)
    if scene is None:
        raise LibraryError("no scene to import into")
    return scene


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


def _assign_action(ob: bpy.types.Object, action: bpy.types.Action) -> None:
    adt = ob.animation_data or ob.animation_data_create()
    adt.action = action
    if hasattr(adt, "action_slot") and len(getattr(action, "slots", ())) and adt.action_slot is None:
        adt.action_slot = action.slots[0]


def action_fcurves(action: bpy.types.Action) -> list:
    """The action's F-curves on every Blender version (legacy list, or slotted channel bags)."""
    layers = getattr(action, "layers", None)
    if layers is not None and len(layers):
        out = []
        for layer in layers:
            for strip in layer.strips:
                for bag in getattr(strip, "channelbags", ()):
                    out.extend(bag.fcurves)
        return out
    fcurves = getattr(action, "fcurves", None)
    return list(fcurves) if fcurves is not None else []


# Events <-> properties ------------------------------------------------------------------------------

def event_frames(action: bpy.types.Action) -> dict[str, int | None]:
    """{event id: 0-based frame or None} of a library motion."""
    stored = {e.name: e.frame for e in action.ingress.events}
    return {e: (stored.get(e, -1) if stored.get(e, -1) >= 0 else None) for e in EVENTS}


def _store_detection(action: bpy.types.Action, result) -> None:
    ing = action.ingress
    _guard.busy = True
    try:
        ing.events.clear()
        for e in EVENTS:
            item = ing.events.add()
            item.name = e
            frame = result.frames.get(e)
            item.frame = -1 if frame is None else int(frame)
            item.detected = item.frame
            item.confidence = float(result.confidence.get(e, 0.0))
            item.edited = False
    finally:
        _guard.busy = False
    ing.problems = "\n".join(result.problems)
    ing.event_version += 1


def _after_event_change(action: bpy.types.Action, edited: bool) -> None:
    ing = action.ingress
    ing.problems = "\n".join(check_events(event_frames(action), ing.frames))
    ing.event_version += 1
    for scene in bpy.data.scenes:
        if hasattr(scene, "ingress") and scene.ingress.library.active_action == action:
            sync_markers_from_events(scene)


def set_event(action: bpy.types.Action, event: str, frame: int | None) -> None:
    """Set one event by hand (None: missing); re-checks the order and updates the markers."""
    if event not in EVENTS:
        raise LibraryError(f"unknown event {event!r}; known: {', '.join(EVENTS)}")
    ing = action.ingress
    items = {e.name: e for e in ing.events}
    item = items.get(event)
    _guard.busy = True
    try:
        if item is None:
            item = ing.events.add()
            item.name = event
        item.frame = -1 if frame is None else max(0, min(int(frame), max(ing.frames - 1, 0)))
        item.edited = True
    finally:
        _guard.busy = False
    _after_event_change(action, edited=True)


def redetect_events(action: bpy.types.Action, layout: Layout | None = None):
    """Detect the events again from the action's own poses (drops hand edits)."""
    if layout is not None:
        action.ingress.layout_json = json.dumps(layout.to_dict())
        action.ingress.layout_name = layout.name
    result = detect_events(motion_positions(action), action_layout(action))
    _store_detection(action, result)
    for scene in bpy.data.scenes:
        if hasattr(scene, "ingress") and scene.ingress.library.active_action == action:
            sync_markers_from_events(scene)
    return result


def motion_offset(action: bpy.types.Action) -> Offset:
    """The rigid placement correction of a motion (x, y, z metres, yaw degrees)."""
    data = json.loads(action.ingress.conversion_json or "{}")
    return Offset.parse(data.get("offset") or None)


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


# Markers --------------------------------------------------------------------------------------------

def _event_markers(scene: bpy.types.Scene) -> list:
    return [m for m in scene.timeline_markers if MARKER_PATTERN.match(m.name)]


def sync_markers_from_events(scene: bpy.types.Scene) -> None:
    """Replace the scene's event markers by the active motion's events."""
    lib = library_settings(scene)
    markers = scene.timeline_markers
    for m in _event_markers(scene):
        markers.remove(m)
    action = lib.active_action
    if not is_motion(action) or not lib.markers_enabled:
        return
    start = action.ingress.frame_start
    for e, frame in event_frames(action).items():
        if frame is not None:
            markers.new(marker_name(e), frame=start + frame)


def _markers_state(scene: bpy.types.Scene) -> dict[str, list[int]]:
    found: dict[str, list[int]] = {}
    for m in _event_markers(scene):
        k = int(MARKER_PATTERN.match(m.name).group(1))
        found.setdefault(EVENTS[k - 1], []).append(m.frame)
    return found


def sync_events_from_markers(scene: bpy.types.Scene) -> bool:
    """Read the active motion's events back from the markers; True when something changed.

    A marker named "E<k> ..." gives event k its frame (so renaming a marker re-assigns it); an
    event without a marker becomes missing; two markers for one event are a problem.
    """
    lib = library_settings(scene)
    action = lib.active_action
    if not is_motion(action) or not lib.markers_enabled or _guard.busy:
        return False
    state = _markers_state(scene)
    start = action.ingress.frame_start
    current = event_frames(action)
    changed = False
    doubles = []
    _guard.busy = True
    try:
        items = {e.name: e for e in action.ingress.events}
        for e in EVENTS:
            frames = state.get(e, [])
            if len(frames) > 1:
                doubles.append(e)
                if current[e] is not None and current[e] + start in frames:
                    continue
            new = None if not frames else frames[0] - start
            if new is not None:
                new = max(0, min(new, max(action.ingress.frames - 1, 0)))
            if new != current[e]:
                item = items.get(e)
                if item is None:
                    item = action.ingress.events.add()
                    item.name = e
                item.frame = -1 if new is None else new
                item.edited = True
                changed = True
    finally:
        _guard.busy = False
    problems = check_events(event_frames(action), action.ingress.frames)
    problems += [f"two markers for {marker_name(e)}" for e in doubles]
    text = "\n".join(problems)
    if changed or text != action.ingress.problems:
        action.ingress.problems = text
        if changed:
            action.ingress.event_version += 1
    return changed


@persistent
def _on_depsgraph_update(scene, depsgraph=None) -> None:
    if hasattr(scene, "ingress") and not _guard.busy:
        sync_events_from_markers(scene)


@persistent
def _on_frame_change(scene, depsgraph=None) -> None:
    if hasattr(scene, "ingress") and not _guard.busy:
        sync_events_from_markers(scene)


@persistent
def _on_save_pre(*_args) -> None:
    for scene in bpy.data.scenes:
        if hasattr(scene, "ingress"):
            sync_events_from_markers(scene)


def _marker_timer() -> float:
    """Interactive sessions: catch marker drags, which send no depsgraph update."""
    try:
        for scene in bpy.data.scenes:
            if hasattr(scene, "ingress"):
                sync_events_from_markers(scene)
    except Exception:  # never let a timer die with an error dialog every half second
        pass
    return 0.5


_HANDLERS = (
    ("depsgraph_update_post", _on_depsgraph_update),
    ("frame_change_post", _on_frame_change),
    ("save_pre", _on_save_pre),
)


# Active motion and poses --------------------------------------------------------------------------

def _motion_and_armature(action: bpy.types.Action):
    """(action.ingress, its armature object); LibraryError when it is not a usable library motion."""
    if not is_motion(action):
        raise LibraryError(f"'{getattr(action, 'name', action)}' is not a library motion")
    ob = action.ingress.armature
    if ob is None:
        raise LibraryError(f"motion '{action.name}' has lost its armature")
    return action.ingress, ob


def set_active_motion(scene: bpy.types.Scene, action: bpy.types.Action) -> None:
    """Show a motion: on its armature, placed, with the scene's frame rate, range and markers.

    The library's other armatures are hidden (viewport and render), so that one person gets into
    the car at a time; the user's own objects are not touched.
    """
    ing, ob = _motion_and_armature(action)
    for other in {a.ingress.armature for a in library_actions()} - {ob, None}:
        other.hide_viewport = other.hide_render = True
    ob.hide_viewport = ob.hide_render = False
    _assign_action(ob, action)
    ob.matrix_world = Matrix(placement_matrix(action).tolist())
    fps = ing.fps
    if fps > 0:
        scene.render.fps = max(1, int(round(fps)))
        scene.render.fps_base = scene.render.fps / fps
    scene.frame_start = ing.frame_start
    scene.frame_end = ing.frame_start + max(ing.frames - 1, 0)
    library_settings(scene).active_action = action
    sync_markers_from_events(scene)


_PATH = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(location|rotation_euler|rotation_quaternion|'
                   r'scale|rotation_axis_angle)$')


def _curve_values(fc, frames: np.ndarray) -> np.ndarray:
    kp = fc.keyframe_points
    n = len(kp)
    if n == len(frames) and n:
        co = np.empty(2 * n, dtype=np.float64)
        kp.foreach_get("co", co)
        co = co.reshape(n, 2)
        if np.allclose(co[:, 0], frames) and not len(fc.modifiers):
            return co[:, 1]
    return np.array([fc.evaluate(float(f)) for f in frames])


def pose_points(ob: bpy.types.Object, action: bpy.types.Action, frames: np.ndarray) -> dict[str, np.ndarray]:
    """Armature-space heads and tails of every bone under `action`, by numpy FK: {name: (F, 3)},
    tails as "<bone> (end)"."""
    arm = ob.data
    curves: dict[tuple[str, str], dict[int, object]] = {}
    for fc in action_fcurves(action):
        m = _PATH.match(fc.data_path)
        if m:
            bone = m.group(1).replace('\\"', '"').replace("\\\\", "\\")
            curves.setdefault((bone, m.group(2)), {})[fc.array_index] = fc
    n = len(frames)
    ordered = list(arm.bones)
    index = {bone.name: i for i, bone in enumerate(ordered)}
    parents = [index[b.parent.name] if b.parent is not None else -1 for b in ordered]
    local_lin = np.empty((n, len(ordered), 3, 3))
    local_trans = np.empty((n, len(ordered), 3))
    for i, bone in enumerate(ordered):
        name = bone.name
        pb = ob.pose.bones[name]
        loc = curves.get((name, "location"), {})
        location = np.stack([_curve_values(loc[k], frames) if k in loc else np.full(n, pb.location[k])
                             for k in range(3)], 1)
        mode = pb.rotation_mode
        if mode == "QUATERNION":
            qc = curves.get((name, "rotation_quaternion"), {})
            q = np.stack([_curve_values(qc[k], frames) if k in qc else np.full(n, pb.rotation_quaternion[k])
                          for k in range(4)], 1)
            rot = kinematics.quaternion_matrices(q)
        elif mode == "AXIS_ANGLE":
            raise LibraryError(f"bone {name!r}: axis-angle rotation is not supported")
        else:
            ec = curves.get((name, "rotation_euler"), {})
            e = np.stack([_curve_values(ec[k], frames) if k in ec else np.full(n, pb.rotation_euler[k])
                          for k in range(3)], 1)
            rot = kinematics.euler_xyz_matrices(e, mode)
        sc = curves.get((name, "scale"), {})
        scale = np.stack([_curve_values(sc[k], frames) if k in sc else np.full(n, pb.scale[k])
                          for k in range(3)], 1)
        # bone frame in its parent's frame: rest (relative to the parent's rest) @ pose basis
        rest = np.array(bone.matrix_local, dtype=float)
        if bone.parent is not None:
            rest = np.linalg.inv(np.array(bone.parent.matrix_local, dtype=float)) @ rest
        local_lin[:, i] = rest[:3, :3] @ (rot * scale[:, None, :])
        local_trans[:, i] = location @ rest[:3, :3].T + rest[:3, 3]
    g_lin, g_pos = kinematics.world_transforms(local_lin, local_trans, parents)
    tails = kinematics.end_points(g_lin, g_pos, range(len(ordered)),
                                  np.array([[0.0, b.length, 0.0] for b in ordered]))
    out: dict[str, np.ndarray] = {}
    for i, bone in enumerate(ordered):
        out[bone.name] = g_pos[:, i].copy()
        out[bone.name + " (end)"] = tails[:, i].copy()
    return out


def motion_positions(action: bpy.types.Action) -> Motion:
    """The library motion as a core Motion (metres, Z up, add-on frame) from its F-curves."""
    ing, ob = _motion_and_armature(action)
    mapping = json.loads(ing.mapping_json)["joints"]
    frames = ing.frame_start + np.arange(ing.frames, dtype=float)
    points = pose_points(ob, action, frames)
    joints = tuple(j for j in JOINTS if j in mapping)
    try:
        arm_space = np.stack([points[mapping[j]] for j in joints], axis=1)
    except KeyError as exc:
        raise LibraryError(f"motion '{action.name}': the armature has no bone {exc.args[0]!r}") from None
    m = placement_matrix(action)
    world = np.einsum("ij,fpj->fpi", m[:3, :3], arm_space) + m[:3, 3]
    return Motion(positions=world, fps=ing.fps, joints=joints, name=action.name,
                  meta={"source": bpy.path.abspath(ing.source_file), "layout": json.loads(ing.layout_json
                                                                                           or "{}"),
                        "strategy": ing.strategy, "subject": ing.subject})


# Import --------------------------------------------------------------------------------------------

def _snapshot() -> dict[str, set]:
    return {"objects": set(bpy.data.objects), "armatures": set(bpy.data.armatures),
            "actions": set(bpy.data.actions)}


def _remove_new(before: dict[str, set]) -> None:
    for ob in set(bpy.data.objects) - before["objects"]:
        bpy.data.objects.remove(ob, do_unlink=True)
    for arm in set(bpy.data.armatures) - before["armatures"]:
        bpy.data.armatures.remove(arm)
    for act in set(bpy.data.actions) - before["actions"]:
        bpy.data.actions.remove(act)


def _import_one(context, capture: Capture) -> tuple[bpy.types.Object, bpy.types.Action]:
    before = _snapshot()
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
        _remove_new(before)
        raise LibraryError(f"{capture.file_name}: Blender's BVH importer failed ({exc})") from None
    finally:
        if tmp_dir is not None:
            shutil.rmtree(tmp_dir, ignore_errors=True)
    new_objects = [ob for ob in set(bpy.data.objects) - before["objects"] if ob.type == "ARMATURE"]
    new_actions = list(set(bpy.data.actions) - before["actions"])
    if "FINISHED" not in result or len(new_objects) != 1 or len(new_actions) != 1:
        _remove_new(before)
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
    _store_detection(action, _sidecar_events(capture, events) or capture.events)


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
    before = _snapshot()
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
                    touched[existing] = (adt.action if adt else None,
                                         getattr(adt, "action_slot", None) if adt else None,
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
            _assign_action(ob, action)
            ob.matrix_world = Matrix(placement_matrix(action).tolist())
    except Exception:
        _remove_new(before)
        for ob, (action, slot, matrix) in touched.items():
            if ob.animation_data is not None:
                ob.animation_data.action = action
                if slot is not None and hasattr(ob.animation_data, "action_slot"):
                    ob.animation_data.action_slot = slot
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
            for m in _event_markers(sc):
                sc.timeline_markers.remove(m)
    bpy.data.actions.remove(action)
    if ob is not None and not any(a.ingress.armature == ob for a in library_actions()):
        data = ob.data
        bpy.data.objects.remove(ob, do_unlink=True)
        if data is not None and data.users == 0:
            bpy.data.armatures.remove(data)


def motions_by_name(names: Iterable[str]) -> list[bpy.types.Action]:
    return [bpy.data.actions[n] for n in names if n in bpy.data.actions and is_motion(bpy.data.actions[n])]


# Registration ----------------------------------------------------------------------------------------

CLASSES = (INGRESS_PG_event, INGRESS_PG_motion, INGRESS_PG_library)


def register_extra() -> None:
    from . import props

    bpy.types.Action.ingress = PointerProperty(type=INGRESS_PG_motion, name="Ingress Motion",
                                               description="Ingress library metadata of this action")
    props.add_settings("library", INGRESS_PG_library)
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)
    if not bpy.app.background and not bpy.app.timers.is_registered(_marker_timer):
        bpy.app.timers.register(_marker_timer, first_interval=0.5, persistent=True)


def unregister_extra() -> None:
    from . import props

    if bpy.app.timers.is_registered(_marker_timer):
        bpy.app.timers.unregister(_marker_timer)
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while fn in handlers:
            handlers.remove(fn)
    props.remove_settings("library")
    del bpy.types.Action.ingress
