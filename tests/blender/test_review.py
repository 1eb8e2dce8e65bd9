"""The Review panel and operators on real Blender: clearance of the active library motion at the
current frame, the worst-frame marker (undoable), the report and the clip from the sidebar."""

from __future__ import annotations

import json
import os
from pathlib import Path

import bpy
import pytest
from _mp4 import mp4_info
from _uilayout import draw_panel, operators, texts

from ingress_addon.core.car.clearance import min_clearance
from ingress_addon.core.io.capture import load_capture

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
CLIP = CLIPS / "car1_small_wagon_A_head_first_F05_t0.bvh"


@pytest.fixture
def action():
    from ingress_addon.blender import library_import

    bpy.ops.wm.read_homefile(app_template="")
    (act,) = library_import.import_motions(bpy.context.scene, [str(CLIP)])
    return act


def _worst_markers(scene):
    from ingress_addon.blender.ops_review import WORST_MARKER

    return [(m.name, m.frame) for m in scene.timeline_markers if m.name.startswith(WORST_MARKER)]


def test_library_motion_clearance_matches_the_file(action):
    """The motion read back from the armature's F-curves gives the file's clearance (within 0.5 mm)."""
    from ingress_addon.blender import ops_review

    cap = load_capture(CLIP)
    ref = min_clearance(cap.motion.positions, cap.conversion.stature, cap.layout, cap.motion.joints)
    got = ops_review.motion_table(action).worst()
    assert got[1:] == ref[1:]
    assert got[0] == pytest.approx(ref[0], abs=5e-4)


def test_check_clearance_marks_the_worst_frame_and_undoes(action):
    from ingress_addon.blender import ops_review

    scene = bpy.context.scene
    value, _, _, i = ops_review.motion_table(action).worst()
    bpy.ops.ed.undo_push()
    assert bpy.ops.ingress.check_clearance("EXEC_DEFAULT", True) == {"FINISHED"}
    expected = (f"Worst clearance {value * 1000:.0f} mm", action.ingress.frame_start + i)
    assert _worst_markers(scene) == [expected]
    assert bpy.ops.ingress.check_clearance("EXEC_DEFAULT", True) == {"FINISHED"}
    assert len(_worst_markers(scene)) == 1  # replaced, not added
    bpy.ops.ed.undo()
    bpy.ops.ed.undo()
    assert _worst_markers(bpy.context.scene) == []


def test_panel_shows_the_current_frame(action):
    from ingress_addon.blender import ops_review, ui_review

    scene = bpy.context.scene
    table = ops_review.motion_table(action)
    _, _, _, worst = table.worst()
    scene.frame_set(action.ingress.frame_start + worst)
    calls = draw_panel(ui_review.INGRESS_PT_review)
    shown = texts(calls)
    k = table.parts.index("sill")
    volume = table.volumes[table.closest[worst, k]]
    assert f"sill: {table.distance[worst, k] * 1000:.0f} mm ({volume})" in shown
    assert any(t.startswith("Closest:") for t in shown)
    trunk = ops_review.motion_angles(action)["trunk_flexion"][worst]
    assert any(t.startswith(f"trunk {trunk:.0f}°, neck ") for t in shown)
    assert {"ingress.check_clearance", "ingress.render_review_clip", "ingress.write_review_report"} <= set(
        operators(calls))
    # the margin flags frames: a margin above every clearance flags them all
    ops_review.settings(scene).margin = 0.5
    shown = texts(draw_panel(ui_review.INGRESS_PT_review))
    assert f"{table.frames} of {table.frames} frames below 500 mm" in shown
    scene.frame_set(1000)
    assert "Frame 1000: outside the motion" in texts(draw_panel(ui_review.INGRESS_PT_review))


def test_report_operator_writes_the_folder(action, tmp_path):
    from ingress_addon.blender import ops_review

    rs = ops_review.settings(bpy.context.scene)
    rs.report_dir = str(tmp_path / "rep")
    assert bpy.ops.ingress.write_review_report() == {"FINISHED"}
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    (rec,) = summary["motions"]
    assert rec["motion"] == action.name and rec["frames"] == action.ingress.frames
    assert (tmp_path / "rep" / action.name / "clearance.png").is_file()


def test_clip_operator_writes_an_mp4_and_leaves_the_scene_as_it_was(action, tmp_path):
    from ingress_addon.blender import ops_review

    rs = ops_review.settings(bpy.context.scene)
    rs.clip_path = str(tmp_path / "op.mp4")
    rs.width, rs.height, rs.fps = 96, 54, 2
    def counts():
        d = bpy.data
        return len(d.scenes), len(d.objects), len(d.collections), len(d.actions)

    before = counts()
    assert bpy.ops.ingress.render_review_clip() == {"FINISHED"}
    info = mp4_info(tmp_path / "op.mp4")
    assert info["codec"] == "avc1"
    assert info["frames"] == int((action.ingress.frames - 1) / action.ingress.fps * 2) + 1
    assert counts() == before
    # a bad path is refused and nothing is written
    rs.clip_path = str(tmp_path / "nope" / "op.mp4")
    knobs = (rs.margin, rs.width, rs.height, rs.fps, bpy.context.scene.frame_current)
    with pytest.raises(RuntimeError, match="existing folder"):
        bpy.ops.ingress.render_review_clip()
    assert not os.path.exists(tmp_path / "nope")
    # the refusal changes nothing: the settings, the frame, the data (was isfinite(margin))
    assert (rs.margin, rs.width, rs.height, rs.fps, bpy.context.scene.frame_current) == knobs
    assert counts() == before
