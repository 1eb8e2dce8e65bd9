"""The core forward kinematics against Blender's own evaluation of the same clip.

A real CMU clip (31 joints, Y up, CMU units) is imported; at several frames, after
`scene.frame_set`, every pose bone's head and tail (what Blender's depsgraph computed) must equal
the core's FK twice over: from the action's F-curves (motion_read.pose_points, what the map reads) and
from the BVH file itself (core/io/bvh.py through core/io/units.py, what `train` reads).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ingress_addon.core.io.capture import load_capture

pytestmark = pytest.mark.usefixtures("addon")


def test_core_fk_equals_blender_pose_bones(fresh_scene, cmu_clip_path):
    from ingress_addon.blender import library_import, motion_read

    scene = fresh_scene
    (action,) = library_import.import_motions(scene, [str(cmu_clip_path)])
    ob = action.ingress.armature
    frames = np.array([0, 37, 105, 170, 209])
    from_curves = motion_read.pose_points(ob, action, 1.0 + frames)
    capture = load_capture(cmu_clip_path)
    mapping = json.loads(action.ingress.mapping_json)["joints"]
    m = np.array(ob.matrix_world)
    worst_curves = worst_file = 0.0
    for k, frame in enumerate(frames):
        scene.frame_set(int(1 + frame))
        for pb in ob.pose.bones:
            for key, point in ((pb.name, pb.head), (pb.name + " (end)", pb.tail)):
                worst_curves = max(worst_curves, float(np.abs(np.array(point) - from_curves[key][k]).max()))
        for joint, name in mapping.items():
            pb = ob.pose.bones[name.replace(" (end)", "")]
            local = pb.tail if name.endswith(" (end)") else pb.head
            world = (m @ np.array([*local, 1.0]))[:3]
            ji = capture.motion.joints.index(joint)
            worst_file = max(worst_file, float(np.abs(world - capture.motion.positions[frame, ji]).max()))
    print(f"core FK vs Blender pose bones: F-curves {worst_curves:.2e} m, BVH file {worst_file:.2e} m")
    assert len(ob.pose.bones) == 31
    assert worst_curves < 1e-5
    assert worst_file < 1e-4
