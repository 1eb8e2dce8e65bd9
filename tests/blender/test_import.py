"""Motion import with the real bpy: Blender's BVH importer, metadata, armature reuse, events as
markers, and bad files that leave bpy.data as it was."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import bvh_fixtures as fx  # noqa: E402

from ingress_addon.blender import active_motion, library_import, motion_events, motion_read  # noqa: E402
from ingress_addon.core.body.skeleton import EVENTS  # noqa: E402
from ingress_addon.core.io.capture import load_capture  # noqa: E402

pytestmark = pytest.mark.usefixtures("addon")

REPO = Path(__file__).resolve().parents[2]
CLIPS = sorted((REPO / "sample_data" / "clips").glob("*.bvh"))
needs_samples = pytest.mark.skipif(not CLIPS, reason="no sample data")


@pytest.fixture
def library():
    from ingress_addon.blender import library

    return library


@pytest.fixture(scope="module")
def cmu_path(cmu_clip_path) -> Path:
    return cmu_clip_path


def _counts() -> dict[str, int]:
    return {"objects": len(bpy.data.objects), "armatures": len(bpy.data.armatures),
            "actions": len(bpy.data.actions), "markers": len(bpy.context.scene.timeline_markers)}


def _rest_stature(ob) -> float:
    """Standing height of an armature's rest pose, world Z (metres): crown above the lowest toe point."""
    bones = ob.data.bones
    m = np.array(ob.matrix_world)

    def z(v) -> float:
        return float((m @ np.array([*v, 1.0]))[2])

    feet = [z(b.tail_local) for b in bones if "Toe" in b.name or "Foot" in b.name]
    feet += [z(b.head_local) for b in bones if "Toe" in b.name or "Foot" in b.name]
    return z(bones["Head"].tail_local) - min(feet)


# Sample data --------------------------------------------------------------------------------------

@needs_samples
def test_import_sample_folder(library, fresh_scene):
    scene = fresh_scene
    before = _counts()
    actions = library_import.import_motions(scene, [str(CLIPS[0].parent)])
    assert len(actions) == len(CLIPS)
    assert len(library.library_actions()) == len(CLIPS)
    subjects = {json.loads(p.with_suffix(".json").read_text())["subject"]["id"] for p in CLIPS}
    # one armature per skeleton: the sample data has one skeleton per subject
    assert len(bpy.data.armatures) == before["armatures"] + len(subjects)
    assert len(bpy.data.objects) == before["objects"] + len(subjects)
    # each subject's armature is named after the subject, not after its first clip
    rigs = {a.ingress.armature for a in actions}
    assert sorted(ob.name for ob in rigs) == sorted(f"{s} rig" for s in subjects)
    assert all(a.ingress.armature.name == f"{a.ingress.subject} rig" for a in actions)
    for action in actions[:: max(1, len(actions) // 10)]:
        ing = action.ingress
        side = json.loads(Path(ing.source_file).with_suffix(".json").read_text())
        assert ing.fps == 60.0 and ing.frames > 100
        assert ing.strategy == side["strategy"] and ing.subject == side["subject"]["id"]
        assert ing.layout_name == side["layout"]["name"] and ing.layout_source == "sidecar"
        assert ing.unit == "cm" and ing.up == "Y"
        assert ing.problems == ""
        assert ing.armature is not None and action.use_fake_user
        capture = load_capture(ing.source_file)
        motion = motion_read.motion_positions(action)
        assert motion.joints == capture.motion.joints
        assert np.abs(motion.positions - capture.motion.positions).max() < 1e-4
        assert library.event_frames(action) == capture.events.frames
        for e, truth in side["events"].items():
            # the sample truth is the foot volume's contact, a different definition from the detector's:
            # they agree within 2 frames for ~97 % of events, within 30 for all (tests/core/test_events.py)
            assert abs(library.event_frames(action)[e] - truth) <= 30
    # the last one is active: on its armature, scene at its frame rate, events as markers
    active = scene.ingress.library.active_action
    assert active == actions[-1]
    assert active.ingress.armature.animation_data.action == active
    assert scene.render.fps == 60 and scene.render.fps_base == pytest.approx(1.0)
    assert scene.frame_start == 1 and scene.frame_end == active.ingress.frames
    markers = {m.name: m.frame for m in scene.timeline_markers}
    for e, frame in library.event_frames(active).items():
        assert markers[motion_events.marker_name(e)] == frame + 1


@needs_samples
def test_frame_set_matches_numpy_fk(library, fresh_scene):
    scene = fresh_scene
    (action,) = library_import.import_motions(scene, [str(CLIPS[3])])
    ob = action.ingress.armature
    motion = motion_read.motion_positions(action)
    mapping = json.loads(action.ingress.mapping_json)["joints"]
    for frame in (0, motion.frames // 2, motion.frames - 1):
        scene.frame_set(1 + frame)
        m = np.array(ob.matrix_world)
        for joint in ("pelvis", "head", "ankle_l", "toe_r", "head_top"):
            name = mapping[joint]
            bone = ob.pose.bones[name.replace(" (end)", "")]
            local = bone.tail if name.endswith(" (end)") else bone.head
            world = (m @ np.array([*local, 1.0]))[:3]
            assert world == pytest.approx(motion.joint(joint)[frame], abs=1e-4)


# CMU --------------------------------------------------------------------------------------------

def test_cmu_clip(library, fresh_scene, cmu_path):
    scene = fresh_scene
    (action,) = library_import.import_motions(scene, [str(cmu_path)])
    ing = action.ingress
    assert ing.fps == 120.0 and ing.frames == 210
    assert scene.render.fps == 120 and scene.render.fps_base == pytest.approx(1.0)
    assert ing.unit == "cmu" and ing.up == "Y"
    assert 1.4 <= ing.stature <= 2.0
    ob = ing.armature
    height = _rest_stature(ob)
    print(f"CMU 127_29: {ing.fps:g} fps, unit {ing.unit} ({ing.scale:.5f} m), standing height "
          f"{ing.stature:.3f} m (armature rest pose {height:.3f} m)")
    assert 1.4 <= height <= 2.0
    capture = load_capture(cmu_path)
    motion = motion_read.motion_positions(action)
    assert np.abs(motion.positions - capture.motion.positions).max() < 1e-4
    # metres, Z up: the head is over the pelvis, 1.2-1.8 m up while running upright (it ducks later)
    head, pelvis = motion.joint("head"), motion.joint("pelvis")
    assert np.all(head[1:, 2] > pelvis[1:, 2])
    assert 1.2 < head[1:, 2].max() < 1.8
    # a run is not an ingress: imported, but flagged (no landing in a car)
    assert "E3 first foot lands on floor: missing" in ing.problems.splitlines()
    assert action not in library.usable_actions()


# Armature reuse -------------------------------------------------------------------------------------

def test_same_skeleton_reuses_the_armature(library, fresh_scene, tmp_path):
    a = fx.write(tmp_path / "walk_a.bvh", fx.person_bvh(frames=30))
    b = fx.write(tmp_path / "walk_b.bvh", fx.person_bvh(frames=50, walk=(0.2, 1.4)))
    other = fx.write(tmp_path / "mm.bvh", fx.person_bvh(frames=20, unit=0.001))
    n_arm = len(bpy.data.armatures)
    first = library_import.import_motions(fresh_scene, [str(a), str(b)])
    assert len(bpy.data.armatures) == n_arm + 1
    assert first[0].ingress.armature == first[1].ingress.armature
    # same bones, same offsets in metres: also the same skeleton when written in millimetres
    (third,) = library_import.import_motions(fresh_scene, [str(other)])
    assert third.ingress.armature == first[0].ingress.armature
    assert len(bpy.data.armatures) == n_arm + 1
    # a different skeleton gets its own armature
    longer = fx.write(tmp_path / "other.bvh", fx.person_bvh(scheme="mixamo"))
    (fourth,) = library_import.import_motions(fresh_scene, [str(longer)])
    assert fourth.ingress.armature != first[0].ingress.armature
    assert len(bpy.data.armatures) == n_arm + 2
    # every motion still plays correctly on the shared armature
    for action, path in ((first[0], a), (first[1], b), (third, other)):
        active_motion.set_active_motion(fresh_scene, action)
        assert action.ingress.armature.animation_data.action == action
        core = load_capture(path).motion
        assert np.abs(motion_read.motion_positions(action).positions - core.positions).max() < 1e-4


def test_offset_and_placement(library, fresh_scene, tmp_path):
    path = fx.write(tmp_path / "lifted.bvh", fx.person_bvh(lift=0.3, walk=(0.0, -1.0), start=(0, 0, 0)))
    (action,) = library_import.import_motions(fresh_scene, [str(path)], offset=(0.5, -0.2, 0.0, 90.0))
    core = load_capture(path, offset=(0.5, -0.2, 0.0, 90.0)).motion
    ob = action.ingress.armature
    placement = np.array(action.ingress.placement).reshape(4, 4)
    assert np.array(ob.matrix_world) == pytest.approx(placement, abs=1e-6)
    assert np.abs(motion_read.motion_positions(action).positions - core.positions).max() < 1e-4
    conv = json.loads(action.ingress.conversion_json)
    assert conv["facing_turns"] == 2 and conv["ground_shift"] == pytest.approx(-0.32, abs=0.02)


# Persistence -------------------------------------------------------------------------------------------

def test_metadata_survives_save_and_reload(library, fresh_scene, tmp_path, cmu_path):
    scene = fresh_scene
    walk = fx.write(tmp_path / "walk.bvh", fx.person_bvh())
    actions = library_import.import_motions(scene, [str(cmu_path), str(walk)], strategy="test label")
    active_motion.set_active_motion(scene, actions[0])
    motion_events.set_event(actions[0], "foot1_land", 150)
    before = {a.name: (a.ingress.source_file, a.ingress.fps, a.ingress.frames, a.ingress.strategy,
                       library.event_frames(a), a.ingress.event_version, a.ingress.problems,
                       a.ingress.armature.name, tuple(a.ingress.placement), a.ingress.layout_json)
              for a in actions}
    positions = motion_read.motion_positions(actions[0]).positions
    blend = tmp_path / "library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.read_homefile(app_template="")
    assert not library.library_actions()
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    after = {a.name: (a.ingress.source_file, a.ingress.fps, a.ingress.frames, a.ingress.strategy,
                      library.event_frames(a), a.ingress.event_version, a.ingress.problems,
                      a.ingress.armature.name, tuple(a.ingress.placement), a.ingress.layout_json)
             for a in library.library_actions()}
    assert after == before
    active = scene.ingress.library.active_action
    assert active is not None and active.name == list(before)[0]
    assert library.event_frames(active)["foot1_land"] == 150
    assert np.abs(motion_read.motion_positions(active).positions - positions).max() < 1e-9
    assert {m.name for m in scene.timeline_markers} >= {motion_events.marker_name("foot1_land")}


# Events and markers ------------------------------------------------------------------------------------

@needs_samples
def test_markers_mirror_events_and_edits_flow_back(library, fresh_scene):
    scene = fresh_scene
    (action,) = library_import.import_motions(scene, [str(CLIPS[5])])
    detected = library.event_frames(action)
    version = action.ingress.event_version
    marker = next(m for m in scene.timeline_markers if m.name == motion_events.marker_name("foot1_land"))
    # moving a marker: the frame-change handler (or any depsgraph update) reads it back
    marker.frame += 4
    scene.frame_set(scene.frame_current)
    assert library.event_frames(action)["foot1_land"] == detected["foot1_land"] + 4
    assert action.ingress.event_version == version + 1
    assert {e.name: e.edited for e in action.ingress.events}["foot1_land"]
    # an implausible edit is flagged: E3 (first foot lands) before E1 (it leaves)
    marker.frame = detected["foot1_off"] - 5 + 1
    assert motion_events.sync_events_from_markers(scene)
    assert "first foot lands before it leaves the ground" in action.ingress.problems
    assert action not in library.usable_actions()
    # renaming a marker re-assigns it: "E3 ..." renamed "E5 ..." moves E5 there, E3 is missing
    marker.name = "E5 moved by hand"
    bpy.ops.ingress.sync_events_from_markers()
    assert "two markers for E5 second hip crosses door" in action.ingress.problems
    assert library.event_frames(action)["hip2_cross"] == detected["hip2_cross"]  # ambiguous: kept
    scene.timeline_markers.remove(next(m for m in scene.timeline_markers
                                       if m.name == motion_events.marker_name("hip2_cross")))
    bpy.ops.ingress.sync_events_from_markers()
    frames = library.event_frames(action)
    assert frames["foot1_land"] is None and frames["hip2_cross"] == detected["foot1_off"] - 5
    assert "E3 first foot lands on floor: missing" in action.ingress.problems
    # deleting a marker makes its event missing; editing the value moves the marker
    items = {e.name: e for e in action.ingress.events}
    items["foot2_off"].frame = detected["foot2_off"] + 2
    e6 = next(m.frame for m in scene.timeline_markers if m.name.startswith("E6"))
    assert e6 == detected["foot2_off"] + 3
    # re-detect restores detection and the markers
    bpy.ops.ingress.redetect_events()
    assert library.event_frames(action) == detected
    assert action.ingress.problems == ""
    markers = sorted(m.name for m in scene.timeline_markers)
    assert markers == sorted(motion_events.marker_name(e) for e in EVENTS)
    # user markers are left alone
    scene.timeline_markers.new("my note", frame=3)
    motion_events.sync_markers_from_events(scene)
    assert "my note" in {m.name for m in scene.timeline_markers}


@needs_samples
def test_switching_the_active_motion(library, fresh_scene, cmu_path):
    scene = fresh_scene
    sample, cmu = library_import.import_motions(scene, [str(CLIPS[0]), str(cmu_path)])
    lib = scene.ingress.library
    lib.active_index = bpy.data.actions.find(sample.name)  # what the sidebar list does
    assert lib.active_action == sample and scene.render.fps == 60
    frames = {m.name: m.frame for m in scene.timeline_markers}
    assert frames[motion_events.marker_name("foot1_off")] == library.event_frames(sample)["foot1_off"] + 1
    assert not sample.ingress.armature.hide_viewport and cmu.ingress.armature.hide_viewport
    bpy.ops.ingress.set_active_motion(action=cmu.name)
    assert lib.active_action == cmu and scene.render.fps == 120
    # only the active motion's armature is shown
    assert sample.ingress.armature.hide_viewport and sample.ingress.armature.hide_render
    assert not cmu.ingress.armature.hide_viewport and not cmu.ingress.armature.hide_render
    names = {m.name for m in scene.timeline_markers}
    assert motion_events.marker_name("foot1_land") not in names  # missing events get no marker


# The operator -------------------------------------------------------------------------------------------

def test_import_operator(library, fresh_scene, tmp_path):
    for name in ("one.bvh", "two.bvh"):
        fx.write(tmp_path / name, fx.person_bvh())
    result = bpy.ops.ingress.import_motions(directory=str(tmp_path), files=[{"name": "one.bvh"}],
                                            unit="cm", up_axis="Y", layout_choice="car2_wagon",
                                            strategy="A_head_first")
    assert result == {"FINISHED"}
    (action,) = library.library_actions()
    assert action.ingress.layout_name == "car2_wagon" and action.ingress.strategy == "A_head_first"
    result = bpy.ops.ingress.import_motions(directory=str(tmp_path), whole_folder=True)
    assert result == {"FINISHED"}
    assert len(library.library_actions()) == 3
    bpy.ops.ingress.remove_motion()
    assert len(library.library_actions()) == 2


# Bad input ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", sorted(fx.BAD_FILES))
def test_bad_file_leaves_everything_unchanged(library, fresh_scene, tmp_path, case):
    good = fx.write(tmp_path / "good.bvh", fx.person_bvh())
    (kept,) = library_import.import_motions(fresh_scene, [str(good)])  # a library with one motion
    before = _counts()
    events_before = library.event_frames(kept)
    bad, phrase = fx.write_bad(tmp_path / "bad", case)
    fx.write(tmp_path / "bad" / "a_good_one.bvh", fx.person_bvh())  # sorted before the bad file
    for paths in ([str(bad)], [str(good), str(bad)], [str(bad.parent)]):
        with pytest.raises(library.LibraryError) as info:
            library_import.import_motions(fresh_scene, paths)
        assert str(info.value).startswith(f"{bad.name}: ") and phrase in str(info.value)
        assert _counts() == before
        assert library.event_frames(kept) == events_before
    with pytest.raises(RuntimeError) as info:  # the operator reports the same message
        bpy.ops.ingress.import_motions(directory=str(bad.parent), files=[{"name": bad.name}])
    assert bad.name in str(info.value)
    assert _counts() == before


def test_empty_folder_and_missing_file(library, fresh_scene, tmp_path):
    before = _counts()
    empty = tmp_path / "nothing_here"
    empty.mkdir()
    with pytest.raises(library.LibraryError, match="nothing_here: folder has no .bvh/.c3d files"):
        library_import.import_motions(fresh_scene, [str(empty)])
    with pytest.raises(library.LibraryError, match="gone.bvh: file not found"):
        library_import.import_motions(fresh_scene, [str(tmp_path / "gone.bvh")])
    assert _counts() == before


# UI ----------------------------------------------------------------------------------------------------

class _Layout:
    """Stands in for a UILayout in background mode: accepts the calls, checks that props exist."""

    use_property_split = False
    use_property_decorate = False
    alignment = "EXPAND"
    enabled = True

    def __init__(self, calls: list):
        self.calls = calls

    def __getattr__(self, name):
        def call(*args, **kwargs):
            self.calls.append((name, args, kwargs))
            if name == "prop":
                data, prop = args[0], args[1]
                assert prop in data.bl_rna.properties, f"no property {prop!r} on {data}"
            if name == "template_list":
                assert hasattr(args[4], args[5])
            if name == "operator":
                module, op = args[0].split(".")
                assert hasattr(bpy.types, f"{module.upper()}_OT_{op}"), args[0]
            return _Layout(self.calls)

        return call


def test_panels_and_list_draw(library, fresh_scene, cmu_path):
    from ingress_addon.blender import ui_library

    (action,) = library_import.import_motions(fresh_scene, [str(cmu_path)])
    context = bpy.context
    for panel_cls in (ui_library.INGRESS_PT_library, ui_library.INGRESS_PT_events):
        assert panel_cls.poll(context)
        calls: list = []
        panel_cls.draw(type("P", (), {"layout": _Layout(calls)})(), context)
        assert calls
        labels = " ".join(str(kw.get("text", "")) for _, _, kw in calls)
        if panel_cls is ui_library.INGRESS_PT_events:
            assert "first foot lands on floor" in labels.lower() or "missing" in labels
    ul = ui_library.INGRESS_UL_motions
    fake = type("U", (), {"filter_name": "", "use_filter_invert": False, "bitflag_filter_item": 1 << 30})()
    flags, order = ul.filter_items(fake, context, bpy.data, "actions")
    assert sum(1 for f in flags if f) == 1 and order == []
    calls = []
    ul.draw_item(None, context, _Layout(calls), bpy.data, action, 0, None, "", 0)
    assert any(kw.get("icon") == "ERROR" for _, _, kw in calls)  # the CMU run is flagged


def test_unregister_removes_handlers_and_properties(library, fresh_scene):
    import ingress_addon

    handlers = [(name, fn) for name, fn in motion_events._HANDLERS]
    assert all(fn in getattr(bpy.app.handlers, name) for name, fn in handlers)
    assert hasattr(bpy.types.Action, "ingress")
    ingress_addon.unregister()
    try:
        assert not any(fn in getattr(bpy.app.handlers, name) for name, fn in handlers)
        assert not hasattr(bpy.types.Action, "ingress")
        assert not bpy.app.timers.is_registered(motion_events._marker_timer)
        assert not [n for n in dir(bpy.types) if n.startswith(("INGRESS_UL_motions", "INGRESS_PT_library",
                                                                  "INGRESS_PG_motion", "INGRESS_OT_import"))]
    finally:
        ingress_addon.register()
    assert all(fn in getattr(bpy.app.handlers, name) for name, fn in handlers)


def test_a_failure_inside_blender_rolls_everything_back(library, fresh_scene, tmp_path, monkeypatch):
    a = fx.write(tmp_path / "a.bvh", fx.person_bvh())
    b = fx.write(tmp_path / "b.bvh", fx.person_bvh(frames=30))
    c = fx.write(tmp_path / "c.bvh", fx.person_bvh(frames=20))
    (first,) = library_import.import_motions(fresh_scene, [str(a)])
    rig = first.ingress.armature
    before = _counts()
    real = library_import._import_one
    calls = []

    def flaky(context, capture):
        calls.append(capture.file_name)
        if capture.file_name == "c.bvh":
            raise library.LibraryError("c.bvh: Blender's BVH importer failed (simulated)")
        return real(context, capture)

    monkeypatch.setattr(library_import, "_import_one", flaky)
    with pytest.raises(library.LibraryError, match="simulated"):
        library_import.import_motions(fresh_scene, [str(b), str(c)])
    assert calls == ["b.bvh", "c.bvh"]
    assert _counts() == before
    assert rig.animation_data.action == first  # b.bvh had been put on the shared armature: undone
    assert [x.name for x in library.library_actions()] == [first.name]


@needs_samples
def test_per_motion_offset_moves_the_motion_and_its_events(library, fresh_scene):
    (action,) = library_import.import_motions(fresh_scene, [str(CLIPS[2])])
    before = library.event_frames(action)
    assert library.motion_offset(action).is_zero
    bpy.ops.ingress.set_motion_offset(offset=(0.0, -0.25, 0.0), yaw=0.0)
    assert library.motion_offset(action).y == pytest.approx(-0.25)
    core = load_capture(action.ingress.source_file, offset=(0.0, -0.25, 0.0)).motion
    assert np.abs(motion_read.motion_positions(action).positions - core.positions).max() < 1e-4
    ob = action.ingress.armature
    assert ob.matrix_world.translation.y == pytest.approx(-0.25, abs=1e-6)
    after = library.event_frames(action)
    # 25 cm further from the door: the plane is crossed later (the car floor is missed -> flagged)
    assert after["ankle1_cross"] > before["ankle1_cross"] and after["hip1_cross"] > before["hip1_cross"]
    marker = next(m for m in fresh_scene.timeline_markers if m.name.startswith("E4"))
    assert marker.frame == after["hip1_cross"] + 1
    active_motion.set_motion_offset(action, None)
    assert library.event_frames(action) == before
