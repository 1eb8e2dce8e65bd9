"""The manikin: an armature with simple body segment meshes, built from core.body.manikin for a stature.

One bone per canonical joint that starts a segment (named as the joint: "pelvis", "hip_l", ...;
the toes and wrists get short end bones), with its head at the joint and its tail at the segment's
child; the body volumes of core.body.volumes (capsules, a sphere for the head) are low-poly meshes
parented to their bones, so the manikin renders as a person in Workbench or any engine.  The
armature carries the target's stature, sex and percentile as custom properties, and the
collection "Ingress Manikin" holds it all.
"""

from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.body.anthropometry import RATIOS
from ..core.body.manikin import Manikin
from ..core.body.skeleton import JOINTS, PARENT
from ..core.body.volumes import HEAD_CENTRE_FRACTION

COLLECTION = "Ingress Manikin"
OBJECT_NAME = "Ingress Manikin"
MANIKIN_PROP = "ingress_manikin"
BONE_CHILD = {
    "pelvis": "spine", "spine": "chest", "chest": "neck", "neck": "head", "head": "head_top",
    **{f"{a}_{s}": f"{b}_{s}" for s in "lr" for a, b in (("hip", "knee"), ("knee", "ankle"), ("ankle", "toe"),
                                                       ("shoulder", "elbow"), ("elbow", "wrist"))},
}
END_BONES = ("toe_l", "toe_r", "wrist_l", "wrist_r")
SKIN = (0.80, 0.62, 0.50, 1.0)
SEGMENTS = (
    # (mesh name, bone, joint a, joint b, radius ratio)
    ("neck", "neck", "neck", "head", "r_neck"),
    ("trunk_low", "pelvis", "pelvis", "spine", "r_trunk"),
    ("trunk_mid", "spine", "spine", "chest", "r_trunk"),
    ("trunk_high", "chest", "chest", "neck", "r_trunk"),
    ("pelvis", "pelvis", "hip_l", "hip_r", "r_pelvis"),
    ("shoulders", "chest", "shoulder_l", "shoulder_r", "r_shoulders"),
    *[(f"{n}_{s}", f"{a}_{s}", f"{a}_{s}", f"{b}_{s}", r) for s in "lr" for n, a, b, r in (
        ("thigh", "hip", "knee", "r_thigh"), ("shank", "knee", "ankle", "r_shank"),
        ("foot", "ankle", "toe", "r_foot"), ("upper_arm", "shoulder", "elbow", "r_upper_arm"),
        ("forearm", "elbow", "wrist", "r_forearm"))],
)


def bone_names() -> tuple[str, ...]:
    return tuple(j for j in JOINTS if j in BONE_CHILD or j in END_BONES)


def _capsule(radius: float, length: float, rings: int = 4, sides: int = 12) -> tuple[list, list]:
    """Vertices and faces of a capsule along +Y from 0 to length (poles included)."""
    verts, profile = [], []
    for k in range(rings + 1):  # bottom hemisphere, pole to equator
        a = -math.pi / 2 + (math.pi / 2) * k / rings
        profile.append((radius * math.cos(a), radius * math.sin(a)))
    profile = profile + [(r, length + (-y)) for r, y in reversed(profile)]
    rows = []
    for r, y in profile:
        if r < 1e-9:
            rows.append([len(verts)])
            verts.append((0.0, y, 0.0))
            continue
        row = []
        for i in range(sides):
            t = 2 * math.pi * i / sides
            row.append(len(verts))
            verts.append((r * math.cos(t), y, r * math.sin(t)))
        rows.append(row)
    faces = []
    for a, b in zip(rows[:-1], rows[1:]):
        if len(a) == 1:
            faces += [(a[0], b[(i + 1) % sides], b[i]) for i in range(sides)]
        elif len(b) == 1:
            faces += [(a[i], a[(i + 1) % sides], b[0]) for i in range(sides)]
        else:
            faces += [(a[i], a[(i + 1) % sides], b[(i + 1) % sides], b[i]) for i in range(sides)]
    return verts, faces


def _collection(scene) -> bpy.types.Collection:
    coll = bpy.data.collections.get(COLLECTION)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def _material() -> bpy.types.Material:
    mat = bpy.data.materials.get("Ingress Manikin Skin") or bpy.data.materials.new("Ingress Manikin Skin")
    mat.diffuse_color = SKIN
    return mat


def _look(head: np.ndarray, tail: np.ndarray) -> Matrix:
    """A matrix with +Y from head to tail and its origin at head."""
    y = Vector((tail - head).tolist()).normalized()
    ref = Vector((0.0, 0.0, 1.0)) if abs(y.z) < 0.9 else Vector((1.0, 0.0, 0.0))
    x = y.cross(ref).normalized()
    z = x.cross(y)
    m = Matrix((x, y, z)).transposed().to_4x4()
    m.translation = Vector(head.tolist())
    return m


def build_manikin(scene, stature: float | None = None, sex: str = "male", percentile: float | None = 50.0,
                  name: str = OBJECT_NAME) -> bpy.types.Object:
    """Build (or rebuild in place) the manikin armature with its body meshes; returns the armature.

    An existing manikin of the same name keeps its object (and its action); its bones and meshes
    are made again for the new stature."""
    target = Manikin.from_stature(stature, sex, percentile)
    coll = _collection(scene)
    ob = bpy.data.objects.get(name)
    if ob is not None and (ob.type != "ARMATURE" or not ob.get(MANIKIN_PROP)):
        raise ValueError(f"object '{name}' exists and is not an ingress manikin")
    if ob is None:
        arm = bpy.data.armatures.new(name)
        ob = bpy.data.objects.new(name, arm)
        coll.objects.link(ob)
    else:
        for child in list(ob.children):
            mesh = child.data
            bpy.data.objects.remove(child, do_unlink=True)
            if mesh is not None and mesh.users == 0:
                bpy.data.meshes.remove(mesh)
    ob[MANIKIN_PROP] = True
    ob["ingress_stature"] = float(target.stature)
    ob["ingress_sex"] = sex
    ob["ingress_percentile"] = float(percentile if percentile is not None else 50.0)
    ob.show_in_front = False
    _build_bones(ob, target, scene)
    _build_meshes(ob, target, coll)
    return ob


def _build_bones(ob, target: Manikin, scene) -> None:
    rest = target.rest
    idx = {j: i for i, j in enumerate(JOINTS)}
    view_layer = bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]
    view_layer.update()
    prev_active = view_layer.objects.active
    prev_mode = bpy.context.mode
    with bpy.context.temp_override(scene=scene, view_layer=view_layer, active_object=ob, object=ob):
        view_layer.objects.active = ob
        if prev_mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        bpy.ops.object.mode_set(mode="EDIT")
        try:
            eb = ob.data.edit_bones
            for b in list(eb):
                eb.remove(b)
            for j in bone_names():
                bone = eb.new(j)
                head = rest[idx[j]]
                if j in BONE_CHILD:
                    tail = rest[idx[BONE_CHILD[j]]]
                else:  # end bones continue their parent's direction
                    par = rest[idx[PARENT[j]]]
                    d = head - par
                    tail = head + 0.5 * d / np.linalg.norm(d) * max(0.3 * np.linalg.norm(d), 0.03)
                bone.head = head.tolist()
                bone.tail = tail.tolist()
                bone.roll = 0.0
            for j in bone_names():
                par = PARENT[j]
                if par is not None:
                    eb[j].parent = eb[par]
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")
    if prev_active is not None and prev_active.name in view_layer.objects:
        view_layer.objects.active = prev_active
    for pb in ob.pose.bones:
        pb.rotation_mode = "QUATERNION"


def _build_meshes(ob, target: Manikin, coll) -> None:
    rest = target.rest
    idx = {j: i for i, j in enumerate(JOINTS)}
    h = target.stature
    mat = _material()
    tip = RATIOS["toe_tip"] / RATIOS["toe_forward"]
    parts = list(SEGMENTS)
    head_c = rest[idx["head"]] + HEAD_CENTRE_FRACTION * (rest[idx["head_top"]] - rest[idx["head"]])
    for name, bone, a, b, ratio in parts + [("head", "head", "head", "head_top", "r_head")]:
        r = RATIOS[ratio] * h
        pa, pb = rest[idx[a]], rest[idx[b]]
        if name == "head":
            pa, pb = head_c - [0, 0, 1e-4], head_c + [0, 0, 1e-4]
        elif name.startswith("foot"):
            pb = pb + tip * (pb - pa)
        length = float(np.linalg.norm(pb - pa))
        verts, faces = _capsule(r, length)
        mesh = bpy.data.meshes.new(f"Manikin {name}")
        mesh.from_pydata(verts, [], faces)
        mesh.materials.append(mat)
        mesh.update()
        part = bpy.data.objects.new(f"Manikin {name}", mesh)
        coll.objects.link(part)
        part.color = SKIN
        world = _look(pa, pb)
        bone_rest = ob.data.bones[bone]
        tail = Matrix.Translation((0.0, bone_rest.length, 0.0))
        tail_rest = ob.matrix_world @ bone_rest.matrix_local @ tail
        part.parent = ob
        part.parent_type = "BONE"
        part.parent_bone = bone
        part.matrix_parent_inverse = tail_rest.inverted()
        part.matrix_basis = world
