"""The generator's BVH skeleton: CMU-style names, one BVH joint per canonical joint.

Offsets are in the add-on frame (metres, Z up) for the rest pose described in kinematics.py
(upright, facing -Y, left on +X); the writer converts them to the file's Y-up centimetres.
No intermediate joints are added, so every canonical link is one BVH bone and its length is
exactly constant.  End Sites: Head -> head_top (the crown), LeftToeBase -> toe tip,
LeftHand -> hand tip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ingress_addon.core.body import kinematics
from ingress_addon.core.body.skeleton import CMU_NAMES, JOINTS

from .anthropometry import RATIOS, Subject


@dataclass(frozen=True)
class RigJoint:
    name: str  # canonical joint
    bvh: str  # BVH joint name (CMU style)
    parent: str | None  # canonical parent
    offset: tuple[float, float, float]  # from the parent, world rest frame, metres
    order: str  # rotation channel order, outermost first
    end: tuple[float, float, float] | None = None  # End Site offset (metres) or None


ROOT_ORDER = "ZXY"
"""Root rotation channels Zrotation Xrotation Yrotation: heading (file Y) is the innermost
channel, so it can take any value; the middle (pitch) stays far from +-90 deg."""
JOINT_ORDER = "ZYX"
"""Joint rotation channels in the CMU order Zrotation Yrotation Xrotation: the middle channel
is the twist about the limb's or trunk's long axis, which stays far from +-90 deg."""

BVH_ORDER: tuple[str, ...] = (
    "pelvis",
    "hip_l",
    "knee_l",
    "ankle_l",
    "toe_l",
    "hip_r",
    "knee_r",
    "ankle_r",
    "toe_r",
    "spine",
    "chest",
    "neck",
    "head",
    "shoulder_l",
    "elbow_l",
    "wrist_l",
    "shoulder_r",
    "elbow_r",
    "wrist_r",
)
"""Depth-first order of the BVH hierarchy (head_top is the Head's End Site)."""


def build_rig(subject: Subject) -> dict[str, RigJoint]:
    h = subject.stature
    r = {k: v * h for k, v in RATIOS.items()}
    thigh, shank = subject.thigh, subject.shank
    joints = [
        RigJoint("pelvis", CMU_NAMES["pelvis"], None, (0.0, 0.0, 0.0), ROOT_ORDER),
        RigJoint("spine", CMU_NAMES["spine"], "pelvis", (0.0, r["lumbar_back"], r["lumbar"]), JOINT_ORDER),
        RigJoint("chest", CMU_NAMES["chest"], "spine", (0.0, 0.0, r["thoracic"]), JOINT_ORDER),
        RigJoint("neck", CMU_NAMES["neck"], "chest", (0.0, 0.0, r["cervical"]), JOINT_ORDER),
        RigJoint(
            "head",
            CMU_NAMES["head"],
            "neck",
            (0.0, -1.25 * r["lumbar_back"], r["head_joint"]),
            JOINT_ORDER,
            end=(0.0, 0.0, r["head_top"]),
        ),
    ]
    for side, sx in (("l", 1.0), ("r", -1.0)):
        up = "Left" if side == "l" else "Right"
        joints += [
            RigJoint(
                f"hip_{side}",
                CMU_NAMES[f"hip_{side}"],
                "pelvis",
                (sx * r["hip_spacing"] / 2, 0.0, 0.0),
                JOINT_ORDER,
            ),
            RigJoint(
                f"knee_{side}", CMU_NAMES[f"knee_{side}"], f"hip_{side}", (0.0, 0.0, -thigh), JOINT_ORDER
            ),
            RigJoint(
                f"ankle_{side}", CMU_NAMES[f"ankle_{side}"], f"knee_{side}", (0.0, 0.0, -shank), JOINT_ORDER
            ),
            RigJoint(
                f"toe_{side}",
                CMU_NAMES[f"toe_{side}"],
                f"ankle_{side}",
                (0.0, -r["toe_forward"], -(r["ankle_height"] - r["toe_height"])),
                JOINT_ORDER,
                end=(
                    0.0,
                    -r["toe_tip"],
                    -r["toe_tip"] * (r["ankle_height"] - r["toe_height"]) / r["toe_forward"],
                ),
            ),
            RigJoint(
                f"shoulder_{side}",
                CMU_NAMES[f"shoulder_{side}"],
                "chest",
                (sx * r["shoulder_half"], -r["lumbar_back"], r["cervical"] - r["shoulder_drop"]),
                JOINT_ORDER,
            ),
            RigJoint(
                f"elbow_{side}",
                CMU_NAMES[f"elbow_{side}"],
                f"shoulder_{side}",
                (0.0, 0.0, -r["upper_arm"]),
                JOINT_ORDER,
            ),
            RigJoint(
                f"wrist_{side}",
                CMU_NAMES[f"wrist_{side}"],
                f"elbow_{side}",
                (0.0, 0.0, -r["forearm"]),
                JOINT_ORDER,
                end=(0.0, 0.0, -0.5 * r["hand"]),
            ),
        ]
        del up
    rig = {j.name: j for j in joints}
    assert set(rig) | {"head_top"} == set(JOINTS)
    return rig


def forward_kinematics(
    rig: dict[str, RigJoint], root_pos: np.ndarray, local: dict[str, np.ndarray]
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """World positions (F, 3) of every canonical joint (and head_top) and world rotations (F, 3, 3),
    by the add-on's one forward kinematics (ingress_addon.core.body.kinematics)."""
    parents = [BVH_ORDER.index(rig[n].parent) if rig[n].parent else -1 for n in BVH_ORDER]
    rot = np.stack([local[n] for n in BVH_ORDER], axis=1)
    trans = np.broadcast_to(np.array([rig[n].offset for n in BVH_ORDER], float), rot.shape[:2] + (3,)).copy()
    trans[:, 0] = np.asarray(root_pos, float)
    g_rot, g_pos = kinematics.world_transforms(rot, trans, parents)
    pos = {n: g_pos[:, i] for i, n in enumerate(BVH_ORDER)}
    world = {n: g_rot[:, i] for i, n in enumerate(BVH_ORDER)}
    head = BVH_ORDER.index("head")
    pos["head_top"] = kinematics.end_points(g_rot, g_pos, [head], np.array([rig["head"].end]))[:, 0]
    return pos, world


def stack_positions(pos: dict[str, np.ndarray]) -> np.ndarray:
    return np.stack([pos[j] for j in JOINTS], axis=1)
