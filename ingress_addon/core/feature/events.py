"""Detection of the 8 keyframe events (docs/method.md §3) from joint trajectories.

Frame of the add-on (layout.py): door plane y = 0 (outside y < 0), ground z = 0, car floor at
layout.floor_height.  Events (skeleton.EVENTS):

1 foot1_off     the first foot leaves the ground     5 hip2_cross   the other hip joint crosses
2 ankle1_cross  its ankle crosses the door plane     6 foot2_off    the second foot leaves the ground
3 foot1_land    it lands on the car floor            7 ankle2_cross its ankle crosses the door plane
4 hip1_cross    the first hip joint crosses          8 foot2_land   it lands on the car floor

How (meant for real captures, with noise, approach steps and shuffling feet):

- Positions are smoothed over `smooth` seconds; foot speed = the faster of ankle and toe.
- Each foot's *height* is the lower of its ankle and toe joints, each measured from its own
  flat-foot height (the 10th percentile of that joint's height over the frames the foot is
  outside); the support under the foot is the ground, or the car floor once ankle and toe are
  both past the sill (y >= sill_width).
- Contact (used to find the steps, not to time them) = near the support and slow, with
  hysteresis: a foot enters contact within `contact_height` and below `still_speed`, and leaves
  it above `lift_height` or `move_speed`; contacts shorter than `min_contact` and gaps shorter
  than `min_swing` are dropped.
- The *entry swing* of a foot is the swing during which its ankle enters the car for the last
  time (steps taken outside before, and a foot poked in and pulled back, are ignored).
  The foot has left the ground once it is more than `touch_height` (12 mm) above it; the lift is
  timed back where that final rise leaves the `noise_band` (4 mm).  It has landed once it is
  within `touch_height` of the level at which it then rests on the car floor (measured, and
  checked against layout.floor_height within `floor_tolerance`) and no faster than `land_speed`;
  the landing is timed where it is back within the noise band of that level (a foot that touches
  down while still sliding in has not landed yet).
- Crossing the door plane = the first frame at or past y = 0 on the joint's last entry from
  clearly outside (y < -`plane_margin`), so noise around the plane does not count twice.
- First foot = the foot whose entry swing starts first (tie: whose ankle crosses first); first
  hip = the hip joint that crosses first.

The thresholds are set from marker noise and skeleton differences (EventParams), independently of
the sample generator, whose ground truth is the foot volume touching its support; the agreement
with that truth, with noise, marker offsets, 30-240 Hz and another skeleton, is measured in
benchmarks/bench_events.py (results in benchmarks/results/events.md) and bounded in
tests/core/test_events.py.

Every event has a confidence in [0, 1]; `problems` lists missing events and implausible orders
(a foot that lands before it leaves, crosses before it leaves, ...) so that the motion can be
flagged and kept out of training.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..body.skeleton import EVENT_LABELS, EVENTS, Motion
from ..car.layout import Layout

DETECTOR_VERSION = 2


@dataclass(frozen=True)
class EventParams:
    """Thresholds (metres, seconds, metres per second), set from what real captures look like, not
    from the sample generator (whose ground truth is the foot volume touching its support, a
    definition this detector cannot use: it does not know the body's volumes or the marker set).

    * Noise: optical markers are reconstructed to about 1-2 mm, and the joint centres a solver or a
      BVH export derives from them wobble by a few millimetres more (skin motion, joint-centre fits);
      take sigma ~ 3 mm for a foot joint's height.  The moving average over `smooth` (50 ms: 3 frames
      at 60 Hz, 12 at 240 Hz) divides white noise by sqrt(frames) at least.
    * Markers and joints sit above the sole (ankle joint ~7 cm, a toe marker 1-3 cm), and every
      skeleton puts them differently: heights are measured from each joint's own flat-foot level
      (the 10th percentile of its height while outside), so no sole offset is assumed.
    * `noise_band` (4 mm): a height within it of the support is "down" as far as the data can tell
      (about 2 sigma of the smoothed height at 60 Hz); `touch_height` (12 mm, 4 sigma): a foot above
      it has certainly lifted (a shuffle or marker wobble does not reach it; a step over a 0.3-0.4 m
      sill rises far above it).  The lift is timed where the foot's final rise leaves the noise band,
      the landing where it comes back into it (so the threshold sets *whether*, not *when*).
    * `land_speed` (0.25 m/s): differentiating 3 mm of noise by central differences at 60 Hz gives
      ~0.13 m/s before smoothing; a foot that has landed is below twice that, while a foot still
      sliding in over the floor is faster.
    """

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
    touch_height: float = 0.012
    """A foot whose lowest joint is this high above its flat level has certainly lifted (m)."""
    noise_band: float = 0.004
    """Heights within this of the support are "down" as far as the data can tell (m)."""
    land_speed: float = 0.25
    """A foot has landed once it is down and no faster than this (m/s)."""
    plane_margin: float = 0.02
    """A joint counts as having crossed the door plane again only after being this far outside (m)."""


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


@dataclass
class _Foot:
    side: str
    contact: np.ndarray
    speed: np.ndarray
    height: np.ndarray
    """Lowest point of the foot above the ground, from the flat-foot joint heights (m)."""
    inboard: np.ndarray
    """Ankle and toe both past the sill (over the car floor)."""
    ankle_y: np.ndarray
    off: int | None = None
    cross: int | None = None
    land: int | None = None
    crossings: int = 0
    conf_off: float = 0.0
    conf_land: float = 0.0
    conf_cross: float = 0.0
    notes: list[str] = field(default_factory=list)


def _analyse_foot(motion: Motion, layout: Layout, side: str, p: EventParams) -> _Foot:
    fps = motion.fps
    width = max(1, int(round(p.smooth * fps)) | 1)
    ankle = _smooth(motion.joint(f"ankle_{side}"), width)
    toe = _smooth(motion.joint(f"toe_{side}"), width)
    speed = np.maximum(_speed(ankle, fps), _speed(toe, fps))
    outside = np.maximum(ankle[:, 1], toe[:, 1]) < 0.0
    base = outside if outside.sum() >= max(3, int(0.1 * fps)) else np.ones(len(ankle), bool)
    a0 = float(np.percentile(ankle[base, 2], 10))
    t0 = float(np.percentile(toe[base, 2], 10))
    height = np.minimum(ankle[:, 2] - a0, toe[:, 2] - t0)
    inboard = np.minimum(ankle[:, 1], toe[:, 1]) >= layout.sill_width
    support = np.where(inboard, layout.floor_height, 0.0)
    low = height - support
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
    return _Foot(side, contact, speed, height, inboard, ankle[:, 1])


def _plane_crossing(y: np.ndarray, margin: float) -> tuple[int | None, int]:
    """First frame at or past y = 0 on the last entry from clearly outside (y < -margin), and the
    number of entries; None if the joint never gets past the plane after being outside."""
    inside = y >= 0.0
    ups = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
    if inside[0]:
        ups = np.concatenate([[0], ups])
    if not len(ups):
        return None, 0
    clearly_out = np.flatnonzero(y < -margin)
    entries = ups if not len(clearly_out) else ups[np.searchsorted(ups, clearly_out[0]):]
    # an entry counts when the joint was clearly outside since the previous one
    counted = []
    for u in entries:
        prev = counted[-1] if counted else -1
        if np.any(y[prev + 1:u] < -margin):
            counted.append(int(u))
    if not counted:
        return int(ups[-1]), 1
    return counted[-1], len(counted)


def _entry_swing(foot: _Foot, fps: float, p: EventParams, layout: Layout) -> None:
    cross, n_cross = _plane_crossing(foot.ankle_y, p.plane_margin)
    foot.cross, foot.crossings = cross, n_cross
    if cross is None:
        foot.notes.append("its ankle never crosses the door plane")
        return
    foot.conf_cross = _crossing_confidence(cross, n_cross)
    h = foot.height
    n = len(h)
    before = np.flatnonzero(foot.contact[:cross + 1] & ~foot.inboard[:cross + 1])
    after = np.flatnonzero(foot.contact[cross:] & foot.inboard[cross:]) + cross
    if len(before):
        last_on = int(before[-1])
        if last_on >= cross:  # the ankle crosses while the foot is down (shuffling over the plane)
            foot.notes.append("the foot is on the ground as its ankle crosses the door plane")
        stance_start = _run_start(foot.contact, last_on)
        # the lift: first frame of the final rise above `touch` that ends the stance
        k = last_on + 1
        if k < n and h[k] > p.touch_height:
            while k - 1 > stance_start and h[k - 1] > p.touch_height:
                k -= 1
        else:
            while k < min(cross, n - 1) and h[k] <= p.touch_height:
                k += 1
        # back to where the final rise leaves the noise band (the lift itself, not the threshold)
        while k - 1 > stance_start and h[k - 1] > p.noise_band and h[k - 1] < h[k]:
            k -= 1
        foot.off = int(min(k, n - 1))
        # confidence: how long the foot stood (within touch height) before it lifted
        j = foot.off - 1
        while j >= 0 and h[j] <= p.touch_height:
            j -= 1
        stance = foot.off - 1 - j
        foot.conf_off = float(min(1.0, stance / (0.15 * fps)) * (1.0 if foot.off <= cross else 0.3))
    else:
        foot.notes.append("the foot is never on the ground before it crosses the door plane")
    if len(after):
        first_on = int(after[0])
        rest_end = _run_end(foot.contact, first_on)
        level = float(np.median(h[first_on:max(first_on + 1, min(rest_end, first_on + int(0.2 * fps)))]))
        dz = level - layout.floor_height
        if abs(dz) > p.floor_tolerance:
            foot.notes.append(f"it comes to rest {dz:+.2f} m from the car floor height "
                              f"({layout.floor_height:.2f} m)")
            level = layout.floor_height
        k = first_on
        lo = cross if foot.off is None else max(cross, foot.off)
        while (k - 1 > lo and foot.inboard[k - 1] and h[k - 1] - level <= p.touch_height
               and foot.speed[k - 1] <= p.land_speed):
            k -= 1
        # forward to where it is back in the noise band (the touch-down, not the approach)
        while k < min(rest_end, n - 1) and h[k] - level > p.noise_band:
            k += 1
        foot.land = int(k)
        rest = rest_end - first_on
        foot.conf_land = float(min(1.0, rest / (0.2 * fps)) * max(0.0, 1.0 - abs(dz) / p.floor_tolerance))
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
        hips[s] = _plane_crossing(motion.joint(f"hip_{s}")[:, 1], p.plane_margin)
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
