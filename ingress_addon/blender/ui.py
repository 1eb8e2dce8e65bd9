"""Sidebar UI: 3D View > Sidebar (N) > "Ingress" tab.

`INGRESS_PT_main` is the tab's top panel; every feature adds a sub-panel to it.  To add one from
another module (listed after "ui" in blender/__init__.py MODULE_NAMES, so the parent exists first)::

    from .ui import SubPanel

    class INGRESS_PT_map(SubPanel, bpy.types.Panel):
        \"\"\"Browse the motion map\"\"\"
        bl_label = "Map"
        bl_order = 40          # Mock-up 0, Import 10, Events 20, Train 30, Map 40, Review 50

        def draw(self, context): ...

    CLASSES = (INGRESS_PT_map,)
"""

from __future__ import annotations

import bpy

from ..core.car.layout import LayoutError
from . import mockup_scene, props

MAIN_PANEL_ID = "INGRESS_PT_main"
CATEGORY = "Ingress"


class IngressPanel:
    """Common placement of every Ingress panel (a mixin, not registered)."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY

    def __init_subclass__(cls, **kwargs) -> None:
        # Blender takes operator tooltips from the docstring but panel tooltips only from bl_description.
        super().__init_subclass__(**kwargs)
        if cls.__doc__ and "bl_description" not in cls.__dict__:
            cls.bl_description = cls.__doc__.strip()

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.scene is not None and hasattr(context.scene, "ingress")


class SubPanel(IngressPanel):
    """Mixin for a sub-panel of the Ingress tab."""

    bl_parent_id = MAIN_PANEL_ID
    bl_order = 100


class INGRESS_PT_main(IngressPanel, bpy.types.Panel):
    """Car-ingress motion map: mock-up, motions, map and synthesis"""

    bl_idname = MAIN_PANEL_ID
    bl_label = "Ingress"

    def draw(self, context: bpy.types.Context) -> None:
        col = self.layout.column(align=True)
        try:
            layout = props.layout_from_scene(context.scene)
        except LayoutError:
            col.label(text="Layout: invalid (see Mock-up)", icon="ERROR")
            return
        col.label(text=f"Layout: {layout.name}", icon="AUTO")
        col.label(text=f"d {layout.d * 1000:.0f} mm, s {layout.s * 1000:+.0f} mm, {layout.door_side} door")


class INGRESS_PT_mockup(SubPanel, bpy.types.Panel):
    """The car mock-up: door frame, roof, sill, floor and seat built from a layout"""

    bl_idname = "INGRESS_PT_mockup"
    bl_label = "Mock-up"
    bl_order = 0

    def draw(self, context: bpy.types.Context) -> None:
        scene = context.scene
        settings = props.settings(scene)
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False

        layout.prop(settings, "preset")
        if settings.preset == props.CUSTOM:
            layout.prop(settings, "custom_name")
        col = layout.column(align=True)
        for name in ("d", "headliner", "s"):
            col.prop(settings, name)
        col = layout.column(align=True)
        for name in ("sill_height", "sill_width", "door_width"):
            col.prop(settings, name)
        col = layout.column(align=True)
        for name in ("seat_base_height", "seat_inboard", "seat_fore_aft", "floor_height"):
            col.prop(settings, name)
        layout.prop(settings, "door_side", expand=True)

        error = None
        try:
            current = props.layout_from_scene(scene).to_dict()
        except LayoutError as exc:
            error = str(exc)
            current = None
        built = mockup_scene.built_layout(scene)

        box = layout.box()
        if error:
            for i, line in enumerate(_wrap(error.split(": ", 1)[-1], 38)):
                box.label(text=line, icon="ERROR" if i == 0 else "BLANK1")
        elif built is None:
            box.label(text="No mock-up in this scene", icon="INFO")
        elif built != current:
            box.label(text="Mock-up differs from the layout", icon="FILE_REFRESH")
        else:
            box.label(text="Mock-up up to date", icon="CHECKMARK")

        row = layout.row(align=True)
        row.enabled = error is None
        text = "Update Mock-up" if built else "Build Mock-up"
        row.operator("ingress.build_mockup", text=text, icon="MESH_CUBE")
        if built is not None:
            layout.operator("ingress.remove_mockup", icon="TRASH")


def _wrap(text: str, width: int) -> list[str]:
    lines: list[str] = []
    for word in text.split():
        if lines and len(lines[-1]) + 1 + len(word) <= width:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return lines or [""]


CLASSES = (INGRESS_PT_main, INGRESS_PT_mockup)
