"""Joint positions of a library motion read from its action's F-curves, without frame_set.

``motion_positions(action)`` -> core Motion (metres, Z up) by the core's forward kinematics
(core/body/kinematics.py, the same code as for BVH files): equal to the core's own conversion of
the file (tests: 1e-4 m).  ``pose_points`` gives every bone's head and tail; ``compat.action_fcurves`` the
F-curves on every Blender version (legacy list or slotted channel bags).
"""

from __future__ import annotations

import json
import re

import bpy
import numpy as np

from ..core.body import kinematics
from ..core.body.skeleton import JOINTS, Motion
from . import compat
from .library import LibraryError, motion_and_armature, placement_matrix

_PATH = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(location|rotation_euler|rotation_quaternion|'
                   r'scale|rotation_axis_angle)$')


def _curve_values(fc, frames: np.ndarray) -> np.ndarray:
    kp = fc.keyframe_points
    n = len(kp)
    if n == len(frames) and n:
        co = np.empty(2 * n, dtype=np.float64)
        kp.foreach_get("co", co)
        co = co.reshape(n, 2)
        if np.allclose(co[:, 0], frames) and not len(fc.modifiers):
            return co[:, 1]
    return np.array([fc.evaluate(float(f)) for f in frames])


def _has_constraints(ob: bpy.types.Object) -> bool:
    return any(not c.mute and c.influence > 0.0 for pb in ob.pose.bones for c in pb.constraints)


def _evaluated_points(ob: bpy.types.Object, action: bpy.types.Action,
                      frames: np.ndarray) -> dict[str, np.ndarray]:
    """Blender's own pose (constraints included) under `action` at each frame; the object's action,
    visibility and the scene's frame are put back afterwards.  Slow (one scene evaluation a frame),
    so only for rigs whose constraints the numpy FK cannot follow."""
    scene = next(iter(ob.users_scene), None) or bpy.context.scene
    adt = ob.animation_data
    old_action = adt.action if adt is not None else None
    old_slot = compat.action_slot(ob)
    hidden, frame, subframe = ob.hide_viewport, scene.frame_current, scene.frame_subframe
    heads: dict[str, list] = {pb.name: [] for pb in ob.pose.bones}
    tails: dict[str, list] = {pb.name: [] for pb in ob.pose.bones}
    try:
        ob.hide_viewport = False  # a viewport-disabled object is not evaluated
        compat.assign_action(ob, action)
        for f in frames:
            whole = int(np.floor(f))
            scene.frame_set(whole, subframe=float(f - whole))
            for pb in ob.pose.bones:
                heads[pb.name].append(tuple(pb.head))
                tails[pb.name].append(tuple(pb.tail))
    finally:
        compat.restore_action(ob, old_action, old_slot)
        ob.hide_viewport = hidden
        scene.frame_set(frame, subframe=subframe)
    out: dict[str, np.ndarray] = {}
    for name in heads:
        out[name] = np.array(heads[name], dtype=float).reshape(-1, 3)
        out[name + " (end)"] = np.array(tails[name], dtype=float).reshape(-1, 3)
    return out



def pose_points(ob: bpy.types.Object, action: bpy.types.Action, frames: np.ndarray) -> dict[str, np.ndarray]:
    """Armature-space heads and tails of every bone under `action`: {name: (F, 3)}, tails as
    "<bone> (end)".  Numpy FK of the F-curves; a rig with active bone constraints (IK, Copy Rotation,
    ...) is read from Blender's evaluated pose instead, so the motion is the one the viewport shows."""
    if _has_constraints(ob):
        return _evaluated_points(ob, action, np.asarray(frames, dtype=float))
    arm = ob.data
    curves: dict[tuple[str, str], dict[int, object]] = {}
    for fc in compat.action_fcurves(action):
        m = _PATH.match(fc.data_path)
        if m:
            bone = m.group(1).replace('\\"', '"').replace("\\\\", "\\")
            curves.setdefault((bone, m.group(2)), {})[fc.array_index] = fc
    n = len(frames)
    ordered = list(arm.bones)
    index = {bone.name: i for i, bone in enumerate(ordered)}
    parents = [index[b.parent.name] if b.parent is not None else -1 for b in ordered]
    local_lin = np.empty((n, len(ordered), 3, 3))
    local_trans = np.empty((n, len(ordered), 3))
    for i, bone in enumerate(ordered):
        name = bone.name
        pb = ob.pose.bones[name]
        loc = curves.get((name, "location"), {})
        location = np.stack([_curve_values(loc[k], frames) if k in loc else np.full(n, pb.location[k])
                             for k in range(3)], 1)
        mode = pb.rotation_mode
        if mode == "QUATERNION":
            qc = curves.get((name, "rotation_quaternion"), {})
            q = np.stack([_curve_values(qc[k], frames) if k in qc else np.full(n, pb.rotation_quaternion[k])
                          for k in range(4)], 1)
            rot = kinematics.quaternion_matrices(q)
        elif mode == "AXIS_ANGLE":
            raise LibraryError(f"bone {name!r}: axis-angle rotation is not supported")
        else:
            ec = curves.get((name, "rotation_euler"), {})
            e = np.stack([_curve_values(ec[k], frames) if k in ec else np.full(n, pb.rotation_euler[k])
                          for k in range(3)], 1)
            rot = kinematics.euler_xyz_matrices(e, mode)
        sc = curves.get((name, "scale"), {})
        scale = np.stack([_curve_values(sc[k], frames) if k in sc else np.full(n, pb.scale[k])
                          for k in range(3)], 1)
        # bone frame in its parent's frame: rest (relative to the parent's rest) @ pose basis
        rest = np.array(bone.matrix_local, dtype=float)
        if bone.parent is not None:
            rest = np.linalg.inv(np.array(bone.parent.matrix_local, dtype=float)) @ rest
        local_lin[:, i] = rest[:3, :3] @ (rot * scale[:, None, :])
        local_trans[:, i] = location @ rest[:3, :3].T + rest[:3, 3]
    g_lin, g_pos = kinematics.world_transforms(local_lin, local_trans, parents)
    tails = kinematics.end_points(g_lin, g_pos, range(len(ordered)),
                                  np.array([[0.0, b.length, 0.0] for b in ordered]))
    out: dict[str, np.ndarray] = {}
    for i, bone in enumerate(ordered):
        out[bone.name] = g_pos[:, i].copy()
        out[bone.name + " (end)"] = tails[:, i].copy()
    return out


def motion_positions(action: bpy.types.Action) -> Motion:
    """The library motion as a core Motion (metres, Z up, add-on frame) from its F-curves."""
    ing, ob = motion_and_armature(action)
    mapping = json.loads(ing.mapping_json)["joints"]
    frames = ing.frame_start + np.arange(ing.frames, dtype=float)
    points = pose_points(ob, action, frames)
    joints = tuple(j for j in JOINTS if j in mapping)
    try:
        arm_space = np.stack([points[mapping[j]] for j in joints], axis=1)
    except KeyError as exc:
        raise LibraryError(f"motion '{action.name}': the armature has no bone {exc.args[0]!r}") from None
    m = placement_matrix(action)
    world = np.einsum("ij,fpj->fpi", m[:3, :3], arm_space) + m[:3, 3]
    return Motion(positions=world, fps=ing.fps, joints=joints, name=action.name,
                  meta={"source": bpy.path.abspath(ing.source_file), "layout": json.loads(ing.layout_json
                                                                                           or "{}"),
                        "strategy": ing.strategy, "subject": ing.subject})
