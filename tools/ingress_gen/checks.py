"""Checks of a generated clip: the core's physical checks (ingress_addon.core.review.checks: body volumes
against every mock-up part, headroom, links, smoothness, feet, seated) plus what only generated data
has: joint rotations inside normal ranges (JOINT_RANGES, from the rig's local rotations), the truth
events holding at their frames (truth.py), and the strategy order (A: head before both hips; B: after).
"""

from __future__ import annotations

import numpy as np

from ingress_addon.core.body import volumes as body
from ingress_addon.core.body.skeleton import EVENTS, JOINTS
from ingress_addon.core.car.layout import Layout
from ingress_addon.core.review import checks as core_checks

from . import truth

ACCEL_MAX = core_checks.ACCEL_MAX
FRAME_PARTS = ("roof_rail", "pillar_front", "pillar_rear", "sill", "roof", "roof_side")
FRAME_CLEARANCE = 0.005
"""Generated motions keep this clearance (m) to the door frame and roof (they pass it without
touching); the core check only bounds penetration of any part by 5 mm."""

JOINT_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    # Normal ranges of motion, degrees.  Sources: American Academy of Orthopaedic Surgeons, *The
    # Clinical Measurement of Joint Motion* (Greene & Heckman 1994; active ROM of adults): hip flexion
    # 120 (knee flexed), extension 20-30, abduction 45, adduction 30, internal/external rotation 45;
    # knee flexion 135; ankle dorsiflexion 20, plantarflexion 50, inversion 35; elbow flexion 150;
    # shoulder flexion 180, extension 60.  Kapandji, *The Physiology of the Joints* (vol. 2-3): hip
    # flexion 120 active / 140 passive with the knee flexed, lateral rotation up to 60, knee flexion
    # 140 active / 160 passive.  Spine, neck and head limits are generous round values (the
    # generator's trunk and neck stay far inside them, see sample_data/README.md).
    # Where the two differ the larger value is used, rounded outward by at most 10 deg (hip flexion
    # 130, knee 150, hip rotation 50, dorsiflexion 30); the generator plans inside tighter limits
    # (generate.KNEE_MAX 135, HIP_FLEX_PLAN 126, HIP_ROT_PLAN 44, ANKLE_TWIST_PLAN 36, ...).
    # "twist" of the ankle is the foot's rotation about the shank axis (not in the tables; 40 is the
    # sum of the small talocrural and subtalar contributions, a generator choice).
    "knee": {"flexion": (-1.0, 150.0)},
    "hip": {"flexion": (-20.0, 130.0), "abduction": (-30.0, 45.0), "rotation": (-50.0, 50.0)},
    "ankle": {"plantarflexion": (-30.0, 50.0), "inversion": (-35.0, 35.0), "twist": (-40.0, 40.0)},
    "spine": {"flexion": (-30.0, 60.0), "lateral": (-30.0, 30.0), "twist": (-30.0, 30.0)},
    "chest": {"flexion": (-25.0, 45.0), "lateral": (-30.0, 30.0), "twist": (-35.0, 35.0)},
    "neck": {"flexion": (-45.0, 45.0), "lateral": (-30.0, 30.0), "twist": (-45.0, 45.0)},
    "head": {"flexion": (-30.0, 30.0), "lateral": (-20.0, 20.0), "twist": (-30.0, 30.0)},
    "shoulder": {"flexion": (-50.0, 170.0), "abduction": (-40.0, 170.0)},
    "elbow": {"flexion": (-1.0, 150.0)},
}


def _j(p: np.ndarray, name: str) -> np.ndarray:
    return p[:, JOINTS.index(name)]


def events(p: np.ndarray, stature: float, layout: Layout, tr: dict) -> dict:
    """Recompute the events (truth.py) and verify each at its frame: holds there, not one frame before."""
    try:
        got = truth.compute_events(p, stature, layout)
    except ValueError as e:
        return {"ok": False, "error": str(e)}
    ev = tr["events"]
    diffs = {k: got["events"][k] - ev[k] for k in EVENTS}
    ff = tr["first_foot"]
    sf = "r" if ff == "l" else "l"
    h1 = tr["first_hip"]
    h2 = "r" if h1 == "l" else "l"
    holds = {}
    for n, side in (("1", ff), ("2", sf)):
        gap, inboard = truth.foot_gap(p, side, stature, layout)
        f = ev[f"foot{n}_off"]
        holds[f"foot{n}_off"] = gap[f] > truth.CONTACT_GAP and (f == 0 or gap[:f].max() <= truth.CONTACT_GAP)
        f = ev[f"ankle{n}_cross"]
        ay = _j(p, f"ankle_{side}")[:, 1]
        holds[f"ankle{n}_cross"] = ay[f] >= 0 and (f == 0 or ay[:f].max() < 0)
        f = ev[f"foot{n}_land"]
        ok_land = (gap <= truth.CONTACT_GAP) & inboard
        holds[f"foot{n}_land"] = bool(ok_land[f]) and not ok_land[ev[f"foot{n}_off"] : f].any()
    for n, side in (("1", h1), ("2", h2)):
        f = ev[f"hip{n}_cross"]
        hy = _j(p, f"hip_{side}")[:, 1]
        holds[f"hip{n}_cross"] = hy[f] >= 0 and (f == 0 or hy[:f].max() < 0)
    ok = all(d == 0 for d in diffs.values()) and all(holds.values()) and got["first_foot"] == ff \
        and got["first_hip"] == h1
    return {"ok": bool(ok), "frame_diffs": diffs, "holds": {k: bool(v) for k, v in holds.items()},
            "recomputed": got["events"], "head_cross": got["head_cross"]}


def frame_clearance(p: np.ndarray, stature: float, layout: Layout) -> dict:
    """Generated motions pass the door frame and roof without touching (FRAME_CLEARANCE)."""
    c, vol, part, frame = body.min_clearance(p, stature, layout, parts=FRAME_PARTS)
    return {"ok": c >= FRAME_CLEARANCE, "min_m": c, "volume": vol, "part": part, "frame": frame}


def strategy_order(tr: dict, head_cross: int) -> dict:
    ev = tr["events"]
    hips = (ev["hip1_cross"], ev["hip2_cross"])
    if tr["strategy"] == "A_head_first":
        ok = head_cross < min(hips)
        lead = min(hips) - head_cross
    else:
        ok = head_cross > max(hips)
        lead = head_cross - max(hips)
    return {"ok": bool(ok), "head_cross": head_cross, "hips": hips, "lead_frames": int(lead)}


def _swing_twist(r: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Direction of `axis` after r, and the twist angle (rad) of r about it."""
    d = r @ axis
    a = np.broadcast_to(axis, d.shape)
    v = np.cross(a, d)
    c = np.sum(a * d, axis=-1)
    # swing = rotation taking axis to d (Rodrigues)
    vx = np.zeros(d.shape[:-1] + (3, 3))
    vx[..., 0, 1], vx[..., 0, 2] = -v[..., 2], v[..., 1]
    vx[..., 1, 0], vx[..., 1, 2] = v[..., 2], -v[..., 0]
    vx[..., 2, 0], vx[..., 2, 1] = -v[..., 1], v[..., 0]
    k = 1.0 / np.maximum(1.0 + c, 1e-9)
    swing = np.eye(3) + vx + (vx @ vx) * k[..., None, None]
    tw = np.swapaxes(swing, -1, -2) @ r
    # twist about `axis`: pick a perpendicular reference vector
    ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    ref = ref - axis * (ref @ axis)
    ref = ref / np.linalg.norm(ref)
    rr = tw @ ref
    ang = np.arctan2(np.sum(np.cross(ref, rr) * axis, axis=-1), np.sum(ref * rr, axis=-1))
    return d, ang


def _zyx(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R = Rz(g) Ry(b) Rx(a): returns (a about x, b about y, g about z) in degrees."""
    b = np.arcsin(np.clip(-r[:, 2, 0], -1, 1))
    a = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    g = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    return np.degrees(a), np.degrees(b), np.degrees(g)


def joint_angles(local: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """Anatomical angles (degrees) from world-frame local rotations (rest = upright standing)."""
    down = np.array([0.0, 0.0, -1.0])
    out: dict[str, dict[str, np.ndarray]] = {}
    for s, sg in (("l", 1.0), ("r", -1.0)):
        # hip: R = Rx(-flexion) Ry(-/+abduction) Rz(rotation) (flexion about the pelvis's lateral axis,
        # then ab/adduction about the floating axis, then axial rotation, as in the ISB convention)
        r = local[f"hip_{s}"]
        bb = np.arcsin(np.clip(r[:, 0, 2], -1, 1))
        aa = np.arctan2(-r[:, 1, 2], r[:, 2, 2])
        cc = np.arctan2(-r[:, 0, 1], r[:, 0, 0])
        out[f"hip_{s}"] = {
            "flexion": -np.degrees(aa),
            "abduction": -sg * np.degrees(bb),
            "rotation": sg * np.degrees(cc),
        }
        d = local[f"knee_{s}"] @ down
        out[f"knee_{s}"] = {"flexion": np.degrees(np.arctan2(d[:, 1], -d[:, 2]))}
        a, b, g = _zyx(local[f"ankle_{s}"])
        out[f"ankle_{s}"] = {"plantarflexion": a, "inversion": sg * b, "twist": g}
        d = local[f"shoulder_{s}"] @ down
        out[f"shoulder_{s}"] = {
            "flexion": np.degrees(np.arctan2(-d[:, 1], -d[:, 2])),
            "abduction": np.degrees(np.arcsin(np.clip(sg * d[:, 0], -1, 1))),
        }
        d = local[f"elbow_{s}"] @ down
        out[f"elbow_{s}"] = {"flexion": np.degrees(np.arctan2(-d[:, 1], -d[:, 2]))}
    for j in ("spine", "chest", "neck", "head"):
        a, b, g = _zyx(local[j])
        out[j] = {"flexion": a, "lateral": b, "twist": g}
    return out


def angle_ranges(local: dict[str, np.ndarray]) -> dict:
    ang = joint_angles(local)
    bad = []
    extremes = {}
    for joint, comps in ang.items():
        kind = joint.split("_")[0]
        for comp, v in comps.items():
            lo, hi = JOINT_RANGES[kind][comp]
            vmin, vmax = float(v.min()), float(v.max())
            extremes[f"{joint}.{comp}"] = (round(vmin, 2), round(vmax, 2))
            if vmin < lo or vmax > hi:
                bad.append(f"{joint}.{comp} [{vmin:.1f}, {vmax:.1f}] outside [{lo}, {hi}]")
    return {"ok": not bad, "violations": bad, "extremes": extremes}


def check_all(
    p: np.ndarray, local: dict[str, np.ndarray] | None, stature: float, layout: Layout, fps: float, tr: dict
) -> dict[str, dict]:
    ev = events(p, stature, layout, tr)
    res = core_checks.check_motion(p, stature, layout, fps, tr["events"] if ev["ok"] else None,
                                   tr["first_foot"] if ev["ok"] else None)
    res["frame_clearance"] = frame_clearance(p, stature, layout)
    res["events"] = ev
    res["strategy"] = strategy_order(tr, ev["head_cross"]) if ev["ok"] else {"ok": False,
                                                                              "error": "events missing"}
    if local is not None:
        res["angles"] = angle_ranges(local)
    return res
