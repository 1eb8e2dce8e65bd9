"""generate(layout, strategy, subject, trial, seed) -> (Motion, truth): one synthetic ingress.

Pipeline: plan keyed tracks (strategies.py) -> evaluate them at 60 Hz -> build joint rotations
(pelvis and trunk from the tracks, legs by analytic IK to the planned feet, arms held in front
of the body) -> add just enough ducking (mostly neck, then trunk) for the head, neck, trunk and
arms to pass the roof rail and pillars with the subject's own margin -> write BVH channels
rounded to 4 decimals -> the Motion is the FK of exactly those rounded channels, and the truth
events are computed from it (truth.py).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.spatial.transform import Rotation

from ingress_addon.core.body import volumes as body
from ingress_addon.core.body.skeleton import JOINTS, Motion
from ingress_addon.core.car.layout import Layout, validate

from . import checks, truth
from .anthropometry import RATIOS, SUBJECTS, Subject
from .bvh_out import bvh_text, channels_fk, to_channels
from .kinematics import leg_ik, mirror_rotation, normalize, rot_x, rot_y, rot_z
from .rig import BVH_ORDER, build_rig
from .strategies import PLANNERS, STRATEGIES, Plan

VERSION = "2.0"
FPS = 60
GENERATOR = f"ingress_gen {VERSION} (tools/ingress_gen, not shipped in the extension)"
DUCK_PARTS = ("roof_rail", "roof_side", "roof")
DUCK_VOLUMES = (
    "head",
    "neck",
    "trunk_high",
    "trunk_mid",
    "shoulders",
    "upper_arm_l",
    "upper_arm_r",
    "forearm_l",
    "forearm_r",
)


@dataclass
class Clip:
    motion: Motion
    truth: dict
    bvh: str
    channels: np.ndarray
    local: dict | None = None


def _eval_track(keys: list[tuple[float, object]], t: np.ndarray) -> np.ndarray:
    ks = sorted(keys, key=lambda k: k[0])
    times, vals = [], []
    for tk, v in ks:
        if times and tk - times[-1] < 1e-3:
            continue
        times.append(tk)
        vals.append(np.asarray(v, float))
    times_a = np.asarray(times)
    vals_a = np.stack(vals)
    tc = np.clip(t, times_a[0], times_a[-1])
    return PchipInterpolator(times_a, vals_a, axis=0)(tc)


def evaluate(plan: Plan, fps: float = FPS) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    n = int(round(plan.duration * fps)) + 1
    t = np.arange(n) / fps
    return t, {
        name: (np.asarray(keys(t), float) if callable(keys) else _eval_track(keys, t))
        for name, keys in plan.keys.items()
    }


def _canonical(layout: Layout) -> Layout:
    return replace(layout, door_side="left")


def duck_window(t: np.ndarray, t0: float, t1: float, ramp: float) -> np.ndarray:
    """1 between t0 and t1, smooth ramps of length `ramp` outside, 0 elsewhere."""
    up = np.clip((t - (t0 - ramp)) / ramp, 0.0, 1.0)
    down = np.clip(((t1 + ramp) - t) / ramp, 0.0, 1.0)
    return (up * up * (3 - 2 * up)) * (down * down * (3 - 2 * down))


def duck_bump(t: np.ndarray, centre: float, half_width: float) -> np.ndarray:
    x = np.clip((t - centre) / half_width, -1.0, 1.0)
    return np.cos(0.5 * np.pi * x) ** 2


def planted_weight(t: np.ndarray, t_off: float, t_land: float, ramp: float = 0.22) -> np.ndarray:
    """1 while a foot is planted, 0 in the middle of its swing, smooth in between."""
    mid = 0.5 * (t_off + t_land)
    return 1.0 - duck_window(t, min(t_off + ramp, mid), max(t_land - ramp, mid), ramp)


def build_local(
    tr: dict[str, np.ndarray],
    subj: Subject,
    rig: dict,
    extra_neck: np.ndarray,
    extra_lean: np.ndarray,
    arm: dict,
    extra_drop: np.ndarray | None = None,
    feet: dict | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray], dict]:
    """Root position and world-frame local rotations of every joint for evaluated tracks."""
    rad = np.radians
    lean = tr["lean"] + extra_lean
    tilt = tr["tilt"]
    neck = tr["neck"] + extra_neck
    twist = tr["twist"]
    bend = tr["bend"] if "bend" in tr else np.zeros_like(twist)
    yaw = tr["yaw"]
    r_p = rot_z(rad(yaw + 90.0)) @ rot_x(rad(0.22 * lean + tilt))
    local = {
        "pelvis": r_p,
        "spine": rot_x(rad(0.48 * lean - 0.5 * tilt)) @ rot_y(rad(-0.5 * bend)) @ rot_z(rad(0.4 * twist)),
        "chest": rot_x(rad(0.30 * lean - 0.2 * tilt)) @ rot_y(rad(-0.5 * bend)) @ rot_z(rad(0.6 * twist)),
        "neck": rot_x(rad(0.6 * neck)),
        "head": rot_x(rad(0.4 * neck)),
    }
    f = len(yaw)
    for s, sg in (("l", 1.0), ("r", -1.0)):
        local[f"shoulder_{s}"] = (
            rot_y(rad(np.full(f, -sg * arm["abd"])))
            @ rot_x(rad(-arm["flex"] - 1.3 * np.maximum(lean, 0.0)))
            @ rot_z(rad(np.full(f, -sg * arm["int"])))
        )
        elbow = arm["elbow"] + 0.5 * np.maximum(lean, 0.0)
        elbow = elbow - _soft_relu(elbow - ELBOW_MAX - 1.0, 8.0)  # a smooth cap at ELBOW_MAX
        local[f"elbow_{s}"] = rot_x(rad(-elbow))
        local[f"wrist_{s}"] = np.broadcast_to(np.eye(3), (f, 3, 3)).copy()
    pelvis = tr["pelvis"].copy()
    if extra_drop is not None:
        pelvis[:, 2] -= extra_drop
    f_pel = np.stack([np.cos(rad(yaw)), np.sin(rad(yaw)), np.zeros(f)], axis=1)
    up = np.array([0.0, 0.0, 1.0])
    diag = {}
    for s in ("l", "r"):
        r_f = rot_z(rad(tr[f"yaw_{s}"] + 90.0)) @ rot_x(rad(tr[f"pitch_{s}"] + feet["heel"][s]))
        roll = feet.get("roll", {}).get(s)
        if roll is not None:  # a planted foot with the heel up may roll about its long axis
            r_f = r_f @ rot_y(rad(roll))
        if feet["swing_delta"][s] is not None:
            r_f = r_f @ Rotation.from_rotvec(feet["swing_delta"][s]).as_matrix()
        pw = feet["planted"][s][:, None]
        toe_off = np.asarray(rig[f"toe_{s}"].offset)
        ankle_t = tr[f"toe_{s}"] - r_f @ toe_off
        hip = pelvis + r_p @ np.asarray(rig[f"hip_{s}"].offset)
        f_foot = np.stack([np.cos(rad(tr[f"yaw_{s}"])), np.sin(rad(tr[f"yaw_{s}"])), np.zeros(f)], axis=1)
        pole = normalize(
            pw * (0.85 * f_foot + 0.15 * f_pel)
            + (1.0 - pw) * (0.1 * f_foot + 0.9 * f_pel)
            + tr[f"poleup_{s}"][:, None] * up
        )
        tw = feet.get("pole_twist", {}).get(s)
        if tw is not None:
            u = normalize(ankle_t - hip)
            c, sn = np.cos(tw)[:, None], np.sin(tw)[:, None]
            pole = pole * c + np.cross(u, pole) * sn + u * np.sum(u * pole, axis=1, keepdims=True) * (1 - c)
        r_thigh, knee, reach = leg_ik(hip, ankle_t, pole, subj.thigh, subj.shank)
        local[f"hip_{s}"] = np.swapaxes(r_p, 1, 2) @ r_thigh
        local[f"knee_{s}"] = rot_x(knee)
        r_shank = r_thigh @ local[f"knee_{s}"]
        local[f"ankle_{s}"] = np.swapaxes(r_shank, 1, 2) @ r_f
        local[f"toe_{s}"] = np.broadcast_to(np.eye(3), (f, 3, 3)).copy()
        diag[f"reach_{s}"] = reach
    return pelvis, local, diag


KNEE_MAX = 118.0
"""Largest knee flexion (deg) the generator plans for a swinging leg (checks range: 150)."""
KNEE_SOFT = 0.04
"""Width (m) of the smooth maximum that keeps the hip-ankle distance above the KNEE_MAX value."""


def knee_min_distance(subj: Subject) -> float:
    inner = np.radians(180.0 - KNEE_MAX)
    return float(np.sqrt(subj.thigh**2 + subj.shank**2 - 2 * subj.thigh * subj.shank * np.cos(inner)))


ELBOW_MAX = 135.0
"""The arms bend with the trunk (hands kept in front of the chest) up to about this elbow flexion."""
HIP_ROT_PLAN = 40.0
HIP_FLEX_PLAN = 126.0
ANKLE_TWIST_PLAN = 36.0
"""Largest foot twist (deg) about the shank the generator lets a planted foot reach (checks: 40)."""
TWIST_SIGN = -1.0
ANKLE_INV_PLAN = 32.0
ROLL_SIGN = -1.0
"""Largest hip flexion (deg) the generator lets a leg reach (checks range: 130)."""
"""Largest hip axial rotation (deg) the generator lets a leg reach (checks range: +-50)."""
POLE_SIGN = 1.0

SILL_PASSES = 10
SEAT_GAP = 0.002
"""Seated, the back rests this close to the backrest (m): leaning on it, not in it."""
HEADROOM_MIN = 0.012
"""Seated, the head keeps at least this under the roof (m); a subject who would not reclines more."""
BACK_VOLUMES = ("trunk_low", "trunk_mid", "trunk_high", "pelvis", "shoulders", "neck", "head")
NECK_DUCK = 58.0
"""Neck + head flexion (deg) a subject adds per unit of ducking, times the subject's neck share
(0.6-0.75): the neck takes the first and largest part of a lower roof (Causse et al. 2012)."""
DUCK_FALLBACK_MARGIN = 0.010
"""Head/trunk clearance (m) to the roof rail the ducking settles for where the subject's own margin
cannot be had (a tall subject under a low rail); the checks require 5 mm."""
HEEL_GAIN = 600.0
"""Heel rise (deg) per metre of missing thigh clearance (the ankle is ~0.08 H in front of the ball)."""
HEEL_MAX = 25.0

LEG_MARGIN = 0.015
"""A swinging leg keeps at least this clearance (m) above the sill (the checks require 5 mm)."""
DORSI_MAX = 20.0
"""Planted feet: the heel rises (the foot pivots about the ball) rather than dorsiflex more than this."""
SWING_RELAX = 0.5
"""Share of the way a swinging foot turns toward hanging relaxed from the shank (the rest of its
orientation follows the plan: a fully hanging foot lifts the ankle above the toes when the knee
bends, which would bend the knee further)."""
SWING_ANKLE = 8.0
"""Mid-swing the foot hangs from the shank at this plantarflexion (deg), relaxed."""


def _soft_relu(x: np.ndarray, w: float = 0.6) -> np.ndarray:
    """A smooth max(x, 0) that is exactly 0 at x = -1 (lam = 0) and about x for x >> w: splitting
    the ducking between neck and trunk with it keeps the joint accelerations continuous."""
    f = lambda v: 0.5 * (v + np.sqrt(v * v + w * w))  # noqa: E731
    return np.maximum(f(x) - f(-1.0), 0.0)


def _pmax(a: np.ndarray, b: np.ndarray, p: float = 4.0) -> np.ndarray:
    """Smooth maximum of two non-negative ducking profiles (a plain max would put a kink, an
    acceleration spike, where they cross)."""
    return (np.maximum(a, 0.0) ** p + np.maximum(b, 0.0) ** p) ** (1.0 / p)


def _smooth(x: np.ndarray, fps: float, sigma_s: float) -> np.ndarray:
    n = max(1, int(round(3 * sigma_s * fps)))
    k = np.exp(-0.5 * (np.arange(-n, n + 1) / (sigma_s * fps)) ** 2)
    k /= k.sum()
    pad = np.pad(x, n, mode="edge")
    return np.convolve(pad, k, mode="valid")


def minimum_jerk_ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """0 before t0, 1 after t1, minimum-jerk in between."""
    x = np.clip((t - t0) / max(t1 - t0, 1e-6), 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


def monotone_drop(t: np.ndarray, z: np.ndarray, drop: np.ndarray, window: tuple | None) -> np.ndarray:
    """The pelvis drop that makes the pelvis height z - drop never rise inside `window` (the descent
    from standing to the seat): a duck lowers the pelvis for the head and it stays down until the seat
    (people do not dip, rise and drop again), smoothed so that the joint accelerations stay bounded."""
    if window is None:
        return drop
    inside = (t >= window[0]) & (t <= window[1])
    zz = np.maximum(z - drop, np.minimum(z, window[2]))  # never below the seated hip height
    mono = zz.copy()
    mono[inside] = np.minimum.accumulate(zz[inside])
    final = zz - _smooth(zz - mono, FPS, 0.08)
    return z - final


def solve_feet(t: np.ndarray, plan: Plan, pose: tuple, feet: dict, tr_yaw: dict, tr_pitch: dict) -> None:
    """One refinement pass of the feet: heel rise where a planted foot would dorsiflex too much,
    and in the swing the foot turns toward hanging relaxed from the shank."""
    from .kinematics import matrix_to_euler  # noqa: F401  (kept local: only used here)

    root, local, _ = pose
    r_p = local["pelvis"]
    for s in "lr":
        r_thigh = r_p @ local[f"hip_{s}"]
        r_shank = r_thigh @ local[f"knee_{s}"]
        r_foot = r_shank @ local[f"ankle_{s}"]
        rel = np.swapaxes(r_shank, 1, 2) @ r_foot
        plantar = np.degrees(np.arctan2(rel[:, 2, 1], rel[:, 2, 2]))
        pw = feet["planted"][s]
        need = np.clip(-plantar - DORSI_MAX, 0.0, 40.0) * (pw > 0.999)
        t_off, t_land = plan.info["swing"][s]
        # the heel may rise before toe-off (ground) and be down again at the end (floor)
        extra = _smooth(np.maximum.accumulate(need * (t < t_off)) * (t < t_off), FPS, 0.12)
        # taper through the swing so the pitch stays continuous
        taper = duck_window(t, -1.0, t_off, 0.3)
        # on the ground the rise adds up over the passes (need is measured with the heel already
        # raised by earlier passes); on the floor it is the plain need, as before
        heel_g = np.minimum(feet.setdefault("heel_ground", {}).get(s, 0.0) + 0.8 * extra * taper, 40.0)
        feet["heel_ground"][s] = heel_g
        extra_floor = _smooth(need * (t >= t_land), FPS, 0.12) * (t >= t_land)
        heel_s = feet.setdefault("heel_sill", {}).get(s, 0.0)
        landed_heel = np.maximum(feet["heel"][s] * (t >= t_land), extra_floor)
        feet["heel"][s] = np.maximum(landed_heel, heel_g + heel_s)
        # swing: turn the planned foot orientation toward R_shank Rx(SWING_ANKLE), weight 1 - planted
        # mid-swing the foot lines up with the shank (no twist or inversion) and takes a pitch
        # between its planned one and the relaxed hang (SWING_RELAX of the way)
        # only in the first part of the swing: the foot is back to its planned (level) orientation
        # well before it touches down, so it lands flat or ball first, never heel-first through the floor
        phase = np.clip((t - t_off) / max(t_land - t_off, 1e-6), 0.0, 1.0)
        w = (1.0 - pw) ** 2 * np.cos(0.5 * np.pi * np.clip((phase - 0.35) / 0.35, -1.0, 1.0)) ** 2
        r_plan = rot_z(np.radians(tr_yaw[s] + 90.0)) @ rot_x(np.radians(tr_pitch[s] + feet["heel"][s]))
        rel_plan = np.swapaxes(r_shank, 1, 2) @ r_plan
        a_plan = np.clip(np.degrees(np.arctan2(rel_plan[:, 2, 1], rel_plan[:, 2, 2])), -18.0, 40.0)
        a_swing = SWING_RELAX * SWING_ANKLE + (1.0 - SWING_RELAX) * a_plan
        target = r_shank @ rot_x(np.radians(a_swing))
        delta = Rotation.from_matrix(np.swapaxes(r_plan, 1, 2) @ target).as_rotvec()
        feet["swing_delta"][s] = delta * w[:, None]


def _positions(rig, root, local) -> np.ndarray:
    from .rig import forward_kinematics, stack_positions

    pos, _ = forward_kinematics(rig, root, local)
    return stack_positions(pos)


def _mirror(root: np.ndarray, local: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    swap = {"l": "r", "r": "l"}
    out = {}
    for name, r in local.items():
        if name[-2:] in ("_l", "_r"):
            name = name[:-1] + swap[name[-1]]
        out[name] = mirror_rotation(r)
    return root * np.array([-1.0, 1.0, 1.0]), out


def seed_for(layout: Layout, strategy: str, subject: Subject, trial: int, base: int = 2024) -> int:
    """A stable seed per clip (independent of Python's hash randomisation)."""
    key = f"{base}|{layout.name}|{strategy}|{subject.id}|{trial}".encode()
    return int.from_bytes(hashlib.sha256(key).digest()[:4], "little")


def generate_clip(
    layout: Layout,
    strategy: str,
    subject: Subject | str,
    trial: int = 0,
    seed: int | None = None,
    strict: bool = True,
    knobs: dict | None = None,
) -> Clip:
    layout = validate(layout)
    if isinstance(subject, str):
        subject = SUBJECTS[subject]
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; known: {', '.join(STRATEGIES)}")
    if seed is None:
        seed = seed_for(layout, strategy, subject, trial)
    rng = np.random.default_rng(seed)
    lay_c = _canonical(layout)
    plan = PLANNERS[strategy](lay_c, subject, rng, knobs)
    t, tr = evaluate(plan)
    rig = build_rig(subject)
    arm = {
        "abd": 12.0 + 3.0 * rng.standard_normal(),
        "flex": 25.0 + 5.0 * rng.standard_normal(),
        "int": 40.0 + 5.0 * rng.standard_normal(),
        "elbow": 95.0 + 6.0 * rng.standard_normal(),
    }

    # --- ducking: the least extra neck (then trunk, pelvis) flexion that gives the subject's margin.
    # lam(t) is a sum of bumps placed where the head/upper body comes closest to the frame; per unit
    # of lam up to 1 mostly the neck flexes, beyond 1 the trunk bends and the knees lower the pelvis.
    st = subject.style
    neck_cap = NECK_DUCK * st.neck_share
    margin = st.head_margin + 0.004 * rng.standard_normal()
    drop_cap = plan.info.get("duck_drop", 1.0) * 0.05 * subject.stature / 1.75
    half = 0.7 * plan.info["tempo"]
    dw = plan.info.get("drop_window")
    drop_ok = np.ones_like(t) if dw is None else duck_window(t, dw[0], dw[1], 0.25 * plan.info["tempo"])

    tilt_extra = np.zeros_like(t)  # posterior pelvis roll where a hip would flex past HIP_FLEX_PLAN
    side_t = np.zeros_like(t)  # pillar avoidance: 0..1, turns the heading toward the car and shifts
    tr0 = {k: v.copy() for k, v in tr.items()}  # the pelvis rearward near the front pillar

    descent = plan.info.get("descent")
    feet = {
        "heel": {s: np.zeros_like(t) for s in "lr"},
        "swing_delta": {"l": None, "r": None},
        "planted": {s: planted_weight(t, *plan.info["swing"][s]) for s in "lr"},
    }

    def ducked(lam_t: np.ndarray, side: np.ndarray | None = None):
        a2 = _soft_relu(lam_t - 1.0)
        a1 = lam_t - a2
        side = side_t if side is None else side
        tr["yaw"] = tr0["yaw"] - 25.0 * side
        tr["tilt"] = tr0["tilt"] + tilt_extra
        tr["pelvis"] = tr0["pelvis"] + np.outer(side, [0.06, 0.0, 0.0])
        drop = drop_cap * (0.5 * a1 + 1.0 * a2) * drop_ok
        return build_local(tr, subject, rig, neck_cap * a1, 4.0 * a1 + 10.0 * a2, arm,
                           monotone_drop(t, tr["pelvis"][:, 2], drop, descent), feet)

    # knee lift: where a swinging foot comes so close under its hip that the knee would fold past
    # KNEE_MAX, the pelvis rises a little (smoothly) instead, as long as the planted foot stays
    # within reach; done before the ducking, which then sees the higher head
    def feet_pass(n: int) -> None:
        for _ in range(n):
            solve_feet(
                t,
                plan,
                ducked(lam_t),
                feet,
                {s: tr[f"yaw_{s}"] for s in "lr"},
                {s: tr[f"pitch_{s}"] for s in "lr"},
            )

    lam_t = np.zeros_like(t)
    raise_z = np.zeros_like(t)
    for _ in range(4):
        feet_pass(2)
        r_, l_, _ = ducked(lam_t)
        pos_ = _positions(rig, r_, l_)
        need = np.zeros_like(t)
        room = np.full_like(t, 1.0)
        d_min = knee_min_distance(subject)
        for s_ in "lr":
            hp, an = pos_[:, JOINTS.index(f"hip_{s_}")], pos_[:, JOINTS.index(f"ankle_{s_}")]
            r_h = np.linalg.norm(hp[:, :2] - an[:, :2], axis=1)
            dz = hp[:, 2] - an[:, 2]
            sw = 1.0 - feet["planted"][s_]
            need = np.maximum(need, np.clip(np.sqrt(np.maximum(d_min**2 - r_h**2, 0.0)) - dz, 0.0, None)
                              * (sw > 0.02))
            # the other (planted) leg limits how far the pelvis may rise
            reach_ok = 0.985 * subject.leg
            d = np.linalg.norm(hp - an, axis=1)
            lim = np.sqrt(np.maximum(reach_ok**2 - r_h**2, 0.0)) - dz
            room = np.minimum(room, np.where(feet["planted"][s_] > 0.5, np.maximum(lim, 0.0), 1.0))
            del d
        if need.max() < 1e-3:
            break
        add = np.minimum(_smooth(np.maximum.accumulate(need * 0) + need, FPS, 0.1) * 1.3 + 0.005 * (need > 0),
                         room)
        add = _smooth(add, FPS, 0.06)
        # the pelvis may be held up (its descent slowed) but never rises again once it has started
        # to go down toward the seat (no dip-rise-drop), and never lifts off the seat
        z_old = tr0["pelvis"][:, 2]
        z_new = z_old + add
        going_down = t >= plan.info.get("descent_start", t[-1] + 1.0)
        ceiling = np.minimum.accumulate(np.where(going_down, z_new, np.inf))
        cap = np.where(going_down, np.maximum(np.minimum(z_new, np.r_[z_old[0], ceiling[:-1]]), z_old), z_new)
        seated_w = t >= plan.info.get("seat_window", (t[-1] + 1.0,))[0]
        cap = np.where(seated_w, z_old, cap)
        add = _smooth(cap - z_old, FPS, 0.04)
        raise_z = raise_z + add
        tr0["pelvis"][:, 2] += add
        tr["pelvis"] = tr0["pelvis"].copy()

    def pillar_worst(lam_t: np.ndarray, side: np.ndarray) -> tuple[float, int]:
        r_, l_, _ = ducked(lam_t, side)
        cl = body.clearances(
            _positions(rig, r_, l_),
            subject.stature,
            lay_c,
            parts=("pillar_front", "pillar_rear"),
            volumes=DUCK_VOLUMES,
        )
        per_frame = np.min(np.stack(list(cl.values())), axis=0)
        i = int(np.argmin(per_frame))
        return float(per_frame[i]), i

    def worst(lam_t: np.ndarray) -> tuple[float, int]:
        r_, l_, _ = ducked(lam_t)
        cl = body.clearances(
            _positions(rig, r_, l_), subject.stature, lay_c, parts=DUCK_PARTS, volumes=DUCK_VOLUMES
        )
        per_frame = np.min(np.stack(list(cl.values())), axis=0)
        i = int(np.argmin(per_frame))
        return float(per_frame[i]), i

    lam_t = np.zeros_like(t)
    bumps = []
    for _ in range(4):
        c, i = worst(lam_t)
        if c >= margin:
            break
        bump = duck_bump(t, float(t[i]), half)
        lo, hi = 0.0, 5.0
        goal = margin
        if worst(_pmax(lam_t, 5.0 * bump))[0] < goal:
            # the subject's own margin cannot be had here: duck just enough for a small one
            goal = min(margin, DUCK_FALLBACK_MARGIN)
            if c >= goal:  # the worst spot already has it (so have all others)
                break
            if worst(_pmax(lam_t, 5.0 * bump))[0] < goal:
                lam_t = _pmax(lam_t, 5.0 * bump)
                bumps.append((float(t[i]), 5.0))
                continue
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            if worst(_pmax(lam_t, mid * bump))[0] >= goal:
                hi = mid
            else:
                lo = mid
        lam_t = _pmax(lam_t, hi * bump)
        bumps.append((float(t[i]), hi))
    pillar_margin = 0.5 * margin
    for _ in range(2):
        c, i = pillar_worst(lam_t, side_t)
        if c >= pillar_margin:
            break
        bump = duck_bump(t, float(t[i]), 1.3 * half)
        lo, hi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            if pillar_worst(lam_t, np.maximum(side_t, mid * bump))[0] >= pillar_margin:
                hi = mid
            else:
                lo = mid
        side_t = np.maximum(side_t, hi * bump)
        for _ in range(3):  # re-duck under the rail after the sideways change
            c, i = worst(lam_t)
            if c >= margin:
                break
            bump = duck_bump(t, float(t[i]), half)
            lo, hi = 0.0, 5.0
            for _ in range(14):
                mid = 0.5 * (lo + hi)
                if worst(_pmax(lam_t, mid * bump))[0] >= margin:
                    hi = mid
                else:
                    lo = mid
            lam_t = _pmax(lam_t, hi * bump)
            bumps.append((float(t[i]), hi))

    feet_pass(4)

    def fix_hip_rotation(n: int) -> None:
        # turn each knee's plane about the hip-ankle line where the hip's axial rotation would leave
        # the planned range (HIP_ROT_PLAN); the foot takes the rest of the twist
        tw = feet.setdefault("pole_twist", {s_: np.zeros_like(t) for s_ in "lr"})
        for _ in range(n):
            r_, l_, _ = ducked(lam_t)
            ang = checks.joint_angles(l_)
            worst_exc = 0.0
            for s_ in "lr":
                rot = ang[f"hip_{s_}"]["rotation"]
                exc = rot - np.clip(rot, -HIP_ROT_PLAN, HIP_ROT_PLAN)
                worst_exc = max(worst_exc, float(np.abs(exc).max()))
                sgn = 1.0 if s_ == "l" else -1.0
                tw[s_] = tw[s_] + POLE_SIGN * sgn * np.radians(_smooth(1.5 * exc, FPS, 0.08))
            if worst_exc < 0.5:
                break
            feet_pass(1)

    fix_hip_rotation(10)

    # a planted foot whose heel is up pivots on its ball where the ankle would twist past
    # ANKLE_TWIST_PLAN (the trailing leg of a tall subject while the hips go far in)
    ha = RATIOS["ankle_height"] * subject.stature
    for _ in range(5):
        r_, l_, _ = ducked(lam_t)
        pos_ = _positions(rig, r_, l_)
        ang = checks.joint_angles(l_)
        worst_exc = 0.0
        for s_ in "lr":
            tw_a = ang[f"ankle_{s_}"]["twist"]
            exc = tw_a - np.clip(tw_a, -ANKLE_TWIST_PLAN, ANKLE_TWIST_PLAN)
            an = pos_[:, JOINTS.index(f"ankle_{s_}")]
            sup = np.where(an[:, 1] >= lay_c.sill_width, lay_c.floor_height, 0.0)
            heel_up = np.clip((an[:, 2] - ha - sup - 0.015) / 0.01, 0.0, 1.0) * (feet["planted"][s_] > 0.5)
            exc = exc * heel_up
            worst_exc = max(worst_exc, float(np.abs(exc).max()))
            tr[f"yaw_{s_}"] = tr[f"yaw_{s_}"] + TWIST_SIGN * _smooth(1.2 * exc, FPS, 0.08) * heel_up
            inv = ang[f"ankle_{s_}"]["inversion"]
            # a planted foot rolls onto its edge (heel down or up) where the shank leans further over it
            planted_ = (feet["planted"][s_] > 0.5).astype(float)
            exc_i = (inv - np.clip(inv, -ANKLE_INV_PLAN, ANKLE_INV_PLAN)) * planted_
            worst_exc = max(worst_exc, float(np.abs(exc_i).max()))
            rl = feet.setdefault("roll", {}).setdefault(s_, np.zeros_like(t))
            sgn = 1.0 if s_ == "l" else -1.0
            feet["roll"][s_] = rl + ROLL_SIGN * sgn * _smooth(1.2 * exc_i, FPS, 0.08) * planted_
        if worst_exc < 0.3:
            break
        feet_pass(1)

    # deep hip flexion (tall subject, low seat, trunk bent forward): the pelvis rolls back (the
    # lumbar and thoracic spine keep most of the trunk's lean, see build_local) instead
    for _ in range(4):
        r_, l_, _ = ducked(lam_t)
        ang = checks.joint_angles(l_)
        flex = np.maximum(ang["hip_l"]["flexion"], ang["hip_r"]["flexion"])
        exc = np.clip(flex - HIP_FLEX_PLAN, 0.0, None)
        if exc.max() < 0.2:
            break
        tilt_extra = tilt_extra - _smooth(1.3 * exc, FPS, 0.12) - 0.3 * (exc > 0)
        tilt_extra = _smooth(tilt_extra, FPS, 0.05)

    # sitting down close to the sill (hips first, short legs): where a thigh or shank of a planted
    # leg comes within LEG_MARGIN of the sill, that heel rises (the foot pivots on its ball), which
    # lifts the knee and the thigh over the sill
    for _ in range(6):
        r_, l_, _ = ducked(lam_t)
        pos_ = _positions(rig, r_, l_)
        changed = False
        for s_ in "lr":
            cl = body.clearances(pos_, subject.stature, lay_c, parts=("sill",),
                                 volumes=(f"thigh_{s_}", f"shank_{s_}"))
            c_s = np.min(np.stack(list(cl.values())), axis=0)
            need = np.clip(LEG_MARGIN + 0.003 - c_s, 0.0, None) * (feet["planted"][s_] > 0.98)
            if need.max() <= 1e-4:
                continue
            changed = True
            add = _smooth(np.maximum(need * HEEL_GAIN, 0.0), FPS, 0.12)
            hs = feet.setdefault("heel_sill", {}).get(s_, np.zeros_like(t))
            feet["heel_sill"][s_] = np.minimum(hs + 1.5 * add, HEEL_MAX)
        if not changed:
            break
        feet_pass(1)
    # legs over the sill: where a swinging leg (thigh, shank, foot) comes within LEG_MARGIN of the
    # sill, lift that foot's path there (smoothly) and let the knee rise with it
    toe_base = {s: tr[f"toe_{s}"].copy() for s in "lr"}
    pole_base = {s: tr[f"poleup_{s}"].copy() for s in "lr"}
    lift = {s: np.zeros_like(t) for s in "lr"}
    for _ in range(SILL_PASSES):
        r_, l_, _ = ducked(lam_t)
        pos_ = _positions(rig, r_, l_)
        changed = False
        for s in "lr":
            cl = body.clearances(
                pos_,
                subject.stature,
                lay_c,
                parts=("sill",),
                volumes=(f"thigh_{s}", f"shank_{s}", f"foot_{s}"),
            )
            c_s = np.min(np.stack(list(cl.values())), axis=0)
            swing = 1.0 - feet["planted"][s]
            need = np.clip(LEG_MARGIN - c_s, 0.0, None) * (swing > 0.02)
            if need.max() <= 1e-4:
                continue
            changed = True
            lift[s] = lift[s] + _smooth(2.0 * need, FPS, 0.08) / np.maximum(swing, 0.3) * swing
            tr[f"toe_{s}"] = toe_base[s] + np.outer(lift[s], [0.0, 0.0, 1.0])
            tr[f"poleup_{s}"] = pole_base[s] + 0.5 * lift[s]
        if not changed:
            break
        feet_pass(2)
    # seated: the back rests on the backrest (gap SEAT_GAP, the pelvis slides forward or back on the
    # cushion), and the head keeps HEADROOM_MIN under the roof (more recline where it would not)
    sw = plan.info.get("seat_window")
    if sw is not None:
        s0, s1 = plan.info["settle_window"]
        seat_w = minimum_jerk_ramp(t, s0, s1)
        for _ in range(6):
            r_, l_, _ = ducked(lam_t)
            pos_ = _positions(rig, r_, l_)
            late = seat_w > 0.5
            head = body.clearances(pos_[late], subject.stature, lay_c, parts=("roof",), volumes=("head",))
            c_head = float(head[("head", "roof")].min())
            if c_head < HEADROOM_MIN:
                more = np.clip(3.0 * np.degrees((HEADROOM_MIN + 0.003 - c_head) / 0.6), 0.0, 15.0)
                tr["lean"] = tr["lean"] - more * seat_w
                r_, l_, _ = ducked(lam_t)
                pos_ = _positions(rig, r_, l_)
            back = body.clearances(pos_[-1:], subject.stature, lay_c, parts=("seat_back",),
                                   volumes=BACK_VOLUMES)
            c_back = float(min(v[-1] for v in back.values()))
            shift = np.clip(SEAT_GAP - c_back, -0.08, 0.15)
            if abs(shift) < 5e-4 and c_head >= HEADROOM_MIN:
                break
            tr0["pelvis"][:, 0] -= shift * seat_w  # canonical frame: car forward is -X, the backrest at +X
    if strict and worst(lam_t)[0] < margin - 1e-4:
        raise RuntimeError(f"{layout.name}/{strategy}/{subject.id}/{trial}: cannot duck under the roof rail")
    lam = float(lam_t.max())
    lam2 = float(_soft_relu(np.array([lam - 1.0]))[0])
    root, local, diag = ducked(lam_t)
    if layout.door_side == "right":
        root, local = _mirror(root, local)
    local_world = local
    channels = to_channels(rig, root, local)
    fk = channels_fk(rig, channels)
    positions = np.stack([fk[j] if j != "head_top" else fk["head/end"] for j in JOINTS], axis=1)
    motion = Motion(
        positions=positions, fps=float(FPS), name=f"{layout.name}_{strategy}_{subject.id}_t{trial}"
    )
    ev = truth.compute_events(positions, subject.stature, layout)
    info = dict(plan.info)
    info.update(
        {
            "duck_lambda": lam,
            "duck_neck_deg": float(neck_cap * (lam - lam2)),
            "duck_trunk_deg": float(4.0 * (lam - lam2) + 10.0 * lam2),
            "duck_pelvis_drop": float(drop_cap * (0.5 * (lam - lam2) + 1.0 * lam2)),
            "duck_bumps": [[round(tb, 4), round(lb, 4)] for tb, lb in bumps],
            "pillar_avoidance": float(side_t.max()),
            "sill_lift_m": {s_: float(lift[s_].max()) for s_ in "lr"},
            "head_margin": margin,
            "max_reach_ratio": float(max(diag["reach_l"].max(), diag["reach_r"].max())),
            "arm_pose_deg": arm,
        }
    )
    truth_d = {
        "synthetic": True,
        "generator": GENERATOR,
        "seed": int(seed),
        "layout": layout.to_dict(),
        "strategy": strategy,
        "subject": subject.to_dict(),
        "trial": int(trial),
        "kind": trial_kind(trial),
        "style": round(float(plan.info.get("style", 0.0 if strategy == "A_head_first" else 1.0)), 4),
        "fps": FPS,
        "frames": int(motion.frames),
        "unit": "cm",
        "up_axis": "Y",
        "events": ev["events"],
        "first_foot": ev["first_foot"],
        "first_hip": ev["first_hip"],
        "head_cross": ev["head_cross"],
        "duration_s": round((motion.frames - 1) / FPS, 4),
        "joint_names": {j: ("Head/End Site" if j == "head_top" else rig[j].bvh) for j in JOINTS},
        "plan": _rounded(info),
    }
    motion.meta = {"truth": truth_d}
    clip = Clip(motion, truth_d, bvh_text(rig, channels, FPS), channels)
    clip.local = local_world
    return clip


def _rounded(d):
    if isinstance(d, dict):
        return {k: _rounded(v) for k, v in d.items()}
    if isinstance(d, (float, np.floating)):
        return round(float(d), 4)
    if isinstance(d, (np.integer,)):
        return int(d)
    return d


MAX_ATTEMPTS = 6
STYLE_RANGES = {"typical": (0.0, 0.2), "in_between": (0.25, 0.45)}
"""Style of a trial, 0 = pure head first ... 1 = pure hips first: trial 0 of a condition is typical of
its strategy, trial 1 is an in-between trial (head first turning the hips early, or hips first turning
the trunk in early); hips-first values are 1 minus these."""


def trial_kind(trial: int) -> str:
    return "typical" if trial % 2 == 0 else "in_between"


def trial_style(layout: Layout, strategy: str, subject: Subject, trial: int) -> float:
    """A stable style value for a trial, drawn uniformly in its kind's range (the same for every draw
    of the rejection sampler, so a rejected draw does not change the style)."""
    lo, hi = STYLE_RANGES[trial_kind(trial)]
    u = np.random.default_rng(seed_for(layout, strategy, subject, trial, base=77)).random()
    v = lo + (hi - lo) * u
    return float(round(v if strategy == "A_head_first" else 1.0 - v, 4))
STRATEGY_LEAD_MIN = 5
"""A draw is kept only if the strategy shows clearly: in A the head crosses the door plane at least
this many frames (83 ms at 60 Hz) before the first hip, in B at least this many after the second hip."""
"""Draws per trial in generate_checked before it gives up."""


def clip_failures(clip: Clip, layout: Layout, subject: Subject) -> tuple[list[str], dict]:
    """Names of the physical checks (checks.check_all) a generated clip fails, and the results."""
    res = checks.check_all(clip.motion.positions, clip.local, subject.stature, layout, FPS, clip.truth)
    fails = [k for k, v in res.items() if not v["ok"]]
    lead_min = STRATEGY_LEAD_MIN if clip.truth.get("kind", "typical") == "typical" else 1
    if res["strategy"].get("ok") and res["strategy"]["lead_frames"] < lead_min:
        fails.append("strategy_lead")
    return fails, res


def generate_checked(
    layout: Layout, strategy: str, subject: Subject | str, trial: int = 0, max_attempts: int = MAX_ATTEMPTS
) -> tuple[Clip, list[str]]:
    """A clip that passes every physical check, by rejection sampling.

    The first draw uses seed_for(...) as generate() does; when the motion fails a check (a foot
    path that grazes the sill, a joint past its range, ...), the trial is drawn again with the
    next seed (base 2024 + 7919 k for draw k), up to max_attempts times.  Deterministic: the same
    arguments always give the same draws.  The draw used is in truth["plan"]["attempt"].
    Returns (clip, failures): failures is empty unless every draw failed (then the draw with the
    fewest failed checks is returned).
    """
    layout = validate(layout)
    if isinstance(subject, str):
        subject = SUBJECTS[subject]
    best: tuple[int, Clip, list[str]] | None = None
    for attempt in range(max_attempts):
        seed = seed_for(layout, strategy, subject, trial, base=2024 + 7919 * attempt)
        clip = generate_clip(layout, strategy, subject, trial, seed=seed, strict=False,
                             knobs={"style": trial_style(layout, strategy, subject, trial)})
        clip.truth["plan"]["attempt"] = attempt
        fails, _ = clip_failures(clip, layout, subject)
        clip.truth["failed_checks"] = sorted(fails)
        if not fails:
            return clip, []
        if best is None or len(fails) < best[0]:
            best = (len(fails), clip, fails)
    assert best is not None
    return best[1], best[2]


def generate(
    layout: Layout, strategy: str, subject: Subject | str, trial: int = 0, seed: int | None = None
) -> tuple[Motion, dict]:
    """One synthetic ingress motion and its ground truth (the sidecar dictionary).

    layout: any valid Layout (door on either side); strategy: "A_head_first" or "B_hips_first";
    subject: a Subject or an id of anthropometry.SUBJECTS; seed: None derives a stable seed from
    the other arguments.  Deterministic: the same arguments give the same numbers.
    """
    clip = generate_clip(layout, strategy, subject, trial, seed)
    return clip.motion, clip.truth


__all__ = ["generate", "generate_clip", "generate_checked", "clip_failures", "Clip", "VERSION", "FPS",
           "GENERATOR", "seed_for", "BVH_ORDER"]
