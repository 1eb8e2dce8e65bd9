"""Prediction in the sidebar: the Mock-up panel's layout drives the manikin's predicted motion.

API (the operator, the layout-change hook and the tests use it)::

    predict_scene(scene) -> Prediction     # checks, predicts for the scene's layout, writes the action
    on_layout_changed(scene)               # props' layout update calls this: re-predict when Live

The captured motions are the scene's motion library (every usable library motion, as core.synthesis.predict
Captured records); the target body is the Synthesis panel's (manikin of a stature / percentile, or
an armature); the strategy is chosen here, or the motion map's point (its weights inside each
captured car and person).  The prediction (core.synthesis.predict: layout-space GP weights,
then synthesis' constraint step for the layout) is written with issue 10's rig writer onto the
target, and its closest approach to the door frame and roof (core.car.clearance, the review issue's
measure) is shown with the GP's uncertainty and how far outside the captured range the layout is.

Everything that can fail (no library, a motion without the joints or events, a bad layout, a bad
target) is checked and the motion computed before the scene is touched: on failure the scene is as
it was and the panel says why.  Outside the captured range it still predicts, with a warning.

Live: a layout slider fires an update per step; ``on_layout_changed`` only asks the coalescer
(blender/live.py, ``LIVE``) for an update, whose timer writes a preview (no collision passes, every
third frame keyed, no clearance) while the slider moves and the full prediction once it rests.

The strategy enum's items keep their number whatever else is imported (a stable hash of the label),
so a new strategy that sorts earlier does not change the selection; item 0, the default until one is
chosen, is "First (<the first strategy by name>)"; the items are kept alive (Blender's EnumProperty
keeps pointers to the strings an items callback returns).
"""

from __future__ import annotations

import json
import zlib
from typing import Any

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty

from ..core.body.manikin import Manikin, ManikinError
from ..core.body.skeleton import EVENTS, JOINTS
from ..core.car.clearance import min_clearance
from ..core.car.layout import LayoutError
from ..core.synthesis import predict as core_predict
from ..core.synthesis.synthesizer import SynthesisError
from . import library, live, map_model, motion_read, ops_synthesis, props, rig_writer
from .ui import SubPanel, _wrap

PREDICT_PROP = "ingress_prediction"
NO_STRATEGY = "NONE"

_cache: dict[str, Any] = {"key": None, "predictor": None}
_strategy_items: list[tuple[str, str, str, int]] = []
_strategy_item: dict[str, tuple[str, str, str, int]] = {}
"""Every item ever returned, by label: Blender keeps pointers to an items callback's strings."""
_first_item: dict[str, tuple[str, str, str, int]] = {}
"""The number-0 item (the default: the first strategy), by the strategy it names."""
_updating = False


class PredictSceneError(ValueError):
    """Prediction cannot run in this scene (message for the user)."""


def strategy_number(label: str) -> int:
    """The enum number of a strategy: a hash of its label, so it does not move when others are added
    (0 is the "no strategy" item)."""
    return zlib.crc32(label.encode("utf-8")) % 0x7FFFFFFE + 1


def _strategies(self, context) -> list[tuple[str, str, str, int]]:
    labels = sorted({a.ingress.strategy for a in library.usable_actions() if a.ingress.strategy})
    items, used = [], set()
    for s in labels:
        item = _strategy_item.get(s)
        if item is None:
            n = strategy_number(s)
            while n in {it[3] for it in _strategy_item.values()}:  # a hash clash: next free number
                n = n % 0x7FFFFFFE + 1
            item = _strategy_item[s] = (s, s.replace("_", " "), f"Predict the {s} strategy", n)
        if item[3] not in used:
            used.add(item[3])
            items.append(item)
    first = labels[0] if labels else ""
    if first not in _first_item:
        _first_item[first] = (
            (NO_STRATEGY, f"First ({first.replace('_', ' ')})", "The first strategy by name, until you "
             "choose one", 0) if first else
            (NO_STRATEGY, "(no strategy)", "Import motions with a strategy label first", 0))
    items = [_first_item[first], *items]
    if _strategy_items != items:
        _strategy_items[:] = items
    return _strategy_items


class INGRESS_PG_predict(bpy.types.PropertyGroup):
    """Prediction settings of the scene and what the last prediction reported"""

    __annotations__ = {
        "strategy": EnumProperty(name="Strategy", items=_strategies,
                                 description="Strategy whose captured motions the prediction blends"),
        "use_map_point": BoolProperty(name="Map Point", default=False,
                                      description="Blend by the motion map's weights at the map point "
                                      "(within each captured car and person) instead of one strategy"),
        "live": BoolProperty(name="Live", default=True,
                             description="Predict again whenever the Mock-up layout changes"),
        "uncertainty": FloatProperty(name="Uncertainty", default=-1.0, options={"HIDDEN"}, unit="LENGTH",
                                     description="Expected joint error of the last prediction (m; -1 none)"),
        "outside": StringProperty(name="Outside", default="", options={"HIDDEN"},
                                  description="How far the layout is outside the captured range"),
        "clearance": FloatProperty(name="Clearance", default=0.0, options={"HIDDEN"}, unit="LENGTH"),
        "clearance_where": StringProperty(name="Where", default="", options={"HIDDEN"}),
        "last_action": StringProperty(name="Last Action", default="", options={"HIDDEN"}),
        "last_message": StringProperty(name="Last Message", default="", options={"HIDDEN"}),
    }


def settings(scene) -> INGRESS_PG_predict:
    return props.settings(scene).predict


# ------------------------------------------------------------------------------------------
# the pieces
# ------------------------------------------------------------------------------------------


def _library_key() -> tuple:
    return tuple((a.name, a.ingress.event_version, a.ingress.layout_json, a.ingress.frames,
                  tuple(a.ingress.placement), a.ingress.strategy, a.ingress.subject, a.ingress.stature)
                 for a in library.usable_actions())


def scene_predictor() -> core_predict.Predictor:
    """A Predictor over the library's usable motions (cached until the library changes)."""
    key = _library_key()
    if _cache["key"] == key and _cache["predictor"] is not None:
        return _cache["predictor"]
    if not key:
        raise PredictSceneError("no motions in the library: import captured motions first")
    captured = []
    for action in library.usable_actions():
        try:
            motion = motion_read.motion_positions(action)
        except library.LibraryError as exc:
            raise PredictSceneError(str(exc)) from None
        missing = [j for j in JOINTS if j not in motion.joints]
        if missing:
            raise PredictSceneError(f"motion '{action.name}': prediction needs every joint; no "
                                    f"{', '.join(missing[:4])}")
        events = library.event_frames(action)
        if any(events.get(e) is None for e in EVENTS):
            raise PredictSceneError(f"motion '{action.name}': an event is missing (fix it in Events)")
        positions = motion.positions[:, [motion.joints.index(j) for j in JOINTS]]
        ing = action.ingress
        stature = float(ing.stature) or core_predict.estimate_stature(positions)
        frames = {e: float(events[e]) for e in EVENTS}
        layout = library.action_layout(action)
        captured.append(core_predict.Captured(action.name, ing.strategy, ing.subject or action.name,
                                              positions, float(ing.fps), frames, layout, stature))
    try:
        predictor = core_predict.Predictor(core_predict.Library.from_captured(captured))
    except core_predict.PredictionError as exc:
        raise PredictSceneError(str(exc)) from None
    _cache.update(key=key, predictor=predictor)
    return predictor


def _target_body(scene) -> Manikin:
    """The Synthesis panel's target as a Manikin, without touching the scene."""
    group = ops_synthesis.settings(scene)
    if group.target == "ARMATURE":
        if group.armature is None:
            raise PredictSceneError("choose the armature to write the motion to (Synthesis > Target)")
        return rig_writer.rig_target(group.armature).target
    return Manikin.from_stature(*ops_synthesis._manikin_params(group))


def _predicted_action(ob):
    adt = ob.animation_data
    action = adt.action if adt is not None else None
    return action if action is not None and action.get(PREDICT_PROP) else None


def _quick(predictor: core_predict.Predictor, on: bool) -> None:
    """Collision passes off (on=True) or back on for the predictor's prepared synthesisers."""
    for pair in predictor._synths.values():
        for synth in pair:
            synth.collide = not on


def predict_scene(scene, preview: bool = False) -> core_predict.Prediction:
    """Predict for the scene's layout and write the motion onto the target (module docstring).
    preview: the fast slider preview (no collision passes, every third frame keyed, no clearance)."""
    group = settings(scene)
    predictor = scene_predictor()
    try:
        layout = props.layout_from_scene(scene)
    except LayoutError as exc:
        raise PredictSceneError(str(exc)) from None
    strategy, map_weights = group.strategy, None
    if group.use_map_point:
        try:
            mmap = ops_synthesis._checked_map(scene)
        except ops_synthesis.SynthesisSceneError as exc:
            raise PredictSceneError(str(exc)) from None
        pt = map_model.get_point(scene)
        map_weights = dict(zip(mmap.ids, (float(w) for w in np.ravel(mmap.weights(np.asarray(pt))))))
        strategy = f"({pt[0]:+.2f}, {pt[1]:+.2f})"
    elif strategy in ("", NO_STRATEGY) and predictor.strategies:
        strategy = sorted(predictor.strategies)[0]  # the default item: the first strategy by name
    if map_weights is None and strategy not in predictor.strategies:
        raise PredictSceneError(f"no captured motion of strategy '{strategy}' in the library "
                                f"(strategies: {', '.join(predictor.strategies) or 'none'})")
    body = _target_body(scene)
    try:
        if preview:
            _quick(predictor, True)
        pred = predictor.predict(layout, strategy=None if map_weights else strategy, target=body,
                                 map_weights=map_weights, name=f"Predicted {strategy}")
    except (core_predict.PredictionError, SynthesisError) as exc:
        raise PredictSceneError(str(exc)) from None
    finally:
        if preview:
            _quick(predictor, False)
    clearance = None if preview else min_clearance(pred.positions, pred.stature, layout)
    # the scene changes from here on
    rig = ops_synthesis._target_rig(scene, ops_synthesis.settings(scene), create=True)
    positions, frames = pred.positions, None
    if preview:
        rows = ops_synthesis.preview_rows(positions.shape[0])
        positions, frames = positions[rows], rows + 1.0
    action = rig_writer.write_action(rig, positions, f"Predicted {strategy} ({layout.name})",
                                     action=_predicted_action(rig.ob), frames=frames)
    action[PREDICT_PROP] = True
    action["ingress_events"] = json.dumps(pred.event_frames)
    action["ingress_layout"] = json.dumps(layout.to_dict())
    action["ingress_preview"] = bool(preview)
    action.use_fake_user = False
    ops_synthesis._set_if_changed(scene, "frame_start", 1)
    ops_synthesis._set_if_changed(scene, "frame_end", pred.frames)
    ops_synthesis._set_if_changed(scene.render, "fps", int(round(pred.fps)))
    group.uncertainty = pred.uncertainty_m if pred.uncertainty_m is not None else -1.0
    group.outside = pred.summary_outside()
    if clearance is not None:
        group.clearance = clearance[0]
        group.clearance_where = f"{clearance[1]} to {clearance[2]}, frame {clearance[3] + 1}"
    group.last_action = action.name
    group.last_message = " ".join(pred.warnings)
    ops_synthesis._show_only(rig.ob)
    return pred


def on_layout_changed(scene) -> None:
    """Called by props when the Mock-up layout changes: predict again when Live and a prediction was
    made in this scene (coalesced, see the module docstring); failures go to the panel's message (an
    edit is never refused)."""
    if _updating or not hasattr(props.settings(scene), "predict"):
        return
    group = settings(scene)
    if not group.live or not group.last_action:
        return
    LIVE.request(scene, None)


def _live_work(scene_name: str, _value: Any, preview: bool) -> None:
    global _updating
    scene = bpy.data.scenes.get(scene_name)
    if scene is None or not hasattr(scene, "ingress") or not hasattr(props.settings(scene), "predict"):
        return
    group = settings(scene)
    if not group.live:
        return
    _updating = True
    try:
        with ops_synthesis.single_blas_thread():  # small matrices: a second BLAS thread only waits
            predict_scene(scene, preview=preview)
    except _ERRORS as exc:
        group.last_message = str(exc)
    finally:
        _updating = False


LIVE = live.LiveUpdate("layout", _live_work)


_ERRORS = (PredictSceneError, rig_writer.RigError, ManikinError, LayoutError, SynthesisError,
           core_predict.PredictionError)


class INGRESS_OT_predict(bpy.types.Operator):
    """Predict the ingress motion for the Mock-up layout and write it onto the Synthesis target"""

    bl_idname = "ingress.predict"
    bl_label = "Predict for Layout"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context) -> set:
        try:
            pred = predict_scene(context.scene)
        except _ERRORS as exc:
            settings(context.scene).last_message = str(exc)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for w in pred.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"{pred.motion.name}: {pred.frames} frames, {len(pred.weights)} motions "
                    "took part")
        return {"FINISHED"}


# ------------------------------------------------------------------------------------------
# the sub-panel (under Mock-up)
# ------------------------------------------------------------------------------------------


def summary_lines(scene) -> list[tuple[str, str]]:
    """(text, icon) rows of the panel (tested headless)."""
    group = settings(scene)
    rows: list[tuple[str, str]] = []
    if group.last_action:
        margin = props.settings(scene).review.margin if hasattr(props.settings(scene), "review") else 0.02
        rows.append((f"Closest: {group.clearance * 1000:.0f} mm, {group.clearance_where}",
                     "ERROR" if group.clearance < margin else "CHECKMARK"))
        if group.uncertainty >= 0.0:
            rows.append((f"Uncertainty about {group.uncertainty * 1000:.0f} mm", "INFO"))
        if group.outside:
            rows.append((f"Outside the captured range: {group.outside}", "ERROR"))
    if group.last_message:
        for i, line in enumerate(_wrap(group.last_message, 38)):
            rows.append((line, "ERROR" if i == 0 else "BLANK1"))
    return rows


class INGRESS_PT_predict(SubPanel, bpy.types.Panel):
    """Predict how people get into this layout, from the captured motions of other layouts"""

    bl_idname = "INGRESS_PT_predict"
    bl_label = "Prediction for the Mock-up"
    bl_order = 5  # right under Mock-up (0), whose layout drives it

    def draw(self, context: Any) -> None:
        layout = self.layout
        group = settings(context.scene)
        col = layout.column(align=True)
        col.use_property_split = True
        col.use_property_decorate = False
        col.prop(group, "use_map_point")
        if not group.use_map_point:
            col.prop(group, "strategy")
        col.prop(group, "live")
        layout.operator("ingress.predict", icon="ARMATURE_DATA")
        box = None
        for text, icon in summary_lines(context.scene):
            box = box or layout.box()
            box.label(text=text, icon=icon)


CLASSES = (INGRESS_PG_predict, INGRESS_OT_predict, INGRESS_PT_predict)


def register_extra() -> None:
    props.add_settings("predict", INGRESS_PG_predict)


def unregister_extra() -> None:
    LIVE.cancel()
    props.remove_settings("predict")
    _cache.update(key=None, predictor=None)
