"""Undo after every data-changing operator of the library and the map, in real Blender.

Pattern (as in test_mockup.py): push an initial undo step, run the operator with
`'EXEC_DEFAULT', True` (which pushes its undo step the way a click in the UI does), undo, and
check that the state before the operator is back; redo brings the result back.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import bpy
import pytest

from ingress_addon.blender import active_motion, library, library_import, map_model, motion_events

REPO = Path(__file__).resolve().parents[2]
CLIPS = REPO / "sample_data" / "clips"
pytestmark = pytest.mark.usefixtures("addon")


def sample_dir(tmp_path: Path, pattern: str = "car1_*_t0.bvh") -> Path:
    folder = tmp_path / "clips"
    folder.mkdir()
    for bvh in sorted(CLIPS.glob(pattern)):
        shutil.copy(bvh, folder)
        shutil.copy(bvh.with_suffix(".json"), folder)
    return folder


def state() -> dict:
    return {
        "actions": sorted(a.name for a in library.library_actions()),
        "armatures": len(bpy.data.armatures),
        "objects": len(bpy.data.objects),
        "events": {a.name: library.event_frames(a) for a in library.library_actions()},
        "map": map_model.load_map(bpy.context.scene) is not None,
        "point": tuple(round(v, 6) for v in map_model.get_point(bpy.context.scene)),
    }


def test_import_undo_redo(tmp_path):
    folder = sample_dir(tmp_path)
    bpy.ops.ed.undo_push(message="initial")
    before = state()
    op = bpy.ops.ingress.import_motions("EXEC_DEFAULT", True, directory=str(folder) + "/", whole_folder=True)
    assert op == {"FINISHED"}
    after = state()
    assert len(after["actions"]) == 10 and after["armatures"] >= 1
    bpy.ops.ed.undo()
    assert state() == before
    bpy.ops.ed.redo()
    assert state() == after


def test_event_edit_offset_and_remove_undo(tmp_path):
    library_import.import_motions(bpy.context.scene, [str(sample_dir(tmp_path, "car1_*_M50_t0.bvh"))])
    action = library.library_actions()[0]
    active_motion.set_active_motion(bpy.context.scene, action)
    bpy.ops.ed.undo_push(message="imported")
    before = state()
    # a hand edit of an event, then re-detect restores the detected frame; each step undoable
    motion_events.set_event(action, "foot1_off", library.event_frames(action)["foot1_off"] + 7)
    bpy.ops.ed.undo_push(message="edit event")
    edited = state()
    assert edited != before
    assert bpy.ops.ingress.redetect_events("EXEC_DEFAULT", True) == {"FINISHED"}
    assert state()["events"] == before["events"]
    bpy.ops.ed.undo()
    assert state()["events"] == edited["events"]

    bpy.ops.ed.undo_push(message="before offset")
    ref = state()
    assert bpy.ops.ingress.set_motion_offset("EXEC_DEFAULT", True, offset=(0.0, -0.05, 0.0)) == {"FINISHED"}
    bpy.ops.ed.undo()
    assert state() == ref

    assert bpy.ops.ingress.remove_motion("EXEC_DEFAULT", True) == {"FINISHED"}
    assert len(state()["actions"]) == len(ref["actions"]) - 1
    bpy.ops.ed.undo()
    assert state() == ref


def test_train_pick_and_group_centre_undo(tmp_path):
    library_import.import_motions(bpy.context.scene, [str(sample_dir(tmp_path, "car[12]_*_t0.bvh"))])
    bpy.ops.ed.undo_push(message="imported")
    before = state()
    assert not before["map"]
    assert bpy.ops.ingress.train_map("EXEC_DEFAULT", True) == {"FINISHED"}
    trained = state()
    assert trained["map"]
    bpy.ops.ed.undo()
    assert state() == before and map_model.load_map(bpy.context.scene) is None
    bpy.ops.ed.redo()
    assert state()["map"]

    bpy.ops.ed.undo_push(message="trained")
    ref = state()
    assert bpy.ops.ingress.pick_map_point("EXEC_DEFAULT", True, point=(0.25, -0.5)) == {"FINISHED"}
    assert state()["point"] == (0.25, -0.5)
    bpy.ops.ed.undo()
    assert state()["point"] == ref["point"]
    assert bpy.ops.ingress.goto_group_centre("EXEC_DEFAULT", True, group="B_hips_first") == {"FINISHED"}
    centre = map_model.load_map(bpy.context.scene).group_centres()["B_hips_first"]
    assert state()["point"] == pytest.approx(tuple(round(v, 6) for v in centre), abs=1e-5)
    bpy.ops.ed.undo()
    assert state()["point"] == ref["point"]
