"""Forward kinematics: world joint positions from per-frame local rotations, numpy only.

The one implementation behind every joint position the add-on computes: BVH clips (core/io/bvh.py),
armature actions read from their F-curves in Blender (blender/motion_read.py) and the generator.

A skeleton is a list of `parents` (index of each joint's parent, -1 for a root; any order, as
long as it has no cycle).  Per frame f and joint j, the joint's local transform maps its own
frame into its parent's:

    world_rot[f, j] = world_rot[f, parent] @ local_rot[f, j]
    world_pos[f, j] = world_pos[f, parent] + world_rot[f, parent] @ local_trans[f, j]

`local_trans` is the joint's rest offset from its parent (BVH OFFSET, Blender's bone head in the
parent bone's frame) or, for a root or a joint with position channels, its translation.  Local
"rotations" may be any 3x3 linear maps (Blender's pose scale is folded into them); rotation
matrices (..., 3, 3) and unit quaternions (..., 4, w first) are both accepted.

Joints are processed one depth level at a time (all joints at depth d in one batched product), so
the cost is a few numpy calls per level of the hierarchy, not per joint.

The inverse direction (Euler angles and quaternions from rotation matrices, for the BVH writer and the
rig writer) is here too, on scipy's `Rotation`, so every conversion of the add-on has one home.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

_AXES = "XYZ"


def depth_levels(parents: Sequence[int]) -> list[np.ndarray]:
    """Joint indices grouped by depth (roots first); ValueError on a cycle or a bad parent index."""
    parents = [int(p) for p in parents]
    n = len(parents)
    depth = [-1] * n
    for start in range(n):
        chain = []
        j = start
        while j >= 0 and depth[j] < 0:
            if j in chain or j >= n:
                raise ValueError(f"joint {start}: the parents form a cycle or point outside the skeleton")
            chain.append(j)
            j = parents[j]
            if j >= n or j < -1:
                raise ValueError(f"joint {chain[-1]}: parent index {j} is outside the skeleton")
        base = depth[j] if j >= 0 else -1
        for k in reversed(chain):
            base += 1
            depth[k] = base
    depth_arr = np.array(depth, dtype=int)
    return [np.flatnonzero(depth_arr == d) for d in range(int(depth_arr.max(initial=-1)) + 1)]


def axis_matrices(axes: Sequence[int] | np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations by angles[..., r] (radians) about axis axes[r] (0 X, 1 Y, 2 Z): (..., R, 3, 3)."""
    axes = np.asarray(axes, dtype=int)
    angles = np.asarray(angles, dtype=float)
    c, s = np.cos(angles), np.sin(angles)
    m = np.zeros(angles.shape + (3, 3))
    cols = np.arange(axes.shape[0])
    a = np.array([1, 2, 0])[axes]
    b = np.array([2, 0, 1])[axes]
    m[..., cols, axes, axes] = 1.0
    m[..., cols, a, a] = c
    m[..., cols, b, b] = c
    m[..., cols, a, b] = -s
    m[..., cols, b, a] = s
    return m


def euler_matrices(angles: np.ndarray, order: str) -> np.ndarray:
    """(..., 3) angles in radians listed in `order` (e.g. "ZXY"): R = R_order[0] @ R_order[1] @ R_order[2].

    This is the BVH convention (channels applied in the order listed, outermost first).  For Blender's
    rotation modes (X first in "XYZ": R = Rz @ Ry @ Rx) use `euler_xyz_matrices`.
    """
    angles = np.asarray(angles, dtype=float)
    if len(order) != 3 or any(a not in _AXES for a in order.upper()):
        raise ValueError(f"rotation order {order!r} is not three of X, Y, Z")
    axes = [_AXES.index(a) for a in order.upper()]
    r = axis_matrices(axes, angles)  # (..., 3, 3, 3): one rotation per listed axis
    return r[..., 0, :, :] @ r[..., 1, :, :] @ r[..., 2, :, :]


def euler_xyz_matrices(xyz: np.ndarray, mode: str) -> np.ndarray:
    """(..., 3) angles in radians indexed by axis (x, y, z), applied in the order of `mode` (Blender's
    rotation_mode, e.g. "XYZ" = X first): R = R_mode[2] @ R_mode[1] @ R_mode[0]."""
    xyz = np.asarray(xyz, dtype=float)
    order = mode.upper()[::-1]
    return euler_matrices(xyz[..., [_AXES.index(a) for a in order]], order)


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z; normalised here) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_euler(m: np.ndarray, order: str) -> np.ndarray:
    """(F, 3, 3) rotations -> (F, 3) angles in radians listed in `order`, the inverse of `euler_matrices`
    (BVH convention: R = R_order[0] @ R_order[1] @ R_order[2]).

    Each channel is unwrapped over frames, so a turn through 180 degrees gives no 360-degree jump in a
    curve; at gimbal lock the remaining turn goes into the first angle (no warning: it is expected there).
    """
    order = order.upper()
    if len(order) != 3 or any(a not in _AXES for a in order):
        raise ValueError(f"rotation order {order!r} is not three of X, Y, Z")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's "Gimbal lock detected"
        angles = Rotation.from_matrix(np.asarray(m, dtype=float)).as_euler(order)
    return np.unwrap(angles.reshape(-1, 3), axis=0).reshape(angles.shape)


def matrix_to_euler_xyz(m: np.ndarray, mode: str) -> np.ndarray:
    """(F, 3, 3) -> (F, 3) radians indexed by axis (x, y, z) for Blender's rotation_mode `mode`, the
    inverse of `euler_xyz_matrices`."""
    order = mode.upper()[::-1]
    listed = matrix_to_euler(m, order)
    out = np.empty_like(listed)
    out[..., [_AXES.index(a) for a in order]] = listed
    return out


def matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """(..., F, 3, 3) rotations -> (..., F, 4) unit quaternions (w, x, y, z), sign-continuous over the
    frame axis (a quaternion and its negative are the same rotation; a sign flip between two frames
    would make Blender's interpolation turn the long way round)."""
    m = np.asarray(m, dtype=float)
    xyzw = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat().reshape(m.shape[:-2] + (4,))
    q = np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)
    if q.ndim < 2:
        return q
    flips = np.sum(q[..., 1:, :] * q[..., :-1, :], axis=-1) < 0.0
    odd = np.cumsum(flips, axis=-1) % 2 == 1
    sign = np.concatenate([np.ones(q.shape[:-2] + (1,)), np.where(odd, -1.0, 1.0)], axis=-1)
    return q * sign[..., None]


def as_matrices(rotations: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) as they are, or quaternions (..., 4) converted."""
    rotations = np.asarray(rotations, dtype=float)
    if rotations.shape[-1] == 4:
        return quaternion_matrices(rotations)
    if rotations.shape[-2:] != (3, 3):
        raise ValueError(f"rotations must be (..., 3, 3) matrices or (..., 4) quaternions, "
                         f"got shape {rotations.shape}")
    return rotations


def world_transforms(
    local_rotations: np.ndarray,
    local_translations: np.ndarray,
    parents: Sequence[int],
) -> tuple[np.ndarray, np.ndarray]:
    """World rotation (F, J, 3, 3) and position (F, J, 3) of every joint.

    local_rotations: (F, J, 3, 3) or (F, J, 4); local_translations: (F, J, 3) or (J, 3) (rest offsets
    shared by all frames).  Roots take their local transform as their world transform.
    """
    rot = as_matrices(local_rotations)
    f, n = rot.shape[0], rot.shape[1]
    if len(parents) != n:
        raise ValueError(f"{len(parents)} parents for {n} joints")
    trans = np.broadcast_to(np.asarray(local_translations, dtype=float), (f, n, 3))
    parents_arr = np.asarray(parents, dtype=int)
    g_rot = np.empty((f, n, 3, 3))
    g_pos = np.empty((f, n, 3))
    for level in depth_levels(parents):
        par = parents_arr[level]
        roots = level[par < 0]
        if roots.size:
            g_rot[:, roots] = rot[:, roots]
            g_pos[:, roots] = trans[:, roots]
        kids = level[par >= 0]
        if kids.size:
            p = parents_arr[kids]
            g_rot[:, kids] = g_rot[:, p] @ rot[:, kids]
            g_pos[:, kids] = g_pos[:, p] + np.einsum("fkij,fkj->fki", g_rot[:, p], trans[:, kids])
    return g_rot, g_pos


def joint_positions(
    local_rotations: np.ndarray,
    offsets: np.ndarray,
    parents: Sequence[int],
    root_translation: np.ndarray | None = None,
    root: int = 0,
) -> np.ndarray:
    """(F, J, 3) world joint positions from local rotations, rest offsets (J, 3) and the root's
    per-frame translation (F, 3), which replaces the root's offset (None: keep the offset)."""
    rot = as_matrices(local_rotations)
    trans = np.broadcast_to(np.asarray(offsets, dtype=float), (rot.shape[0], rot.shape[1], 3)).copy()
    if root_translation is not None:
        trans[:, root] = np.asarray(root_translation, dtype=float)
    return world_transforms(rot, trans, parents)[1]


def end_points(world_rot: np.ndarray, world_pos: np.ndarray, joints: Sequence[int],
               offsets: np.ndarray) -> np.ndarray:
    """(F, E, 3) positions of points fixed in joint frames (End Sites, bone tails): point e sits at
    offsets[e] (E, 3) in the frame of joint joints[e]."""
    idx = np.asarray(joints, dtype=int)
    if idx.size == 0:
        return np.zeros(world_pos.shape[:1] + (0, 3))
    offsets = np.asarray(offsets, dtype=float)
    return world_pos[:, idx] + np.einsum("fkij,kj->fki", world_rot[:, idx], offsets)
