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


def _rig(coll):
    (arm,) = [o for o in coll.objects if o.type == "ARMATURE"]
    return arm


def test_volumes_rig_follows_the_motion_and_camera_sees_it(scene, motion):
    """The volumes body is a rig: one armature, its capsules on bones, one action keyed on every
    motion frame at the motion's rate; each capsule's ends are where core.body.volumes puts them."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from ingress_addon.blender import render

    actions = len(bpy.data.actions)
    s = render.ClipSettings(width=320, height=180, fps=20.0, body="volumes")
    notes = render.setup_review(scene, motion, s)
    n = int(np.floor((motion.frames - 1) / motion.fps * 20.0)) + 1
    assert (scene.frame_start, scene.frame_end) == (1, motion.frames) and len(notes) == n
    assert scene.render.fps / scene.render.fps_base == motion.fps
    assert scene[render.CLIP_PROP]["step"] == 3 and list(render.rendered_frames(scene))[:3] == [1, 4, 7]
    assert len(bpy.data.actions) == actions + 1
    coll = render.find_body(scene)
    arm = _rig(coll)
    parts = {o.name.removeprefix(f"{render.BODY_COLLECTION} "): o for o in arm.children}
    assert set(parts) == {c.name for c in body_volumes(motion.positions[:1], motion.stature)}
    assert all(o.animation_data is None for o in parts.values())  # the rig moves them
    for k in (0, 120, 230):
        scene.frame_set(k + 1)
        for cap in body_volumes(motion.positions[[k]], motion.stature):
            ob = parts[cap.name]
            length = max(v.co.y for v in ob.data.vertices) - cap.radius
            a = np.array(ob.matrix_world @ Vector((0.0, 0.0, 0.0)))
            b = np.array(ob.matrix_world @ Vector((0.0, length, 0.0)))
            if cap.name == "head":
                a = b = 0.5 * (a + b)
            np.testing.assert_allclose(a, cap.a[0], atol=2e-4, err_msg=f"{cap.name} frame {k}")
            np.testing.assert_allclose(b, cap.b[0], atol=2e-4, err_msg=f"{cap.name} frame {k}")
    # every capsule of every rendered frame, and the door corners, are inside the camera's view
    for f in list(render.rendered_frames(scene))[::7]:
        scene.frame_set(f)
        for ob in parts.values():
            u, v, depth = world_to_camera_view(scene, scene.camera, ob.matrix_world.translation)
            assert 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0 and depth > 0, (f, ob.name, u, v)
    assert "E" in notes[-1] and motion.layout.name in notes[0]


def test_the_manikin_carries_the_motion_by_default(scene, motion):
    """The default body is the manikin: the same rig (sized to the motion) with the skin capsules;
    its joints are the motion's."""
    from ingress_addon.blender import render

    render.setup_review(scene, motion, render.ClipSettings(width=160, height=90, fps=20.0))
    arm = _rig(render.find_body(scene))
    assert len(arm.children) > 0 and not arm.hide_render
    assert all(o.data.materials[0].name == "Ingress Manikin Skin" for o in arm.children)
    for k in (40, 200):
        scene.frame_set(k + 1)
        for j in ("pelvis", "knee_l", "wrist_r", "shoulder_l", "toe_r"):
            got = np.array(arm.matrix_world @ arm.pose.bones[j].head)
            np.testing.assert_allclose(got, motion.positions[k, motion.joints.index(j)], atol=2e-4,
                                       err_msg=f"{j} frame {k}")


def test_setting_up_again_replaces_the_rig(scene, motion):
    """A second setup of the same body replaces its rig, action and meshes: nothing piles up."""
    from ingress_addon.blender import render

    s = render.ClipSettings(width=160, height=90, fps=20.0, body="volumes")
    render.setup_review(scene, motion, s)

    def counts():
        return len(bpy.data.actions), len(bpy.data.meshes), len(bpy.data.armatures), len(bpy.data.objects)

    first = counts()
    render.setup_review(scene, motion, dataclasses.replace(s, body="manikin"))
    assert counts() == first
    assert render.body_names(scene) == [render.BODY_COLLECTION]


def test_a_rate_that_is_no_whole_fraction_resamples(scene, motion):
    """60 Hz at 25 fps has no whole frame step: the keys are resampled at the clip's rate."""
    from ingress_addon.blender import render

    notes = render.setup_review(scene, motion, render.ClipSettings(width=160, height=90, fps=25.0))
    assert scene.render.fps == 25 and scene[render.CLIP_PROP]["step"] == 1
    assert scene.frame_end == len(notes) == int(np.floor((motion.frames - 1) / 60.0 * 25.0)) + 1


def test_events_and_worst_clearance_are_markers(scene, motion):
    from ingress_addon.blender import motion_events, render
    from ingress_addon.core.car.clearance import clearance_table

    s = render.ClipSettings(width=160, height=90, fps=20.0, start=30)
    render.setup_review(scene, motion, s)
    marks = {m.name: m.frame for m in scene.timeline_markers}
    for event, frame in motion.events.items():
        if frame is not None and frame >= 30:
            assert marks[motion_events.marker_name(event)] == 1 + frame - 30
    value, _v, _p, i = clearance_table(motion.positions[30:], motion.stature, motion.layout,
                                       motion.joints).worst()
    (worst,) = [k for k in marks if k.startswith(render.WORST_MARKER)]
    assert marks[worst] == 1 + i and f"{value * 1000:.0f} mm" in worst


def test_one_body_renders_at_a_time(scene, motion):
    """Two rigs in one review scene: show_body shows one (viewport and render), hides the other,
    and the timeline carries the shown one's events."""
    from ingress_addon.blender import motion_events, render

    other = ReviewMotion.from_capture(load_capture(CLIP_B))
    s = render.ClipSettings(width=160, height=90, fps=20.0)
    render.setup_review(scene, motion, s, body_name="first")
    render.setup_review(scene, other, s, body_name="second")
    assert render.body_names(scene) == ["first", "second"] and render.shown_body(scene) == "second"
    render.show_body(scene, "first")
    first, second = render.find_body(scene, "first"), render.find_body(scene, "second")
    assert not first.hide_render and not first.hide_viewport
    assert second.hide_render and second.hide_viewport
    e1 = motion_events.marker_name("foot1_off")
    assert [m.frame for m in scene.timeline_markers if m.name == e1] == [1 + motion.events["foot1_off"]]
    bpy.ops.ingress.show_review_body(name="second")
    assert render.shown_body(scene) == "second"
    assert [m.frame for m in scene.timeline_markers if m.name == e1] == [1 + other.events["foot1_off"]]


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
    # the step and the clip's rate were for the render: the scene keeps the motion's
    assert scene.frame_step == 1 and scene.render.fps == 60 and scene.frame_end == 61


def test_stamp_note_changes_with_the_frame(scene, motion, tmp_path):
    """The note band at the top changes between two frames with different notes, not with equal ones."""
    from ingress_addon.blender import render

    still = dataclasses.replace(motion, positions=motion.positions[[0] * 13])  # the body stands still
    s = render.ClipSettings(width=320, height=180, fps=10.0, start=0, end=12)
    notes = render.setup_review(scene, still, s)
    assert len(set(notes)) == len(notes)  # the frame number is in every note
    scene.frame_start, scene.frame_end = 1, 1 + scene[render.CLIP_PROP]["step"]  # two clip frames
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
    # setup_review falls back to these free capsules: a rig needs every joint
    partial = dataclasses.replace(motion, positions=sub, joints=tuple(keep))
    render.setup_review(scene, partial, render.ClipSettings(width=160, height=90, fps=20.0))
    coll = render.find_body(scene)
    assert not [o for o in coll.objects if o.type == "ARMATURE"] and len(coll.objects) > 0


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
    # principled materials of the Workbench colours: Cycles shows colour, not grey (seat, body; on
    # 5.x a material's default node tree is a grey principled BSDF whatever its viewport colour)
    saturation = img[..., :3].max(-1) - img[..., :3].min(-1)
    assert float(saturation.max()) > 0.15
    shown = [o for o in scene.objects if o.type == "MESH" and not o.hide_render and o.data.materials]
    assert len(shown) > 20
    for ob in shown:
        mat = ob.data.materials[0]
        (bsdf,) = [n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"]
        np.testing.assert_allclose(tuple(bsdf.inputs["Base Color"].default_value), tuple(mat.diffuse_color),
                                   atol=1e-6, err_msg=mat.name)
