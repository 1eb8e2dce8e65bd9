"""Skeleton mapping: built-in schemes, hierarchy-aware choices, overrides and clear errors."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import bvh_fixtures as fx  # noqa: E402

from ingress_addon.core.body.skeleton import CMU_NAMES, JOINTS, REQUIRED_JOINTS  # noqa: E402
from ingress_addon.core.io.bvh import parse_bvh, read_bvh  # noqa: E402
from ingress_addon.core.io.naming import (  # noqa: E402
    Mapping,
    MappingError,
    MissingJointsError,
    map_clip,
    map_skeleton,
    parse_overrides,
    split_name,
)

REPO = Path(__file__).resolve().parents[2]


def test_cmu_clip_mapping(cmu_clip_path):
    clip = read_bvh(cmu_clip_path)
    m = map_clip(clip)
    assert m.scheme == "cmu"
    # LowerBack sits on the Hips and Neck on Spine1 (zero offsets): the next joint up is taken
    assert m.joints["spine"] == "Spine" and m.joints["chest"] == "Spine1" and m.joints["neck"] == "Neck1"
    assert m.joints["pelvis"] == "Hips" and m.joints["head"] == "Head"
    assert m.joints["head_top"] == "Head (end)"
    for side, s in (("l", "Left"), ("r", "Right")):
        assert m.joints[f"hip_{side}"] == f"{s}UpLeg"  # not LHipJoint (zero offset from the hips)
        assert m.joints[f"knee_{side}"] == f"{s}Leg"
        assert m.joints[f"ankle_{side}"] == f"{s}Foot"
        assert m.joints[f"toe_{side}"] == f"{s}ToeBase"
        assert m.joints[f"shoulder_{side}"] == f"{s}Arm"  # not the clavicle (LeftShoulder)
        assert m.joints[f"elbow_{side}"] == f"{s}ForeArm"
        assert m.joints[f"wrist_{side}"] == f"{s}Hand"
    assert m.missing_optional == ()


def test_sample_data_mapping_is_the_generators():
    clips = sorted((REPO / "sample_data" / "clips").glob("*.bvh"))
    if not clips:
        pytest.skip("no sample data")
    for path in clips[:: max(1, len(clips) // 6)]:
        m = map_clip(read_bvh(path))
        expected = dict(CMU_NAMES, head_top="Head (end)")
        assert m.joints == {j: expected[j] for j in JOINTS}, path.name


MIXAMO = [
    "mixamorig:Hips",
    "mixamorig:Spine",
    "mixamorig:Spine1",
    "mixamorig:Spine2",
    "mixamorig:Neck",
    "mixamorig:Head",
    "mixamorig:HeadTop_End",
    "mixamorig:LeftShoulder",
    "mixamorig:LeftArm",
    "mixamorig:LeftForeArm",
    "mixamorig:LeftHand",
    "mixamorig:RightShoulder",
    "mixamorig:RightArm",
    "mixamorig:RightForeArm",
    "mixamorig:RightHand",
    "mixamorig:LeftUpLeg",
    "mixamorig:LeftLeg",
    "mixamorig:LeftFoot",
    "mixamorig:LeftToeBase",
    "mixamorig:LeftToe_End",
    "mixamorig:RightUpLeg",
    "mixamorig:RightLeg",
    "mixamorig:RightFoot",
    "mixamorig:RightToeBase",
    "mixamorig:RightToe_End",
]


def test_mixamo_names():
    m = map_skeleton(MIXAMO, source="mixamo.bvh")
    assert m.scheme == "mixamo"
    assert m.joints["chest"] == "mixamorig:Spine2" and m.joints["spine"] == "mixamorig:Spine"
    assert m.joints["head_top"] == "mixamorig:HeadTop_End"
    assert m.joints["toe_l"] == "mixamorig:LeftToeBase" and m.joints["knee_r"] == "mixamorig:RightLeg"
    assert m.joints["shoulder_l"] == "mixamorig:LeftArm"


L_PREFIXED = ("Hips", "Spine", "Chest", "Neck", "Head", "L_Thigh", "L_Knee", "L_Ankle", "L_Toe",
              "R_Thigh", "R_Knee", "R_Ankle", "R_Toe")
"""A generic L_/R_ skeleton with only the required joints."""


@pytest.mark.parametrize(
    "names, expect",
    [
        (
            L_PREFIXED,
            {"hip_l": "L_Thigh", "ankle_r": "R_Ankle", "chest": "Chest"},
        ),
        (
            [
                "pelvis",
                "spine_01",
                "spine_02",
                "spine_03",
                "neck_01",
                "head",
                "thigh_l",
                "calf_l",
                "foot_l",
                "ball_l",
                "thigh_r",
                "calf_r",
                "foot_r",
                "ball_r",
                "clavicle_l",
                "upperarm_l",
                "lowerarm_l",
                "hand_l",
            ],
            {"spine": "spine_01", "chest": "spine_03", "toe_l": "ball_l", "shoulder_l": "upperarm_l"},
        ),
        (
            [
                "hips",
                "spine",
                "chest",
                "neck",
                "head",
                "thigh.L",
                "shin.L",
                "foot.L",
                "toe.L",
                "thigh.R",
                "shin.R",
                "foot.R",
                "toe.R",
            ],
            {"knee_l": "shin.L", "toe_r": "toe.R"},
        ),
        (
            [
                "SpineBase",
                "SpineMid",
                "SpineShoulder",
                "Neck",
                "Head",
                "HipLeft",
                "KneeLeft",
                "AnkleLeft",
                "FootLeft",
                "HipRight",
                "KneeRight",
                "AnkleRight",
                "FootRight",
            ],
            {"pelvis": "SpineBase", "chest": "SpineShoulder", "ankle_l": "AnkleLeft", "toe_l": "FootLeft"},
        ),
        (
            [
                "Bip01 Pelvis",
                "Bip01 Spine",
                "Bip01 Spine2",
                "Bip01 Neck",
                "Bip01 Head",
                "Bip01 L Thigh",
                "Bip01 L Calf",
                "Bip01 L Foot",
                "Bip01 L Toe0",
                "Bip01 R Thigh",
                "Bip01 R Calf",
                "Bip01 R Foot",
                "Bip01 R Toe0",
            ],
            {"pelvis": "Bip01 Pelvis", "knee_r": "Bip01 R Calf", "toe_l": "Bip01 L Toe0"},
        ),
        (
            [
                "Hips",
                "Spine",
                "Chest",
                "Neck",
                "Head",
                "LeftHip",
                "LeftKnee",
                "LeftAnkle",
                "LeftToe",
                "RightHip",
                "RightKnee",
                "RightAnkle",
                "RightToe",
            ],
            {"hip_l": "LeftHip", "ankle_r": "RightAnkle"},
        ),
    ],
)
def test_generic_schemes(names, expect):
    m = map_skeleton(names, source="generic.bvh")
    for canonical, name in expect.items():
        assert m.joints[canonical] == name
    assert set(REQUIRED_JOINTS) <= set(m.joints)


@pytest.mark.parametrize("scheme", sorted(fx.SCHEMES))
def test_fixture_schemes_with_hierarchy(scheme):
    clip = parse_bvh(fx.person_bvh(scheme=scheme), f"{scheme}.bvh")
    m = map_clip(clip)
    assert set(m.joints) == set(JOINTS)
    assert m.joints["head_top"].endswith(" (end)")


@pytest.mark.parametrize(
    "name, expect",
    [
        ("LHipJoint", ("l", "hipjoint", False)),
        ("LowerBack", (None, "lowerback", False)),
        ("mixamorig:LeftUpLeg", ("l", "upleg", False)),
        ("thigh_l", ("l", "thigh", False)),
        ("Thigh.R", ("r", "thigh", False)),
        ("R_Knee", ("r", "knee", False)),
        ("Bip01 L Thigh", ("l", "thigh", False)),
        ("KneeRight", ("r", "knee", False)),
        ("lShin", ("l", "shin", False)),
        ("Head (end)", (None, "head", True)),
        ("spine_03", (None, "spine3", False)),
        ("LEFTARM", ("l", "arm", False)),
    ],
)
def test_split_name(name, expect):
    assert split_name(name) == expect


def test_missing_joints_error_names_file_and_joints():
    names = [
        "Hips",
        "Spine",
        "Chest",
        "Neck",
        "Head",
        "LeftUpLeg",
        "LeftFoot",
        "LeftToeBase",
        "RightUpLeg",
        "RightFoot",
        "RightToeBase",
    ]
    with pytest.raises(MissingJointsError) as info:
        map_skeleton(names, source="capture_07.bvh")
    assert info.value.missing == ("knee_l", "knee_r")
    text = str(info.value)
    assert text.startswith("capture_07.bvh: no joint found for knee_l, knee_r")
    assert "LeftUpLeg" in text  # lists what the file has


def test_overrides_fix_unknown_names():
    names = [
        "Hips",
        "Spine",
        "Chest",
        "Neck",
        "Head",
        "LeftUpLeg",
        "LeftKneeJnt_x",
        "LeftFoot",
        "LeftToeBase",
        "RightUpLeg",
        "RightKneeJnt_x",
        "RightFoot",
        "RightToeBase",
    ]
    with pytest.raises(MissingJointsError):
        map_skeleton(names)
    m = map_skeleton(names, {"knee_l": "LeftKneeJnt_x", "knee_r": "RightKneeJnt_x"})
    assert m.joints["knee_l"] == "LeftKneeJnt_x"
    assert m.overridden == ("knee_l", "knee_r")
    assert m.scheme.endswith("+overrides")
    m2 = map_skeleton(names, "knee_l=LeftKneeJnt_x, knee_r=RightKneeJnt_x")
    assert m2.joints == m.joints
    assert Mapping.from_dict(m.to_dict()) == m


def test_override_errors():
    names = list(fx.SCHEMES)  # any names
    with pytest.raises(MappingError, match="unknown canonical joint"):
        map_skeleton(["Hips"], {"elbow_x": "Hips"}, source="a.bvh")
    with pytest.raises(MappingError, match="has no joint 'Nope'"):
        map_skeleton(["Hips"], {"pelvis": "Nope"}, source="a.bvh")
    with pytest.raises(MappingError, match="not 'canonical=file_joint'"):
        parse_overrides("pelvis")
    with pytest.raises(MappingError, match="mapped to both"):
        map_skeleton(MIXAMO, {"spine": "mixamorig:Spine2", "chest": "mixamorig:Spine2"})
    # an override takes a joint away from the automatic choice of another canonical joint
    m = map_skeleton(MIXAMO, {"spine": "mixamorig:Spine2"})
    assert m.joints["spine"] == "mixamorig:Spine2" and m.joints["chest"] != "mixamorig:Spine2"
    assert names
    assert parse_overrides('{"pelvis": "Root"}') == {"pelvis": "Root"}


def test_optional_joints_may_be_unmapped():
    names = list(L_PREFIXED)
    m = map_skeleton(names)
    assert "shoulder_l" in m.missing_optional and "head_top" in m.missing_optional
    m2 = map_skeleton(MIXAMO, {"head_top": ""})
    assert "head_top" not in m2.joints
