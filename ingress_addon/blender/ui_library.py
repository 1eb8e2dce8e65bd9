"""Sidebar UI of the motion library: the motions list (with flags) and the active motion's events."""

from __future__ import annotations

import os

import bpy

from ..core.body.skeleton import EVENT_LABELS, EVENTS
from . import library
from .ui import SubPanel


class INGRESS_UL_motions(bpy.types.UIList):
    """Library motions: a warning icon marks motions with missing or implausible events"""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        ing = item.ingress
        row = layout.row(align=True)
        row.label(text=item.name, icon="ERROR" if ing.problems else "ACTION")
        sub = row.row()
        sub.alignment = "RIGHT"
        label = ing.strategy or "-"
        sub.label(text=f"{label}  {ing.fps:g} fps")

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        flags = [self.bitflag_filter_item if library.is_motion(a) else 0 for a in items]
        if self.filter_name:
            pattern = self.filter_name.lower()
            flags = [f if pattern in a.name.lower() or pattern in a.ingress.strategy.lower() else 0
                     for f, a in zip(flags, items)]
        if self.use_filter_invert:
            flags = [(self.bitflag_filter_item if library.is_motion(a) else 0) & ~f
                     for f, a in zip(flags, items)]
        return flags, []


def _wrapped(layout, text: str, icon: str = "NONE", width: int = 40) -> None:
    words = text.split()
    line = ""
    first = True
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            layout.label(text=line, icon=icon if first else "BLANK1")
            first = False
            line = word
        else:
            line = f"{line} {word}".strip()
    if line:
        layout.label(text=line, icon=icon if first else "BLANK1")


class INGRESS_PT_library(SubPanel, bpy.types.Panel):
    """The motion library: captured motions as armature actions"""

    bl_idname = "INGRESS_PT_library"
    bl_label = "Motions"
    bl_order = 10

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        lib = scene.ingress.library
        motions = library.library_actions()
        row = layout.row()
        row.template_list("INGRESS_UL_motions", "", bpy.data, "actions", lib, "active_index", rows=4)
        col = row.column(align=True)
        col.operator("ingress.import_motions", text="", icon="IMPORT")
        col.operator("ingress.add_scene_action", text="", icon="ARMATURE_DATA")
        col.operator("ingress.remove_motion", text="", icon="REMOVE")
        flagged = sum(1 for a in motions if a.ingress.problems)
        layout.label(text=f"{len(motions)} motions, {flagged} flagged (kept out of training)"
                     if motions else "No motions: import BVH captures", icon="INFO")
        action = lib.active_action
        if not library.is_motion(action):
            return
        ing = action.ingress
        box = layout.box()
        box.use_property_split = True
        box.use_property_decorate = False
        box.prop(ing, "strategy")
        box.prop(ing, "subject")
        col = box.column(align=True)
        col.label(text=f"File: {os.path.basename(bpy.path.abspath(ing.source_file))}", icon="FILE")
        col.label(text=f"{ing.frames} frames at {ing.fps:g} fps ({ing.frames / max(ing.fps, 1e-9):.2f} s)")
        col.label(text=f"Layout: {ing.layout_name} ({ing.layout_source})")
        col.label(text=f"Unit {ing.unit}, {ing.up} up, standing height {ing.stature:.2f} m")
        if ing.armature is not None:
            col.label(text=f"Armature: {ing.armature.name}", icon="ARMATURE_DATA")
        for line in library.source_lines(action):  # C3D marker set / scene action and their methods
            _wrapped(box, line, icon="OUTLINER_DATA_POINTCLOUD")
        off = library.motion_offset(action)
        row = box.row(align=True)
        row.label(text=f"Offset {off.x:+.3f} {off.y:+.3f} {off.z:+.3f} m, {off.yaw:+.1f} deg")
        row.operator("ingress.set_motion_offset", text="", icon="OBJECT_ORIGIN")
        for warning in ing.warnings.splitlines():
            _wrapped(box, warning, icon="INFO")


class INGRESS_PT_events(SubPanel, bpy.types.Panel):
    """The active motion's 8 keyframe events, mirrored to timeline markers"""

    bl_idname = "INGRESS_PT_events"
    bl_label = "Events"
    bl_order = 20

    @classmethod
    def poll(cls, context):
        return super().poll(context) and library.is_motion(context.scene.ingress.library.active_action)

    def draw(self, context):
        layout = self.layout
        lib = context.scene.ingress.library
        action = lib.active_action
        ing = action.ingress
        items = {e.name: e for e in ing.events}
        col = layout.column(align=True)
        for event in EVENTS:
            item = items.get(event)
            row = col.row(align=True)
            text = EVENT_LABELS[event]
            if item is None:
                row.label(text=f"E{text}: missing", icon="ERROR")
                continue
            icon = "ERROR" if item.frame < 0 else ("GREASEPENCIL" if item.edited else "MARKER_HLT")
            row.label(text=f"E{text}", icon=icon)
            row.prop(item, "frame", text="")
            if not item.edited and item.frame >= 0:
                row.label(text=f"{item.confidence:.0%}")
        if ing.problems:
            box = layout.box()
            for problem in ing.problems.splitlines():
                _wrapped(box, problem, icon="ERROR")
        row = layout.row(align=True)
        row.operator("ingress.redetect_events", icon="FILE_REFRESH")
        row.operator("ingress.sync_events_from_markers", icon="MARKER")
        layout.prop(lib, "markers_enabled")


CLASSES = (INGRESS_UL_motions, INGRESS_PT_library, INGRESS_PT_events)
