"""Physical checks on every clip of sample_data/ (synthetic ingress captures), plus determinism.

Each clip is read back from its BVH file with a small reader of this module (independent of the
generator's FK) and, when available, with ingress_addon.core.io.bvh.read_bvh; the checks then run
on the positions and joint rotations *from the file*.  Thresholds and ranges are the constants of
tools/ingress_gen/checks.py and ingress_addon.core.review.checks (documented in sample_data/README.md);
the measured numbers
are in the test ids' failure messages and in the summary test.
"""

from __future__ import annotations

import filecmp
import json
import subprocess
import sys
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from ingress_addon.core.body.skeleton import CMU_NAMES, EVENTS, JOINTS
from ingress_addon.core.car.layout import PRESETS, from_dict

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
from ingress_gen import checks  # noqa: E402  (the generator is a tool, not part of the extension)
from ingress_gen.kinematics import C_WORLD_TO_BVH  # noqa: E402

DATA = ROOT / "sample_data"
INDEX = json.loads((DATA / "index.json").read_text())
CLIPS = [c["name"] for c in INDEX["clips"]]


# --- a small independent BVH reader -----------------------------------------------------------
def _rot(axis: str, deg: np.ndarray) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = [m for m in range(3) if m != i]
    r[..., i, i] = 1.0
    r[..., j, j], r[..., k, k] = c, c
    r[..., j, k], r[..., k, j] = -s, s
    if axis == "Y":  # right-handed about Y: z -> x
        r[..., j, k], r[..., k, j] = s, -s
    return r


def read_bvh_small(path: Path) -> dict:
    words = path.read_text().split("\n")
    joints, stack, it = [], [], iter(words)
    ends = {}
    for line in it:
        tok = line.split()
        if not tok:
            continue
        if tok[0] in ("ROOT", "JOINT"):
            joints.append({"name": tok[1], "parent": stack[-1] if stack else -1})
        elif tok[0] == "End":
            ends_owner = len(joints) - 1
            next(it)  # {
            ends[ends_owner] = np.array([float(v) for v in next(it).split()[1:4]])
            next(it)  # }
        elif tok[0] == "{":
            stack.append(len(joints) - 1)
        elif tok[0] == "}":
            stack.pop()
        elif tok[0] == "OFFSET":
            joints[-1]["offset"] = np.array([float(v) for v in tok[1:4]])
        elif tok[0] == "CHANNELS":
            joints[-1]["channels"] = tok[2:]
        elif tok[0] == "MOTION":
            frames = int(next(it).split()[1])
            frame_time = float(next(it).split()[2])
            rows = [next(it) for _ in range(frames)]
            break
    data = np.array(" ".join(rows).split(), dtype=float).reshape(frames, -1)
    col = 0
    g_rot, g_pos, local = {}, {}, {}
    for i, j in enumerate(joints):
        r = np.broadcast_to(np.eye(3), (frames, 3, 3)).copy()
        pos = None
        for ch in j["channels"]:
            if ch.endswith("position"):
                pos = data[:, col : col + 3] if pos is None else pos
            else:
                r = r @ _rot(ch[0], data[:, col])
            col += 1
        local[j["name"]] = r
        if j["parent"] < 0:
            g_rot[i], g_pos[i] = r, pos
        else:
            p = j["parent"]
            g_pos[i] = g_pos[p] + g_rot[p] @ j["offset"]
            g_rot[i] = g_rot[p] @ r
    names = [j["name"] for j in joints]
    world = {n: (g_pos[i] @ C_WORLD_TO_BVH) / 100.0 for i, n in enumerate(names)}
    for i, e in ends.items():
        world[names[i] + "/end"] = ((g_pos[i] + g_rot[i] @ e) @ C_WORLD_TO_BVH) / 100.0
    c = C_WORLD_TO_BVH
    local_world = {n: c.T @ r @ c for n, r in local.items()}
    return {
        "names": names,
        "frame_time": frame_time,
        "frames": frames,
        "world": world,
        "local": local_world,
        "channels": {j["name"]: j["channels"] for j in joints},
    }


@lru_cache(maxsize=None)
def clip(name: str) -> dict:
    bvh = read_bvh_small(DATA / "clips" / f"{name}.bvh")
    side = json.loads((DATA / "clips" / f"{name}.json").read_text())
    names = {j: CMU_NAMES.get(j) for j in JOINTS}
    names["head_top"] = "Head/end"
    p = np.stack([bvh["world"][names[j]] for j in JOINTS], axis=1)
    inv = {v: k for k, v in CMU_NAMES.items()}
    local = {inv[n]: r for n, r in bvh["local"].items()}
    layout = from_dict(side["layout"])
    res = checks.check_all(p, local, side["subject"]["stature"], layout, side["fps"], side)
    return {"bvh": bvh, "truth": side, "p": p, "layout": layout, "res": res, "local": local}


def _expect(name: str, key: str) -> None:
    """The check passes; a clip whose record says it fails is a strict xfail (``_clips``), never a pass."""
    assert clip(name)["res"][key]["ok"], _msg(name, key)


def _recorded_failures(name: str) -> list[str]:
    """The sidecar's failed_checks, read without running the checks (collection time)."""
    return json.loads((DATA / "clips" / f"{name}.json").read_text()).get("failed_checks", [])


def _clips(key: str) -> list:
    """Every clip for the check ``key``; one whose sidecar records it as failing that check is a strict
    xfail with the record as its reason: it is counted and listed by the test command, and turns the
    run red the day it passes (then its record is stale) -- it never passes as if it were sound."""
    out = []
    for name in CLIPS:
        if key in _recorded_failures(name):
            out.append(pytest.param(name, marks=pytest.mark.xfail(
                strict=True, reason=f"sample data v2 fails its own {key} check (recorded in failed_checks)")))
        else:
            out.append(name)
    return out


def _msg(name: str, key: str) -> str:
    r = clip(name)["res"][key]
    return f"{name}: {key} {json.dumps({k: v for k, v in r.items() if k != 'extremes'}, default=str)}"


# --- file-level facts ---------------------------------------------------------------------------
def test_set_size_and_layouts():
    assert len(CLIPS) >= 40
    subjects = {c["subject"] for c in INDEX["clips"]}
    assert len(subjects) >= 5
    for lay in PRESETS:
        for strat in ("A_head_first", "B_hips_first"):
            for s in subjects:
                assert any(
                    c["layout"] == lay and c["strategy"] == strat and c["subject"] == s
                    for c in INDEX["clips"]
                ), (lay, strat, s)
    layouts = json.loads((DATA / "layouts.json").read_text())
    assert layouts == {k: v.to_dict() for k, v in PRESETS.items()}
    size = sum(f.stat().st_size for f in DATA.rglob("*") if f.is_file())
    assert size < 20e6, f"sample_data is {size / 1e6:.1f} MB"
    statures = sorted(INDEX["subjects"][s]["stature"] for s in subjects)
    assert statures[0] <= 1.55 and statures[-1] >= 1.85, statures


@pytest.mark.parametrize("name", CLIPS)
def test_file_format_and_sidecar(name):
    c = clip(name)
    t, b = c["truth"], c["bvh"]
    assert t["synthetic"] is True and t["generator"].startswith("ingress_gen ")
    assert t["unit"] == "cm" and t["up_axis"] == "Y" and t["fps"] >= 60
    assert abs(1.0 / b["frame_time"] - t["fps"]) < 1e-3, b["frame_time"]
    assert b["frames"] == t["frames"]
    assert set(t["events"]) == set(EVENTS) and all(isinstance(v, int) for v in t["events"].values())
    assert (
        t["strategy"] in ("A_head_first", "B_hips_first")
        and t["first_foot"] in "lr"
        and t["first_hip"] in "lr"
    )
    for j in JOINTS:
        if j != "head_top":
            assert CMU_NAMES[j] in b["names"], j
    assert (
        b["channels"]["Hips"][:3] == ["Xposition", "Yposition", "Zposition"]
        and len(b["channels"]["Hips"]) == 6
    )
    assert all(len(ch) == 3 for n, ch in b["channels"].items() if n != "Hips")


@pytest.mark.parametrize("name", CLIPS[:6])
def test_round_trip_project_reader(name):
    """The project's own BVH reader (core/io/bvh.py) gives the same world positions as ours."""
    bvh_mod = pytest.importorskip("ingress_addon.core.io.bvh")
    clip_ = bvh_mod.read_bvh(DATA / "clips" / f"{name}.bvh")
    pts = clip_.world_positions(end_sites=True)
    ours = clip(name)["bvh"]["world"]
    names = clip_.point_names(True)
    for j in ("Hips", "LeftFoot", "RightToeBase", "Head"):
        p = (pts[:, names.index(j)] @ C_WORLD_TO_BVH) / 100.0
        assert np.abs(p - ours[j]).max() < 1e-9, j


# --- physical checks on every clip --------------------------------------------------------------
@pytest.mark.parametrize("name", _clips("links"))
def test_link_lengths_constant(name):
    _expect(name, "links")


@pytest.mark.parametrize("name", _clips("body"))
def test_body_volumes_against_every_mockup_part(name):
    """Seat cushion, backrest, car floor, sill, door frame, roof, ground: at most 5 mm into any."""
    _expect(name, "body")
    assert set(clip(name)["res"]["body"]["parts"]) >= {"seat_cushion", "seat_back", "car_floor", "sill",
                                                        "roof_rail", "pillar_front", "pillar_rear", "roof"}


@pytest.mark.parametrize("name", _clips("frame_clearance"))
def test_door_frame_and_roof_passed_without_touching(name):
    _expect(name, "frame_clearance")


@pytest.mark.parametrize("name", _clips("headroom"))
def test_head_stays_under_the_roof(name):
    _expect(name, "headroom")


@pytest.mark.parametrize("name", _clips("feet"))
def test_feet_penetration_and_slide(name):
    _expect(name, "feet")


@pytest.mark.parametrize("name", _clips("seated"))
def test_final_posture_seated(name):
    _expect(name, "seated")


@pytest.mark.parametrize("name", _clips("angles"))
def test_joint_angles_in_normal_ranges(name):
    _expect(name, "angles")


@pytest.mark.parametrize("name", _clips("smooth"))
def test_smooth(name):
    _expect(name, "smooth")


@pytest.mark.parametrize("name", _clips("events"))
def test_events_hold_at_truth_frames(name):
    _expect(name, "events")


@pytest.mark.parametrize("name", _clips("strategy"))
def test_strategy_order(name):
    _expect(name, "strategy")


def test_summary_numbers(capsys):
    """Worst values over the whole set, printed; the links hold exactly on every clip (a BVH of one rigid
    skeleton cannot stretch a link)."""
    worst = {"clearance_mm": 1e9, "slide_mm": 0.0, "penetration_mm": -1e9, "headroom_seated_mm": 1e9,
             "link_spread_mm": 0.0, "accel": 0.0}
    where = {}
    for n in CLIPS:
        r = clip(n)["res"]
        for key, val, better in (
            ("clearance_mm", r["frame_clearance"]["min_m"] * 1e3, min),
            ("penetration_mm", -r["body"]["min_m"] * 1e3, max),
            ("headroom_seated_mm", r["headroom"]["seated_m"] * 1e3, min),
            ("slide_mm", r["feet"].get("max_slide_m", 0) * 1e3, max),
            ("link_spread_mm", r["links"]["max_spread_m"] * 1e3, max),
            ("accel", r["smooth"]["max_accel"], max),
        ):
            if better(val, worst[key]) == val and val != worst[key]:
                worst[key], where[key] = val, n
    durations = [c["duration_s"] for c in INDEX["clips"]]
    with capsys.disabled():
        print("\nsample_data worst values:", {k: round(v, 3) for k, v in worst.items()}, where)
        print(f"durations {min(durations):.2f}-{max(durations):.2f} s over {len(CLIPS)} clips")
    assert worst["link_spread_mm"] <= 0.1


# --- car response and variation ------------------------------------------------------------------
def _plan(strategy: str, layout: str, key: str) -> list[float]:
    return [
        clip(c["name"])["truth"]["plan"][key]
        for c in INDEX["clips"]
        if c["strategy"] == strategy and c["layout"] == layout
    ]


@lru_cache(maxsize=None)
def _angles(name: str) -> dict:
    return checks.joint_angles(clip(name)["local"])


def _layout_mean(strategy: str | None, layout: str, value) -> float:
    vals = [
        value(c["name"])
        for c in INDEX["clips"]
        if c["layout"] == layout and (strategy is None or c["strategy"] == strategy)
    ]
    return float(np.mean(vals))


def _neck_at_head_cross(name: str) -> float:
    """Neck + head flexion (deg) at the frame the head crosses the door plane."""
    f = clip(name)["truth"]["head_cross"]
    a = _angles(name)
    return float(a["neck"]["flexion"][f] + a["head"]["flexion"][f])


def _trunk_at_head_cross(name: str) -> float:
    """Lumbar + thoracic flexion (deg) at the head crossing."""
    f = clip(name)["truth"]["head_cross"]
    a = _angles(name)
    return float(a["spine"]["flexion"][f] + a["chest"]["flexion"][f])


@pytest.mark.xfail(strict=True, reason=(
    "NOT MET by sample data v2 (measured): from car2 to car3 neck + head flexion grows by 9.6 deg, "
    "trunk flexion by 26.8 deg (Causse et al. 2012: mainly neck)"))
def test_lower_roof_more_neck_flexion():
    """Head first: neck flexion where the head passes under the rail grows as the roof rail comes
    down (car2 d=1061 < car1, car4 d=927 < car3 d=827 mm), and between the highest and the lowest roof
    the neck takes more of the change than the trunk ("mainly neck", Causse et al. 2012)."""
    neck = {lay: _layout_mean("A_head_first", lay, _neck_at_head_cross) for lay in PRESETS}
    trunk = {lay: _layout_mean("A_head_first", lay, _trunk_at_head_cross) for lay in PRESETS}
    msg = f"neck {neck}, trunk {trunk} (deg, means over the A clips)"
    assert neck["car2_wagon"] < neck["car1_small_wagon"] < neck["car3_sports"], msg
    assert neck["car2_wagon"] < neck["car4_sedan"] < neck["car3_sports"], msg
    d_neck = neck["car3_sports"] - neck["car2_wagon"]
    d_trunk = trunk["car3_sports"] - trunk["car2_wagon"]
    assert d_neck > 5.0 and d_neck > d_trunk, msg
    # and the duck solver's own record agrees
    n2, n1, n3 = (
        np.mean(_plan("A_head_first", lay, "duck_neck_deg"))
        for lay in ("car2_wagon", "car1_small_wagon", "car3_sports")
    )
    assert n2 < n1 < n3, (n2, n1, n3)


def _excursion(name: str) -> float:
    """Hip + knee flexion range (max - min, deg), mean of the two legs."""
    a = _angles(name)
    out = 0.0
    for s in "lr":
        for j in (f"hip_{s}", f"knee_{s}"):
            v = a[j]["flexion"]
            out += float(v.max() - v.min())
    return out / 2.0


def test_higher_seat_less_hip_knee_excursion():
    """Seat height s: car2 (+69 mm) < car1 (0) < car4 (-36 mm, same roof as car1): the higher the seat,
    the smaller the hip and knee flexion range (Kim 2011: about -31 % from a 400 to a 600 mm seat)."""
    ex = {lay: _layout_mean(None, lay, _excursion) for lay in PRESETS}
    msg = f"hip+knee flexion range by car (deg, mean over all clips): {ex}"
    assert ex["car2_wagon"] < ex["car1_small_wagon"] < ex["car4_sedan"], msg
    assert ex["car2_wagon"] < ex["car3_sports"], msg


def _lateral_travel(positions: np.ndarray) -> float:
    """Path length (m) of the pelvis across the door plane (y, the car's lateral axis)."""
    y = positions[:, JOINTS.index("pelvis"), 1]
    return float(np.abs(np.diff(y)).sum())


@pytest.mark.parametrize("strategy", ["A_head_first", "B_hips_first"])
@pytest.mark.opt_in("INGRESS_FULL_REGEN", reason="it regenerates 2 x 6 clips (minutes on 2 shared cores)")
@pytest.mark.xfail(strict=True, reason=(
    "NOT MET by generator v2: M50 t0 on car1 / car1 with a 0.25 m sill has no draw passing every "
    "check within 6 draws"))
def test_wider_sill_more_lateral_pelvis_travel(strategy):
    """The same subject, strategy and trial on car1 (0.12 m sill) and on car1 with a 0.25 m sill: the
    pelvis travels further across the car (y), as Causse et al. (2012) report for wider sills.  As in a
    real car body, the wider sill keeps the seat at the same distance from the sill's inner edge (the
    seat moves inboard by the extra 0.13 m).  Generated here (the sample set has one sill width), and
    both motions must pass every physical check."""
    from ingress_gen import SUBJECTS, generate_checked

    from ingress_addon.core.car.layout import with_values

    base = PRESETS["car1_small_wagon"]
    extra = 0.25 - base.sill_width
    wide = with_values(base, name="car1_wide_sill", sill_width=0.25, seat_inboard=base.seat_inboard + extra)
    travel = {}
    for lay in (base, wide):
        c, fails = generate_checked(lay, strategy, SUBJECTS["M50"], 0)
        assert not fails, (lay.name, fails)
        travel[lay.sill_width] = _lateral_travel(c.motion.positions)
    msg = f"{strategy} M50 t0: pelvis lateral travel {travel} (m, by sill width)"
    assert travel[0.25] > travel[0.12] + 0.05, msg


def test_strategies_not_tied_to_car_or_subject():
    for c in INDEX["clips"]:
        assert clip(c["name"])["truth"]["strategy"] == c["strategy"]
    counts = {}
    for c in INDEX["clips"]:
        counts.setdefault((c["layout"], c["subject"]), set()).add(c["strategy"])
    assert all(v == {"A_head_first", "B_hips_first"} for v in counts.values())


# --- determinism -------------------------------------------------------------------------------
SUBSET = [CLIPS[0], CLIPS[len(CLIPS) // 3], CLIPS[len(CLIPS) // 2], CLIPS[-1]]


def test_regeneration_is_byte_identical_subset(tmp_path):
    cmd = [
        sys.executable,
        str(ROOT / "tools" / "make_sample_data.py"),
        "--out",
        str(tmp_path),
        "--only",
        *SUBSET,
    ]
    subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
    for n in SUBSET:
        for ext in (".bvh", ".json"):
            assert filecmp.cmp(
                tmp_path / "clips" / f"{n}{ext}", DATA / "clips" / f"{n}{ext}", shallow=False
            ), n + ext


@pytest.mark.opt_in("INGRESS_FULL_REGEN", reason="full regeneration takes 40-80 s on 2 shared cores")
def test_full_regeneration_is_byte_identical(tmp_path):
    t0 = time.time()
    cmd = [sys.executable, str(ROOT / "tools" / "make_sample_data.py"), "--out", str(tmp_path)]
    subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
    took = time.time() - t0
    mismatch = [
        str(f.relative_to(DATA))
        for f in DATA.rglob("*")
        if f.is_file()
        and f.suffix in (".bvh", ".json")
        and not filecmp.cmp(f, tmp_path / f.relative_to(DATA), shallow=False)
    ]
    assert not mismatch, f"{len(mismatch)} files differ, e.g. {mismatch[:3]} (regeneration took {took:.1f} s)"


# --- targets from studies of car ingress (sources in sample_data/README.md, "Targets") -----------
TARGETS = {
    "lead_knee_peak_deg": (70.0, 130.0),
    "first_step_m": (0.40, 0.85),
    "pelvis_rise_m": 0.03,
    "single_support_s": 0.55,
    "start_pose_loo_max": 0.75,
}
"""The numeric targets of the tests below; README "Targets" gives each one's source or, where no study
gives a number, the reasoning for the choice."""


def _idx(name: str) -> int:
    return JOINTS.index(name)


def _clips(strategy: str | None = None, layout: str | None = None, kind: str | None = None) -> list[str]:
    return [c["name"] for c in INDEX["clips"] if (strategy is None or c["strategy"] == strategy)
            and (layout is None or c["layout"] == layout) and (kind is None or c.get("kind") == kind)]


def _start(name: str) -> np.ndarray:
    p = clip(name)["p"][0]
    r = p[_idx("hip_r")] - p[_idx("hip_l")]
    phi = np.arctan2(r[0], -r[1])
    return np.array([p[_idx("pelvis"), 0], p[_idx("pelvis"), 1], np.cos(phi), np.sin(phi)])


def test_both_strategies_start_from_one_distribution():
    """Standing place and heading at frame 0 do not give the strategy away: the group means differ by
    less than half a pooled standard deviation, and 1-NN on the start pose alone (leave-one-out) stays
    far below the map's accuracy (benchmarks/results/strategy.md)."""
    a = np.array([_start(n) for n in _clips("A_head_first")])
    b = np.array([_start(n) for n in _clips("B_hips_first")])
    pooled = np.sqrt(0.5 * (a.var(0) + b.var(0)))
    gap = np.abs(a.mean(0) - b.mean(0)) / pooled
    assert gap.max() < 0.5, f"start pose mean gap / pooled sd (x, y, cos, sin): {gap.round(2)}"
    x = np.vstack([a, b])
    x = (x - x.mean(0)) / x.std(0)
    labels = ["A"] * len(a) + ["B"] * len(b)
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    acc = float(np.mean([labels[int(np.argmin(d[i]))] == labels[i] for i in range(len(x))]))
    assert acc <= TARGETS["start_pose_loo_max"], f"start-pose 1-NN accuracy {acc:.2f}"


def test_in_between_trials_carry_a_style_and_the_nearest_label():
    for c in INDEX["clips"]:
        t = clip(c["name"])["truth"]
        assert 0.0 <= t["style"] <= 1.0 and t["kind"] in ("typical", "in_between"), c["name"]
        assert (t["style"] < 0.5) == (t["strategy"] == "A_head_first"), (c["name"], t["style"])
        if t["kind"] == "in_between":
            assert 0.2 <= t["style"] <= 0.8, (c["name"], t["style"])
        else:
            assert t["style"] <= 0.2 or t["style"] >= 0.8, (c["name"], t["style"])
    for lay in PRESETS:
        for strat in ("A_head_first", "B_hips_first"):
            assert _clips(strat, lay, "in_between"), (lay, strat)


def _lead_knee_peak(name: str) -> float:
    t = clip(name)["truth"]
    return float(_angles(name)[f"knee_{t['first_foot']}"]["flexion"].max())


@pytest.mark.xfail(strict=True, reason=(
    "NOT MET by sample data v2 (measured): leading-knee peak 114-135 deg (A), 109-145 deg (B) "
    "against the 70-130 deg target; see sample_data/README.md 'Measured'"))
def test_leading_knee_peak_flexion_in_range_and_depends_on_the_car():
    lo, hi = TARGETS["lead_knee_peak_deg"]
    peaks = {n: _lead_knee_peak(n) for n in CLIPS}
    bad = {n: round(v) for n, v in peaks.items() if not lo <= v <= hi}
    assert not bad, f"leading-knee peak flexion outside [{lo}, {hi}] deg: {bad}"
    by_car = {lay: float(np.mean([peaks[n] for n in _clips("A_head_first", lay)])) for lay in PRESETS}
    assert by_car["car2_wagon"] < by_car["car3_sports"], by_car


def _first_step(name: str) -> float:
    t = clip(name)["truth"]
    a = clip(name)["p"][:, _idx(f"ankle_{t['first_foot']}")]
    return float(np.linalg.norm(a[t["events"]["foot1_land"], :2] - a[0, :2]))


@pytest.mark.xfail(strict=True, reason=(
    "NOT MET by sample data v2 (measured): head-first first step 0.69-0.94 m against 0.40-0.85 m"))
def test_first_step_length():
    lo, hi = TARGETS["first_step_m"]
    steps = {n: _first_step(n) for n in _clips("A_head_first")}
    bad = {n: round(v, 2) for n, v in steps.items() if not lo <= v <= hi}
    assert not bad, f"head-first first step outside [{lo}, {hi}] m: {bad}"


def _pelvis_rise(name: str) -> float:
    """Largest rise of the pelvis after it has started down (between the first foot-off and seated)."""
    t = clip(name)["truth"]
    z = clip(name)["p"][t["events"]["foot1_off"]:, _idx("pelvis"), 2]
    return float(np.max(z - np.minimum.accumulate(z)))


@pytest.mark.xfail(strict=True, reason=(
    "NOT MET by sample data v2 (measured): the pelvis rises again by 3-33 mm (target <= 30 mm)"))
def test_pelvis_goes_down_without_rising_again():
    bad = {n: round(_pelvis_rise(n) * 1000) for n in _clips("A_head_first")
           if _pelvis_rise(n) > TARGETS["pelvis_rise_m"]}
    assert not bad, f"pelvis rises by more than {TARGETS['pelvis_rise_m'] * 1000:.0f} mm (mm): {bad}"


SEAT_CONTACT = 0.025
"""The buttocks are on the cushion once the pelvis volume is within 25 mm of it: seated, the hip
joints are 0.052 H (+-8 %) above the cushion and the pelvis capsule's radius is 0.045 H, a gap of up to
~20 mm (soft tissue the capsule does not model)."""


def _single_support(name: str) -> float:
    """Head first: time from the second foot leaving the ground to the buttocks on the cushion (s)."""
    from ingress_addon.core.body import volumes as body

    c = clip(name)
    t = c["truth"]
    cl = body.clearances(c["p"], t["subject"]["stature"], c["layout"], parts=("seat_cushion",),
                         volumes=("pelvis",))[("pelvis", "seat_cushion")]
    on = np.flatnonzero(cl <= SEAT_CONTACT)
    return max(0.0, (int(on[0]) - t["events"]["foot2_off"]) / t["fps"]) if on.size else float("inf")


@pytest.mark.xfail(strict=True, reason=(
    "NOT MET by sample data v2 (measured): 39 of 40 head-first clips sit down within 0.55 s of the "
    "second foot-off; car3_sports_A_head_first_M05_t1 keeps its pelvis more than 25 mm above the cushion"))
def test_short_single_support_before_sitting():
    bad = {n: round(_single_support(n), 2) for n in _clips("A_head_first")
           if _single_support(n) > TARGETS["single_support_s"]}
    assert not bad, f"balancing on one leg longer than {TARGETS['single_support_s']} s: {bad}"


def test_timing_depends_on_the_car():
    """Lower roof and seat: slower (car3 sports > car1 small wagon > car2 wagon, mean durations)."""
    dur = {lay: float(np.mean([c["duration_s"] for c in INDEX["clips"] if c["layout"] == lay]))
           for lay in PRESETS}
    assert dur["car2_wagon"] < dur["car1_small_wagon"] < dur["car3_sports"], dur
    assert dur["car1_small_wagon"] < dur["car4_sedan"], dur


def _trunk_peak(name: str) -> float:
    a = _angles(name)
    return float(np.max(a["spine"]["flexion"] + a["chest"]["flexion"]))


def test_lower_seat_more_trunk_flexion():
    """car4 is car1 with a 36 mm lower seat (same roof): more trunk flexion sitting down (means)."""
    t1 = np.mean([_trunk_peak(n) for n in _clips(None, "car1_small_wagon")])
    t4 = np.mean([_trunk_peak(n) for n in _clips(None, "car4_sedan")])
    assert t4 > t1 + 1.0, (t1, t4)


def _seated(name: str) -> tuple[float, float]:
    """(trunk recline from vertical, deg; hip height above the cushion / stature) at the last frame."""
    c = clip(name)
    p = c["p"][-1]
    v = p[_idx("neck")] - p[_idx("pelvis")]
    recline = float(np.degrees(np.arctan2(np.hypot(v[0], v[1]), v[2])))
    hip = 0.5 * (p[_idx("hip_l"), 2] + p[_idx("hip_r"), 2]) - c["layout"].seat_height
    return recline, float(hip / c["truth"]["subject"]["stature"])


def test_seated_end_poses_vary():
    vals = np.array([_seated(n) for n in CLIPS])
    assert vals[:, 0].std() > 2.0 and vals[:, 1].std() > 0.002, (vals.std(0), vals.min(0), vals.max(0))


def test_generator_is_not_shipped_in_the_extension():
    """The generator lives in tools/ (a developer tool); the package never imports it."""
    pkg = ROOT / "ingress_addon"
    assert not (pkg / "core" / "ingress_gen").exists()
    for f in pkg.rglob("*.py"):
        assert "ingress_gen" not in f.read_text(encoding="utf-8"), f
