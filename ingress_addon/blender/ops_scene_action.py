"""Add Scene Action: an animated armature already in the scene becomes a library motion.

Whatever brought the motion in (Blender's FBX / glTF / USD / BVH importers, a Mixamo download,
keyframes on a Rigify rig), its bones are mapped with the same joint mapping as BVH files
(core.io.naming: Mixamo, CMU, the add-on's own names, a user map; Rigify's DEF- bones by
RIGIFY_DEF) and the
joint positions are read from the *evaluated* pose, frame by frame (depsgraph: constraints,
drivers and parenting included), never from the raw F-curves.  The joints then take the same
route as a C3D trial (core.io.capture.capture_from_joints): a canonical-skeleton BVH through
Blender's BVH importer, so the library motion is a plain library armature + action like any
other.  The user's armature and action are left as they were.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import EnumProperty, StringProperty

from ..core.body.skeleton import JOINTS
from ..core.car import layout as core_layout
from ..core.car.layout import LayoutError
from ..core.io.bvh import END_SITE_SUFFIX
from ..core.io.capture import capture_from_joints
from ..core.io.naming import MappingError, map_skeleton
from . import compat, library, library_import
from .ops_import import SCENE_LAYOUT, _layout_items

ARM_JOINTS = tuple(j for j in JOINTS if j.startswith(("shoulder", "elbow", "wrist")))
RIGIFY_DEF: dict[str, str] = {
    "pelvis": "DEF-spine", "spine": "DEF-spine.001", "chest": "DEF-spine.003", "neck": "DEF-spine.004",
    "head": "DEF-spine.006", "head_top": "DEF-spine.006" + END_SITE_SUFFIX,
    **{f"{joint}_{s}": f"DEF-{bone}.{s.upper()}" for s in ("l", "r") for joint, bone in (
        ("hip", "thigh"), ("knee", "shin"), ("ankle", "foot"), ("toe", "toe"), ("shoulder", "upper_arm"),
        ("elbow", "forearm"), ("wrist", "hand"))},
}
"""Rigify's deform bones (its human metarig): the spine chain is numbered, not named, and the
thighs hang from ORG-spine rather than from a deform bone, so the name rules cannot find them."""


def _key_count(action: bpy.types.Action) -> int:
    return sum(len(fc.keyframe_points) for fc in compat.action_fcurves(action))


def bone_points(ob: bpy.types.Object) -> tuple[list[str], list[int], np.ndarray]:
    """Point names (bone heads, and tails as "<bone> (end)"), parent index per point, rest world
    positions: the naming module's view of an armature, as for a BVH file."""
    bones = list(ob.data.bones)
    index = {b.name: i for i, b in enumerate(bones)}
    names = [b.name for b in bones] + [b.name + END_SITE_SUFFIX for b in bones]
    parents = [index[b.parent.name] if b.parent else -1 for b in bones] + list(range(len(bones)))
    m = np.array(ob.matrix_world, dtype=float)
    local = np.array([tuple(b.head_local) for b in bones] + [tuple(b.tail_local) for b in bones], float)
    rest = local @ m[:3, :3].T + m[:3, 3]
    return names, parents, rest


def evaluated_points(context, ob: bpy.types.Object, points: list[str], frames: list[int]) -> np.ndarray:
    """(F, len(points), 3) world positions of bone heads / tails in the evaluated pose (metres)."""
    scene = context.scene
    scale = float(scene.unit_settings.scale_length or 1.0)
    out = np.empty((len(frames), len(points), 3))
    keyed = [(p[: -len(END_SITE_SUFFIX)], True) if p.endswith(END_SITE_SUFFIX) else (p, False)
             for p in points]
    for k, frame in enumerate(frames):
        scene.frame_set(frame)
        depsgraph = context.evaluated_depsgraph_get()
        eob = ob.evaluated_get(depsgraph)
        m = np.array(eob.matrix_world, dtype=float)
        for i, (bone, tail) in enumerate(keyed):
            pb = eob.pose.bones[bone]
            v = np.array(tuple(pb.tail if tail else pb.head), float)
            out[k, i] = (m[:3, :3] @ v + m[:3, 3]) * scale
    return out


def scene_action_capture(context, ob, *, overrides: str | None = None, layout=None, strategy: str = "",
                         subject: str = ""):
    """The core Capture of an armature's current action; LibraryError names the object."""
    if ob is None or ob.type != "ARMATURE":
        raise library.LibraryError(f"{getattr(ob, 'name', 'nothing')}: not an armature")
    action = ob.animation_data.action if ob.animation_data else None
    if action is None:
        raise library.LibraryError(f"{ob.name}: the armature has no action")
    if library.is_motion(action):
        raise library.LibraryError(f"{ob.name}: its action '{action.name}' is already a library motion")
    if _key_count(action) == 0:
        raise library.LibraryError(f"{ob.name}: action '{action.name}' has no keys")
    names, parents, rest = bone_points(ob)
    if not overrides and all(n in names for n in RIGIFY_DEF.values()):
        overrides = dict(RIGIFY_DEF)
    try:
        mapping = map_skeleton(names, overrides, parents=parents, rest=rest, source=ob.name)
    except MappingError as exc:
        raise library.LibraryError(str(exc)) from None
    missing_arms = [j for j in ARM_JOINTS if j not in mapping.joints]
    if missing_arms:
        raise library.LibraryError(f"{ob.name}: no bones for {', '.join(missing_arms)} (the library's "
                                   "skeleton has arms; map them with the joint map)")
    start, end = (int(round(v)) for v in action.frame_range)
    frames = list(range(start, max(end, start) + 1))
    if len(frames) < 2:
        raise library.LibraryError(f"{ob.name}: action '{action.name}' spans a single frame")
    scene = context.scene
    fps = scene.render.fps / (scene.render.fps_base or 1.0)
    mapped = [j for j in JOINTS if j in mapping.joints]
    prev = scene.frame_current
    try:
        pts = evaluated_points(context, ob, [mapping.joints[j] for j in mapped], frames)
    finally:
        scene.frame_set(prev)
    world = np.empty((len(frames), len(JOINTS), 3))
    for k, j in enumerate(mapped):
        world[:, JOINTS.index(j)] = pts[:, k]
    warnings: list[str] = []
    if "head_top" not in mapping.joints:  # as for head-marker trials: on the neck-head line
        i_head, i_neck = JOINTS.index("head"), JOINTS.index("neck")
        world[:, JOINTS.index("head_top")] = world[:, i_head] + 0.95 * (world[:, i_head] - world[:, i_neck])
        warnings.append("no head-top bone: the crown placed on the neck-head line")
    has_constraints = any(len(pb.constraints) for pb in ob.pose.bones)
    info = {
        "source": "scene action", "armature": ob.name, "action": action.name, "frames": [start, end],
        "mapping": mapping.to_dict(), "warnings": warnings,
        "methods": {"joints": "evaluated pose (depsgraph)" + (", bone constraints included" if has_constraints
                                                             else "")},
        "marker_set": "",
    }
    capture = capture_from_joints(world, fps, f"{action.name}.action", source_info=info, layout=layout,
                                  strategy=strategy, subject=subject)
    return capture


def add_scene_actions(context, objects, *, overrides: str | None = None, layout=None, strategy: str = "",
                      subject: str = "", events: str = "detect") -> list[bpy.types.Action]:
    """Every armature's action into the library (all checked first: one bad one adds nothing)."""
    if layout is None:
        from . import props

        try:
            layout = props.layout_from_scene(context.scene)
        except LayoutError as exc:
            raise library.LibraryError(str(exc)) from None
    captures = [scene_action_capture(context, ob, overrides=overrides, layout=layout, strategy=strategy,
                                     subject=subject) for ob in objects]
    if not captures:
        raise library.LibraryError("no armature selected")
    return library_import.import_motions(context, [], layout=layout, captures=captures,
                                         strategy=strategy or None, events=events)


class INGRESS_OT_add_scene_action(bpy.types.Operator):
    """Add the active armature's action (or every selected armature's) to the motion library"""

    bl_idname = "ingress.add_scene_action"
    bl_label = "Add Scene Action"
    bl_options = {"REGISTER", "UNDO"}

    layout_choice: EnumProperty(name="Layout", items=_layout_items, description="Car layout of the motion")
    strategy: StringProperty(name="Strategy", default="", description="Strategy label of the motion(s)")
    subject: StringProperty(name="Subject", default="", description="Subject id of the motion(s)")
    overrides: StringProperty(name="Joint Map", default="",
                              description="Joint mapping for unknown bone names, e.g. 'knee_l=shin.L'")

    @classmethod
    def poll(cls, context):
        ob = context.active_object
        return ob is not None and ob.type == "ARMATURE"

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        objects = [ob for ob in context.selected_objects if ob.type == "ARMATURE"]
        active = context.active_object
        if active is not None and active.type == "ARMATURE" and active not in objects:
            objects.insert(0, active)
        layout = None
        try:
            if self.layout_choice != SCENE_LAYOUT:
                layout = core_layout.preset(self.layout_choice)
            actions = add_scene_actions(context, objects, overrides=self.overrides or None, layout=layout,
                                        strategy=self.strategy, subject=self.subject)
        except (library.LibraryError, LayoutError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Added {len(actions)} motion{'s' if len(actions) != 1 else ''}: "
                              + ", ".join(a.name for a in actions))
        return {"FINISHED"}


CLASSES = (INGRESS_OT_add_scene_action,)
