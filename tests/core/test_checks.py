"""core.review.checks (body volumes against every mock-up part, headroom, links, smoothness, feet, seated) and
the `check` command that runs them on a folder of BVH files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ingress_addon.cli import main
from ingress_addon.cli.check import check_file
from ingress_addon.core.body import volumes as body
from ingress_addon.core.body.anthropometry import RATIOS
from ingress_addon.core.body.skeleton import JOINTS
from ingress_addon.core.car import layout as lay
from ingress_addon.core.review import checks

ROOT = Path(__file__).resolve().parents[2]
CLIPS = sorted((ROOT / "sample_data" / "clips").glob("*.bvh"))
H = 1.75


def standing_pose(h: float) -> np.ndarray:
    """Upright, facing +X, left on +Y, feet flat (joint heights from core.body.anthropometry ratios)."""
    r = RATIOS
    pts = {"pelvis": (0, 0, r["hip_height"]), "spine": (0, 0, 0.605), "chest": (0, 0, 0.705),
           "neck": (0, 0, 0.825), "head": (0, 0, 0.915), "head_top": (0, 0, 1.0),
           "shoulder_l": (0, 0.115, 0.81), "elbow_l": (0, 0.115, 0.624), "wrist_l": (0, 0.115, 0.478)}
    for s, y in (("l", 0.05), ("r", -0.05)):
        pts.update({f"hip_{s}": (0, y, r["hip_height"]), f"knee_{s}": (0, y, r["knee_height"]),
                    f"ankle_{s}": (0, y, r["ankle_height"]),
                    f"toe_{s}": (r["toe_forward"], y, r["toe_height"])})
    pts.update({"shoulder_r": (0, -0.115, 0.81), "elbow_r": (0, -0.115, 0.624),
                "wrist_r": (0, -0.115, 0.478)})
    return np.array([pts[j] for j in JOINTS], float) * h


def _standing(frames: int = 5) -> np.ndarray:
    return np.repeat(standing_pose(H)[None], frames, axis=0)


def test_flat_foot_volume_rests_on_the_sole():
    """Standing flat, the heel-to-ball capsule touches the ground (0 clearance) and does not enter it."""
    p = _standing()
    cl = body.clearances(p, H, lay.preset("car1_small_wagon"), parts=("ground",),
                         volumes=("foot_l", "foot_r"))
    for c in cl.values():
        assert np.abs(c).max() < 1e-3, c
    heel, ball = body.sole_line(p[:, JOINTS.index("ankle_l")], p[:, JOINTS.index("toe_l")], H)
    assert np.allclose(ball[:, 2], RATIOS["r_foot"] * H, atol=1e-3)
    assert np.linalg.norm(heel - ball, axis=1) == pytest.approx(
        (RATIOS["heel_back"] - RATIOS["r_foot"] + RATIOS["toe_forward"]) * H, abs=2e-3)


def test_a_body_sunk_into_the_seat_is_reported_with_the_part():
    layout = lay.preset("car1_small_wagon")
    p = _standing()
    sx, sy, sz = layout.seat_centre
    # the upright body over the seat, its pelvis joint on the cushion top: legs and buttocks in the seat
    p = p - p[:, JOINTS.index("pelvis")][:, None] + np.array([sx, sy, sz])
    res = checks.body_parts(p, H, layout)
    # the hip line lies on the cushion's top face, so the pelvis capsule is a full radius in (a
    # clearance is the distance to the solid, 0 on or inside it, minus the radius); the thighs pass
    # straight through the cushion but are thinner (r_thigh 0.034 H < r_pelvis 0.045 H)
    seat = res["parts"]["seat_cushion"]
    assert not res["ok"] and seat["volume"] == "pelvis"
    assert seat["min_m"] == pytest.approx(-RATIOS["r_pelvis"] * H, abs=1e-9)
    assert res["parts"]["roof"]["min_m"] > 0.0  # the head is under the roof
    msg = checks.failures({"body": res})
    assert msg and res["part"] in msg[0] and "mm into" in msg[0]


def test_headroom_counts_the_roof_over_the_seat():
    layout = lay.preset("car1_small_wagon")
    p = _standing()
    sx, sy, _ = layout.seat_centre
    p = p + np.array([sx, sy, 0.0]) - p[:, JOINTS.index("pelvis")][:, None] * np.array([1, 1, 0])
    # the head sphere (volumes.py): centre 35 % of the way from the head joint (0.915 H) to the crown
    # (1.0 H), radius r_head H; its top is where the roof's headliner is met
    top = H * (0.915 + 0.35 * 0.085 + RATIOS["r_head"])
    # lowered so the sphere's top is 2 cm into the panel (its centre still below): exactly -2 cm
    res = checks.headroom(p - np.array([0.0, 0.0, top - layout.headliner_height - 0.02]), H, layout)
    assert not res["ok"] and res["min_m"] == pytest.approx(-0.02, abs=1e-9)
    # 10 cm lower than standing height: the sphere's centre is inside the panel, a full radius in
    res = checks.headroom(p - np.array([0.0, 0.0, 0.1]), H, layout)
    from ingress_addon.core.car.mockup import ROOF_THICKNESS

    centre = top - 0.1 - RATIOS["r_head"] * H
    assert layout.headliner_height < centre < layout.headliner_height + ROOF_THICKNESS
    assert not res["ok"] and res["min_m"] == pytest.approx(-RATIOS["r_head"] * H, abs=1e-9)
    # 50 cm lower: free, by the gap from the sphere's top to the headliner
    low = checks.headroom(p - np.array([0.0, 0.0, 0.5]), H, layout)
    assert low["ok"] and low["min_m"] == pytest.approx(layout.headliner_height - (top - 0.5), abs=1e-9)


def test_link_and_smoothness_checks_catch_a_jump():
    p = _standing(20)
    assert checks.link_lengths(p)["ok"] and checks.smooth(p, 60.0)["ok"]
    q = p.copy()
    q[10, JOINTS.index("wrist_l")] += 0.05  # one frame jumps 5 cm: a stretched link and a huge acceleration
    assert not checks.link_lengths(q)["ok"]
    bad = checks.smooth(q, 60.0)
    assert not bad["ok"] and bad["joint"] == "wrist_l" and bad["frame"] in (9, 10, 11)


def test_sliding_planted_foot_is_caught():
    p = _standing(30)
    events = {"foot1_off": 20, "foot1_land": 29, "foot2_off": 25, "foot2_land": 29}
    assert checks.feet(p, H, lay.preset("car1_small_wagon"), events, "l")["ok"]
    q = p.copy()
    for j in ("ankle_r", "toe_r"):
        q[:, JOINTS.index(j), 0] += np.linspace(0.0, 0.03, 30)  # slides 3 cm while planted
    res = checks.feet(q, H, lay.preset("car1_small_wagon"), events, "l")
    assert not res["ok"] and res["slide_where"].startswith("r")
    assert "event" in checks.feet(p, H, lay.preset("car1_small_wagon"), {}, "l")["error"]


@pytest.mark.skipif(not CLIPS, reason="no sample data")
def test_check_command_passes_sample_clips_and_fails_a_lowered_roof(tmp_path, capsys):
    src = CLIPS[0]
    rec = check_file(str(src))
    assert rec["ok"], rec["failures"]
    assert main(["check", str(src)]) == 0
    assert "1 file(s) checked, 0 failed" in capsys.readouterr().out
    # a tall subject's motion in a car whose roof is on the rail: the seated head is in the roof
    src = next(c for c in CLIPS if "_M95_" in c.name)
    shutil.copy(src, tmp_path / src.name)
    side = json.loads(src.with_suffix(".json").read_text())
    side["layout"]["headliner"] = 0.0
    (tmp_path / src.with_suffix(".json").name).write_text(json.dumps(side))
    assert main(["check", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "roof" in out
    assert main(["check", "--json", str(tmp_path)]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["files"][0]["results"]["headroom"]["ok"] is False


def test_check_command_names_a_bad_file(tmp_path, capsys):
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    assert main(["check", str(bad)]) == 1
    assert "broken.bvh" in capsys.readouterr().err
