"""The Ingress sidebar tab: placement, sub-panel hook, and the mock-up panel in each state."""

from __future__ import annotations

import bpy
import pytest
from _uilayout import draw_panel, operators, texts

from ingress_addon.blender import ui
from ingress_addon.core.car import layout as lay

pytestmark = pytest.mark.usefixtures("addon")


def test_main_panel_is_in_the_ingress_tab_of_the_3d_view_sidebar():
    panel = bpy.types.INGRESS_PT_main
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category) == ("VIEW_3D", "UI", "Ingress")
    mockup = bpy.types.INGRESS_PT_mockup
    assert mockup.bl_parent_id == "INGRESS_PT_main" and mockup.bl_category == "Ingress"
    assert ui.SubPanel.bl_parent_id == ui.MAIN_PANEL_ID == "INGRESS_PT_main"
    for cls in (ui.INGRESS_PT_main, ui.INGRESS_PT_mockup):
        assert cls.__doc__ and cls.bl_description == cls.__doc__  # docstrings are the tooltips


def test_every_operator_has_its_docstring_as_tooltip():
    from ingress_addon import blender

    ops = [cls for module in blender._modules() for cls in getattr(module, "CLASSES", ())
           if issubclass(cls, bpy.types.Operator)]
    assert ops
    for cls in ops:
        category, name = cls.bl_idname.split(".")
        description = getattr(getattr(bpy.ops, category), name).get_rna_type().description
        assert cls.__doc__, f"{cls.__name__} has no docstring (its tooltip)"
        assert description.strip().splitlines()[0] == cls.__doc__.strip().splitlines()[0], cls.__name__


def test_every_registered_sub_panel_hangs_off_the_main_panel():
    subs = [cls for cls in bpy.types.Panel.__subclasses__()
            if cls.__name__.startswith("INGRESS_PT_") and cls.__name__ != "INGRESS_PT_main"]
    assert subs
    for cls in subs:
        assert getattr(cls, "bl_parent_id", "") == "INGRESS_PT_main", cls.__name__
        assert cls.bl_category == "Ingress", cls.__name__


def test_mockup_panel_states():
    scene = bpy.context.scene
    calls = draw_panel(ui.INGRESS_PT_mockup)
    assert "No mock-up in this scene" in texts(calls)
    assert "ingress.build_mockup" in operators(calls)
    assert "ingress.remove_mockup" not in operators(calls)
    assert "Build Mock-up" in texts(calls)

    bpy.ops.ingress.build_mockup()
    calls = draw_panel(ui.INGRESS_PT_mockup)
    assert "Mock-up up to date" in texts(calls) and "Update Mock-up" in texts(calls)
    assert "ingress.remove_mockup" in operators(calls)

    scene.ingress.d = 1.0
    calls = draw_panel(ui.INGRESS_PT_mockup)
    assert "Mock-up differs from the layout" in texts(calls)
    assert any(c[1][1] == "custom_name" for c in calls if c[0] == "prop")  # custom layouts get a name

    scene.ingress.d = 0.1
    calls = draw_panel(ui.INGRESS_PT_mockup)
    joined = " ".join(texts(calls))
    assert "roof rail" in joined and "above the seat" in joined


def test_main_panel_summarises_the_layout():
    bpy.context.scene.ingress.preset = "car2_wagon"
    assert any("car2_wagon" in t for t in texts(draw_panel(ui.INGRESS_PT_main)))
    assert any("1061 mm" in t for t in texts(draw_panel(ui.INGRESS_PT_main)))
    bpy.context.scene.ingress.d = -1.0
    assert any("invalid" in t for t in texts(draw_panel(ui.INGRESS_PT_main)))


def test_preset_items_cover_the_papers_cars():
    from ingress_addon.blender import props

    items = props.INGRESS_PG_settings.bl_rna.properties["preset"].enum_items
    assert set(items.keys()) == set(lay.PRESETS) | {"CUSTOM"}
    assert all(item.description for item in items)
