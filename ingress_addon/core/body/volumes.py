"""A body made of simple volumes, and its clearance to the door frame.

Volumes (radii are stature ratios, anthropometry.RATIOS):
* head: a sphere of radius 0.055 H centred 35 % of the way from the head joint to the crown;
* neck capsule neck->head; trunk capsules (lower pelvis->spine, from TRUNK_LOW_START) ->chest->neck;
  a pelvis capsule between
  the hip joints (buttocks); a shoulder capsule between the shoulder joints;
* limb capsules: thigh, shank, upper arm, forearm;
* foot: a capsule from the heel to the ball of the foot whose underside is the sole (radius = the
  ball's height above the sole, 0.015 H): standing flat, it touches the ground along its length;
  with the heel raised it pivots on the ball and still touches there.  The toes (in front of the
  ball) bend at the ball in a real foot and are not a rigid volume, so they are left out.
  The foot's long axis is found from the ankle and ball joints and the rest-pose slope between
  them (no roll about the long axis is assumed: positions alone do not give it).
The mock-up parts are the axis-aligned boxes of core.car.mockup.build_parts (seat cushion and back,
car floor, sill, roof rail, pillars, roof, ground).  Clearance = distance between a volume's surface
and a box (negative = penetration, reported as minus the radius when the axis touches the box).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..car.layout import Layout
from ..car.mockup import build_parts
from .anthropometry import RATIOS
from .skeleton import JOINTS

FRAME_PARTS = ("roof_rail", "pillar_front", "pillar_rear", "sill")
"""The door frame (what the paper's mock-up has)."""
SOLID_PARTS = ("seat_cushion", "seat_back", "car_floor", "sill", "roof_rail", "pillar_front", "pillar_rear",
               "roof", "roof_side", "ground")
"""Every solid mock-up part a body may not enter (see core.car.mockup.build_parts)."""
HEAD_CENTRE_FRACTION = 0.35
TRUNK_LOW_START = 0.4
"""The lower trunk capsule starts 40 % of the way from the pelvis to the lumbar joint: below that the
buttocks are the pelvis capsule between the hip joints (a trunk-width sphere at the pelvis joint would
reach below the ischia, into any seat a person sits on)."""


@dataclass(frozen=True)
class Capsule:
    name: str
    a: np.ndarray  # (F, 3)
    b: np.ndarray  # (F, 3)
    radius: float


def body_volumes(positions: np.ndarray, stature: float) -> list[Capsule]:
    """Capsules (a sphere is a capsule with a == b) for a (F, joints, 3) motion in canonical order."""
    p = {j: positions[:, i] for i, j in enumerate(JOINTS)}
    h = stature
    r = RATIOS
    head_c = p["head"] + HEAD_CENTRE_FRACTION * (p["head_top"] - p["head"])
    caps = [
        Capsule("head", head_c, head_c, r["r_head"] * h),
        Capsule("neck", p["neck"], p["head"], r["r_neck"] * h),
        Capsule("trunk_low", p["pelvis"] + TRUNK_LOW_START * (p["spine"] - p["pelvis"]), p["spine"],
                r["r_trunk"] * h),
        Capsule("trunk_mid", p["spine"], p["chest"], r["r_trunk"] * h),
        Capsule("trunk_high", p["chest"], p["neck"], r["r_trunk"] * h),
        Capsule("pelvis", p["hip_l"], p["hip_r"], r["r_pelvis"] * h),
        Capsule("shoulders", p["shoulder_l"], p["shoulder_r"], r["r_shoulders"] * h),
    ]
    for s in ("l", "r"):
        heel, ball = sole_line(p[f"ankle_{s}"], p[f"toe_{s}"], h)
        caps += [
            Capsule(f"thigh_{s}", p[f"hip_{s}"], p[f"knee_{s}"], r["r_thigh"] * h),
            Capsule(f"shank_{s}", p[f"knee_{s}"], p[f"ankle_{s}"], r["r_shank"] * h),
            Capsule(f"foot_{s}", heel, ball, r["r_foot"] * h),
            Capsule(f"upper_arm_{s}", p[f"shoulder_{s}"], p[f"elbow_{s}"], r["r_upper_arm"] * h),
            Capsule(f"forearm_{s}", p[f"elbow_{s}"], p[f"wrist_{s}"], r["r_forearm"] * h),
        ]
    return caps


def sole_line(ankle: np.ndarray, ball: np.ndarray, stature: float) -> tuple[np.ndarray, np.ndarray]:
    """(heel centre, ball centre) of the foot capsule, (F, 3) each, from the ankle and ball joints.

    At rest the ball is toe_forward in front of and (ankle_height - toe_height) below the ankle; the
    sole is horizontal.  The foot's forward axis e is the ankle->ball direction tilted up by that rest
    slope in its vertical plane, its down axis n is perpendicular to e in that plane; the capsule's
    axis runs r_foot above the sole, from heel_back - r_foot behind the ankle to the ball joint.
    """
    r = RATIOS
    h = stature
    u = ball - ankle
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, u)
    n_side = np.linalg.norm(side, axis=-1, keepdims=True)
    side = np.where(n_side > 1e-9, side / np.maximum(n_side, 1e-12), np.array([1.0, 0.0, 0.0]))
    w = np.cross(u, side)  # perpendicular to u, upward
    alpha = np.arctan2(r["ankle_height"] - r["toe_height"], r["toe_forward"])
    e = u * np.cos(alpha) + w * np.sin(alpha)
    n = u * np.sin(alpha) - w * np.cos(alpha)
    heel = ankle + n * (r["ankle_height"] - r["r_foot"]) * h - e * (r["heel_back"] - r["r_foot"]) * h
    centre_ball = ankle + n * (r["ankle_height"] - r["r_foot"]) * h + e * r["toe_forward"] * h
    return heel, centre_ball


def point_box_distance(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = np.maximum(np.maximum(lo - pts, 0.0), pts - hi)
    return np.sqrt(np.einsum("...i,...i->...", d, d))


G_TOL = 1e-12
"""Below this (m^2 per unit of the segment parameter) the derivative in closest_segment_param is zero."""


def closest_segment_param(a: np.ndarray, seg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Parameter along each segment a + u seg of its point nearest to the box [lo, hi], exactly.

    Half the squared distance has the derivative g(u) = sum_i seg_i (x_i - clip(x_i)), monotone and
    linear between the places where the segment crosses the six face planes: g is evaluated at
    those (sorted) places and its zero interpolated linearly.  Where the axis runs inside the box
    (g = 0 on an interval) the start of that interval is taken, where the axis enters: pushed out
    through the face nearest to it, the volume leaves the way it came in (from the deepest point
    the nearest face can be another one, and the pushes then fight: measured, far more frames
    stay in)."""
    n = a.shape[0]
    safe = np.abs(seg) > 1e-12
    inv = 1.0 / np.where(safe, seg, 1.0)
    t = np.empty((n, 8))
    t[:, 0] = 0.0
    t[:, 7] = 1.0
    both = np.concatenate([safe, safe], axis=1)
    t[:, 1:7] = np.clip(np.where(both, np.concatenate([(lo - a) * inv, (hi - a) * inv], axis=1), 0.0),
                        0.0, 1.0)
    t.sort(axis=1)
    x = a[:, None, :] + t[:, :, None] * seg[:, None, :]
    g = np.sum((x - np.clip(x, lo[:, None, :], hi[:, None, :])) * seg[:, None, :], axis=2)
    rows = np.arange(n)
    # the start of {g >= 0}: between the last negative and the first non-negative sample
    # (a rounding-level negative g counts as 0: where the axis crosses a face exactly at a breakpoint,
    # g there is 0 give or take 1e-17, and interpolating between two such values would go anywhere)
    nonneg = g >= -G_TOL
    k = np.clip(np.argmax(nonneg, axis=1), 1, 7)
    t0, t1, g0, g1 = t[rows, k - 1], t[rows, k], g[rows, k - 1], g[rows, k]
    u_left = t0 - g0 * (t1 - t0) / np.where(g1 > g0, g1 - g0, 1.0)
    u_left = np.where(nonneg[:, 0], 0.0, np.where(nonneg[:, 7], u_left, 1.0))
    return np.clip(u_left, 0.0, 1.0)


def exact_segment_box_distance(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n,) exact distance from each segment a[k]-b[k] to its box lo[k]..hi[k] (0 where it enters it).

    The one exact segment-box distance: the synthesis projector and the clearance tables use it."""
    seg = b - a
    x = a + closest_segment_param(a, seg, lo, hi)[:, None] * seg
    d = x - np.clip(x, lo, hi)
    return np.sqrt(np.sum(d * d, axis=-1))


FAR = 0.25
"""Beyond this distance (m) from a part, clearances are a lower bound (the distance from the
segment's bounding box), not exact: no check or correction looks that far."""


def segment_box_distance(
    a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, iterations: int = 20
) -> np.ndarray:
    """Distance from each segment a[f]-b[f] to a box: exact (to ~1e-4 of the segment length) where it
    is below FAR, else the (smaller) distance of the segment's bounding box.  The point-box distance
    is convex along the segment, so a ternary search finds its minimum."""
    bound = point_box_distance(np.zeros_like(a), lo - np.maximum(a, b), hi - np.minimum(a, b))
    near = np.flatnonzero(bound < FAR)
    out = bound.copy()
    if not near.size:
        return out
    a_n, seg = a[near], b[near] - a[near]
    # one box for all segments, or one box per segment (rows of lo/hi)
    lo, hi = np.asarray(lo), np.asarray(hi)
    if lo.ndim == 2:
        lo, hi = lo[near], hi[near]

    def f(s: np.ndarray) -> np.ndarray:
        return point_box_distance(a_n + s[:, None] * seg, lo, hi)

    s_lo, s_hi = np.zeros(len(near)), np.ones(len(near))
    a2, seg2 = np.concatenate([a_n, a_n]), np.concatenate([seg, seg])
    lo2, hi2 = (np.concatenate([lo, lo]), np.concatenate([hi, hi])) if lo.ndim == 2 else (lo, hi)
    n = len(near)
    for _ in range(iterations):
        m1 = s_lo + (s_hi - s_lo) / 3.0
        m2 = s_hi - (s_hi - s_lo) / 3.0
        both = point_box_distance(a2 + np.concatenate([m1, m2])[:, None] * seg2, lo2, hi2)
        left = both[:n] <= both[n:]
        s_hi = np.where(left, m2, s_hi)
        s_lo = np.where(left, s_lo, m1)
    out[near] = np.minimum(f(0.5 * (s_lo + s_hi)), np.minimum(f(np.zeros_like(s_lo)), f(np.ones_like(s_lo))))
    return out


Box = tuple[np.ndarray, np.ndarray]


def part_boxes(layout: Layout, parts: tuple[str, ...] | None = None) -> dict[str, Box]:
    """(lower, upper) corners of the solid mock-up parts (all rendered parts when parts is None).

    The door plane is not solid and never included; the ground is a part like any other.
    """
    return {
        p.name: (p.lower, p.upper)
        for p in build_parts(layout)
        if p.render and (parts is None or p.name in parts)
    }


def frame_boxes(layout: Layout) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The door frame parts only (roof rail, pillars, sill)."""
    return part_boxes(layout, FRAME_PARTS)


def clearances(
    positions: np.ndarray,
    stature: float,
    layout: Layout,
    parts: tuple[str, ...] | None = FRAME_PARTS,
    volumes: tuple[str, ...] | None = None,
) -> dict[tuple[str, str], np.ndarray]:
    """(volume, part) -> (F,) clearance in metres; parts=None means every solid mock-up part.

    The generator's and the plausibility checks' measure (door frame by default, the ground
    included when asked): exact near a part (ternary search), a lower bound beyond FAR.  The
    add-on's closest approach for reports, prediction, review and sweeps is
    core.car.clearance.min_clearance (exact, obstacles only)."""
    boxes = part_boxes(layout, parts)
    out = {}
    for cap in body_volumes(positions, stature):
        if volumes is not None and cap.name not in volumes:
            continue
        for part, (lo, hi) in boxes.items():
            out[(cap.name, part)] = segment_box_distance(cap.a, cap.b, lo, hi) - cap.radius
    return out


def min_clearance(positions: np.ndarray, stature: float, layout: Layout, **kw) -> tuple[float, str, str, int]:
    """(clearance, volume, part, frame) of the closest approach over the clip, from ``clearances``
    (door frame by default): the generator's check; not core.car.clearance.min_clearance."""
    best = (np.inf, "", "", -1)
    for (vol, part), c in clearances(positions, stature, layout, **kw).items():
        i = int(np.argmin(c))
        if c[i] < best[0]:
            best = (float(c[i]), vol, part, i)
    return best
