"""core/body/kinematics.py: the one forward kinematics (known answers, conventions, order independence)."""

from __future__ import annotations

import numpy as np
import pytest

from ingress_addon.core.body import kinematics as kin
from ingress_addon.core.io.bvh import read_bvh


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _naive_fk(rot: np.ndarray, trans: np.ndarray, parents) -> np.ndarray:
    """Joint by joint, frame by frame (the textbook recursion) for comparison."""
    f, n = rot.shape[:2]
    out = np.zeros((f, n, 3))
    for k in range(f):
        g = [None] * n
        done = 0
        while done < n:
            for j in range(n):
                p = parents[j]
                if g[j] is None and (p < 0 or g[p] is not None):
                    m = np.eye(4)
                    m[:3, :3], m[:3, 3] = rot[k, j], trans[k, j]
                    g[j] = m if p < 0 else g[p] @ m
                    done += 1
        out[k] = np.array([m[:3, 3] for m in g])
    return out


def test_two_link_arm_known_answer():
    # shoulder at (1, 2, 3), upper arm 2 along +X, forearm 1 along +X; shoulder turned 90 deg about Z,
    # elbow 90 deg about Z: elbow at (1, 4, 3), hand at (0, 4, 3)
    offsets = np.array([[0.0, 0, 0], [2.0, 0, 0], [1.0, 0, 0]])
    rot = np.stack([_rot("Z", np.pi / 2), _rot("Z", np.pi / 2), np.eye(3)])[None]
    pos = kin.joint_positions(rot, offsets, [-1, 0, 1], root_translation=np.array([[1.0, 2, 3]]))
    assert pos[0] == pytest.approx(np.array([[1, 2, 3], [1, 4, 3], [0, 4, 3]]), abs=1e-12)


def test_random_tree_matches_the_textbook_recursion_in_any_joint_order():
    rng = np.random.default_rng(3)
    parents = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9]
    f, n = 5, len(parents)
    q = rng.normal(size=(f, n, 4))
    trans = rng.normal(size=(f, n, 3))
    rot = kin.quaternion_matrices(q)
    expected = _naive_fk(rot, trans, parents)
    assert kin.world_transforms(rot, trans, parents)[1] == pytest.approx(expected, abs=1e-12)
    assert kin.world_transforms(q, trans, parents)[1] == pytest.approx(expected, abs=1e-12)  # quaternions in
    # children listed before their parents: same answer
    perm = rng.permutation(n)
    inv = np.argsort(perm)
    parents_p = [int(inv[parents[j]]) if parents[j] >= 0 else -1 for j in perm]
    got = kin.world_transforms(rot[:, perm], trans[:, perm], parents_p)[1]
    assert got == pytest.approx(expected[:, perm], abs=1e-12)


def test_depth_levels_and_bad_parents():
    levels = kin.depth_levels([2, -1, 1, 2])
    assert [sorted(lv.tolist()) for lv in levels] == [[1], [2], [0, 3]]
    with pytest.raises(ValueError, match="cycle"):
        kin.depth_levels([1, 0])
    with pytest.raises(ValueError, match="outside"):
        kin.depth_levels([-1, 5])


@pytest.mark.parametrize("order", ["XYZ", "ZXY", "ZYX", "YXZ"])
def test_euler_conventions(order):
    a = np.array([0.3, -0.7, 1.1])
    bvh = kin.euler_matrices(a, order)  # listed order, outermost first
    assert bvh == pytest.approx(_rot(order[0], a[0]) @ _rot(order[1], a[1]) @ _rot(order[2], a[2]))
    xyz = np.array([0.3, -0.7, 1.1])  # Blender: angles by axis, first axis of the mode applied first
    m = np.eye(3)
    for axis in order:
        m = _rot(axis, xyz["XYZ".index(axis)]) @ m
    assert kin.euler_xyz_matrices(xyz, order) == pytest.approx(m)


def test_quaternion_matrix_is_the_rotation():
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    angle = 0.8
    q = np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])
    r = kin.quaternion_matrices(2.5 * q)  # not normalised: normalised inside
    v = np.array([0.3, -1.0, 0.5])  # Rodrigues
    rod = v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * (axis @ v) * (1 - np.cos(angle))
    assert r @ v == pytest.approx(rod)
    with pytest.raises(ValueError, match="quaternions"):
        kin.as_matrices(np.zeros((2, 3)))


def test_bvh_clip_uses_it(cmu_clip_path):
    """The CMU clip's positions are the textbook recursion of its channels (every joint, 3 frames)."""
    clip = read_bvh(cmu_clip_path)
    rot, trans = clip.local_transforms()
    frames = [0, 105, 209]
    expected = _naive_fk(rot[frames], trans[frames], clip.parents)
    assert clip.world_positions()[frames] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "YZX", "ZYX"])
def test_matrix_to_euler_inverts_the_listed_product(order):
    """Known answer: R = R_a(a) R_b(b) R_c(c) built by hand gives back (a, b, c) for a middle angle
    inside (-90, 90) degrees; a smooth turn past 180 degrees stays continuous (no 360-degree jump)."""
    a = np.linspace(-3.0, 3.5, 40)  # the outer angle passes +180 degrees
    b = np.linspace(-1.2, 1.2, 40)
    c = np.linspace(0.4, -2.9, 40)
    m = np.array([_rot(order[0], x) @ _rot(order[1], y) @ _rot(order[2], z) for x, y, z in zip(a, b, c)])
    got = kin.matrix_to_euler(m, order)
    assert got == pytest.approx(np.stack([a, b, c], axis=1), abs=1e-9)
    assert np.abs(np.diff(got, axis=0)).max() < 0.5


@pytest.mark.parametrize("mode", ["XYZ", "ZXY", "YXZ"])
def test_matrix_to_euler_xyz_is_blender_modes_inverse(mode):
    rng = np.random.default_rng(3)
    xyz = rng.uniform(-1.2, 1.2, (25, 3))
    m = kin.euler_xyz_matrices(xyz, mode)
    assert kin.matrix_to_euler_xyz(m, mode) == pytest.approx(xyz, abs=1e-9)


def test_matrix_to_quaternion_round_trip_and_sign_continuity():
    """Quaternions back to the same matrices, and consecutive frames never flip sign (a flip would make
    Blender interpolate the long way round), here for a rotation turning through 360 degrees."""
    t = np.linspace(0.0, 2 * np.pi, 50)
    m = np.stack([np.stack([_rot("Z", x) @ _rot("X", 0.3) for x in t]),
                  np.stack([_rot("Y", -x) for x in t])])  # two bones, (2, F, 3, 3)
    q = kin.matrix_to_quaternion(m)
    assert q.shape == (2, 50, 4)
    assert kin.quaternion_matrices(q) == pytest.approx(m, abs=1e-12)
    assert (np.sum(q[:, 1:] * q[:, :-1], axis=-1) > 0).all()


def test_positions_at_interpolates_linearly_and_holds_the_ends():
    """The one resampler: known answers on a straight-line motion, a scalar frame giving one pose."""
    from ingress_addon.core.body.skeleton import positions_at

    p = np.arange(5.0)[:, None, None] * np.array([1.0, -2.0, 0.5]) + np.zeros((5, 2, 3))
    got = positions_at(p, np.array([0.0, 0.25, 2.5, 4.0, 7.0, -1.0]))
    assert got[:, 0, 0] == pytest.approx([0.0, 0.25, 2.5, 4.0, 4.0, 0.0])
    assert got[:, 1, 1] == pytest.approx([0.0, -0.5, -5.0, -8.0, -8.0, 0.0])
    assert positions_at(p, 1.5).shape == (2, 3)
