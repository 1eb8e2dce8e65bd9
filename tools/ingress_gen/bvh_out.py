"""BVH writer (CMU-style names, centimetres, Y up) and the matching forward kinematics.

File axes: BVH (x, y, z) = add-on world (x, z, -y) * 100 (Y up, centimetres), so Blender's BVH
importer with its defaults (axis_forward='-Z', axis_up='Y', global_scale=1) gives back the
add-on frame scaled by 100.  The root has 6 channels (Xposition Yposition Zposition Zrotation
Xrotation Yrotation), every other joint 3 (Zrotation Yrotation Xrotation).  Numbers are written
with 4 decimals; the generator's ground truth is the FK of exactly these written numbers.
"""

from __future__ import annotations

import numpy as np

from ingress_addon.core.body import kinematics

from .kinematics import C_WORLD_TO_BVH, euler_to_matrix, matrix_to_euler
from .rig import BVH_ORDER, RigJoint

DECIMALS = 4


def _fmt(v: float) -> str:
    s = f"{v:.{DECIMALS}f}"
    return "0.0000" if s == "-0.0000" else s


def offsets_cm(rig: dict[str, RigJoint]) -> dict[str, np.ndarray]:
    """Rounded file offsets (cm, file axes) of every joint and End Site ("<joint>/end")."""
    out = {}
    for name in BVH_ORDER:
        j = rig[name]
        out[name] = np.round(C_WORLD_TO_BVH @ np.asarray(j.offset) * 100.0, DECIMALS)
        if j.end is not None:
            out[name + "/end"] = np.round(C_WORLD_TO_BVH @ np.asarray(j.end) * 100.0, DECIMALS)
    return out


def to_channels(rig: dict[str, RigJoint], root_pos: np.ndarray, local: dict[str, np.ndarray]) -> np.ndarray:
    """(F, channels) rounded channel values in file order from world-frame local rotations."""
    c = C_WORLD_TO_BVH
    cols = [np.round((root_pos @ c.T) * 100.0, DECIMALS)]
    for name in BVH_ORDER:
        r_file = c @ local[name] @ c.T
        cols.append(np.round(matrix_to_euler(r_file, rig[name].order), DECIMALS))
    out = np.concatenate(cols, axis=1)
    out[out == 0.0] = 0.0  # no negative zeros
    return out


def channels_fk(rig: dict[str, RigJoint], channels: np.ndarray) -> dict[str, np.ndarray]:
    """World positions (metres, add-on frame) of every joint and End Site from file channels, by the
    add-on's one forward kinematics (ingress_addon.core.body.kinematics) in the file's axes and units."""
    offs = offsets_cm(rig)
    c = C_WORLD_TO_BVH
    parents = [BVH_ORDER.index(rig[n].parent) if rig[n].parent else -1 for n in BVH_ORDER]
    rot = np.stack([euler_to_matrix(channels[:, 3 + 3 * i: 6 + 3 * i], rig[n].order)
                    for i, n in enumerate(BVH_ORDER)], axis=1)
    trans = np.broadcast_to(np.array([offs[n] for n in BVH_ORDER]), rot.shape[:2] + (3,)).copy()
    trans[:, 0] = channels[:, 0:3]
    g_rot, g_pos = kinematics.world_transforms(rot, trans, parents)
    pos = {n: g_pos[:, i] for i, n in enumerate(BVH_ORDER)}
    ends = [n for n in BVH_ORDER if rig[n].end is not None]
    tips = kinematics.end_points(g_rot, g_pos, [BVH_ORDER.index(n) for n in ends],
                                 np.array([offs[n + "/end"] for n in ends]))
    for k, n in enumerate(ends):
        pos[n + "/end"] = tips[:, k]
    return {k: (v @ c) / 100.0 for k, v in pos.items()}  # v_world = C^T v_file


def bvh_text(rig: dict[str, RigJoint], channels: np.ndarray, fps: float) -> str:
    offs = offsets_cm(rig)
    children: dict[str | None, list[str]] = {}
    for name in BVH_ORDER:
        children.setdefault(rig[name].parent, []).append(name)
    lines: list[str] = ["HIERARCHY"]

    def emit(name: str, depth: int) -> None:
        j = rig[name]
        ind = "  " * depth
        lines.append(f"{ind}{'ROOT' if j.parent is None else 'JOINT'} {j.bvh}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {' '.join(_fmt(v) for v in offs[name])}")
        rot = " ".join(f"{a}rotation" for a in j.order)
        if j.parent is None:
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition {rot}")
        else:
            lines.append(f"{ind}  CHANNELS 3 {rot}")
        for ch in children.get(name, []):
            emit(ch, depth + 1)
        if j.end is not None:
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {' '.join(_fmt(v) for v in offs[name + '/end'])}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    emit(children[None][0], 0)
    lines.append("MOTION")
    lines.append(f"Frames: {channels.shape[0]}")
    lines.append(f"Frame Time: {1.0 / fps:.9f}")
    for row in channels:
        lines.append(" ".join(_fmt(v) for v in row))
    return "\n".join(lines) + "\n"
