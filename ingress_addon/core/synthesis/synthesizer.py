"""Synthesis: a constrained ingress motion for a map point (docs/method.md §6), numpy/scipy only.

Flow for blend weights s over the training motions ("exemplars") and a target person (a
core.body.manikin.Manikin) in a layout::

    synth = Synthesizer(exemplars, target, layout)      # prepared once per target and layout
    result = synth.synthesize(weights)                   # the fast part (benchmarks/results/synthesis.md)
    result = synthesize_at(model, point, target)         # weights from the motion map at a point

Steps (each exemplar is first *retargeted* to the target: pelvis height mapped affinely from the
exemplar's standing / seated hip heights to the target's, pelvis moved with the seat when seat
positions differ, mirrored when the door is on the other side, then every link re-chained to the
target's length and rigid pelvis / chest shapes; see constraints.py):

1. Keyframe times t(r, k) = sum_i s_i t_ik of the normalised event times, duration blended too.
2. Order rule: only exemplars whose events come in the order of t(r, k) take part, their weights
   renormalised; when none qualifies (or their weights sum to nothing), the exemplars with the
   fewest pairwise order inversions take part and the result says so in ``warnings``.  The times
   are then blended again from the taking part, kept in order, and rounded to frames.
3. Every taking-part exemplar is time-normalised segment by segment (its events onto the
   synthesised keyframe frames, piecewise linearly) and the normalised motions are blended with
   the weights: joint positions and the contact flags (feet on their support, pelvis seated).
4. Keyframe poses (the blend at the keyframe frames, plus the first and last frame) are
   projected onto contacts and link lengths (not the mock-up: step 6 keeps them clear).
5. Between keyframes the blend is deformed to meet the projected keyframe poses at both ends,
   with its start velocity continuing the previous segment (a cubic Hermite displacement per
   segment).  Deforming each exemplar's segment and then blending gives the same result because
   the deformation is linear in the segment and the weights sum to 1; doing it once on the blend
   keeps the blend and deformation cheap (the collision passes of step 7 dominate).
6. Adaptation the way people adapt (issue 25, ``Synthesizer._keep_margins``): every exemplar's own
   clearance to the obstacles of its own car (head, upper trunk, each thigh/shank, each foot;
   capped at constraints.KEEP_CAP) is blended like its joints; where the motion comes closer than
   that, the posture changes by the missing margin along the direction away from the obstacle -
   the head by neck flexion first, then trunk flexion, then a lower pelvis (Causse et al. 2012);
   the upper trunk by a lean; a knee or a free foot lifted over the sill - spread over the
   neighbouring frames (running maximum, at most KEEP_SPEED, Gaussian of KEEP_SIGMA).
7. The whole motion is projected (contacts per frame, lengths, collisions), the projection's
   correction is spread over the neighbouring frames the same way and the motion projected again
   (the exact projection is the last guard); a foot's jump where its hold ends is eased out.
8. Feasibility: a volume still more than INFEASIBLE_DEPTH in the mock-up makes the result
   ``feasible = False`` with the reason (the head under the roof with the pelvis on the seat, a
   foot over the sill, or where the body is stuck), also as a warning.

A right-hand door is synthesised as the mirror image of the same request for the car with the
door on the left (target, layout and exemplars mirrored in; the result mirrored out), so the two
are exact mirror images (x negated, left and right joints swapped).
"""

from __future__ import annotations

import base64
import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..body.anthropometry import RATIOS
from ..body.manikin import Manikin, ManikinError, link_lengths_of
from ..body.skeleton import EVENTS, JOINTS, Motion
from ..car import layout as core_layout
from ..car.layout import Layout
from ..car.mockup import build_parts
from .constraints import KEEP_CAP, KEEP_GROUPS, MARGIN, Contacts, Projector

CONTACT_TOL = 0.003
"""A sole point (ball or ankle) within this of its standing height above the support is on it."""
SEAT_TOL = 0.01
"""The mid-hip within this of its seated height above the cushion, over the cushion, is seated."""
MIN_DURATION = 0.5
FAR_CERTAINTY = 0.5
"""Below this certainty (1 - variance / prior variance) the point is far from the data."""
MODEL_EXEMPLARS_KEY = "exemplars"
EXEMPLAR_VERSION = 1

_I = {j: i for i, j in enumerate(JOINTS)}
_NPOS = len(JOINTS) * 3
_FLAGS = ("toe_l", "flat_l", "toe_r", "flat_r", "seated", "lift_l", "lift_r")
_MIRROR = [_I[j.replace("_l", "_R").replace("_r", "_l").replace("_R", "_r")] if j[-2:] in ("_l", "_r")
           else _I[j] for j in JOINTS]
_FLAG_MIRROR = [2, 3, 0, 1, 4, 6, 5]
"""Contact channels of the mirror image: the left foot's become the right foot's."""
_KEEP = tuple(KEEP_GROUPS)
_KEEP_MIRROR = [_KEEP.index(g.replace("_l", "_R").replace("_r", "_l").replace("_R", "_r")) for g in _KEEP]

KEEP_TOL = 0.0005
"""A blend closer to an obstacle than its exemplars were by less than this (m) is left alone (so a
training motion at its own weight, in its own car, comes back unchanged)."""
KEEP_SIGMA = 0.1
"""Seconds: the posture adaptation and the projector's correction are spread over the frames around
where they are needed with a Gaussian of this width (after a running maximum over 2 sigma, so the
peak is kept): a person ducks over a few tenths of a second, not in one frame."""
KEEP_SPEED = 0.15
"""m/s: the adaptation (and the spread correction) grows and fades at most this fast, so a large
missing margin starts to be made up earlier (a person sees the rail coming and ducks in time)."""
KEEP_PASSES = 2
"""Adaptation passes (each measures the clearance the previous one reached after the lengths pass)."""
NECK_DROP = 0.03
"""Metres of head movement taken by neck and head flexion alone before the trunk joins in (Causse
et al. 2012: under a lower roof people bend the neck first, then the trunk, then lower the pelvis)."""
NECK_SHARE = 0.6
"""Until NECK_DROP is reached, this share of the head's move is the neck's, the rest the trunk's
(all of it in the neck would bend it faster than people do)."""
TRUNK_DROP = 0.20
"""Metres of head movement taken by trunk flexion (about the pelvis) before the pelvis is lowered."""
INFEASIBLE_DEPTH = 0.005
"""A synthesised motion still this deep (m) in the mock-up after the projection is infeasible: the
body cannot pass or sit in that layout (the checks' penetration bound, core.review.checks)."""
ROOF_PARTS = ("roof", "roof_side", "roof_rail")
RELEASE_MAX = 0.1
"""Seconds: a motion whose planted feet the projector had to lift (its last resort) on more frames
than this before the second foot lands is infeasible (the body cannot get past with the feet where
the exemplars put them; afterwards a foot lifted off the floor is one the person would put elsewhere)."""
FOLD_RATIO = 0.6
"""A motion whose pelvis-to-neck distance falls below this share of the standing one is infeasible
(the projector folded the spine to keep the body out; the 80 sample clips' lowest is 0.67)."""
SPREAD_TOL = 1e-4
"""Frames whose spread correction is below this (m) keep the first projection's result."""
EASE_TOL = 0.005
"""A foot's frame-to-frame velocity jump (m) at a hold's end below this is a foot lifting off (no ease)."""
EASE_FEET = 0.25
"""Seconds over which a foot's jump away from its held place is eased out after the projection."""
ESTIMATE_PASSES = 3
"""Collision passes of the first projection, whose correction is only spread in time (the exact
projection that follows has the full budget), and of the one after easing the feet (small moves)."""


def mirror_positions(p: np.ndarray) -> np.ndarray:
    """(..., joints, 3) the mirror image in the door's plane of symmetry: x negated, left and right
    joints swapped (a right-hand door's motion is the mirror of a left-hand door's)."""
    out = np.array(p, dtype=float)[..., _MIRROR, :]
    out[..., 0] *= -1.0
    return out


def mirror_layout(layout: Layout) -> Layout:
    """The same car with the door on the other side (the mock-up is mirrored in x)."""
    return replace(layout, door_side="left" if layout.door_side == "right" else "right")


def mirror_manikin(target: Manikin) -> Manikin:
    """The target's mirror image (its left and right links swapped)."""
    return Manikin(mirror_positions(target.rest), target.stature, target.sex, target.percentile, target.name)


def mirror_contacts(c: Contacts) -> Contacts:
    toe, ank = c.toe[:, ::-1].copy(), c.ankle[:, ::-1].copy()
    toe[..., 0] *= -1.0
    ank[..., 0] *= -1.0
    return Contacts(toe, ank, c.pelvis_z.copy())


class SynthesisError(ValueError):
    """Synthesis cannot run (no exemplars, broken model file, bad weights); the message says why."""


# --------------------------------------------------------------------------------------------
# exemplars and results
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class Exemplar:
    """One training motion as synthesis uses it: canonical joint positions and its 8 event frames."""

    motion_id: str
    label: str
    subject: str
    positions: np.ndarray
    """(F, len(JOINTS), 3) metres, Z up, the add-on frame, skeleton.JOINTS order."""
    fps: float
    events: dict[str, int]
    layout: Layout
    stature: float | None = None
    """Standing height (m); estimated from the legs when None."""

    def __post_init__(self) -> None:
        p = np.asarray(self.positions, dtype=float)
        name = self.motion_id or "exemplar"
        if p.ndim != 3 or p.shape[1:] != (len(JOINTS), 3):
            raise SynthesisError(f"{name}: positions must be (frames, {len(JOINTS)}, 3), got {p.shape}")
        if p.shape[0] < 3:
            raise SynthesisError(f"{name}: a motion needs at least 3 frames, got {p.shape[0]}")
        if not np.all(np.isfinite(p)):
            raise SynthesisError(f"{name}: positions contain NaN or infinite values")
        if not (isinstance(self.fps, (int, float)) and math.isfinite(self.fps) and self.fps > 0):
            raise SynthesisError(f"{name}: frame rate must be a positive number, got {self.fps!r}")
        missing = [e for e in EVENTS if self.events.get(e) is None]
        if missing:
            raise SynthesisError(f"{name}: missing event(s) {', '.join(missing)}")
        ev = {e: int(round(float(self.events[e]))) for e in EVENTS}
        bad = [e for e, f in ev.items() if not 0 <= f < p.shape[0]]
        if bad:
            raise SynthesisError(f"{name}: event(s) {', '.join(bad)} outside the motion's "
                                 f"{p.shape[0]} frames")
        self.positions = p
        self.events = ev
        self.fps = float(self.fps)
        if self.stature is None:
            self.stature = Manikin.from_rest(p[0], name).stature

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def link_lengths(self) -> np.ndarray:
        """(links,) median link lengths over the motion."""
        return link_lengths_of(self.positions)

    def manikin(self) -> Manikin:
        """The exemplar's own person as a target (same rig): lengths and rigid shapes of frame 0."""
        return Manikin.from_rest(self.positions[0], f"{self.motion_id} subject", self.stature)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able record; positions as little-endian float32, base64 (0.5 um at 5 m)."""
        data = np.ascontiguousarray(self.positions, dtype="<f4").tobytes()
        return {"id": self.motion_id, "label": self.label, "subject": self.subject, "fps": self.fps,
                "events": dict(self.events), "layout": self.layout.to_dict(), "stature": self.stature,
                "frames": self.frames, "joints": list(JOINTS),
                "positions_f32": base64.b64encode(data).decode("ascii")}

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "model") -> Exemplar:
        try:
            if list(d["joints"]) != list(JOINTS):
                raise SynthesisError(f"{source}: exemplar {d.get('id')!r} has other joints than this add-on")
            raw = base64.b64decode(d["positions_f32"].encode("ascii"), validate=True)
            pos = np.frombuffer(raw, dtype="<f4").astype(float).reshape(int(d["frames"]), len(JOINTS), 3)
            lay = core_layout.from_dict(dict(d["layout"]), source=f"{source}: exemplar {d.get('id')!r}")
            return cls(str(d["id"]), str(d.get("label", "")), str(d.get("subject", "")), pos,
                       float(d["fps"]), {str(k): int(v) for k, v in dict(d["events"]).items()}, lay,
                       float(d["stature"]) if d.get("stature") is not None else None)
        except SynthesisError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise SynthesisError(f"{source}: a broken exemplar record "
                                 f"({type(exc).__name__}: {exc})") from None


def exemplar_from_motion(motion: Motion, events: dict[str, Any], layout: Layout, *, motion_id: str = "",
                         label: str = "", subject: str = "", stature: float | None = None) -> Exemplar:
    """An Exemplar from a core Motion (any joint order; every canonical joint must be present)."""
    name = motion_id or motion.name
    missing = [j for j in JOINTS if j not in motion.joints]
    if missing:
        raise SynthesisError(f"{name}: synthesis needs every canonical joint; missing {', '.join(missing)}")
    pos = motion.positions[:, [motion.joints.index(j) for j in JOINTS]]
    return Exemplar(name, label, subject, pos, motion.fps, dict(events), layout, stature)


@dataclass
class SynthesisResult:
    """A synthesised motion, its event frames (0-based), the weights used and what to tell the user."""

    motion: Motion
    event_frames: dict[str, int]
    weights: np.ndarray
    """(N,) weights after the order rule (0 for exemplars that did not take part)."""
    taking_part: list[str]
    warnings: list[str] = field(default_factory=list)
    variance: float | None = None
    """The map's predictive variance at the point (synthesize_at), None for given weights."""
    contacts: Contacts | None = None
    feasible: bool = True
    """False when the body cannot pass or sit in the layout: after the projection a volume is still
    more than INFEASIBLE_DEPTH in the mock-up (``infeasible_reason`` says where)."""
    infeasible_reason: str = ""


# --------------------------------------------------------------------------------------------
# preparation (once per target and layout)
# --------------------------------------------------------------------------------------------


def _seat_box(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    part = next(p for p in build_parts(layout) if p.name == "seat_cushion")
    return part.lower, part.upper


def own_projector(ex: Exemplar) -> Projector:
    """A projector of the exemplar's own person in its own car (its contacts and margins are read there)."""
    return Projector(ex.manikin(), ex.layout)


def own_margins(ex: Exemplar, projector: Projector | None = None) -> np.ndarray:
    """(F, KEEP_GROUPS) the clearance each kept body part had to the obstacles of its own car (m,
    capped at KEEP_CAP): the margin that person kept at each moment."""
    proj = projector if projector is not None else own_projector(ex)
    return proj.group_clearance(ex.positions)[0]


def contact_flags(ex: Exemplar, projector: Projector | None = None) -> np.ndarray:
    """(F, 7) contact channels of an exemplar in its own car: 0/1 flags ball / heel (flat) of each
    foot on its support and pelvis seated, then the height (m) of each held ball above its contact
    height (0 to CONTACT_TOL; a foot touching down or lifting off is held where it is, not snapped)."""
    own = ex.manikin()
    same = projector is not None and projector.env.layout == ex.layout
    proj = projector if same else Projector(own, ex.layout)
    p = ex.positions
    out = np.zeros((ex.frames, len(_FLAGS)))
    for k, s in enumerate(("l", "r")):
        toe, ank = p[:, _I[f"toe_{s}"]], p[:, _I[f"ankle_{s}"]]
        on = toe[:, 2] - proj.env.support(toe) - own.toe_height < CONTACT_TOL
        flat = on & (ank[:, 2] - proj.env.support(ank) - own.ankle_height < CONTACT_TOL)
        out[:, 2 * k] = on
        out[:, 2 * k + 1] = flat
        out[:, 5 + k] = np.where(on, np.clip(toe[:, 2] - proj.env.support(toe) - own.toe_height, 0.0,
                                             CONTACT_TOL), 0.0)
    lo, hi = _seat_box(ex.layout)
    pel = p[:, _I["pelvis"]]
    over = (pel[:, 0] >= lo[0]) & (pel[:, 0] <= hi[0]) & (pel[:, 1] >= lo[1]) & (pel[:, 1] <= hi[1])
    out[:, 4] = over & (np.abs(pel[:, 2] - hi[2] - own.seated_hip_height) < SEAT_TOL)
    return out


def retarget(ex: Exemplar, target: Manikin, layout: Layout, projector: Projector) -> np.ndarray:
    """(F, joints, 3) the exemplar on the target in the target's layout (module docstring)."""
    p = ex.positions.copy()
    if ex.layout.forward != layout.forward:
        p = p[:, _MIRROR]
        p[..., 0] *= -1.0
    src = ex.manikin()
    src_seat = ex.layout.seat_height + src.seated_hip_height
    tgt_seat = layout.seat_height + target.seated_hip_height
    src_stand, tgt_stand = src.standing_hip_height, target.standing_hip_height
    pel = p[:, _I["pelvis"]].copy()
    if abs(src_stand - src_seat) > 1e-6:
        w = (pel[:, 2] - src_seat) / (src_stand - src_seat)
        new_z = tgt_seat + w * (tgt_stand - tgt_seat)
    else:
        w = np.ones(len(pel))
        new_z = pel[:, 2]
    sign = -1.0 if ex.layout.forward != layout.forward else 1.0
    seat_shift = np.array(layout.seat_centre[:2]) - np.array((sign * ex.layout.seat_centre[0],
                                                              ex.layout.seat_centre[1]))
    shift = np.zeros_like(pel)
    shift[:, :2] = (1.0 - np.clip(w, 0.0, 1.0))[:, None] * seat_shift
    shift[:, 2] = new_z - pel[:, 2]
    p += shift[:, None, :]  # the whole body moves with the pelvis; the lengths pass re-chains it
    return projector.lengths_pass(p, None)


PRUNE = 0.002
"""Weights below this fraction of the total |weight| are dropped (the rest renormalised): the
GPLVM's smoothing weights are dense, but most exemplars contribute nothing visible."""


def prune(s: np.ndarray) -> np.ndarray:
    """Weights with the negligible ones set to 0, renormalised to sum 1."""
    keep = np.abs(s) >= PRUNE * np.abs(s).sum()
    if not keep.any() or abs(float(s[keep].sum())) < 1e-9:
        return s
    out = np.where(keep, s, 0.0)
    return out / out.sum()


HOLD_RAMP = 0.15
"""Seconds over which a foot eases into (and out of) its held place: a blend of feet landing at
slightly different times reaches the floor smoothly instead of being snapped onto it in one frame."""


def _ease_into_holds(b: np.ndarray, held: np.ndarray, joints: list[int], targets: np.ndarray,
                     ramp: int) -> None:
    """Before and after each held run, move the joints (in place) by the run's end correction,
    fading linearly to nothing over ramp frames."""
    idx = np.flatnonzero(held)
    if idx.size == 0 or ramp < 1:
        return
    corr = np.zeros((b.shape[0], len(joints), 3))
    corr[held] = targets - b[held][:, joints]
    out = np.zeros_like(corr)
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
        for edge, step in ((run[0], -1), (run[-1], 1)):
            for d in range(1, ramp + 1):
                f = edge + step * d
                if f < 0 or f >= b.shape[0] or held[f]:
                    break
                out[f] += corr[edge] * (1.0 - d / (ramp + 1))
    b[:, joints] += out


def _ease_jumps(p: np.ndarray, held: np.ndarray, joints: list[int], ramp: int) -> np.ndarray:
    """At each end of each held run where the joints leave (or reach) their held place with a
    velocity jump of EASE_TOL or more, they are blended from the held place into their free path
    over ramp frames (weight of the held place 1 - smoothstep), in place: the foot sets off with no
    velocity and catches up with its path.  Returns (F,) the frames moved."""
    idx = np.flatnonzero(held)
    n = p.shape[0]
    moved = np.zeros(n, bool)
    if idx.size == 0 or ramp < 1:
        return moved
    x = np.arange(1, ramp + 1) / (ramp + 1)
    stay = 1.0 - x * x * (3.0 - 2.0 * x)
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
        for edge, step in ((run[-1], 1), (run[0], -1)):
            nxt, prev = edge + step, edge - step
            if not 0 <= nxt < n or held[nxt]:
                continue
            before = p[edge, joints] - p[prev, joints] if 0 <= prev < n else 0.0
            jump = (p[nxt, joints] - p[edge, joints]) - before
            if np.abs(jump).max() < EASE_TOL:
                continue
            frames = edge + step * np.arange(1, ramp + 1)
            ok = (frames >= 0) & (frames < n)
            frames, w = frames[ok], stay[ok]
            stop = np.flatnonzero(held[frames])
            if stop.size:  # never into the next hold
                frames, w = frames[:stop[0]], w[:stop[0]]
            anchor = p[edge, joints]
            p[frames[:, None], joints] += w[:, None, None] * (anchor[None] - p[frames[:, None], joints])
            moved[frames] = True
    return moved


SLIDE_RADIUS = 0.004
"""A held ball of the foot stays within this of its mean place over the held run (so it slides at
most twice this, inside the 10 mm bound; a blend of planted feet that drift apart would slide)."""


def _hold_runs(points: np.ndarray, held: np.ndarray) -> np.ndarray:
    """(F, 3) copy of points whose horizontal place, over each run of held frames, is kept within
    SLIDE_RADIUS of the run's mean place."""
    out = points.copy()
    idx = np.flatnonzero(held)
    if idx.size == 0:
        return out
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
        xy = points[run, :2]
        mean = xy.mean(axis=0)
        d = xy - mean
        n = np.linalg.norm(d, axis=1, keepdims=True)
        out[run, :2] = mean + d * np.minimum(1.0, SLIDE_RADIUS / np.maximum(n, 1e-12))
    return out


def _joint_weights(weights: dict[str, float]) -> np.ndarray:
    out = np.zeros(len(JOINTS))
    for j, w in weights.items():
        out[_I[j]] = w
    return out


_ARMS = ("shoulder", "elbow", "wrist")
_W_NECK = _joint_weights({"head": 1.0, "head_top": 1.0})[None, :, None]
_W_TRUNK = _joint_weights({"head": 1.0, "head_top": 1.0, "neck": 0.85, "chest": 0.6, "spine": 0.3,
                           **{f"{a}_{s}": 0.7 for a in _ARMS for s in "lr"}})[None, :, None]
_W_BODY = _joint_weights({j: 1.0 for j in JOINTS if j.split("_")[0] not in ("knee", "ankle", "toe")}
                         )[None, :, None]
_W_LEAN = _joint_weights({"head": 1.0, "head_top": 1.0, "neck": 1.0, "chest": 1.0, "spine": 0.5,
                          **{f"{a}_{s}": 1.0 for a in _ARMS for s in "lr"}})
_W_FOOT = {s: _joint_weights({f"toe_{s}": 1.0, f"ankle_{s}": 1.0, f"knee_{s}": 0.5}) for s in "lr"}
_W_KNEE = {s: _joint_weights({f"knee_{s}": 1.5, f"ankle_{s}": 0.5, f"toe_{s}": 0.5}) for s in "lr"}
"""How much of a kept part's move each joint takes (the rest of the posture is kept by the
lengths pass, so a head moved more than the chest is a flexed neck, etc.)."""


_LEG = {s: [_I[f"{j}_{s}"] for j in ("knee", "ankle", "toe")] for s in "lr"}


def _distance_to(mask: np.ndarray) -> np.ndarray:
    """(F,) frames from each frame to the nearest frame where mask is set (mask must be set somewhere)."""
    idx = np.flatnonzero(mask)
    frames = np.arange(mask.size)
    k = np.clip(np.searchsorted(idx, frames), 1, idx.size - 1) if idx.size > 1 else np.zeros(mask.size, int)
    near = np.abs(frames - idx[k])
    if idx.size > 1:
        near = np.minimum(near, np.abs(frames - idx[k - 1]))
    return near.astype(float)


def _gauss_kernel(sigma: float) -> np.ndarray:
    r = max(1, int(math.ceil(3.0 * sigma)))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    return k / k.sum()


def _smooth(v: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 (edges padded with their value); sigma in frames."""
    if sigma < 0.5 or v.shape[0] < 2:
        return v
    k = _gauss_kernel(sigma)
    r = k.size // 2
    pad = np.concatenate([np.repeat(v[:1], r, axis=0), v, np.repeat(v[-1:], r, axis=0)])
    win = np.lib.stride_tricks.sliding_window_view(pad, k.size, axis=0)
    return win @ k


def _cone(v: np.ndarray, step: float) -> np.ndarray:
    """The smallest function >= v (F, n), v >= 0, that changes by at most ``step`` per frame."""
    k = step * np.arange(v.shape[0], dtype=float)[:, None]
    fwd = np.maximum.accumulate(v + k, axis=0) - k
    back = (np.maximum.accumulate((v + k[::-1])[::-1], axis=0))[::-1] - k[::-1]
    return np.maximum(fwd, back)


def _envelope(v: np.ndarray, sigma: float, step: float = np.inf) -> np.ndarray:
    """v (F, ...) spread over its neighbouring frames without losing its peaks: the running maximum
    of the positive parts and minimum of the negative ones over 2 sigma either side, rising and
    falling by at most ``step`` a frame, then a Gaussian of sigma.  Zero far from where v is non-zero."""
    if sigma < 0.5 or v.shape[0] < 2:
        return v
    flat = v.reshape(v.shape[0], -1)
    cols = np.flatnonzero(np.any(flat != 0.0, axis=0))
    if cols.size < flat.shape[1]:  # only the channels that move
        out = np.zeros_like(flat)
        if cols.size:
            out[:, cols] = _envelope(flat[:, cols], sigma, step)
        return out.reshape(v.shape)
    r = max(1, int(math.ceil(2.0 * sigma)))
    pos, neg = np.maximum(flat, 0.0), -np.minimum(flat, 0.0)
    zeros = np.zeros((r, flat.shape[1]))
    hi = np.lib.stride_tricks.sliding_window_view(np.concatenate([zeros, pos, zeros]), 2 * r + 1, axis=0)
    lo = np.lib.stride_tricks.sliding_window_view(np.concatenate([zeros, neg, zeros]), 2 * r + 1, axis=0)
    hi, lo = hi.max(axis=-1), lo.max(axis=-1)
    if np.isfinite(step):
        hi, lo = _cone(hi, step), _cone(lo, step)
    return _smooth(hi - lo, sigma).reshape(v.shape)


class Synthesizer:
    """Exemplars prepared for one target and layout; ``synthesize(weights)`` is the fast part."""

    def __init__(self, exemplars: list[Exemplar], target: Manikin, layout: Layout,
                 fps: float | None = None, collide: bool = True) -> None:
        if not exemplars:
            raise SynthesisError("no exemplar motions to synthesise from")
        if not isinstance(target, Manikin):
            raise ManikinError(f"the target must be a Manikin, got {type(target).__name__}")
        self.exemplars = list(exemplars)
        self.target = target
        self.layout = core_layout.validate(layout)
        self.mirrored = self.layout.door_side == "right"
        """A right-hand door is synthesised as the mirror image of the same car with a left-hand door
        (request mirrored in, result mirrored out), so the two are exact mirror images."""
        self.frame_layout = mirror_layout(self.layout) if self.mirrored else self.layout
        self.frame_target = mirror_manikin(target) if self.mirrored else target
        self.fps = float(fps) if fps else float(np.median([e.fps for e in exemplars]))
        self.projector = Projector(self.frame_target, self.frame_layout)
        """The projector of the (left-door) frame synthesis works in."""
        self.ramp = int(round(HOLD_RAMP * self.fps))
        self.collide = collide
        """False: lengths and contacts only (what a training motion must reproduce exactly)."""
        n = len(exemplars)
        fmax = max(e.frames for e in exemplars)
        data = np.empty((n, fmax, _NPOS + len(_FLAGS) + len(_KEEP)))
        vel = np.empty((n, len(EVENTS), _NPOS))
        for i, ex in enumerate(exemplars):
            pos = retarget(ex, self.frame_target, self.frame_layout, self.projector).reshape(ex.frames, _NPOS)
            own = own_projector(ex)
            flags, margins = contact_flags(ex, own), own_margins(ex, own)
            if ex.layout.forward != self.frame_layout.forward:  # mirrored in: left is right
                flags, margins = flags[:, _FLAG_MIRROR], margins[:, _KEEP_MIRROR]
            block = np.concatenate([pos, flags, margins], axis=1)
            data[i, :ex.frames] = block
            data[i, ex.frames:] = block[-1]
            ev = np.array([ex.events[k] for k in EVENTS])
            lo, hi = np.maximum(ev - 1, 0), np.minimum(ev + 1, ex.frames - 1)
            vel[i] = (pos[hi] - pos[lo]) / np.maximum(hi - lo, 1)[:, None]
        self.data = data
        """(N, fmax, joints * 3 + flags) retargeted exemplars, padded with their last frame."""
        self.event_velocity = vel
        """(N, 8, joints * 3) per-frame velocity of each retargeted exemplar at its events."""
        self.fmax = fmax
        self.last = np.array([e.frames - 1 for e in exemplars], dtype=float)
        self.event_frames = np.array([[e.events[k] for k in EVENTS] for e in exemplars], dtype=float)
        self.times = self.event_frames / self.last[:, None]
        self.durations = np.array([(e.frames - 1) / e.fps for e in exemplars])
        self.ids = [e.motion_id for e in exemplars]
        self.seat_floor = self.frame_layout.seat_height + RATIOS["r_pelvis"] * target.stature + MARGIN
        self.sigma = KEEP_SIGMA * self.fps
        """Frames: the width of the time smoothing of the adaptation and of the projector's correction."""
        """A held seated pelvis is never lower than its buttocks volume resting on the cushion."""

    # ------------------------------------------------------------------ order rule
    def order_weights(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(weights after the order rule, event order, warnings)."""
        warnings: list[str] = []
        t = s @ self.times
        order = np.argsort(t, kind="stable")
        ts = self.times[:, order]
        inv = np.sum(np.triu(ts[:, :, None] > ts[:, None, :] + 1e-12, 1), axis=(1, 2))
        q = inv == 0
        total = float(s[q].sum())
        if q.any() and total > 1e-6:
            s2 = np.where(q, s, 0.0) / total
            if not q.all():
                pass
        else:
            best = int(inv.min())
            q = inv == best
            pos = np.where(q, np.maximum(s, 0.0), 0.0)
            s2 = pos / pos.sum() if pos.sum() > 1e-12 else q / q.sum()
            names = [EVENTS[k] for k in order]
            warnings.append(f"no training motion has the synthesised event order ({' < '.join(names)}); "
                            f"used the {int(q.sum())} motion(s) closest to it ({best} event pair(s) "
                            "swapped), positive weights only")
            t2 = s2 @ self.times
            order = np.argsort(t2, kind="stable")
        return s2, order, warnings

    # ------------------------------------------------------------------ synthesis
    def synthesize(self, weights: Any, name: str = "synthesis") -> SynthesisResult:
        s = np.asarray(weights, dtype=float).ravel()
        if s.shape != (len(self.exemplars),):
            raise SynthesisError(f"need {len(self.exemplars)} weights (one per exemplar), got {s.size}")
        if not np.all(np.isfinite(s)):
            raise SynthesisError("weights contain NaN or infinite values")
        if abs(float(s.sum())) < 1e-9:
            raise SynthesisError("weights sum to zero")
        s = s / s.sum()
        s2, order, warnings = self.order_weights(s)
        s2 = prune(s2)
        part = np.flatnonzero(s2 != 0.0)
        w = s2[part]
        t = np.maximum.accumulate((w @ self.times[part])[order])
        duration = max(float(w @ self.durations[part]), MIN_DURATION)
        n = int(round(duration * self.fps)) + 1
        kf = np.clip(np.rint(t * (n - 1)), 1, n - 2).astype(int)
        kf = np.maximum.accumulate(kf)
        knots = np.concatenate([[0], kf, [n - 1]]).astype(float)

        # 3. time-normalised blend: each exemplar's events onto the keyframes, piecewise linearly
        ex_knots = np.concatenate([np.zeros((part.size, 1)), self.event_frames[part][:, order],
                                   self.last[part, None]], axis=1)
        frames = np.arange(n, dtype=float)
        seg = np.clip(np.searchsorted(knots, frames, side="right") - 1, 0, len(knots) - 2)
        span = np.maximum(knots[seg + 1] - knots[seg], 1.0)
        frac = (frames - knots[seg]) / span
        u = ex_knots[:, seg] + frac * (ex_knots[:, seg + 1] - ex_knots[:, seg])
        f0 = np.minimum(np.floor(u), self.last[part, None] - 1).astype(int)
        fr = u - f0
        rows = part[:, None]
        blend = (np.einsum("pn,pnd->nd", w[:, None] * (1.0 - fr), self.data[rows, f0])
                 + np.einsum("pn,pnd->nd", w[:, None] * fr, self.data[rows, f0 + 1]))
        b = blend[:, :_NPOS].reshape(n, len(JOINTS), 3)
        nflag = _NPOS + len(_FLAGS)
        contacts = self._contacts(b, blend[:, _NPOS:nflag])
        margins = np.clip(blend[:, nflag:], 0.0, KEEP_CAP)  # the exemplars' margins, blended

        # 4. keyframe poses: kept clear by the posture adaptation of step 6 (a keyframe projected
        #    onto the obstacle's surface here would pull its neighbours onto it too)
        keys, first = np.unique(knots.astype(int), return_index=True)
        h = self.projector.project(b[keys], contacts.take(keys), False)
        # 5. deform the blend between keyframes, cancelling the velocity jumps of the time warp
        jump = self._warp_jumps(part, w, order, knots, ex_knots)[first]
        p = b + self._displacement(keys, h - b[keys], jump, n)
        # 6. adapt the posture where the blend comes closer to an obstacle than its exemplars did,
        # 7. project every frame, spread the projector's correction over the neighbouring frames and
        #    project again (the exact projection is the last guard)
        wanted = contacts.held()
        if self.collide:
            p = self._keep_margins(p, contacts, margins)
            p, contacts = self._project_smoothly(p, contacts)
        else:
            p, contacts = self.projector.project_contacts(p, contacts, False)
        landed = int(max(kf[list(order).index(EVENTS.index(e))] for e in ("foot1_land", "foot2_land")))
        feasible, reason = self._feasibility(p, contacts, wanted, landed) if self.collide else (True, "")
        if self.mirrored:
            p, contacts = mirror_positions(p), mirror_contacts(contacts)
        ev = {EVENTS[k]: int(f) for k, f in zip(order, kf)}
        taking = [self.ids[i] for i in part]
        motion = Motion(p, self.fps, JOINTS, name, meta={"events": dict(ev), "taking_part": taking,
                                                         "feasible": feasible})
        if not feasible:  # first, so the sidebar and the CLI lead with it
            warnings.insert(0, f"infeasible: {reason}")
        return SynthesisResult(motion, ev, s2, taking, warnings, None, contacts, feasible, reason)

    # ------------------------------------------------------------------ adaptation
    def _keep_margins(self, p: np.ndarray, contacts: Contacts, margins: np.ndarray) -> np.ndarray:
        """Where a kept body part (constraints.KEEP_GROUPS) is closer to an obstacle than the
        exemplars were at that moment, change the posture the way people do, smoothly in time:

        * head: neck and head flexion first (up to NECK_DROP of head movement), then the trunk
          flexes about the pelvis (up to TRUNK_DROP), then the pelvis is lowered (knees bend;
          a seated pelvis stays on the cushion, and what is still missing is left to the
          projector, which then finds the motion infeasible rather than folding the person up);
        * upper trunk (neck, chest, shoulders; at a pillar or under the rail): the trunk leans or
          turns about the pelvis;
        * a free foot: lifted (ankle and ball, the knee half) away from the sill;
        * a thigh or shank near the sill: the knee lifts (the lower leg half), a held leg's knee
          swivelling about the hip-ankle line.

        Each moves along the direction away from the nearest obstacle by the missing margin; the
        lengths pass of the projection turns the moves into rotations about the joints kept."""
        # the body moved towards a held foot out of the legs' reach: eased in and out over the
        # neighbouring frames instead of dropping back the frame the hold ends
        reach = self.projector.reach_shift(p, contacts)
        if np.abs(reach).max() > 1e-6:
            p = p + _envelope(reach, self.sigma, KEEP_SPEED / self.fps)[:, None, :] * _W_BODY
        seated = _smooth(np.isfinite(contacts.pelvis_z).astype(float), self.sigma)
        held = _smooth(contacts.held().astype(float), self.sigma)
        for _ in range(KEEP_PASSES):
            q = self.projector.lengths_pass(p.copy(), contacts)
            clear, normal = self.projector.group_clearance(q)
            missing = margins - clear
            missing[missing < KEEP_TOL] = 0.0
            if not missing.any():
                break
            move = _envelope(missing[..., None] * normal, self.sigma, KEEP_SPEED / self.fps)  # (F, groups, 3)
            p = p + self._posture(move, seated, held)
        return p

    def _posture(self, move: np.ndarray, seated: np.ndarray, held: np.ndarray) -> np.ndarray:
        """(F, joints, 3) joint moves that carry each kept part by ``move`` (F, groups, 3)."""
        out = np.zeros((move.shape[0], len(JOINTS), 3))
        head, lean = move[:, _KEEP.index("head")], move[:, _KEEP.index("trunk")]
        amount = np.linalg.norm(head, axis=1)
        unit = head / np.maximum(amount, 1e-12)[:, None]
        # the trunk's lean carries the head too: only what it leaves is the head's own to make up
        amount = amount - np.clip(np.sum(lean * unit, axis=1), 0.0, amount)
        neck = np.minimum(NECK_SHARE * amount, NECK_DROP)
        trunk = np.minimum(amount - neck, TRUNK_DROP)
        rest = amount - neck - trunk
        pelvis = (1.0 - seated) * rest  # a seated pelvis stays on the cushion: the rest is not made up
        out += (neck[:, None, None] * _W_NECK + trunk[:, None, None] * _W_TRUNK
                + pelvis[:, None, None] * _W_BODY) * unit[:, None, :]
        out += _W_LEAN[None, :, None] * lean[:, None, :]
        for k, s in enumerate(("l", "r")):
            out += ((1.0 - held[:, k])[:, None, None] * _W_FOOT[s][None, :, None]
                    * move[:, _KEEP.index(f"foot_{s}")][:, None, :])
            # the leg over the sill: the knee lifts (a held foot's knee swivels about hip-ankle)
            out += _W_KNEE[s][None, :, None] * move[:, _KEEP.index(f"thigh_{s}")][:, None, :]
        return out

    def _feasible_posture(self, p: np.ndarray, contacts: Contacts, wanted: np.ndarray,
                          landed: int) -> tuple[bool, str]:
        """Out of the mock-up, but (a) only with the trunk folded as no person can (the sample clips'
        pelvis-to-neck distance stays above 0.67 of its standing one), or (b) only with planted feet
        lifted on more than RELEASE_MAX of the motion before the second foot lands (frame ``landed``)?"""
        last = max(p.shape[0] - 1, 1)
        rest = self.frame_target.rest
        trunk = np.linalg.norm(p[:, _I["neck"]] - p[:, _I["pelvis"]], axis=1)
        ratio = trunk / float(np.linalg.norm(rest[_I["neck"]] - rest[_I["pelvis"]]))
        f = int(np.argmin(ratio))
        if ratio[f] < FOLD_RATIO:
            when = f"at {100 * f / last:.0f} % of the motion"
            head = self.projector.group_clearance(p[f:f + 1])[0][0, _KEEP.index("head")]
            if np.isfinite(contacts.pelvis_z[f]) and head < 0.01:
                return False, (f"the head cannot fit under the roof with the pelvis on the seat (only with "
                               f"the trunk folded to {100 * ratio[f]:.0f} % of its length, {when})")
            return False, (f"the body passes only with its trunk folded to {100 * ratio[f]:.0f} % of its "
                           f"length ({when})")
        # once both feet are in (after the second foot lands), a foot may go elsewhere than the
        # exemplars put it: a person sitting in a lower seat moves it forward
        getting_in = np.arange(p.shape[0]) < landed
        released = np.flatnonzero(np.any(wanted & ~contacts.held(), axis=1) & getting_in)
        if released.size > RELEASE_MAX * self.fps:
            span = f"{100 * released[0] / last:.0f}-{100 * released[-1] / last:.0f} %"
            return False, (f"no motion found with the planted feet on their support: the body is kept out "
                           f"of the mock-up only by lifting a foot on {released.size} frames ({span} of the "
                           "motion; a person might place the feet elsewhere)")
        return True, ""

    def _project_smoothly(self, p: np.ndarray, contacts: Contacts) -> tuple[np.ndarray, Contacts]:
        """The exact projection, with its correction (what the collision passes add to the lengths
        and contacts) first spread over the neighbouring frames: a volume pushed out in one frame
        would otherwise make a joint jump there.  First, the leg of a held foot as the contacts and
        the two-bone solution put it (knee included) is eased into the free frames around the hold,
        so the leg does not jump back to the blend's knee when the hold ends."""
        plain = self.projector.project(p, contacts, False)
        held_now = contacts.held()
        before = p
        p = p.copy()
        for k, s in enumerate(("l", "r")):
            on = held_now[:, k]
            if on.any() and not on.all():
                _ease_into_holds(p, on, _LEG[s], plain[on][:, _LEG[s]], self.ramp)
        eased = np.flatnonzero(np.any(p != before, axis=(1, 2)))  # frames are projected independently
        if eased.size:
            plain[eased] = self.projector.project(p[eased], contacts.take(eased), False)
        full, held = self.projector.project_contacts(p, contacts, True, ESTIMATE_PASSES)
        fix = full - plain
        if np.abs(fix).max() < KEEP_TOL:
            return self._ease_feet(full, held), held
        spread = _envelope(fix, self.sigma, KEEP_SPEED / self.fps)
        # a held foot is where its contact puts it: its leg's share fades in after a hold ends (and
        # out before one starts) instead of being cut there, which would make the foot jump
        reach = max(2.0 * self.sigma, 1.0)
        for k, s in enumerate(("l", "r")):
            if held_now[:, k].any():
                ramp = np.clip(_distance_to(held_now[:, k]) / reach, 0.0, 1.0)
                spread[:, _LEG[s]] *= (ramp * ramp * (3.0 - 2.0 * ramp))[:, None, None]
        # elsewhere the estimate moved nothing by more than SPREAD_TOL either: it stands
        rows = np.flatnonzero(np.abs(spread).max(axis=(1, 2)) > SPREAD_TOL)
        again, held_again = self.projector.project_contacts((p + spread)[rows], contacts.take(rows), True)
        full[rows] = again
        for name in ("toe", "ankle", "pelvis_z"):
            getattr(held, name)[rows] = getattr(held_again, name)
        return self._ease_feet(full, held), held

    def _ease_feet(self, p: np.ndarray, contacts: Contacts) -> np.ndarray:
        """A foot leaving (or reaching) its support where the projection put the free foot away from
        its held place (out of the ground, over the sill) would jump there: the leg's jump is eased
        out over EASE_FEET after the hold (and before it), then lengths and contacts are
        projected again.  Between two places clear of the mock-up the eased foot stays about clear;
        the feasibility check measures what is left."""
        held = contacts.held()
        p_in, p = p, p.copy()
        moved = np.zeros(p.shape[0], bool)
        for k, s in enumerate(("l", "r")):
            on = held[:, k]
            if on.any() and not on.all():
                moved |= _ease_jumps(p, on, _LEG[s][1:], int(round(EASE_FEET * self.fps)))  # ankle, ball
        rows = np.flatnonzero(moved)
        if rows.size:
            before = p_in[rows]
            eased = self.projector.project(p[rows], contacts.take(rows), True, ESTIMATE_PASSES)
            # never deeper in the mock-up than without the ease (a foot eased into the ground)
            worse = self.projector.penetration(eased) > self.projector.penetration(before) + 1e-4
            p[rows] = np.where(worse[:, None, None], before, eased)
        return p

    def _feasibility(self, p: np.ndarray, contacts: Contacts, wanted: np.ndarray,
                     landed: int) -> tuple[bool, str]:
        """(feasible, reason): whether the projected motion is still in the mock-up somewhere, kept
        out only by folding the trunk, or only by lifting planted feet off their support (the
        projector's last resort; ``wanted`` the holds asked for)."""
        depth, f, volume, part = self.projector.deepest(p)
        if depth <= INFEASIBLE_DEPTH:
            return self._feasible_posture(p, contacts, wanted, landed)
        mm = f"{volume} {1000 * depth:.0f} mm into the {part}"
        when = f"at {100 * f / max(p.shape[0] - 1, 1):.0f} % of the motion"
        seated = bool(np.isfinite(contacts.pelvis_z[f]))
        if part in ROOF_PARTS and volume in ("head", "neck", "trunk_high", "shoulders") and seated:
            return False, f"the head cannot fit under the roof with the pelvis on the seat ({mm}, {when})"
        leg = volume.startswith(("foot", "shank", "thigh"))
        if part == "sill" and leg:
            return False, f"a foot cannot clear the sill ({mm}, {when})"
        if part in ("car_floor", "seat_cushion", "seat_back", "ground") and leg:
            return False, f"the legs do not fit between the seat and the floor ({mm}, {when})"
        if part in ("car_floor", "seat_cushion", "seat_back", "ground"):
            return False, f"the body does not fit on the seat ({mm}, {when})"
        return False, f"the body cannot pass the door ({mm}, {when})"

    def _warp_jumps(self, part: np.ndarray, w: np.ndarray, order: np.ndarray, knots: np.ndarray,
                    ex_knots: np.ndarray) -> np.ndarray:
        """(knots, joints, 3) left minus right per-frame velocity of the blend at each knot caused by
        the piecewise-linear time warp (an exemplar's velocity scales with its segment's stretch)."""
        out = np.zeros((len(knots), len(JOINTS), 3))
        syn = np.maximum(np.diff(knots), 1.0)
        rate = np.diff(ex_knots, axis=1) / syn  # (P, segments): exemplar frames per output frame
        change = rate[:, :-1] - rate[:, 1:]  # (P, 8) at the interior knots (the events, in order)
        vel = self.event_velocity[part][:, order]  # (P, 8, joints * 3)
        out[1:-1] = np.einsum("p,pk,pkd->kd", w, change, vel).reshape(-1, len(JOINTS), 3)
        return out
    def _contacts(self, b: np.ndarray, flags: np.ndarray) -> Contacts:
        n = b.shape[0]
        c = Contacts.free(n)
        env, tg = self.projector.env, self.frame_target
        for k, s in enumerate(("l", "r")):
            held = flags[:, 2 * k] > 0.5
            if not held.any():
                continue
            toe = _hold_runs(b[:, _I[f"toe_{s}"]], held)[held]
            toe[:, 2] = env.support(toe) + tg.toe_height + np.clip(flags[held, 5 + k], 0.0, CONTACT_TOL)
            ank = b[held, _I[f"ankle_{s}"]]
            lf = tg.length(f"toe_{s}")
            d = ank - toe
            free_a = toe + lf * d / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
            # the ankle keeps the blend's direction from the ball (a rising heel pivots about it)
            # unless that would put the heel under the support: then it is on it
            floor_z = toe[:, 2] - tg.toe_height - flags[held, 5 + k] + tg.ankle_height
            low = free_a[:, 2] < floor_z
            dz = np.clip(floor_z - toe[:, 2], -lf, lf)
            horiz = np.sqrt(np.maximum(lf * lf - dz * dz, 0.0))
            dxy = d.copy()
            dxy[:, 2] = 0.0
            dxy = dxy / np.maximum(np.linalg.norm(dxy, axis=1), 1e-12)[:, None]
            flat_a = toe + horiz[:, None] * dxy
            flat_a[:, 2] = toe[:, 2] + dz
            c.toe[held, k] = toe
            c.ankle[held, k] = np.where(low[:, None], flat_a, free_a)
            _ease_into_holds(b, held, [_I[f"toe_{s}"], _I[f"ankle_{s}"]],
                             np.stack([c.toe[held, k], c.ankle[held, k]], axis=1), self.ramp)
        seated = flags[:, 4] > 0.5
        c.pelvis_z[seated] = np.maximum(b[seated, _I["pelvis"], 2], self.seat_floor)
        return c

    @staticmethod
    def _displacement(keys: np.ndarray, d: np.ndarray, jump: np.ndarray, n: int) -> np.ndarray:
        """(n, joints, 3) cubic Hermite displacement: d at the keyframes; at each keyframe its
        one-sided slopes differ by the blend's velocity jump there, so the motion's velocity
        continues across it (and no keyframe change, no warp jump: no displacement at all)."""
        if len(keys) < 2:
            return np.broadcast_to(d[:1], (n,) + d.shape[1:]).copy()
        length = np.diff(keys).astype(float)
        slope = np.diff(d, axis=0) / length[:, None, None]  # per-frame chord slopes (segments)
        centre = np.empty_like(d)
        centre[0], centre[-1] = slope[0], slope[-1]
        centre[1:-1] = 0.5 * (slope[:-1] + slope[1:])
        g_left = centre - 0.5 * jump
        g_right = centre + 0.5 * jump
        frames = np.arange(n)
        seg = np.clip(np.searchsorted(keys, frames, side="right") - 1, 0, len(keys) - 2)
        span = length[seg]
        t = (frames - keys[seg]) / span
        t2, t3 = t * t, t * t * t
        h00 = (2 * t3 - 3 * t2 + 1)[:, None, None]
        h10 = ((t3 - 2 * t2 + t) * span)[:, None, None]
        h01 = (-2 * t3 + 3 * t2)[:, None, None]
        h11 = ((t3 - t2) * span)[:, None, None]
        return h00 * d[seg] + h10 * g_right[seg] + h01 * d[seg + 1] + h11 * g_left[seg + 1]


# --------------------------------------------------------------------------------------------
# the public functions
# --------------------------------------------------------------------------------------------

_CACHE: dict[tuple, Synthesizer] = {}
_CACHE_SIZE = 4


def as_target(target: Manikin | float | None) -> Manikin:
    """A Manikin from a Manikin, a stature in metres, or None (50th-percentile man)."""
    if isinstance(target, Manikin):
        return target
    if target is None:
        return Manikin.from_stature(None, "male", 50.0)
    if isinstance(target, (int, float)) and not isinstance(target, bool):
        return Manikin.from_stature(float(target))
    raise ManikinError(f"target must be a Manikin or a stature in metres, got {type(target).__name__}")


def synthesizer(exemplars: list[Exemplar], target: Manikin, layout: Layout,
                fps: float | None = None) -> Synthesizer:
    """A prepared Synthesizer, cached for the last few (exemplar list, target, layout, fps)."""
    key = (tuple(id(e) for e in exemplars), target.key(), layout, fps)
    synth = _CACHE.get(key)
    if synth is None or any(a is not b for a, b in zip(synth.exemplars, exemplars)):
        synth = Synthesizer(exemplars, target, layout, fps)
        while len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = synth
    return synth


def synthesize_weighted(exemplars: list[Exemplar], weights: Any, target: Manikin | float | None,
                        layout: Layout, *, fps: float | None = None,
                        name: str = "synthesis") -> SynthesisResult:
    """Synthesise for any blend weights over the exemplars (e.g. from a layout-space predictor)."""
    return synthesizer(exemplars, as_target(target), layout, fps).synthesize(weights, name)


@dataclass(eq=False)
class SynthesisModel:
    """What synthesis needs from a trained map: the map and its exemplars (in the map's row order)."""

    map: Any
    """core.map.motion_map.MotionMap"""
    exemplars: list[Exemplar]

    def __post_init__(self) -> None:
        ids = [e.motion_id for e in self.exemplars]
        if ids != list(self.map.ids):
            missing = [i for i in self.map.ids if i not in ids]
            raise SynthesisError("the exemplars do not match the map's motions"
                                 + (f" (missing {', '.join(missing[:5])})" if missing else " (order)"))

    def default_layout(self) -> Layout:
        """The layout most exemplars were captured in."""
        counts = Counter(json.dumps(e.layout.to_dict(), sort_keys=True) for e in self.exemplars)
        return core_layout.from_dict(json.loads(counts.most_common(1)[0][0]))

    def to_dict(self) -> dict[str, Any]:
        data = self.map.to_dict()
        data[MODEL_EXEMPLARS_KEY] = {"version": EXEMPLAR_VERSION,
                                     "motions": [e.to_dict() for e in self.exemplars]}
        return data


def synthesize_at(model: SynthesisModel, point: Any, target: Manikin | float | None,
                  layout: Layout | None = None, *, name: str | None = None) -> SynthesisResult:
    """Synthesise at a 2-D map point with the map's blend weights; warns far from the data."""
    pt = np.asarray(point, dtype=float).reshape(-1)
    if pt.shape != (2,) or not np.all(np.isfinite(pt)):
        raise SynthesisError(f"a map point is two finite numbers, got {point!r}")
    mmap = model.map
    weights = mmap.weights(pt)
    variance = float(mmap.variance(pt.reshape(1, 2))[0])
    lay = layout if layout is not None else model.default_layout()
    label = name or point_name(pt)
    result = synthesize_weighted(model.exemplars, weights, target, lay, name=label)
    result.variance = variance
    certainty = max(0.0, 1.0 - variance / mmap.prior_variance)
    if certainty < FAR_CERTAINTY:
        result.warnings.append(f"the point ({pt[0]:.3f}, {pt[1]:.3f}) is far from the data (predictive "
                               f"variance {variance:.3f} of {mmap.prior_variance:.3f} far away): the motion "
                               "is a guess")
    return result


def point_name(point: Any) -> str:
    p = np.asarray(point, dtype=float).reshape(-1)
    return f"Synth ({p[0]:+.2f}, {p[1]:+.2f})"


# --------------------------------------------------------------------------------------------
# model files
# --------------------------------------------------------------------------------------------


def model_from_dict(data: Any, source: str = "model") -> SynthesisModel:
    """A SynthesisModel from a trained-map record that embeds exemplars (``train --out``)."""
    from ..map.motion_map import MotionMap

    if not isinstance(data, dict):
        raise SynthesisError(f"{source}: not a motion map model (a JSON {type(data).__name__})")
    try:
        mmap = MotionMap.from_dict(data)
    except ValueError as exc:
        raise SynthesisError(f"{source}: {exc}") from None
    ex = data.get(MODEL_EXEMPLARS_KEY)
    if not isinstance(ex, dict) or not isinstance(ex.get("motions"), list):
        raise SynthesisError(f"{source}: the map carries no motions to synthesise from (train it again with "
                             "`train ... --out`, which embeds them)")
    if int(ex.get("version", 0)) > EXEMPLAR_VERSION:
        raise SynthesisError(f"{source}: exemplar records version {ex.get('version')} are newer than "
                             "this add-on understands")
    exemplars = [Exemplar.from_dict(d, source) for d in ex["motions"]]
    return SynthesisModel(mmap, exemplars)


def load_model(path: str | os.PathLike) -> SynthesisModel:
    """Read a model file written by ``train --out``; SynthesisError names the file and the problem."""
    name = os.path.basename(os.fspath(path))
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise SynthesisError(f"{name}: no such model file") from None
    except UnicodeDecodeError:
        raise SynthesisError(f"{name}: not a model file (not text)") from None
    except json.JSONDecodeError as exc:
        raise SynthesisError(f"{name}: not a model file (not JSON: {exc.msg}, line {exc.lineno})") from None
    return model_from_dict(data, name)
