"""Write a synthesised motion onto an armature as an action (Blender 4.2, 4.5 and 5.0 action APIs).

Targets: the add-on's manikin (blender/manikin.py) or any armature whose bones map onto the
canonical joints with the import's naming rules (core.io.naming: CMU, Mixamo, the add-on's own, ...):
``rig_target(ob)`` maps the bones (a bone's head is its joint, a leaf bone's tail is "<bone> (end)")
and gives the core Manikin of its rest pose, so synthesis takes the rig's own link lengths.

``write_action(ob, rig, positions, name)`` keys the mapped pelvis bone's location and every mapped
bone's rotation (core.body.pose_fit: twist from the hips, shoulders, toes and leg planes) so that the
armature's forward kinematics puts each mapped joint at its synthesised position.  Unmapped bones
in between (CMU's LHipJoint, Mixamo's Spine1, a root bone) keep their rest pose.  Bones keep their
rotation mode (quaternion keys, or Euler keys in the bone's order), so the rig's other actions
still play.  Rewriting the same action reuses its F-curves (interactive updates).
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..core.body import kinematics
from ..core.body.manikin import Manikin, ManikinError
from ..core.body.pose_fit import segment_rotations
from ..core.body.skeleton import JOINTS
from ..core.io.naming import MappingError, map_skeleton
from . import compat, motion_read

END = " (end)"


class RigError(ValueError):
    """An armature that cannot carry a synthesised motion; the message names it and what is missing."""


@dataclass
class RigTarget:
    """A mapped armature: canonical joint -> bone (head) or "<bone> (end)" (tail), and its rest."""

    ob: object
    joints: dict[str, str]
    target: Manikin
    order: list[str]
    """Bone names, parents first."""


def _ordered_bones(arm) -> list:
    out, stack = [], [b for b in arm.bones if b.parent is None][::-1]
    while stack:
        bone = stack.pop()
        out.append(bone)
        stack.extend(list(bone.children)[::-1])
    return out


def rig_target(ob, stature: float | None = None) -> RigTarget:
    """Map an armature's bones onto the canonical joints; RigError names what is missing."""
    if ob is None or getattr(ob, "type", None) != "ARMATURE":
        raise RigError(f"'{getattr(ob, 'name', ob)}' is not an armature")
    bones = _ordered_bones(ob.data)
    names, parents, rest = [], [], []
    index = {}
    for b in bones:
        index[b.name] = len(names)
        names.append(b.name)
        parents.append(index[b.parent.name] if b.parent is not None else -1)
        rest.append(tuple(b.head_local))
    for b in bones:
        if not b.children:
            names.append(b.name + END)
            parents.append(index[b.name])
            rest.append(tuple(b.tail_local))
    try:
        mapping = map_skeleton(names, parents=parents, rest=np.array(rest), source=f"armature '{ob.name}'")
    except MappingError as exc:
        raise RigError(str(exc)) from None
    joints = {j: mapping[j] for j in JOINTS if j in mapping}
    missing = [j for j in JOINTS if j not in joints]
    if missing:
        raise RigError(f"armature '{ob.name}': no bone for {', '.join(missing)} (synthesis writes every "
                       "canonical joint: arms and the head's end included)")
    pts = dict(zip(names, rest))
    world = np.array(ob.matrix_world)
    arm_rest = np.array([pts[joints[j]] for j in JOINTS])
    rest_world = arm_rest @ world[:3, :3].T + world[:3, 3]
    st = stature if stature is not None else ob.get("ingress_stature")
    try:
        target = Manikin.from_rest(rest_world, f"armature '{ob.name}'", float(st) if st else None)
    except ManikinError as exc:
        raise RigError(str(exc)) from None
    heads_only = [j for j, n in joints.items() if n.endswith(END) and j != "head_top"]
    if heads_only:
        raise RigError(f"armature '{ob.name}': joint(s) {', '.join(heads_only)} map to a bone tail; "
                       "synthesis needs a bone starting there")
    return RigTarget(ob, joints, target, [b.name for b in bones])


# ------------------------------------------------------------------------------------------
# keys
# ------------------------------------------------------------------------------------------


def _rest_levels(rig: RigTarget) -> tuple[np.ndarray, list[tuple[np.ndarray, ...]], np.ndarray]:
    """(rest matrices (B, 4, 4) in rig.order, the bones level by level (index, parent index, rest
    relative to the parent, mapped joint or -1), mapped joint per bone); read once per rig (the
    armature's rest does not change while a motion is rewritten)."""
    cache = getattr(rig, "_rest_cache", None)
    if cache is not None:
        return cache
    bones = rig.ob.data.bones
    index = {name: i for i, name in enumerate(rig.order)}
    rest = np.array([np.array(bones[name].matrix_local, dtype=float) for name in rig.order])
    parent = np.array([index[bones[name].parent.name] if bones[name].parent is not None else -1
                       for name in rig.order])
    local = rest.copy()
    has = parent >= 0
    local[has] = np.linalg.inv(rest[parent[has]]) @ rest[has]
    ji = {j: i for i, j in enumerate(JOINTS)}
    by_bone = {name: ji[j] for j, name in rig.joints.items() if not name.endswith(END)}
    joint = np.array([by_bone.get(name, -1) for name in rig.order])
    levels = [(idx, parent[idx], local[idx], joint[idx]) for idx in kinematics.depth_levels(parent)]
    rig._rest_cache = (rest, levels, joint)
    return rig._rest_cache


def bone_channels(rig: RigTarget, positions: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """{bone: {"location": (F, 3)?, "rotation": (F, 3, 3)}} pose-basis values for world positions.

    The bones are posed level by level of the hierarchy (all bones of one depth in one batched
    matmul): a mapped bone takes its segment's rotation (core.body.pose_fit) at the place its parent
    chain puts it (the pelvis at its joint), an unmapped one follows its parent."""
    ob = rig.ob
    world = np.array(ob.matrix_world)
    inv = np.linalg.inv(world)
    p = np.asarray(positions, float) @ inv[:3, :3].T + inv[:3, 3]
    rest_arm = rig.target.rest @ inv[:3, :3].T + inv[:3, 3]
    rot = segment_rotations(p, rest_arm)
    n = p.shape[0]
    rest, levels, joint = _rest_levels(rig)
    nb = rest.shape[0]
    pose_r = np.empty((n, nb, 3, 3))
    pose_t = np.empty((n, nb, 3))
    basis = np.empty((n, nb, 3, 3))
    location = None
    pelvis = JOINTS.index("pelvis")
    for idx, par, local, jnt in levels:
        if par[0] < 0:  # the roots (level 0)
            chain_r = np.broadcast_to(local[:, :3, :3], (n,) + local[:, :3, :3].shape)
            chain_t = np.broadcast_to(local[:, :3, 3], (n,) + local[:, :3, 3].shape)
        else:
            parent_r = pose_r[:, par]
            chain_r = parent_r @ local[:, :3, :3]
            chain_t = np.einsum("nkij,kj->nki", parent_r, local[:, :3, 3]) + pose_t[:, par]
        target_r = np.array(chain_r)
        mapped = jnt >= 0
        if mapped.any():
            target_r[:, mapped] = rot[:, jnt[mapped]] @ rest[idx[mapped], :3, :3]
        pose_r[:, idx] = target_r
        pose_t[:, idx] = chain_t
        basis[:, idx] = np.swapaxes(chain_r, -1, -2) @ target_r
        at = np.flatnonzero(jnt == pelvis)
        if at.size:  # the root translation: the pelvis at its joint
            k = int(at[0])
            location = np.einsum("nji,nj->ni", chain_r[:, k], p[:, pelvis] - chain_t[:, k])
            pose_t[:, idx[k]] = p[:, pelvis]
    out: dict[str, dict[str, np.ndarray]] = {}
    for b, name in enumerate(rig.order):
        if joint[b] >= 0:
            out[name] = {"rotation": basis[:, b]}
            if joint[b] == pelvis:
                out[name]["location"] = location
    return out


def _set_keys(fc, co: np.ndarray) -> None:
    """Write the keys (co: (2 n,) float32 frame, value pairs) in place with foreach_set: only a change
    of length adds or clears points, and with linear interpolation (set once, on new points) the
    handles need no update."""
    kp = fc.keyframe_points
    n = co.size // 2
    have = len(kp)
    if have > n:
        kp.clear()
        have = 0
    if have < n:
        kp.add(n - have)
        kp.foreach_set("interpolation", np.full(n, 1, dtype=np.int32))  # LINEAR
    kp.foreach_set("co", co)


def write_action(rig: RigTarget, positions: np.ndarray, name: str, *, action=None, frame_start: int = 1,
                 frames: np.ndarray | None = None):
    """Key the motion on the rig (a new action, or rewrite ``action``); returns the action.
    ``frames``: the frame number of each row (default frame_start, frame_start + 1, ...), e.g. every
    third frame for the live preview of a drag."""
    ob = rig.ob
    channels = bone_channels(rig, positions)
    n = positions.shape[0]
    frames = frame_start + np.arange(n, dtype=np.float64) if frames is None else np.asarray(frames, float)
    if action is None:
        action = bpy.data.actions.new(name)
    elif action.name != name:
        action.name = name
    for bone_name in channels:
        if ob.pose.bones[bone_name].rotation_mode == "AXIS_ANGLE":
            raise RigError(f"bone '{bone_name}' of '{ob.name}': axis-angle rotation is not supported; "
                           "use quaternion or Euler")
    coll = compat.fcurve_collection(action, ob.name)  # the action (4.2/4.3) or its slot's channel bag
    existing = {(fc.data_path, fc.array_index): fc for fc in coll.fcurves}
    quat_bones = [b for b in channels if ob.pose.bones[b].rotation_mode == "QUATERNION"]
    quats = {}
    if quat_bones:  # every quaternion bone in one batched call
        q = kinematics.matrix_to_quaternion(np.stack([channels[b]["rotation"] for b in quat_bones]))
        quats = dict(zip(quat_bones, q))
    curves, columns = [], []
    for bone_name, entry in channels.items():
        pb = ob.pose.bones[bone_name]
        esc = bpy.utils.escape_identifier(bone_name)
        values: list[tuple[str, np.ndarray]] = []
        if "location" in entry:
            values.append(("location", entry["location"]))
        mode = pb.rotation_mode
        if mode == "QUATERNION":
            values.append(("rotation_quaternion", quats[bone_name]))
        else:
            values.append(("rotation_euler", kinematics.matrix_to_euler_xyz(entry["rotation"], mode)))
        for prop, arr in values:
            path = f'pose.bones["{esc}"].{prop}'
            for i in range(arr.shape[1]):
                curves.append(existing.get((path, i)) or compat.new_fcurve(coll, path, i, bone_name))
                columns.append(arr[:, i])
    # every curve's (frame, value) pairs in one float32 array; each row goes in one foreach_set
    co = np.empty((len(curves), 2 * n), dtype=np.float32)
    co[:, 0::2] = frames
    co[:, 1::2] = np.array(columns)
    for fc, row in zip(curves, co):
        _set_keys(fc, row)
    compat.assign_action(ob, action)
    return action


def action_positions(rig: RigTarget, action, frames: np.ndarray) -> np.ndarray:
    """(F, joints, 3) world joint positions of the rig under the action, by numpy FK of its keys
    (motion_read.pose_points)."""
    pts = motion_read.pose_points(rig.ob, action, frames)
    world = np.array(rig.ob.matrix_world)
    arm = np.stack([pts[rig.joints[j]] for j in JOINTS], axis=1)
    return arm @ world[:3, :3].T + world[:3, 3]
