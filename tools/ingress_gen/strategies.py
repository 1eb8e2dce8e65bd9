"""Motion plans for the two ingress strategies of the paper (docs/method.md §2).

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

from ingress_addon.core.car.layout import Layout
from ingress_addon.core.car.mockup import SEAT_SIZE

from .anthropometry import RATIOS, Subject

STRATEGIES = ("A_head_first", "B_hips_first")

TIME_SCALE = 1.2
"""All nominal key times are stretched by this factor (on top of the subject's tempo): with it the
foot-lift-to-seated phase lasts about 4-6 s, a little under the 6.44 s shortest average whole
entry (door handling included) of Bodenmiller et al. (SAE 2002-01-0091), and the swings are slow
enough for joint accelerations of normal, unhurried movement (checks.ACCEL_MAX)."""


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


def max_pelvis_height(
    pxy: np.ndarray, phi: float, ankles: list[tuple[str, np.ndarray]], subj: Subject, k: float
) -> float:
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


def feasible_pelvis(
    p: np.ndarray, phi: float, ankles: list[tuple[str, np.ndarray]], subj: Subject, k: float
) -> np.ndarray:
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


START_DISTANCE = 0.36
"""Ankle-centre distance from the door plane at the start (m, for a 1.75 m person, scaled by leg
length), plus the subject's stance_distance: close enough to reach the car floor in one step."""
START_X = -0.05
"""Stance centre along the car from the seat centre (m, x 1 = rearward): beside the front half of the
door opening, in front of the seat."""


def start_stance(lay: Layout, subj: Subject, rng: np.random.Generator) -> dict:
    """The standing place and heading beside the door, drawn from ONE distribution for both
    strategies (what a person does before starting shows nothing of the strategy to come): the
    subject's habitual heading +- 9 deg, place +- 4 cm across and +- 5 cm along the car."""
    st = subj.style
    k = subj.leg / 0.8575
    sx = lay.seat_centre[0]
    phi0 = st.facing + 9.0 * rng.standard_normal()
    w = st.stance_width * (1.0 + 0.08 * rng.standard_normal())
    ys = -(START_DISTANCE + st.stance_distance + 0.04 * rng.standard_normal()) * k
    xs = sx + (START_X + 0.05 * rng.standard_normal()) * k
    return {"phi0": float(phi0), "w": float(w), "ys": float(ys), "xs": float(xs)}


def car_tempo(lay: Layout) -> float:
    """Duration factor of a car: a lower roof rail and a lower seat make the entry slower.

    Direction from Bodenmiller et al. (SAE 2002-01-0091: entry time differs by body style) and
    Causse et al. (2012: a lower roof brings discomfort); no study gives seconds per millimetre, so
    the size is this generator's choice: +25 % per 250 mm lower rail (from d = 1.0 m) and +15 % per
    100 mm lower seat (from s = 0), bounded."""
    roof = np.clip((1.0 - lay.d) / 0.25, -0.4, 1.0)
    seat = np.clip(-lay.s / 0.1, -1.0, 1.0)
    return float(1.0 + 0.25 * roof + 0.15 * seat)


def seat_lean(lay: Layout) -> float:
    """Extra trunk flexion (deg) while sitting down onto a lower seat: people lean further forward to
    bring the centre of mass over the feet when the seat is low (sit-to-stand studies, e.g. Kim 2011
    for the hip/knee share); the size, 10 deg per 100 mm of seat offset s, is this generator's choice."""
    return float(10.0 * np.clip(-lay.s / 0.1, -1.0, 1.0))


FOOT_PIVOT_B = 0.75
"""Hips first: share of the turn toward the seat (about 70 deg) that the feet take by pivoting on the
balls of the feet while the person sits down; the hips take the rest."""


SEATED_HEADROOM = 0.035
"""Seated, a person keeps at least this between the crown and the headliner (m), by reclining."""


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
    hip_z = sz + RATIOS["seated_hip"] * h * (1.0 + 0.08 * rng.standard_normal())
    # recline (trunk pitch back from upright, deg): the subject's own, or more where the head would
    # not fit under the roof with SEATED_HEADROOM to spare (head top ~0.47 H above the hip joints)
    tilt_end = -14.0 + 3.0 * rng.standard_normal()
    room = lay.headliner_height - hip_z - SEATED_HEADROOM
    need = float(np.degrees(np.arccos(np.clip(room / (0.47 * h), -1.0, 1.0))))
    recline = max(12.0 + 3.0 * rng.standard_normal(), need)
    lean_end = -recline - 0.3 * tilt_end  # total trunk pitch = lean + 0.3 tilt (see build_local)
    # the back rests on the backrest: the rearmost point of the upper trunk (neck base 0.295 H up the
    # trunk, lumbar 0.02 H behind the hip line, trunk radius 0.062 H) touches the backrest's face
    back_face = sx + 0.5 * SEAT_SIZE[0]
    rear = (0.295 * np.sin(np.radians(recline)) + 0.02 + RATIOS["r_trunk"]) * h
    p_end = np.array([min(back_face - rear - 0.004, sx + 0.10), sy + 0.012 * rng.standard_normal(), hip_z])
    fd = st.foot_forward * subj.leg * (1.0 + 0.03 * rng.standard_normal())
    recline = (lean_end, tilt_end)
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
    return {"p_end": p_end, "yaw_end": yaw_end, "ankle": ankles, "toe": toes, "foot_yaw": yaws,
            "lean_end": float(recline[0]), "tilt_end": float(recline[1])}


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk time law 10 t^3 - 15 t^4 + 6 t^5 on [0, 1]: zero velocity and acceleration at the ends."""
    x = np.clip(tau, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


class SwingTrack:
    """A foot's ball (toe joint) position, heading or pitch over the whole clip: planted, then one
    swing along a smooth path through via points, timed by the minimum-jerk law, then planted."""

    def __init__(
        self, t_off: float, t_land: float, knots: list[float], values: list, before=None, after=None
    ):
        from scipy.interpolate import PchipInterpolator

        self.t_off, self.t_land = t_off, t_land
        self.f = PchipInterpolator(np.asarray(knots), np.asarray(values, float), axis=0)
        self.before, self.after = before, after

    def __call__(self, t: np.ndarray) -> np.ndarray:
        s = minimum_jerk((t - self.t_off) / (self.t_land - self.t_off))
        out = self.f(s)
        if self.before is not None:
            pre = t < self.t_off
            out[pre] = self.before(t[pre])
        if self.after is not None:
            post = t > self.t_land
            out[post] = out[post] + self.after(t[post])
        return out


def _swing_keys(
    lay: Layout,
    subj: Subject,
    toe0: np.ndarray,
    yaw0: float,
    toe1: np.ndarray,
    yaw1: float,
    t_hr: float,
    t_off: float,
    t_land: float,
    lift_pitch: float,
    clear: float,
    rng: np.random.Generator,
    pivot: tuple[float, float, float, float] | None = None,
    frac: tuple[float, float] = (0.4, 0.72),
    pre_pivot: tuple[float, float, float, float] | None = None,
) -> dict:
    """One foot: planted (heel rising from t_hr), one swing over the sill, planted on the floor.

    The ball of the foot follows a path through via points (lift, before the sill's outer edge, over
    the sill, above the landing spot, landing spot) parameterised by chord length; the time law is
    minimum jerk from t_off to t_land, so the foot leaves and lands with zero velocity and
    acceleration and comes down vertically onto its landing spot.
    """
    z_over = lay.sill_height + clear
    lift = toe0 + np.array([0.0, 0.0, 0.02])
    pre = np.array([toe0[0] + frac[0] * (toe1[0] - toe0[0]), -0.04, z_over])
    apex = np.array([toe0[0] + frac[1] * (toe1[0] - toe0[0]), lay.sill_width + 0.11, z_over + 0.01])
    lim = 0.5 * lay.door_width - 0.17  # keep the foot (and its toes) clear of the pillars
    pre[0] = np.clip(pre[0], -lim, lim)
    apex[0] = np.clip(apex[0], -lim - 0.05, lim + 0.05)
    above = toe1 + np.array([0.0, 0.0, 0.035 + 0.005 * rng.standard_normal()])
    pts = [toe0, lift, pre, apex, above, toe1]
    seg = [float(np.linalg.norm(b - a)) for a, b in zip(pts[:-1], pts[1:])]
    u = np.concatenate([[0.0], np.cumsum(seg)]) / sum(seg)
    toe = SwingTrack(t_off, t_land, list(u), pts)
    yaw_after = pitch_after = None
    if pivot is not None:  # after landing the foot pivots on its ball (heel slightly raised) to a new heading
        p0, p1, dyaw, heel_up = pivot

        q = 0.3 * (p1 - p0)  # the heel is up (ankle > 1 cm above flat) before the foot turns and after

        def yaw_after(tt, p0=p0, p1=p1, dyaw=dyaw, q=q):
            return dyaw * minimum_jerk((tt - (p0 + q)) / (p1 - p0 - 2 * q))

        def pitch_after(tt, p0=p0, p1=p1, heel_up=heel_up, q=q):
            up = minimum_jerk((tt - p0) / q)
            down = minimum_jerk((p1 - tt) / q)
            return heel_up * up * down

    yaw_before = None
    heel = PchipRamp(t_hr, t_off, 0.0, lift_pitch)
    if pre_pivot is not None:  # while still on the ground the foot turns on its ball (heel raised)
        b0, b1, dyaw_b, heel_b = pre_pivot
        qb = 0.3 * (b1 - b0)
        yaw_start = yaw0
        yaw0 = yaw0 + dyaw_b

        def yaw_before(tt, b0=b0, b1=b1, dyaw_b=dyaw_b, qb=qb, y0=yaw_start):
            return y0 + dyaw_b * minimum_jerk((tt - (b0 + qb)) / (b1 - b0 - 2 * qb))

        ramp = heel

        def heel(tt, b0=b0, b1=b1, heel_b=heel_b, qb=qb, ramp=ramp):
            return ramp(tt) + heel_b * minimum_jerk((tt - b0) / qb) * minimum_jerk((b1 - tt) / qb)

    yaw = SwingTrack(
        t_off,
        t_land,
        [0.0, u[2], u[3], u[4], 1.0],
        [yaw0, yaw0, 0.5 * (yaw0 + yaw1), yaw1, yaw1],
        before=yaw_before,
        after=yaw_after,
    )
    pitch = SwingTrack(
        t_off,
        t_land,
        [0.0, u[2], u[3], u[4], 1.0],
        [lift_pitch, -2.0, 0.0, 6.0, 0.0],
        before=heel,
        after=pitch_after,
    )
    s_of = lambda uu: float(uu)  # noqa: E731
    return {
        "toe": toe,
        "yaw": yaw,
        "pitch": pitch,
        "times": {
            "hr": t_hr,
            "off": t_off,
            "land": t_land,
            "pre": t_off + _time_at(s_of(u[2]), t_off, t_land),
            "apex": t_off + _time_at(s_of(u[3]), t_off, t_land),
            "above": t_off + _time_at(s_of(u[4]), t_off, t_land),
        },
    }


class PchipRamp:
    """0 -> value between t0 and t1 with the minimum-jerk law (heel rise)."""

    def __init__(self, t0: float, t1: float, v0: float, v1: float):
        self.t0, self.t1, self.v0, self.v1 = t0, t1, v0, v1

    def __call__(self, t: np.ndarray) -> np.ndarray:
        # a half minimum-jerk ramp ending with the slope the swing starts with (non-zero): use the
        # rising half of a smoothstep so the pitch keeps rising into the toe-off
        x = np.clip((t - self.t0) / (self.t1 - self.t0), 0.0, 1.0)
        return self.v0 + (self.v1 - self.v0) * x**2 * (3.0 - 2.0 * x)


def _time_at(s: float, t_off: float, t_land: float) -> float:
    taus = np.linspace(0.0, 1.0, 2001)
    return float(np.interp(s, minimum_jerk(taus), taus) * (t_land - t_off))


def plan_head_first(lay: Layout, subj: Subject, rng: np.random.Generator, knobs: dict | None = None) -> Plan:
    knobs = knobs or {}
    st = subj.style
    h = subj.stature
    ha = RATIOS["ankle_height"] * h
    start = start_stance(lay, subj, rng)
    style = float(knobs.get("style", 0.1))
    early = float(np.clip(2.0 * style, 0.0, 1.0))  # 0: pure head first, 1: on the border to hips first
    slow = knobs.get("slow", 1.0)
    tau = TIME_SCALE * car_tempo(lay) * slow * st.tempo * (1.0 + 0.06 * rng.standard_normal())
    T = _Clock(tau, rng)  # noqa: N806
    sx, sy, sz = lay.seat_centre
    end = _seated_end(lay, subj, rng)
    seat_hip = end["p_end"][2]
    # the first (inboard, right) foot lands in front of the seat near the door side and stays there;
    # the second foot ends outboard of it
    fwd_e, rgt_e = heading(end["yaw_end"]), right_of(end["yaw_end"])
    a_r = end["p_end"] + fwd_e * (st.foot_forward - 0.14 + 0.02 * rng.standard_normal()) * subj.leg
    a_r[1] = max(lay.sill_width + 0.22 * subj.leg / 0.8575, sy - 0.10) + 0.015 * rng.standard_normal()
    # in front of the cushion, the shank clear of its front edge
    a_r[0] = min(a_r[0], sx - 0.5 * SEAT_SIZE[0] - 0.19 * subj.leg / 0.8575)
    a_l = end["p_end"] + fwd_e * (st.foot_forward + 0.02 * rng.standard_normal()) * subj.leg
    a_l[1] = max(lay.sill_width + 0.16, a_r[1] - 0.17 + 0.01 * rng.standard_normal())
    for side, a in (("r", a_r), ("l", a_l)):
        a[2] = lay.floor_height + ha
        end["ankle"][side] = a
        end["toe"][side] = a + toe_offset_world(subj, end["foot_yaw"][side])
    del rgt_e

    k = subj.leg / 0.8575  # lengths below are for a 1.75 m person, scaled by leg length
    phi0, w, ys, xs = start["phi0"], start["w"], start["ys"], start["xs"]
    f0, r0 = heading(phi0), right_of(phi0)
    centre = np.array([xs, ys, ha])
    ankle0 = {"r": centre + r0 * w / 2, "l": centre - r0 * w / 2}
    # the standing (left) foot is already turned out toward car forward: the pelvis turns about
    # 50-70 deg over it before it leaves, more than hip rotation and foot twist could take
    yaw0 = {"r": phi0 - st.toe_out, "l": phi0 + st.toe_out + knobs.get("yaw_l", 10.0)}
    toe0 = {s: ankle0[s] + toe_offset_world(subj, yaw0[s]) for s in "lr"}
    for s in "lr":
        toe0[s][2] = RATIOS["toe_height"] * h

    # times (nominal seconds, scaled by tempo)
    # the first foot steps in; the trunk bends and the head goes under the rail (t_hc); the hips follow
    # over the sill (t_h1; sooner, with the hips turned further, the nearer the trial is to hips
    # first) and come down onto the front of the cushion (t_touch) in one continuous descent; the
    # trailing foot leaves the ground as the hips land and swings in while seated (Petzaell 1995:
    # able-bodied passengers sit down sideways while lifting in one leg and then the other)
    t_hr1, t_off1, t_land1 = T(0.35), T(0.55), T(1.30)
    t_bent, t_hc = T(1.05), T(1.45)
    t_h1 = T(1.80 - 0.30 * early)
    t_off2 = t_h1 + tau * (0.04 + 0.03 * rng.standard_normal())
    t_touch = t_off2 + tau * (0.30 + 0.04 * rng.standard_normal())
    t_land2 = t_off2 + tau * (0.85 + 0.05 * rng.standard_normal())
    t_ap2 = t_touch + 0.4 * (t_land2 - t_touch)
    t_settle, t_up, t_end = t_land2 + T(0.25), t_land2 + T(0.60), t_land2 + T(1.05)
    t_hr2 = t_off2 - 0.2 * tau

    # pelvis: the subject turns toward car forward and bends down over the standing (left) foot
    # while the right foot swings in (the trunk leans along the car, not into the rail), then
    # moves toward the door with the head low, so the head passes under the rail; over the sill
    # with the trailing leg nearly straight (its knee stays off the sill); the trailing foot
    # leaves as the hips come in; down onto the seat while turning to face forward.  Every key is
    # moved to the nearest position from which the planted feet are within reach.
    land1 = end["ankle"]["r"]
    phi_bent = 162.0 + 4.0 * rng.standard_normal()
    dphi = end["yaw_end"] - phi_bent
    both = [("l", ankle0["l"]), ("r", land1)]
    p0 = np.array([xs, ys, 0.0]) + 0.02 * f0
    p0[2] = max_pelvis_height(p0, phi0, [("l", ankle0["l"]), ("r", ankle0["r"])], subj, 0.994)
    p_shift = p0 - 0.03 * r0 + 0.02 * f0
    p_shift[2] = p0[2] - 0.015
    squat = (0.12 + 0.02 * rng.standard_normal()) * k
    x_duck = sx + (0.17 + 0.02 * rng.standard_normal()) * k
    # one continuous descent from standing to the seat (no dip and rise): each key takes a larger
    # share of the drop to the seated hip height, and stays below the previous key after the reach
    # projection
    z0, zs = p0[2], seat_hip
    drop = z0 - zs
    p_bent = np.array([x_duck, ys + 0.0 * k, z0 - (0.18 + 0.5 * squat) * drop])
    above1 = land1 + np.array([0.0, 0.0, 0.04])
    p_bent = feasible_pelvis(p_bent, phi_bent, [("l", ankle0["l"]), ("r", above1), ("r", land1)], subj, 0.95)
    p_bent[2] = min(p_bent[2], z0 - 0.03)
    p_hc = np.array([x_duck - 0.02 * k, (-0.16 + 0.08 * early) * k + 0.015 * rng.standard_normal(),
                     z0 - (0.40 + 0.5 * squat) * drop])
    p_hc = feasible_pelvis(p_hc, phi_bent + 3, both, subj, 0.955)
    p_hc[2] = min(p_hc[2], p_bent[2] - 0.02)
    phi_h1 = phi_bent + (0.25 + 0.35 * early) * dphi
    ph = np.array([sx + 0.02 * k, 0.05, z0 - (0.65 + 0.3 * squat) * drop])
    ph = feasible_pelvis(ph, phi_h1, both, subj, 0.965)
    ph[2] = min(ph[2], p_hc[2] - 0.02)
    # the hips stay above the seat height until they sit down (a lower key would mean rising onto the
    # seat afterwards); where a short leg cannot then reach the ground outside, the draw is rejected
    for key in (p_bent, p_hc, ph):
        key[2] = max(key[2], seat_hip + 0.005)
    phi_touch = phi_bent + 0.85 * dphi
    pt = np.array([sx + 0.01, sy - 0.13, seat_hip])
    pt = feasible_pelvis(pt, phi_touch, both, subj, 0.985)
    pt[2] = seat_hip
    # the first foot lands pointing between "away from the hips" (where the body is when it lands)
    # and car forward (where it will be when seated), so the shank leans over the foot's long axis
    away = np.degrees(np.arctan2(land1[1] - p_hc[1], land1[0] - p_hc[0]))
    yaw_seated = end["foot_yaw"]["r"]
    yaw_l1 = 0.5 * (away + end["yaw_end"]) - st.toe_out
    end["foot_yaw"]["r"] = yaw_l1
    end["toe"]["r"] = land1 + toe_offset_world(subj, yaw_l1)
    pivot_r = (t_off2, t_settle, yaw_seated - yaw_l1, 12.0)
    pelvis = [
        (0.0, p0),
        (T(0.15), p0),
        (t_off1, p_shift),
        (t_bent, p_bent),
        (t_hc, p_hc),
        (t_h1, ph),
        (t_touch, pt),
        (t_settle, end["p_end"]),
        (t_end, end["p_end"]),
    ]
    t_turn = T(0.85)
    yaw = [
        (0.0, phi0),
        (t_off1, phi0 + 0.3 * (phi_bent - phi0)),
        (t_turn, phi_bent - 2.0),
        (t_bent, phi_bent),
        (t_hc, phi_bent + 3 + 0.15 * early * dphi),
        (t_h1, phi_h1),
        (t_touch, phi_touch),
        (t_settle, end["yaw_end"]),
        (t_end, end["yaw_end"]),
    ]
    lean_max = st.trunk_lean * (1.0 + 0.08 * rng.standard_normal())
    side_bend = 10.0 + 3.0 * rng.standard_normal()
    bend = [
        (0.0, 0.0),
        (t_off1, 0.0),
        (t_bent, 0.6 * side_bend),
        (t_hc, side_bend),
        (t_h1, side_bend),
        (t_touch, 0.0),
        (t_end, 0.0),
    ]
    lean = [
        (0.0, 0.0),
        (T(0.2), 0.0),
        (t_off1, 0.1 * lean_max),
        (t_turn, 0.3 * lean_max),
        (t_bent, 0.75 * lean_max),
        (t_hc, lean_max),
        (t_h1, 0.9 * lean_max),
        (t_touch, 0.35 * lean_max + seat_lean(lay)),
        (t_ap2, 0.15 * lean_max),
        (t_up, end["lean_end"]),
        (t_end, end["lean_end"]),
    ]
    tilt = [
        (0.0, 0.0),
        (t_h1, 0.0),
        (t_touch, -10.0),
        (t_ap2, -16.0),
        (t_up, end["tilt_end"]),
        (t_end, end["tilt_end"]),
    ]
    neck = st.neck_flex * (1.0 + 0.1 * rng.standard_normal())
    necks = [
        (0.0, 2.0),
        (T(0.2), 2.0),
        (t_off1, 0.5 * neck),
        (t_bent, neck),
        (t_h1, neck),
        (t_touch, 0.6 * neck),
        (t_up, 6.0),
        (t_end, 6.0),
    ]
    twist = [(0.0, 0.0), (t_bent, -6.0), (t_hc, -8.0), (t_touch, -3.0), (t_up, 0.0), (t_end, 0.0)]
    clear = 0.035 + 0.5 * st.knee_lift + 0.006 * rng.standard_normal()
    foot_r = _swing_keys(
        lay,
        subj,
        toe0["r"],
        yaw0["r"],
        end["toe"]["r"],
        end["foot_yaw"]["r"],
        t_hr1,
        t_off1,
        t_land1,
        16.0,
        clear,
        rng,
        pivot=pivot_r,
    )
    foot_l = _swing_keys(
        lay,
        subj,
        toe0["l"],
        yaw0["l"],
        end["toe"]["l"],
        end["foot_yaw"]["l"],
        t_hr2,
        t_off2,
        t_land2,
        18.0,
        clear,
        rng,
        frac=(0.8, 0.95),
    )
    keys = {
        "pelvis": pelvis,
        "yaw": yaw,
        "lean": lean,
        "tilt": tilt,
        "neck": necks,
        "twist": twist,
        "bend": bend,
    }
    for s, fk in (("r", foot_r), ("l", foot_l)):
        keys[f"toe_{s}"] = fk["toe"]
        keys[f"yaw_{s}"] = fk["yaw"]
        keys[f"pitch_{s}"] = fk["pitch"]
        tt = fk["times"]
        keys[f"poleup_{s}"] = [
            (0.0, 0.0),
            (tt["hr"], 0.0),
            (tt["apex"], 0.05),
            (tt["land"], 0.05),
            (t_end, 0.05),
        ]
    info = {
        "tempo": tau,
        "start_heading_deg": phi0,
        "stance_width": w,
        "stance_y": ys,
        "lean_max_deg": lean_max,
        "neck_flex_deg": neck,
        "sill_clearance": clear,
        "squat": squat,
    }
    info["drop_window"] = (t_land1, t_h1 + 0.2 * tau)
    info["style"] = style
    info["car_tempo"] = car_tempo(lay)
    info["seat_window"] = (t_touch, t_end)
    info["settle_window"] = (t_settle, t_up)
    info["descent_start"] = t_off1
    info["descent"] = (t_off1, t_touch, seat_hip)
    info["swing"] = {"r": (t_off1, t_land1), "l": (t_off2, t_land2)}
    return Plan("A_head_first", t_end, keys, (t_off1, t_h1), info)


def plan_hips_first(lay: Layout, subj: Subject, rng: np.random.Generator, knobs: dict | None = None) -> Plan:
    knobs = knobs or {}
    st = subj.style
    h = subj.stature
    ha = RATIOS["ankle_height"] * h
    k = subj.leg / 0.8575
    start = start_stance(lay, subj, rng)
    style = float(knobs.get("style", 0.9))
    late = float(np.clip(2.0 * (1.0 - style), 0.0, 1.0))  # 0: pure hips first, 1: on the border to head first
    slow = knobs.get("slow", 1.0)
    tau = TIME_SCALE * car_tempo(lay) * slow * st.tempo * (1.0 + 0.06 * rng.standard_normal())
    T = _Clock(tau, rng)  # noqa: N806
    end = _seated_end(lay, subj, rng)
    sx, sy, sz = lay.seat_centre
    seat_hip = end["p_end"][2]

    # standing beside the door (the same start as head first), the person turns the back obliquely
    # toward the seat while sitting down backward onto the cushion edge, feet kept where they stood
    # (pivoting on them), so the thighs pass above the sill
    phi0, w, ys, xs = start["phi0"], start["w"], start["ys"], start["xs"]
    phi_sit = phi0 + 68.0 + 4.0 * rng.standard_normal()
    f0, r0 = heading(phi0), right_of(phi0)
    yaw0 = {"r": phi0 - st.toe_out, "l": phi0 + st.toe_out + 10.0}
    centre = np.array([xs, ys, ha])
    ankle0 = {"r": centre + r0 * w / 2, "l": centre - r0 * w / 2}
    toe0 = {s: ankle0[s] + toe_offset_world(subj, yaw0[s]) for s in "lr"}
    for s in "lr":
        toe0[s][2] = RATIOS["toe_height"] * h
    # the hips touch down on the front of the cushion
    pt = np.array(
        [
            0.5 * (ankle0["l"][0] + ankle0["r"][0]) + 0.05 * k,
            lay.sill_width + 0.13 + 0.01 * rng.standard_normal(),
            seat_hip,
        ]
    )
    pt = feasible_pelvis(pt, phi_sit, [("l", ankle0["l"]), ("r", ankle0["r"])], subj, 0.95)
    pt[2] = seat_hip

    t_turn, t_mid, t_touch = T(0.30), T(0.95), T(1.50)
    lead = st.lead_foot_b if rng.random() > 0.2 else ("l" if st.lead_foot_b == "r" else "r")
    trail = "l" if lead == "r" else "r"
    t_off = {lead: t_touch + tau * (0.10 + 0.02 * rng.standard_normal())}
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
    pelvis = [
        (0.0, p0),
        (t_turn, p0 - 0.01 * f0),
        (t_mid, pm),
        (t_touch, pt),
        (t_off[lead], pt),
        (t_settle, end["p_end"]),
        (t_end, end["p_end"]),
    ]
    yaw = [
        (0.0, phi0),
        (t_turn, phi0 + 5.0),
        (t_mid, phi_mid),
        (t_touch, phi_sit),
        (t_off[lead], phi_sit - 3.0 - 15.0 * late),
        (t_settle, end["yaw_end"]),
        (t_end, end["yaw_end"]),
    ]
    lean_max = (st.trunk_lean_b * (1.0 - 0.3 * late) + seat_lean(lay)) * (1.0 + 0.08 * rng.standard_normal())
    # sitting down the trunk leans forward; once seated the pelvis rolls back and the back rounds
    # (slumped), which keeps the head low and forward while the hips flex to lift the legs
    lean = [
        (0.0, 0.0),
        (t_turn, 0.05 * lean_max),
        (t_mid, 0.6 * lean_max),
        (t_touch, lean_max),
        (t_off[trail], lean_max),
        (t_settle, 0.6 * lean_max),
        (t_up, end["lean_end"]),
        (t_end, end["lean_end"]),
    ]
    tilt = [
        (0.0, 0.0),
        (t_mid, 0.0),
        (t_touch, -8.0),
        (t_off[lead], -24.0),
        (t_settle, -26.0),
        (t_up, end["tilt_end"]),
        (t_end, end["tilt_end"]),
    ]
    neck = st.neck_flex * (1.0 + 0.1 * rng.standard_normal())
    necks = [(0.0, 2.0), (t_turn, 2.0), (t_touch, neck), (t_settle, neck), (t_up, 6.0), (t_end, 6.0)]
    twist = [(0.0, 0.0), (t_touch, -6.0), (t_settle, 0.0), (t_end, 0.0)]
    clear = 0.035 + 0.5 * st.knee_lift + 0.006 * rng.standard_normal()
    keys = {"pelvis": pelvis, "yaw": yaw, "lean": lean, "tilt": tilt, "neck": necks, "twist": twist}
    for s in "lr":
        fk = _swing_keys(
            lay,
            subj,
            toe0[s],
            yaw0[s],
            end["toe"][s],
            end["foot_yaw"][s],
            t_off[s] - T(0.22),
            t_off[s],
            t_land[s],
            14.0,
            clear,
            rng,
            frac=(0.85, 0.95),
            pre_pivot=(t_turn, t_touch, FOOT_PIVOT_B * (phi_sit - phi0), 14.0),
        )
        keys[f"toe_{s}"] = fk["toe"]
        keys[f"yaw_{s}"] = fk["yaw"]
        keys[f"pitch_{s}"] = fk["pitch"]
        tt = fk["times"]
        keys[f"poleup_{s}"] = [
            (0.0, 0.0),
            (t_mid, 0.0),
            (tt["off"], 0.1),
            (tt["apex"], 0.15),
            (tt["land"], 0.1),
            (t_end, 0.1),
        ]
    info = {
        "tempo": tau,
        "start_heading_deg": phi0,
        "sit_heading_deg": phi_sit,
        "stance_width": w,
        "stance_y": float(centre[1] - ha * 0),
        "lean_max_deg": lean_max,
        "neck_flex_deg": neck,
        "sill_clearance": clear,
        "lead_foot": lead,
        "duck_drop": 0.0,
        "swing": {s: (t_off[s], t_land[s]) for s in "lr"},
        "style": style,
        "car_tempo": car_tempo(lay),
        "seat_window": (t_touch, t_end),
        "settle_window": (t_settle, t_up),
    }
    return Plan("B_hips_first", t_end, keys, (t_touch - 0.2 * tau, t_settle + 0.2 * tau), info)


PLANNERS = {"A_head_first": plan_head_first, "B_hips_first": plan_hips_first}
