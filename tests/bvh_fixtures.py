"""Small hand-written BVH files for the import tests (core and Blender), and broken variants.

`person_bvh()` writes a standing adult (about 1.75 m) with CMU-style names that walks along the
file's forward axis; units, up axis and naming scheme are parameters.  `BAD_FILES` makes one
broken file per case of the issue's "bad input" list.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# (name, parent, offset in metres in a Z-up frame facing +Y, has End Site offset)
_SKELETON = (
    ("Hips", None, (0.0, 0.0, 0.95), None),
    ("LeftUpLeg", "Hips", (0.09, 0.0, -0.05), None),
    ("LeftLeg", "LeftUpLeg", (0.0, 0.0, -0.42), None),
    ("LeftFoot", "LeftLeg", (0.0, 0.0, -0.41), None),
    ("LeftToeBase", "LeftFoot", (0.0, 0.13, -0.05), (0.0, 0.06, 0.0)),
    ("RightUpLeg", "Hips", (-0.09, 0.0, -0.05), None),
    ("RightLeg", "RightUpLeg", (0.0, 0.0, -0.42), None),
    ("RightFoot", "RightLeg", (0.0, 0.0, -0.41), None),
    ("RightToeBase", "RightFoot", (0.0, 0.13, -0.05), (0.0, 0.06, 0.0)),
    ("LowerBack", "Hips", (0.0, 0.0, 0.12), None),
    ("Spine1", "LowerBack", (0.0, 0.0, 0.22), None),
    ("Neck", "Spine1", (0.0, 0.0, 0.2), None),
    ("Head", "Neck", (0.0, 0.02, 0.12), (0.0, 0.0, 0.14)),
    ("LeftArm", "Spine1", (0.18, 0.0, 0.16), None),
    ("LeftForeArm", "LeftArm", (0.0, 0.0, -0.28), None),
    ("LeftHand", "LeftForeArm", (0.0, 0.0, -0.25), (0.0, 0.0, -0.08)),
    ("RightArm", "Spine1", (-0.18, 0.0, 0.16), None),
    ("RightForeArm", "RightArm", (0.0, 0.0, -0.28), None),
    ("RightHand", "RightForeArm", (0.0, 0.0, -0.25), (0.0, 0.0, -0.08)),
)
CROWN = 0.95 + 0.12 + 0.22 + 0.2 + 0.12 + 0.14
"""Height of the crown above z = 0 in the rest pose (1.75 m); the toes are 0.02 m above z = 0."""
TOE_HEIGHT = 0.02

SCHEMES = {
    "cmu": lambda n: n,
    "mixamo": lambda n: "mixamorig:" + n.replace("LowerBack", "Spine").replace("Spine1", "Spine2"),
    "underscore": lambda n: _side_rename(n, "{base}_{s}"),
    "prefix": lambda n: _side_rename(n, "{S}_{base}"),
    "dot": lambda n: _side_rename(n, "{base}.{S}"),
}
_BASES = {"UpLeg": "Thigh", "Leg": "Shin", "Foot": "Foot", "ToeBase": "Toe", "Arm": "UpperArm",
          "ForeArm": "ForeArm", "Hand": "Hand"}


def _side_rename(name: str, pattern: str) -> str:
    for side, s in (("Left", "l"), ("Right", "r")):
        if name.startswith(side):
            base = _BASES[name[len(side):]]
            return pattern.format(base=base, s=s, S=s.upper())
    return {"LowerBack": "Spine", "Spine1": "Chest"}.get(name, name)


def _to_file(v, up: str) -> tuple[float, float, float]:
    x, y, z = v
    return (x, z, -y) if up == "Y" else (x, y, z)


def person_bvh(
    frames: int = 40,
    fps: float = 60.0,
    unit: float = 0.01,
    up: str = "Y",
    scheme: str = "cmu",
    walk: tuple[float, float] = (0.0, 1.0),
    lift: float = 0.0,
    drop: set[str] = frozenset(),
    start: tuple[float, float, float] = (0.0, -1.0, 0.0),
) -> str:
    """A BVH text: the skeleton above in `unit` metres per file unit, `up` axis, names of `scheme`.

    The person translates by `walk` (x, y metres, Z-up world) over the clip, knees bending a bit;
    `lift` raises everything (metres) to test ground alignment; `drop` leaves joints out (their
    children are re-attached to the parent).
    """
    rename = SCHEMES[scheme]
    kept = [j for j in _SKELETON if j[0] not in drop]
    children: dict[str | None, list] = {}
    for name, parent, offset, end in kept:
        while parent in drop:
            parent = next(j[1] for j in _SKELETON if j[0] == parent)
        children.setdefault(parent, []).append((name, offset, end))
    lines = ["HIERARCHY"]
    order: list[str] = []

    def fmt(v) -> str:
        return " ".join(f"{c / unit:.6f}" for c in _to_file(v, up))

    def emit(name, offset, end, depth):
        ind = "\t" * depth
        root = depth == 0
        lines.append(f"{ind}{'ROOT' if root else 'JOINT'} {rename(name)}")
        lines.append(ind + "{")
        lines.append(f"{ind}\tOFFSET {fmt((0.0, 0.0, 0.0) if root else offset)}")
        if root:
            lines.append(f"{ind}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
        else:
            lines.append(f"{ind}\tCHANNELS 3 Zrotation Xrotation Yrotation")
        order.append(name)
        for child in children.get(name, []):
            emit(*child, depth + 1)
        if end is not None:
            lines.extend([f"{ind}\tEnd Site", ind + "\t{", f"{ind}\t\tOFFSET {fmt(end)}", ind + "\t}"])
        lines.append(ind + "}")

    emit(*children[None][0], 0)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1.0 / fps:.7f}"]
    t = np.linspace(0.0, 1.0, frames)
    for k in range(frames):
        root = np.array(start) + np.array([walk[0] * t[k], walk[1] * t[k], 0.95 + lift])
        values = list(_to_file(root / unit, up))
        bend = 10.0 * np.sin(np.pi * t[k])
        for name in order:
            rot = [0.0, 0.0, 0.0]  # Z X Y in file axes
            if name in ("LeftUpLeg", "RightUpLeg"):  # the axis conversion keeps X: same angles
                rot = [0.0, bend, 0.0]
            elif name in ("LeftLeg", "RightLeg"):
                rot = [0.0, -2 * bend, 0.0]
            values += rot
        lines.append(" ".join(f"{v:.5f}" for v in values))
    return "\n".join(lines) + "\n"


def write(path: Path, text: str | bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def _motion_lines(text: str) -> tuple[list[str], int]:
    lines = text.splitlines()
    return lines, lines.index("MOTION") + 3


def _replace_value(text: str, frame: int, value: str) -> str:
    lines, first = _motion_lines(text)
    row = lines[first + frame].split()
    row[7] = value
    lines[first + frame] = " ".join(row)
    return "\n".join(lines) + "\n"


def _bad_truncated() -> str:
    text = person_bvh()
    return text[: len(text) - len(text.splitlines()[-1]) // 2 - 200]


def _bad_channel_count() -> str:
    lines, first = _motion_lines(person_bvh())
    lines[first + 2] = " ".join(lines[first + 2].split()[:-2])
    return "\n".join(lines) + "\n"


def _bad_duplicate() -> str:
    return person_bvh().replace("JOINT RightLeg", "JOINT LeftLeg", 1)


def _bad_zero_frames() -> str:
    lines, first = _motion_lines(person_bvh())
    lines = lines[:first]
    lines[first - 2] = "Frames: 0"
    return "\n".join(lines) + "\n"


def _bad_frame_time(value: str) -> str:
    lines, first = _motion_lines(person_bvh())
    lines[first - 1] = f"Frame Time: {value}"
    return "\n".join(lines) + "\n"


BAD_FILES: dict[str, tuple[str, object, str]] = {
    # case: (file name, content (text or bytes), phrase the message must contain)
    "truncated": ("truncated.bvh", _bad_truncated, "truncated"),
    "truncated_hierarchy": ("cut_hierarchy.bvh", lambda: person_bvh()[:600], "truncated"),
    "channel_count": ("channels.bvh", _bad_channel_count, "frame 3 has"),
    "non_numeric": ("letters.bvh", lambda: _replace_value(person_bvh(), 4, "abc"), "not a number"),
    "nan": ("nan.bvh", lambda: _replace_value(person_bvh(), 5, "nan"), "NaN"),
    "zero_frames": ("zero_frames.bvh", _bad_zero_frames, "no frames"),
    "missing_joint": ("no_knees.bvh", lambda: person_bvh(drop={"LeftLeg", "RightLeg"}), "knee_l"),
    "duplicate": ("duplicate.bvh", _bad_duplicate, "duplicate joint name"),
    "not_bvh": ("notes.bvh", lambda: "Just some notes about the capture session.\nNo data here.\n",
                "not a BVH file"),
    "binary": ("image.bvh", lambda: b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR" + bytes(range(256)), "not a BVH file"),
    "zero_bytes": ("empty.bvh", lambda: b"", "empty file (0 bytes)"),
    "huge_frame_time": ("slow.bvh", lambda: _bad_frame_time("1000000"), "frame time"),
    "zero_frame_time": ("frozen.bvh", lambda: _bad_frame_time("0"), "frame time"),
    "negative_frame_time": ("backwards.bvh", lambda: _bad_frame_time("-0.016667"), "frame time"),
}


def write_bad(folder: Path, case: str) -> tuple[Path, str]:
    """Write the broken file of one case; returns (path, phrase expected in the error)."""
    name, make, phrase = BAD_FILES[case]
    return write(folder / name, make()), phrase
