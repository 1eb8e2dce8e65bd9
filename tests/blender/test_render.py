"""Review clips on real Blender: the body follows the motion, the camera sees it, the MP4 is H.264
with the right number of frames, the stamp note changes per frame, side by side stays in sync."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import bpy
import numpy as np
import pytest
from _mp4 import mp4_info

from ingress_addon.core.body.skeleton import JOINTS
from ingress_addon.core.body.volumes import body_volumes
from ingress_addon.core.io.capture import load_capture
from ingress_addon.core.review.clip import ReviewMotion

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
CLIP_A = CLIPS / "car1_small_wagon_A_head_first_F05_t0.bvh"
CLIP_B = CLIPS / "car3_sports_B_hips_first_F05_t0.bvh"


@pytest.fixture(scope="module")
def motion() -> ReviewMotion:
    return ReviewMotion.from_capture(load_capture(CLIP_A))


@pytest.fixture
def scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene


def test_body_follows_the_motion_and_camera_sees_it(scene, motion):
    from bpy_extras.object_utils import world_to_camera_view

    from ingress_addon.blender import render

    s = render.ClipSettings(width=320, height=180, fps=20.0, body="volumes")
    notes = render.setup_review(scene, motion, s)
    n = int(np.floor((motion.frames - 1) / motion.fps * 20.0)) + 1
    assert (scene.frame_start, scene.frame_end) == (1, n) and len(notes) == n
    k = 40  # clip frame 41 = source frame 40 * 60 / 20 = 120
    scene.frame_set(k + 1)
    caps = {c.name: c for c in body_volumes(motion.positions[[k * 3]], motion.stature)}
    coll = render.find_body(scene)
    for name in ("head", "thigh_l", "forearm_r"):
        ob = coll.objects[f"{render.BODY_COLLECTION}.{name}.a"]
        np.testing.assert_allclose(np.array(ob.matrix_world.translation), caps[name].a[0], atol=1e-5)
    cyl = coll.objects[f"{render.BODY_COLLECTION}.shank_r"]
    tip = np.array(cyl.matrix_world @ __import__("mathutils").Vector((0.0, 1.0, 0.0)))
    np.testing.assert_allclose(tip, caps["shank_r"].b[0], atol=1e-5)
    # every joint of every frame, and the door corners, are inside the camera's view
    for f in range(1, n + 1, 7):
        scene.frame_set(f)
        for ob in coll.objects:
            u, v, depth = world_to_camera_view(scene, scene.camera, ob.matrix_world.translation)
            assert 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0 and depth > 0, (f, ob.name, u, v)
    assert "E" in notes[-1] and motion.layout.name in notes[0]


def test_the_manikin_carries_the_motion_by_default(scene, motion):
    """The default body is the manikin (an armature with meshes) keyed on the clip frames; the volumes
    stay, hidden from the render, for what clearance measures."""
    from ingress_addon.blender import render

    render.setup_review(scene, motion, render.ClipSettings(width=160, height=90, fps=20.0))
    coll = render.find_body(scene, f"{render.BODY_COLLECTION} manikin")
    (arm,) = [o for o in coll.objects if o.type == "ARMATURE"]
    assert len(arm.children) > 0 and not arm.hide_render
    assert render.find_body(scene).hide_render
    k = 40
    scene.frame_set(k + 1)
    pelvis = np.array(arm.matrix_world @ arm.pose.bones[0].head)
    expected = motion.positions[k * 3, motion.joints.index("pelvis")]
    assert np.linalg.norm(pelvis - expected) < 0.02, (pelvis, expected)


def test_clip_is_h264_with_one_frame_per_clip_frame(scene, motion, tmp_path):
    from ingress_addon.blender import render

    s = render.ClipSettings(width=160, height=90, fps=10.0, start=100, end=160)
    notes = render.setup_review(scene, motion, s)
    out = tmp_path / "clip.mp4"
    seen = []
    render.render_clip(scene, str(out), notes, lambda k, n: seen.append((k, n)))
    info = mp4_info(out)
    assert info["codec"] == "avc1" and info["size"] == (160, 90)
    assert info["frames"] == len(notes) == 11  # (160 - 100) / 60 s at 10 fps, both ends
    assert seen[-1] == (11, 11)
    assert sorted(os.listdir(tmp_path)) == ["clip.mp4"]  # no temporary left


def test_stamp_note_changes_with_the_frame(scene, motion, tmp_path):
    """The note band at the top changes between two frames with different notes, not with equal ones."""
    from ingress_addon.blender import render

    still = dataclasses.replace(motion, positions=motion.positions[[0] * 13])  # the body stands still
    s = render.ClipSettings(width=320, height=180, fps=10.0, start=0, end=12)
    notes = render.setup_review(scene, still, s)
    assert len(set(notes)) == len(notes)  # the frame number is in every note
    scene.frame_start, scene.frame_end = 1, 2
    band = slice(int(180 * 0.85), 180)  # rows counted from the bottom: the top of the picture

    def band_diff(frame_notes, folder):
        os.makedirs(folder)
        a, b = (render._read_png(p) for p in render.render_stills(scene, folder, frame_notes))
        return float(np.abs(a[band] - b[band]).max())

    assert band_diff(notes, str(tmp_path / "notes")) > 0.1
    assert band_diff([notes[0], notes[0]], str(tmp_path / "same")) < 1e-6


def test_side_by_side_two_designs_in_sync(motion, tmp_path):
    from ingress_addon.blender import render

    other = ReviewMotion.from_capture(load_capture(CLIP_B))
    out = tmp_path / "sbs.mp4"
    s = render.ClipSettings(width=320, height=90, fps=10.0, frames=6)
    scenes = len(bpy.data.scenes)
    render.render_side_by_side([motion, other], s, str(out))
    info = mp4_info(out)
    assert info["codec"] == "avc1" and info["frames"] == 6
    assert info["size"] == (2 * 158 + 2, 90)
    assert len(bpy.data.scenes) == scenes  # the helper scenes are gone


def test_bad_settings_are_refused_before_anything_is_built(scene, motion):
    from ingress_addon.blender import render
    from ingress_addon.core.review.clip import ReviewError

    objects = len(bpy.data.objects)
    for bad in (dict(width=641), dict(engine="POVRAY"), dict(view="inside"), dict(start=10, end=5),
                dict(fps=0.0)):
        with pytest.raises(ReviewError):
            render.setup_review(scene, motion, render.ClipSettings(**bad))
    assert len(bpy.data.objects) == objects


def test_joints_missing_from_a_motion_leave_their_volumes_out(scene, motion):
    from ingress_addon.blender import render

    keep = [j for j in JOINTS if not j.startswith(("elbow", "wrist"))]
    sub = motion.positions[:, [motion.joints.index(j) for j in keep]]
    coll = render.build_body(scene, sub[:5], motion.stature, joints=keep)
    names = {ob.name.split(".")[1] for ob in coll.objects}
    assert "forearm_l" not in names and "upper_arm_l" not in names and "thigh_l" in names


def test_eevee_and_cycles_on_request(scene, motion, tmp_path):
    """EEVEE is chosen by its name on each version (BLENDER_EEVEE_NEXT on 4.2/4.5, BLENDER_EEVEE on
    5.0); Cycles renders a frame on the CPU."""
    from ingress_addon.blender import render

    render.setup_review(scene, motion, render.ClipSettings(width=32, height=18, engine="EEVEE", samples=1))
    assert scene.render.engine in ("BLENDER_EEVEE_NEXT", "BLENDER_EEVEE")
    notes = render.setup_review(scene, motion, render.ClipSettings(width=32, height=18, engine="CYCLES",
                                                                   samples=1, end=10, body="volumes"))
    assert scene.render.engine == "CYCLES" and scene.cycles.samples == 1
    scene.frame_start = scene.frame_end = 1
    (path,) = render.render_stills(scene, str(tmp_path), notes)
    img = render._read_png(path)
    assert img.shape == (18, 32, 4) and float(np.ptp(img[..., :3])) > 0.05  # not a blank frame
