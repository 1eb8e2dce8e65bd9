"""BVH reader: parsing, forward kinematics, frame rate, and one clear error per broken-file case."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import bvh_fixtures as fx  # noqa: E402

from ingress_addon.core.io.bvh import BvhError, parse_bvh, read_bvh  # noqa: E402


@pytest.fixture(scope="module")
def cmu_path(cmu_clip_path) -> Path:
    return cmu_clip_path


def test_cmu_clip_parses(cmu_path):
    clip = read_bvh(cmu_path)
    assert len(clip.joints) == 31
    assert clip.frames == 210
    assert clip.motion.shape == (210, 96)
    assert clip.frame_time == pytest.approx(0.0083333)
    assert clip.fps == 120.0  # "Frame Time: .0083333" is 1/120 rounded
    assert clip.raw_fps == pytest.approx(120.0005, abs=1e-3)
    assert clip.names[:3] == ("Hips", "LHipJoint", "LeftUpLeg")
    assert clip.joints[0].parent == -1 and clip.joints[2].parent == 1
    assert clip.joints[0].rotation_order == "ZYX"
    head = clip.names.index("Head")
    assert clip.joints[head].end_site == pytest.approx((0.00392, 1.85062, -0.14494))
    pos = clip.world_positions(end_sites=True)
    assert pos.shape == (210, 31 + len(clip.end_site_joints), 3)
    assert clip.point_names()[31 + clip.end_site_joints.index(head)] == "Head (end)"
    # frame 0: root at its position channels
    assert pos[0, 0] == pytest.approx(clip.motion[0, :3])


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _two_joint(order: str, angles: tuple[float, float, float], root_pos=(1.0, 2.0, 3.0)) -> str:
    chans = " ".join(f"{a}rotation" for a in order)
    return f"""HIERARCHY
ROOT A
{{
  OFFSET 5 5 5
  CHANNELS 6 Xposition Yposition Zposition {chans}
  JOINT B
  {{
    OFFSET 0 2 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {{
      OFFSET 1 0 0
    }}
  }}
}}
MOTION
Frames: 1
Frame Time: 0.0333333
{root_pos[0]} {root_pos[1]} {root_pos[2]} {angles[0]} {angles[1]} {angles[2]} 90 0 0
"""


@pytest.mark.parametrize("order", ["ZXY", "ZYX", "XYZ", "YXZ"])
def test_rotation_order_and_position_channels(order):
    angles = (30.0, -50.0, 70.0)
    clip = parse_bvh(_two_joint(order, angles), "two.bvh")
    r = np.eye(3)
    for axis, a in zip(order, angles):
        r = r @ _rot(axis, a)  # channels apply in the listed order: R = R1 @ R2 @ R3
    root = np.array([1.0, 2.0, 3.0])  # position channels replace the root's OFFSET (as Blender does)
    b = root + r @ np.array([0.0, 2.0, 0.0])
    end = b + r @ _rot("Z", 90.0) @ np.array([1.0, 0.0, 0.0])
    pos = clip.world_positions(end_sites=True)
    assert pos[0, 0] == pytest.approx(root)
    assert pos[0, 1] == pytest.approx(b)
    assert pos[0, 2] == pytest.approx(end)
    assert clip.fps == 30.0
    assert clip.rest_positions()[1] == pytest.approx([5.0, 7.0, 5.0])


def test_fk_matches_a_per_frame_loop(cmu_path):
    """Its speed is benchmarks/bench_fk.py's (results/fk.md), not a test's."""
    clip = read_bvh(cmu_path)
    fast = clip.world_positions()
    offsets = clip.offsets
    for f in (0, 57, 209):
        rot = {}
        pos = {}
        for i, joint in enumerate(clip.joints):
            values = dict(zip((c.lower() for c in joint.channels),
                              clip.motion[f, joint.channel_start:joint.channel_start + len(joint.channels)]))
            r = np.eye(3)
            for c in joint.channels:
                if c.lower().endswith("rotation"):
                    r = r @ _rot(c[0].upper(), values[c.lower()])
            if joint.parent < 0:
                pos[i] = np.array([values.get("xposition", 0), values.get("yposition", 0),
                                   values.get("zposition", 0)])
                rot[i] = r
            else:
                pos[i] = pos[joint.parent] + rot[joint.parent] @ offsets[i]
                rot[i] = rot[joint.parent] @ r
        assert np.abs(np.array([pos[i] for i in range(len(clip.joints))]) - fast[f]).max() < 1e-9


def test_fixture_round_trip(tmp_path):
    path = fx.write(tmp_path / "person.bvh", fx.person_bvh(frames=12, fps=120, unit=0.01))
    clip = read_bvh(path)
    assert clip.frames == 12 and clip.fps == 120.0
    assert clip.file_name == "person.bvh" and clip.name == "person"
    rest = clip.rest_positions(end_sites=True)
    crown = rest[clip.index("Head (end)")]
    assert crown[1] == pytest.approx((fx.CROWN - 0.95) * 100)  # rest pose: root at the origin


def test_names_with_spaces_are_joined_like_blender(tmp_path):
    text = fx.person_bvh().replace("JOINT LeftArm", "JOINT Left Arm")
    clip = parse_bvh(text, "spaces.bvh")
    assert "Left_Arm" in clip.names


def test_crlf_and_blank_lines(tmp_path):
    text = fx.person_bvh(frames=5).replace("\n", "\r\n\r\n")
    clip = parse_bvh(text, "crlf.bvh")
    assert clip.frames == 5


# Broken files: every case gives "<file name>: <problem>" -------------------------------------------

BVH_CASES = [c for c in fx.BAD_FILES if c != "missing_joint"]  # a missing joint is a mapping error


@pytest.mark.parametrize("case", BVH_CASES)
def test_bad_files_name_the_file_and_the_problem(tmp_path, case):
    path, phrase = fx.write_bad(tmp_path, case)
    with pytest.raises(BvhError) as info:
        read_bvh(path)
    message = str(info.value)
    print(message)
    assert message.startswith(f"{path.name}: ")
    assert phrase in message
    assert "\n" not in message
    assert info.value.path == str(path)


def test_every_cut_of_a_file_is_reported_as_truncated(tmp_path):
    lines = fx.person_bvh(frames=4).splitlines()
    path = tmp_path / "cut.bvh"
    for k in range(1, len(lines)):
        path.write_text("\n".join(lines[:k]) + "\n")
        with pytest.raises(BvhError) as info:
            read_bvh(path)
        assert "truncated" in str(info.value) or "no frames" in str(info.value), (k, str(info.value))


@pytest.mark.parametrize("text, phrase", [
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 2 Xrotation Yrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0.01\n0 0\n", "2 rotation channels"),
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Wobble\n}\n", "unknown channel"),
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0\n CHANNELS 0\n}\n", "OFFSET needs 3 numbers"),
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n"
     "0\n", "1 rotation channels"),
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 2\n"
     "Frame Time: 0.01\n0 0 0\n0 0 0\n0 0 0\n", "header says 2 frames but the file has 3"),
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0.01\n0 inf 0\n", "infinite"),
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0.00001\n0 0 0\n", "too short"),
    ("HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n}\n}\nMOTION\n",
     "unbalanced"),
])
def test_more_broken_headers(text, phrase):
    with pytest.raises(BvhError) as info:
        parse_bvh(text, "odd.bvh")
    assert str(info.value).startswith("odd.bvh: ")
    assert phrase in str(info.value)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(BvhError, match=r"^nowhere\.bvh: file not found"):
        read_bvh(tmp_path / "nowhere.bvh")
    with pytest.raises(BvhError, match="folder"):
        read_bvh(tmp_path)
