"""Scene settings: one `Scene.ingress` pointer to `INGRESS_PG_settings`, stored with the .blend.

The layout lives here as plain properties (lengths in scene units, subtype DISTANCE), so it is saved
with the scene, shown by the sidebar and animatable like any Blender value.  `layout_from_scene()` and
`store_layout()` convert between these properties and `core.car.layout.Layout` (metres): operators, the
batch CLI and tests all go through them.

Other modules hang their own settings off the same pointer with `add_settings()` (call it from their
`register_extra()`, and `remove_settings()` from `unregister_extra()`), e.g.::

    class INGRESS_PG_map(bpy.types.PropertyGroup): ...
    CLASSES = (INGRESS_PG_map, ...)
    def register_extra(): props.add_settings("map", INGRESS_PG_map)      # -> scene.ingress.map
    def unregister_extra(): props.remove_settings("map")
"""

from __future__ import annotations

import sys

import bpy
from bpy.props import EnumProperty, FloatProperty, PointerProperty, StringProperty

from ..core.car import layout as core_layout
from ..core.car.layout import Layout, LayoutError

CUSTOM = "CUSTOM"

PRESET_LABELS = {
    "car1_small_wagon": "Car 1: Small Wagon",
    "car2_wagon": "Car 2: Wagon",
    "car3_sports": "Car 3: Sports",
    "car4_sedan": "Car 4: Sedan",
}


def _preset_items() -> list[tuple[str, str, str, int]]:
    items = []
    for number, (name, layout) in enumerate(core_layout.PRESETS.items(), start=1):
        label = PRESET_LABELS.get(name, name.replace("_", " ").title())
        kind = label.split(": ")[-1].lower()
        description = f"The paper's {kind}: d = {layout.d * 1000:.0f} mm, s = {layout.s * 1000:+.0f} mm"
        items.append((name, label, description, number))
    items.append((CUSTOM, "Custom", "Values typed in by hand", 0))
    return items


PRESET_ITEMS = _preset_items()
"""(identifier, label, description, number): numbers are stored in .blend files, never reuse one."""

DOOR_SIDE_ITEMS = [
    ("left", "Left", "Door on the car's left side: the car faces -X", 0),
    ("right", "Right", "Door on the car's right side: the car faces +X", 1),
]

# Layout fields shown as lengths: (field, label, tooltip).  Every float field of Layout must be here.
LENGTH_PROPS: tuple[tuple[str, str, str], ...] = (
    ("d", "Roof Rail (d)", "Height of the roof rail's lower edge above the top of the door sill"),
    ("headliner", "Roof Over Seat", "Height of the roof's inner surface (headliner) over the seat above the "
     "roof rail's lower edge: the head must stay under it once inside"),
    ("s", "Seat Offset (s)", "Vertical seat offset from the seat base height (negative = lower)"),
    ("sill_height", "Sill Height", "Top of the door sill above the ground"),
    ("sill_width", "Sill Width", "Depth of the sill across the door plane, into the car"),
    ("door_width", "Door Width", "Clear width of the door opening between the pillars"),
    ("seat_base_height", "Seat Base Height", "Seat cushion top above the ground when s = 0"),
    ("floor_height", "Floor Height", "Car floor (where the feet land) above the ground"),
    ("seat_inboard", "Seat Inboard", "Distance of the seat cushion centre from the door plane into the car"),
    ("seat_fore_aft", "Seat Fore/Aft", "Seat cushion centre along the car, forward of the door centre"),
)
assert {name for name, _, _ in LENGTH_PROPS} == set(core_layout.LENGTH_FIELDS), "LENGTH_PROPS out of date"

_applying_preset = False


def _unit_scale(scene: bpy.types.Scene) -> float:
    """Metres per Blender unit in this scene."""
    scale = scene.unit_settings.scale_length if scene is not None else 1.0
    return scale if scale > 0.0 else 1.0


def _on_preset(self: INGRESS_PG_settings, context: bpy.types.Context) -> None:
    if self.preset == CUSTOM:
        return
    _apply_values(self, core_layout.PRESETS[self.preset], _unit_scale(self.id_data))
    _layout_changed(self.id_data)


def _on_value(self: INGRESS_PG_settings, context: bpy.types.Context) -> None:
    # A hand-edited value makes the layout custom; applying a preset writes values without this.
    if not _applying_preset and self.preset != CUSTOM:
        self["preset"] = 0  # the CUSTOM enum number; assigning the item would re-run _on_preset
    if not _applying_preset:
        _layout_changed(self.id_data)


def _layout_changed(scene: bpy.types.Scene) -> None:
    """Tell the prediction (ops_predict, when registered) that the layout changed."""
    module = sys.modules.get(f"{__package__}.ops_predict")
    if module is not None and isinstance(scene, bpy.types.Scene):
        module.on_layout_changed(scene)


def _apply_values(settings: INGRESS_PG_settings, layout: Layout, scale: float) -> None:
    global _applying_preset
    _applying_preset = True
    try:
        for name, _, _ in LENGTH_PROPS:
            setattr(settings, name, getattr(layout, name) / scale)
        settings.door_side = layout.door_side
    finally:
        _applying_preset = False


def _length(name: str, label: str, description: str) -> FloatProperty:
    default = getattr(core_layout.PRESETS["car1_small_wagon"], name)
    return FloatProperty(name=label, description=description, default=default, subtype="DISTANCE",
                         unit="LENGTH", precision=3, step=1, soft_min=-2.0, soft_max=3.0, update=_on_value)


class INGRESS_PG_settings(bpy.types.PropertyGroup):
    """Ingress settings of this scene: the car layout and, from other modules, the motions and the map"""

    __annotations__ = {
        "preset": EnumProperty(
            name="Layout",
            description="Door/seat layout: one of the paper's four cars, or custom values",
            items=PRESET_ITEMS,
            default="car1_small_wagon",
            update=_on_preset,
        ),
        **{name: _length(name, label, description) for name, label, description in LENGTH_PROPS},
        "door_side": EnumProperty(
            name="Door Side",
            description="Side of the car the door is on; sets which way the car faces",
            items=DOOR_SIDE_ITEMS,
            default="left",
            update=_on_value,
        ),
        "custom_name": StringProperty(
            name="Name",
            description="Name of a custom layout (used in reports and exported files)",
            default="custom",
        ),
    }


CLASSES = (INGRESS_PG_settings,)

_extra_settings: dict[str, type] = {}


def register_extra() -> None:
    bpy.types.Scene.ingress = PointerProperty(type=INGRESS_PG_settings, name="Ingress",
                                              description="Car-ingress motion map settings")


def unregister_extra() -> None:
    for name in list(_extra_settings):
        remove_settings(name)
    del bpy.types.Scene.ingress


def add_settings(name: str, group: type) -> None:
    """Hang another module's (registered) PropertyGroup off `scene.ingress.<name>`."""
    setattr(INGRESS_PG_settings, name, PointerProperty(type=group))
    _extra_settings[name] = group


def remove_settings(name: str) -> None:
    """Undo add_settings() (call from unregister_extra, before the group's class is unregistered)."""
    if _extra_settings.pop(name, None) is not None:
        delattr(INGRESS_PG_settings, name)


# The API used by operators, the CLI and tests -----------------------------------------------------
def settings(scene: bpy.types.Scene) -> INGRESS_PG_settings:
    """The scene's ingress settings (the add-on must be registered)."""
    return scene.ingress


def layout_from_scene(scene: bpy.types.Scene) -> Layout:
    """The scene's layout in metres, validated; raises LayoutError naming the bad value."""
    group = settings(scene)
    scale = _unit_scale(scene)
    name = group.preset if group.preset != CUSTOM else (group.custom_name.strip() or "custom")
    # Blender stores single-precision floats: round to a micrometre so presets read back exactly.
    values = {field: round(getattr(group, field) * scale, 6) for field, _, _ in LENGTH_PROPS}
    return core_layout.from_dict({"name": name, "door_side": group.door_side, **values},
                                 source=f"scene '{scene.name}'")


def store_layout(scene: bpy.types.Scene, layout: Layout) -> None:
    """Write a layout (metres) into the scene's settings; a preset's name selects that preset."""
    core_layout.validate(layout)
    group = settings(scene)
    global _applying_preset
    _applying_preset = True
    try:
        if layout.name in core_layout.PRESETS and layout == core_layout.PRESETS[layout.name]:
            group.preset = layout.name
        else:
            group.preset = CUSTOM
            group.custom_name = layout.name
    finally:
        _applying_preset = False
    _apply_values(group, layout, _unit_scale(scene))


__all__ = ["INGRESS_PG_settings", "LayoutError", "add_settings", "layout_from_scene", "remove_settings",
           "settings", "store_layout"]
