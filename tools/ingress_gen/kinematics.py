"""Rotations, Euler angles of the BVH channels and analytic two-link leg IK (the forward kinematics is
ingress_addon.core.body.kinematics, used by rig.py and bvh_out.py).

Everything is vectorised over frames: rotation arrays are (F, 3, 3), positions (F, 3).

Rest pose (all local rotations = identity), in the add-on frame (metres, Z up): the person stands
upright facing -Y with their left on +X.  That is the usual BVH rest (facing +Z, left +X, Y up)
after the file's axis change, so a local rotation matrix here is the anatomical rotation from the
upright standing pose:

* rotation about local +X (the body's left axis) by a > 0 tips the trunk and head forward
  (flexion), swings a hanging thigh or shank backward (hip extension, knee flexion) and points the
  foot's toes down (plantarflexion);
* local +Z is the long axis of the trunk and of the hanging limbs (twist);
* local +Y points backward (rotation about it is lateral bending / ab-adduction).
"""

from __future__ import annotations

import numpy as np

C_WORLD_TO_BVH = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""v_bvh = C v_world: BVH (x, y, z) = world (x, z, -y) (the file is Y up)."""


def _as_angles(a) -> np.ndarray:
    return np.atleast_1d(np.asarray(a, dtype=float))


def rot_x(a) -> np.ndarray:
    a = _as_angles(a)
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    r[..., 0, 0] = 1.0
    r[..., 1, 1], r[..., 1, 2] = c, -s
    r[..., 2, 1], r[..., 2, 2] = s, c
    return r


def rot_y(a) -> np.ndarray:
    a = _as_angles(a)
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    r[..., 1, 1] = 1.0
    r[..., 0, 0], r[..., 0, 2] = c, s
    r[..., 2, 0], r[..., 2, 2] = -s, c
    return r


def rot_z(a) -> np.ndarray:
    a = _as_angles(a)
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    r[..., 2, 2] = 1.0
    r[..., 0, 0], r[..., 0, 1] = c, -s
    r[..., 1, 0], r[..., 1, 1] = s, c
    return r


_AXIS = {"X": rot_x, "Y": rot_y, "Z": rot_z}


def euler_to_matrix(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """(F, 3) angles in degrees, listed in `order` (e.g. "ZXY"): R = R_order[0] R_order[1] R_order[2].

    This is the BVH convention: channels are applied in the order they are listed, outermost first.
    """
    a = np.radians(np.asarray(angles_deg, dtype=float))
    r = _AXIS[order[0]](a[:, 0])
    r = r @ _AXIS[order[1]](a[:, 1])
    return r @ _AXIS[order[2]](a[:, 2])


def matrix_to_euler(r: np.ndarray, order: str) -> np.ndarray:
    """Inverse of euler_to_matrix for the two orders the writer uses; middle angle in [-90, 90].

    Channels are unwrapped over frames (no 360 degree jumps), outer and inner angles unbounded.
    """
    if order == "ZXY":  # R = Rz(a) Rx(b) Ry(c)
        b = np.arcsin(np.clip(r[:, 2, 1], -1.0, 1.0))
        c = np.arctan2(-r[:, 2, 0], r[:, 2, 2])
        a = np.arctan2(-r[:, 0, 1], r[:, 1, 1])
    elif order == "ZYX":  # R = Rz(a) Ry(b) Rx(c)
        b = np.arcsin(np.clip(-r[:, 2, 0], -1.0, 1.0))
        c = np.arctan2(r[:, 2, 1], r[:, 2, 2])
        a = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    else:  # pragma: no cover - only the orders above are written
        raise ValueError(f"unsupported rotation order {order!r}")
    out = np.stack([a, b, c], axis=1)
    out[:, 0] = np.unwrap(out[:, 0])
    out[:, 2] = np.unwrap(out[:, 2])
    return np.degrees(out)


def normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def frame_from_axes(ex: np.ndarray, ey: np.ndarray, ez: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotation whose columns are the given (orthonormal) axes."""
    return np.stack([ex, ey, ez], axis=-1)


def leg_ik(
    hip: np.ndarray,
    ankle: np.ndarray,
    pole: np.ndarray,
    thigh: float,
    shank: float,
    max_reach: float = 0.9995,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic two-link IK.  Returns (thigh world rotation, knee flexion angle (rad), reach ratio).

    The knee is a hinge about the thigh's local X axis; it lies in the plane of hip, ankle and
    `pole` (a direction the knee should point to, roughly forward).  The thigh frame: local -Z
    along hip->knee, local +Y toward the side the shank folds to (backward), X = Y x Z.
    If the ankle is out of reach (ratio > max_reach) the leg is straightened toward it; the
    caller must avoid that (the physical checks would report the foot sliding).
    """
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=-1)
    reach = d / (thigh + shank)
    d_c = np.clip(d, abs(thigh - shank) + 1e-6, (thigh + shank) * max_reach)
    u = d_vec / np.maximum(d, 1e-12)[:, None]
    w = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    w = normalize(w)
    cos_a = np.clip((thigh**2 + d_c**2 - shank**2) / (2 * thigh * d_c), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    knee_dir = cos_a[:, None] * u + sin_a[:, None] * w
    ez = -knee_dir
    ey = -(w - np.sum(w * ez, axis=-1, keepdims=True) * ez)
    ey = normalize(ey)
    ex = np.cross(ey, ez)
    r_thigh = frame_from_axes(ex, ey, ez)
    cos_k = np.clip((thigh**2 + shank**2 - d_c**2) / (2 * thigh * shank), -1.0, 1.0)
    knee = np.pi - np.arccos(cos_k)
    return r_thigh, knee, reach


def mirror_rotation(r: np.ndarray) -> np.ndarray:
    """Rotation seen in the mirror x -> -x (M R M with M = diag(-1, 1, 1))."""
    m = np.diag([-1.0, 1.0, 1.0])
    return m @ r @ m
