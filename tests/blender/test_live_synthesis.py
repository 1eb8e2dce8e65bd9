"""Live synthesis and prediction in the sidebar: the group representative synthesised once and named
after its group, the Predict Live slider coalesced into a preview and the full prediction, and the
enum items (Predict's strategy, the import dialog's Layout) stable and kept alive."""

from __future__ import annotations

import json
from pathlib import Path

import bpy
import numpy as np
import pytest

from ingress_addon.blender import (
    compat,
    library_import,
    map_model,
    ops_import,
    ops_predict,
    ops_synthesis,
    props,
)

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
TRAIN = ["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
         "car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1"]


def _import(stems):
    return library_import.import_motions(bpy.context.scene, [str(CLIPS / f"{s}.bvh") for s in stems])


@pytest.fixture
def counted(monkeypatch):
    runs = []
    real = ops_synthesis.synthesize_scene

    def counting(scene, point=None, name=None, preview=False):
        runs.append((name, preview))
        return real(scene, point, name, preview)

    monkeypatch.setattr(ops_synthesis, "synthesize_scene", counting)
    return runs


def test_group_representative_with_live_on_synthesises_once_and_keeps_its_name(counted):
    _import(TRAIN)
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    scene = bpy.context.scene
    group = ops_synthesis.settings(scene)
    assert group.live  # the default
    centre = map_model.load_map(scene).group_centres("label")["A_head_first"]
    assert bpy.ops.ingress.synthesize(group="A_head_first") == {"FINISHED"}
    assert counted == [("Synth A_head_first", False)]  # not again for the moved point
    assert group.last_action == "Synth A_head_first"
    assert bpy.data.actions.get("Synth A_head_first") is not None
    assert map_model.get_point(scene) == pytest.approx(centre, abs=1e-5)
    assert group.live  # still on, and a later move re-synthesises
    map_model.set_point(scene, (centre[0] + 0.05, centre[1]))
    assert len(counted) == 2 and group.last_action.startswith("Synth (")


def test_assigning_live_unchanged_does_not_resynthesise_inside_quiet_point(counted):
    _import(TRAIN)
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    group = ops_synthesis.settings(bpy.context.scene)
    with ops_synthesis.quiet_point():
        group.live = True  # an unchanged assignment still fires the update in Blender
        map_model.set_point(bpy.context.scene, (0.1, 0.1))
    assert counted == []


# ------------------------------------------------------------------------------------------
# Predict
# ------------------------------------------------------------------------------------------


def _predict_setup():
    from ingress_addon.core.car.layout import PRESETS, from_dict

    _import(["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
             "car3_sports_A_head_first_M95_t1"])
    scene = bpy.context.scene
    side = json.loads((CLIPS / "car4_sedan_A_head_first_F50_t0.json").read_text())["layout"]
    props.store_layout(scene, from_dict({**PRESETS["car4_sedan"].to_dict(), **side}))
    ops_predict.settings(scene).strategy = "A_head_first"
    return scene


def test_predict_live_slider_is_coalesced(monkeypatch):
    scene = _predict_setup()
    assert bpy.ops.ingress.predict() == {"FINISHED"}
    group = ops_predict.settings(scene)
    action = bpy.data.actions[group.last_action]
    full_keys = len(compat.action_fcurves(action)[0].keyframe_points)
    clearance, layout_before = group.clearance, action["ingress_layout"]
    clock = [50.0]
    live = ops_predict.LIVE
    monkeypatch.setattr(live, "deferred", True)
    monkeypatch.setattr(live, "clock", lambda: clock[0])
    runs = []
    real = ops_predict.predict_scene
    monkeypatch.setattr(ops_predict, "predict_scene", lambda s, preview=False: (runs.append(preview),
                                                                                 real(s, preview))[1])
    try:
        lay = props.settings(scene)
        for _ in range(5):  # five slider steps
            lay.s += 0.004  # Seat Offset
        assert runs == [] and bpy.app.timers.is_registered(live._tick)
        assert live.tick() == live.settle and runs == [True]
        assert action["ingress_preview"]
        assert len(compat.action_fcurves(action)[0].keyframe_points) < full_keys
        assert group.clearance == clearance  # the preview does not recompute the clearance
        clock[0] += 2 * live.settle
        assert live.tick() is None and runs == [True, False]
        assert not action["ingress_preview"]
        assert action["ingress_layout"] != layout_before
        assert json.loads(action["ingress_layout"]) == props.layout_from_scene(scene).to_dict()
    finally:
        live.cancel()


def test_strategy_selection_survives_a_strategy_that_sorts_earlier():
    """The enum was numbered by sorted position: importing an earlier-sorting strategy moved the
    selection to it."""
    scene = bpy.context.scene
    _import(["car1_small_wagon_B_hips_first_F50_t0"])
    group = ops_predict.settings(scene)
    group.strategy = "B_hips_first"
    _import(["car1_small_wagon_A_head_first_F05_t0"])  # "A_..." sorts before "B_..."
    assert group.strategy == "B_hips_first"
    items = ops_predict._strategies(group, bpy.context)
    assert [i[0] for i in items] == [ops_predict.NO_STRATEGY, "A_head_first", "B_hips_first"]
    again = ops_predict._strategies(group, bpy.context)
    assert again is items and all(a[0] is b[0] and a[1] is b[1] for a, b in zip(items, again))
    assert items[2][3] == ops_predict.strategy_number("B_hips_first")


def test_unchosen_strategy_is_the_first_by_name():
    """The default (nothing chosen yet) predicts the first strategy, as the old position-0 item did,
    and says so, without Blender's 'current value matches no enum' for the unset property."""
    from ingress_addon.core.car.layout import PRESETS

    scene = bpy.context.scene
    _import(["car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1",
             "car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0"])
    group = ops_predict.settings(scene)
    assert group.strategy == ops_predict.NO_STRATEGY
    assert ops_predict._strategies(group, bpy.context)[0][1] == "First (A head first)"
    props.store_layout(scene, PRESETS["car3_sports"])
    pred = ops_predict.predict_scene(scene)
    assert pred.motion.name == "Predicted A_head_first"
    assert all(i.startswith("car") and "_A_head_first_" in i for i in pred.weights)


def test_no_strategy_item_is_selectable_and_refused_with_a_message():
    scene = bpy.context.scene
    group = ops_predict.settings(scene)
    items = ops_predict._strategies(group, bpy.context)
    assert items[0][0] == ops_predict.NO_STRATEGY  # not "" (a separator: nothing selectable)
    assert group.strategy == ops_predict.NO_STRATEGY
    with pytest.raises(RuntimeError, match="no motions in the library"):
        bpy.ops.ingress.predict()
    assert "no motions in the library" in group.last_message


def test_import_layout_enum_items_are_kept_alive():
    first = ops_import._layout_items(None, bpy.context)
    second = ops_import._layout_items(None, bpy.context)
    assert first[0][0] == ops_import.SCENE_LAYOUT and len(first) > 1
    for a, b in zip(first, second):  # the very same string objects: nothing freed under Blender
        assert a[0] is b[0] and a[1] is b[1] and a[2] is b[2]


@pytest.mark.parametrize("mode", ["none", "keyframes"])
def test_preview_keeps_lengths_events_and_frames_of_the_full_motion(monkeypatch, mode):
    """The drag preview skips collision passes, not the lengths and contacts: same frames and events,
    every link its target length, and within a bounded distance of the full motion."""
    from ingress_addon.core.body.manikin import link_lengths_of

    _import(TRAIN)
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    scene = bpy.context.scene
    monkeypatch.setattr(ops_synthesis, "PREVIEW_COLLISIONS", mode)
    mmap = ops_synthesis._checked_map(scene)
    model = ops_synthesis.core_synthesis.SynthesisModel(mmap, ops_synthesis.scene_exemplars(scene, mmap))
    target = ops_synthesis.Manikin.from_stature(1.70)
    layout = props.layout_from_scene(scene)
    for pt in (tuple(mmap.latent[0]), tuple(mmap.latent.mean(0))):
        full = ops_synthesis.synthesize_point(model, pt, target, layout, "f")
        quick = ops_synthesis.synthesize_point(model, pt, target, layout, "p", preview=True)
        assert quick.motion.frames == full.motion.frames and quick.event_frames == full.event_frames
        lengths = np.stack([link_lengths_of(pose) for pose in quick.motion.positions])  # every frame
        assert abs(lengths - target.link_lengths[None, :]).max() < 2e-3
        assert quick.variance == pytest.approx(full.variance)
        assert abs(quick.motion.positions - full.motion.positions).max() < 0.5


def test_synthesis_panel_says_when_the_action_is_a_preview():
    from _uilayout import draw_panel, texts

    from ingress_addon.blender import ui_synthesis

    _import(TRAIN)
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    scene = bpy.context.scene
    ops_synthesis.synthesize_scene(scene, (0.0, 0.0), preview=True)
    shown = texts(draw_panel(ui_synthesis.INGRESS_PT_synthesis))
    assert any(t.startswith("Action: ") and t.endswith("(preview)") for t in shown)
    ops_synthesis.synthesize_scene(scene, (0.0, 0.0))
    shown = texts(draw_panel(ui_synthesis.INGRESS_PT_synthesis))
    assert any(t.startswith("Action: ") for t in shown) and not any("(preview)" in t for t in shown)


def test_drag_preparation_is_not_reused_for_another_body(monkeypatch):
    """The previews of one drag reuse its checks and rig mapping; a changed stature (or layout) must
    not get the old manikin's."""
    from ingress_addon.blender import manikin

    _import(TRAIN)
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    scene = bpy.context.scene
    group = ops_synthesis.settings(scene)
    group.live, group.target, group.use_percentile, group.stature = True, "MANIKIN", False, 1.75
    live = ops_synthesis.LIVE
    monkeypatch.setattr(live, "deferred", True)
    try:
        map_model.set_point(scene, (0.0, 0.0))
        live.tick()
        assert bpy.data.objects[manikin.OBJECT_NAME]["ingress_stature"] == pytest.approx(1.75)
        map_model.set_point(scene, (0.05, 0.0))
        live.tick()  # same drag: reused
        assert ops_synthesis._drag["key"] is not None
        live.cancel()  # the drag ends without a full run (e.g. Live turned off meanwhile)
        group.stature = 1.60
        map_model.set_point(scene, (0.1, 0.0))
        live.tick()
        assert bpy.data.objects[manikin.OBJECT_NAME]["ingress_stature"] == pytest.approx(1.60)
    finally:
        live.cancel()


def test_undo_landing_on_a_preview_or_another_point_asks_for_the_full_motion(monkeypatch):
    """In the window the UI pushes the undo step of a Point-field drag before the timer writes the
    full motion; after undo / redo the add-on asks for the point again."""
    _import(TRAIN)
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    scene = bpy.context.scene
    group = ops_synthesis.settings(scene)
    group.live = True
    ops_synthesis.synthesize_scene(scene, (0.0, 0.0))  # a full motion at the map point (0, 0)
    live = ops_synthesis.LIVE
    assert not ops_synthesis.resync_after_undo(scene)  # background: never (all synchronous)
    monkeypatch.setattr(live, "deferred", True)
    try:
        assert not ops_synthesis.resync_after_undo(scene)  # the action matches the point
        with ops_synthesis.quiet_point():
            map_model.set_point(scene, (0.2, 0.1))  # the state an undo step may hold
        assert ops_synthesis.resync_after_undo(scene) and live.pending[1] == pytest.approx((0.2, 0.1))
        live.cancel()
        ops_synthesis.synthesize_scene(scene, (0.2, 0.1), preview=True)
        assert ops_synthesis.resync_after_undo(scene)  # a preview: the full motion is asked for
        live.flush()
        assert not bpy.data.actions[group.last_action]["ingress_preview"]
        assert not ops_synthesis.resync_after_undo(scene)
    finally:
        live.cancel()
