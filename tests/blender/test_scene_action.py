"""C3D trials and scene actions into the library with the real bpy: a Plug-in Gait trial and a
second vendor's trial from the sidebar operator, and motions exported with Blender's own FBX and
glTF exporters, imported with Blender's importers and added with "Add Scene Action"."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import addon_utils
import bpy
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import c3d_fixtures as cf  # noqa: E402

from ingress_addon.blender import active_motion, library_import, motion_read  # noqa: E402
from ingress_addon.core.body.skeleton import EVENTS, JOINTS  # noqa: E402

pytestmark = pytest.mark.usefixtures("addon")

REPO = Path(__file__).resolve().parents[2]
C3D = REPO / "tests" / "data" / "c3d"
CLIP = REPO / "sample_data" / "clips" / "car1_small_wagon_A_head_first_F05_t0.bvh"


@pytest.fixture
def library():
    from ingress_addon.blender import library

    return library


def _counts() -> dict[str, int]:
    return {"objects": len(bpy.data.objects), "armatures": len(bpy.data.armatures),
            "actions": len(bpy.data.actions)}


def _joints(library, action) -> np.ndarray:
    m = motion_read.motion_positions(action)
    return np.stack([m.positions[:, m.joints.index(j)] for j in JOINTS if j != "head_top"], axis=1)


@pytest.mark.parametrize("name, marker_set", [("RoboStatic.c3d", "Plug-in Gait"),
                                               ("Qualisys.c3d", "ISB anatomical")])
def test_c3d_import_operator(library, name, marker_set):
    result = bpy.ops.ingress.import_motions(filepath=str(C3D / name), files=[{"name": name}],
                                            directory=str(C3D))
    assert result == {"FINISHED"}
    (action,) = library.library_actions()
    info = json.loads(action[library.SOURCE_PROP])
    assert info["marker_set"] == marker_set and "hip" in info["methods"]
    core = __import__("ingress_addon.core.io.capture", fromlist=["load_capture"]).load_capture(C3D / name)
    motion = motion_read.motion_positions(action)
    assert motion.positions.shape[0] == core.motion.positions.shape[0]
    k = [core.motion.joints.index(j) for j in motion.joints]
    assert np.max(np.abs(motion.positions - core.motion.positions[:, k])) < 1e-3
    assert set(library.event_frames(action)) == set(EVENTS)
    from _uilayout import draw_panel, operators, texts

    from ingress_addon.blender import ui_library

    calls = draw_panel(ui_library.INGRESS_PT_library)
    shown = " ".join(texts(calls))
    assert f"C3D: {marker_set} markers" in shown and "hip: " in shown
    assert "ingress.add_scene_action" in operators(calls)


def test_bad_c3d_leaves_scene_unchanged(library, tmp_path):
    bad = tmp_path / "cut.c3d"
    bad.write_bytes((C3D / "Qualisys.c3d").read_bytes()[:50_000])
    before = _counts()
    with pytest.raises(RuntimeError, match=r"cut\.c3d: truncated: 340 frames announced"):
        bpy.ops.ingress.import_motions(filepath=str(bad), files=[{"name": bad.name}], directory=str(tmp_path))
    assert _counts() == before


def _library_motion(library):
    (action,) = library_import.import_motions(bpy.context, [CLIP])
    return action, action.ingress.armature


def _select_only(ob) -> None:
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob


def _round_trip(library, tmp_path, fmt: str):
    original, rig = _library_motion(library)
    active_motion.set_active_motion(bpy.context.scene, original)
    _select_only(rig)
    before = set(bpy.data.objects)
    if fmt == "fbx":
        addon_utils.enable("io_scene_fbx", default_set=True)
        path = tmp_path / "motion.fbx"
        bpy.ops.export_scene.fbx(filepath=str(path), use_selection=True, object_types={"ARMATURE"},
                                 bake_anim=True, add_leaf_bones=False, bake_anim_use_all_actions=False,
                                 bake_anim_use_nla_strips=False)
        bpy.ops.import_scene.fbx(filepath=str(path))
    else:
        addon_utils.enable("io_scene_gltf2", default_set=True)
        path = tmp_path / "motion.glb"
        bpy.ops.export_scene.gltf(filepath=str(path), use_selection=True, export_format="GLB",
                                  export_animations=True)
        bpy.ops.import_scene.gltf(filepath=str(path))
    imported = [o for o in set(bpy.data.objects) - before if o.type == "ARMATURE"]
    assert len(imported) == 1
    _select_only(imported[0])
    return original, imported[0]


@pytest.mark.parametrize("fmt", ["fbx", "gltf"])
def test_exported_motion_comes_back(library, tmp_path, fmt):
    original, ob = _round_trip(library, tmp_path, fmt)
    result = bpy.ops.ingress.add_scene_action(strategy="A_head_first", subject="F05")
    assert result == {"FINISHED"}
    added = [a for a in library.library_actions() if a != original]
    assert len(added) == 1
    new = added[0]
    assert new.ingress.strategy == "A_head_first" and new.ingress.subject == "F05"
    a, b = _joints(library, original), _joints(library, new)
    n = min(len(a), len(b))
    err = np.linalg.norm(a[:n] - b[:n], axis=-1) * 1000.0
    print(f"{fmt} round trip: joints median {np.median(err):.2f} mm, max {err.max():.2f} mm over {n} frames")
    assert abs(len(a) - len(b)) <= 1
    assert np.median(err) < 2.0 and err.max() < 10.0
    ev_a, ev_b = library.event_frames(original), library.event_frames(new)
    assert all(ev_a[e] is not None and ev_b[e] is not None and abs(ev_a[e] - ev_b[e]) <= 1 for e in EVENTS), \
        (ev_a, ev_b)


def test_scene_action_refusals(library):
    before = _counts()
    arm = bpy.data.armatures.new("Bare")
    ob = bpy.data.objects.new("Bare", arm)
    bpy.context.scene.collection.objects.link(ob)
    _select_only(ob)
    bpy.ops.object.mode_set(mode="EDIT")
    bone = arm.edit_bones.new("Stick")
    bone.tail = (0.0, 0.0, 1.0)
    bpy.ops.object.mode_set(mode="OBJECT")
    ob.animation_data_create()
    ob.animation_data.action = bpy.data.actions.new("Empty")
    counts = _counts()
    with pytest.raises(library.LibraryError, match="Bare: action 'Empty' has no keys"):
        from ingress_addon.blender.ops_scene_action import add_scene_actions

        add_scene_actions(bpy.context, [ob])
    ob.pose.bones["Stick"].keyframe_insert("location", frame=1)
    ob.pose.bones["Stick"].keyframe_insert("location", frame=5)
    with pytest.raises(library.LibraryError, match="Bare: no joint found for spine, chest"):
        add_scene_actions(bpy.context, [ob])
    assert _counts() == counts and not library.library_actions()
    assert before["objects"] + 1 == counts["objects"]


def test_bone_constraints_are_evaluated(library, tmp_path):
    """A Copy Location (with offset) on the root bone moves the evaluated pose but no F-curve:
    the added motion follows the evaluated pose."""
    original, ob = _round_trip(library, tmp_path, "gltf")
    root = next(b for b in ob.data.bones if b.parent is None)
    target = bpy.data.objects.new("Shift", None)
    bpy.context.scene.collection.objects.link(target)
    target.location = (0.25, 0.0, 0.0)
    con = ob.pose.bones[root.name].constraints.new("COPY_LOCATION")
    con.target, con.use_offset = target, True
    con.target_space = con.owner_space = "WORLD"
    _select_only(ob)
    from ingress_addon.blender.ops_scene_action import add_scene_actions

    (new,) = add_scene_actions(bpy.context, [ob])
    info = json.loads(new[library.SOURCE_PROP])
    assert "bone constraints included" in info["methods"]["joints"]
    a, b = _joints(library, original), _joints(library, new)
    n = min(len(a), len(b))
    shift = b[:n] - a[:n]
    assert np.allclose(np.median(shift.reshape(-1, 3), axis=0), (0.25, 0.0, 0.0), atol=0.002)


@pytest.fixture(scope="module")
def small_model(tmp_path_factory) -> Path:
    from ingress_addon import cli

    files = sorted((REPO / "sample_data" / "clips").glob("car[13]_*_M50_t0.bvh"))
    model = tmp_path_factory.mktemp("model") / "model.json"
    assert cli.main(["train", *map(str, files), "--out", str(model), "--quiet"]) == 0
    return model


@pytest.mark.parametrize("ext, importer", [(".fbx", "fbx"), (".glb", "gltf")])
def test_synthesis_exported_and_reimported(library, small_model, tmp_path, ext, importer):
    from ingress_addon import cli
    from ingress_addon.core.io.capture import load_capture

    args = ["synthesize", str(small_model), "--group", "A_head_first", "--stature", "1.70", "--quiet"]
    assert cli.main([*args, "--out", str(tmp_path / "s.bvh")]) == 0
    before = _counts()
    scenes = len(bpy.data.scenes)
    out = tmp_path / f"s{ext}"
    assert cli.main([*args, "--out", str(out)]) == 0
    assert out.is_file() and _counts() == before and len(bpy.data.scenes) == scenes  # scratch removed
    side = json.loads(out.with_suffix(".json").read_text())
    assert set(side["events"]) == set(EVENTS)
    if importer == "fbx":
        addon_utils.enable("io_scene_fbx", default_set=True)
        bpy.ops.import_scene.fbx(filepath=str(out))
    else:  # glTF keys are in seconds: its importer makes frames at the scene's rate
        bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = int(side["fps"]), 1.0
        addon_utils.enable("io_scene_gltf2", default_set=True)
        bpy.ops.import_scene.gltf(filepath=str(out))
    (ob,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    _select_only(ob)
    (action,) = bpy.ops.ingress.add_scene_action() and library.library_actions()
    reference = load_capture(tmp_path / "s.bvh", detect=False).motion
    back = motion_read.motion_positions(action)
    k = [reference.joints.index(j) for j in back.joints if j != "head_top"]
    kb = [back.joints.index(j) for j in back.joints if j != "head_top"]
    n = min(reference.frames, back.frames)
    err = np.linalg.norm(back.positions[:n, kb] - reference.positions[:n, k], axis=-1) * 1000.0
    print(f"{ext}: re-imported joints median {np.median(err):.2f} mm, max {err.max():.2f} mm")
    assert np.median(err) < 2.0 and err.max() < 10.0
    frames = library.event_frames(action)
    assert all(frames[e] is not None and abs(frames[e] - side["events"][e]) <= 2 for e in EVENTS), frames


def test_sidebar_export_fbx(library, tmp_path):
    """The sidebar's export writes FBX when the file field says .fbx (the library stays as it was)."""
    from ingress_addon.blender import ops_synthesis

    clips = REPO / "sample_data" / "clips"
    names = ["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
             "car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1"]
    library_import.import_motions(bpy.context.scene, [str(clips / f"{n}.bvh") for n in names])
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    before = _counts()
    out = tmp_path / "sidebar.fbx"
    ops_synthesis.settings(bpy.context.scene).bvh_path = str(out)
    assert bpy.ops.ingress.export_synthesis_bvh() == {"FINISHED"}
    assert out.is_file() and out.with_suffix(".json").is_file() and _counts() == before
    assert out.read_bytes()[:18] == b"Kaydara FBX Binary"


def test_c3d_and_fbx_motions_get_points_on_the_map(library, tmp_path):
    """An ingress as a joint-centre C3D (sidebar import with a marker map) and as an FBX from
    Blender's exporter (Add Scene Action) train into the map with BVH motions: each has a point."""
    from ingress_addon.blender import map_model

    clips = REPO / "sample_data" / "clips"
    names = ["car2_wagon_A_head_first_M50_t0", "car1_small_wagon_B_hips_first_F50_t0",
             "car2_wagon_B_hips_first_M95_t1", "car1_small_wagon_B_hips_first_M50_t0"]
    library_import.import_motions(bpy.context.scene, [str(clips / f"{n}.bvh") for n in names])
    c3d, mmap_text = cf.joint_centre_c3d(tmp_path, "car1_small_wagon_A_head_first_F05_t0", processor="DEC")
    assert bpy.ops.ingress.import_motions(filepath=str(c3d), files=[{"name": c3d.name}],
                                          directory=str(tmp_path), marker_map=mmap_text) == {"FINISHED"}
    from_c3d = bpy.data.actions[c3d.stem]
    assert from_c3d.ingress.strategy == "A_head_first" and not from_c3d.ingress.problems
    bvh = bpy.data.actions[names[0]]
    active_motion.set_active_motion(bpy.context.scene, bvh)
    _select_only(bvh.ingress.armature)
    addon_utils.enable("io_scene_fbx", default_set=True)
    fbx = tmp_path / "take.fbx"
    bpy.ops.export_scene.fbx(filepath=str(fbx), use_selection=True, object_types={"ARMATURE"},
                             bake_anim=True, add_leaf_bones=False, bake_anim_use_all_actions=False,
                             bake_anim_use_nla_strips=False)
    before = set(bpy.data.objects)
    bpy.ops.import_scene.fbx(filepath=str(fbx))
    (ob,) = [o for o in set(bpy.data.objects) - before if o.type == "ARMATURE"]
    _select_only(ob)
    assert bpy.ops.ingress.add_scene_action(strategy="A_head_first", subject="M50") == {"FINISHED"}
    (from_fbx,) = [a for a in library.library_actions() if json.loads(a.get(library.SOURCE_PROP, "{}"))
                   .get("source") == "scene action"]
    assert not from_fbx.ingress.problems
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    mmap = map_model.load_map(bpy.context.scene)
    for action in (from_c3d, from_fbx):
        assert action.name in mmap.ids
        point = mmap.latent[mmap.ids.index(action.name)]
        assert np.all(np.isfinite(point))


def _state(library) -> dict:
    return {"motions": sorted(a.name for a in library.library_actions()), **_counts()}


def test_undo_redo_c3d_import_and_scene_action(library, tmp_path):
    bpy.ops.ed.undo_push(message="initial")
    before = _state(library)
    op = bpy.ops.ingress.import_motions("EXEC_DEFAULT", True, filepath=str(C3D / "Qualisys.c3d"),
                                        files=[{"name": "Qualisys.c3d"}], directory=str(C3D))
    assert op == {"FINISHED"}
    after = _state(library)
    assert after["motions"] == ["Qualisys"]
    bpy.ops.ed.undo()
    assert _state(library) == before
    bpy.ops.ed.redo()
    assert _state(library) == after
    original, ob = _round_trip(library, tmp_path, "gltf")
    bpy.ops.ed.undo_push(message="imported")
    before = _state(library)
    _select_only(bpy.data.objects[ob.name])
    assert bpy.ops.ingress.add_scene_action("EXEC_DEFAULT", True) == {"FINISHED"}
    after = _state(library)
    assert len(after["motions"]) == len(before["motions"]) + 1
    bpy.ops.ed.undo()
    assert _state(library) == before
    bpy.ops.ed.redo()
    assert _state(library) == after


def _rigify_like_rig() -> bpy.types.Object:
    """An armature with Rigify's deform-bone names and parenting (the thighs under ORG-spine, a
    non-deform bone), standing in the canonical rest pose; ORG-spine keyed to walk 1 m along +Y."""
    from ingress_addon.core.body.manikin import rest_pose

    p = {j: rest_pose(1.75)[i] for i, j in enumerate(JOINTS)}
    arm = bpy.data.armatures.new("RigifyLike")
    ob = bpy.data.objects.new("RigifyLike", arm)
    bpy.context.scene.collection.objects.link(ob)
    _select_only(ob)
    bpy.ops.object.mode_set(mode="EDIT")
    eb = arm.edit_bones

    def bone(name, head, tail, parent=None, deform=True):
        b = eb.new(name)
        b.head, b.tail, b.parent, b.use_deform = tuple(head), tuple(tail), parent, deform
        return b

    org = bone("ORG-spine", p["pelvis"], p["spine"], deform=False)
    chain = [p["pelvis"], p["spine"], p["chest"], 0.5 * (p["chest"] + p["neck"]), p["neck"],
             0.5 * (p["neck"] + p["head"]), p["head"], p["head_top"]]
    prev = bone("DEF-spine", chain[0], chain[1], org)
    for k in range(1, 7):
        prev = bone(f"DEF-spine.{k:03d}", chain[k], chain[k + 1], prev)
    spine3 = eb["DEF-spine.003"]
    for s, side in (("l", "L"), ("r", "R")):
        thigh = bone(f"DEF-thigh.{side}", p[f"hip_{s}"], p[f"knee_{s}"], org)
        shin = bone(f"DEF-shin.{side}", p[f"knee_{s}"], p[f"ankle_{s}"], thigh)
        foot = bone(f"DEF-foot.{side}", p[f"ankle_{s}"], p[f"toe_{s}"], shin)
        bone(f"DEF-toe.{side}", p[f"toe_{s}"], p[f"toe_{s}"] + np.array([0.0, -0.05, 0.0]), foot)
        sh = bone(f"DEF-shoulder.{side}", p["neck"], p[f"shoulder_{s}"], spine3)
        upper = bone(f"DEF-upper_arm.{side}", p[f"shoulder_{s}"], p[f"elbow_{s}"], sh)
        fore = bone(f"DEF-forearm.{side}", p[f"elbow_{s}"], p[f"wrist_{s}"], upper)
        hand_tip = p[f"wrist_{s}"] + (p[f"wrist_{s}"] - p[f"elbow_{s}"]) * 0.4
        bone(f"DEF-hand.{side}", p[f"wrist_{s}"], hand_tip, fore)
    bpy.ops.object.mode_set(mode="OBJECT")
    for frame, y in ((1, 0.0), (60, 1.0)):  # the whole rig walks 1 m along +Y (object keys)
        ob.location = (0.0, y, 0.0)
        ob.keyframe_insert("location", frame=frame)
    return ob


def test_rigify_deform_bones_are_mapped(library):
    from ingress_addon.blender.ops_scene_action import RIGIFY_DEF, add_scene_actions

    ob = _rigify_like_rig()
    (action,) = add_scene_actions(bpy.context, [ob])
    mapping = json.loads(action.ingress.mapping_json)
    info = json.loads(action[library.SOURCE_PROP])
    assert info["mapping"]["joints"] == RIGIFY_DEF and info["armature"] == "RigifyLike"
    assert set(mapping["joints"]) == set(JOINTS)
    motion = motion_read.motion_positions(action)
    pelvis = motion.positions[:, motion.joints.index("pelvis")]
    assert np.linalg.norm(pelvis[-1] - pelvis[0]) == pytest.approx(1.0, abs=0.01)


def test_cli_convert_fbx_to_bvh(library, tmp_path):
    """`convert TAKE.fbx --out TAKE.bvh` with bpy: the FBX's armature as a BVH the CLI reads."""
    from ingress_addon import cli
    from ingress_addon.core.io.capture import load_capture

    reference = load_capture(CLIP)
    original, rig = _library_motion(library)
    active_motion.set_active_motion(bpy.context.scene, original)
    _select_only(rig)
    addon_utils.enable("io_scene_fbx", default_set=True)
    fbx = tmp_path / "take.fbx"
    bpy.ops.export_scene.fbx(filepath=str(fbx), use_selection=True, object_types={"ARMATURE"},
                             bake_anim=True, add_leaf_bones=False, bake_anim_use_all_actions=False,
                             bake_anim_use_nla_strips=False)
    out = tmp_path / "take.bvh"
    assert cli.main(["convert", str(fbx), "--out", str(out)]) == 0
    got = load_capture(out)
    n = min(got.motion.frames, reference.motion.frames)
    k = [reference.motion.joints.index(j) for j in got.motion.joints if j != "head_top"]
    kb = [got.motion.joints.index(j) for j in got.motion.joints if j != "head_top"]
    err = np.linalg.norm(got.motion.positions[:n, kb] - reference.motion.positions[:n, k], axis=-1) * 1000
    print(f"convert fbx: {got.motion.fps:g} fps, {got.motion.frames} frames; "
          f"joints median {np.median(err):.2f} mm")
    assert got.motion.fps == reference.motion.fps and abs(got.motion.frames - reference.motion.frames) <= 1
    assert np.median(err) < 2.0
    assert all(abs(got.events.frames[e] - reference.events.frames[e]) <= 1 for e in EVENTS)
    bad = tmp_path / "bad.fbx"
    bad.write_bytes(b"not an fbx at all" * 10)
    assert cli.main(["convert", str(bad), "--out", str(tmp_path / "bad.bvh")]) == 1
    assert not (tmp_path / "bad.bvh").exists()
