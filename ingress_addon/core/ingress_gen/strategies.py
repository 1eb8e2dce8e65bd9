"""Motion plans for the two ingress strategies of the paper (METHOD.md section 2).

A plan is a set of keyed tracks (time in s -> value) in the *canonical* frame: the door on the
car's left (car forward = -X), as in all four paper presets; generate.py mirrors the result for a
door on the right.  Tracks are interpolated with monotone cubic (PCHIP) splines, which neither
overshoot between keys (no foot dipping under the floor) nor move where two keys are equal (a
planted foot stays put); a track holding still before or after a key has zero velocity there.

Headings ("yaw" tracks) are the horizontal facing direction in degrees from +X (90 = facing the
car, +Y; 180 = facing car forward, -X).

(A) head first: standing outside facing the car, turned toward car forward (subject style
    105-125 deg); the inboard (right) foot steps over the sill onto the floor where it will stay,
    the trunk and neck bend to take the head under the roof rail, the pelvis follows over the
    sill while turning to face forward, the outboard foot leaves the ground as the hips come in
    and swings in while the hips are lowered onto the seat.
(B) hips first: standing outside beside the door facing car forward (178-190 deg), the person
    turns the back toward the seat while sitting down backward onto the cushion edge, leaning
    forward so the head stays outside; then both legs are lifted and swung in over the sill while
    the pelvis turns to face forward and slides back on the cushion, the head ducking under the
    rail as the trunk turns in; finally the person sits up.
Hands stay in the air (held in front of the body), each foot leaves the ground once and lands
on the car floor once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..layout import Layout
from .anthropometry import RATIOS, Subject

STRATEGIES = ("A_head_first", "B_hips_first")


@dataclass
class Plan:
    strategy: str
    duration: float
    keys: dict[str, list[tuple[float, object]]]
    duck_window: tuple[float, float]
    """Time window (s) around the expected head passage in which ducking may be added."""
    info: dict = field(default_factory=dict)


def heading(phi_deg: float) -> np.ndarray:
    p = np.radians(phi_deg)
    return np.array([np.cos(p), np.sin(p), 0.0])


def right_of(phi_deg: float) -> np.ndarray:
    p = np.radians(phi_deg)
    return np.array([np.sin(p), -np.cos(p), 0.0])


def toe_offset_world(subj: Subject, yaw_deg: float, pitch_deg: float = 0.0) -> np.ndarray:
    """Vector ankle -> ball of foot for a foot heading yaw_deg, pitched (toes down > 0)."""
    h = subj.stature
    off = np.array([0.0, -RATIOS["toe_forward"] * h, -(RATIOS["ankle_height"] - RATIOS["toe_height"]) * h])
    p = np.radians(pitch_deg)
    off = np.array([off[0], off[1] * np.cos(p) - off[2] * np.sin(p), off[1] * np.sin(p) + off[2] * np.cos(p)])
    y = np.radians(yaw_deg + 90.0)
    c, s = np.cos(y), np.sin(y)
    return np.array([c * off[0] - s * off[1], s * off[0] + c * off[1], off[2]])


def max_pelvis_height(pxy: np.ndarray, phi: float, ankles: list[tuple[str, np.ndarray]], subj: Subject,
                      k: float) -> float:
    """Highest pelvis so that every listed (side, ankle) is within reach ratio k."""
    half = RATIOS["hip_spacing"] * subj.stature / 2
    z = np.inf
    for side, a in ankles:
        lat = -right_of(phi) if side == "l" else right_of(phi)
        hip = np.asarray(pxy[:2]) + half * lat[:2]
        horiz = np.linalg.norm(hip - a[:2])
        reach = k * subj.leg
        if horiz >= reach:
            return -np.inf
        z = min(z, a[2] + np.sqrt(reach**2 - horiz**2))
    return float(z)


def reach_ratio(p: np.ndarray, phi: float, side: str, ankle: np.ndarray, subj: Subject) -> float:
    half = RATIOS["hip_spacing"] * subj.stature / 2
    lat = -right_of(phi) if side == "l" else right_of(phi)
    hip = p + half * lat
    return float(np.linalg.norm(hip - ankle) / subj.leg)


def feasible_pelvis(p: np.ndarray, phi: float, ankles: list[tuple[str, np.ndarray]], subj: Subject,
                    k: float) -> np.ndarray:
    """The pelvis position nearest to p (by alternating projections) from which every listed
    planted ankle is within reach ratio k."""
    half = RATIOS["hip_spacing"] * subj.stature / 2
    q = np.array(p, float)
    for _ in range(60):
        moved = False
        for side, a in ankles:
            lat = -right_of(phi) if side == "l" else right_of(phi)
            hip = q + half * lat
            d = hip - a
            n = np.linalg.norm(d)
            if n > k * subj.leg:
                q = q - d * (1.0 - k * subj.leg / n) * 1.001
                moved = True
        if not moved:
            break
    return q


class _Clock:
    """Nominal key times scaled by the subject's tempo, with small per-key jitter."""

    def __init__(self, tau: float, rng: np.random.Generator, jitter: float = 0.025):
        self.tau, self.rng, self.jitter = tau, rng, jitter

    def __call__(self, nominal: float) -> float:
        return float(self.tau * (nominal + self.jitter * self.rng.standard_normal()))


def _seated_end(lay: Layout, subj: Subject, rng: np.random.Generator) -> dict:
    """Final seated posture: pelvis, heading and the feet on the floor in front of the seat."""
    st = subj.style
    h = subj.stature
    sx, sy, sz = lay.seat_centre
    yaw_end = 180.0 + 2.0 * rng.standard_normal()
    p_end = np.array([sx + 0.035 + 0.01 * rng.standard_normal(), sy + 0.012 * rng.standard_normal(),
                      sz + RATIOS["seated_hip"] * h])
    fd = st.foot_forward * subj.leg * (1.0 + 0.03 * rng.standard_normal())
    half = 0.5 * RATIOS["hip_spacing"] * h + 0.03 + 0.01 * rng.standard_normal()
    fwd, rgt = heading(yaw_end), right_of(yaw_end)
    ha = RATIOS["ankle_height"] * h
    ankles, yaws, toes = {}, {}, {}
    for side, sgn, lat in (("r", 1.0, half - 0.06), ("l", -1.0, half + 0.02)):
        a = p_end + fwd * (fd + 0.02 * rng.standard_normal()) + sgn * lat * rgt
        a[2] = lay.floor_height + ha
        yaws[side] = yaw_end - sgn * (st.toe_out + 2.0 * rng.standard_normal())
        ankles[side] = a
        toes[side] = a + toe_offset_world(subj, yaws[side])
    return {"p_end": p_end, "yaw_end": yaw_end, "ankle": ankles, "toe": toes, "foot_yaw": yaws}


def _swing_keys(lay: Layout, subj: Subject, toe0: np.ndarray, yaw0: float, toe1: np.ndarray, yaw1: float,
                t_hr: float, t_off: float, t_land: float, lift_pitch: float, clear: float,
                rng: np.random.Generator) -> dict[str, list]:
    """Toe, heading and pitch keys for one foot: planted, heel rise, swing over the sill, landing."""
    dur = t_land - t_off
    sill_top = lay.sill_height
    z_over = sill_top + clear
    # where the ball of the foot passes the sill's outer and inner edges
    frac_pre = 0.30
    frac_apex = 0.52
    x_pre = toe0[0] + 0.35 * (toe1[0] - toe0[0])
    x_apex = toe0[0] + 0.62 * (toe1[0] - toe0[0])
    lift = toe0 + np.array([0.0, 0.0, 0.02])
    pre = np.array([x_pre, -0.04, z_over])
    apex = np.array([x_apex, lay.sill_width + 0.11, z_over + 0.01])
    above = toe1 + np.array([0.0, 0.0, 0.035 + 0.005 * rng.standard_normal()])
    t_lift = t_off + 0.15 * dur
    t_pre = t_off + frac_pre * dur
    t_apex = t_off + frac_apex * dur
    t_above = t_off + 0.80 * dur
    toe = [(0.0, toe0), (t_hr, toe0), (t_off, toe0), (t_lift, lift), (t_pre, pre), (t_apex, apex),
           (t_above, above), (t_land, toe1)]
    yaw = [(0.0, yaw0), (t_off, yaw0), (t_apex, 0.5 * (yaw0 + yaw1)), (t_above, yaw1), (t_land, yaw1)]
    pitch = [(0.0, 0.0), (t_hr, 0.0), (t_off, lift_pitch), (t_pre, -6.0), (t_apex, -6.0),
             (t_above, 0.0), (t_land, 0.0)]
    return {"toe": toe, "yaw": yaw, "pitch": pitch,
            "times": {"hr": t_hr, "off": t_off, "pre": t_pre, "apex": t_apex, "above": t_above,
                      "land": t_land}}


def plan_head_first(lay: Layout, subj: Subject, rng: np.random.Generator) -> Plan:
    st = subj.style
    h = subj.stature
    ha = RATIOS["ankle_height"] * h
    tau = st.tempo * (1.0 + 0.06 * rng.standard_normal())
    T = _Clock(tau, rng)
    sx, sy, sz = lay.seat_centre
    seat_hip = sz + RATIOS["seated_hip"] * h
    end = _seated_end(lay, subj, rng)
    # the first (inboard, right) foot lands in front of the seat near the door side and stays there;
    # the second foot ends outboard of it
    fwd_e, rgt_e = heading(end["yaw_end"]), right_of(end["yaw_end"])
    a_r = end["p_end"] + fwd_e * (0.42 + 0.02 * rng.standard_normal()) * subj.leg
    a_r[1] = max(lay.sill_width + 0.26 * subj.leg / 0.8575, sy - 0.07) + 0.015 * rng.standard_normal()
    a_l = end["p_end"] + fwd_e * (st.foot_forward + 0.02 * rng.standard_normal()) * subj.leg
    a_l[1] = max(lay.sill_width + 0.16, a_r[1] - 0.17 + 0.01 * rng.standard_normal())
    for side, a in (("r", a_r), ("l", a_l)):
        a[2] = lay.floor_height + ha
        end["ankle"][side] = a
        end["toe"][side] = a + toe_offset_world(subj, end["foot_yaw"][side])
    del rgt_e

    k = subj.leg / 0.8575  # lengths below are for a 1.75 m person, scaled by leg length
    phi0 = st.facing_a + 4.0 * rng.standard_normal()
    f0, r0 = heading(phi0), right_of(phi0)
    w = st.stance_width * (1.0 + 0.08 * rng.standard_normal())
    ys = -(0.44 + st.stance_distance + 0.02 * rng.standard_normal()) * k
    xs = sx + (0.06 + 0.03 * rng.standard_normal()) * k
    centre = np.array([xs, ys, ha])
    ankle0 = {"r": centre + r0 * w / 2, "l": centre - r0 * w / 2}
    yaw0 = {"r": phi0 - st.toe_out, "l": phi0 + st.toe_out}
    toe0 = {s: ankle0[s] + toe_offset_world(subj, yaw0[s]) for s in "lr"}
    for s in "lr":
        toe0[s][2] = RATIOS["toe_height"] * h

    # times (nominal seconds, scaled by tempo)
    t_hr1, t_off1, t_apex1, t_land1 = T(0.40), T(0.62), T(1.00), T(1.40)
    t_bent, t_hc = T(1.05), T(1.35)
    t_h1, t_off2 = T(1.80), T(2.00)
    t_touch, t_land2 = T(2.40), T(2.80)
    t_settle, t_up, t_end = T(3.10), T(3.45), T(3.90)
    t_hr2 = t_off2 - 0.2 * tau

    # pelvis: the subject turns toward car forward and bends down over the standing (left) foot
    # while the right foot swings in (the trunk leans along the car, not into the rail), then
    # moves toward the door with the head low, so the head passes under the rail; over the sill
    # with the trailing leg nearly straight (its knee stays off the sill); the trailing foot
    # leaves as the hips come in; down onto the seat while turning to face forward.  Every key is
    # moved to the nearest position from which the planted feet are within reach.
    land1 = end["ankle"]["r"]
    phi_bent = 166.0 + 4.0 * rng.standard_normal()
    dphi = end["yaw_end"] - phi_bent
    both = [("l", ankle0["l"]), ("r", land1)]
    p0 = np.array([xs, ys, 0.0]) + 0.02 * f0
    p0[2] = max_pelvis_height(p0, phi0, [("l", ankle0["l"]), ("r", ankle0["r"])], subj, 0.994)
    p_shift = p0 - 0.03 * r0 + 0.02 * f0
    p_shift[2] = p0[2] - 0.015
    squat = (0.12 + 0.02 * rng.standard_normal()) * k
    x_duck = sx + (0.17 + 0.02 * rng.standard_normal()) * k
    p_bent = np.array([x_duck, ys + 0.04 * k, p0[2] - squat])
    above1 = land1 + np.array([0.0, 0.0, 0.04])
    p_bent = feasible_pelvis(p_bent, phi_bent, [("l", ankle0["l"]), ("r", above1)], subj, 0.97)
    p_hc = np.array([x_duck - 0.02 * k, -0.16 * k + 0.015 * rng.standard_normal(), p_bent[2]])
    p_hc = feasible_pelvis(p_hc, phi_bent + 3, both, subj, 0.955)
    phi_h1 = phi_bent + 0.25 * dphi
    ph = np.array([sx + 0.02 * k, 0.05, p_hc[2] + 0.03])
    ph = feasible_pelvis(ph, phi_h1, both, subj, 0.965)
    phi_off2 = phi_bent + 0.45 * dphi
    po2 = np.array([sx + 0.01, 0.13, ph[2]])
    po2 = feasible_pelvis(po2, phi_off2, both, subj, 0.985)
    pt = np.array([sx + 0.01, sy - 0.13, seat_hip])
    phi_touch = phi_bent + 0.85 * dphi
    pelvis = [(0.0, p0), (T(0.15), p0), (t_off1, p_shift), (t_bent, p_bent), (t_hc, p_hc), (t_h1, ph),
              (t_off2, po2), (t_touch, pt), (t_settle, end["p_end"]), (t_end, end["p_end"])]
    t_turn = T(0.85)
    yaw = [(0.0, phi0), (t_off1, phi0 + 0.3 * (phi_bent - phi0)), (t_turn, phi_bent - 2.0), (t_bent, phi_bent),
           (t_hc, phi_bent + 3), (t_h1, phi_h1),
           (t_off2, phi_off2), (t_touch, phi_touch), (t_settle, end["yaw_end"]), (t_end, end["yaw_end"])]
    lean_max = st.trunk_lean * (1.0 + 0.08 * rng.standard_normal())
    side_bend = 10.0 + 3.0 * rng.standard_normal()
    bend = [(0.0, 0.0), (t_off1, 0.0), (t_bent, 0.6 * side_bend), (t_hc, side_bend), (t_h1, side_bend),
            (t_touch, 0.0), (t_end, 0.0)]
    lean = [(0.0, 0.0), (T(0.2), 0.0), (t_off1, 0.1 * lean_max), (t_turn, 0.5 * lean_max), (t_bent, 0.9 * lean_max),
            (t_hc, lean_max), (t_h1, lean_max), (t_off2, 0.85 * lean_max), (t_touch, 0.35 * lean_max), (t_up, -8.0),
            (t_end, -8.0)]
    tilt = [(0.0, 0.0), (t_h1, 0.0), (t_touch, -6.0), (t_up, -14.0), (t_end, -14.0)]
    neck = st.neck_flex * (1.0 + 0.1 * rng.standard_normal())
    necks = [(0.0, 2.0), (T(0.2), 2.0), (t_off1, 0.5 * neck), (t_bent, neck), (t_off2, neck), (t_touch, 0.6 * neck),
             (t_up, 6.0), (t_end, 6.0)]
    twist = [(0.0, 0.0), (t_bent, -6.0), (t_hc, -8.0), (t_touch, -3.0), (t_up, 0.0), (t_end, 0.0)]
    clear = 0.06 + 0.5 * st.knee_lift + 0.008 * rng.standard_normal()
    foot_r = _swing_keys(lay, subj, toe0["r"], yaw0["r"], end["toe"]["r"], end["foot_yaw"]["r"],
                         t_hr1, t_off1, t_land1, 22.0, clear, rng)
    foot_l = _swing_keys(lay, subj, toe0["l"], yaw0["l"], end["toe"]["l"], end["foot_yaw"]["l"],
                         t_hr2, t_off2, t_land2, 18.0, clear, rng)
    keys = {"pelvis": pelvis, "yaw": yaw, "lean": lean, "tilt": tilt, "neck": necks, "twist": twist,
            "bend": bend}
    for s, fk in (("r", foot_r), ("l", foot_l)):
        keys[f"toe_{s}"] = fk["toe"]
        keys[f"yaw_{s}"] = fk["yaw"]
        keys[f"pitch_{s}"] = fk["pitch"]
        tt = fk["times"]
        keys[f"poleup_{s}"] = [(0.0, 0.0), (tt["hr"], 0.0), (tt["apex"], 0.3), (tt["land"], 0.2), (t_end, 0.2)]
    info = {"tempo": tau, "start_heading_deg": phi0, "stance_width": w, "stance_y": ys, "lean_max_deg": lean_max,
            "neck_flex_deg": neck, "sill_clearance": clear, "squat": squat}
    return Plan("A_head_first", t_end, keys, (t_off1, t_h1), info)


def plan_hips_first(lay: Layout, subj: Subject, rng: np.random.Generator) -> Plan:
    st = subj.style
    h = subj.stature
    ha = RATIOS["ankle_height"] * h
    k = subj.leg / 0.8575
    tau = st.tempo * (1.0 + 0.06 * rng.standard_normal())
    T = _Clock(tau, rng)
    end = _seated_end(lay, subj, rng)
    sx, sy, sz = lay.seat_centre
    seat_hip = sz + RATIOS["seated_hip"] * h

    # standing beside the door, side to the car and turned a little away from it (back toward the
    # seat), feet close to the sill: while sitting down onto the cushion edge the feet stay under
    # the knees, so the thighs pass above the sill
    phi0 = st.facing_b + 4.0 * rng.standard_normal()
    phi_sit = phi0 + 32.0 + 4.0 * rng.standard_normal()
    f0, r0 = heading(phi0), right_of(phi0)
    w = st.stance_width * (1.0 + 0.08 * rng.standard_normal())
    yaw0 = {"r": phi0 - st.toe_out, "l": phi0 + st.toe_out}
    y_inner = -(0.13 + 0.5 * st.stance_distance + 0.015 * rng.standard_normal()) * k
    xs = sx - (0.02 + 0.03 * rng.standard_normal()) * k
    centre = np.array([xs, y_inner - abs(r0[1]) * w / 2, ha])
    ankle0 = {"r": centre + r0 * w / 2, "l": centre - r0 * w / 2}
    toe0 = {s: ankle0[s] + toe_offset_world(subj, yaw0[s]) for s in "lr"}
    for s in "lr":
        toe0[s][2] = RATIOS["toe_height"] * h
    # the hips touch down on the front of the cushion
    pt = np.array([0.5 * (ankle0["l"][0] + ankle0["r"][0]) + 0.05 * k, lay.sill_width + 0.09 + 0.01 * rng.standard_normal(),
                   seat_hip])
    pt = feasible_pelvis(pt, phi_sit, [("l", ankle0["l"]), ("r", ankle0["r"])], subj, 0.95)
    pt[2] = seat_hip

    t_turn, t_mid, t_touch = T(0.30), T(0.95), T(1.50)
    lead = st.lead_foot_b if rng.random() > 0.2 else ("l" if st.lead_foot_b == "r" else "r")
    trail = "l" if lead == "r" else "r"
    t_off = {lead: T(1.74)}
    t_off[trail] = t_off[lead] + tau * (0.14 + 0.05 * abs(rng.standard_normal()))
    swing = tau * (0.80 + 0.04 * rng.standard_normal())
    t_land = {s: t_off[s] + swing for s in "lr"}
    t_settle = max(t_land.values()) + T(0.05)
    t_up, t_end = t_settle + T(0.35), t_settle + T(0.80)

    p0 = np.array([xs, centre[1], 0.0]) + 0.02 * f0
    p0[2] = max_pelvis_height(p0, phi0, [("l", ankle0["l"]), ("r", ankle0["r"])], subj, 0.994)
    phi_mid = phi0 + 0.75 * (phi_sit - phi0)
    pm = np.array([0.5 * (p0[0] + pt[0]), 0.0, 0.5 * (p0[2] + pt[2]) + 0.04])
    pm = feasible_pelvis(pm, phi_mid, [("l", ankle0["l"]), ("r", ankle0["r"])], subj, 0.96)
    pelvis = [(0.0, p0), (t_turn, p0 - 0.01 * f0), (t_mid, pm), (t_touch, pt), (t_off[lead], pt),
              (t_settle, end["p_end"]), (t_end, end["p_end"])]
    yaw = [(0.0, phi0), (t_turn, phi0 + 5.0), (t_mid, phi_mid), (t_touch, phi_sit), (t_off[lead], phi_sit - 3.0),
           (t_settle, end["yaw_end"]), (t_end, end["yaw_end"])]
    lean_max = st.trunk_lean_b * (1.0 + 0.08 * rng.standard_normal())
    lean = [(0.0, 0.0), (t_turn, 0.05 * lean_max), (t_mid, 0.6 * lean_max), (t_touch, lean_max),
            (t_off[trail], lean_max), (t_settle, 0.5 * lean_max), (t_up, -8.0), (t_end, -8.0)]
    tilt = [(0.0, 0.0), (t_touch, 0.0), (t_settle, -8.0), (t_up, -14.0), (t_end, -14.0)]
    neck = st.neck_flex * (1.0 + 0.1 * rng.standard_normal())
    necks = [(0.0, 2.0), (t_turn, 2.0), (t_touch, neck), (t_settle, neck), (t_up, 6.0), (t_end, 6.0)]
    twist = [(0.0, 0.0), (t_touch, -6.0), (t_settle, 0.0), (t_end, 0.0)]
    clear = 0.06 + 0.5 * st.knee_lift + 0.008 * rng.standard_normal()
    keys = {"pelvis": pelvis, "yaw": yaw, "lean": lean, "tilt": tilt, "neck": necks, "twist": twist}
    for s in "lr":
        fk = _swing_keys(lay, subj, toe0[s], yaw0[s], end["toe"][s], end["foot_yaw"][s],
                         t_off[s] - T(0.22), t_off[s], t_land[s], 14.0, clear, rng)
        keys[f"toe_{s}"] = fk["toe"]
        keys[f"yaw_{s}"] = fk["yaw"]
        keys[f"pitch_{s}"] = fk["pitch"]
        tt = fk["times"]
        keys[f"poleup_{s}"] = [(0.0, 0.0), (t_mid, 0.0), (tt["off"], 0.15), (tt["apex"], 0.3), (tt["land"], 0.2),
                               (t_end, 0.2)]
    info = {"tempo": tau, "start_heading_deg": phi0, "sit_heading_deg": phi_sit, "stance_width": w,
            "stance_y": float(centre[1] - ha * 0), "lean_max_deg": lean_max, "neck_flex_deg": neck,
            "sill_clearance": clear, "lead_foot": lead, "duck_drop": 0.0}
    return Plan("B_hips_first", t_end, keys, (t_touch - 0.2 * tau, t_settle + 0.2 * tau), info)


PLANNERS = {"A_head_first": plan_head_first, "B_hips_first": plan_hips_first}
