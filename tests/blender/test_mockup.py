"""The car mock-up in a real Blender scene: dimensions, rebuild in place, bad input, save/reload, undo."""

from __future__ import annotations

import math

import bpy
import pytest

from ingress_addon.blender import mockup_scene, props
from ingress_addon.core.car import layout as lay
from ingress_addon.core.car import mockup as mk
from ingress_addon.core.car.layout import LayoutError

pytestmark = pytest.mark.usefixtures("addon")

TOL = 1e-5  # metres; Blender stores single-precision floats


def world_bounds(obj: bpy.types.Object) -> tuple[list[float], list[float]]:
    points = [obj.matrix_world @ v.co for v in obj.data.vertices]
    return ([min(p[i] for p in points) for i in range(3)], [max(p[i] for p in points) for i in range(3)])


def mockup(scene=None) -> dict[str, bpy.types.Object]:
    return mockup_scene.mockup_objects(scene or bpy.context.scene)


def snapshot() -> dict:
    """Everything the mock-up operators could change, as plain values."""
    scene = bpy.context.scene
    objects = {}
    for obj in bpy.data.objects:
        verts = [tuple(round(c, 6) for c in v.co) for v in obj.data.vertices] if obj.type == "MESH" else []
        objects[obj.name] = (tuple(obj.location), tuple(obj.dimensions), obj.hide_render,
                             tuple(c.name for c in obj.users_collection), tuple(verts))
    settings = {name: getattr(scene.ingress, name) for name, _, _ in props.LENGTH_PROPS}
    settings.update(preset=scene.ingress.preset, door_side=scene.ingress.door_side)
    return {"objects": objects, "collections": sorted(c.name for c in bpy.data.collections),
            "meshes": len(bpy.data.meshes), "settings": settings}


def build(layout: lay.Layout | None = None) -> set:
    if layout is not None:
        props.store_layout(bpy.context.scene, layout)
    return bpy.ops.ingress.build_mockup()


@pytest.mark.parametrize("name", list(lay.PRESETS))
def test_each_preset_matches_the_layout_in_metres_z_up(name):
    layout = lay.preset(name)
    assert build(layout) == {"FINISHED"}
    assert props.layout_from_scene(bpy.context.scene) == layout
    objects = mockup()
    assert set(objects) == {p.name for p in mk.build_parts(layout)}
    collection = mockup_scene.find_mockup(bpy.context.scene)
    assert collection.name == "Ingress Mock-up"
    for part in mk.build_parts(layout):
        obj = objects[part.name]
        assert obj.name == f"IngressMockup.{part.name}"
        assert list(obj.users_collection) == [collection]
        lo, hi = world_bounds(obj)
        assert lo == pytest.approx(list(part.lower), abs=TOL), part.name
        assert hi == pytest.approx(list(part.upper), abs=TOL), part.name
        assert tuple(obj.location) == pytest.approx(part.centre, abs=TOL)
        assert obj.hide_render is (not part.render)

    # The layout's numbers, read off the Blender objects (metres, Z up).
    roof_lo, _ = world_bounds(objects["roof_rail"])
    _, sill_hi = world_bounds(objects["sill"])
    _, seat_hi = world_bounds(objects["seat_cushion"])
    _, ground_hi = world_bounds(objects["ground"])
    front_lo, front_hi = world_bounds(objects["pillar_front"])
    rear_lo, rear_hi = world_bounds(objects["pillar_rear"])
    assert roof_lo[2] == pytest.approx(layout.sill_height + layout.d, abs=TOL)
    assert sill_hi[2] == pytest.approx(layout.sill_height, abs=TOL)
    assert seat_hi[2] == pytest.approx(layout.seat_base_height + layout.s, abs=TOL)
    assert ground_hi[2] == pytest.approx(0.0, abs=TOL)
    opening = max(front_lo[0], rear_lo[0]) - min(front_hi[0], rear_hi[0])
    assert opening == pytest.approx(layout.door_width, abs=TOL)
    assert objects["seat_cushion"].location.y > 0.0  # inside the car is +Y

    plane = objects["door_plane"]
    assert plane.display_type == "WIRE" and plane.hide_render
    assert plane.dimensions.y == pytest.approx(0.0) and plane.location.y == pytest.approx(0.0)
    assert plane.dimensions.x == pytest.approx(layout.door_width, abs=TOL)
    assert plane.dimensions.z == pytest.approx(layout.d, abs=TOL)


def test_rebuild_in_place_no_duplicates_user_objects_untouched():
    cube = bpy.data.objects["Cube"]
    cube_before = (tuple(cube.location), [tuple(v.co) for v in cube.data.vertices],
                   [c.name for c in cube.users_collection])
    build(lay.preset("car1_small_wagon"))
    first = {name: obj.as_pointer() for name, obj in mockup().items()}
    counts = (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.collections))

    scene = bpy.context.scene
    scene.ingress.d = 1.2
    scene.ingress.door_width = 1.1
    scene.ingress.door_side = "right"
    assert scene.ingress.preset == props.CUSTOM
    for _ in range(3):
        assert build() == {"FINISHED"}
    objects = mockup()
    assert {name: obj.as_pointer() for name, obj in objects.items()} == first
    assert (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.collections)) == counts
    assert sorted(o.name for o in bpy.data.objects if o.name.startswith("IngressMockup.")) == sorted(
        f"IngressMockup.{name}" for name in first)
    assert world_bounds(objects["roof_rail"])[0][2] == pytest.approx(0.40 + 1.2, abs=TOL)
    assert objects["door_plane"].dimensions.x == pytest.approx(1.1, abs=TOL)
    assert objects["pillar_front"].location.x > 0  # door on the right: the car faces +X
    assert (tuple(cube.location), [tuple(v.co) for v in cube.data.vertices],
            [c.name for c in cube.users_collection]) == cube_before


def test_roof_is_built_at_the_headliner_and_stored_with_the_scene():
    scene = bpy.context.scene
    scene.ingress.preset = "car3_sports"
    scene.ingress.headliner = 0.25
    assert scene.ingress.preset == props.CUSTOM
    assert build() == {"FINISHED"}
    objects = mockup()
    layout = props.layout_from_scene(scene)
    assert layout.headliner == pytest.approx(0.25)
    roof_lo, roof_hi = world_bounds(objects["roof"])
    assert roof_lo[2] == pytest.approx(0.40 + 0.827 + 0.25, abs=TOL)
    side_lo, side_hi = world_bounds(objects["roof_side"])
    assert (side_lo[2], side_hi[2]) == pytest.approx((0.40 + 0.827 + 0.04, 0.40 + 0.827 + 0.25), abs=TOL)
    assert objects["roof"].hide_render is False
    assert mockup_scene.built_layout(scene)["headliner"] == pytest.approx(0.25)
    scene.ingress.headliner = 0.02  # a roof on the rail: the cant rail goes, the roof comes down
    assert build() == {"FINISHED"}
    assert "roof_side" not in mockup() and "IngressMockup.roof_side" not in bpy.data.objects
    assert world_bounds(mockup()["roof"])[0][2] == pytest.approx(0.40 + 0.827 + 0.02, abs=TOL)


def test_user_objects_in_or_named_like_the_mockup_are_left_alone():
    scene = bpy.context.scene
    impostor = bpy.data.objects.new("IngressMockup.sill", bpy.data.meshes.new("user mesh"))
    scene.collection.objects.link(impostor)
    build(lay.preset("car2_wagon"))
    collection = mockup_scene.find_mockup(scene)
    cube = bpy.data.objects["Cube"]
    collection.objects.link(cube)  # the user files their cube in the mock-up collection
    build(lay.preset("car3_sports"))
    assert bpy.data.objects["IngressMockup.sill"] == impostor and len(impostor.data.vertices) == 0
    assert mockup()["sill"] != impostor
    assert cube.name in collection.objects and len(cube.data.vertices) == 8
    assert bpy.ops.ingress.remove_mockup() == {"FINISHED"}
    assert mockup() == {}
    assert "Cube" in bpy.data.objects and "IngressMockup.sill" in bpy.data.objects
    assert collection.name in bpy.data.collections  # kept: it still holds the user's cube


def test_remove_mockup_removes_only_its_own_things():
    before = snapshot()
    build(lay.preset("car4_sedan"))
    assert bpy.ops.ingress.remove_mockup() == {"FINISHED"}
    after = snapshot()
    assert after["objects"] == before["objects"]
    assert after["collections"] == before["collections"]
    assert after["meshes"] == before["meshes"]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("d", 0.0, "d must be greater than zero"),
        ("sill_height", -0.2, "sill_height must be greater than zero"),
        ("seat_base_height", 0.0, "seat_base_height must be greater than zero"),
        ("d", 0.15, "roof rail .* above the seat"),
        ("s", 0.9, "roof rail .* above the seat"),
        ("door_width", math.nan, "door_width is nan"),
        ("d", math.inf, "d = .* is more than 10 m"),  # Blender clamps inf to the largest float
        ("door_width", 950.0, "door_width = 950 is more than 10 m .*not millimetres"),
        ("headliner", 0.9, "headliner .* must be between 0 and 0.5 m"),
    ],
)
def test_bad_layout_is_reported_and_the_scene_is_unchanged(field, value, message):
    build(lay.preset("car1_small_wagon"))
    setattr(bpy.context.scene.ingress, field, value)
    before = snapshot()
    with pytest.raises(RuntimeError, match=message):  # bpy.ops turns an ERROR report into RuntimeError
        bpy.ops.ingress.build_mockup()
    assert snapshot() == before or _nan_equal(snapshot(), before)
    with pytest.raises(LayoutError, match=message):
        props.layout_from_scene(bpy.context.scene)


def _nan_equal(a: dict, b: dict) -> bool:
    """Snapshots equal when NaN settings are taken as equal to themselves."""
    fix = {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in a["settings"].items()}
    fiy = {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in b["settings"].items()}
    return fix == fiy and {k: v for k, v in a.items() if k != "settings"} == {
        k: v for k, v in b.items() if k != "settings"}


def test_bad_layout_from_python_api_changes_nothing():
    before = snapshot()
    bad = lay.Layout(name="bad", d=-1.0)
    with pytest.raises(LayoutError, match="d must be greater than zero"):
        props.store_layout(bpy.context.scene, bad)
    with pytest.raises(LayoutError, match="d must be greater than zero"):
        mockup_scene.build_mockup(bpy.context.scene, bad)
    with pytest.raises(LayoutError, match="must be a number, got 'tall'"):
        mockup_scene.build_mockup(bpy.context.scene, lay.Layout(d="tall"))  # type: ignore[arg-type]
    assert snapshot() == before


def test_preset_choice_fills_values_and_editing_makes_it_custom():
    settings = bpy.context.scene.ingress
    settings.preset = "car2_wagon"
    assert settings.d == pytest.approx(1.061) and settings.s == pytest.approx(0.069)
    settings.s = 0.05
    assert settings.preset == props.CUSTOM
    layout = props.layout_from_scene(bpy.context.scene)
    assert layout.name == "custom" and layout.d == pytest.approx(1.061) and layout.s == pytest.approx(0.05)
    assert bpy.ops.ingress.apply_preset(preset="car3_sports") == {"FINISHED"}
    assert props.layout_from_scene(bpy.context.scene) == lay.preset("car3_sports")


def test_apply_preset_updates_an_existing_mockup():
    build(lay.preset("car1_small_wagon"))
    bpy.ops.ingress.apply_preset(preset="car2_wagon")
    roof_lo, _ = world_bounds(mockup()["roof_rail"])
    assert roof_lo[2] == pytest.approx(0.40 + 1.061, abs=TOL)
    assert mockup_scene.built_layout(bpy.context.scene) == lay.preset("car2_wagon").to_dict()


def test_layout_and_mockup_survive_save_and_reload(tmp_path):
    scene = bpy.context.scene
    custom = lay.with_values(lay.preset("car2_wagon"), name="tall van", d=1.25, s=0.08, door_side="right",
                             sill_height=0.45, door_width=1.05)
    props.store_layout(scene, custom)
    build()
    n_objects = len(bpy.data.objects)
    path = tmp_path / "mockup.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(app_template="")
    assert props.layout_from_scene(bpy.context.scene) == lay.preset("car1_small_wagon")
    bpy.ops.wm.open_mainfile(filepath=str(path))
    scene = bpy.context.scene
    assert scene.ingress.preset == props.CUSTOM and scene.ingress.custom_name == "tall van"
    assert props.layout_from_scene(scene) == custom
    assert len(bpy.data.objects) == n_objects
    assert mockup_scene.built_layout(scene) == custom.to_dict()
    assert world_bounds(mockup()["roof_rail"])[0][2] == pytest.approx(0.45 + 1.25, abs=TOL)
    # Rebuilding the reloaded mock-up still updates in place.
    pointers = {n: o.as_pointer() for n, o in mockup().items()}
    build()
    assert {n: o.as_pointer() for n, o in mockup().items()} == pointers


def test_preset_survives_save_and_reload(tmp_path):
    bpy.context.scene.ingress.preset = "car4_sedan"
    path = tmp_path / "preset.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert bpy.context.scene.ingress.preset == "car4_sedan"
    assert props.layout_from_scene(bpy.context.scene) == lay.preset("car4_sedan")


def test_scene_unit_scale_is_respected():
    scene = bpy.context.scene
    scene.unit_settings.scale_length = 0.01  # 1 Blender unit = 1 cm
    layout = lay.preset("car1_small_wagon")
    props.store_layout(scene, layout)
    assert scene.ingress.d == pytest.approx(92.7, abs=1e-4)
    assert props.layout_from_scene(scene) == layout
    build()
    roof_lo, _ = world_bounds(mockup()["roof_rail"])
    assert roof_lo[2] * 0.01 == pytest.approx(layout.roof_rail_height, abs=TOL)


def test_operators_push_undo_and_undo_restores_the_scene():
    assert "UNDO" in bpy.types.INGRESS_OT_build_mockup.bl_options
    assert "UNDO" in bpy.types.INGRESS_OT_remove_mockup.bl_options
    assert "UNDO" in bpy.types.INGRESS_OT_apply_preset.bl_options
    bpy.ops.ed.undo_push(message="initial")
    before = snapshot()
    # `'EXEC_DEFAULT', True` asks bpy.ops to push the undo step as a click in the UI does.
    assert bpy.ops.ingress.build_mockup("EXEC_DEFAULT", True) == {"FINISHED"}
    built = snapshot()
    assert len(mockup()) == len(mk.build_parts(props.layout_from_scene(bpy.context.scene)))
    bpy.ops.ed.undo()
    assert snapshot() == before and mockup() == {}
    bpy.ops.ed.redo()
    assert snapshot() == built

    bpy.context.scene.ingress.d = 1.2
    bpy.ops.ed.undo_push(message="edit d")  # the UI pushes a step for a property edit
    assert bpy.ops.ingress.build_mockup("EXEC_DEFAULT", True) == {"FINISHED"}
    assert world_bounds(mockup()["roof_rail"])[0][2] == pytest.approx(1.6, abs=TOL)
    bpy.ops.ed.undo()
    assert world_bounds(mockup()["roof_rail"])[0][2] == pytest.approx(0.4 + 0.927, abs=TOL)
    assert bpy.context.scene.ingress.d == pytest.approx(1.2)
