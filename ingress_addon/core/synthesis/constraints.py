"""Constraint projection of poses: link lengths, contacts held first, body volumes out of the mock-up.

Poses are particles (joint positions), as in Kawachi, Kanade & Suzuki, "A lightweight algorithm for
real-time motion synthesis" (VRST 2004), projected onto the constraints in a few passes:

1. *Contacts first*: a held foot has its ball (toe joint) and ankle at fixed targets (on the ground,
   car floor, sill or seat top), a seated pelvis has its height fixed.  Held joints have zero
   inverse mass: nothing else moves them.
2. *Reach*: when a held foot is out of the leg's reach, the pelvis (and with it the body) moves
   towards it, so the contact can hold.
3. *Lengths, exactly*: from the pelvis outwards, each joint is put at its link length along the
   direction to its current particle ("follow the leader"); the pelvis and the chest are rigid
   parts (their member joints are placed from a frame fitted to the current particles); a leg with
   a held foot is a two-bone chain solved analytically to its ankle target, the knee staying in
   the plane of the current knee.  This pass makes every link exactly its length, so no number of
   iterations is needed for the 0.1 mm bound; iterative distance projection is kept for the parts
   that need it:
4. *Collisions*: every body volume (core.body.volumes's capsules) that comes within MARGIN of a solid
   mock-up box (ground, car floor, sill, pillars, roof rail, seat, roof if any) is pushed out along
   the separation, the push shared between its two joint particles by their barycentric weights and
   inverse masses (the position-based-dynamics collision step); free sole points are kept above
   the support under them.  Then the lengths pass runs again.  Passes 3-4 repeat until no volume
   penetrates or ITERATIONS is reached; a final lengths pass always ends the projection.

Feet against the ground and the car floor are the contacts' job (sole points at the ankle and
ball heights of core.body.anthropometry), not the foot capsule's: its radius (0.018 H) is larger than
the ball height (0.015 H), so the capsule would always "penetrate" a floor the foot stands on.

All arrays are (F, joints, 3) in canonical JOINTS order and every step is vectorised over frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.anthropometry import RATIOS
from ..body.manikin import Manikin
from ..body.skeleton import JOINTS
from ..body.volumes import (
    HEAD_CENTRE_FRACTION,
    TRUNK_LOW_START,
    body_volumes,
    closest_segment_param,
    exact_segment_box_distance,
    part_boxes,
)
from ..car.layout import Layout

ITERATIONS = 12
MARGIN = 0.0015
"""Volumes are pushed to this clearance (m), so the final lengths pass stays well inside 5 mm."""
SUPPORT_REACH = 0.03
"""A box top counts as the support under a point when it is at most this far above the point."""
PUSH_TOL = 2e-4
"""A frame is done when no volume is deeper than this in a box (m; pushes go to MARGIN outside)."""
MAX_PUSH = 0.05
"""Largest push of one joint in one pass (m): a contact next to a held end pushes the free end by
need / lever, which is bounded so the knee swivels in steps."""
RELEASE_PASSES = 2
"""After the release, the frames left get this many times the passes."""
STALL_PASSES = 4
STALL_RATIO = 0.9
"""A frame with a held foot whose deepest push, from pass STALL_PASSES on, stays above STALL_RATIO
of the previous pass's is stuck (see Projector._iterate)."""
BROAD_CHUNK = 8
"""Frames per chunk of the broad phase's first, coarse test."""
RELEASE_DEPTH = 0.004
"""A foot hold is released (the last resort) only where the body is still this deep in the mock-up."""
SOLID_DEPTH = 1.0
"""The projector's ground reaches this far down (m)."""
KEEP_CAP = 0.03
"""Clearances beyond this (m) are not measured exactly by ``group_clearance`` (reported as KEEP_CAP):
the margin synthesis keeps is the exemplars' own up to this, about what people keep at a door."""
SUPPORTS = ("ground", "car_floor", "seat_cushion", "seat_back")
"""Parts a person stands or sits on: contacts, not obstacles whose margin is kept."""
KEEP_GROUPS: dict[str, tuple[str, ...]] = {
    "head": ("head",),
    "trunk": ("neck", "trunk_high", "shoulders"),
    "foot_l": ("foot_l",),
    "foot_r": ("foot_r",),
    "thigh_l": ("thigh_l", "shank_l"),
    "thigh_r": ("thigh_r", "shank_r"),
}
"""Body parts whose clearance to the obstacles synthesis keeps, each adapted its own way
(core.synthesis.synthesizer.Synthesizer._keep_margins)."""

_I = {j: i for i, j in enumerate(JOINTS)}
SIDES = ("l", "r")


def _unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if fallback is None:
        fallback = np.array([0.0, 0.0, 1.0])
    ok = n > 1e-12
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def frames_from(x_axis: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(..., 3, 3) right-handed frames, columns [x, y, z]: x along x_axis, z the part of up
    orthogonal to it."""
    x = _unit(x_axis, np.array([1.0, 0.0, 0.0]))
    z = up - np.sum(up * x, axis=-1, keepdims=True) * x
    z = _unit(z, np.array([0.0, 0.0, 1.0]))
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


@dataclass(frozen=True)
class RigidPart:
    """A rigid group of joints around a root joint, oriented by an axis (a - b) and an up member."""

    root: str
    axis: tuple[str, str]
    up: str
    members: tuple[str, ...]


PELVIS = RigidPart("pelvis", ("hip_l", "hip_r"), "spine", ("hip_l", "hip_r", "spine"))
CHEST = RigidPart("chest", ("shoulder_l", "shoulder_r"), "neck", ("neck", "shoulder_l", "shoulder_r"))


def _part_frames(p: np.ndarray, part: RigidPart) -> np.ndarray:
    root = p[..., _I[part.root], :]
    return frames_from(p[..., _I[part.axis[0]], :] - p[..., _I[part.axis[1]], :],
                       p[..., _I[part.up], :] - root)


VOLUME_JOINTS: dict[str, tuple[str, str]] = {
    "head": ("head", "head_top"), "neck": ("neck", "head"), "trunk_low": ("pelvis", "spine"),
    "trunk_mid": ("spine", "chest"), "trunk_high": ("chest", "neck"), "pelvis": ("hip_l", "hip_r"),
    "shoulders": ("shoulder_l", "shoulder_r"),
    **{f"{part}_{s}": (f"{a}_{s}", f"{b}_{s}") for s in SIDES for part, a, b in (
        ("thigh", "hip", "knee"), ("shank", "knee", "ankle"), ("foot", "ankle", "toe"),
        ("upper_arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"))},
}
"""The two joint particles that carry each volume of core.body.volumes.body_volumes: a push on the volume
at parameter t of its axis goes to them with weights (1 - t, t) (the head sphere: fixed weights)."""


_FACE_NORMALS = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0],
                          [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
_C1, _C2 = [1, 2, 0], [2, 0, 1]
"""Index rolls for cross products without np.cross (a x b = a[_C1] b[_C2] - a[_C2] b[_C1])."""


def _overlaps(lo: np.ndarray, hi: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray, per: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row // per, row % per, box) of every overlapping (row, box) pair of axis-aligned boxes
    (rows (n, 3); one axis at a time: contiguous 2-D comparisons are the fastest in numpy)."""
    lo_t, hi_t = lo.T, hi.T
    near = (lo_t[0][:, None] < box_hi[:, 0]) & (hi_t[0][:, None] > box_lo[:, 0])
    for k in (1, 2):
        near &= lo_t[k][:, None] < box_hi[:, k]
        near &= hi_t[k][:, None] > box_lo[:, k]
    row, box = np.nonzero(near)
    return row // per, row % per, box


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum(v * v, axis=-1))


def sole_line(ankle: np.ndarray, ball: np.ndarray, stature: float) -> tuple[np.ndarray, np.ndarray]:
    """core.body.volumes.sole_line in fewer numpy calls (the same heel and ball centres)."""
    r = RATIOS
    u = ball - ankle
    u = u / np.maximum(_norm(u), 1e-12)[:, None]
    hn = np.sqrt(u[:, 0] ** 2 + u[:, 1] ** 2)
    ok = hn > 1e-9
    ih = 1.0 / np.where(ok, hn, 1.0)
    w = np.stack([np.where(ok, -u[:, 2] * u[:, 0] * ih, 0.0), np.where(ok, -u[:, 2] * u[:, 1] * ih, u[:, 2]),
                  np.where(ok, hn, -u[:, 1])], axis=1)
    alpha = np.arctan2(r["ankle_height"] - r["toe_height"], r["toe_forward"])
    e = u * np.cos(alpha) + w * np.sin(alpha)
    down = (u * np.sin(alpha) - w * np.cos(alpha)) * ((r["ankle_height"] - r["r_foot"]) * stature)
    return (ankle + down - e * ((r["heel_back"] - r["r_foot"]) * stature),
            ankle + down + e * (r["toe_forward"] * stature))


class Environment:
    """The solid mock-up parts of a layout as boxes, and which volume may meet which box."""

    def __init__(self, layout: Layout, target: Manikin) -> None:
        self.layout = layout
        self.stature = target.stature
        boxes = part_boxes(layout)
        self.box_names = tuple(boxes)
        self.lo = np.array([boxes[n][0] for n in self.box_names])
        self.hi = np.array([boxes[n][1] for n in self.box_names])
        # the ground and the car floor are solid all the way down: as the thin slabs of the mock-up a
        # volume whose axis got below one would be pushed out through its underside, deeper still
        for name, bottom in (("ground", -SOLID_DEPTH), ("car_floor", 0.0)):
            if name in self.box_names:
                k = self.box_names.index(name)
                self.lo[k, 2] = min(self.lo[k, 2], bottom)
        probe = body_volumes(target.rest[None], target.stature)
        self.volume_names = tuple(c.name for c in probe)
        self.radius = np.array([c.radius for c in probe])
        self.va = np.array([_I[VOLUME_JOINTS[c.name][0]] for c in probe])
        self.vb = np.array([_I[VOLUME_JOINTS[c.name][1]] for c in probe])
        self.fixed_t = np.array([HEAD_CENTRE_FRACTION if c.name == "head" else np.nan for c in probe])
        self.pairs = np.ones((len(probe), len(self.box_names)), bool)
        self.is_head = np.array([n == "head" for n in self.volume_names])
        self.is_foot = np.array([n.startswith("foot_") for n in self.volume_names])
        self.is_trunk_low = np.array([n == "trunk_low" for n in self.volume_names])
        # broad-phase radii around the two joint particles: the head sphere lies between head and
        # crown, the foot capsule reaches heel_back behind and ankle_height below the ankle
        foot_reach = float(np.hypot(RATIOS["heel_back"], RATIOS["ankle_height"])) * target.stature
        self.broad_r = self.radius + MARGIN + np.where(self.is_foot, foot_reach, 0.0)
        self.obstacles = np.array([k for k, n in enumerate(self.box_names) if n not in SUPPORTS], int)
        vols, groups = [], []
        for g, members in enumerate(KEEP_GROUPS.values()):
            for name in members:
                vols.append(self.volume_names.index(name))
                groups.append(g)
        self.keep_volumes = np.array(vols, int)
        self.keep_group = np.array(groups, int)

    def support(self, points: np.ndarray) -> np.ndarray:
        """Height of the highest box top under each point (..., 3) that is not more than
        SUPPORT_REACH above it (the ground at least)."""
        x, y, z = points[..., 0:1], points[..., 1:2], points[..., 2:3]
        inside = ((x >= self.lo[:, 0]) & (x <= self.hi[:, 0]) & (y >= self.lo[:, 1]) & (y <= self.hi[:, 1])
                  & (self.hi[:, 2] <= z + SUPPORT_REACH))
        tops = np.where(inside, self.hi[:, 2], -np.inf)
        return np.maximum(np.max(tops, axis=-1), 0.0)


@dataclass
class Contacts:
    """Held joints per frame: feet (ball and ankle targets, NaN when free) and the seated pelvis height."""

    toe: np.ndarray
    """(F, 2, 3) target of the ball of the left / right foot; NaN rows are free."""
    ankle: np.ndarray
    """(F, 2, 3) ankle target, set wherever ``toe`` is."""
    pelvis_z: np.ndarray
    """(F,) mid-hip height while seated, NaN when not seated."""

    @classmethod
    def free(cls, frames: int) -> Contacts:
        return cls(np.full((frames, 2, 3), np.nan), np.full((frames, 2, 3), np.nan), np.full(frames, np.nan))

    def held(self) -> np.ndarray:
        """(F, 2) bool: foot held."""
        return np.isfinite(self.toe[..., 0])

    def take(self, rows: np.ndarray) -> Contacts:
        return Contacts(self.toe[rows], self.ankle[rows], self.pelvis_z[rows])

    def copy(self) -> Contacts:
        return Contacts(self.toe.copy(), self.ankle.copy(), self.pelvis_z.copy())


class Projector:
    """Projects poses of one target in one layout (rest shapes, lengths, index arrays and boxes
    prepared once, so that a pass is a fixed, small number of numpy calls over all its frames)."""

    def __init__(self, target: Manikin, layout: Layout) -> None:
        self.target = target
        self.env = Environment(layout, target)
        rest = target.rest
        self.len = {b: target.length(b) for b in JOINTS if b != "pelvis"}
        self._rigid_idx = [np.array([_I[part.root]] + [_I[m] for m in part.members])
                           for part in (PELVIS, CHEST)]
        self._rigid_all = np.stack(self._rigid_idx)
        self.offsets = {}
        self._parts = []
        for part in (PELVIS, CHEST):
            frame = _part_frames(rest, part)
            root = rest[_I[part.root]]
            self.offsets[part.root] = np.array([frame.T @ (rest[_I[m]] - root) for m in part.members])
            self._parts.append((_I[part.root], _I[part.axis[0]], _I[part.axis[1]], _I[part.up],
                                np.array([_I[m] for m in part.members]), self.offsets[part.root].T.copy()))
        levels = ((("spine", "chest"), ("hip_l", "knee_l"), ("hip_r", "knee_r")),
                  (("neck", "head"), ("shoulder_l", "elbow_l"), ("shoulder_r", "elbow_r"),
                   ("knee_l", "ankle_l"), ("knee_r", "ankle_r")),
                  (("head", "head_top"), ("elbow_l", "wrist_l"), ("elbow_r", "wrist_r"),
                   ("ankle_l", "toe_l"), ("ankle_r", "toe_r")))
        self._levels = [(np.array([_I[a] for a, _ in lv]), np.array([_I[b] for _, b in lv]),
                         np.array([self.len[b] for _, b in lv])[None, :]) for lv in levels]
        self._hips = np.array([_I["hip_l"], _I["hip_r"]])
        self._knees = np.array([_I["knee_l"], _I["knee_r"]])
        self._legs = np.array([[_I[f"{j}_{s}"] for j in ("knee", "ankle", "toe")] for s in SIDES])
        self._l1 = np.array([self.len[f"knee_{s}"] for s in SIDES])
        self._l2 = np.array([self.len[f"ankle_{s}"] for s in SIDES])
        self._lf = np.array([self.len[f"toe_{s}"] for s in SIDES])[None, :, None]
        self._reach_len = (self._l1 + self._l2) * (1.0 - 1e-7)
        self._pelvis_all = np.array([_I["pelvis"]] + [_I[m] for m in PELVIS.members])
        self._soles = np.array([_I[f"{j}_{s}"] for s in SIDES for j in ("toe", "ankle")])
        self._sole_heights = np.array([target.toe_height, target.ankle_height] * 2)

    # ------------------------------------------------------------------ lengths pass
    def _place_part(self, p: np.ndarray, k: int) -> None:
        """Members of rigid part k placed from the frame fitted to the current particles."""
        root, ia, ib, iu, members, off = self._parts[k]
        r = p[:, root]
        x = p[:, ia] - p[:, ib]
        x = x / np.maximum(_norm(x), 1e-12)[:, None]
        up = p[:, iu] - r
        z = up - np.sum(up * x, axis=1)[:, None] * x
        z = z / np.maximum(_norm(z), 1e-12)[:, None]
        y = z[:, _C1] * x[:, _C2] - z[:, _C2] * x[:, _C1]
        frames = np.stack((x, y, z), axis=2)
        p[:, members] = r[:, None, :] + np.matmul(frames, off).transpose(0, 2, 1)

    def _chains(self, p: np.ndarray, level: int) -> None:
        """The independent links of one tree level at their lengths (child along parent -> child)."""
        a, b, ln = self._levels[level]
        pa = p[:, a]
        d = p[:, b] - pa
        n = _norm(d)
        small = n < 1e-12
        if small.any():  # a child on its parent: straight up
            d = np.where(small[..., None], np.array([0.0, 0.0, 1.0]), d)
            n = np.where(small, 1.0, n)
        p[:, b] = pa + d * (ln / n)[..., None]

    def lengths_pass(self, p: np.ndarray, contacts: Contacts | None) -> np.ndarray:
        """Every link at its length (exactly), rigid pelvis and chest, held feet reached."""
        held = None
        if contacts is not None:
            seated = np.isfinite(contacts.pelvis_z)
            if seated.any():
                p[:, _I["pelvis"], 2] = np.where(seated, contacts.pelvis_z, p[:, _I["pelvis"], 2])
            held = np.isfinite(contacts.ankle[..., 0])
            if not held.any():
                held = None
        self._place_part(p, 0)
        if held is not None:
            ankle_t = np.where(held[..., None], contacts.ankle, 0.0)
            self._reach(p, held, ankle_t)
        self._chains(p, 0)
        self._place_part(p, 1)
        self._chains(p, 1)
        self._chains(p, 2)
        if held is not None:
            self._leg_ik(p, held, ankle_t, np.where(held[..., None], contacts.toe, 0.0))
        return p

    def _reach(self, p: np.ndarray, held: np.ndarray, ankle_t: np.ndarray) -> None:
        """Move the pelvis towards held ankles that are out of the legs' reach (twice)."""
        for _ in range(2):
            d = ankle_t - p[:, self._hips]
            dist = _norm(d)
            excess = np.where(held, np.maximum(dist - self._reach_len, 0.0), 0.0)
            if not excess.any():
                return
            shift = np.sum((excess / np.maximum(dist, 1e-12))[..., None] * d, axis=1)
            p[:, self._pelvis_all] += shift[:, None, :]

    def reach_shift(self, p: np.ndarray, contacts: Contacts) -> np.ndarray:
        """(F, 3) how far the lengths pass would move the pelvis towards held feet out of reach (the
        shift synthesis spreads in time before projecting, so a hold ending does not drop the body)."""
        held = np.isfinite(contacts.ankle[..., 0])
        if not held.any():
            return np.zeros((p.shape[0], 3))
        q = p.copy()
        seated = np.isfinite(contacts.pelvis_z)
        q[:, _I["pelvis"], 2] = np.where(seated, contacts.pelvis_z, q[:, _I["pelvis"], 2])
        self._place_part(q, 0)
        before = q[:, _I["pelvis"]].copy()
        self._reach(q, held, np.where(held[..., None], contacts.ankle, 0.0))
        return q[:, _I["pelvis"]] - before

    def _leg_ik(self, p: np.ndarray, held: np.ndarray, ankle_t: np.ndarray, toe_t: np.ndarray) -> None:
        """Both legs with a held foot as analytic two-bone chains onto the ankle target, the knee in
        the plane of its current particle (which is how a pushed knee swivels about hip-ankle)."""
        hip = p[:, self._hips]
        l1, l2 = self._l1, self._l2
        d = ankle_t - hip
        dist = _norm(d)
        u = d / np.maximum(dist, 1e-12)[..., None]
        dc = np.clip(dist, np.abs(l1 - l2) + 1e-9, l1 + l2)
        a = (l1 * l1 - l2 * l2 + dc * dc) / (2.0 * dc)
        h = np.sqrt(np.maximum(l1 * l1 - a * a, 0.0))
        k = p[:, self._knees] - hip
        n = k - np.sum(k * u, axis=-1)[..., None] * u
        nn = _norm(n)
        n = np.where((nn > 1e-12)[..., None], n / np.maximum(nn, 1e-12)[..., None],
                     np.array([0.0, -1.0, 0.0]))
        knee = hip + a[..., None] * u + h[..., None] * n
        e = ankle_t - knee
        ankle = knee + e * (l2 / np.maximum(_norm(e), 1e-12))[..., None]
        f = toe_t - ankle
        toe = ankle + f * (self._lf[..., 0] / np.maximum(_norm(f), 1e-12))[..., None]
        legs = self._legs
        p[:, legs] = np.where(held[:, :, None, None], np.stack((knee, ankle, toe), axis=2), p[:, legs])

    # ------------------------------------------------------------------ collision pass
    def candidates(self, p: np.ndarray, pairs: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Broad phase: (frame, volume, box) index arrays whose bounding boxes overlap, from the
        volumes' joint particles and conservative radii (no capsule is built for far frames).

        Long runs of frames are first tested in chunks of BROAD_CHUNK frames (the union of a
        volume's boxes over the chunk), and only the chunks' near pairs frame by frame."""
        env = self.env
        a, b = p[:, env.va], p[:, env.vb]
        r = env.broad_r[None, :, None]
        lo, hi = np.minimum(a, b) - r, np.maximum(a, b) + r
        nf, nv = lo.shape[:2]
        if nf < 2 * BROAD_CHUNK:
            f, c, bx = _overlaps(lo.reshape(-1, 3), hi.reshape(-1, 3), env.lo, env.hi, nv)
        else:
            pad = -nf % BROAD_CHUNK
            if pad:
                lo = np.concatenate([lo, np.repeat(lo[-1:], pad, axis=0)])
                hi = np.concatenate([hi, np.repeat(hi[-1:], pad, axis=0)])
            shape = (-1, BROAD_CHUNK, nv, 3)
            k, c, bx = _overlaps(lo.reshape(shape).min(axis=1).reshape(-1, 3),
                                 hi.reshape(shape).max(axis=1).reshape(-1, 3), env.lo, env.hi, nv)
            f = (k[:, None] * BROAD_CHUNK + np.arange(BROAD_CHUNK)).ravel()
            c = np.repeat(c, BROAD_CHUNK)
            bx = np.repeat(bx, BROAD_CHUNK)
            flo, fhi = lo[f, c], hi[f, c]
            keep = np.flatnonzero((f < nf) & np.all((flo < env.hi[bx]) & (fhi > env.lo[bx]), axis=1))
            f, c, bx = f[keep], c[keep], bx[keep]
        if pairs is not None:
            keep = np.flatnonzero(pairs[c, bx])
            f, c, bx = f[keep], c[keep], bx[keep]
        return f, c, bx

    def collide(self, p: np.ndarray, contacts: Contacts | None) -> np.ndarray:
        """Push volumes out of the boxes and free sole points above their support (in place);
        returns (F,) bool: the frames where anything needed a push larger than PUSH_TOL."""
        return self._collide(p, contacts) > MARGIN + PUSH_TOL

    def _collide(self, p: np.ndarray, contacts: Contacts | None) -> np.ndarray:
        """collide, returning (F,) the largest push each frame needed (m; pushes go to MARGIN).

        A rigid part (pelvis, chest) moves as a whole by the mean push of its pushed members; a
        seated pelvis pushed up by the cushion lifts its held height (``contacts.pelvis_z``)."""
        nf = p.shape[0]
        free = np.ones((nf, 4), bool)
        if contacts is not None:
            held = np.isfinite(contacts.toe[..., 0])
            free = ~held[:, [0, 0, 1, 1]]
        hit = np.zeros(nf)
        f, c, bx = self.candidates(p)
        if f.size:
            inv_mass = np.ones((nf, len(JOINTS)))
            inv_mass[:, self._soles] = free
            a, b = self._capsules(p, f, c)
            delta, touched = self._push(inv_mass, a, b, f, c, bx, hit)
            self._rigid(delta, touched)
            if contacts is not None:
                lift = np.maximum(delta[:, _I["pelvis"], 2], 0.0)
                contacts.pelvis_z += lift  # NaN (not seated) stays NaN
        else:
            delta = np.zeros_like(p)
        pts = p[:, self._soles]
        low = self.env.support(pts) + self._sole_heights - pts[..., 2]
        low = np.where((low > 1e-6) & free, low, 0.0)
        delta[:, self._soles, 2] += low
        hit = np.maximum(hit, np.max(low, axis=1))
        p += delta
        return hit

    def _capsules(self, p: np.ndarray, f: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Axis end points (n, 3) of volume c at frame f (core.body.volumes's shapes), built only there."""
        env = self.env
        a = p[f, env.va[c]]
        b = p[f, env.vb[c]]
        head = env.is_head[c]
        if head.any():
            centre = a[head] + HEAD_CENTRE_FRACTION * (b[head] - a[head])
            a[head] = centre
            b[head] = centre
        foot = env.is_foot[c]
        if foot.any():
            heel, ball = sole_line(a[foot], b[foot], env.stature)
            a[foot], b[foot] = heel, ball
        low = env.is_trunk_low[c]
        if low.any():  # the lower trunk starts part-way up the pelvis->spine link, as in core.body.volumes
            a[low] = a[low] + TRUNK_LOW_START * (b[low] - a[low])
        return a, b

    def _push(self, inv_mass, a, b, f, c, bx, hit) -> tuple[np.ndarray, np.ndarray]:
        """(F, joints, 3) position-based push of every penetrating (volume, box) pair, shared by the
        pair's two joint particles (barycentric weight x inverse mass); hit (F,): the largest need.
        Returns the push and (F, joints) which joints carry a penetrating volume."""
        env = self.env
        nf = inv_mass.shape[0]
        seg = b - a
        lo, hi = env.lo[bx], env.hi[bx]
        u = closest_segment_param(a, seg, lo, hi)
        x = a + u[:, None] * seg
        d = x - np.clip(x, lo, hi)
        dist = _norm(d)
        gaps = np.concatenate([x - lo, hi - x], axis=1)
        face = np.argmin(gaps, axis=1)
        inside = dist <= 1e-9  # the axis enters the box: leave through the nearest face
        depth = np.where(inside, -gaps[np.arange(face.size), face], dist)
        need = env.radius[c] + MARGIN - depth
        normal = np.where(inside[:, None], _FACE_NORMALS[face], d / np.maximum(dist, 1e-12)[:, None])
        pos = np.flatnonzero(need > 0.0)
        if not pos.size:
            return np.zeros((nf, len(JOINTS), 3)), np.zeros((nf, len(JOINTS)), bool)
        f, c, u, normal, need = f[pos], c[pos], u[pos], normal[pos], need[pos]
        ja, jb = env.va[c], env.vb[c]
        u = np.where(env.is_head[c], HEAD_CENTRE_FRACTION, u)
        # the lower trunk starts part-way up its link: its axis parameter, on the pelvis->spine link
        u = np.where(env.is_trunk_low[c], TRUNK_LOW_START + (1.0 - TRUNK_LOW_START) * u, u)
        wa, wb = inv_mass[f, ja], inv_mass[f, jb]
        ca, cb = 1.0 - u, u
        den = wa * ca * ca + wb * cb * cb
        ok = den > 1e-12
        # a push whose one end is held moves the other end by need / lever: bounded per pass
        lam = np.where(ok, np.minimum(need / np.where(ok, den, 1.0), MAX_PUSH), 0.0)
        nj = len(JOINTS)
        where = np.concatenate([f * nj + ja, f * nj + jb])
        amount = np.concatenate([wa * ca * lam, wb * cb * lam])[:, None] * np.concatenate([normal, normal])
        flat = (where[:, None] * 3 + np.arange(3)).ravel()
        delta = np.bincount(flat, amount.ravel(), minlength=nf * nj * 3).reshape(nf, nj, 3)
        np.maximum.at(hit, f, np.where(ok, need, 0.0))  # > MARGIN: still in, not merely near
        touched = np.zeros(nf * nj, bool)
        touched[where] = True
        return delta, touched.reshape(nf, nj)

    def _rigid(self, delta: np.ndarray, touched: np.ndarray) -> None:
        """The pelvis and chest move as wholes: the members and root no volume touched take the mean
        push of the touched ones (so a push on a hip or a shoulder is not lost to the rigid fit).
        Touched means carrying a penetrating volume, whatever its share of the push: a joint at a
        volume's far end keeps its (small) own push rather than taking the others'."""
        idx = self._rigid_all
        d = delta[:, idx]  # (F, 2 parts, 4, 3)
        pushed = touched[:, idx]
        count = np.sum(pushed, axis=-1)
        mean = np.sum(d, axis=2) / np.maximum(count, 1)[..., None]
        delta[:, idx] = np.where(pushed[..., None], d, mean[:, :, None, :])

    def penetration(self, p: np.ndarray, pairs: np.ndarray | None = None) -> np.ndarray:
        """(F,) deepest penetration (m, >= 0) of any volume into any box it may not enter."""
        out = np.zeros(p.shape[0])
        f, c, bx = self.candidates(p, pairs)
        if not f.size:
            return out
        a, b = self._capsules(p, f, c)
        env = self.env
        dist = exact_segment_box_distance(a, b, env.lo[bx], env.hi[bx])
        np.maximum.at(out, f, np.maximum(env.radius[c] - dist, 0.0))
        return out

    def _closest(self, p: np.ndarray, f: np.ndarray, c: np.ndarray, bx: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(n,) signed clearance (m; negative inside) of volume c at frame f to box bx, and (n, 3)
        the unit direction that increases it (out of the box through the nearest face when inside)."""
        env = self.env
        a, b = self._capsules(p, f, c)
        seg = b - a
        lo, hi = env.lo[bx], env.hi[bx]
        x = a + closest_segment_param(a, seg, lo, hi)[:, None] * seg
        d = x - np.clip(x, lo, hi)
        dist = _norm(d)
        gaps = np.concatenate([x - lo, hi - x], axis=1)
        face = np.argmin(gaps, axis=1)
        inside = dist <= 1e-9
        depth = np.where(inside, -gaps[np.arange(face.size), face], dist)
        normal = np.where(inside[:, None], _FACE_NORMALS[face], d / np.maximum(dist, 1e-12)[:, None])
        return depth - env.radius[c], normal

    def group_clearance(self, p: np.ndarray, cap: float = KEEP_CAP) -> tuple[np.ndarray, np.ndarray]:
        """(F, groups) clearance of each KEEP_GROUPS body part to the nearest obstacle (not the
        supports), capped at ``cap``, and (F, groups, 3) the direction that increases it (0 where
        nothing is within ``cap``).  Only volume-box pairs whose bounding boxes come within ``cap``
        are measured exactly."""
        env = self.env
        nf, ng = p.shape[0], len(KEEP_GROUPS)
        out = np.full((nf, ng), cap)
        normal = np.zeros((nf, ng, 3))
        vols, obs = env.keep_volumes, env.obstacles
        a, b = p[:, env.va[vols]], p[:, env.vb[vols]]
        r = (env.broad_r[vols] + cap)[None, :, None]
        lo, hi = np.minimum(a, b) - r, np.maximum(a, b) + r
        near = np.all((lo[:, :, None] < env.hi[obs]) & (hi[:, :, None] > env.lo[obs]), axis=-1)
        f, v, k = np.nonzero(near)
        if not f.size:
            return out, normal
        c, bx = vols[v], obs[k]
        clear, nrm = self._closest(p, f, c, bx)
        key = f * ng + env.keep_group[v]
        order = np.lexsort((clear, key))
        first = order[np.concatenate([[True], np.diff(key[order]) != 0])]
        first = first[clear[first] < cap]
        out.reshape(-1)[key[first]] = clear[first]
        normal.reshape(-1, 3)[key[first]] = nrm[first]
        return out, normal

    def deepest(self, p: np.ndarray) -> tuple[float, int, str, str]:
        """(depth m >= 0, frame, volume, box) of the deepest penetration of any volume into any solid
        part (ground included); depth 0 and frame -1 when nothing is in."""
        f, c, bx = self.candidates(p)
        if not f.size:
            return 0.0, -1, "", ""
        a, b = self._capsules(p, f, c)
        env = self.env
        depth = env.radius[c] - exact_segment_box_distance(a, b, env.lo[bx], env.hi[bx])
        k = int(np.argmax(depth))
        if depth[k] <= 0.0:
            return 0.0, -1, "", ""
        return float(depth[k]), int(f[k]), env.volume_names[c[k]], env.box_names[bx[k]]

    # ------------------------------------------------------------------ the projection
    def project(self, positions: np.ndarray, contacts: Contacts | None = None, collide: bool = True,
                iterations: int = ITERATIONS) -> np.ndarray:
        """(F, joints, 3) poses projected onto lengths, contacts and (when collide) the mock-up."""
        return self.project_contacts(positions, contacts, collide, iterations)[0]

    def project_contacts(self, positions: np.ndarray, contacts: Contacts | None = None,
                         collide: bool = True, iterations: int = ITERATIONS
                         ) -> tuple[np.ndarray, Contacts | None]:
        """Like project, also returning the contacts as held in the end (a seated pelvis may have
        been lifted; a foot hold released where nothing else could clear the body, the last resort).

        After the first lengths pass, only the frames where something was pushed are passed again."""
        p = np.array(positions, dtype=float, copy=True)
        c = contacts.copy() if contacts is not None else None
        self.lengths_pass(p, c)
        if not collide:
            return p, c
        rows = self._iterate(p, c, np.arange(p.shape[0]), iterations)
        if rows.size:
            if c is not None and c.held()[rows].any():
                # last resort: release the foot holds on the frames nothing else could clear
                free = rows[self.penetration(p[rows]) > RELEASE_DEPTH]
                c.toe[free] = np.nan
                c.ankle[free] = np.nan
            self._iterate(p, c, rows, RELEASE_PASSES * iterations)
        return p, c

    def _iterate(self, p: np.ndarray, c: Contacts | None, rows: np.ndarray, iterations: int) -> np.ndarray:
        """Collision and lengths passes on the given frames until nothing moves; returns the frames
        still in after the last pass, and those with a held foot that stopped getting out (from
        STALL_PASSES passes on, their deepest push shrank by less than STALL_RATIO a pass: the held
        joints block them, only releasing the hold can help, more passes would be wasted).  Free
        frames always get every pass (stopping slow ones early was measured to leave more in)."""
        stuck = []
        prev = None
        for k in range(iterations):
            if not rows.size:
                break
            sub = p[rows]
            sub_c = c.take(rows) if c is not None else None
            depth = self._collide(sub, sub_c)
            if sub_c is not None:
                c.pelvis_z[rows] = sub_c.pelvis_z
            p[rows] = self.lengths_pass(sub, sub_c)
            moving = depth > MARGIN + PUSH_TOL
            if k >= STALL_PASSES - 1 and sub_c is not None:
                stall = moving & (depth > STALL_RATIO * prev) & np.any(sub_c.held(), axis=1)
                stuck.append(rows[stall])
                moving &= ~stall
            rows, prev = rows[moving], depth[moving]
        return np.sort(np.concatenate([rows] + stuck)) if stuck else rows
