"""Operators of the motion library: import, set active, re-detect events, sync from markers, remove.

Thin wrappers over the library modules (library_import, motion_events, active_motion): they gather
properties, call one API function, report (errors name the file) and let Blender push the undo step.
"""

from __future__ import annotations

import os

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    StringProperty,
)
from bpy_extras.io_utils import ImportHelper

from ..core.car import layout as core_layout
from ..core.car.layout import LayoutError
from . import active_motion, library, library_import, motion_events

UNIT_ITEMS = [
    ("AUTO", "Detect", "Detect the unit from the skeleton's standing height", 0),
    ("m", "Metres", "", 1),
    ("cm", "Centimetres", "", 2),
    ("mm", "Millimetres", "", 3),
    ("inch", "Inches", "", 4),
    ("cmu", "CMU Units", "The CMU BVH release's unit (1/0.45 inch, about 5.64 cm)", 5),
]
UP_ITEMS = [
    ("AUTO", "Detect", "Detect the up axis from the skeleton's rest pose", 0),
    ("Y", "Y Up", "The file is Y up (most BVH files)", 1),
    ("Z", "Z Up", "The file is Z up", 2),
]
SCENE_LAYOUT = "SCENE"
EVENT_ITEMS = [
    ("detect", "Detect", "Detect the events from the poses", 0),
    ("sidecar", "Sidecar", "Use the events of each file's JSON sidecar (e.g. an exported synthesis)", 1),
    ("auto", "Sidecar or Detect", "The sidecar's events when it gives all 8, else detect", 2),
]


_LAYOUT_ITEMS = [(SCENE_LAYOUT, "Scene Layout", "The scene's current mock-up layout", 0)] + [
    (name, name.replace("_", " ").title(), f"The paper's {name}", number)
    for number, name in enumerate(core_layout.PRESETS, start=1)]


def _layout_items(self, context):
    # one module-level list: Blender keeps pointers to the strings an items callback returns, and
    # new strings on each call can be freed while it still shows them (garbled labels, crashes)
    return _LAYOUT_ITEMS


def _active_action(context):
    scene = context.scene
    if scene is None or not hasattr(scene, "ingress"):
        return None
    action = scene.ingress.library.active_action
    return action if library.is_motion(action) else None


class INGRESS_OT_import_motions(bpy.types.Operator, ImportHelper):
    """Import captured motions (BVH or C3D files, or a folder of them) into the motion library"""

    bl_idname = "ingress.import_motions"
    bl_label = "Import Motions"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh;*.c3d", options={"HIDDEN"})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    whole_folder: BoolProperty(name="Whole Folder", default=False,
                               description="Import every .bvh and .c3d file of the folder")
    unit: EnumProperty(name="Unit", items=UNIT_ITEMS, default="AUTO",
                       description="Length unit of the files")
    up_axis: EnumProperty(name="Up Axis", items=UP_ITEMS, default="AUTO", description="Up axis of the files")
    layout_choice: EnumProperty(name="Layout", items=_layout_items,
                                description="Car layout of files without a sidecar (a sidecar's wins)")
    offset: FloatVectorProperty(name="Offset", size=3, subtype="TRANSLATION", unit="LENGTH",
                                description="Move the motions by this much (placement relative to the door)")
    yaw: FloatProperty(name="Turn", subtype="ANGLE", unit="ROTATION", default=0.0,
                       description="Turn the motions about the vertical axis (after detection of facing)")
    strategy: StringProperty(name="Strategy", default="",
                             description="Strategy label for all imported motions (empty: from the sidecar)")
    events: EnumProperty(name="Events", items=EVENT_ITEMS, default="detect",
                         description="Where the 8 events come from")
    overrides: StringProperty(name="Joint Map", default="",
                              description="Joint mapping for unknown names, e.g. 'knee_l=LKnee,knee_r=RKnee'")
    marker_map: StringProperty(name="Marker Map", default="",
                               description="C3D marker roles for unrecognised marker sets, "
                                           "e.g. 'asis_l=LASIS,knee_l=LKNE+LKNM'")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(self, "whole_folder")
        layout.prop(self, "unit")
        layout.prop(self, "up_axis")
        layout.prop(self, "layout_choice")
        layout.prop(self, "offset")
        layout.prop(self, "yaw")
        layout.prop(self, "strategy")
        layout.prop(self, "events")
        layout.prop(self, "overrides")
        layout.prop(self, "marker_map")

    def _paths(self) -> list[str]:
        folder = self.directory or os.path.dirname(self.filepath)
        if self.whole_folder and folder:
            return [folder]
        names = [f.name for f in self.files if f.name]
        if names:
            return [os.path.join(folder, n) for n in names]
        if self.filepath and not os.path.isdir(self.filepath):
            return [self.filepath]
        return [folder] if folder else []

    def execute(self, context):
        paths = self._paths()
        if not paths:
            self.report({"ERROR"}, "No motion files selected")
            return {"CANCELLED"}
        layout = None
        try:
            if self.layout_choice != SCENE_LAYOUT:
                layout = core_layout.preset(self.layout_choice)
        except LayoutError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        import math

        offset = (*self.offset, math.degrees(self.yaw))
        wm = context.window_manager
        started = []

        def progress(done: int, total: int) -> None:  # Blender's progress in the status bar / cursor
            if not started:
                wm.progress_begin(0, total)
                started.append(True)
            wm.progress_update(done)

        try:
            actions = library_import.import_motions(
                context, paths, layout=layout,
                unit=None if self.unit == "AUTO" else self.unit,
                up=None if self.up_axis == "AUTO" else self.up_axis,
                offset=offset, overrides=self.overrides or None, strategy=self.strategy or None,
                events=self.events,
                progress=progress, marker_map=self.marker_map or None,
            )
        except (library.LibraryError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            if started:
                wm.progress_end()
        flagged = [a.name for a in actions if a.ingress.problems]
        text = f"Imported {len(actions)} motion{'s' if len(actions) != 1 else ''}"
        if flagged:
            text += f"; {len(flagged)} flagged (events to check): {', '.join(flagged[:5])}"
            self.report({"WARNING"}, text)
        else:
            self.report({"INFO"}, text)
        return {"FINISHED"}


class INGRESS_OT_set_active_motion(bpy.types.Operator):
    """Show this motion on its armature, with its events as timeline markers"""

    bl_idname = "ingress.set_active_motion"
    bl_label = "Show Motion"
    bl_options = {"REGISTER", "UNDO"}

    action: StringProperty(name="Motion", description="Name of the library motion")

    def execute(self, context):
        action = bpy.data.actions.get(self.action)
        if not library.is_motion(action):
            self.report({"ERROR"}, f"'{self.action}' is not a library motion")
            return {"CANCELLED"}
        try:
            active_motion.set_active_motion(context.scene, action)
        except library.LibraryError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


class INGRESS_OT_redetect_events(bpy.types.Operator):
    """Detect the active motion's 8 events again from its poses (replaces hand-placed markers)"""

    bl_idname = "ingress.redetect_events"
    bl_label = "Re-detect Events"
    bl_options = {"REGISTER", "UNDO"}

    all_motions: BoolProperty(name="All Motions", default=False,
                              description="Re-detect the events of every library motion")

    @classmethod
    def poll(cls, context):
        return bool(library.library_actions()) if context.scene is not None else False

    def execute(self, context):
        targets = library.library_actions() if self.all_motions else [_active_action(context)]
        targets = [a for a in targets if a is not None]
        if not targets:
            self.report({"ERROR"}, "No active motion")
            return {"CANCELLED"}
        flagged = 0
        for action in targets:
            try:
                result = motion_events.redetect_events(action)
            except (library.LibraryError, ValueError) as exc:
                self.report({"ERROR"}, f"{action.name}: {exc}")
                return {"CANCELLED"}
            flagged += bool(result.problems)
        text = f"Events detected on {len(targets)} motion(s)" + (f", {flagged} flagged" if flagged else "")
        self.report({"INFO"} if not flagged else {"WARNING"}, text)
        return {"FINISHED"}


class INGRESS_OT_sync_events_from_markers(bpy.types.Operator):
    """Take the active motion's events from the timeline markers "E1 ..." to "E8 ..." (moved or renamed)"""

    bl_idname = "ingress.sync_events_from_markers"
    bl_label = "Events from Markers"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _active_action(context) is not None

    def execute(self, context):
        changed = motion_events.sync_events_from_markers(context.scene)
        action = _active_action(context)
        self.report({"INFO"}, "Events updated from the markers" if changed
                    else "Events already match the markers")
        if action is not None and action.ingress.problems:
            self.report({"WARNING"}, action.ingress.problems.splitlines()[0])
        return {"FINISHED"}


class INGRESS_OT_set_motion_offset(bpy.types.Operator):
    """Move the active motion relative to the door (a rigid offset) and detect its events again"""

    bl_idname = "ingress.set_motion_offset"
    bl_label = "Motion Placement"
    bl_options = {"REGISTER", "UNDO"}

    offset: FloatVectorProperty(name="Offset", size=3, subtype="TRANSLATION", unit="LENGTH",
                                description="Translation of the motion (metres)")
    yaw: FloatProperty(name="Turn", subtype="ANGLE", unit="ROTATION", default=0.0,
                       description="Rotation of the motion about the vertical axis")

    @classmethod
    def poll(cls, context):
        return _active_action(context) is not None

    def invoke(self, context, event):
        import math

        current = library.motion_offset(_active_action(context))
        self.offset = (current.x, current.y, current.z)
        self.yaw = math.radians(current.yaw)
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        import math

        action = _active_action(context)
        result = active_motion.set_motion_offset(action, (*self.offset, math.degrees(self.yaw)))
        if result is not None and result.problems:
            self.report({"WARNING"}, f"{action.name}: {result.problems[0]}")
        return {"FINISHED"}


class INGRESS_OT_remove_motion(bpy.types.Operator):
    """Remove the active motion from the library (its armature too when no other motion uses it)"""

    bl_idname = "ingress.remove_motion"
    bl_label = "Remove Motion"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _active_action(context) is not None

    def execute(self, context):
        action = _active_action(context)
        name = action.name
        library_import.remove_motion(action)
        self.report({"INFO"}, f"Removed motion '{name}'")
        return {"FINISHED"}


CLASSES = (
    INGRESS_OT_import_motions,
    INGRESS_OT_set_active_motion,
    INGRESS_OT_redetect_events,
    INGRESS_OT_sync_events_from_markers,
    INGRESS_OT_set_motion_offset,
    INGRESS_OT_remove_motion,
)
