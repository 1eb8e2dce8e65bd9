"""The library's property groups: ``Action.ingress`` (INGRESS_PG_motion with its INGRESS_PG_event
items, saved with the .blend) and ``scene.ingress.library`` (INGRESS_PG_library: the active motion).

Their update callbacks are the only way in from the UI: an edited event frame re-checks the events
(motion_events), a new active index shows that motion (active_motion), the marker switch re-syncs.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from .active_motion import set_active_motion
from .library import edit_guard, is_motion
from .motion_events import after_event_change, sync_markers_from_events


def _on_event_frame(self, context) -> None:
    action = self.id_data
    if isinstance(action, bpy.types.Action) and not edit_guard.busy:
        edit_guard.busy = True
        try:
            self.edited = True
        finally:
            edit_guard.busy = False
        after_event_change(action, edited=True)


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


CLASSES = (INGRESS_PG_event, INGRESS_PG_motion, INGRESS_PG_library)


def register_extra() -> None:
    from . import props

    bpy.types.Action.ingress = PointerProperty(type=INGRESS_PG_motion, name="Ingress Motion",
                                               description="Ingress library metadata of this action")
    props.add_settings("library", INGRESS_PG_library)


def unregister_extra() -> None:
    from . import props

    props.remove_settings("library")
    del bpy.types.Action.ingress
