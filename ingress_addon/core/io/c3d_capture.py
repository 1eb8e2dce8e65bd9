"""A C3D trial as a canonical-skeleton BVH: read (c3d.py), joint centres (marker_sets.py), lab
axes to Z up, then bvh_export's writer on a skeleton with the subject's own segment lengths.

Why through BVH: everything after reading (mapping, units, placement, events, the Blender
armature made by Blender's own BVH importer, `convert`) then runs on one representation, so a
C3D trial and the BVH it converts to are the same library motion.  The writer aims every segment
at its measured child joint; with rigid segments of the subject's median lengths the joints of
the BVH differ from the marker-derived centres only by the trial's segment-length scatter
(soft-tissue artefact), reported as `fit_mm` (median and max over joints and frames).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..body.manikin import Manikin, ManikinError, rest_pose, stature_from_legs
from ..body.pose_fit import segment_rotations
from ..body.skeleton import CMU_NAMES, JOINTS, LINKS
from .bvh import parse_bvh
from .bvh_export import C_WORLD_TO_BVH, bvh_text
from .c3d import C3dError, read_c3d
from .marker_sets import JointCentres, MarkerSetError, joint_centres
from .units import axis_matrix, unit_scale

_I = {j: i for i, j in enumerate(JOINTS)}
_CANON = {v: k for k, v in CMU_NAMES.items()}
_UP_TO_Z = {
    "Z": np.eye(3),
    "Y": axis_matrix("Y"),
    "X": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
}


def lab_up_axis(centres: np.ndarray, path: str) -> str:
    """The lab axis along which the neck stands above the pelvis ("X", "Y" or "Z")."""
    v = np.median(centres[:, _I["neck"]] - centres[:, _I["pelvis"]], axis=0)
    k = int(np.argmax(np.abs(v)))
    if v[k] <= 0 or abs(v[k]) < 0.7 * np.linalg.norm(v):
        raise C3dError(
            path, "cannot tell the lab's up axis (the neck is not above the pelvis); give the up axis"
        )
    return "XYZ"[k]


RIGID_PARENTS = ("pelvis", "chest")
"""Segments with several children (hips and lumbar joint; neck and shoulders): their children's
rest offsets are the trial's mean offsets in the segment's own frame, so that forward kinematics
puts them back where they were (a single-child segment points at its child and needs only a length)."""


def subject_rest(positions: np.ndarray, name: str) -> Manikin:
    """A standing rest pose of the trial's subject: median segment lengths along anthropometry.py's
    directions, and the pelvis and chest children at their mean offsets in that segment's frame."""
    lengths = {
        b: float(np.median(np.linalg.norm(positions[:, _I[b]] - positions[:, _I[a]], axis=-1)))
        for a, b in LINKS
    }
    stature = stature_from_legs(
        0.5 * (lengths["knee_l"] + lengths["knee_r"]), 0.5 * (lengths["ankle_l"] + lengths["ankle_r"])
    )
    template = rest_pose(min(max(stature, 1.0), 2.4))
    # segment_rotations(., template) = pose frame @ template frame^T: undoing it expresses an offset
    # in template-frame coordinates; the mean (not the median: it keeps the frame's defining
    # vectors exact) of those is the rest offset whose frame is the template's
    rot = segment_rotations(positions, template)
    local: dict[str, np.ndarray] = {}
    for a, b in LINKS:
        if a in RIGID_PARENTS:
            d = positions[:, _I[b]] - positions[:, _I[a]]
            local[b] = np.mean(np.einsum("fji,fj->fi", rot[:, _I[a]], d), axis=0)
    rest = template.copy()
    for a, b in LINKS:  # LINKS are in tree order: every parent is placed before its children
        if b in local:
            rest[_I[b]] = rest[_I[a]] + local[b]
        else:
            d = template[_I[b]] - template[_I[a]]
            rest[_I[b]] = rest[_I[a]] + d / np.linalg.norm(d) * lengths[b]
    try:
        return Manikin.from_rest(rest, name=name)
    except ManikinError as exc:
        raise MarkerSetError(f"{name}: the joint centres do not make a person's skeleton ({exc})") from None


def joints_to_bvh(world: np.ndarray, fps: float, name: str, path: str = "") -> tuple[str, dict[str, Any]]:
    """(BVH text, {"stature", "fit_mm"}) of (F, JOINTS, 3) joint positions (metres, Z up): the
    subject's own rest skeleton (median lengths) aimed at the joints frame by frame."""
    target = subject_rest(world, name)
    text = bvh_text(world, fps, target)
    clip = parse_bvh(text, path or name)
    fk = clip.world_positions(end_sites=False) / 100.0
    fk_world = fk @ C_WORLD_TO_BVH  # BVH (cm, Y up) -> world (m, Z up): inverse of the orthogonal map
    order = [_I[_CANON[n]] for n in clip.names]
    err = np.linalg.norm(fk_world - world[:, order], axis=-1) * 1000.0
    fit = {"median": float(np.median(err)), "max": float(err.max())}
    return text, {"stature": target.stature, "fit_mm": fit}


def c3d_to_bvh(
    path: str,
    *,
    unit: str | float | None = None,
    up: str | None = None,
    marker_map: str | dict[str, str] | None = None,
) -> tuple[str, dict[str, Any]]:
    """(BVH text, source info) of a C3D trial; C3dError / MarkerSetError name the file."""
    trial = read_c3d(path)
    if unit is not None and str(unit).lower() != "auto":
        try:
            name, scale = unit_scale(unit)
        except ValueError as exc:
            raise C3dError(path, str(exc)) from None
        trial.units = {0.001: "mm", 0.01: "cm", 1.0: "m", 0.0254: "in"}.get(scale, "")
        if not trial.units:
            raise C3dError(path, f"unit {unit!r}: a C3D trial's unit must be mm, cm, m or inch")
    centres: JointCentres = joint_centres(trial, marker_map)
    lab = np.asarray(centres.positions)
    axis = up.upper() if up and str(up).lower() != "auto" else lab_up_axis(lab, path)
    if axis not in _UP_TO_Z:
        raise C3dError(path, f"unknown up axis {up!r}; use X, Y or Z")
    world = np.einsum("ij,fpj->fpi", _UP_TO_Z[axis], lab)
    text, fit = joints_to_bvh(world, trial.rate, trial.file_name, path)
    info: dict[str, Any] = {
        **centres.to_dict(),
        "reader": {
            "processor": trial.processor,
            "storage": trial.storage,
            "units": trial.units,
            "scale": trial.scale,
            "rate": trial.rate,
            "frames": trial.frames,
            "points": len(trial.labels),
        },
        "lab_up": axis,
        "lab_up_given": bool(up and str(up).lower() != "auto"),
        **fit,
    }
    if centres.filled:
        gaps = ", ".join(f"{k} {v}" for k, v in sorted(centres.filled.items()))
        info["warnings"] = list(info["warnings"]) + [f"gaps filled (frames): {gaps}"]
    return text, info
