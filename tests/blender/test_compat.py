"""blender/compat.py's version decisions, each checked against the API of the running Blender."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import bpy
import gpu
import pytest

from ingress_addon.blender import compat

pytestmark = pytest.mark.usefixtures("addon")
REPO = Path(__file__).resolve().parents[2]


def _has(rna_type, prop: str) -> bool:
    return prop in rna_type.bl_rna.properties


def test_version_is_the_running_blender():
    assert compat.VERSION == tuple(bpy.app.version[:2])
    assert compat.at_least(*compat.VERSION) and not compat.at_least(compat.VERSION[0] + 1)


def test_action_api_flags_match_this_blender():
    assert compat.SLOTTED_ACTIONS == _has(bpy.types.Action, "slots")
    assert compat.SLOTTED_ACTIONS == _has(bpy.types.AnimData, "action_slot")
    assert compat.ACTION_FCURVES == _has(bpy.types.Action, "fcurves")


def test_eevee_identifier_is_the_one_this_blender_accepts():
    render = bpy.context.scene.render
    render.engine = compat.EEVEE_ENGINE
    assert render.engine == compat.EEVEE_ENGINE
    other = {"BLENDER_EEVEE", "BLENDER_EEVEE_NEXT"} - {compat.EEVEE_ENGINE}
    with pytest.raises(TypeError):
        render.engine = other.pop()


def test_media_type_and_sequencer_flags_match_this_blender():
    assert compat.IMAGE_MEDIA_TYPE == _has(bpy.types.ImageFormatSettings, "media_type")
    assert compat.SEQUENCER_STRIPS == _has(bpy.types.SequenceEditor, "strips")
    settings = bpy.context.scene.render.image_settings
    compat.set_media_type(settings, "VIDEO")
    settings.file_format = "FFMPEG"  # refused on 5.0+ unless media_type is VIDEO
    assert settings.file_format == "FFMPEG"
    compat.set_media_type(settings, "IMAGE")
    settings.file_format = "PNG"
    assert settings.file_format == "PNG"
    scene = bpy.context.scene
    strips = compat.sequencer_strips(scene.sequence_editor_create())
    assert hasattr(strips, "new_image") and len(strips) == 0


def test_fcurves_written_through_compat_are_found_grouped_and_played():
    arm = bpy.data.armatures.new("Compat rig")
    ob = bpy.data.objects.new("Compat rig", arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.update()  # builds ob.pose: 4.5 / 5.0 crash re-assigning an action without it
    action = bpy.data.actions.new("Compat action")
    coll = compat.fcurve_collection(action, ob.name)
    assert compat.fcurve_collection(action, ob.name) == coll  # the same bag, not a second slot
    params = [p.identifier for p in coll.bl_rna.properties["fcurves"].srna.functions["new"].parameters]
    assert (compat.FCURVE_GROUP_KEYWORD in params) if compat.FCURVE_GROUP_KEYWORD else \
        not {"action_group", "group_name"} & set(params)
    for i in range(3):
        fc = compat.new_fcurve(coll, 'pose.bones["hips"].location', i, "hips")
        fc.keyframe_points.insert(1.0, float(i))
    curves = compat.action_fcurves(action)
    assert [(fc.data_path, fc.array_index) for fc in curves] == [('pose.bones["hips"].location', i)
                                                                 for i in range(3)]
    if compat.FCURVE_GROUP_KEYWORD is not None:
        assert {fc.group.name for fc in curves} == {"hips"}
    compat.assign_action(ob, action)
    assert ob.animation_data.action == action
    slot = compat.action_slot(ob)
    assert (slot is not None and slot == action.slots[0]) if compat.SLOTTED_ACTIONS else slot is None
    other = bpy.data.actions.new("Compat other")
    compat.new_fcurve(compat.fcurve_collection(other, ob.name), "location", 0, "Object")
    compat.restore_action(ob, other, None)
    assert ob.animation_data.action == other
    compat.restore_action(ob, action, slot)
    assert ob.animation_data.action == action and compat.action_slot(ob) == slot


def test_map_overlay_shaders_draw_where_the_gpu_starts_headless_and_are_guarded_elsewhere():
    if not hasattr(gpu, "init"):  # 4.2-5.1: no GPU in background mode, which ops_map guards against
        assert bpy.app.background
        with pytest.raises(SystemError):
            gpu.shader.from_builtin("IMAGE")
        return
    proc = subprocess.run([sys.executable, str(REPO / "tests" / "blender" / "_gpu_overlay_check.py"),
                           str(REPO / "ingress_addon" / "blender" / "ops_map.py")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["shaders"] == ["IMAGE", "POLYLINE_UNIFORM_COLOR"]
    assert result["left_white"] == pytest.approx(1.0, abs=0.02)  # the map texture drawn on its quad
    red, green = result["right_red"]  # the poly-line, in its colour
    assert red > 0.9 and green < 0.1
