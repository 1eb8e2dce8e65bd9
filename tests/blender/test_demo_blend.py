"""The demo's ingress_demo.blend as an animator opens it: one rig and one action per representative,
names a person reads, review scenes at the motions' own rate with their events on the timeline, one
strategy renderable at a time; and `render NAME --blend ingress_demo.blend` still reads it."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

import bpy
import pytest
from _mp4 import mp4_info

REPO = Path(__file__).resolve().parents[2]
LAYOUTS = ("car1_small_wagon", "car3_sports")
CLIP_FPS = 15.0
pytestmark = pytest.mark.usefixtures("addon")


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> dict:
    """One demo run (no clips) on two layouts and four clips; its report and .blend."""
    tmp = tmp_path_factory.mktemp("demo_blend")
    clips = tmp / "clips"
    clips.mkdir()
    for pattern in ("car[13]_*_M50_t0.bvh", "car[13]_*_F05_t1.bvh"):
        for bvh in sorted((REPO / "sample_data" / "clips").glob(pattern)):
            for path in (bvh, bvh.with_suffix(".json")):
                (clips / path.name).write_bytes(path.read_bytes())
    out = tmp / "demo"
    cmd = [sys.executable, "-m", "ingress_addon", "demo", "--no-build", "--no-clips", "--out", str(out),
           "--samples", str(clips), "--clip-fps", str(CLIP_FPS)]
    for layout in LAYOUTS:
        cmd += ["--preset", layout]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    return {"blend": out / "ingress_demo.blend", "report": report, "tmp": tmp}


@pytest.fixture
def opened(demo):
    bpy.ops.wm.open_mainfile(filepath=str(demo["blend"]))
    return demo


def _review_scenes() -> list:
    return [s for s in bpy.data.scenes if s.name.startswith("Review ")]


def test_one_rig_and_one_action_per_motion(opened):
    from ingress_addon.blender import library, render

    reps = opened["report"]["representatives"]["motions"]
    motions = library.library_actions()
    assert len(reps) == 2 * len(LAYOUTS) and len(motions) == 8
    assert len(bpy.data.actions) <= len(motions) + len(reps)
    scenes = _review_scenes()
    assert sorted(s.name for s in scenes) == [f"Review {lay}" for lay in LAYOUTS]
    for scene in scenes:
        layout = scene.name.removeprefix("Review ")
        bodies = render.body_names(scene)
        assert bodies == [f"{layout} {lab}" for lab in ("A_head_first", "B_hips_first")]
        for body in bodies:
            coll = render.find_body(scene, body)
            (rig,) = [o for o in coll.objects if o.type == "ARMATURE"]
            assert rig.animation_data.action.name == body  # named after the layout and the motion
            assert not library.is_motion(rig.animation_data.action)
            parts = [o for o in coll.objects if o is not rig]
            assert len(parts) > 10 and all(o.parent == rig and o.parent_type == "BONE" for o in parts)
            assert all(o.animation_data is None for o in parts)  # the rig moves them, not keys of their own


def test_names_are_read_not_cut(opened):
    """Nothing named at Blender's 63-character limit or with a numeric suffix; each review scene's
    collections and objects are named after its layout."""
    names = [*(a.name for a in bpy.data.actions), *(o.name for o in bpy.data.objects),
             *(c.name for c in bpy.data.collections), *(m.name for m in bpy.data.materials)]
    assert not [n for n in names if len(n) >= 63 or re.search(r"\.\d{3}$", n)]
    for scene in _review_scenes():
        layout = scene.name.removeprefix("Review ")
        assert all(layout in c.name for c in scene.collection.children_recursive)
        shared = {"Ingress Review Sun"}  # one light, linked into every review scene
        assert all(layout in o.name for o in scene.objects if o.name not in shared), \
            [o.name for o in scene.objects if layout not in o.name and o.name not in shared]


def test_review_scenes_run_at_the_motions_rate_with_their_events(opened):
    from ingress_addon.blender import library, motion_events, render
    from ingress_addon.core.body.skeleton import EVENTS

    rates = {a.ingress.fps for a in library.library_actions()}
    assert len(rates) == 1
    (rate,) = rates
    for scene in _review_scenes():
        assert scene.render.fps / scene.render.fps_base == pytest.approx(rate)
        assert scene[render.CLIP_PROP]["step"] == round(rate / CLIP_FPS) and scene.frame_step == 1
        shown = render.shown_body(scene)
        action = render.find_body(scene, shown).objects[shown].animation_data.action
        first, last = action.frame_range
        assert (scene.frame_start, first) == (1, 1) and scene.frame_end >= last
        marks = {m.name: m.frame for m in scene.timeline_markers}
        for event in EVENTS:  # the representatives are synthesised from their 8 events
            assert first <= marks[motion_events.marker_name(event)] <= last, (scene.name, event)
        worst = [k for k in marks if k.startswith(render.WORST_MARKER)]
        assert len(worst) == 1 and first <= marks[worst[0]] <= last


def test_one_strategy_renders_per_scene(opened):
    from ingress_addon.blender import render

    for scene in _review_scenes():
        shown = [n for n in render.body_names(scene) if not render.find_body(scene, n).hide_render]
        assert len(shown) == 1, (scene.name, shown)
        for name in render.body_names(scene):
            coll = render.find_body(scene, name)
            assert coll.hide_viewport == coll.hide_render == (name not in shown)
        rigs = [o for o in scene.objects if o.type == "ARMATURE"
                and not any(c.hide_render for c in o.users_collection)]
        assert [o.name for o in rigs] == shown


def test_render_a_library_motion_of_the_demo_blend(demo, tmp_path):
    """`render NAME --blend ingress_demo.blend` reads the library motion back; the file is untouched."""
    blend = demo["blend"]
    before = hashlib.sha256(blend.read_bytes()).hexdigest()
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    from ingress_addon.blender import library

    name = sorted(a.name for a in library.library_actions())[0]
    out = tmp_path / "clip.mp4"
    cmd = [sys.executable, "-m", "ingress_addon", "render", name, "--blend", str(blend), "--out", str(out),
           "--resolution", "64x36", "--fps", "10", "--frames", "0:60", "--quiet"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    info = mp4_info(out)
    assert info["codec"] == "avc1" and info["frames"] == 11  # frames 0..60 at 60 Hz: 1 s at 10 fps, both ends
    assert hashlib.sha256(blend.read_bytes()).hexdigest() == before
