"""Segment rotations from joint positions: what a rig (Blender action, BVH file) needs to show a motion.

For every canonical joint j that starts a segment, ``segment_rotations`` gives the world rotation
R_j (F, 3, 3) that carries the rest pose's segment onto the posed one, so that for each child c

    p[c] - p[j] = R_j @ (rest[c] - rest[j])

holds exactly when the pose keeps the rest link lengths and rigid parts (what synthesis makes).
Twist about a segment is not in the joint positions; it is taken from the data:

* pelvis: from the hip joints (the axis hip_r -> hip_l) and the lumbar joint (a rigid part);
* chest: from the shoulder joints and the neck base (a rigid part); spine between pelvis and chest;
* neck and head: the shoulder axis;
* thigh and shank: the leg plane (hip, knee, ankle), the foot direction when the leg is straight;
* foot: primary along ankle -> ball ("from the toes"), twist from the shank;
* upper arm and forearm: the arm plane, the chest's forward axis when the arm is straight.
Leaf joints (head_top, toe, wrist) carry their parent's rotation.
"""

from __future__ import annotations

import numpy as np

from ..synthesis.constraints import frames_from
from .skeleton import JOINTS

_I = {j: i for i, j in enumerate(JOINTS)}
LEAVES = ("head_top", "toe_l", "toe_r", "wrist_l", "wrist_r")
"""Joints that start no segment: their rotation is their parent's."""


def _u(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _axes(p: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """joint -> (primary, secondary) vectors of its segment in poses p (..., joints, 3)."""
    j = {name: p[..., i, :] for name, i in _I.items()}
    hips = j["hip_l"] - j["hip_r"]
    shoulders = j["shoulder_l"] - j["shoulder_r"]
    out = {
        "pelvis": (hips, j["spine"] - j["pelvis"]),
        "chest": (shoulders, j["neck"] - j["chest"]),
        "spine": (j["chest"] - j["spine"], _u(hips) + _u(shoulders)),
        "neck": (j["head"] - j["neck"], shoulders),
        "head": (j["head_top"] - j["head"], shoulders),
    }
    chest_fwd = np.cross(j["neck"] - j["chest"], shoulders)
    for s in ("l", "r"):
        thigh = _u(j[f"knee_{s}"] - j[f"hip_{s}"])
        shank = _u(j[f"ankle_{s}"] - j[f"knee_{s}"])
        foot = _u(j[f"toe_{s}"] - j[f"ankle_{s}"])
        leg_sec = shank - thigh + 0.1 * foot
        out[f"hip_{s}"] = (thigh, leg_sec)
        out[f"knee_{s}"] = (shank, leg_sec)
        out[f"ankle_{s}"] = (foot, -shank)
        upper = _u(j[f"elbow_{s}"] - j[f"shoulder_{s}"])
        fore = _u(j[f"wrist_{s}"] - j[f"elbow_{s}"])
        arm_sec = fore - upper + 0.1 * _u(chest_fwd)
        out[f"shoulder_{s}"] = (upper, arm_sec)
        out[f"elbow_{s}"] = (fore, arm_sec)
    return out


def segment_rotations(positions: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """(F, joints, 3, 3) world rotations (rest -> pose) of every joint's segment (module docstring)."""
    p = np.asarray(positions, dtype=float)
    rest = np.asarray(rest, dtype=float)
    pa, ra = _axes(p), _axes(rest)
    out = np.empty(p.shape[:-2] + (len(JOINTS), 3, 3))
    names = list(pa)
    # every segment's frame in one batched call (pose and rest)
    fp = frames_from(np.stack([pa[n][0] for n in names], -2), np.stack([pa[n][1] for n in names], -2))
    fr = frames_from(np.stack([ra[n][0] for n in names], -2), np.stack([ra[n][1] for n in names], -2))
    out[..., [_I[n] for n in names], :, :] = fp @ np.swapaxes(fr, -1, -2)
    for leaf in LEAVES:
        parent = {"head_top": "head", "toe_l": "ankle_l", "toe_r": "ankle_r", "wrist_l": "elbow_l",
                  "wrist_r": "elbow_r"}[leaf]
        out[..., _I[leaf], :, :] = out[..., _I[parent], :, :]
    return out
