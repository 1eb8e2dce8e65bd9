"""Joint angles over a motion, in degrees, from canonical joint positions (metres, Z up).

The ergonomist's reading of a pose, computed from the skeleton's points only (no joint axes):

* ``trunk_flexion``: inclination of the pelvis -> neck line from the vertical; positive when it
  leans forward (towards the pelvis' facing direction), negative when it leans back;
* ``neck_flexion``: angle of the neck -> head line to the chest -> neck line, positive forward;
* ``hip_flexion_l/_r``: angle between the thigh (hip -> knee) and the trunk line pointing down
  (0 standing upright, about 90 seated);
* ``knee_flexion_l/_r``: angle between thigh and shank (0 straight);
* ``ankle_dorsiflexion_l/_r``: 90 minus the angle between the shank (ankle -> knee) and the foot
  (ankle -> toe); 0 with the foot at a right angle to the shank, positive toes up.

Forward is the horizontal direction ``left x up`` with left = hip_r -> hip_l (right-handed, Z up).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .skeleton import JOINTS

ANGLES: tuple[str, ...] = (
    "trunk_flexion", "neck_flexion",
    "hip_flexion_l", "hip_flexion_r", "knee_flexion_l", "knee_flexion_r",
    "ankle_dorsiflexion_l", "ankle_dorsiflexion_r",
)
UP = np.array([0.0, 0.0, 1.0])


class AngleError(ValueError):
    """Positions the angles cannot be computed from."""


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unsigned angle (degrees) between row vectors; NaN where either is zero or NaN."""
    nu = np.linalg.norm(u, axis=-1)
    nv = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("fi,fi->f", u, v) / (nu * nv)
    cos = np.where((nu > 1e-9) & (nv > 1e-9), cos, np.nan)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def facing(hip_l: np.ndarray, hip_r: np.ndarray) -> np.ndarray:
    """(F, 3) horizontal unit forward direction of the pelvis (left x up)."""
    left = hip_l - hip_r
    fwd = np.cross(left, UP)
    fwd[:, 2] = 0.0
    n = np.linalg.norm(fwd, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1e-9, fwd / n, np.nan)


def joint_angles(positions: np.ndarray, joints: Sequence[str] = JOINTS) -> dict[str, np.ndarray]:
    """{angle name: (F,) degrees} for ANGLES; ``joints`` names the columns of (F, J, 3) positions."""
    p = np.asarray(positions, dtype=float)
    joints = tuple(joints)
    if p.ndim != 3 or p.shape[1:] != (len(joints), 3):
        raise AngleError(f"positions must be (frames, {len(joints)}, 3), got {p.shape}")
    need = ("pelvis", "chest", "neck", "head", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r",
            "toe_l", "toe_r")
    missing = [j for j in need if j not in joints]
    if missing:
        raise AngleError(f"joint angles need the {', '.join(missing)} joint(s)")

    def j(name: str) -> np.ndarray:
        return p[:, joints.index(name)]

    fwd = facing(j("hip_l"), j("hip_r"))
    trunk = j("neck") - j("pelvis")
    out: dict[str, np.ndarray] = {}
    lean = _angle(trunk, np.broadcast_to(UP, trunk.shape))
    out["trunk_flexion"] = np.where(np.einsum("fi,fi->f", trunk, fwd) < 0.0, -lean, lean)
    upper = j("neck") - j("chest")
    head = j("head") - j("neck")
    bend = _angle(head, upper)
    # forward when the head line leans further towards the facing direction than the chest line
    ahead = np.einsum("fi,fi->f", np.cross(upper, head), np.cross(UP, fwd))
    out["neck_flexion"] = np.where(ahead < 0.0, -bend, bend)
    for s in ("l", "r"):
        thigh = j(f"knee_{s}") - j(f"hip_{s}")
        shank = j(f"ankle_{s}") - j(f"knee_{s}")
        foot = j(f"toe_{s}") - j(f"ankle_{s}")
        out[f"hip_flexion_{s}"] = _angle(thigh, -trunk)
        out[f"knee_flexion_{s}"] = _angle(thigh, shank)
        out[f"ankle_dorsiflexion_{s}"] = 90.0 - _angle(-shank, foot)
    return out


def angles_csv(angles: dict[str, np.ndarray], fps: float, frame_start: int = 0) -> str:
    """CSV text: frame, time, normalised time, then one column per angle in degrees."""
    names = [a for a in ANGLES if a in angles]
    n = len(next(iter(angles.values()))) if angles else 0
    lines = [",".join(["frame", "time_s", "normalised_time"] + [f"{a}_deg" for a in names])]
    for f in range(n):
        vals = ["" if np.isnan(angles[a][f]) else f"{angles[a][f]:.2f}" for a in names]
        lines.append(",".join([str(frame_start + f), f"{f / fps:.4f}", f"{f / max(n - 1, 1):.4f}"] + vals))
    return "\n".join(lines) + "\n"
