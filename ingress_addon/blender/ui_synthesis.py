"""Sidebar panel "Synthesis": target (manikin or armature), live update, group representatives,
the map's predictive variance at the point (with a warning far from the data), BVH export."""

from __future__ import annotations

from typing import Any

import bpy

from . import map_model, ops_synthesis
from .ui import SubPanel, _wrap


class INGRESS_PT_synthesis(SubPanel, bpy.types.Panel):
    """Synthesise the motion at the map point onto the manikin or your own armature"""

    bl_idname = "INGRESS_PT_synthesis"
    bl_label = "Synthesis"
    bl_order = 50

    def draw(self, context: Any) -> None:
        layout = self.layout
        scene = context.scene
        group = ops_synthesis.settings(scene)
        layout.row().prop(group, "target", expand=True)
        col = layout.column(align=True)
        col.use_property_split = True
        col.use_property_decorate = False
        if group.target == "ARMATURE":
            col.prop(group, "armature")
        else:
            col.prop(group, "use_percentile")
            if group.use_percentile:
                col.prop(group, "sex")
                col.prop(group, "percentile")
            else:
                col.prop(group, "stature")
            layout.operator("ingress.build_manikin", icon="OUTLINER_OB_ARMATURE")
        if not map_model.has_map(scene):
            layout.label(text="No map yet: train one", icon="INFO")
            return
        row = layout.row(align=True)
        row.prop(group, "live", toggle=True, icon="PLAY")
        row.operator("ingress.synthesize", icon="ARMATURE_DATA")
        try:
            mmap = map_model.load_map(scene)
        except ValueError:
            mmap = None
        if mmap is not None:
            centres = mmap.group_centres("label")
            if centres:
                layout.label(text="Group representatives:")
                col = layout.column(align=True)
                for name in centres:
                    col.operator("ingress.synthesize", text=name, icon="OUTLINER_OB_ARMATURE").group = name
        box = layout.box()
        if group.variance >= 0.0:
            far = group.certainty < ops_synthesis.core_synthesis.FAR_CERTAINTY
            box.label(text=f"Variance at the point {group.variance:.3f}",
                      icon="ERROR" if far else "CHECKMARK")
            if far:
                box.label(text="Far from the data: the motion is a guess", icon="BLANK1")
        if group.last_action:
            action = bpy.data.actions.get(group.last_action)
            quick = action is not None and action.get("ingress_preview", False)
            box.label(text=f"Action: {group.last_action}" + (" (preview)" if quick else ""),
                      icon="SORTTIME" if quick else "NONE")
        bad = group.last_message.startswith("infeasible:")  # issue 25: the layout cannot be done
        for i, line in enumerate(_wrap(group.last_message, 40)):
            box.label(text=line, icon=("ERROR" if bad else "INFO") if i == 0 else "BLANK1")
        row = layout.row(align=True)
        row.prop(group, "bvh_path", text="")
        row.operator("ingress.export_synthesis_bvh", text="", icon="EXPORT")


CLASSES = (INGRESS_PT_synthesis,)
