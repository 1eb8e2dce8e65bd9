"""Detection of the 8 keyframe events (METHOD.md section 3) from joint trajectories.

Frame of the add-on (layout.py): door plane y = 0 (outside y < 0), ground z = 0, car floor at
layout.floor_height.  Events (skeleton.EVENTS):

1 foot1_off     the first foot leaves the ground     5 hip2_cross   the other hip joint crosses
2 ankle1_cross  its ankle crosses the door plane     6 foot2_off    the second foot leaves the ground
3 foot1_land    it lands on the car floor            7 ankle2_cross its ankle crosses the door plane
4 hip1_cross    the first hip joint crosses          8 foot2_land   it lands on the car floor

How (meant for real captures, with noise, approach steps and shuffling feet):

- Each foot's *support height* is the lower of its ankle and toe joints, each measured from its
  own flat-foot height (the 10th percentile of that joint's height over the frames the foot is
  outside), minus the surface under the foot (ground outside, car floor past the sill).
- Contact = low above the support and slow, with hysteresis: a foot enters contact below
  `contact_height` and `still_speed`, and leaves it above `lift_height` or `move_speed`; contact
  runs shorter than `min_contact` are dropped.
- The *entry swing* of a foot is the swing during which its ankle makes its last crossing of the
  door plane (steps taken outside before are ignored).  Leaving the ground = start of that swing,
  landing = first contact after it (which must be on the car floor).  Both times are refined to
  the frame where the foot's speed (tangent to the speed ramp) leaves / reaches the standing level,
  so that a smooth (eased) lift is not detected late.
- Crossing a plane = the first frame at or past the plane, on the joint's last crossing.
- First foot = the foot whose entry swing starts first (tie: whose ankle crosses first); first hip
  = the hip joint that crosses first.

Every event has a confidence in [0, 1]; `problems` lists missing events and implausible orders
(a foot that lands before it leaves, crosses before it leaves, ...) so that the motion can be
flagged and kept out of training.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .layout import Layout
from .skeleton import EVENT_LABELS, EVENTS, Motion

DETECTOR_VERSION = 1


@dataclass(frozen=True)
class EventParams:
    """Thresholds (metres, seconds, metres per second); tuned on noisy 60 Hz data."""

    smooth: float = 0.05
    """Width of the moving average applied before differentiating (s)."""
    contact_height: float = 0.03
    lift_height: float = 0.05
    still_speed: float = 0.15
    move_speed: float = 0.30
    min_contact: float = 0.08
    min_swing: float = 0.05
    floor_tolerance: float = 0.08
    """How far from the car floor height a landing may be before it is called implausible (m)."""


@dataclass
class EventResult:
    """Detected events: frames (0-based, None = missing), confidences and problems."""

    frames: dict[str, int | None]
    confidence: dict[str, float]
    problems: list[str] = field(default_factory=list)
    first_foot: str | None = None
    """"l" or "r"."""
    first_hip: str | None = None
    fps: float = 60.0
    version: int = DETECTOR_VERSION

    @property
    def ok(self) -> bool:
        return not self.problems

    def times(self) -> dict[str, float | None]:
        return {e: (None if f is None else f / self.fps) for e, f in self.frames.items()}

    def to_dict(self) -> dict:
        return {"frames": dict(self.frames),
                "confidence": {k: round(v, 3) for k, v in self.confidence.items()},
                "problems": list(self.problems), "first_foot": self.first_foot,
                "first_hip": self.first_hip, "fps": self.fps, "version": self.version}


def label(event: str) -> str:
    """"E1 first foot off ground"."""
    number, text = EVENT_LABELS[event].split(" ", 1)
    return f"E{number} {text}"


# Signal helpers -----------------------------------------------------------------------------------

def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average along axis 0 (edges use the available samples)."""
    if width <= 1 or len(x) < 3:
        return x.copy()
    width = min(width, len(x) - (1 - len(x) % 2))
    half = width // 2
    pad = np.concatenate([np.repeat(x[:1], half, 0), x, np.repeat(x[-1:], half, 0)], axis=0)
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), pad], axis=0), axis=0)
    return (c[width:] - c[:-width]) / width


def _speed(p: np.ndarray, fps: float) -> np.ndarray:
    if len(p) < 2:
        return np.zeros(len(p))
    v = np.gradient(p, axis=0) * fps
    return np.linalg.norm(v, axis=-1)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) runs of True."""
    if not len(mask):
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _hysteresis(enter: np.ndarray, stay: np.ndarray) -> np.ndarray:
    """True from a frame where `enter` holds for as long as `stay` holds."""
    out = np.zeros(len(enter), dtype=bool)
    on = False
    for i in range(len(enter)):
        on = stay[i] if on else enter[i]
        out[i] = on
    return out


def _last_crossing(y: np.ndarray) -> tuple[int | None, int]:
    """First frame at or past y = 0 on the last upward crossing, and the number of crossings."""
    inside = y >= 0.0
    ups = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
    if not len(ups):
        return None, 0
    return int(ups[-1]), int(len(ups))


@dataclass
class _Foot:
    side: str
    contact: np.ndarray
    speed: np.ndarray
    low: np.ndarray
    ankle_y: np.ndarray
    floor_low: np.ndarray
    still_level: float
    off: int | None = None
    cross: int | None = None
    land: int | None = None
    crossings: int = 0
    conf_off: float = 0.0
    conf_land: float = 0.0
    conf_cross: float = 0.0
    notes: list[str] = field(default_factory=list)


def _refine_start(speed: np.ndarray, lo: int, hi: int, level: float, ramp_top: float) -> int:
    """Frame in [lo, hi] where the speed ramp that starts a movement leaves `level`.

    Fits a line to the rising speed between level and ramp_top after `lo` and intersects it
    with `level`; falls back to `lo`.
    """
    hi = min(hi, len(speed) - 1)
    seg = np.arange(lo, hi + 1)
    if len(seg) < 2:
        return lo
    rising = seg[(speed[seg] > level) & (speed[seg] < ramp_top)]
    if len(rising) >= 2 and rising[0] <= lo + 3:
        run = [rising[0]]
        for k in rising[1:]:
            if k == run[-1] + 1:
                run.append(k)
            else:
                break
        if len(run) >= 2:
            slope, icpt = np.polyfit(np.array(run, float), speed[run], 1)
            if slope > 0:
                t = (level - icpt) / slope
                return int(np.clip(np.ceil(t - 0.5), lo - 3, hi))
    return lo


def _refine_end(speed: np.ndarray, lo: int, hi: int, level: float, ramp_top: float) -> int:
    """Frame in [lo, hi] where a decelerating movement reaches `level` (mirror of _refine_start)."""
    rev = speed[::-1]
    n = len(speed)
    return n - 1 - _refine_start(rev, n - 1 - hi, n - 1 - lo, level, ramp_top)


def _analyse_foot(motion: Motion, layout: Layout, side: str, p: EventParams) -> _Foot:
    fps = motion.fps
    width = max(1, int(round(p.smooth * fps)) | 1)
    ankle = _smooth(motion.joint(f"ankle_{side}"), width)
    toe = _smooth(motion.joint(f"toe_{side}"), width)
    centre = 0.5 * (ankle + toe)
    speed = _speed(centre, fps)
    outside = np.maximum(ankle[:, 1], toe[:, 1]) < 0.0
    base = outside if outside.sum() >= max(3, int(0.1 * fps)) else np.ones(len(ankle), bool)
    a0 = float(np.percentile(ankle[base, 2], 10))
    t0 = float(np.percentile(toe[base, 2], 10))
    height = np.minimum(ankle[:, 2] - a0, toe[:, 2] - t0)
    past_sill = np.minimum(ankle[:, 1], toe[:, 1]) > 0.0
    support = np.where(past_sill, layout.floor_height, 0.0)
    low = height - support
    floor_low = height - layout.floor_height
    enter = (np.abs(low) < p.contact_height) & (speed < p.still_speed)
    stay = (np.abs(low) < p.lift_height) & (speed < p.move_speed)
    contact = _hysteresis(enter, stay)
    # drop short contacts, then fill short gaps
    for a, b in _runs(contact):
        if (b - a) < p.min_contact * fps and a > 0 and b < len(contact):
            contact[a:b] = False
    for a, b in _runs(~contact):
        if (b - a) < p.min_swing * fps and a > 0 and b < len(contact):
            contact[a:b] = True
    still = speed[contact]
    still_level = float(np.percentile(still, 50)) if len(still) else 0.02
    return _Foot(side, contact, speed, low, ankle[:, 1], floor_low, still_level)


def _entry_swing(foot: _Foot, fps: float, p: EventParams, layout: Layout) -> None:
    cross, n_cross = _last_crossing(foot.ankle_y)
    foot.cross, foot.crossings = cross, n_cross
    if cross is None:
        foot.notes.append("its ankle never crosses the door plane")
        return
    foot.conf_cross = _crossing_confidence(cross, n_cross)
    n = len(foot.contact)
    # swing containing the crossing: last contact before, first contact after
    before = np.flatnonzero(foot.contact[:cross + 1])
    after = np.flatnonzero(foot.contact[cross:]) + cross
    level = max(foot.still_level, 0.02)
    ramp_top = max(3 * p.still_speed, 0.45)
    if len(before):
        last_on = int(before[-1])
        if last_on >= cross:  # the ankle crosses while the foot is down (shuffling over the plane)
            foot.notes.append("the foot is on the ground as its ankle crosses the door plane")
        start = min(last_on + 1, n - 1)
        foot.off = _refine_start(foot.speed, start, min(start + int(0.3 * fps), cross), level, ramp_top)
        foot.off = max(foot.off, int(before[0]))
        stance = last_on - _run_start(foot.contact, last_on) + 1
        foot.conf_off = float(min(1.0, stance / (0.2 * fps)) * (1.0 if foot.off <= cross else 0.3))
    else:
        foot.notes.append("the foot is never on the ground before it crosses the door plane")
    if len(after):
        first_on = int(after[0])
        foot.land = _refine_end(foot.speed, max(cross, first_on - int(0.3 * fps)), first_on, level, ramp_top)
        foot.land = min(max(foot.land, cross), n - 1)
        dz = float(np.median(foot.floor_low[first_on:first_on + max(2, int(0.1 * fps))]))
        rest = _run_end(foot.contact, first_on) - first_on
        foot.conf_land = float(min(1.0, rest / (0.2 * fps)) * max(0.0, 1.0 - abs(dz) / p.floor_tolerance))
        if abs(dz) > p.floor_tolerance:
            foot.notes.append(f"it comes to rest {dz:+.2f} m from the car floor height "
                              f"({layout.floor_height:.2f} m)")
    else:
        foot.notes.append("it never comes to rest on the car floor")


def _run_start(mask: np.ndarray, i: int) -> int:
    while i > 0 and mask[i - 1]:
        i -= 1
    return i


def _run_end(mask: np.ndarray, i: int) -> int:
    while i < len(mask) and mask[i]:
        i += 1
    return i


def detect_events(motion: Motion, layout: Layout, params: EventParams | None = None) -> EventResult:
    """Detect the 8 events of a motion in the add-on frame; never raises for a strange motion."""
    p = params or EventParams()
    fps = float(motion.fps)
    frames: dict[str, int | None] = {e: None for e in EVENTS}
    conf: dict[str, float] = {e: 0.0 for e in EVENTS}
    problems: list[str] = []
    needed = [f"{j}_{s}" for j in ("ankle", "toe", "hip") for s in "lr"]
    missing = [j for j in needed if j not in motion.joints]
    if missing or motion.frames < 3:
        problems.append("cannot detect events: " + (f"no {', '.join(missing)} joints" if missing
                                                     else "fewer than 3 frames"))
        return EventResult(frames, conf, problems, fps=fps)

    feet = {s: _analyse_foot(motion, layout, s, p) for s in "lr"}
    for f in feet.values():
        _entry_swing(f, fps, p, layout)

    def order_key(f: _Foot) -> tuple:
        return (f.off if f.off is not None else 1 << 30, f.cross if f.cross is not None else 1 << 30)

    first, second = sorted(feet.values(), key=order_key)
    for rank, f in (("1", first), ("2", second)):
        frames[f"foot{rank}_off"], conf[f"foot{rank}_off"] = f.off, f.conf_off
        frames[f"ankle{rank}_cross"], conf[f"ankle{rank}_cross"] = f.cross, f.conf_cross
        frames[f"foot{rank}_land"], conf[f"foot{rank}_land"] = f.land, f.conf_land
        for note in f.notes:
            which = "first" if rank == "1" else "second"
            problems.append(f"{which} foot ({'left' if f.side == 'l' else 'right'}): {note}")

    hips = {}
    for s in "lr":
        hips[s] = _last_crossing(motion.joint(f"hip_{s}")[:, 1])
    hip_order = sorted("lr", key=lambda s: hips[s][0] if hips[s][0] is not None else 1 << 30)
    for rank, s in zip(("1", "2"), hip_order):
        frame, count = hips[s]
        frames[f"hip{rank}_cross"] = frame
        conf[f"hip{rank}_cross"] = _crossing_confidence(frame, count)
        if frame is None:
            problems.append(f"{'first' if rank == '1' else 'second'} hip: never crosses the door plane")
    problems += check_events(frames, motion.frames)
    return EventResult(frames, conf, _dedupe(problems),
                       first_foot=first.side if first.off is not None else None,
                       first_hip=hip_order[0] if hips[hip_order[0]][0] is not None else None, fps=fps)


def _crossing_confidence(frame: int | None, count: int) -> float:
    if frame is None:
        return 0.0
    return 1.0 if count == 1 else max(0.3, 1.0 - 0.25 * (count - 1))


def _dedupe(items: list[str]) -> list[str]:
    seen, out = set(), []
    for x in items:
        if x not in seen:
            seen.add(x)
            out.append(x)
    return out


_ORDER_RULES = (
    ("foot1_off", "ankle1_cross", "the first foot crosses the door plane before it leaves the ground"),
    ("ankle1_cross", "foot1_land", "the first foot lands before its ankle crosses the door plane"),
    ("foot1_off", "foot1_land", "the first foot lands before it leaves the ground"),
    ("foot2_off", "ankle2_cross", "the second foot crosses the door plane before it leaves the ground"),
    ("ankle2_cross", "foot2_land", "the second foot lands before its ankle crosses the door plane"),
    ("foot2_off", "foot2_land", "the second foot lands before it leaves the ground"),
    ("foot1_off", "foot2_off", "the second foot leaves the ground before the first foot"),
    ("hip1_cross", "hip2_cross", "the second hip crosses the door plane before the first hip"),
)


def check_events(frames: dict[str, int | None], n_frames: int | None = None) -> list[str]:
    """Problems of a set of event frames (missing, out of the clip, implausible order).

    Used after detection and after every hand edit (markers).
    """
    problems = []
    for e in EVENTS:
        f = frames.get(e)
        if f is None:
            problems.append(f"{label(e)}: missing")
        elif f < 0 or (n_frames is not None and f >= n_frames):
            problems.append(f"{label(e)}: frame {f} is outside the motion (0-{(n_frames or 1) - 1})")
    for a, b, text in _ORDER_RULES:
        fa, fb = frames.get(a), frames.get(b)
        if fa is not None and fb is not None and fb < fa:
            problems.append(f"implausible order: {text} ({label(a)} at {fa}, {label(b)} at {fb})")
    return problems
