"""Per-frame clearance between the body volumes and every solid part of the car mock-up.

Built on core.body.volumes (capsules from stature ratios, exact segment-box distances) and core.car.mockup
(whatever solid parts ``build_parts`` returns: roof rail, pillars, sill, car floor, seat cushion
and backrest, a roof when the mock-up has one).  The ground is left out: the feet stand on it.

Parts the person is meant to touch (the car floor and the seat) are in the table like the others,
but the summary numbers (``min_clearance``, frames below a margin) look only at the *obstacles*
by default: a buttock on the cushion is sitting, a head on the roof rail is a problem.
Distances are in metres; negative = the volume's surface is inside the part by that much.

``min_clearance`` is the one closest-approach number of the add-on (reports, prediction, review,
sweeps): exact, and cheap on long motions because a per-frame lower bound (``clearance_bound``: each
volume's bounding box to each part box) rules out most frames before the exact distances are taken.
(core.body.volumes.clearances is the generator's and the plausibility checks' door-frame measure: a
ternary search, exact only near the parts.)
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import limits
from ..body.skeleton import JOINTS
from ..body.volumes import body_volumes, exact_segment_box_distance, part_boxes
from .layout import Layout

EXCLUDED_PARTS: tuple[str, ...] = ("ground",)
"""Solid mock-up parts never measured (the feet stand on the ground)."""
SUPPORT_PARTS: tuple[str, ...] = ("car_floor", "seat_cushion", "seat_back")
"""Parts the person is meant to touch; left out of the obstacle summary by default."""
BOUND_BAND = 0.03
"""``min_clearance`` first measures exactly the frames whose bound is within this many metres of the
smallest bound (where the closest approach almost always is), then only the frames the best exact
value found cannot rule out."""


class ClearanceError(ValueError):
    """Positions that cannot be measured (wrong shape, a required joint missing)."""


def canonical_positions(positions: np.ndarray, joints: Sequence[str] = JOINTS) -> np.ndarray:
    """(F, len(JOINTS), 3) in canonical order; joints the motion lacks (arms, head top) are NaN."""
    p = np.asarray(positions, dtype=float)
    joints = tuple(joints)
    if p.ndim != 3 or p.shape[1:] != (len(joints), 3):
        raise ClearanceError(f"positions must be (frames, {len(joints)}, 3), got {p.shape}")
    if p.shape[0] == 0:
        raise ClearanceError("the motion has no frames")
    if joints == JOINTS:
        return p
    out = np.full((p.shape[0], len(JOINTS), 3), np.nan)
    for i, j in enumerate(joints):
        if j in JOINTS:
            out[:, JOINTS.index(j)] = p[:, i]
    return out


@dataclass
class ClearanceTable:
    """Per frame and mock-up part: the smallest distance to any body volume, and which volume."""

    parts: tuple[str, ...]
    volumes: tuple[str, ...]
    distance: np.ndarray
    """(F, P) metres; NaN when no volume could be measured in that frame."""
    closest: np.ndarray
    """(F, P) index into ``volumes`` of the closest volume (-1 with a NaN distance)."""

    @property
    def frames(self) -> int:
        return self.distance.shape[0]

    def obstacle_parts(self) -> tuple[str, ...]:
        return tuple(p for p in self.parts if p not in SUPPORT_PARTS)

    def _columns(self, parts: Sequence[str] | None) -> list[int]:
        names = self.obstacle_parts() if parts is None else tuple(parts)
        unknown = [p for p in names if p not in self.parts]
        if unknown:
            raise ClearanceError(f"no mock-up part {unknown[0]!r} (parts: {', '.join(self.parts)})")
        return [self.parts.index(p) for p in names]

    def per_frame_min(self, parts: Sequence[str] | None = None) -> tuple[np.ndarray, list[str], list[str]]:
        """(F,) smallest distance over ``parts`` (default: the obstacles), its part and volume names."""
        cols = self._columns(parts)
        if not cols:
            raise ClearanceError("no mock-up part to measure")
        d = self.distance[:, cols]
        filled = np.where(np.isnan(d), np.inf, d)
        k = np.argmin(filled, axis=1)
        rows = np.arange(self.frames)
        best = d[rows, k]
        part_names = [self.parts[cols[i]] for i in k]
        vol = self.closest[:, cols][rows, k]
        vol_names = [self.volumes[v] if v >= 0 else "" for v in vol]
        return best, part_names, vol_names

    def worst(self, parts: Sequence[str] | None = None) -> tuple[float, str, str, int]:
        """(metres, volume, part, frame index) of the closest approach over the clip."""
        best, part_names, vol_names = self.per_frame_min(parts)
        if np.all(np.isnan(best)):
            raise ClearanceError("no frame could be measured")
        i = int(np.nanargmin(best))
        return float(best[i]), vol_names[i], part_names[i], i

    def frames_below(self, margin: float, parts: Sequence[str] | None = None) -> np.ndarray:
        """Frame indices whose clearance to ``parts`` (default: the obstacles) is below ``margin`` m."""
        best, _, _ = self.per_frame_min(parts)
        return np.flatnonzero(np.nan_to_num(best, nan=np.inf) < margin)

    def to_csv(self, fps: float, frame_start: int = 0, margin: float | None = None) -> str:
        """CSV text: frame, time, normalised time, per part distance (mm) and closest volume,
        then the obstacle minimum with its part and volume (and ``below_margin`` when given)."""
        best, part_names, vol_names = self.per_frame_min()
        head = ["frame", "time_s", "normalised_time"]
        for p in self.parts:
            head += [f"{p}_clearance_mm", f"{p}_closest_body_part"]
        head += ["min_obstacle_clearance_mm", "min_obstacle_part", "min_obstacle_body_part"]
        if margin is not None:
            head.append(f"below_margin_{margin * 1000:g}mm")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(head)
        n = self.frames
        for f in range(n):
            row: list = [frame_start + f, f"{f / fps:.4f}", f"{f / max(n - 1, 1):.4f}"]
            for k in range(len(self.parts)):
                v = self.distance[f, k]
                c = self.closest[f, k]
                row += ["" if np.isnan(v) else f"{v * 1000:.2f}", self.volumes[c] if c >= 0 else ""]
            row += ["" if np.isnan(best[f]) else f"{best[f] * 1000:.2f}", part_names[f], vol_names[f]]
            if margin is not None:
                row.append(int(bool(best[f] < margin)))
            w.writerow(row)
        return buf.getvalue()


def measured_parts(layout: Layout) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Boxes of every solid mock-up part except EXCLUDED_PARTS."""
    return {k: v for k, v in part_boxes(layout).items() if k not in EXCLUDED_PARTS}


def clearance_table(positions: np.ndarray, stature: float, layout: Layout,
                    joints: Sequence[str] = JOINTS, parts: Sequence[str] | None = None) -> ClearanceTable:
    """Clearance of every body volume to every measured part, reduced to the closest volume per part.

    positions: (F, J, 3) metres in the layout frame, joints as named by ``joints``; volumes whose
    joints are missing (NaN) are skipped.  parts: a subset of part names (default all measured).
    """
    if not limits.SKELETON_HEIGHT.contains(float(stature)):
        raise ClearanceError(f"stature {stature!r} m: expected {limits.SKELETON_HEIGHT.describe()}")
    p = canonical_positions(positions, joints)
    boxes = measured_parts(layout)
    if parts is not None:
        unknown = [x for x in parts if x not in boxes]
        if unknown:
            raise ClearanceError(f"no mock-up part {unknown[0]!r} (parts: {', '.join(boxes)})")
        boxes = {k: boxes[k] for k in parts}
    caps = body_volumes(p, stature)
    n, n_parts, n_caps = p.shape[0], len(boxes), len(caps)
    # one batched search over every (frame, part, volume) triple: (F, P, C, 3)
    shape = (n, n_parts, n_caps, 3)
    a = np.broadcast_to(np.stack([c.a for c in caps], axis=1)[:, None], shape).reshape(-1, 3)
    b = np.broadcast_to(np.stack([c.b for c in caps], axis=1)[:, None], shape).reshape(-1, 3)
    lo = np.broadcast_to(np.array([v[0] for v in boxes.values()])[None, :, None], shape).reshape(-1, 3)
    hi = np.broadcast_to(np.array([v[1] for v in boxes.values()])[None, :, None], shape).reshape(-1, 3)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    flat = np.full(a.shape[0], np.nan)
    if ok.any():
        flat[ok] = exact_segment_box_distance(a[ok], b[ok], lo[ok], hi[ok])
    radii = np.array([c.radius for c in caps])
    dist = flat.reshape(n, n_parts, n_caps) - radii
    filled = np.where(np.isnan(dist), np.inf, dist)
    closest = np.argmin(filled, axis=2)
    best = np.take_along_axis(dist, closest[..., None], axis=2)[..., 0]
    closest = np.where(np.isnan(best), -1, closest)
    return ClearanceTable(parts=tuple(boxes), volumes=tuple(c.name for c in caps), distance=best,
                          closest=closest)


def _part_names(layout: Layout, parts: Sequence[str] | None) -> list[str]:
    """The measured parts asked for (default: the obstacles); ClearanceError naming an unknown one."""
    measured = measured_parts(layout)
    if parts is None:
        return [k for k in measured if k not in SUPPORT_PARTS]
    unknown = [x for x in parts if x not in measured]
    if unknown:
        raise ClearanceError(f"no mock-up part {unknown[0]!r} (parts: {', '.join(measured)})")
    return list(parts)


def clearance_bound(positions: np.ndarray, stature: float, layout: Layout, joints: Sequence[str] = JOINTS,
                    parts: Sequence[str] | None = None) -> np.ndarray:
    """(F,) a lower bound of each frame's clearance to ``parts`` (default: the obstacles); inf where
    no volume can be measured.

    A capsule's axis lies inside its axis-aligned bounding box, so the distance between that box and
    a part's box, minus the radius, is never more than the exact clearance; it costs no search.
    """
    p = canonical_positions(positions, joints)
    boxes = measured_parts(layout)
    names = _part_names(layout, parts)
    if not names:
        return np.full(p.shape[0], np.inf)
    lo = np.array([boxes[k][0] for k in names])
    hi = np.array([boxes[k][1] for k in names])
    caps = body_volumes(p, stature)
    a = np.stack([c.a for c in caps], axis=1)  # (F, C, 3)
    b = np.stack([c.b for c in caps], axis=1)
    radii = np.array([c.radius for c in caps])
    c_lo, c_hi = np.minimum(a, b)[:, :, None], np.maximum(a, b)[:, :, None]
    gap = np.maximum(np.maximum(lo - c_hi, c_lo - hi), 0.0)  # (F, C, P, 3)
    bound = np.linalg.norm(gap, axis=-1) - radii[None, :, None]
    return np.where(np.isfinite(bound), bound, np.inf).min(axis=(1, 2))


def min_clearance(positions: np.ndarray, stature: float, layout: Layout, joints: Sequence[str] = JOINTS,
                  parts: Sequence[str] | None = None) -> tuple[float, str, str, int]:
    """(metres, body volume, mock-up part, frame index) of the closest approach to an obstacle
    (``parts`` to choose others, e.g. the seat).

    The same answer as ``clearance_table(...).worst(parts)`` over every frame (ties: the first
    frame), measured exactly only on the frames whose ``clearance_bound`` can still beat it.
    """
    if not limits.SKELETON_HEIGHT.contains(float(stature)):
        raise ClearanceError(f"stature {stature!r} m: expected {limits.SKELETON_HEIGHT.describe()}")
    p = canonical_positions(positions, joints)
    names = _part_names(layout, parts)
    if not names:
        raise ClearanceError("no mock-up part to measure")
    bound = clearance_bound(p, stature, layout, parts=names)
    finite = np.isfinite(bound)
    if not finite.any():
        raise ClearanceError("no frame could be measured")
    best = (np.inf, "", "", -1)
    first = np.flatnonzero(finite & (bound <= bound[finite].min() + BOUND_BAND))
    rest = np.ones(len(bound), bool)
    rest[first] = False
    for frames in (first, None):
        if frames is None:  # 1e-9: a bound equal to the exact value may round a hair above it
            frames = np.flatnonzero(rest & (bound <= best[0] + 1e-9))
        if frames.size == 0:
            continue
        dist, volume, part, k = clearance_table(p[frames], stature, layout, parts=names).worst(names)
        if dist < best[0] or (dist == best[0] and frames[k] < best[3]):
            best = (dist, volume, part, int(frames[k]))
    return best
