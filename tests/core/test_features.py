"""Pose and motion features on hand-made poses whose values are known exactly."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _poses import standing

from ingress_addon.core.body.skeleton import EVENTS, JOINTS, Motion
from ingress_addon.core.car.layout import Layout
from ingress_addon.core.feature import features as feat


def named(p: np.ndarray) -> dict[str, float]:
    return dict(zip(feat.POSE_FEATURE_NAMES, p))


def test_dimensions():
    assert feat.POSE_DIM == 18 and feat.MOTION_DIM == 144 and len(feat.FEATURE_NAMES) == 144


def test_upright_straight_legs_together():
    f = named(feat.pose_features(standing()))
    assert (f["trunk_inc_x"], f["trunk_inc_y"], f["trunk_inc_z"]) == pytest.approx((0, 0, 1), abs=1e-12)
    # facing +X: left (+Y) cross up (+Z) = +X
    assert (f["trunk_head_x"], f["trunk_head_y"], f["trunk_head_z"]) == pytest.approx((1, 0, 0), abs=1e-12)
    for name in ("waist_ext", "neck_ext", "knee_ext_l", "knee_ext_r"):
        assert f[name] == pytest.approx(math.pi, abs=1e-9), name
    assert f["abd_l"] == pytest.approx(0.0, abs=1e-12) and f["abd_r"] == pytest.approx(0.0, abs=1e-12)
    v = np.array([0.15, 0.1, -0.95])
    assert (f["toe_l_x"], f["toe_l_y"], f["toe_l_z"]) == pytest.approx(tuple(v / np.linalg.norm(v)))


def test_knee_bent_ninety_degrees():
    p = standing()
    i_knee, i_ankle = JOINTS.index("knee_l"), JOINTS.index("ankle_l")
    p[i_ankle] = p[i_knee] + (-0.44, 0.0, 0.0)  # shank horizontal, backwards
    f = named(feat.pose_features(p))
    assert f["knee_ext_l"] == pytest.approx(math.pi / 2, abs=1e-9)
    assert f["knee_ext_r"] == pytest.approx(math.pi, abs=1e-9)


def test_leg_abduction_thirty_degrees_each_side():
    p = standing()
    for side, sign in (("l", 1.0), ("r", -1.0)):
        hip = p[JOINTS.index(f"hip_{side}")]
        length = 0.43
        p[JOINTS.index(f"knee_{side}")] = hip + length * np.array([0, sign * 0.5, -math.sqrt(3) / 2])
    f = named(feat.pose_features(p))
    assert f["abd_l"] == pytest.approx(math.radians(30), abs=1e-9)
    assert f["abd_r"] == pytest.approx(math.radians(30), abs=1e-9)


def test_neck_flexed_forty_five_degrees_and_trunk_inclined():
    p = standing()
    neck = p[JOINTS.index("neck")]
    p[JOINTS.index("head")] = neck + 0.1 * np.array([math.sqrt(0.5), 0, math.sqrt(0.5)])
    f = named(feat.pose_features(p))
    assert f["neck_ext"] == pytest.approx(math.pi - math.pi / 4, abs=1e-9)
    # lean the trunk 30 degrees forward about the hip centre
    q = standing()
    c = 0.5 * (q[JOINTS.index("hip_l")] + q[JOINTS.index("hip_r")])
    a = math.radians(30)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    for name in ("spine", "chest", "neck", "head"):
        q[JOINTS.index(name)] = c + rot @ (q[JOINTS.index(name)] - c)
    g = named(feat.pose_features(q))
    assert (g["trunk_inc_x"], g["trunk_inc_z"]) == pytest.approx((math.sin(a), math.cos(a)), abs=1e-9)


def _motion(frames: int = 30) -> Motion:
    base = standing()
    rng = np.random.default_rng(3)
    drift = np.cumsum(rng.normal(scale=0.01, size=(frames, len(JOINTS), 3)), axis=0)
    return Motion(positions=base[None] + drift, fps=60.0, name="hand-made")


EV = {e: 3 * i + 1 for i, e in enumerate(EVENTS)}


def test_motion_feature_is_event_poses_in_order():
    m = _motion()
    u = feat.motion_feature(m, EV)
    assert u.shape == (144,)
    rows = feat.split_motion_feature(u)
    car = feat.car_frame(None)  # no layout in the motion's meta: the default layout (door on the left)
    for k, e in enumerate(EVENTS):
        np.testing.assert_allclose(rows[k], feat.pose_features(m.positions[EV[e]], car=car), atol=1e-12)


def test_translation_invariance():
    m = _motion()
    moved = Motion(positions=m.positions + np.array([3.0, -1.5, 0.7]), fps=60.0)
    np.testing.assert_allclose(feat.motion_feature(m, EV), feat.motion_feature(moved, EV), atol=1e-12)


def test_fractional_event_interpolates():
    m = _motion()
    half = feat.motion_feature(m, {**EV, "foot1_off": 1.5})
    pose = 0.5 * (m.positions[1] + m.positions[2])
    np.testing.assert_allclose(half[:18], feat.pose_features(pose, car=feat.car_frame("left")), atol=1e-12)


def test_missing_event_and_bad_frames_are_named():
    m = _motion()
    with pytest.raises(feat.FeatureError, match="missing event.*hip2_cross"):
        feat.motion_feature(m, {**EV, "hip2_cross": None})
    with pytest.raises(feat.FeatureError, match="outside"):
        feat.motion_feature(m, {**EV, "foot2_land": 99})
    bad = m.positions.copy()
    bad[4, 0, 0] = np.nan
    with pytest.raises(feat.FeatureError, match="NaN"):
        feat.motion_feature(Motion(positions=bad, fps=60.0, name="nan"), EV)


def test_degenerate_pose_is_refused():
    p = standing()
    p[JOINTS.index("hip_r")] = p[JOINTS.index("hip_l")]
    with pytest.raises(feat.FeatureError, match="hip axis"):
        feat.pose_features(p)


# The car's frame ------------------------------------------------------------------------------------

def _mirrored(m: Motion) -> Motion:
    """The mirror image x -> -x of a motion, its left and right joints swapped (the same person,
    mirrored, really uses the other leg first)."""
    other = {"_l": "_r", "_r": "_l"}
    swap = {j: j[:-2] + other[j[-2:]] if j[-2:] in other else j for j in m.joints}
    order = [m.joints.index(swap[j]) for j in m.joints]
    pos = m.positions[:, order] * np.array([-1.0, 1.0, 1.0])
    return Motion(positions=pos, fps=m.fps, joints=m.joints, name=m.name + " mirrored")


def test_car_frame_known_answers():
    left, right = feat.car_frame("left"), feat.car_frame("right")
    # standing facing +X (world): through a left-hand door (car forward -X) that is facing rearward
    f = named(feat.pose_features(standing(), car=left))
    assert (f["trunk_head_x"], f["trunk_head_y"], f["trunk_head_z"]) == pytest.approx((-1, 0, 0), abs=1e-12)
    g = named(feat.pose_features(standing(), car=right))  # forward +X: facing forward; legs swapped
    assert (g["trunk_head_x"], g["trunk_head_y"], g["trunk_head_z"]) == pytest.approx((1, 0, 0), abs=1e-12)
    assert (g["toe_l_y"], g["toe_r_y"]) == pytest.approx((f["toe_r_y"], f["toe_l_y"]), abs=1e-12)
    assert feat.car_frame(Layout(door_side="right")).mirrored and not feat.car_frame(None).mirrored
    assert feat.car_frame(Layout(door_side="right").to_dict()).mirrored
    with pytest.raises(feat.FeatureError, match="door side"):
        feat.car_frame("top")


def test_mirrored_motion_through_mirrored_layout_has_the_same_feature():
    """A real sample clip (left-hand door) and its mirror image through the right-hand door."""
    from ingress_addon.core.feature.events import detect_events
    from ingress_addon.core.io.capture import load_capture

    clips = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
    cap = load_capture(clips / "car2_wagon_B_hips_first_M50_t0.bvh")
    assert cap.layout.door_side == "left"
    events = dict(cap.events.frames)
    u = feat.motion_feature(cap.motion, events, cap.layout)
    mirror = _mirrored(cap.motion)
    right = replace(cap.layout, door_side="right")
    # the events are found on the mirror image through the mirrored door as on the original
    mirrored_events = detect_events(mirror, right)
    assert not mirrored_events.problems and dict(mirrored_events.frames) == events
    u_mirror = feat.motion_feature(mirror, events, right)
    np.testing.assert_allclose(u_mirror, u, atol=1e-9)
    # the layout in the motion's meta is what motion_feature uses when none is passed
    np.testing.assert_allclose(feat.motion_feature(cap.motion, events), u, atol=1e-12)
    # what the world frame did: the mirror lands elsewhere (trunk headings' forward part flips sign)
    world = feat.motion_feature(cap.motion, events, feat.WORLD)
    world_mirror = feat.motion_feature(mirror, events, feat.WORLD)
    assert np.abs(world - world_mirror).max() > 0.1
    # the mirrored motion through the unmirrored layout is another strategy, not the same feature
    assert np.abs(feat.motion_feature(mirror, events, cap.layout) - u).max() > 0.1
