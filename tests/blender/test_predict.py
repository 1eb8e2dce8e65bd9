"""Prediction driven by the Mock-up layout on the real bpy (blender/ops_predict.py).

The predicted motion is written onto the manikin: Blender's own evaluation of the action must put
every joint within 1 mm of the prediction; a seat-offset edit re-predicts (the pelvis ends higher by
the change); undo restores; bad input leaves the scene as it was."""

from __future__ import annotations

import json
from pathlib import Path

import bpy
import numpy as np
import pytest
from _rig_pose import blender_positions

from ingress_addon.core.body.skeleton import JOINTS
from ingress_addon.core.car.clearance import min_clearance

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
PELVIS = JOINTS.index("pelvis")
FILES = [f"{car}_A_head_first_{subj}_t0.bvh" for car in ("car1_small_wagon", "car2_wagon", "car3_sports")
         for subj in ("F50", "M50")]


def _import():
    from ingress_addon.blender import library_import

    return library_import.import_motions(bpy.context.scene, [str(CLIPS / f) for f in FILES])


def _setup(stature: float = 1.70):
    from ingress_addon.blender import ops_predict, ops_synthesis, props
    from ingress_addon.core.car.layout import from_dict

    _import()
    scene = bpy.context.scene
    props.store_layout(scene, from_dict(json.loads(_car4_json())))
    syn = ops_synthesis.settings(scene)
    syn.target, syn.use_percentile, syn.stature = "MANIKIN", False, stature
    ops_predict.settings(scene).strategy = "A_head_first"
    return scene


def _car4_json() -> str:
    from ingress_addon.core.car.layout import PRESETS

    # the sample captures' own car 4 (their sidecars' layout), not the preset, which may differ in the roof
    side = json.loads((CLIPS / "car4_sedan_A_head_first_F50_t0.json").read_text())["layout"]
    return json.dumps({**PRESETS["car4_sedan"].to_dict(), **side})


def _rig():
    from ingress_addon.blender import manikin, rig_writer

    ob = bpy.data.objects[manikin.OBJECT_NAME]
    return rig_writer.rig_target(ob, ob["ingress_stature"])


def _state() -> dict:
    return {"objects": sorted(o.name for o in bpy.data.objects),
            "actions": sorted((a.name, a.get("ingress_prediction", False)) for a in bpy.data.actions),
            "frame_end": bpy.context.scene.frame_end}


def test_predicted_action_on_the_manikin_matches_the_prediction():
    from ingress_addon.blender import ops_predict, props

    scene = _setup()
    assert bpy.ops.ingress.predict() == {"FINISHED"}
    rig = _rig()
    action = rig.ob.animation_data.action
    assert action.get(ops_predict.PREDICT_PROP) and action.name == ops_predict.settings(scene).last_action
    layout = props.layout_from_scene(scene)
    pred = ops_predict.scene_predictor().predict(layout, strategy="A_head_first", target=rig.target)
    assert scene.frame_end == pred.frames
    frames = np.arange(0, pred.frames, 7)
    got = blender_positions(rig, frames + 1)
    err = np.linalg.norm(got - pred.positions[frames], axis=-1)
    assert err.max() < 1e-3, f"FK error {err.max() * 1000:.2f} mm"
    # the clearance readout is the review module's, of the written motion
    group = ops_predict.settings(scene)
    assert group.clearance == pytest.approx(min_clearance(pred.positions, pred.stature, layout)[0], abs=1e-6)
    assert group.uncertainty > 0.0
    assert any(t.startswith("Closest:") for t, _ in ops_predict.summary_lines(scene))
    from _uilayout import draw_panel, operators, texts

    calls = draw_panel(ops_predict.INGRESS_PT_predict)
    assert "ingress.predict" in operators(calls) and any("Closest:" in t for t in texts(calls))


def test_seat_offset_edit_repredicts_and_undo_restores():
    from ingress_addon.blender import props

    scene = _setup()
    assert bpy.ops.ingress.predict() == {"FINISHED"}
    rig = _rig()
    last = _last_pelvis_z(rig)
    bpy.ops.ed.undo_push(message="predicted")
    s0 = props.settings(scene).s
    props.settings(scene).s = s0 + 0.04  # the Mock-up field: the hook predicts again (Live)
    action = rig.ob.animation_data.action
    assert props.settings(scene).preset == props.CUSTOM and "custom" in action.name
    assert _last_pelvis_z(rig) - last == pytest.approx(0.04, abs=0.003)
    # the operator's own undo step
    assert bpy.ops.ingress.predict("EXEC_DEFAULT", True) == {"FINISHED"}
    bpy.ops.ed.undo()
    scene = bpy.context.scene
    assert props.settings(scene).s == pytest.approx(s0)
    assert _last_pelvis_z(_rig()) == pytest.approx(last, abs=1e-5)


def _last_pelvis_z(rig) -> float:
    end = bpy.context.scene.frame_end
    return float(blender_positions(rig, [end])[0, PELVIS, 2])


def test_outside_the_captured_range_still_predicts_with_a_warning():
    from ingress_addon.blender import ops_predict, props

    scene = _setup()
    props.settings(scene).d = 1.30  # far above the captured roofs
    assert bpy.ops.ingress.predict() == {"FINISHED"}
    group = ops_predict.settings(scene)
    assert "d 239 mm above" in group.outside and "outside the captured range" in group.last_message
    assert any("Outside the captured range" in t for t, _ in ops_predict.summary_lines(scene))


def test_bad_input_leaves_the_scene_untouched():
    from ingress_addon.blender import ops_predict, props

    scene = bpy.context.scene
    before = _state()
    with pytest.raises(RuntimeError, match="no motions in the library"):
        bpy.ops.ingress.predict()
    assert _state() == before
    scene = _setup()
    assert bpy.ops.ingress.predict() == {"FINISHED"}
    from ingress_addon.blender import compat

    action = _rig().ob.animation_data.action
    keys = [tuple(k.co) for k in compat.action_fcurves(action)[0].keyframe_points]
    before = _state()
    props.settings(scene).headliner = 0.9  # not a valid layout: the live update refuses, nothing changes
    assert "headliner" in ops_predict.settings(scene).last_message
    assert _state() == before
    assert [tuple(k.co) for k in compat.action_fcurves(action)[0].keyframe_points] == keys
    with pytest.raises(RuntimeError, match="headliner"):
        bpy.ops.ingress.predict()
    assert _state() == before
    props.settings(scene).headliner = 0.18
    before = _state()
    # the map point without a trained map
    ops_predict.settings(scene).use_map_point = True
    with pytest.raises(RuntimeError, match="no motion map"):
        bpy.ops.ingress.predict()
    assert _state() == before
    ops_predict.settings(scene).use_map_point = False
    # an armature target that is not chosen
    from ingress_addon.blender import ops_synthesis

    ops_synthesis.settings(scene).target = "ARMATURE"
    before = _state()
    with pytest.raises(RuntimeError, match="choose the armature"):
        bpy.ops.ingress.predict()
    assert _state() == before


def test_map_point_weights_choose_the_motions():
    from ingress_addon.blender import map_model, ops_predict, props

    scene = _setup()
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    mmap = map_model.load_map(scene)
    centre = mmap.group_centres("label")["A_head_first"]
    map_model.set_point(scene, centre)
    ops_predict.settings(scene).use_map_point = True
    assert bpy.ops.ingress.predict() == {"FINISHED"}
    w = dict(zip(mmap.ids, np.ravel(mmap.weights(np.asarray(map_model.get_point(scene))))))
    pred = ops_predict.scene_predictor().predict(props.layout_from_scene(scene), map_weights=w,
                                                 target=_rig().target)
    assert pred.weights and all(w[k] > 0.0 for k in pred.weights)
    rig = _rig()
    frames = np.arange(0, pred.frames, 11)
    err = np.linalg.norm(blender_positions(rig, frames + 1) - pred.positions[frames], axis=-1)
    assert err.max() < 1e-3
