"""Sidebar panel "Review": the active motion's clearance at the current frame (per mock-up part,
with the closest body part), the margin and how many frames fall below it, and the buttons for
the worst-frame marker, the review clip and the report.  The rows come from
ops_review.summary_lines (cached table), so a redraw only looks up the current frame."""

from __future__ import annotations

import bpy

from . import ops_review
from .ui import SubPanel


class INGRESS_PT_review(SubPanel, bpy.types.Panel):
    """Review the active motion: clearance per frame, worst frame, review clip and report"""

    bl_idname = "INGRESS_PT_review"
    bl_label = "Review"
    bl_order = 60

    def draw(self, context) -> None:
        layout = self.layout
        scene = context.scene
        rs = ops_review.settings(scene)
        col = layout.column(align=True)
        col.use_property_split = True
        col.use_property_decorate = False
        col.prop(rs, "margin")
        bodies = ops_review.review_render.body_names(scene)
        if len(bodies) > 1:  # a review scene with one rig per strategy: one shows at a time
            shown = ops_review.review_render.shown_body(scene)
            show = layout.column(align=True)
            for name in bodies:
                show.operator("ingress.show_review_body", text=name, depress=name == shown,
                              icon="HIDE_OFF" if name == shown else "HIDE_ON").name = name
        box = layout.box()
        for text, icon in ops_review.summary_lines(scene):
            box.label(text=text, icon=icon)
        layout.operator("ingress.check_clearance", icon="MARKER_HLT")
        clip = layout.column(align=True)
        clip.use_property_split = True
        clip.use_property_decorate = False
        clip.prop(rs, "clip_path")
        row = clip.row(align=True)
        row.prop(rs, "width")
        row.prop(rs, "height")
        clip.prop(rs, "fps")
        clip.prop(rs, "engine")
        clip.prop(rs, "view")
        clip.prop(rs, "body")
        layout.operator("ingress.render_review_clip", icon="RENDER_ANIMATION")
        rep = layout.column()
        rep.use_property_split = True
        rep.use_property_decorate = False
        rep.prop(rs, "report_dir")
        layout.operator("ingress.write_review_report", icon="TEXT")


CLASSES = (INGRESS_PT_review,)
