"""Operators for the car mock-up: thin wrappers over props.layout_from_scene and mockup_scene."""

import bpy
from bpy.props import EnumProperty

from ..core.car.layout import LayoutError
from . import mockup_scene, props

PRESET_ONLY_ITEMS = [item for item in props.PRESET_ITEMS if item[0] != props.CUSTOM]


class INGRESS_OT_build_mockup(bpy.types.Operator):
    """Build the car mock-up from the layout (door frame, sill, floor, seat, door plane), or update it"""

    bl_idname = "ingress.build_mockup"
    bl_label = "Build Mock-up"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.scene is not None and hasattr(context.scene, "ingress")

    def execute(self, context: bpy.types.Context) -> set:
        try:
            layout = props.layout_from_scene(context.scene)
        except LayoutError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        collection = mockup_scene.build_mockup(context.scene, layout)
        self.report({"INFO"}, f"Mock-up '{layout.name}': {len(collection.objects)} objects in "
                              f"'{collection.name}'")
        return {"FINISHED"}


class INGRESS_OT_apply_preset(bpy.types.Operator):
    """Load one of the paper's car layouts into the scene (and update the mock-up if there is one)"""

    bl_idname = "ingress.apply_preset"
    bl_label = "Apply Layout Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(
        name="Preset",
        description="The paper's car layout to load",
        items=PRESET_ONLY_ITEMS,
    )

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.scene is not None and hasattr(context.scene, "ingress")

    def execute(self, context: bpy.types.Context) -> set:
        from ..core.car.layout import preset

        layout = preset(self.preset)
        props.store_layout(context.scene, layout)
        if mockup_scene.find_mockup(context.scene) is not None:
            mockup_scene.build_mockup(context.scene, layout)
        self.report({"INFO"}, f"Layout '{layout.name}' loaded")
        return {"FINISHED"}


class INGRESS_OT_remove_mockup(bpy.types.Operator):
    """Remove the car mock-up's collection and objects from the scene (your own objects stay)"""

    bl_idname = "ingress.remove_mockup"
    bl_label = "Remove Mock-up"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.scene is not None and mockup_scene.find_mockup(context.scene) is not None

    def execute(self, context: bpy.types.Context) -> set:
        mockup_scene.remove_mockup(context.scene)
        return {"FINISHED"}


CLASSES = (INGRESS_OT_build_mockup, INGRESS_OT_apply_preset, INGRESS_OT_remove_mockup)
