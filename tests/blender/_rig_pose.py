"""Joint positions of a written rig as Blender itself evaluates them (frame_set + pose bones)."""

from __future__ import annotations

import bpy
import numpy as np

from ingress_addon.core.body.skeleton import JOINTS


def blender_positions(rig, frames) -> np.ndarray:
    """(len(frames), joints, 3) world positions of the canonical joints of a rig_writer target.

    A joint mapped to "<bone> (end)" is that bone's tail (an end site such as the head top).
    """
    scene = bpy.context.scene
    ob = rig.ob
    out = []
    for f in frames:
        scene.frame_set(int(f))
        row = []
        for j in JOINTS:
            name = rig.joints[j]
            if name.endswith(" (end)"):
                row.append(ob.matrix_world @ ob.pose.bones[name[:-6]].tail)
            else:
                row.append(ob.matrix_world @ ob.pose.bones[name].head)
        out.append(np.array(row))
    return np.array(out)
