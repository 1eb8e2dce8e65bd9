"""The events of a library motion: stored, set by hand, detected again, mirrored to markers.

``set_event(action, event, frame)``, ``redetect_events(action)``; ``sync_markers_from_events(scene)``
and ``sync_events_from_markers(scene)``: the active motion's events <-> scene markers named
"E1 first foot off ground" ... "E8 ...".  Moving or renaming a marker changes the event
(depsgraph / frame-change / save handlers and an interactive timer call the sync; registered here).
"""

from __future__ import annotations

import json
import re

import bpy
from bpy.app.handlers import persistent

from ..core.body.skeleton import EVENT_LABELS, EVENTS
from ..core.car.layout import Layout
from ..core.feature.events import check_events, detect_events
from .library import LibraryError, action_layout, edit_guard, event_frames, is_motion, library_settings
from .motion_read import motion_positions

MARKER_PATTERN = re.compile(r"^\s*E([1-8])(?![0-9])")


def marker_name(event: str) -> str:
    """Timeline marker name of an event: "E1 first foot off ground"."""
    number, text = EVENT_LABELS[event].split(" ", 1)
    return f"E{number} {text}"


def store_detection(action: bpy.types.Action, result) -> None:
    """Replace the motion's events by a detection (an EventResult): frames, confidences, problems."""
    ing = action.ingress
    edit_guard.busy = True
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
        edit_guard.busy = False
    ing.problems = "\n".join(result.problems)
    ing.event_version += 1


def after_event_change(action: bpy.types.Action, edited: bool) -> None:
    """After a hand edit: re-check the events, count the change, redraw the markers where shown."""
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
    edit_guard.busy = True
    try:
        if item is None:
            item = ing.events.add()
            item.name = event
        item.frame = -1 if frame is None else max(0, min(int(frame), max(ing.frames - 1, 0)))
        item.edited = True
    finally:
        edit_guard.busy = False
    after_event_change(action, edited=True)


def redetect_events(action: bpy.types.Action, layout: Layout | None = None):
    """Detect the events again from the action's own poses (drops hand edits)."""
    if layout is not None:
        action.ingress.layout_json = json.dumps(layout.to_dict())
        action.ingress.layout_name = layout.name
    result = detect_events(motion_positions(action), action_layout(action))
    store_detection(action, result)
    for scene in bpy.data.scenes:
        if hasattr(scene, "ingress") and scene.ingress.library.active_action == action:
            sync_markers_from_events(scene)
    return result


def event_markers(scene: bpy.types.Scene) -> list:
    return [m for m in scene.timeline_markers if MARKER_PATTERN.match(m.name)]


def sync_markers_from_events(scene: bpy.types.Scene) -> None:
    """Replace the scene's event markers by the active motion's events."""
    lib = library_settings(scene)
    markers = scene.timeline_markers
    for m in event_markers(scene):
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
    for m in event_markers(scene):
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
    if not is_motion(action) or not lib.markers_enabled or edit_guard.busy:
        return False
    state = _markers_state(scene)
    start = action.ingress.frame_start
    current = event_frames(action)
    changed = False
    doubles = []
    edit_guard.busy = True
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
        edit_guard.busy = False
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
    if hasattr(scene, "ingress") and not edit_guard.busy:
        sync_events_from_markers(scene)


@persistent
def _on_frame_change(scene, depsgraph=None) -> None:
    if hasattr(scene, "ingress") and not edit_guard.busy:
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


def register_extra() -> None:
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)
    if not bpy.app.background and not bpy.app.timers.is_registered(_marker_timer):
        bpy.app.timers.register(_marker_timer, first_interval=0.5, persistent=True)


def unregister_extra() -> None:
    if bpy.app.timers.is_registered(_marker_timer):
        bpy.app.timers.unregister(_marker_timer)
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while fn in handlers:
            handlers.remove(fn)
