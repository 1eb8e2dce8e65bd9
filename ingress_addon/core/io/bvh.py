"""BVH (Biovision hierarchy) reader, numpy only; joint positions by core/body/kinematics.py.

`read_bvh(path)` parses a file into a `BvhClip`; anything wrong with the file raises `BvhError`
whose message is "<file name>: <problem>" (one line, fit for a status bar or stderr).

Conventions (the same as Blender's own importer, io_anim_bvh, so that a clip read here and the
armature Blender builds from the same file agree):

- Rotation channels are Euler angles in degrees applied in the order they are listed: for
  "Zrotation Xrotation Yrotation" the local rotation is Rz @ Rx @ Ry.
- A joint with position channels takes them as its local translation *instead of* its OFFSET
  (a missing position axis counts as 0).  For the usual root with "Xposition Yposition
  Zposition" this means the channels are the root's position in the file frame.
- A joint has 0 or 3 rotation channels (Blender mis-reads partial sets, so they are refused).
- Joint names with spaces are joined with underscores, as Blender does.
- Positions are in the file's own units and axes; see units.py for metres and Z up.

The frame count in the header must match the frame lines; the frame time must give a rate
between 1 and 10 000 frames per second.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..body import kinematics

MIN_FRAME_TIME = 1e-4
"""Shortest accepted frame time (10 kHz)."""
MAX_FRAME_TIME = 1.0
"""Longest accepted frame time (1 frame per second); anything slower is a broken header."""

_POS_AXES = {"xposition": 0, "yposition": 1, "zposition": 2}
_ROT_AXES = {"xrotation": 0, "yrotation": 1, "zrotation": 2}
END_SITE_SUFFIX = " (end)"
"""Suffix naming a joint's End Site as a point, e.g. "Head (end)" (BVH names have no spaces)."""


class BvhError(ValueError):
    """A BVH file cannot be read; str(error) is "<file name>: <problem>"."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{os.path.basename(self.path) or self.path}: {problem}")


@dataclass(frozen=True)
class BvhJoint:
    """One joint of the hierarchy (End Sites are not joints; they hang off `end_site`)."""

    name: str
    parent: int
    """Index of the parent joint, -1 for the root."""
    offset: tuple[float, float, float]
    channels: tuple[str, ...]
    """Channel names as in the file, e.g. ("Xposition", ..., "Zrotation", "Xrotation", "Yrotation")."""
    channel_start: int
    """Column of this joint's first channel in `BvhClip.motion`."""
    end_site: tuple[float, float, float] | None = None
    """Offset of the End Site below this joint, if it has one."""

    @property
    def rotation_order(self) -> str:
        """Rotation axes in channel order, e.g. "ZXY" ("" when the joint has no rotation)."""
        return "".join(c[0].upper() for c in self.channels if c.lower() in _ROT_AXES)

    @property
    def has_position(self) -> bool:
        return any(c.lower() in _POS_AXES for c in self.channels)


@dataclass
class BvhClip:
    """A parsed BVH file: hierarchy plus a (frames, channels) array of channel values."""

    path: str
    joints: tuple[BvhJoint, ...]
    frame_time: float
    motion: np.ndarray
    header_frames: int = 0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # Basic facts ----------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return os.path.splitext(os.path.basename(self.path))[0]

    @property
    def file_name(self) -> str:
        return os.path.basename(self.path)

    @property
    def frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def raw_fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def fps(self) -> float:
        """Frame rate; snapped to the nearest integer when the header rounds it (0.0083333 -> 120)."""
        raw = self.raw_fps
        nearest = round(raw)
        if nearest >= 1 and abs(raw - nearest) <= 1e-3 * raw:
            return float(nearest)
        return raw

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def parents(self) -> tuple[int, ...]:
        return tuple(j.parent for j in self.joints)

    @property
    def offsets(self) -> np.ndarray:
        """(J, 3) joint offsets from their parents."""
        return np.array([j.offset for j in self.joints], dtype=float)

    @property
    def end_site_joints(self) -> tuple[int, ...]:
        """Indices of the joints that carry an End Site, in file order."""
        return tuple(i for i, j in enumerate(self.joints) if j.end_site is not None)

    def point_names(self, end_sites: bool = True) -> tuple[str, ...]:
        """Names of the points `world_positions(end_sites)` returns, End Sites as "Head (end)"."""
        names = self.names
        if end_sites:
            names += tuple(self.joints[i].name + END_SITE_SUFFIX for i in self.end_site_joints)
        return names

    def index(self, name: str) -> int:
        """Index of a joint (or, with the END_SITE_SUFFIX, of an End Site in point_names())."""
        return self.point_names(True).index(name)

    def rest_positions(self, end_sites: bool = True) -> np.ndarray:
        """(P, 3) positions of the points in the rest pose (all offsets, no channels)."""
        rest = np.zeros((len(self.joints), 3))
        for i, j in enumerate(self.joints):
            rest[i] = np.asarray(j.offset) + (rest[j.parent] if j.parent >= 0 else 0.0)
        if end_sites:
            ends = [rest[i] + np.asarray(self.joints[i].end_site) for i in self.end_site_joints]
            if ends:
                rest = np.vstack([rest, np.array(ends)])
        return rest

    def skeleton_key(self, scale: float = 1.0, decimals: int = 6) -> tuple:
        """Hashable description of the skeleton (names, parents, channels, scaled offsets)."""
        return tuple(
            (j.name, j.parent, tuple(c.lower() for c in j.channels),
             tuple(round(v * scale, decimals) + 0.0 for v in j.offset),
             None if j.end_site is None else tuple(round(v * scale, decimals) + 0.0 for v in j.end_site))
            for j in self.joints
        )

    # Forward kinematics -----------------------------------------------------------------------
    def local_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Per frame and joint: local rotation (F, J, 3, 3) and translation (F, J, 3)."""
        f, n = self.frames, len(self.joints)
        rot = np.broadcast_to(np.eye(3), (f, n, 3, 3)).copy()
        trans = np.broadcast_to(self.offsets, (f, n, 3)).copy()
        rot_joints, rot_axes, rot_cols = [], [], []
        for i, joint in enumerate(self.joints):
            pos_cols, axes, cols = [], [], []
            for k, ch in enumerate(joint.channels):
                low = ch.lower()
                if low in _POS_AXES:
                    pos_cols.append((_POS_AXES[low], joint.channel_start + k))
                elif low in _ROT_AXES:
                    axes.append(_ROT_AXES[low])
                    cols.append(joint.channel_start + k)
            if pos_cols:
                trans[:, i] = 0.0
                for axis, col in pos_cols:
                    trans[:, i, axis] = self.motion[:, col]
            if axes:  # always 3 (parse_bvh refuses partial sets)
                rot_joints.append(i)
                rot_axes.append(axes)
                rot_cols.append(cols)
        if rot_joints:
            axes = np.array(rot_axes)  # (R, 3)
            angles = np.radians(self.motion[:, np.array(rot_cols)])  # (F, R, 3)
            r = kinematics.axis_matrices(axes[:, 0], angles[:, :, 0])
            r = r @ kinematics.axis_matrices(axes[:, 1], angles[:, :, 1])
            r = r @ kinematics.axis_matrices(axes[:, 2], angles[:, :, 2])
            rot[:, rot_joints] = r
        return rot, trans

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Per frame and joint: world rotation (F, J, 3, 3) and position (F, J, 3), file units."""
        if "global" not in self._cache:
            rot, trans = self.local_transforms()
            self._cache["global"] = kinematics.world_transforms(rot, trans, self.parents)
        return self._cache["global"]

    def world_positions(self, end_sites: bool = False) -> np.ndarray:
        """(F, J, 3) joint positions in file units and axes; with end_sites, (F, J + E, 3) with the
        End Sites appended in `end_site_joints` order (names in `point_names()`)."""
        g_rot, g_pos = self.global_transforms()
        if not end_sites or not self.end_site_joints:
            return g_pos.copy()
        if "points" not in self._cache:
            idx = list(self.end_site_joints)
            ends = np.array([self.joints[i].end_site for i in idx], dtype=float)
            self._cache["points"] = np.concatenate([g_pos, kinematics.end_points(g_rot, g_pos, idx, ends)],
                                                   axis=1)
        return self._cache["points"].copy()


# Parsing ----------------------------------------------------------------------------------------

class _Lines:
    """Non-blank lines split into words, with 1-based line numbers for messages."""

    def __init__(self, text: str) -> None:
        self.raw = text.splitlines()
        self.items = [(n, words) for n, words in enumerate((line.split() for line in self.raw), 1) if words]
        self.pos = 0

    def peek(self) -> tuple[int, list[str]] | None:
        return self.items[self.pos] if self.pos < len(self.items) else None

    def next(self) -> tuple[int, list[str]] | None:
        item = self.peek()
        self.pos += 1
        return item


def _number(word: str) -> float:
    value = float(word)
    if not math.isfinite(value):
        raise ValueError(word)
    return value


def read_bvh(path: str | os.PathLike) -> BvhClip:
    """Read a BVH file; raise BvhError("<file name>: <problem>") when it is not usable."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise BvhError(path, "file not found") from None
    except IsADirectoryError:
        raise BvhError(path, "is a folder, not a BVH file") from None
    except OSError as exc:
        raise BvhError(path, f"cannot be read ({exc.strerror or exc})") from None
    if not data:
        raise BvhError(path, "empty file (0 bytes)")
    if b"\0" in data[:4096]:
        raise BvhError(path, "not a BVH file (binary data)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_bvh(text, path)


def parse_bvh(text: str, path: str = "<string>") -> BvhClip:
    """Parse BVH text (see read_bvh); `path` is only used to name the file in errors."""
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = _Lines(text)
    first = lines.peek()
    if first is None:
        raise BvhError(path, "empty file (only white space)")
    if first[1][0].upper() != "HIERARCHY":
        raise BvhError(path, "not a BVH file (it does not start with HIERARCHY)")
    lines.next()

    joints: list[dict] = []
    stack: list[int] = []  # joint index per open brace; -2 for an End Site
    channel_count = 0
    seen: dict[str, int] = {}

    last_line = lines.items[-1][0]

    def fail(problem: str, line_no: int | None = None) -> BvhError:
        if line_no == last_line and "truncated" not in problem:
            problem = f"file is truncated ({problem})"
        return BvhError(path, problem + (f" (line {line_no})" if line_no else ""))

    def vector(words: list[str], line_no: int, what: str) -> tuple[float, float, float]:
        if len(words) != 4:
            raise fail(f"{what}: OFFSET needs 3 numbers, got {len(words) - 1}", line_no)
        try:
            return tuple(_number(w) for w in words[1:])  # type: ignore[return-value]
        except ValueError:
            raise fail(f"{what}: OFFSET has a value that is not a finite number", line_no) from None

    def expect_open(what: str) -> None:
        item = lines.next()
        if item is None:
            raise fail(f"file is truncated inside the hierarchy (after {what})")
        if item[1] != ["{"]:
            raise fail(f"expected '{{' after {what}, found {' '.join(item[1])!r}", item[0])

    while True:
        item = lines.next()
        if item is None:
            raise fail("file is truncated: the hierarchy has no MOTION section")
        line_no, words = item
        key = words[0].upper()
        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and (stack or joints):
                raise fail("more than one ROOT (only one skeleton per file is supported)", line_no)
            if key == "JOINT" and not stack:
                raise fail("JOINT outside any ROOT", line_no)
            if len(words) < 2:
                raise fail(f"{key} without a name", line_no)
            name = "_".join(words[1:])
            if name in seen:
                raise fail(f"duplicate joint name {name!r} (also on line {seen[name]})", line_no)
            seen[name] = line_no
            if stack and stack[-1] == -2:
                raise fail("a JOINT inside an End Site", line_no)
            expect_open(f"{key} {name}")
            item = lines.next()
            if item is None:
                raise fail(f"file is truncated inside joint {name!r}")
            if item[1][0].upper() != "OFFSET":
                raise fail(f"joint {name!r} has no OFFSET", item[0])
            offset = vector(item[1], item[0], f"joint {name!r}")
            item = lines.next()
            if item is None:
                raise fail(f"file is truncated inside joint {name!r}")
            if item[1][0].upper() != "CHANNELS":
                raise fail(f"joint {name!r} has no CHANNELS line", item[0])
            ch_line, ch_words = item
            try:
                n_ch = int(ch_words[1])
            except (IndexError, ValueError):
                raise fail(f"joint {name!r}: CHANNELS needs a count", ch_line) from None
            channels = tuple(ch_words[2:])
            if n_ch != len(channels):
                raise fail(f"joint {name!r}: CHANNELS says {n_ch} but lists {len(channels)}", ch_line)
            lowered = [c.lower() for c in channels]
            bad = [c for c in channels if c.lower() not in _POS_AXES and c.lower() not in _ROT_AXES]
            if bad:
                raise fail(f"joint {name!r}: unknown channel {bad[0]!r}", ch_line)
            if len(set(lowered)) != len(lowered):
                raise fail(f"joint {name!r}: a channel is listed twice", ch_line)
            n_rot = sum(c in _ROT_AXES for c in lowered)
            if n_rot not in (0, 3):
                raise fail(f"joint {name!r} has {n_rot} rotation channels; 0 or 3 are supported", ch_line)
            joints.append(dict(name=name, parent=stack[-1] if stack else -1, offset=offset,
                               channels=channels, channel_start=channel_count, end_site=None))
            channel_count += n_ch
            stack.append(len(joints) - 1)
        elif key == "END":
            if not stack or stack[-1] == -2:
                raise fail("End Site outside a joint", line_no)
            owner = stack[-1]
            expect_open("End Site")
            item = lines.next()
            if item is None:
                raise fail(f"file is truncated inside the End Site of {joints[owner]['name']!r}")
            if item[1][0].upper() != "OFFSET":
                raise fail(f"End Site of {joints[owner]['name']!r} has no OFFSET", item[0])
            if joints[owner]["end_site"] is not None:
                raise fail(f"joint {joints[owner]['name']!r} has two End Sites", item[0])
            joints[owner]["end_site"] = vector(item[1], item[0], f"End Site of {joints[owner]['name']!r}")
            stack.append(-2)
        elif words == ["}"]:
            if not stack:
                raise fail("unbalanced '}' in the hierarchy", line_no)
            stack.pop()
        elif key == "MOTION":
            if stack:
                raise fail("file is truncated: MOTION before the hierarchy is closed", line_no)
            break
        else:
            raise fail(f"unexpected {' '.join(words)[:40]!r} in the hierarchy", line_no)

    if not joints:
        raise fail("the hierarchy has no joints")

    # MOTION header
    item = lines.next()
    if item is None:
        raise fail("file is truncated after MOTION (no 'Frames:' line)")
    line_no, words = item
    if len(words) != 2 or words[0].lower() != "frames:":
        raise fail(f"expected 'Frames: N' after MOTION, found {' '.join(words)[:40]!r}", line_no)
    try:
        header_frames = int(words[1])
    except ValueError:
        raise fail(f"frame count {words[1]!r} is not a whole number", line_no) from None
    if header_frames < 0:
        raise fail(f"negative frame count {header_frames}", line_no)
    item = lines.next()
    if item is None:
        raise fail("file is truncated after 'Frames:' (no 'Frame Time:' line)")
    line_no, words = item
    if len(words) != 3 or words[0].lower() != "frame" or words[1].lower() != "time:":
        raise fail(f"expected 'Frame Time: T' after 'Frames:', found {' '.join(words)[:40]!r}", line_no)
    try:
        frame_time = float(words[2])
    except ValueError:
        raise fail(f"frame time {words[2]!r} is not a number", line_no) from None
    if not math.isfinite(frame_time) or frame_time <= 0.0:
        raise fail(f"frame time {words[2]} must be a positive number of seconds", line_no)
    if frame_time > MAX_FRAME_TIME:
        raise fail(f"frame time {words[2]} s is too long (over {MAX_FRAME_TIME:g} s per frame); "
                   "the header is probably broken", line_no)
    if frame_time < MIN_FRAME_TIME:
        raise fail(f"frame time {words[2]} s is too short (over {1 / MIN_FRAME_TIME:.0f} frames per "
                   "second); the header is probably broken", line_no)

    rows = lines.items[lines.pos:]
    if header_frames == 0 or not rows:
        raise fail("the file has no frames" + ("" if header_frames == 0 else
                                                f" (the header says {header_frames})"))
    if len(rows) < header_frames:
        raise fail(f"file is truncated: the header says {header_frames} frames, the file has "
                   f"{len(rows)}")
    if len(rows) > header_frames:
        raise fail(f"the header says {header_frames} frames but the file has {len(rows)} frame lines",
                   rows[header_frames][0])
    for k, (row_line, row) in enumerate(rows):
        if len(row) != channel_count:
            if k == len(rows) - 1 and len(row) < channel_count:
                raise fail(f"file is truncated: frame {k + 1} has {len(row)} of {channel_count} values",
                           row_line)
            raise fail(f"frame {k + 1} has {len(row)} values, the hierarchy needs {channel_count}",
                       row_line)
    expected = len(rows) * channel_count
    # Fast path; at the first token that is not a number numpy 1.x warns and stops, numpy 2 raises.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            motion = np.fromstring("\n".join(lines.raw[rows[0][0] - 1:]), sep=" ")
        except ValueError:
            motion = np.empty(0)
    if motion.size != expected:
        try:
            motion = np.array([w for _, row in rows for w in row], dtype=float)
        except ValueError:
            motion = None
    if motion is None or not np.all(np.isfinite(motion)):
        for k, (row_line, row) in enumerate(rows):
            for w in row:
                try:
                    value = float(w)
                except ValueError:
                    raise fail(f"frame {k + 1} has a value that is not a number: {w[:20]!r}",
                               row_line) from None
                if math.isnan(value):
                    raise fail(f"frame {k + 1} has a NaN value", row_line)
                if not math.isfinite(value):
                    raise fail(f"frame {k + 1} has an infinite value", row_line)
    motion = motion.reshape(len(rows), channel_count)
    return BvhClip(
        path=path,
        joints=tuple(BvhJoint(**j) for j in joints),
        frame_time=frame_time,
        motion=motion,
        header_frames=header_frames,
    )
