"""Ground-truth event frames of a generated clip, from the FOOT VOLUME touching its support.

This is a physical definition, deliberately not the event detector's (ingress_addon/core/feature/events.py
looks at joint heights above their own flat-foot level with a centimetre threshold and a speed
limit, as it must for real captures).  Here the generator knows the body: the foot is the
heel-to-ball capsule of core.body.volumes (its underside is the sole), and the support under a point is the
ground (y < 0), the sill top (0 <= y < sill_width) or the car floor (y >= sill_width).

* contact gap of a foot = the lowest gap between its capsule's underside (heel end and ball end)
  and the support under that end (core.review.checks.foot_contact_height, with the sill top over the sill);
* **foot off ground**: the first frame at which the gap exceeds CONTACT_GAP (the whole foot has left
  the ground it stood on from frame 0);
* **ankle crosses door plane**: the first frame with ankle_y >= 0;
* **hip crosses door plane**: the first frame with hip_y >= 0 (hip joint centre);
* **foot lands on car floor**: the first frame after its foot-off at which the gap to the car floor
  is at most CONTACT_GAP with both capsule ends inboard of the sill (the first touch);
* first foot = the foot that leaves the ground first; first hip = the hip that crosses first; a
  tie is an error (the generator never produces one);
* head crossing (not one of the 8 events; used for the strategy): first frame with head_y >= 0.
"""

from __future__ import annotations

import numpy as np

from ingress_addon.core.body import volumes as body
from ingress_addon.core.body.anthropometry import RATIOS
from ingress_addon.core.body.skeleton import EVENTS, JOINTS
from ingress_addon.core.car.layout import Layout

CONTACT_GAP = 0.001
"""A foot touches its support while its volume is within 1 mm of it: the written channels have
4 decimals (1e-6 m), so a planted foot is within a few micrometres; 1 mm separates touching from
lifting without depending on a speed or a noise level."""


def _j(positions: np.ndarray, name: str) -> np.ndarray:
    return positions[:, JOINTS.index(name)]


def support_height(y: np.ndarray, layout: Layout) -> np.ndarray:
    return np.where(y < 0.0, 0.0, np.where(y < layout.sill_width, layout.sill_height, layout.floor_height))


def foot_gap(
    positions: np.ndarray, side: str, stature: float, layout: Layout
) -> tuple[np.ndarray, np.ndarray]:
    """(gap to the support under the foot, both ends inboard of the sill) per frame."""
    heel, ball = body.sole_line(_j(positions, f"ankle_{side}"), _j(positions, f"toe_{side}"), stature)
    r = RATIOS["r_foot"] * stature
    gaps = [pt[:, 2] - r - support_height(pt[:, 1], layout) for pt in (heel, ball)]
    inboard = (heel[:, 1] >= layout.sill_width) & (ball[:, 1] >= layout.sill_width)
    return np.minimum(*gaps), inboard


def _first(mask: np.ndarray, start: int = 0) -> int | None:
    idx = np.flatnonzero(mask[start:])
    return int(idx[0]) + start if idx.size else None


def foot_events(
    positions: np.ndarray, side: str, stature: float, layout: Layout
) -> tuple[int | None, int | None, int | None]:
    """(off, ankle_cross, land) frames of one foot (None if it does not happen)."""
    gap, inboard = foot_gap(positions, side, stature, layout)
    off = _first(gap > CONTACT_GAP)
    cross = _first(_j(positions, f"ankle_{side}")[:, 1] >= 0.0)
    land = None if off is None else _first((gap <= CONTACT_GAP) & inboard, off)
    return off, cross, land


def crossing(positions: np.ndarray, joint: str) -> int | None:
    return _first(_j(positions, joint)[:, 1] >= 0.0)


def compute_events(positions: np.ndarray, stature: float, layout: Layout) -> dict:
    """{"events": {id: frame}, "first_foot", "first_hip", "head_cross"}; raises ValueError if an
    event is missing or ambiguous."""
    feet = {s: foot_events(positions, s, stature, layout) for s in ("l", "r")}
    for s, ev in feet.items():
        if None in ev:
            raise ValueError(f"foot {s}: events off/cross/land = {ev}, one is missing")
    if feet["l"][0] == feet["r"][0]:
        raise ValueError(f"both feet leave the ground at frame {feet['l'][0]}")
    first = "l" if feet["l"][0] < feet["r"][0] else "r"
    second = "r" if first == "l" else "l"
    hips = {s: crossing(positions, f"hip_{s}") for s in ("l", "r")}
    if None in hips.values():
        raise ValueError(f"hip crossings {hips}: one is missing")
    if hips["l"] == hips["r"]:
        raise ValueError(f"both hips cross the door plane at frame {hips['l']}")
    h1 = "l" if hips["l"] < hips["r"] else "r"
    h2 = "r" if h1 == "l" else "l"
    events = {
        "foot1_off": feet[first][0],
        "ankle1_cross": feet[first][1],
        "foot1_land": feet[first][2],
        "hip1_cross": hips[h1],
        "hip2_cross": hips[h2],
        "foot2_off": feet[second][0],
        "ankle2_cross": feet[second][1],
        "foot2_land": feet[second][2],
    }
    assert tuple(events) == EVENTS
    head = crossing(positions, "head")
    if head is None:
        raise ValueError("the head never crosses the door plane")
    return {
        "events": {k: int(v) for k, v in events.items()},
        "first_foot": first,
        "first_hip": h1,
        "head_cross": int(head),
    }
