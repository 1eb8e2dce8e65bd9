"""Blender's own BVH importer reads the sample data: skeleton, frame rate and positions intact.

Imports a few sample_data clips with `bpy.ops.import_anim.bvh` (defaults: axis_forward='-Z',
axis_up='Y', global_scale=1, so the file's Y-up centimetres become Blender Z-up with world = add-on
frame x 100) and checks the bone names and count, the frame rate (update_scene_fps) and frame
range, and the world position of joints against the sidecar-consistent FK of the file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import addon_utils  # noqa: E402  (Blender module)

from ingress_addon.core.body.skeleton import CMU_NAMES  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "sample_data"
INDEX = json.loads((DATA / "index.json").read_text())
PICK = [
    INDEX["clips"][0]["name"],
    INDEX["clips"][len(INDEX["clips"]) // 2 + 1]["name"],
    INDEX["clips"][-1]["name"],
]


def _file_world(path: Path) -> dict[str, np.ndarray]:
    """FK of the file with the test module of tests/core (metres, add-on frame)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("tsd", ROOT / "tests" / "core" / "test_sample_data.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.read_bvh_small(path)["world"]


@pytest.mark.parametrize("name", PICK)
def test_import_with_blender_bvh_importer(name):
    addon_utils.enable("io_anim_bvh", default_set=True)
    path = DATA / "clips" / f"{name}.bvh"
    side = json.loads((DATA / "clips" / f"{name}.json").read_text())
    res = bpy.ops.import_anim.bvh(filepath=str(path), update_scene_fps=True, update_scene_duration=True)
    assert res == {"FINISHED"}
    arm = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    assert len(arm) == 1
    arm = arm[0]
    bones = {b.name for b in arm.data.bones}
    expected = set(CMU_NAMES.values())
    assert bones == expected, (sorted(bones - expected), sorted(expected - bones))
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    assert abs(fps - side["fps"]) < 1e-3, fps
    action = arm.animation_data.action
    f0, f1 = action.frame_range
    assert int(round(f1 - f0)) + 1 == side["frames"], (f0, f1, side["frames"])
    world = _file_world(path)
    start = int(round(f0))
    for frame_idx in (0, side["events"]["hip1_cross"], side["frames"] - 1):
        scene.frame_set(start + frame_idx)
        bpy.context.view_layer.update()
        for joint in ("Hips", "LeftFoot", "RightToeBase", "Head"):
            head = arm.matrix_world @ arm.pose.bones[joint].head
            got = np.array(head) / 100.0  # Blender units are file centimetres
            want = world[joint][frame_idx]
            assert np.abs(got - want).max() < 1e-3, (joint, frame_idx, got, want)
    # head_top is the Head bone's tail (End Site)
    scene.frame_set(start)
    tail = np.array(arm.matrix_world @ arm.pose.bones["Head"].tail) / 100.0
    assert np.abs(tail - world["Head/end"][0]).max() < 1e-3
