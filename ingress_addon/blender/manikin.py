"""The manikin: an armature with simple body segment meshes, built from core.body.manikin for a stature.

One bone per canonical joint that starts a segment (named as the joint: "pelvis", "hip_l", ...;
the toes and wrists get short end bones), with its head at the joint and its tail at the segment's
child; the body volumes of core.body.volumes (capsules, a sphere for the head) are low-poly meshes
parented to their bones, so the manikin renders as a person in Workbench or any engine.  The
armature carries the target's stature, sex and percentile as custom properties, and the
collection "Ingress Manikin" holds it all (or the collection the caller names).

A review rig (blender.render) is the same armature sized to its motion (``motion_target``: the
motion's own link lengths), so its forward kinematics puts the joints where the motion has them;
its parts are either the manikin's skin capsules or the clearance volumes of core.body.volumes
(coloured by side).  Materials are principled (base colour = the Workbench colour), so EEVEE and
Cycles show what Workbench shows.
"""

from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.body.anthropometry import RATIOS
from ..core.body.manikin import Manikin, link_lengths_of, rest_pose
from ..core.body.skeleton import JOINTS, LINKS, PARENT
from ..core.body.volumes import HEAD_CENTRE_FRACTION, body_volumes, sole_line
from .materials import principled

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
PARTS = ("manikin", "volumes")
"""What a rig's meshes are: the manikin's skin capsules, or the clearance volumes (core.body.volumes)."""
SIDE_COLOURS = {
    "centre": (0.86, 0.70, 0.55, 1.0),
    "l": (0.90, 0.50, 0.30, 1.0),
    "r": (0.35, 0.60, 0.85, 1.0),
}
"""Volumes: trunk and head; left limbs warm, right limbs cool, so the two sides read apart."""
VOLUME_BONE = {
    "head": "head", "neck": "neck", "trunk_low": "pelvis", "trunk_mid": "spine", "trunk_high": "chest",
    "pelvis": "pelvis", "shoulders": "chest",
    **{f"{n}_{s}": f"{b}_{s}" for s in "lr" for n, b in (
        ("thigh", "hip"), ("shank", "knee"), ("foot", "ankle"),
        ("upper_arm", "shoulder"), ("forearm", "elbow"))},
}
"""The bone each clearance volume moves with."""
SOLE_BONES = {"foot_l": "sole_l", "foot_r": "sole_r"}
"""The foot volumes lie along the sole in the foot's vertical plane (core.body.volumes.sole_line), not
rigidly on the ankle bone: a volumes rig has a free bone per sole, at the armature's origin along +Y
at rest, keyed heel to ball (blender.render)."""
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


def _collection(scene, name: str = COLLECTION) -> bpy.types.Collection:
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def _material(name: str = "Ingress Manikin Skin", colour: tuple = SKIN) -> bpy.types.Material:
    return principled(bpy.data.materials.get(name) or bpy.data.materials.new(name), colour)


def motion_target(positions: np.ndarray, stature: float, sex: str = "male",
                  percentile: float | None = 50.0) -> Manikin:
    """The manikin of a motion: the rest pose of its stature with each link at the motion's median
    length (F, J, 3 canonical positions, metres), so a rig of it reproduces the motion's joints."""
    rest = rest_pose(stature)
    lengths = link_lengths_of(np.asarray(positions, float))
    idx = {j: i for i, j in enumerate(JOINTS)}
    out = rest.copy()
    for (a, b), ln in zip(LINKS, lengths):  # parents first
        d = rest[idx[b]] - rest[idx[a]]
        if not np.isfinite(ln) or ln < 1e-4:
            ln = float(np.linalg.norm(d))
        out[idx[b]] = out[idx[a]] + d / np.linalg.norm(d) * ln
    p = np.asarray(positions, float)
    if p.ndim == 3 and p.shape[0]:
        # The shoulders hang off the chest at the motion's own offset (the chest's frame: up to the
        # neck, across the shoulders), so the fitted chest puts them where the motion has them.
        def frame(q: np.ndarray) -> np.ndarray:
            up = q[..., idx["neck"], :] - q[..., idx["chest"], :]
            up = up / np.linalg.norm(up, axis=-1, keepdims=True)
            across = q[..., idx["shoulder_l"], :] - q[..., idx["shoulder_r"], :]
            across = across - (across * up).sum(-1, keepdims=True) * up
            across = across / np.linalg.norm(across, axis=-1, keepdims=True)
            return np.stack([across, up, np.cross(across, up)], axis=-2)  # rows: the axes

        axes, rest_axes = frame(p), frame(out)
        for s in "lr":
            d = p[:, idx[f"shoulder_{s}"]] - p[:, idx["chest"]]
            local = np.median(np.einsum("fij,fj->fi", axes, d), axis=0)
            shoulder = out[idx["chest"]] + rest_axes.T @ local
            shift = shoulder - out[idx[f"shoulder_{s}"]]
            for j in (f"shoulder_{s}", f"elbow_{s}", f"wrist_{s}"):
                out[idx[j]] += shift
    return Manikin(out, float(stature), sex, percentile, "motion")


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
                  name: str = OBJECT_NAME, *, target: Manikin | None = None,
                  collection: bpy.types.Collection | str = COLLECTION,
                  parts: str = "manikin") -> bpy.types.Object:
    """Build (or rebuild in place) the manikin armature with its body meshes; returns the armature.

    An existing manikin of the same name keeps its object (and its action); its bones and meshes
    are made again for the new stature.  ``target`` builds that rest pose instead of the stature's;
    ``collection`` names the collection it goes in; ``parts`` is one of PARTS.  The meshes are named
    "<name> <part>" ("Manikin <part>" for the default manikin)."""
    if parts not in PARTS:
        raise ValueError(f"parts {parts!r}: expected one of {', '.join(PARTS)}")
    if target is None:
        target = Manikin.from_stature(stature, sex, percentile)
    coll = collection if isinstance(collection, bpy.types.Collection) else _collection(scene, collection)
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
    soles = {}
    if parts == "volumes":
        idx = {j: i for i, j in enumerate(JOINTS)}
        for s in "lr":
            heel, ball = sole_line(target.rest[[idx[f"ankle_{s}"]]], target.rest[[idx[f"toe_{s}"]]],
                                   target.stature)
            soles[f"sole_{s}"] = float(np.linalg.norm(ball - heel))
    _build_bones(ob, target, scene, soles)
    prefix = "Manikin" if name == OBJECT_NAME else name
    if parts == "manikin":
        _build_meshes(ob, target, coll, prefix)
    else:
        _build_volumes(ob, target, coll, prefix)
    return ob


def _build_bones(ob, target: Manikin, scene, free: dict[str, float] | None = None) -> None:
    """The joint bones of the rest pose, and ``free`` {name: length} bones without a parent at the
    origin along +Y (their pose is then in armature space)."""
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
            for j, length in (free or {}).items():
                bone = eb.new(j)
                bone.head, bone.tail, bone.roll = (0.0, 0.0, 0.0), (0.0, length, 0.0), 0.0
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")
    if prev_active is not None and prev_active.name in view_layer.objects:
        view_layer.objects.active = prev_active
    for pb in ob.pose.bones:
        pb.rotation_mode = "QUATERNION"


def _part(ob, coll, name: str, bone: str, verts: list, faces: list, world: Matrix,
          mat: bpy.types.Material) -> bpy.types.Object:
    """A mesh object parented to ``bone`` at ``world`` in the rest pose."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.materials.append(mat)
    for poly in mesh.polygons:
        poly.use_smooth = True
    mesh.update()
    part = bpy.data.objects.new(name, mesh)
    coll.objects.link(part)
    part.color = mat.diffuse_color
    bone_rest = ob.data.bones[bone]
    tail_rest = ob.matrix_world @ bone_rest.matrix_local @ Matrix.Translation((0.0, bone_rest.length, 0.0))
    part.parent = ob
    part.parent_type = "BONE"
    part.parent_bone = bone
    part.matrix_parent_inverse = tail_rest.inverted()
    part.matrix_basis = world
    return part


def _build_volumes(ob, target: Manikin, coll, prefix: str) -> None:
    """The clearance volumes of the rest pose (core.body.volumes), each on the bone it moves with."""
    for cap in body_volumes(target.rest[None], target.stature):
        a, b = cap.a[0], cap.b[0]
        if np.allclose(a, b):
            a, b = a - [0.0, 0.0, 1e-4], b + [0.0, 0.0, 1e-4]
        side = cap.name[-1] if cap.name[-2:] in ("_l", "_r") else "centre"
        mat = _material(f"Ingress Volumes {side}", SIDE_COLOURS[side])
        verts, faces = _capsule(cap.radius, float(np.linalg.norm(b - a)))
        sole = SOLE_BONES.get(cap.name)
        if sole is not None and sole in ob.data.bones:  # along the free sole bone, heel at its head
            _part(ob, coll, f"{prefix} {cap.name}", sole, verts, faces, Matrix.Identity(4), mat)
        else:
            _part(ob, coll, f"{prefix} {cap.name}", VOLUME_BONE[cap.name], verts, faces, _look(a, b), mat)


def _build_meshes(ob, target: Manikin, coll, prefix: str = "Manikin") -> None:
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
        _part(ob, coll, f"{prefix} {name}", bone, verts, faces, _look(pa, pb), mat)
