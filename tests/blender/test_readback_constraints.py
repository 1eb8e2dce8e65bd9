"""The add-on's motion read-back (library.pose_points / motion_positions, numpy FK of the F-curves)
against Blender's own evaluated pose (frame_set + pose bones) on a rig whose bones carry
constraints: a Copy Rotation and an IK constraint change the pose the F-curves alone describe, so a
read-back that ignored them would train the map on a motion the viewport does not show."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
import pytest

pytestmark = pytest.mark.usefixtures("addon")
CLIP = Path(__file__).resolve().parents[2] / "sample_data" / "clips" / "car2_wagon_A_head_first_M50_t0.bvh"


def _blender_points(ob, frames) -> dict[str, np.ndarray]:
    """Armature-space heads and tails as Blender evaluates them (constraints included)."""
    scene = bpy.context.scene
    out: dict[str, list] = {}
    for f in frames:
        scene.frame_set(int(f))
        for pb in ob.pose.bones:
            out.setdefault(pb.name, []).append(np.array(pb.head))
            out.setdefault(pb.name + " (end)", []).append(np.array(pb.tail))
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture
def motion():
    from ingress_addon.blender import active_motion, library_import

    if not CLIP.is_file():
        pytest.skip(f"sample clip missing: {CLIP}")
    action = library_import.import_motions(bpy.context.scene, [str(CLIP)])[0]
    ob = action.ingress.armature
    active_motion.set_active_motion(bpy.context.scene, action)
    return action, ob


def _frames(action) -> np.ndarray:
    ing = action.ingress
    return ing.frame_start + np.arange(0, ing.frames, 23, dtype=float)


def test_plain_rig_reads_back_as_blender_evaluates_it(motion):
    """The baseline: without constraints the numpy FK is Blender's pose to 1e-5 m."""
    from ingress_addon.blender import motion_read

    action, ob = motion
    frames = _frames(action)
    ours = motion_read.pose_points(ob, action, frames)
    theirs = _blender_points(ob, frames)
    worst = max(np.abs(ours[k] - theirs[k]).max() for k in theirs)
    assert worst < 1e-5, worst


@pytest.mark.parametrize("kind", ["COPY_ROTATION", "IK"])
def test_constrained_rig_reads_back_as_blender_evaluates_it(motion, kind):
    from ingress_addon.blender import motion_read

    action, ob = motion
    frames = _frames(action)
    plain = motion_read.pose_points(ob, action, frames)
    if kind == "COPY_ROTATION":
        # the left forearm copies the right forearm's rotation: the left hand moves elsewhere
        con = ob.pose.bones["LeftForeArm"].constraints.new("COPY_ROTATION")
        con.target, con.subtarget = ob, "RightForeArm"
        moved = "LeftHand"
    else:
        # the right leg reaches for an empty 30 cm in front of the hips, chain of two bones
        target = bpy.data.objects.new("ik_target", None)
        bpy.context.scene.collection.objects.link(target)
        from mathutils import Vector

        target.location = ob.matrix_world @ (ob.pose.bones["Hips"].head + Vector((0.0, -0.3, -0.4)))
        con = ob.pose.bones["RightLeg"].constraints.new("IK")
        con.target, con.chain_count = target, 2
        moved = "RightFoot"
    theirs = _blender_points(ob, frames)
    # the constraint really changes the pose (else the test would prove nothing)
    assert np.abs(theirs[moved] - plain[moved]).max() > 0.05
    # read back while the rig is hidden (as a library armature not on show is) and showing another
    # frame and no action: all three as they were afterwards
    scene = bpy.context.scene
    scene.frame_set(7)
    ob.hide_viewport = True
    ob.animation_data.action = None
    ours = motion_read.pose_points(ob, action, frames)
    assert (scene.frame_current, ob.hide_viewport, ob.animation_data.action) == (7, True, None)
    worst = max(np.abs(ours[k] - theirs[k]).max() for k in theirs)
    assert worst < 1e-5, f"{kind}: read-back {worst * 1000:.1f} mm from Blender's pose"
    ob.hide_viewport = False
    # and the motion the map trains on (mapped joints, add-on frame) follows the constrained pose
    m = motion_read.motion_positions(action)
    world = np.array(ob.matrix_world)
    idx = (frames - action.ingress.frame_start).astype(int)
    joint = m.joints.index("ankle_r" if kind == "IK" else "wrist_l")
    bone = "RightFoot" if kind == "IK" else "LeftHand"
    expected = theirs[bone] @ world[:3, :3].T + world[:3, 3]
    assert np.abs(m.positions[idx, joint] - expected).max() < 1e-4
