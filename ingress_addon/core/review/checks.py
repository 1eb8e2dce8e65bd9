"""Physical checks of a motion in its mock-up: what any captured or synthesised ingress must satisfy.

These run on joint positions only (add-on frame, metres), so they apply to a BVH of any skeleton
once it is mapped and converted (core.io.capture), to the sample generator's clips and to synthesised
motions alike.  Each check returns a dict with its measured numbers and `ok`:

* body: every body volume (core.body.volumes) against every solid mock-up part (seat cushion and back, car
  floor, sill, roof rail, pillars, roof and cant rail, ground) penetrates by at most PENETRATION_MAX
  (5 mm: skin and seat trim give a little, and volumes made of capsules are approximate);
* headroom: the head's clearance to the roof over the seat, over the clip and at the end (seated);
* links: every link length constant within LINK_TOL (a BVH skeleton's bones are rigid);
* smooth: every joint's acceleration (second difference x fps^2) at most ACCEL_MAX;
* feet: a weight-bearing foot does not slide (needs the events: before its foot-off on the ground,
  after its landing on the car floor), measured at the ball of the foot, which a rising heel pivots
  about, and at the ankle while the heel is down;
* seated: at the end the pelvis is over the cushion and the feet rest on the car floor.

`check_motion` runs them all; `tools/make_sample_data.py` rejects generated draws that fail them and
`python -m ingress_addon check DIR` runs them on a folder of BVH files.
"""

from __future__ import annotations

import numpy as np

from ..body import volumes as body
from ..body.skeleton import JOINTS, LINKS
from ..car.layout import Layout
from ..car.mockup import SEAT_SIZE

LINK_TOL = 1e-4
PENETRATION_MAX = 0.005
SLIDE_MAX = 0.010
FLAT_HEEL = 0.010
"""The heel counts as down while the foot volume's heel end is within this of its support (m)."""
ACCEL_MAX = 60.0
"""m/s^2 for any joint: in normal walking the toe and heel reach about 50-60 m/s^2 around toe-off
and heel strike (Winter 2009, ch. 2 data); an unhurried ingress stays below it, a frame-to-frame
speed jump does not."""
SEATED_FOOT = 0.01
"""At the end both feet are within this of the car floor (m)."""


def _j(p: np.ndarray, name: str) -> np.ndarray:
    return p[:, JOINTS.index(name)]


def body_parts(p: np.ndarray, stature: float, layout: Layout) -> dict:
    """Deepest penetration of the body volumes into each solid part (parts=None: all of them)."""
    per_part: dict[str, dict] = {}
    for (vol, part), c in body.clearances(p, stature, layout, parts=None).items():
        i = int(np.argmin(c))
        if part not in per_part or c[i] < per_part[part]["min_m"]:
            per_part[part] = {"min_m": float(c[i]), "volume": vol, "frame": i}
    worst = min(per_part, key=lambda k: per_part[k]["min_m"])
    return {
        "ok": all(v["min_m"] >= -PENETRATION_MAX for v in per_part.values()),
        "min_m": per_part[worst]["min_m"],
        "part": worst,
        "volume": per_part[worst]["volume"],
        "frame": per_part[worst]["frame"],
        "parts": per_part,
    }


def headroom(p: np.ndarray, stature: float, layout: Layout) -> dict:
    """The head's clearance to the roof panel (m): minimum over the clip and at the last frame."""
    cl = body.clearances(p, stature, layout, parts=("roof",), volumes=("head",))[("head", "roof")]
    return {"ok": float(cl.min()) >= -PENETRATION_MAX, "min_m": float(cl.min()), "frame": int(np.argmin(cl)),
            "seated_m": float(cl[-1])}


def link_lengths(p: np.ndarray) -> dict:
    idx = {j: i for i, j in enumerate(JOINTS)}
    worst, which = 0.0, ""
    for a, b in LINKS:
        ln = np.linalg.norm(p[:, idx[b]] - p[:, idx[a]], axis=1)
        spread = float(ln.max() - ln.min())
        if spread > worst:
            worst, which = spread, f"{a}-{b}"
    return {"ok": worst <= LINK_TOL, "max_spread_m": worst, "link": which}


def smooth(p: np.ndarray, fps: float) -> dict:
    acc = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1) * fps**2
    f, j = np.unravel_index(int(np.argmax(acc)), acc.shape)
    return {"ok": float(acc.max()) <= ACCEL_MAX, "max_accel": float(acc.max()), "joint": JOINTS[j],
            "frame": int(f) + 1}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of True."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(int)))
    return list(zip(d[::2], d[1::2]))


def foot_contact_height(p: np.ndarray, side: str, stature: float, layout: Layout) -> tuple[np.ndarray, ...]:
    """(heel, ball) heights of the foot volume's underside above its support (m, (F,) each): the ground
    outside the door plane, the car floor once the point is past the sill, NaN above the sill."""
    heel, ball = body.sole_line(_j(p, f"ankle_{side}"), _j(p, f"toe_{side}"), stature)
    r = body.RATIOS["r_foot"] * stature
    out = []
    for pt in (heel, ball):
        sup = np.full(len(pt), np.nan)
        sup[pt[:, 1] < 0.0] = 0.0
        sup[pt[:, 1] >= layout.sill_width] = layout.floor_height
        out.append(pt[:, 2] - r - sup)
    return tuple(out)


def feet(
    p: np.ndarray, stature: float, layout: Layout, events: dict[str, int | None], first_foot: str
) -> dict:
    """Planted feet do not slide: before foot-off (ground) and after landing (car floor)."""
    out = {"ok": True, "max_slide_m": 0.0, "slide_where": ""}
    second = "r" if first_foot == "l" else "l"
    for side, n in ((first_foot, "1"), (second, "2")):
        off_f, land_f = events.get(f"foot{n}_off"), events.get(f"foot{n}_land")
        if off_f is None or land_f is None:
            return {"ok": False, "error": f"foot {n} has no foot-off or landing event"}
        heel_h, _ = foot_contact_height(p, side, stature, layout)
        toe, ankle = _j(p, f"toe_{side}"), _j(p, f"ankle_{side}")
        for phase, sl in (("ground", slice(0, max(off_f, 1))), ("floor", slice(land_f, None))):
            t = toe[sl]
            slide = float(np.max(np.linalg.norm(t[:, :2] - t[0, :2], axis=1)))
            a = ankle[sl]
            flat = np.nan_to_num(heel_h[sl], nan=1.0) <= FLAT_HEEL
            for r0, r1 in _runs(flat):
                af = a[r0:r1]
                slide = max(slide, float(np.max(np.linalg.norm(af[:, :2] - af[0, :2], axis=1))))
            if slide > out["max_slide_m"]:
                out["max_slide_m"], out["slide_where"] = slide, f"{side} {phase}"
    out["ok"] = out["max_slide_m"] < SLIDE_MAX
    return out


def seated(p: np.ndarray, stature: float, layout: Layout) -> dict:
    """Last frame: pelvis above the cushion top and over its footprint, both feet down on the car
    floor (within SEATED_FOOT), inboard of the sill and in front of the cushion."""
    sx, sy, sz = layout.seat_centre
    pel = _j(p, "pelvis")[-1]
    half_l, half_w = SEAT_SIZE[0] / 2, SEAT_SIZE[1] / 2
    in_xy = abs(pel[0] - sx) <= half_l and abs(pel[1] - sy) <= half_w
    above = pel[2] > sz
    lows = []
    for s in "lr":
        heel_h, ball_h = foot_contact_height(p[-1:], s, stature, layout)
        lows.append(float(np.nanmin([heel_h[0], ball_h[0]])) if not np.all(np.isnan([heel_h[0], ball_h[0]]))
                    else float("nan"))
    inboard = all(min(_j(p, f"ankle_{s}")[-1, 1], _j(p, f"toe_{s}")[-1, 1]) >= layout.sill_width
                  for s in "lr")
    front_edge = layout.forward * (layout.forward * sx + half_l)
    in_front = all(layout.forward * (_j(p, f"toe_{s}")[-1, 0] - front_edge) > 0.0 for s in "lr")
    ok = in_xy and above and all(abs(v) <= SEATED_FOOT for v in lows) and inboard and in_front
    return {"ok": bool(ok), "pelvis": pel.round(4).tolist(), "pelvis_on_cushion": bool(in_xy),
            "pelvis_above_seat_m": float(pel[2] - sz), "feet_above_floor_m": lows,
            "feet_inboard": bool(inboard), "toes_in_front_of_cushion": bool(in_front)}


def check_motion(
    p: np.ndarray,
    stature: float,
    layout: Layout,
    fps: float,
    events: dict[str, int | None] | None = None,
    first_foot: str | None = None,
) -> dict[str, dict]:
    """Every position-based check; `feet` only when the events (and the first foot) are given."""
    res = {
        "body": body_parts(p, stature, layout),
        "headroom": headroom(p, stature, layout),
        "links": link_lengths(p),
        "smooth": smooth(p, fps),
        "seated": seated(p, stature, layout),
    }
    if events is not None and first_foot in ("l", "r"):
        res["feet"] = feet(p, stature, layout, events, first_foot)
    else:
        res["feet"] = {"ok": False, "error": "events missing"}
    return res


def failures(res: dict[str, dict]) -> list[str]:
    """Names of the failed checks, each with its number."""
    out = []
    for name, r in res.items():
        if r.get("ok"):
            continue
        if "error" in r:
            out.append(f"{name}: {r['error']}")
        elif name == "body":
            out.append(f"body: {r['volume']} {-r['min_m'] * 1000:.1f} mm into {r['part']} "
                       f"at frame {r['frame']}")
        elif name == "headroom":
            out.append(f"headroom: head {-r['min_m'] * 1000:.1f} mm into the roof at frame {r['frame']}")
        elif name == "links":
            out.append(f"links: {r['link']} varies by {r['max_spread_m'] * 1000:.2f} mm")
        elif name == "smooth":
            out.append(f"smooth: {r['joint']} accelerates at {r['max_accel']:.0f} m/s^2 "
                       f"at frame {r['frame']}")
        elif name == "feet":
            out.append(f"feet: {r['slide_where']} foot slides {r['max_slide_m'] * 1000:.1f} mm")
        elif name == "seated":
            out.append("seated: not seated at the end")
        else:
            out.append(name)
    return out
