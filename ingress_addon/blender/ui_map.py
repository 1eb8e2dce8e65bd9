"""Sidebar panels of the map: "Train" (train button, progress, stale warning) and "Map" (the map
image, colour choice, legend, the chosen point, pick and group-centre buttons).

A panel cannot draw graphics: the map is a preview image (``map_model.render_preview``, a
``bpy.utils.previews`` image re-rendered in numpy when the map, the colours or the point change)
shown with ``template_icon``; the legend rows use small colour-swatch previews.
"""

from __future__ import annotations

from typing import Any

import bpy

from . import map_model, ops_train
from .ui import SubPanel, _wrap

PREVIEW_SCALE = 9.0


def _lines(layout: Any, text: str, icon: str = "NONE", width: int = 40) -> None:
    for i, line in enumerate(_wrap(text, width)):
        layout.label(text=line, icon=icon if i == 0 else "BLANK1")


def _load(layout: Any, scene: Any):
    try:
        return map_model.load_map(scene)
    except ValueError as exc:
        _lines(layout, str(exc), "ERROR")
        return None


class INGRESS_PT_train(SubPanel, bpy.types.Panel):
    """Train the motion map from the library's motions"""

    bl_idname = "INGRESS_PT_train"
    bl_label = "Train"
    bl_order = 30

    def draw(self, context: Any) -> None:
        layout = self.layout
        scene = context.scene
        group = map_model.props.settings(scene).map
        job = ops_train.current_job()
        if job is not None:
            box = layout.box()
            box.label(text=f"Training {job.training_set.n} motions...", icon="SORTTIME")
            box.progress(factor=job.fraction, type="BAR",
                         text=f"iteration {job.iteration} / {job.iteration_cap}")
            if job.nll is not None:
                box.label(text=f"-log posterior {job.nll:.1f}")
            box.operator("ingress.cancel_training", icon="CANCEL", text="Cancel (Esc over here)")
            return

        col = layout.column(align=True)
        col.use_property_split = True
        col.use_property_decorate = False
        col.prop(group, "restarts")
        sub = col.row(align=True)
        sub.active = group.restarts > 1  # the seed only picks the perturbed restarts
        sub.prop(group, "seed")
        col.prop(group, "max_iters")
        mmap = _load(layout, scene)
        text = "Retrain Map" if mmap is not None else "Train Map"
        layout.operator("ingress.train_map", text=text, icon="OUTLINER_DATA_LIGHTPROBE")
        if mmap is not None:
            reasons = map_model.stale_reasons(scene)
            box = layout.box()
            if reasons:
                box.label(text="Map is out of date: retrain", icon="ERROR")
                for r in reasons:
                    _lines(box, r, "BLANK1")
            else:
                box.label(text="Map up to date", icon="CHECKMARK")
            acc = mmap.loo_strategy_accuracy()
            box.label(text=f"{mmap.n} motions, {mmap.info.get('iterations', '?')} iterations")
            if acc is not None:
                box.label(text=f"Leave-one-out strategy accuracy {acc * 100:.0f}%")
            if mmap.excluded:
                _lines(box, f"Left out: {', '.join(mmap.excluded)}", "INFO")
            for w in map_model.fit_warnings(scene):
                _lines(box, f"Warning: {w}", "ERROR")
        if group.last_message:
            _lines(layout, group.last_message, "INFO")


class INGRESS_PT_map(SubPanel, bpy.types.Panel):
    """The motion map: motions as dots, lighter where the map is more certain, and the chosen point"""

    bl_idname = "INGRESS_PT_map"
    bl_label = "Map"
    bl_order = 40

    def draw(self, context: Any) -> None:
        layout = self.layout
        scene = context.scene
        group = map_model.props.settings(scene).map
        mmap = _load(layout, scene)
        if mmap is None:
            if not group.model_json:
                layout.label(text="No map yet: train one", icon="INFO")
            return
        if map_model.stale_reasons(scene):
            layout.label(text="Out of date: retrain (see Train)", icon="ERROR")
        for w in map_model.fit_warnings(scene):
            _lines(layout, f"Warning: {w}", "ERROR")
        image = map_model.render_preview(scene)
        icon = map_model.preview_icon_id()
        if icon:
            layout.template_icon(icon_value=icon, scale=PREVIEW_SCALE)
        layout.row().prop(group, "colour_by", expand=True)

        keys = mmap.labels if group.colour_by == "label" else mmap.layouts
        legend = layout.column(align=True)
        for key, rgb in (image.colours.items() if image is not None else ()):
            name = key or "(no label)"
            legend.label(text=f"{name}  ({keys.count(key)})", icon_value=map_model.swatch_icon_id(rgb))

        layout.separator()
        col = layout.column(align=True)
        col.prop(group, "point", text="Point")
        point = map_model.get_point(scene)
        certainty = mmap.certainty(point)
        if certainty < 0.5:
            col.label(text=f"Far from the data (certainty {certainty:.2f})", icon="ERROR")
        else:
            col.label(text=f"Certainty {certainty:.2f}, nearest {mmap.nearest(point)}")
        layout.operator("ingress.pick_map_point", icon="RESTRICT_SELECT_OFF")

        centres = mmap.group_centres("label")
        if centres:
            layout.label(text="Group centres:")
            row = layout.column(align=True)
            for name in centres:
                op = row.operator("ingress.goto_group_centre", text=name, icon="PIVOT_MEDIAN")
                op.group = name
                op.by = "label"


CLASSES = (INGRESS_PT_train, INGRESS_PT_map)
