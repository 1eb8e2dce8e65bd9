"""BVH export of a synthesised motion (CMU-style names, centimetres, Y up) plus its JSON sidecar.

The skeleton is the target's rest pose (core.body.manikin.Manikin.rest): every canonical joint is a BVH
joint named as in skeleton.CMU_NAMES except head_top, which is the Head's End Site; the toes and
hands end in End Sites too.  The rotations are pose_fit.segment_rotations of the motion, so the
file's forward kinematics gives back the joint positions (to the 4 written decimals of a
centimetre).  File axes: BVH (x, y, z) = add-on world (x, z, -y) x 100, as the sample data, so
Blender's BVH importer with its defaults and this add-on's import (unit and up axis detected) read
it back in the add-on frame.  The sidecar (``<stem>.json``) carries the layout, the event frames,
the map point and what took part, so the add-on's training can use the events as given
(``train --events sidecar``).
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from ..atomic import bvh_sidecar, write_all
from ..body import kinematics
from ..body.anthropometry import RATIOS
from ..body.manikin import Manikin
from ..body.pose_fit import segment_rotations
from ..body.skeleton import CMU_NAMES, JOINTS, PARENT

C_WORLD_TO_BVH = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
ORDER = "ZXY"
DECIMALS = 4
BVH_JOINTS = tuple(j for j in JOINTS if j != "head_top")
_I = {j: i for i, j in enumerate(JOINTS)}


def _end_offsets(rest: np.ndarray) -> dict[str, np.ndarray]:
    tip = RATIOS["toe_tip"] / RATIOS["toe_forward"]
    out = {"head": rest[_I["head_top"]] - rest[_I["head"]]}
    for s in ("l", "r"):
        out[f"toe_{s}"] = tip * (rest[_I[f"toe_{s}"]] - rest[_I[f"ankle_{s}"]])
        fore = rest[_I[f"wrist_{s}"]] - rest[_I[f"elbow_{s}"]]
        out[f"wrist_{s}"] = 0.5 * RATIOS["hand"] / RATIOS["forearm"] * fore  # to the middle of the hand
    return out


def _fmt(v: float) -> str:
    s = f"{v:.{DECIMALS}f}"
    return "0.0000" if s == "-0.0000" else s


def bvh_text(positions: np.ndarray, fps: float, target: Manikin) -> str:
    """The BVH file of a (F, joints, 3) motion on the target's skeleton."""
    p = np.asarray(positions, dtype=float)
    rest = target.rest
    rot = segment_rotations(p, rest)
    c = C_WORLD_TO_BVH
    ends = _end_offsets(rest)
    children: dict[str | None, list[str]] = {}
    for j in BVH_JOINTS:
        children.setdefault(PARENT[j], []).append(j)
    lines = ["HIERARCHY"]
    cols = [np.round(p[:, _I["pelvis"]] @ c.T * 100.0, DECIMALS)]
    order: list[str] = []

    def emit(j: str, depth: int) -> None:
        ind = "  " * depth
        par = PARENT[j]
        off = rest[_I[j]] - (rest[_I[par]] if par else 0.0) if par else rest[_I[j]]
        lines.append(f"{ind}{'ROOT' if par is None else 'JOINT'} {CMU_NAMES[j]}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {' '.join(_fmt(v) for v in c @ off * 100.0)}")
        rchan = " ".join(f"{a}rotation" for a in ORDER)
        lines.append(f"{ind}  CHANNELS {'6 Xposition Yposition Zposition ' if par is None else '3 '}{rchan}")
        order.append(j)
        for ch in children.get(j, []):
            emit(ch, depth + 1)
        if j in ends:
            lines.extend([f"{ind}  End Site", f"{ind}  {{",
                          f"{ind}    OFFSET {' '.join(_fmt(v) for v in c @ ends[j] * 100.0)}", f"{ind}  }}"])
        lines.append(f"{ind}}}")

    emit("pelvis", 0)
    for j in order:
        par = PARENT[j]
        local = rot[:, _I[j]] if par is None else np.swapaxes(rot[:, _I[par]], -1, -2) @ rot[:, _I[j]]
        cols.append(np.round(np.degrees(kinematics.matrix_to_euler(c @ local @ c.T, ORDER)), DECIMALS))
    data = np.concatenate(cols, axis=1)
    lines += ["MOTION", f"Frames: {p.shape[0]}", f"Frame Time: {1.0 / fps:.9f}"]
    lines += [" ".join(_fmt(v) for v in row) for row in data]
    return "\n".join(lines) + "\n"


def synthesis_sidecar(result: Any, target: Manikin, layout: Any, point: Any) -> dict[str, Any]:
    """The JSON sidecar of an exported synthesis (a core SynthesisResult), read back by the add-on's
    import and training; one format for the CLI, the sidebar's export and FBX / glTF files."""
    return {"synthetic": True, "generator": "ingress_addon synthesis", "layout": layout.to_dict(),
            "strategy": "", "subject": {"id": target.name, "stature": target.stature},
            "fps": result.motion.fps, "frames": result.motion.frames, "events": dict(result.event_frames),
            "point": [float(point[0]), float(point[1])], "variance": result.variance,
            "taking_part": list(result.taking_part), "warnings": list(result.warnings)}


def write_bvh(path: str | os.PathLike, positions: np.ndarray, fps: float, target: Manikin,
              sidecar: dict[str, Any] | None = None) -> str:
    """Write the BVH (and ``<stem>.json`` when a sidecar is given) as one atomic pair
    (core.atomic.write_all: both whole or neither); returns the BVH path."""
    path = os.fspath(path)
    targets = [(path, bvh_text(positions, fps, target).encode("ascii"))]
    if sidecar is not None:
        text = json.dumps(sidecar, indent=1, default=_json_default) + "\n"
        targets.append((bvh_sidecar(path), text.encode("utf-8")))
    write_all(targets)
    return path


def _json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    raise TypeError(f"cannot write {type(v).__name__} to JSON")
