"""Operators and a panel that had no test of what they do: Build Manikin, Cancel Training, Export
BVH (the Synthesis panel's export) and the Synthesis panel's draw, on the real bpy.

Expectations are independent of the code: the manikin's crown is its stature (the definition of
stature), published stature percentiles bound the percentile manikins, an exported BVH is read back
by the core reader and compared with the motion Blender shows on the manikin (frame_set), a
cancelled job leaves the map it had."""

from __future__ import annotations

import re
from pathlib import Path

import bpy
import numpy as np
import pytest
from _rig_pose import blender_positions
from _uilayout import draw_panel, operators, texts

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
TRAIN = ["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
         "car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1"]


def _synth():
    return bpy.context.scene.ingress.synthesis


def _crown(ob) -> float:
    """Highest point of the manikin's head mesh in the world (m)."""
    head = next(c for c in ob.children if c.type == "MESH" and c.name.endswith(" head"))
    dg = bpy.context.evaluated_depsgraph_get()
    ev = head.evaluated_get(dg)
    mesh = ev.to_mesh()
    try:
        return max((head.matrix_world @ v.co).z for v in mesh.vertices)
    finally:
        ev.to_mesh_clear()


@pytest.fixture
def trained_scene():
    from ingress_addon.blender import library_import, map_model

    files = [CLIPS / f"{s}.bvh" for s in TRAIN]
    if not all(f.is_file() for f in files):
        pytest.skip("sample clips missing")
    library_import.import_motions(bpy.context.scene, [str(f) for f in files])
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    return map_model.load_map(bpy.context.scene)


# ------------------------------------------------------------------------------------------
# Build Manikin
# ------------------------------------------------------------------------------------------

def test_build_manikin_operator_builds_the_stature_and_undoes():
    from ingress_addon.blender import manikin

    g = _synth()
    g.use_percentile = False
    g.stature = 1.62
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.ingress.build_manikin("EXEC_DEFAULT", True) == {"FINISHED"}
    ob = bpy.data.objects[manikin.OBJECT_NAME]
    # stature is the crown's height standing on the floor; 5 mm: the head mesh's facets
    assert _crown(ob) == pytest.approx(1.62, abs=0.005)
    g.stature = 1.85
    assert bpy.ops.ingress.build_manikin("EXEC_DEFAULT", True) == {"FINISHED"}
    assert bpy.data.objects[manikin.OBJECT_NAME] == ob  # rebuilt in place, one manikin
    assert len([o for o in bpy.data.objects if o.get(manikin.MANIKIN_PROP)]) == 1
    assert _crown(ob) == pytest.approx(1.85, abs=0.005)
    bpy.ops.ed.undo()
    assert _crown(bpy.data.objects[manikin.OBJECT_NAME]) == pytest.approx(1.62, abs=0.005)
    bpy.ops.ed.undo()
    assert manikin.OBJECT_NAME not in bpy.data.objects


def test_build_manikin_from_percentiles_is_within_published_statures():
    """Adult stature percentiles (e.g. ANSUR II, DINED): female 5th about 1.52 m, male 95th about
    1.87 m; bounds of +-5 cm cover the populations the tables are drawn from."""
    from ingress_addon.blender import manikin

    g = _synth()
    g.use_percentile = True
    crowns = {}
    for sex, pct in (("female", 5.0), ("male", 95.0)):
        g.sex, g.percentile = sex, pct
        assert bpy.ops.ingress.build_manikin() == {"FINISHED"}
        crowns[sex] = _crown(bpy.data.objects[manikin.OBJECT_NAME])
    assert 1.47 < crowns["female"] < 1.57
    assert 1.82 < crowns["male"] < 1.92


def test_build_manikin_refuses_a_foreign_object_of_its_name():
    from ingress_addon.blender import manikin

    mesh = bpy.data.meshes.new("user mesh")
    user = bpy.data.objects.new(manikin.OBJECT_NAME, mesh)
    bpy.context.scene.collection.objects.link(user)
    before = set(bpy.data.objects)
    with pytest.raises(RuntimeError, match="not an ingress manikin"):
        bpy.ops.ingress.build_manikin()
    assert set(bpy.data.objects) == before and user.type == "MESH" and user.data == mesh


# ------------------------------------------------------------------------------------------
# Cancel Training
# ------------------------------------------------------------------------------------------

def test_cancel_training_operator_stops_the_job_and_keeps_the_map(trained_scene):
    from ingress_addon.blender import library, motion_events, ops_train

    scene = bpy.context.scene
    before = (scene.ingress.map.model_json, scene.ingress.map.model_token)
    assert bpy.ops.ingress.cancel_training.poll() is False  # no job: nothing to cancel
    # a change that makes the map stale, so a job that is not cancelled would train a new one
    action = library.library_actions()[0]
    motion_events.set_event(action, "foot1_off", library.event_frames(action)["foot1_off"] + 1)
    job = ops_train.TrainJob(scene)
    ops_train._state["job"] = job
    try:
        assert bpy.ops.ingress.cancel_training.poll() is True
        assert bpy.ops.ingress.cancel_training() == {"FINISHED"}
        job.run()
    finally:
        ops_train._state["job"] = None
    assert job.poll() and job.outcome == "cancelled"
    level, msg = job.finish()
    assert level == "WARNING" and "unchanged" in msg
    assert (scene.ingress.map.model_json, scene.ingress.map.model_token) == before


# ------------------------------------------------------------------------------------------
# Export BVH (Synthesis panel)
# ------------------------------------------------------------------------------------------

def test_export_bvh_writes_the_motion_the_manikin_shows(trained_scene, tmp_path):
    import json

    from ingress_addon.blender import manikin, map_model, rig_writer
    from ingress_addon.core.body.skeleton import JOINTS
    from ingress_addon.core.io.capture import load_capture

    scene = bpy.context.scene
    g = _synth()
    g.live = False
    g.use_percentile, g.stature = False, 1.70
    map_model.set_point(scene, tuple(trained_scene.latent[1]))
    assert bpy.ops.ingress.synthesize() == {"FINISHED"}
    out = tmp_path / "exported.bvh"
    assert bpy.ops.ingress.export_synthesis_bvh(filepath=str(out)) == {"FINISHED"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exported.bvh", "exported.json"]  # no temp left
    side = json.loads((tmp_path / "exported.json").read_text())
    assert side["point"] == pytest.approx(list(trained_scene.latent[1]))
    # read back by the core's capture reader (units, axes, joint names from the file alone)
    capture = load_capture(out, detect=False)
    motion = capture.motion
    # Blender's own evaluation of the synthesised action on the manikin: the same motion
    rig = rig_writer.rig_target(bpy.data.objects[manikin.OBJECT_NAME], 1.70)
    assert motion.frames == scene.frame_end
    frames = np.arange(1, motion.frames + 1, 11)
    shown = blender_positions(rig, frames)
    common = [j for j in JOINTS if j in motion.joints]
    assert len(common) >= 15, motion.joints
    got = np.stack([motion.positions[frames - 1, motion.joints.index(j)] for j in common], 1)
    want = np.stack([shown[:, JOINTS.index(j)] for j in common], 1)
    err = np.linalg.norm(got - want, axis=-1).max()
    # 1 mm as the rig tests; the file's 1e-4 cm rounding is far below it
    assert err < 1e-3, f"exported motion {err * 1000:.2f} mm from the manikin's"


def test_export_bvh_to_a_missing_folder_writes_nothing(trained_scene, tmp_path):
    target = tmp_path / "nowhere" / "x.bvh"
    with pytest.raises(RuntimeError, match="folder does not exist"):
        bpy.ops.ingress.export_synthesis_bvh(filepath=str(target))
    assert list(tmp_path.iterdir()) == []


def test_export_bvh_that_fails_leaves_the_old_file_whole(trained_scene, tmp_path):
    """The BVH and its sidecar are one atomic pair: when the sidecar cannot be written (its name is
    taken by a folder), the BVH already there is left byte for byte and no temporary file stays."""
    old = tmp_path / "mine.bvh"
    old.write_bytes(b"HIERARCHY\nmy own file\n")
    (tmp_path / "mine.json").mkdir()
    with pytest.raises(RuntimeError, match="a folder has that name.*mine.json"):
        bpy.ops.ingress.export_synthesis_bvh(filepath=str(old))
    assert old.read_bytes() == b"HIERARCHY\nmy own file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.bvh", "mine.json"]


def test_export_bvh_needs_a_map():
    assert bpy.ops.ingress.export_synthesis_bvh.poll() is False


# ------------------------------------------------------------------------------------------
# the Synthesis panel
# ------------------------------------------------------------------------------------------

def test_synthesis_panel_without_a_map():
    from ingress_addon.blender import ui_synthesis

    calls = draw_panel(ui_synthesis.INGRESS_PT_synthesis)
    assert "ingress.build_manikin" in operators(calls)
    assert any(t.startswith("No map yet") for t in texts(calls))
    assert "ingress.synthesize" not in operators(calls)
    assert "ingress.export_synthesis_bvh" not in operators(calls)
    _synth().target = "ARMATURE"
    calls = draw_panel(ui_synthesis.INGRESS_PT_synthesis)
    assert "ingress.build_manikin" not in operators(calls)
    assert ("prop", "armature") in [(c[0], c[1][1]) for c in calls if c[0] == "prop"]


def test_synthesis_panel_with_a_map(trained_scene):
    from ingress_addon.blender import map_model, ui_synthesis

    scene = bpy.context.scene
    g = _synth()
    g.live = False
    calls = draw_panel(ui_synthesis.INGRESS_PT_synthesis)
    ops = operators(calls)
    assert "ingress.synthesize" in ops and "ingress.export_synthesis_bvh" in ops
    # one representative button per strategy group of the training clips (from their file names)
    groups = {re.search(r"_([AB]_[a-z_]+)_[FM]\d\d_t\d$", s).group(1) for s in TRAIN}
    buttons = [c[2].get("text") for c in calls if c[0] == "operator" and c[1] == ("ingress.synthesize",)
               and c[2].get("text")]
    assert sorted(buttons) == sorted(groups) == ["A_head_first", "B_hips_first"]
    assert not any(t.startswith("Variance") for t in texts(calls))  # nothing synthesised yet
    # on a training motion's point: a variance, no warning; far away: the warning
    map_model.set_point(scene, tuple(trained_scene.latent[0]))
    assert bpy.ops.ingress.synthesize() == {"FINISHED"}
    shown = texts(draw_panel(ui_synthesis.INGRESS_PT_synthesis))
    assert any(t.startswith("Variance at the point") for t in shown)
    assert not any(t.startswith("Far from the data") for t in shown)
    assert f"Action: {g.last_action}" in shown
    lo = np.asarray(trained_scene.latent).min(0)
    hi = np.asarray(trained_scene.latent).max(0)
    far = tuple(hi + 20.0 * (hi - lo))
    map_model.set_point(scene, far)
    bpy.ops.ingress.synthesize()
    shown = texts(draw_panel(ui_synthesis.INGRESS_PT_synthesis))
    assert any(t.startswith("Far from the data") for t in shown)
