"""Joint angles against hand-made poses with known angles."""

from __future__ import annotations

import numpy as np
import pytest
from _poses import standing

from ingress_addon.core.body.angles import ANGLES, AngleError, angles_csv, joint_angles
from ingress_addon.core.body.skeleton import JOINTS


def rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def seated(trunk_deg: float = 0.0, neck_deg: float = 0.0) -> np.ndarray:
    """Facing +X: thighs horizontal forward, shanks vertical, feet flat; trunk and neck tilted forward."""
    p = {j: np.array(v, float) for j, v in zip(JOINTS, standing())}
    for s, y in (("l", 0.1), ("r", -0.1)):
        p[f"hip_{s}"] = np.array([0.0, y, 0.5])
        p[f"knee_{s}"] = np.array([0.45, y, 0.5])
        p[f"ankle_{s}"] = np.array([0.45, y, 0.08])
        p[f"toe_{s}"] = np.array([0.60, y, 0.08])
    p["pelvis"] = np.array([0.0, 0.0, 0.55])
    t = np.radians(trunk_deg)
    trunk_dir = np.array([np.sin(t), 0.0, np.cos(t)])
    p["spine"] = p["pelvis"] + 0.15 * trunk_dir
    p["chest"] = p["pelvis"] + 0.30 * trunk_dir
    p["neck"] = p["pelvis"] + 0.50 * trunk_dir
    n = np.radians(trunk_deg + neck_deg)
    p["head"] = p["neck"] + 0.1 * np.array([np.sin(n), 0.0, np.cos(n)])
    return np.array([p[j] for j in JOINTS])


def test_standing_upright():
    a = joint_angles(standing()[None])
    assert set(a) == set(ANGLES)
    for name in ("trunk_flexion", "neck_flexion", "hip_flexion_l", "hip_flexion_r", "knee_flexion_l"):
        assert a[name][0] == pytest.approx(0.0, abs=1e-9), name
    # foot 0.15 forward and 0.08 down from the ankle: 90 + atan(0.08 / 0.15) from the shank
    assert a["ankle_dorsiflexion_l"][0] == pytest.approx(-np.degrees(np.arctan2(0.08, 0.15)), abs=1e-9)


@pytest.mark.parametrize("trunk,neck", [(0.0, 0.0), (30.0, 20.0), (-15.0, 40.0), (45.0, -10.0)])
def test_seated_with_trunk_and_neck_tilts(trunk, neck):
    a = joint_angles(seated(trunk, neck)[None])
    assert a["trunk_flexion"][0] == pytest.approx(trunk, abs=1e-9)
    assert a["neck_flexion"][0] == pytest.approx(neck, abs=1e-9)
    # thigh horizontal forward; the trunk line down is tilted by `trunk` from straight down
    assert a["hip_flexion_l"][0] == pytest.approx(90.0 + trunk, abs=1e-9)
    assert a["knee_flexion_r"][0] == pytest.approx(90.0, abs=1e-9)
    assert a["ankle_dorsiflexion_r"][0] == pytest.approx(0.0, abs=1e-9)


def test_independent_of_heading_and_position():
    pose = seated(25.0, 15.0)
    ref = joint_angles(pose[None])
    turned = pose @ rot_z(137.0).T + np.array([1.0, -2.0, 0.3])
    got = joint_angles(turned[None])
    for name in ANGLES:
        assert got[name][0] == pytest.approx(ref[name][0], abs=1e-9), name


def test_subset_of_joints_and_csv():
    keep = tuple(j for j in JOINTS if not j.startswith(("shoulder", "elbow", "wrist")))
    poses = np.stack([seated(10.0), seated(20.0)])[:, [JOINTS.index(j) for j in keep]]
    a = joint_angles(poses, joints=keep)
    np.testing.assert_allclose(a["trunk_flexion"], [10.0, 20.0], atol=1e-9)
    text = angles_csv(a, fps=100.0, frame_start=1)
    head, *rows = text.strip().splitlines()
    assert head.split(",")[:4] == ["frame", "time_s", "normalised_time", "trunk_flexion_deg"]
    assert rows[1].split(",")[:4] == ["2", "0.0100", "1.0000", "20.00"]


def test_missing_joint_is_named():
    keep = tuple(j for j in JOINTS if j != "knee_l")
    with pytest.raises(AngleError, match="knee_l"):
        joint_angles(np.zeros((2, len(keep), 3)), joints=keep)
