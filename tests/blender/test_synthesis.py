"""Synthesis onto rigs on the real bpy: the manikin, a CMU-named and a Mixamo-named armature.

Blender's own evaluation (frame_set + pose bone heads) of the written action must put every mapped
joint within 1 mm of the synthesised position; bad targets are refused and leave actions alone."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
import pytest
from _rig_pose import blender_positions

from ingress_addon.core.car.layout import PRESETS
from ingress_addon.core.io.capture import load_capture
from ingress_addon.core.synthesis.synthesizer import exemplar_from_motion, synthesize_weighted

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"


@pytest.fixture(scope="module")
def exemplars():
    out = []
    for f in sorted(CLIPS.glob("*.bvh"))[::16]:
        c = load_capture(f, detect=False)
        out.append(exemplar_from_motion(c.motion, c.sidecar["events"], c.layout, motion_id=c.file_name,
                                        stature=c.sidecar["subject"]["stature"]))
    return out


def _check(rig, exemplars):
    from ingress_addon.blender import rig_writer

    res = synthesize_weighted(exemplars, np.ones(len(exemplars)), rig.target, PRESETS["car1_small_wagon"])
    action = rig_writer.write_action(rig, res.motion.positions, "Synth test")
    frames = np.arange(1, res.motion.frames + 1, 9)
    got = blender_positions(rig, frames)
    err = np.linalg.norm(got - res.motion.positions[frames - 1], axis=-1)
    assert err.max() < 1e-3, f"{rig.ob.name}: FK error {err.max() * 1000:.2f} mm"
    # rewriting reuses the action (interactive updates)
    again = rig_writer.write_action(rig, res.motion.positions, "Synth again", action=action)
    assert again == action and action.name == "Synth again"


def test_manikin_fk(exemplars):
    from ingress_addon.blender import manikin, rig_writer

    ob = manikin.build_manikin(bpy.context.scene, 1.70, "female", 50)
    assert len([c for c in ob.children if c.type == "MESH"]) >= 17
    rig = rig_writer.rig_target(ob, 1.70)
    assert rig.target.stature == pytest.approx(1.70)
    _check(rig, exemplars)


def test_cmu_armature_fk(exemplars):
    from ingress_addon.blender import library_import, rig_writer

    action = library_import.import_motions(bpy.context.scene, [str(sorted(CLIPS.glob("*.bvh"))[0])])[0]
    rig = rig_writer.rig_target(action.ingress.armature)
    assert rig.joints["pelvis"] == "Hips"
    _check(rig, exemplars)


def test_mixamo_armature_fk(tmp_path, exemplars):
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import bvh_fixtures

    from ingress_addon.blender import library_import, rig_writer

    path = bvh_fixtures.write(tmp_path / "mixamo.bvh", bvh_fixtures.person_bvh(scheme="mixamo"))
    library_import._enable_bvh_importer()
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=0.01, rotate_mode="NATIVE")
    ob = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    rig = rig_writer.rig_target(ob)
    assert rig.joints["pelvis"] == "mixamorig:Hips"
    _check(rig, exemplars)


def test_rig_without_mapped_joints_is_refused(tmp_path):
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import bvh_fixtures

    from ingress_addon.blender import library_import, rig_writer

    path = bvh_fixtures.write(tmp_path / "noarms.bvh", bvh_fixtures.person_bvh(
        drop={"LeftArm", "LeftForeArm", "LeftHand", "RightArm", "RightForeArm", "RightHand"}))
    library_import._enable_bvh_importer()
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=0.01, rotate_mode="NATIVE")
    ob = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    before = ob.animation_data.action
    with pytest.raises(rig_writer.RigError, match="no bone for"):
        rig_writer.rig_target(ob)
    assert ob.animation_data.action == before


def test_untrained_map_is_refused():
    from ingress_addon.blender import ops_synthesis

    actions = set(bpy.data.actions)
    with pytest.raises(ops_synthesis.SynthesisSceneError, match="no motion map"):
        ops_synthesis.synthesize_scene(bpy.context.scene)
    assert set(bpy.data.actions) == actions
    assert bpy.ops.ingress.synthesize.poll() is False


# ------------------------------------------------------------------------------------------
# the scene path: operator + undo, the live listener, an armature target, bad input, round trips
# ------------------------------------------------------------------------------------------

TRAIN = ["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
         "car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1"]


@pytest.fixture
def trained_scene():
    from ingress_addon.blender import library_import, map_model

    actions = library_import.import_motions(bpy.context.scene, [str(CLIPS / f"{s}.bvh") for s in TRAIN])
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    return map_model.load_map(bpy.context.scene), actions


def _synth_state(scene):
    from ingress_addon.blender import compat, ops_synthesis

    name = ops_synthesis.settings(scene).last_action
    action = bpy.data.actions.get(name)
    fcurves = compat.action_fcurves(action) if action is not None else []
    keys = [tuple(k.co[1] for k in fc.keyframe_points[:40]) for fc in fcurves[:6]]
    return name, keys


def test_synthesise_operator_undo_restores_the_previous_action(trained_scene):
    from ingress_addon.blender import map_model, ops_synthesis
    from ingress_addon.core.synthesis.synthesizer import point_name

    mmap, _ = trained_scene
    scene = bpy.context.scene
    ops_synthesis.settings(scene).live = False
    p1, p2 = tuple(mmap.latent[0]), tuple(mmap.latent[2])
    map_model.set_point(scene, p1)
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.ingress.synthesize("EXEC_DEFAULT", True) == {"FINISHED"}
    first = _synth_state(bpy.context.scene)
    assert first[0] == point_name(p1) and first[1]
    map_model.set_point(bpy.context.scene, p2)
    assert bpy.ops.ingress.synthesize("EXEC_DEFAULT", True) == {"FINISHED"}
    second = _synth_state(bpy.context.scene)
    assert second[0] == point_name(p2) and second[1] != first[1]
    bpy.ops.ed.undo()
    assert _synth_state(bpy.context.scene) == first


def test_moving_the_point_resynthesises_live(trained_scene):
    """The map point's listener (what a drag, a typed point or Go to Group Centre fire) rewrites the
    same action for the new point; with Live off it leaves it alone."""
    from ingress_addon.blender import map_model, ops_synthesis
    from ingress_addon.core.synthesis.synthesizer import point_name

    mmap, _ = trained_scene
    scene = bpy.context.scene
    group = ops_synthesis.settings(scene)
    group.live = True
    map_model.set_point(scene, tuple(mmap.latent[1]))  # the property update calls the listener
    assert group.last_action == point_name(mmap.latent[1])
    action = bpy.data.actions[group.last_action]
    ops_synthesis._on_point(scene, tuple(mmap.latent[3]))
    assert group.last_action == point_name(mmap.latent[3]) and action.name == group.last_action
    assert len([a for a in bpy.data.actions if a.get(ops_synthesis.SYNTH_PROP)]) == 1
    group.live = False
    ops_synthesis._on_point(scene, tuple(mmap.latent[0]))
    assert group.last_action == point_name(mmap.latent[3])


def test_synthesise_onto_a_cmu_armature_target(trained_scene):
    from ingress_addon.blender import ops_synthesis, rig_writer

    _, actions = trained_scene
    scene = bpy.context.scene
    group = ops_synthesis.settings(scene)
    group.live = False
    rig_ob = actions[0].ingress.armature
    library_action = actions[0]
    group.target = "ARMATURE"
    group.armature = rig_ob
    result = ops_synthesis.synthesize_scene(scene, (0.0, 0.0))
    written = rig_ob.animation_data.action
    assert written.get(ops_synthesis.SYNTH_PROP) and written != library_action
    assert library_action.name in bpy.data.actions  # the library's own action is kept
    rig = rig_writer.rig_target(rig_ob)
    frames = np.arange(1, result.motion.frames + 1, 25)
    err = np.linalg.norm(blender_positions(rig, frames) - result.motion.positions[frames - 1], axis=-1)
    assert err.max() < 1e-3


def test_far_point_warns_and_stale_map_is_refused(trained_scene):
    from ingress_addon.blender import library, motion_events, ops_synthesis

    _, actions = trained_scene
    scene = bpy.context.scene
    group = ops_synthesis.settings(scene)
    group.live = False
    result = ops_synthesis.synthesize_scene(scene, (40.0, -40.0))
    assert any("far from the data" in w and "variance" in w for w in result.warnings)
    assert group.variance > 0.0 and group.certainty < 0.5 and "far from the data" in group.last_message
    before = {a.name: a for a in bpy.data.actions}
    synth_name = group.last_action
    ev = library.event_frames(actions[0])
    motion_events.set_event(actions[0], "foot1_off", ev["foot1_off"] + 3)
    with pytest.raises(ops_synthesis.SynthesisSceneError, match="out of date"):
        ops_synthesis.synthesize_scene(scene, (0.0, 0.0))
    assert {a.name: a for a in bpy.data.actions} == before and group.last_action == synth_name
    with pytest.raises(RuntimeError, match="out of date"):  # the operator reports it as an error
        bpy.ops.ingress.synthesize("EXEC_DEFAULT")
    assert {a.name: a for a in bpy.data.actions} == before


def test_infeasible_layout_leads_the_sidebar_message(trained_scene):
    """A 1.95 m manikin under a roof 0.63 m over the cushion: the synthesis says it is infeasible
    (the sidebar's message starts with it, the operator reports it) instead of showing a clearance."""
    from dataclasses import replace

    from ingress_addon.blender import ops_synthesis, props

    scene = bpy.context.scene
    group = ops_synthesis.settings(scene)
    group.live = False
    group.target = "MANIKIN"
    group.use_percentile = False
    group.stature = 1.95
    props.store_layout(scene, replace(PRESETS["car1_small_wagon"], name="too low", d=0.75, headliner=0.0))
    result = ops_synthesis.synthesize_scene(scene, (0.0, 0.0))
    assert not result.feasible
    assert group.last_message.startswith("infeasible: the head cannot fit under the roof")


def test_exported_bvh_reimports_with_its_events(tmp_path, exemplars):
    from ingress_addon.blender import library, library_import
    from ingress_addon.core.body.manikin import Manikin
    from ingress_addon.core.io.bvh_export import synthesis_sidecar as sidecar
    from ingress_addon.core.io.bvh_export import write_bvh

    target = Manikin.from_stature(1.68)
    layout = PRESETS["car2_wagon"]
    res = synthesize_weighted(exemplars, np.ones(len(exemplars)), target, layout)
    path = write_bvh(tmp_path / "synth.bvh", res.motion.positions, res.motion.fps, target,
                     sidecar(res, target, layout, (0.0, 0.0)))
    action = library_import.import_motions(bpy.context.scene, [str(path)], events="sidecar")[0]
    assert library.event_frames(action) == res.event_frames
    assert action.ingress.layout_name == layout.name
    with pytest.raises(library.LibraryError, match="events must be one of"):
        library_import.import_motions(bpy.context.scene, [str(path)], events="markers")


def test_cli_synthesize_writes_a_blend(tmp_path):
    from ingress_addon import cli

    model = tmp_path / "map.json"
    files = [str(CLIPS / f"{s}.bvh") for s in TRAIN]
    assert cli.main(["train", *files, "--out", str(model), "--events", "sidecar", "--quiet"]) == 0
    out = tmp_path / "s.blend"
    assert cli.main(["synthesize", str(model), "--point", "0.1,-0.2", "--stature", "1.60", "--out",
                     str(out), "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.json", "s.blend"]  # no temporary or backup
    bpy.ops.wm.open_mainfile(filepath=str(out))
    synth = [a for a in bpy.data.actions if a.get("ingress_synthesis")]
    assert len(synth) == 1 and synth[0].name.startswith("Synth")
    assert len(bpy.context.scene.timeline_markers) == 8
    assert any(o.type == "ARMATURE" for o in bpy.data.objects)
    # the mock-up of the scene's layout is in the file, every part core.car.mockup makes for it
    # (the manikin's meshes alone satisfied the old "or len(meshes) > 5")
    from ingress_addon.blender import props
    from ingress_addon.core.car.mockup import build_parts

    names = {o.name for o in bpy.data.objects}
    parts = [p.name for p in build_parts(props.layout_from_scene(bpy.context.scene))]
    assert "seat_cushion" in parts and all(f"IngressMockup.{p}" in names for p in parts), sorted(names)


def test_sidebar_ranges_are_the_limits_table():
    """The sidebar offers what the commands accept (core.limits): no stature the CLI would refuse."""
    from ingress_addon.blender import ops_review, ops_synthesis
    from ingress_addon.core import limits

    rna = ops_synthesis.settings(bpy.context.scene).bl_rna.properties
    assert (rna["stature"].hard_min, rna["stature"].hard_max) == pytest.approx(
        (limits.STATURE.lo, limits.STATURE.hi))
    assert (rna["percentile"].hard_min, rna["percentile"].hard_max) == pytest.approx(
        (limits.PERCENTILE.lo, limits.PERCENTILE.hi))
    margin = ops_review.settings(bpy.context.scene).bl_rna.properties["margin"]
    assert (margin.hard_min, margin.hard_max) == pytest.approx((limits.MARGIN.lo, limits.MARGIN.hi))
    s = ops_synthesis.settings(bpy.context.scene)
    old = s.stature
    s.stature = 0.5  # Blender clamps to the table's range
    assert s.stature == pytest.approx(limits.STATURE.lo)
    s.stature = old
