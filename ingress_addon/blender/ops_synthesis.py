"""Synthesis in the sidebar: a motion for the map point, written live onto the manikin or a rig.

API (the operators, the point listener, the ``synthesize`` CLI and the tests use it)::

    synthesize_scene(scene, point=None, name=None) -> SynthesisResult   # checks, synthesises, writes
    scene_for_result(scene, result, target, layout)                     # CLI .blend: mock-up + manikin

Settings: ``scene.ingress.synthesis`` (INGRESS_PG_synthesis): the target (the manikin for a
stature / sex / percentile, or an armature), Live (re-synthesise whenever the map point moves, via
map_model's point listener), and what the last run reported (variance, warnings).

Everything that can fail (no map, a stale map, a rig that does not map, bad layout) is checked and
the motion computed before the scene is touched: on failure the rig's actions and the scene are as
they were.  The synthesised action is marked ``ingress_synthesis`` and rewritten in place by the
next run on the same rig, named after the point ("Synth (+0.12, -0.40)") or the group.

Live (blender/live.py): a moving point only records the latest value; a timer then writes a fast
preview (no collision passes, see PREVIEW_COLLISIONS; keyed on every PREVIEW_STEP-th frame) while
the point keeps moving, and the full-quality motion once it rests for
live.SETTLE seconds or the pick ends.  Background mode has no timers: the full motion at once.
"""

from __future__ import annotations

import copy
import json
import os
from contextlib import contextmanager
from typing import Any

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, EnumProperty, FloatProperty, PointerProperty, StringProperty

from ..core import limits
from ..core.body.manikin import SEXES, Manikin, ManikinError
from ..core.car.layout import LayoutError
from ..core.map.blas import single_blas_thread
from ..core.synthesis import synthesizer as core_synthesis
from ..core.synthesis.synthesizer import SynthesisError, SynthesisResult
from . import library, live, map_model, motion_events, motion_read, props, rig_writer
from . import manikin as manikin_scene

SYNTH_PROP = "ingress_synthesis"
PREVIEW_STEP = 3
"""The drag preview keys every PREVIEW_STEP-th frame (and the last); linear keys fill the rest."""
PREVIEW_COLLISIONS = "none"
"""The drag preview's collision passes: "none" (lengths and contacts only; ~4 ms for 80 exemplars)
or "keyframes" (at the ~10 keyframes only: about half the deviation from the full motion, but
10-50 ms, more than a 60 fps frame); benchmarks/results/live.md has both measured."""

_exemplars: dict[str, Any] = {"key": None, "list": None}
_drag: dict[str, Any] = {"key": None, "prep": None}
_preview_synth: dict[str, Any] = {"full": None, "synth": None}
_quiet = {"depth": 0}
"""> 0 while the point is moved by code that has synthesised already (a group representative)."""


class SynthesisSceneError(ValueError):
    """Synthesis cannot run in this scene (message for the user)."""


def _on_live(self, context) -> None:
    # Blender runs an update on every assignment, also of an unchanged value: only a change to on
    # synthesises (and it goes through the coalescer like a point move)
    if self.live and not _quiet["depth"]:
        LIVE.request(self.id_data, map_model.get_point(self.id_data))


@contextmanager
def quiet_point():
    """Within: moving the map point does not re-synthesise (the caller has written the motion)."""
    _quiet["depth"] += 1
    try:
        yield
    finally:
        _quiet["depth"] -= 1


def _is_armature(self, ob) -> bool:
    return ob.type == "ARMATURE"


class INGRESS_PG_synthesis(bpy.types.PropertyGroup):
    """Synthesis target and live update"""

    __annotations__ = {
        "target": EnumProperty(name="Target", default="MANIKIN", items=[
            ("MANIKIN", "Manikin", "The add-on's manikin for a stature (built in the scene)", 0),
            ("ARMATURE", "Armature", "Your own armature (bones named as CMU, Mixamo or the add-on's)", 1)]),
        "armature": PointerProperty(type=bpy.types.Object, name="Armature", poll=_is_armature,
                                    description="The armature the motion is written to"),
        "stature": FloatProperty(name="Stature", default=1.75, min=limits.STATURE.lo,
                                 max=limits.STATURE.hi, unit="LENGTH",
                                 subtype="DISTANCE", description="Standing height of the manikin (metres)"),
        "use_percentile": BoolProperty(name="From Percentile", default=False,
                                       description="Take the stature from sex and percentile"),
        "sex": EnumProperty(name="Sex", items=[(s, s.title(), f"{s.title()} stature distribution", i)
                                               for i, s in enumerate(SEXES)], default="male"),
        "percentile": FloatProperty(name="Percentile", default=50.0, min=limits.PERCENTILE.lo,
                                    max=limits.PERCENTILE.hi,
                                    description="Stature percentile of the sex"),
        "live": BoolProperty(name="Live", default=True, update=_on_live,
                             description="Re-synthesise whenever the map point moves"),
        "variance": FloatProperty(name="Variance", default=-1.0, options={"HIDDEN"},
                                  description="Predictive variance of the map at the last point (-1: none)"),
        "certainty": FloatProperty(name="Certainty", default=-1.0, options={"HIDDEN"}),
        "last_message": StringProperty(name="Last Message", default="", options={"HIDDEN"}),
        "last_action": StringProperty(name="Last Action", default="", options={"HIDDEN"}),
        "bvh_path": StringProperty(name="Motion File", subtype="FILE_PATH", default="//synthesis.bvh",
                                   description="Where the export writes: .bvh, .fbx or .glb"),
    }


def settings(scene) -> INGRESS_PG_synthesis:
    return props.settings(scene).synthesis


# ------------------------------------------------------------------------------------------
# the pieces
# ------------------------------------------------------------------------------------------


def _checked_map(scene):
    try:
        mmap = map_model.load_map(scene)
    except ValueError as exc:
        raise SynthesisSceneError(str(exc)) from None
    if mmap is None:
        raise SynthesisSceneError("no motion map yet: import motions and train the map first")
    reasons = map_model.stale_reasons(scene)
    if reasons:
        raise SynthesisSceneError("the map is out of date (" + "; ".join(reasons) + "): retrain it first")
    return mmap


def scene_exemplars(scene, mmap) -> list:
    """The map's motions as synthesis exemplars, from the library actions (cached per training)."""
    key = (map_model.props.settings(scene).map.model_token, tuple(mmap.ids), tuple(mmap.stamps))
    if _exemplars["key"] == key:
        return _exemplars["list"]
    out = []
    for motion_id, events in zip(mmap.ids, mmap.events):
        action = bpy.data.actions.get(motion_id)
        if action is None or not library.is_motion(action):
            raise SynthesisSceneError(f"motion '{motion_id}' of the map is not in the library: "
                                      "retrain the map")
        try:
            motion = motion_read.motion_positions(action)
            ex = core_synthesis.exemplar_from_motion(
                motion, library.event_frames(action), library.action_layout(action), motion_id=motion_id,
                label=action.ingress.strategy, subject=action.ingress.subject,
                stature=action.ingress.stature or None)
        except (library.LibraryError, SynthesisError, LayoutError) as exc:
            raise SynthesisSceneError(str(exc)) from None
        out.append(ex)
    _exemplars.update(key=key, list=out)
    return out


def _manikin_params(group) -> tuple[float | None, str, float]:
    if group.use_percentile:
        return None, group.sex, group.percentile
    return float(group.stature), group.sex, group.percentile


def _target_rig(scene, group, create: bool) -> rig_writer.RigTarget | None:
    if group.target == "ARMATURE":
        if group.armature is None:
            raise SynthesisSceneError("choose the armature to write the motion to (Target: Armature)")
        return rig_writer.rig_target(group.armature)
    stature, sex, pct = _manikin_params(group)
    want = Manikin.from_stature(stature, sex, pct)
    ob = bpy.data.objects.get(manikin_scene.OBJECT_NAME)
    same = ob is not None and abs(ob.get("ingress_stature", 0) - want.stature) < 1e-6
    if same and ob.get(manikin_scene.MANIKIN_PROP):
        return rig_writer.rig_target(ob, want.stature)
    if not create:
        return None
    ob = manikin_scene.build_manikin(scene, stature, sex, pct)
    return rig_writer.rig_target(ob, want.stature)


def _synth_action(ob):
    adt = ob.animation_data
    action = adt.action if adt is not None else None
    return action if action is not None and action.get(SYNTH_PROP) else None


def _prepare(scene, group, preview: bool) -> tuple:
    """(map, synthesis model, layout, rig target, reused), every check done.  A drag's previews reuse the
    first preview's (the map, library and layout cannot change under a dragging mouse; the rig is
    looked up again by name and pointer); the full-quality run always checks afresh and ends the
    reuse, and so do undo, redo and file load (``_forget_drag``)."""
    lay = props.settings(scene)
    key = (scene.as_pointer(), lay.map.model_token, group.target,
           group.armature.name if group.armature is not None else "", _manikin_params(group),
           lay.door_side, tuple(float(getattr(lay, name)) for name, _, _ in props.LENGTH_PROPS))
    if preview and _drag["key"] == key:
        prep = _drag["prep"]
        ob = bpy.data.objects.get(prep[4])
        if ob is not None and ob.as_pointer() == prep[5]:
            return (*prep[:4], True)
    mmap = _checked_map(scene)
    exemplars = scene_exemplars(scene, mmap)
    try:
        layout = props.layout_from_scene(scene)
    except LayoutError as exc:
        raise SynthesisSceneError(str(exc)) from None
    if group.target == "MANIKIN":
        stature, sex, pct = _manikin_params(group)
        Manikin.from_stature(stature, sex, pct)  # raises before anything is built
    rig = _target_rig(scene, group, create=True)
    model = core_synthesis.SynthesisModel(mmap, exemplars)
    prep = (mmap, model, layout, rig, rig.ob.name, rig.ob.as_pointer())
    _drag.update(key=key if preview else None, prep=prep if preview else None)
    return (*prep[:4], False)


def _forget_drag() -> None:
    _drag.update(key=None, prep=None)


def synthesize_scene(scene, point: tuple[float, float] | None = None,
                     name: str | None = None, preview: bool = False) -> SynthesisResult:
    """Synthesise at the point (default: the map point) and write it to the chosen target.
    preview: the fast drag preview (synthesize_point; every PREVIEW_STEP-th frame and the last keyed)."""
    group = settings(scene)
    mmap, model, layout, rig, reused = _prepare(scene, group, preview)
    pt = map_model.get_point(scene) if point is None else (float(point[0]), float(point[1]))
    label = name or core_synthesis.point_name(pt)
    result = synthesize_point(model, pt, rig.target, layout, label, preview)
    positions, frames = result.motion.positions, None
    if preview:
        rows = preview_rows(positions.shape[0])
        positions, frames = positions[rows], rows + 1.0
    action = rig_writer.write_action(rig, positions, label, action=_synth_action(rig.ob), frames=frames)
    action[SYNTH_PROP] = True
    action["ingress_events"] = json.dumps(result.event_frames)
    action["ingress_point"] = list(pt)
    action["ingress_preview"] = bool(preview)
    action.use_fake_user = False
    _set_if_changed(scene, "frame_start", 1)
    _set_if_changed(scene, "frame_end", result.motion.frames)
    _set_if_changed(scene.render, "fps", int(round(result.motion.fps)))
    group.variance = result.variance if result.variance is not None else -1.0
    if result.variance is not None:
        group.certainty = max(0.0, 1.0 - group.variance / mmap.prior_variance)
    group.last_action = action.name
    group.last_message = " ".join(result.warnings)
    if not reused:  # the drag's first preview has hidden the others already
        _show_only(rig.ob)
    return result


class _KeyframeCollisions:
    """A synthesiser's projector with the collision passes at the keyframes only: the per-frame
    projection keeps lengths and contacts but skips the collisions (PREVIEW_COLLISIONS "keyframes")."""

    def __init__(self, projector: Any) -> None:
        self._projector = projector

    def __getattr__(self, name: str) -> Any:
        return getattr(self._projector, name)

    def project_contacts(self, points: Any, contacts: Any = None, collide: bool = True, *args: Any,
                         **kwargs: Any) -> Any:
        return self._projector.project_contacts(points, contacts, False, *args, **kwargs)


def synthesize_point(model, point, target, layout, name: str, preview: bool = False) -> SynthesisResult:
    """core synthesize_at; preview: for a point that is still moving, the same prepared synthesiser
    with fewer collision passes (PREVIEW_COLLISIONS; its deviation from the full motion is in
    benchmarks/results/live.md)."""
    if not preview:
        return core_synthesis.synthesize_at(model, point, target, layout, name=name)
    full = core_synthesis.synthesizer(model.exemplars, core_synthesis.as_target(target), layout)
    quick = _preview_synth["synth"]
    if _preview_synth["full"] is not full or _preview_synth.get("mode") != PREVIEW_COLLISIONS:
        quick = copy.copy(full)  # shares the retargeted exemplars: nothing is prepared again
        if PREVIEW_COLLISIONS == "keyframes":
            quick.projector = _KeyframeCollisions(full.projector)
        else:
            quick.collide = False
        _preview_synth.update(full=full, synth=quick, mode=PREVIEW_COLLISIONS)
    pt = np.asarray(point, dtype=float).reshape(2)
    result = quick.synthesize(model.map.weights(pt), name)
    result.variance = float(model.map.variance(pt.reshape(1, 2))[0])
    return result


def preview_rows(n: int) -> np.ndarray:
    """Rows keyed by the preview: every PREVIEW_STEP-th frame and the last."""
    rows = np.arange(0, n, PREVIEW_STEP)
    return rows if rows[-1] == n - 1 else np.append(rows, n - 1)


def _set_if_changed(owner, attr: str, value) -> None:
    # an assignment tags the depsgraph even when the value is the same: skip it during a drag
    if getattr(owner, attr) != value:
        setattr(owner, attr, value)


def _show_only(ob) -> None:
    """Hide the library's armatures, so one person gets in at a time (as the library does)."""
    for action in library.library_actions():
        arm = action.ingress.armature
        if arm is not None and arm != ob:
            _set_if_changed(arm, "hide_viewport", True)
            _set_if_changed(arm, "hide_render", True)
    _set_if_changed(ob, "hide_viewport", False)
    _set_if_changed(ob, "hide_render", False)


def scene_for_result(scene, result: SynthesisResult, target: Manikin, layout) -> bpy.types.Object:
    """A scene for a synthesised motion (CLI .blend): the mock-up, the manikin and its action, markers."""
    from ..blender import mockup_scene

    props.store_layout(scene, layout)
    mockup_scene.build_mockup(scene, layout)
    ob = manikin_scene.build_manikin(scene, target.stature, target.sex or "male", target.percentile)
    rig = rig_writer.rig_target(ob, target.stature)
    action = rig_writer.write_action(rig, result.motion.positions, result.motion.name)
    action[SYNTH_PROP] = True
    action["ingress_events"] = json.dumps(result.event_frames)
    scene.frame_start, scene.frame_end = 1, result.motion.frames
    scene.render.fps = int(round(result.motion.fps))
    for event, frame in result.event_frames.items():
        scene.timeline_markers.new(motion_events.marker_name(event), frame=int(frame) + 1)
    return ob


def _on_point(scene, point) -> None:
    if not hasattr(scene, "ingress") or _quiet["depth"]:
        return
    if settings(scene).live:
        LIVE.request(scene, (float(point[0]), float(point[1])))


def _live_work(scene_name: str, point: tuple[float, float], preview: bool) -> None:
    """The coalescer's work: the latest point, if the scene is still there and still Live."""
    scene = bpy.data.scenes.get(scene_name)
    if scene is None or not hasattr(scene, "ingress"):
        return
    group = settings(scene)
    if not group.live:
        return
    try:
        with single_blas_thread():  # tiny matrices: a second BLAS thread only waits for a core
            synthesize_scene(scene, point, preview=preview)
    except (SynthesisSceneError, SynthesisError, rig_writer.RigError, ManikinError, LayoutError) as exc:
        group.last_message = str(exc)


LIVE = live.LiveUpdate("map point", _live_work)
"""The map point's coalescer (the pick flushes it on release)."""


@persistent
def _on_load(*_args) -> None:
    live.cancel_all()  # the scenes they would write to are about to be freed
    _forget_drag()


@persistent
def _on_undo(*_args) -> None:
    _forget_drag()  # undo rebuilds the datablocks the drag's preparation points at
    scene = getattr(bpy.context, "scene", None)
    if scene is not None:
        resync_after_undo(scene)


def resync_after_undo(scene) -> bool:
    """In the window the full-quality motion comes from a timer after the UI pushed its undo step,
    so undo or redo can land on a preview, or on a point whose action was written later: then ask
    the live channel for the point again (True).  Background mode synthesises at once: never."""
    if not LIVE.deferred or not hasattr(scene, "ingress") or not settings(scene).live:
        return False
    try:
        rig = _target_rig(scene, settings(scene), create=False)
    except (SynthesisSceneError, rig_writer.RigError, ManikinError):
        return False
    action = _synth_action(rig.ob) if rig is not None else None
    if action is None:
        return False
    point = map_model.get_point(scene)
    done = tuple(action.get("ingress_point", ()))
    if action.get("ingress_preview", False) or len(done) != 2 or max(
            abs(a - b) for a, b in zip(done, point)) > 1e-6:
        LIVE.request(scene, point)
        return True
    return False


# ------------------------------------------------------------------------------------------
# operators
# ------------------------------------------------------------------------------------------

def _has_map(context) -> bool:
    scene = context.scene
    return scene is not None and hasattr(scene, "ingress") and map_model.has_map(scene)


_ERRORS = (SynthesisSceneError, SynthesisError, rig_writer.RigError, ManikinError, LayoutError, ValueError)


class INGRESS_OT_build_manikin(bpy.types.Operator):
    """Build the manikin for the chosen stature (or sex and percentile) in the mock-up scene"""

    bl_idname = "ingress.build_manikin"
    bl_label = "Build Manikin"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context) -> set:
        group = settings(context.scene)
        try:
            stature, sex, pct = _manikin_params(group)
            ob = manikin_scene.build_manikin(context.scene, stature, sex, pct)
        except _ERRORS as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Manikin {ob['ingress_stature']:.2f} m built")
        return {"FINISHED"}


class INGRESS_OT_synthesize(bpy.types.Operator):
    """Synthesise the motion at the map point (or a group's centre) and write it onto the target"""

    bl_idname = "ingress.synthesize"
    bl_label = "Synthesise"
    bl_options = {"REGISTER", "UNDO"}

    group: StringProperty(name="Group", default="", description="Strategy group: synthesise its "
                          "representative (the motion at the group's centre)")

    @classmethod
    def poll(cls, context) -> bool:
        return _has_map(context)

    def execute(self, context) -> set:
        scene = context.scene
        try:
            point, name = None, None
            if self.group:
                mmap = _checked_map(scene)
                centres = mmap.group_centres("label")
                if self.group not in centres:
                    raise SynthesisSceneError(f"no group '{self.group}' on the map (groups: "
                                              f"{', '.join(centres) or 'none'})")
                point, name = centres[self.group], f"Synth {self.group}"
            result = synthesize_scene(scene, point, name)
            if point is not None:
                # moving the point must not re-synthesise (and rename the action after the point);
                # toggling Live off and on would, as assigning it fires its update even unchanged
                LIVE.cancel()
                _forget_drag()
                with quiet_point():
                    map_model.set_point(scene, point)
        except _ERRORS as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for w in result.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"{result.motion.name}: {result.motion.frames} frames, "
                    f"{len(result.taking_part)} motions took part")
        return {"FINISHED"}


class INGRESS_OT_export_synthesis_bvh(bpy.types.Operator):
    """Export the motion at the map point as BVH, FBX or GLB (by the file's extension), with a JSON sidecar"""

    bl_idname = "ingress.export_synthesis_bvh"
    bl_label = "Export BVH"
    bl_options = {"REGISTER"}

    filepath: StringProperty(subtype="FILE_PATH", default="")

    @classmethod
    def poll(cls, context) -> bool:
        return _has_map(context)

    def execute(self, context) -> set:
        from ..core.io.bvh_export import synthesis_sidecar as sidecar
        from ..core.io.bvh_export import write_bvh

        scene = context.scene
        group = settings(scene)
        path = bpy.path.abspath(self.filepath or group.bvh_path)
        if os.path.splitext(path)[1].lower() not in (".bvh", ".fbx", ".glb"):
            path += ".bvh"
        try:
            if not os.path.isdir(os.path.dirname(os.path.abspath(path))):
                raise SynthesisSceneError(f"{path}: the folder does not exist")
            mmap = _checked_map(scene)
            rig = _target_rig(scene, group, create=False)
            target = rig.target if rig is not None else Manikin.from_stature(*_manikin_params(group))
            layout = props.layout_from_scene(scene)
            pt = map_model.get_point(scene)
            model = core_synthesis.SynthesisModel(mmap, scene_exemplars(scene, mmap))
            result = core_synthesis.synthesize_at(model, pt, target, layout)
            if path.lower().endswith(".bvh"):
                write_bvh(path, result.motion.positions, result.motion.fps, target,
                          sidecar(result, target, layout, pt))
            else:  # .fbx / .glb: Blender's own exporters (export_formats.py)
                from . import export_formats

                export_formats.export_synthesis(path, result, target, layout, pt)
        except (*_ERRORS, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Wrote {path}")
        return {"FINISHED"}


CLASSES = (
    INGRESS_PG_synthesis, INGRESS_OT_build_manikin, INGRESS_OT_synthesize, INGRESS_OT_export_synthesis_bvh,
)


_HANDLERS = ((bpy.app.handlers.load_pre, _on_load), (bpy.app.handlers.undo_post, _on_undo),
             (bpy.app.handlers.redo_post, _on_undo))


def register_extra() -> None:
    props.add_settings("synthesis", INGRESS_PG_synthesis)
    map_model.add_point_listener(_on_point)
    for handlers, fn in _HANDLERS:
        if fn not in handlers:
            handlers.append(fn)


def unregister_extra() -> None:
    LIVE.cancel()
    for handlers, fn in _HANDLERS:
        if fn in handlers:
            handlers.remove(fn)
    _forget_drag()
    _preview_synth.update(full=None, synth=None)
    map_model.remove_point_listener(_on_point)
    props.remove_settings("synthesis")
    _exemplars.update(key=None, list=None)
