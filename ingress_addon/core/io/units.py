"""Units, up axis and placement: from a BVH clip in its own frame to a `Motion` in the add-on frame.

The add-on frame (docs/method.md §7, layout.py): metres, Z up, ground at z = 0, door plane
y = 0 with the car on +Y.  The conversion of a clip is, in this order:

1. scale by the length unit (given, or detected from the skeleton's standing height: a standing
   adult is about 1.4-2.0 m, so mm / cm / inch / m / the CMU release's ~5.64 cm unit are told
   apart by a factor of 2.2 or more);
2. axes: a Y-up file is turned Z up the way Blender's BVH importer does by default
   (forward -Z, up Y): file (x, y, z) -> (x, -z, y); a Z-up file is kept;
3. facing (``facing="auto"``): if the pelvis clearly travels along +-X or -Y over the clip
   (more than 60 degrees away from +Y and at least 0.2 m), the motion is turned about Z by the
   quarter turn that makes it travel towards +Y, into the car; otherwise it is kept;
4. ground: shifted along Z so that the lowest foot point (ankles, toes and their End Sites) over
   the first half second (its 5th percentile over those frames, so one odd frame does not count)
   is at z = 0 -- unless it is already within GROUND_TOLERANCE of 0 (``ground="auto"``, the
   default: the file's own floor is kept);
5. the optional rigid `Offset` (x, y, z in metres, yaw in degrees about Z) for the placement
   relative to the door, per motion or per import.

Steps 3-5 are one rigid transform, `Conversion.placement` (4x4, applied to the Blender armature
space of steps 1-2): the Blender layer puts exactly this matrix on the armature object.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..body.skeleton import JOINTS, Motion
from .bvh import END_SITE_SUFFIX, BvhClip
from .naming import Mapping

UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "cmu": 0.0254 / 0.45,
}
"""Metres per file unit.  "cmu": the CMU BVH release (ASF scale 0.45: one unit = 1/0.45 inch)."""
UNIT_ALIASES = {
    "metre": "m", "metres": "m", "meter": "m", "meters": "m",
    "centimetre": "cm", "centimetres": "cm", "centimeter": "cm", "centimeters": "cm",
    "millimetre": "mm", "millimetres": "mm", "millimeter": "mm", "millimeters": "mm",
    "in": "inch", "inches": "inch", '"': "inch",
}
UP_AXES = ("Y", "Z")
STATURE_RANGE = (1.4, 2.0)
"""Plausible standing height of an adult (m), used to detect the unit and to flag a motion."""
_TYPICAL_STATURE = 1.70
GROUND_WINDOW_S = 0.5
"""Length of the start of the clip over which the lowest foot point defines the ground (s)."""
GROUND_TOLERANCE = 0.03
"""With ground="auto", a clip whose lowest foot point starts within this of z = 0 is taken as
already standing on its capture floor (motion-capture systems calibrate the floor as 0; toe End
Sites sit a few millimetres above or below the sole) and is not shifted (m)."""


class UnitsError(ValueError):
    """Unknown unit or up-axis name, or a clip whose size cannot be made sense of."""


@dataclass(frozen=True)
class Offset:
    """A rigid placement correction, applied last: p' = Rz(yaw) p + (x, y, z), metres and degrees."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0
    """Rotation about the vertical axis, degrees, counter-clockwise seen from above."""

    @classmethod
    def parse(cls, value: Offset | str | tuple | list | dict | None) -> Offset:
        """From an Offset, (x, y, z[, yaw]), {"x":..}, or "x,y,z[,yaw]" text; None -> no offset."""
        if value is None or value == "":
            return cls()
        if isinstance(value, Offset):
            return value
        if isinstance(value, dict):
            return cls(**{k: float(v) for k, v in value.items()})
        if isinstance(value, str):
            value = [v for v in value.replace(";", ",").split(",") if v.strip()]
        try:
            numbers = [float(v) for v in value]
        except (TypeError, ValueError):
            raise UnitsError(f"offset {value!r}: expected x,y,z or x,y,z,yaw numbers") from None
        if len(numbers) not in (3, 4) or not all(math.isfinite(v) for v in numbers):
            raise UnitsError(f"offset {value!r}: expected 3 or 4 finite numbers (x,y,z[,yaw])")
        return cls(*numbers)

    @property
    def is_zero(self) -> bool:
        return self.x == self.y == self.z == self.yaw == 0.0

    def matrix(self) -> np.ndarray:
        return _rigid(self.yaw, (self.x, self.y, self.z))


def _rigid(yaw_deg: float, t) -> np.ndarray:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = t
    return m


def placement_matrix(facing_turns: int, ground_shift: float, offset: Offset | None = None) -> np.ndarray:
    """4x4 placement: quarter turns about Z, then the ground shift, then the rigid offset."""
    base = _rigid(90.0 * facing_turns, (0.0, 0.0, ground_shift))
    return (offset or Offset()).matrix() @ base


def unit_scale(unit: str | float) -> tuple[str, float]:
    """(name, metres per unit) for a unit name or a number of metres per unit."""
    if isinstance(unit, (int, float)) and not isinstance(unit, bool):
        if not math.isfinite(unit) or unit <= 0:
            raise UnitsError(f"unit scale {unit!r} must be a positive number of metres per unit")
        for name, value in UNITS.items():
            if abs(value - unit) <= 1e-9 * value:
                return name, value
        return f"{unit:g} m", float(unit)
    key = str(unit).strip().lower()
    key = UNIT_ALIASES.get(key, key)
    if key in UNITS:
        return key, UNITS[key]
    try:
        return unit_scale(float(key))
    except ValueError:
        pass
    raise UnitsError(f"unknown unit {unit!r}; known: {', '.join(UNITS)} (or metres per unit)")


def axis_matrix(up: str) -> np.ndarray:
    """3x3 rotation taking file axes to Z up (Blender's default BVH axis conversion for Y up)."""
    up = up.upper()
    if up == "Y":
        return np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    if up == "Z":
        return np.eye(3)
    raise UnitsError(f"unknown up axis {up!r}; use Y or Z")


def _points(clip: BvhClip, mapping: Mapping) -> tuple[list[str], np.ndarray]:
    """Canonical joints present and the index of each in clip.point_names(end_sites=True)."""
    names = clip.point_names(end_sites=True)
    canon = [j for j in JOINTS if j in mapping.joints]
    return canon, np.array([names.index(mapping.joints[j]) for j in canon])


def _foot_points(clip: BvhClip, mapping: Mapping) -> list[int]:
    """Indices (point_names with End Sites) of ankles, toes and the End Sites below them."""
    names = clip.point_names(end_sites=True)
    out: set[int] = set()
    for side in "lr":
        for c in (f"ankle_{side}", f"toe_{side}"):
            if c not in mapping.joints:
                continue
            name = mapping.joints[c]
            out.add(names.index(name))
            base = name[: -len(END_SITE_SUFFIX)] if name.endswith(END_SITE_SUFFIX) else name
            # End Sites of this joint and of its descendants (toe tips below a toe base)
            j = clip.names.index(base)
            stack = [j]
            while stack:
                k = stack.pop()
                end = clip.joints[k].name + END_SITE_SUFFIX
                if end in names:
                    out.add(names.index(end))
                stack.extend(i for i, jt in enumerate(clip.joints) if jt.parent == k)
    return sorted(out)


def _poses(clip: BvhClip):
    """The rest pose, then (only if asked for) the first frame: (P, 3) points with End Sites."""
    yield clip.rest_positions(end_sites=True)
    yield clip.world_positions(end_sites=True)[0]


def detect_up(clip: BvhClip, mapping: Mapping) -> str:
    """"Y" or "Z": the axis along which the head stands above the feet in the rest pose
    (or, if the rest pose is not upright, in the first frame)."""
    names = clip.point_names(end_sites=True)
    for pos in _poses(clip):
        head = pos[names.index(mapping.joints["head"])]
        feet = pos[[names.index(mapping.joints[j]) for j in ("ankle_l", "ankle_r")]].mean(axis=0)
        v = head - feet
        n = np.linalg.norm(v)
        if n > 0 and max(abs(v[1]), abs(v[2])) > 0.7 * n:
            return "Y" if abs(v[1]) >= abs(v[2]) else "Z"
    return "Y"


def stature_units(clip: BvhClip, mapping: Mapping, up: str) -> float:
    """Standing height in file units: rest pose, head top (or head x 1.07) above the lowest foot point."""
    axis = 1 if up.upper() == "Y" else 2
    names = clip.point_names(end_sites=True)
    best = 0.0
    for pos in _poses(clip):
        feet = pos[_foot_points(clip, mapping), axis].min()
        if "head_top" in mapping.joints:
            top = pos[names.index(mapping.joints["head_top"]), axis] - feet
        else:
            top = 1.07 * (pos[names.index(mapping.joints["head"]), axis] - feet)
        best = max(best, float(top))
        if best > 0:
            break
    return best


@dataclass(frozen=True)
class UnitGuess:
    unit: str
    scale: float
    stature: float
    """Standing height in metres with this unit."""

    @property
    def plausible(self) -> bool:
        return STATURE_RANGE[0] <= self.stature <= STATURE_RANGE[1]


def detect_unit(clip: BvhClip, mapping: Mapping, up: str | None = None) -> UnitGuess:
    """The unit that makes the skeleton's standing height closest to a typical adult's."""
    up = up or detect_up(clip, mapping)
    height = stature_units(clip, mapping, up)
    if not height > 0:
        raise UnitsError(f"{os.path.basename(clip.path)}: cannot measure the skeleton's height "
                         "(head not above the feet); give the unit and up axis")
    name = min(UNITS, key=lambda u: abs(math.log(height * UNITS[u] / _TYPICAL_STATURE)))
    return UnitGuess(name, UNITS[name], height * UNITS[name])


@dataclass
class Conversion:
    """How a clip was brought into the add-on frame (stored with the motion)."""

    unit: str
    scale: float
    up: str
    unit_detected: bool
    up_detected: bool
    stature: float
    facing_turns: int
    """Quarter turns about Z applied by facing="auto" (0..3)."""
    ground_shift: float
    """Metres added to z so that the feet start on the ground."""
    offset: Offset = field(default_factory=Offset)
    warnings: list[str] = field(default_factory=list)

    @property
    def axes(self) -> np.ndarray:
        return axis_matrix(self.up)

    @property
    def placement(self) -> np.ndarray:
        """4x4: Blender armature space (scaled, Z up) -> add-on world (facing, ground, offset)."""
        return placement_matrix(self.facing_turns, self.ground_shift, self.offset)

    @property
    def full_matrix(self) -> np.ndarray:
        """4x4: file coordinates -> add-on world."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.axes
        return self.placement @ m

    def to_dict(self) -> dict:
        return {
            "unit": self.unit, "scale": self.scale, "up": self.up, "unit_detected": self.unit_detected,
            "up_detected": self.up_detected, "stature": self.stature, "facing_turns": self.facing_turns,
            "ground_shift": self.ground_shift,
            "offset": [self.offset.x, self.offset.y, self.offset.z, self.offset.yaw],
            "warnings": list(self.warnings),
        }


def _facing_turns(pelvis_xy: np.ndarray, fps: float) -> int:
    n = max(1, int(round(0.2 * fps)))
    d = pelvis_xy[-n:].mean(axis=0) - pelvis_xy[:n].mean(axis=0)
    dist = float(np.hypot(*d))
    if dist < 0.2:
        return 0
    angle = math.degrees(math.atan2(-d[0], d[1]))  # 0 when travelling +Y, +90 when along -X
    if abs(angle) <= 60.0:
        return 0
    return int(round(-angle / 90.0)) % 4


def convert(
    clip: BvhClip,
    mapping: Mapping,
    unit: str | float | None = None,
    up: str | None = None,
    offset: Offset | str | tuple | None = None,
    facing: str = "auto",
    ground: bool | str = "auto",
) -> tuple[Conversion, np.ndarray]:
    """The conversion and (F, P, 3) positions of every clip point (End Sites too) in the add-on frame."""
    file_name = os.path.basename(clip.path)
    up_detected = up is None or str(up).lower() == "auto"
    if up_detected:
        up = detect_up(clip, mapping)
    up = str(up).upper()
    axis_matrix(up)
    unit_detected = unit is None or str(unit).lower() == "auto"
    warnings: list[str] = []
    if unit_detected:
        guess = detect_unit(clip, mapping, up)
        unit_name, scale, stature = guess.unit, guess.scale, guess.stature
    else:
        unit_name, scale = unit_scale(unit)
        stature = stature_units(clip, mapping, up) * scale
    if not STATURE_RANGE[0] <= stature <= STATURE_RANGE[1]:
        warnings.append(f"standing height {stature:.2f} m with unit {unit_name} is outside "
                        f"{STATURE_RANGE[0]}-{STATURE_RANGE[1]} m; check the unit")
    offset = Offset.parse(offset)
    if facing not in ("auto", "keep"):
        raise UnitsError(f"facing must be 'auto' or 'keep', got {facing!r}")

    raw = clip.world_positions(end_sites=True)
    pts = np.einsum("ij,fpj->fpi", scale * axis_matrix(up), raw)
    names = clip.point_names(end_sites=True)
    pelvis = pts[:, names.index(mapping.joints["pelvis"]), :2]
    turns = _facing_turns(pelvis, clip.fps) if facing == "auto" else 0
    if turns:
        warnings.append(f"turned {90 * turns} degrees about Z so that the motion travels towards +Y")
    ground_shift = 0.0
    if ground not in ("auto", True, False):
        raise UnitsError(f"ground must be 'auto', True or False, got {ground!r}")
    if ground:
        n = max(1, min(clip.frames, int(round(GROUND_WINDOW_S * clip.fps))))
        lowest = float(np.percentile(pts[:n, _foot_points(clip, mapping), 2].min(axis=1), 5))
        if ground is True or abs(lowest) > GROUND_TOLERANCE:
            ground_shift = -lowest
    conv = Conversion(unit=unit_name, scale=scale, up=up, unit_detected=unit_detected,
                      up_detected=up_detected, stature=float(stature), facing_turns=turns,
                      ground_shift=ground_shift, offset=offset, warnings=warnings)
    m = conv.placement
    world = np.einsum("ij,fpj->fpi", m[:3, :3], pts) + m[:3, 3]
    if not np.all(np.isfinite(world)):
        raise UnitsError(f"{file_name}: the converted positions are not finite")
    return conv, world


def to_motion(
    clip: BvhClip,
    mapping: Mapping,
    unit: str | float | None = None,
    up: str | None = None,
    offset: Offset | str | tuple | None = None,
    facing: str = "auto",
    ground: bool | str = "auto",
) -> Motion:
    """The clip as a skeleton.Motion in the add-on frame (metres, Z up, on the ground).

    unit: a UNITS name or metres per unit, None to detect; up: "Y" / "Z", None to detect;
    offset: rigid placement correction (see Offset).  motion.meta["conversion"] records all of it.
    """
    return convert_motion(clip, mapping, unit, up, offset, facing, ground)[0]


def convert_motion(
    clip: BvhClip,
    mapping: Mapping,
    unit: str | float | None = None,
    up: str | None = None,
    offset: Offset | str | tuple | None = None,
    facing: str = "auto",
    ground: bool | str = "auto",
) -> tuple[Motion, Conversion]:
    """to_motion, also returning the Conversion."""
    conv, world = convert(clip, mapping, unit, up, offset, facing, ground)
    canon, idx = _points(clip, mapping)
    motion = Motion(
        positions=world[:, idx],
        fps=clip.fps,
        joints=tuple(canon),
        name=clip.name,
        meta={"source": clip.path, "conversion": conv.to_dict(), "mapping": mapping.to_dict(),
              "frames": clip.frames, "frame_time": clip.frame_time},
    )
    return motion, conv
