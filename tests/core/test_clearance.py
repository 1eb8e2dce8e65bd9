"""Clearance of placed body volumes against hand-computed distances (exact to 0.1 mm)."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from ingress_addon.core.body.anthropometry import RATIOS
from ingress_addon.core.body.skeleton import JOINTS
from ingress_addon.core.body.volumes import HEAD_CENTRE_FRACTION
from ingress_addon.core.car import layout as core_layout
from ingress_addon.core.car.clearance import (
    EXCLUDED_PARTS,
    SUPPORT_PARTS,
    ClearanceError,
    clearance_table,
    min_clearance,
)
from ingress_addon.core.car.mockup import FRAME_THICKNESS, build_parts

H = 1.75
LAYOUT = core_layout.preset("car1_small_wagon")
FAR = (0.0, -4.0, 3.0)  # every joint not placed: a point far from every part


def placed(**joints) -> np.ndarray:
    """One frame with the given joints placed and all others at FAR."""
    p = np.tile(np.asarray(FAR, float), (1, len(JOINTS), 1))
    for name, xyz in joints.items():
        p[0, JOINTS.index(name)] = xyz
    return p


def head_at(centre, up=0.1) -> dict:
    """head and head_top joints that put the head sphere's centre at ``centre``."""
    c = np.asarray(centre, float)
    head = c - HEAD_CENTRE_FRACTION * np.array([0.0, 0.0, up])
    return {"head": head, "head_top": head + np.array([0.0, 0.0, up])}


def test_head_under_roof_rail():
    roof = LAYOUT.roof_rail_height
    table = clearance_table(placed(**head_at((0.0, 0.0, roof - 0.1))), H, LAYOUT)
    k = table.parts.index("roof_rail")
    assert table.distance[0, k] == pytest.approx(0.1 - RATIOS["r_head"] * H, abs=1e-4)
    assert table.volumes[table.closest[0, k]] == "head"
    # the sill below: its top face is at sill_height and the head is over its outer edge (y = 0)
    s = table.parts.index("sill")
    assert table.distance[0, s] == pytest.approx(roof - 0.1 - LAYOUT.sill_height - RATIOS["r_head"] * H,
                                                 abs=1e-4)


def test_head_beside_pillar_edge():
    """The head sphere beside the pillar's outer vertical edge: the distance is the hypotenuse."""
    half_w, t = LAYOUT.door_width / 2, FRAME_THICKNESS
    x_edge = half_w + t  # the +X pillar spans x half_w .. half_w + t, y -t/2 .. t/2
    z = (LAYOUT.sill_height + LAYOUT.roof_rail_height) / 2
    table = clearance_table(placed(**head_at((x_edge + 0.09, -t / 2 - 0.12, z))), H, LAYOUT)
    name = "pillar_front" if LAYOUT.forward > 0 else "pillar_rear"
    k = table.parts.index(name)
    assert table.distance[0, k] == pytest.approx(0.15 - RATIOS["r_head"] * H, abs=1e-4)
    assert table.volumes[table.closest[0, k]] == "head"


def test_shoulders_under_roof_rail_closest_inside_the_segment():
    """A capsule along the rail, beside and below it: the distance is to the rail's lower edge."""
    roof, t = LAYOUT.roof_rail_height, FRAME_THICKNESS
    table = clearance_table(placed(shoulder_l=(-0.3, -0.1, roof - 0.05), shoulder_r=(0.3, -0.1, roof - 0.05)),
                            H, LAYOUT)
    k = table.parts.index("roof_rail")
    assert table.volumes[table.closest[0, k]] == "shoulders"
    assert table.distance[0, k] == pytest.approx(np.hypot(0.1 - t / 2, 0.05) - RATIOS["r_shoulders"] * H,
                                                 abs=1e-4)


def test_slanted_forearm_above_cushion_closest_at_its_end():
    """A capsule rising away from the cushion's top face: the lower end is the closest point."""
    seat = next(p for p in build_parts(LAYOUT) if p.name == "seat_cushion")
    cx, cy, top = seat.centre[0], seat.centre[1], seat.upper[2]
    table = clearance_table(placed(wrist_r=(cx, cy, top + 0.12), elbow_r=(cx + 0.2, cy + 0.1, top + 0.5)),
                            H, LAYOUT)
    k = table.parts.index("seat_cushion")
    assert table.volumes[table.closest[0, k]] == "forearm_r"
    assert table.distance[0, k] == pytest.approx(0.12 - RATIOS["r_forearm"] * H, abs=1e-4)


def test_capsule_through_a_part_is_minus_its_radius():
    roof = LAYOUT.roof_rail_height
    table = clearance_table(placed(elbow_l=(0.0, -0.3, roof + 0.02), wrist_l=(0.0, 0.3, roof + 0.02)),
                            H, LAYOUT)
    k = table.parts.index("roof_rail")
    assert table.distance[0, k] == pytest.approx(-RATIOS["r_forearm"] * H, abs=1e-4)
    value, volume, part, frame = table.worst()
    assert (volume, part, frame) == ("forearm_l", "roof_rail", 0)
    assert value == pytest.approx(-RATIOS["r_forearm"] * H, abs=1e-4)


def test_every_solid_part_but_the_ground_is_measured():
    solid = {p.name for p in build_parts(LAYOUT) if p.render} - set(EXCLUDED_PARTS)
    table = clearance_table(placed(), H, LAYOUT)
    assert set(table.parts) == solid
    assert set(SUPPORT_PARTS) <= solid and not set(table.obstacle_parts()) & set(SUPPORT_PARTS)


def test_worst_frame_margin_and_csv():
    roof = LAYOUT.roof_rail_height
    gaps = np.array([0.30, 0.12, 0.05, 0.2])
    frames = np.concatenate([placed(**head_at((0.0, 0.0, roof - g))) for g in gaps])
    r = RATIOS["r_head"] * H
    value, volume, part, frame = min_clearance(frames, H, LAYOUT)
    assert (volume, part, frame) == ("head", "roof_rail", 2)
    assert value == pytest.approx(0.05 - r, abs=1e-4)
    table = clearance_table(frames, H, LAYOUT)
    assert list(table.frames_below(0.15 - r)) == [1, 2]
    rows = list(csv.DictReader(io.StringIO(table.to_csv(fps=50.0, frame_start=1, margin=0.15 - r))))
    assert [int(x["frame"]) for x in rows] == [1, 2, 3, 4]
    assert float(rows[3]["time_s"]) == pytest.approx(0.06)
    assert float(rows[3]["normalised_time"]) == pytest.approx(1.0)
    mm = [float(x["roof_rail_clearance_mm"]) for x in rows]
    np.testing.assert_allclose(mm, (gaps - r) * 1000, atol=0.01)
    assert rows[2]["roof_rail_closest_body_part"] == "head"
    assert [x["min_obstacle_part"] for x in rows] == ["roof_rail"] * 4
    margin_col = next(k for k in rows[0] if k.startswith("below_margin"))
    assert [int(x[margin_col]) for x in rows] == [0, 1, 1, 0]


def test_missing_optional_joints_are_skipped():
    """A motion without arms or head top: the other volumes are still measured."""
    roof = LAYOUT.roof_rail_height
    joints = tuple(j for j in JOINTS if not j.startswith(("shoulder", "elbow", "wrist")) and j != "head_top")
    full = placed(neck=(0.0, 0.0, roof - 0.3), head=(0.0, 0.0, roof - 0.2))
    sub = full[:, [JOINTS.index(j) for j in joints]]
    table = clearance_table(sub, H, LAYOUT, joints=joints)
    k = table.parts.index("roof_rail")
    assert table.volumes[table.closest[0, k]] == "neck"
    assert table.distance[0, k] == pytest.approx(0.2 - RATIOS["r_neck"] * H, abs=1e-4)


def test_bad_input():
    with pytest.raises(ClearanceError, match="stature"):
        clearance_table(placed(), float("nan"), LAYOUT)
    with pytest.raises(ClearanceError, match="positions must be"):
        clearance_table(np.zeros((3, 4, 3)), H, LAYOUT)
    with pytest.raises(ClearanceError, match="no mock-up part 'bonnet'"):
        clearance_table(placed(), H, LAYOUT, parts=("bonnet",))


def test_exact_segment_box_distance_matches_a_dense_search():
    from ingress_addon.core.body.volumes import exact_segment_box_distance as segment_box_distance
    from ingress_addon.core.body.volumes import point_box_distance

    rng = np.random.default_rng(3)
    n = 300
    a, b = rng.uniform(-0.5, 1.5, (n, 3)), rng.uniform(-0.5, 1.5, (n, 3))
    b[:20] = a[:20]  # points
    b[20:40, 1:] = a[20:40, 1:]  # segments along x
    lo = np.tile([0.3, 0.2, 0.4], (n, 1))
    hi = lo + [0.2, 0.5, 0.05]
    got = segment_box_distance(a, b, lo, hi)
    s = np.linspace(0.0, 1.0, 20001)
    dense = np.array([point_box_distance(a[k] + s[:, None] * (b[k] - a[k]), lo[k], hi[k]).min()
                      for k in range(n)])
    assert np.all(got <= dense + 1e-12)  # never above a sampled distance
    assert np.max(dense - got) < 1e-5  # and within the sampling step of it
