"""Units, up axis, ground, facing and offset: clips end up in metres, Z up, on the ground."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import bvh_fixtures as fx  # noqa: E402

from ingress_addon.core.io.bvh import parse_bvh, read_bvh  # noqa: E402
from ingress_addon.core.io.naming import map_clip  # noqa: E402
from ingress_addon.core.io.units import (  # noqa: E402
    STATURE_RANGE,
    UNITS,
    Offset,
    UnitsError,
    axis_matrix,
    convert,
    detect_unit,
    detect_up,
    to_motion,
    unit_scale,
)

REPO = Path(__file__).resolve().parents[2]


def _clip(**kw):
    return parse_bvh(fx.person_bvh(**kw), "person.bvh")


@pytest.mark.parametrize("unit", ["mm", "cm", "m", "inch", "cmu"])
@pytest.mark.parametrize("up", ["Y", "Z"])
def test_unit_and_up_detection(unit, up):
    clip = _clip(unit=UNITS[unit], up=up)
    mapping = map_clip(clip)
    assert detect_up(clip, mapping) == up
    guess = detect_unit(clip, mapping)
    assert guess.unit == unit
    assert guess.stature == pytest.approx(fx.CROWN - fx.TOE_HEIGHT, abs=1e-4)
    assert guess.plausible


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_to_motion_metres_z_up_on_the_ground(up):
    clip = _clip(unit=0.01, up=up)
    m = to_motion(clip, map_clip(clip))
    conv = m.meta["conversion"]
    assert conv["unit"] == "cm" and conv["up"] == up and conv["unit_detected"] and conv["up_detected"]
    assert m.fps == 60.0 and m.frames == 40
    assert m.joint("head_top")[0] == pytest.approx([0.0, -1.0 + 0.02, fx.CROWN], abs=1e-6)
    assert m.joint("toe_l")[0] == pytest.approx([0.09, -1.0 + 0.13, fx.TOE_HEIGHT], abs=1e-6)
    # the fixture walks 1 m along +Y (its forward) in both axis conventions
    assert m.joint("pelvis")[-1] - m.joint("pelvis")[0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-6)
    assert conv["ground_shift"] == 0.0  # toes 2 cm up: the file's own floor is kept


def test_ground_alignment():
    lifted = _clip(lift=0.5)
    m = to_motion(lifted, map_clip(lifted))
    shift = m.meta["conversion"]["ground_shift"]
    assert -0.53 < shift < -0.49
    feet = [m.joints.index(j) for j in ("ankle_l", "toe_l", "ankle_r", "toe_r")]
    assert 0.0 <= np.percentile(m.positions[:30, feet, 2].min(axis=1), 5) < 0.02  # the toe tips touch z = 0
    # ground=True always aligns (same result as lifting and aligning); False never moves it
    flat = _clip()
    aligned = to_motion(flat, map_clip(flat), ground=True)
    assert aligned.positions == pytest.approx(m.positions, abs=1e-6)
    raw = to_motion(lifted, map_clip(lifted), ground=False)
    assert raw.joint("toe_l")[0, 2] == pytest.approx(0.52, abs=1e-6)
    with pytest.raises(UnitsError, match="ground"):
        to_motion(flat, map_clip(flat), ground="maybe")


def test_offset_is_a_rigid_placement():
    clip = _clip()
    mapping = map_clip(clip)
    base = to_motion(clip, mapping).positions
    moved = to_motion(clip, mapping, offset="0.5, 0.2, 0.1, 90").positions
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert moved == pytest.approx(base @ rz.T + np.array([0.5, 0.2, 0.1]), abs=1e-9)
    assert Offset.parse((1, 2, 3)) == Offset(1.0, 2.0, 3.0, 0.0)
    assert Offset.parse(None).is_zero
    with pytest.raises(UnitsError, match="3 or 4"):
        Offset.parse("1,2")
    with pytest.raises(UnitsError):
        Offset.parse("a,b,c")


@pytest.mark.parametrize("walk, turns", [((0.0, 1.0), 0), ((0.0, -1.0), 2), ((1.0, 0.0), 1), ((-1.0, 0.0), 3),
                                         ((0.5, 1.0), 0), ((0.02, 0.05), 0)])
def test_facing_auto_turns_by_quarter_turns(walk, turns):
    clip = _clip(walk=walk, start=(0.0, 0.0, 0.0))
    m = to_motion(clip, map_clip(clip))
    assert m.meta["conversion"]["facing_turns"] == turns
    d = m.joint("pelvis")[-1] - m.joint("pelvis")[0]
    if math.hypot(*walk) > 0.2:
        assert d[1] > 0 and abs(math.degrees(math.atan2(-d[0], d[1]))) <= 60.0
    keep = to_motion(clip, map_clip(clip), facing="keep")
    assert keep.meta["conversion"]["facing_turns"] == 0


def test_given_unit_wins_and_odd_heights_warn():
    clip = _clip(unit=0.01)
    conv, _ = convert(clip, map_clip(clip), unit="mm", up="Y")
    assert conv.unit == "mm" and not conv.unit_detected and not conv.up_detected
    assert conv.stature == pytest.approx(0.173, abs=1e-4)
    assert any("outside" in w for w in conv.warnings)


def test_unit_names_and_errors():
    assert unit_scale("centimetres") == ("cm", 0.01)
    assert unit_scale("in") == ("inch", 0.0254)
    assert unit_scale(0.001) == ("mm", 0.001)
    assert unit_scale("0.5")[1] == 0.5
    with pytest.raises(UnitsError, match="unknown unit 'furlong'"):
        unit_scale("furlong")
    with pytest.raises(UnitsError):
        unit_scale(-1.0)
    with pytest.raises(UnitsError, match="up axis"):
        axis_matrix("X")


def test_cmu_clip_metres_z_up(cmu_clip_path):
    clip = read_bvh(cmu_clip_path)
    mapping = map_clip(clip)
    m = to_motion(clip, mapping)
    conv = m.meta["conversion"]
    print("CMU:", {k: conv[k] for k in ("unit", "scale", "up", "stature", "ground_shift", "facing_turns")})
    assert conv["unit"] == "cmu" and conv["up"] == "Y"
    assert STATURE_RANGE[0] <= conv["stature"] <= STATURE_RANGE[1]
    assert m.fps == 120.0 and m.frames == 210
    # Z up: the head is above the pelvis and the feet below it in every running frame
    assert np.all(m.joint("head")[1:, 2] > m.joint("pelvis")[1:, 2])
    assert np.all(m.joint("ankle_l")[1:, 2] < m.joint("pelvis")[1:, 2])
    # on the ground: the toes touch down at about z = 0 while running
    assert abs(np.percentile(m.joint("toe_l")[1:, 2], 2)) < 0.03
    assert m.meta["conversion"]["warnings"] == []


def test_sample_clips_stand_outside_and_end_inside():
    clips = sorted((REPO / "sample_data" / "clips").glob("*.bvh"))
    if not clips:
        pytest.skip("no sample data")
    for path in clips[:: max(1, len(clips) // 8)]:
        clip = read_bvh(path)
        m = to_motion(clip, map_clip(clip))
        conv = m.meta["conversion"]
        side = json.loads(path.with_suffix(".json").read_text())
        assert conv["unit"] == "cm" and conv["up"] == "Y" and clip.fps == side["fps"] == 60
        assert conv["ground_shift"] == 0.0 and conv["facing_turns"] == 0  # already in the add-on frame
        if isinstance(side.get("subject"), dict) and "stature" in side["subject"]:
            assert conv["stature"] == pytest.approx(side["subject"]["stature"], abs=0.01)
        assert m.joint("pelvis")[0, 1] < 0.0 < m.joint("pelvis")[-1, 1]  # outside -> seated inside
        assert 0.7 * conv["stature"] < m.joint("head_top")[0, 2] < conv["stature"] + 0.01
