"""Mock-up geometry against the layout numbers (metres, Z up, door plane y = 0, outside -Y)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ingress_addon.core.car import layout as lay
from ingress_addon.core.car import mockup as mk
from ingress_addon.core.car.layout import LayoutError

PARTS = {"ground", "roof_rail", "pillar_front", "pillar_rear", "sill", "car_floor", "seat_cushion",
         "seat_back", "door_plane", "roof", "roof_side"}


def parts_of(layout):
    return {p.name: p for p in mk.build_parts(layout)}


@pytest.fixture(params=list(lay.PRESETS), ids=list(lay.PRESETS))
def layout(request):
    return lay.preset(request.param)


def test_every_part_is_there(layout):
    assert set(parts_of(layout)) == PARTS


def test_door_opening_matches_the_layout(layout):
    p = parts_of(layout)
    # roof rail lower edge = sill top + d
    assert p["roof_rail"].lower[2] == pytest.approx(layout.sill_height + layout.d)
    # sill top = sill height; the sill runs from the door plane into the car over its width
    assert p["sill"].upper[2] == pytest.approx(layout.sill_height)
    assert p["sill"].lower[1] == pytest.approx(0.0)
    assert p["sill"].upper[1] == pytest.approx(layout.sill_width)
    # clear opening between the pillars = door width, centred on x = 0
    inner = sorted([p["pillar_front"], p["pillar_rear"]], key=lambda q: q.centre[0])
    assert inner[1].lower[0] - inner[0].upper[0] == pytest.approx(layout.door_width)
    assert inner[0].upper[0] == pytest.approx(-layout.door_width / 2)
    for pillar in inner:
        assert pillar.lower[2] == pytest.approx(layout.sill_height)
        assert pillar.upper[2] == pytest.approx(layout.roof_rail_height)
        assert pillar.lower[1] < 0.0 < pillar.upper[1]  # the frame straddles the door plane
    (x0, x1), (z0, z1) = mk.door_opening(layout)
    assert (x1 - x0, z0, z1) == pytest.approx((layout.door_width, layout.sill_height,
                                               layout.sill_height + layout.d))


def test_roof_over_the_seat_at_the_headliner(layout):
    """The roof panel's lower face is the headliner (rail + layout.headliner), it covers the seat and the
    floor from the door plane inward, and the cant rail closes the frame between rail and roof."""
    p = parts_of(layout)
    roof, side = p["roof"], p["roof_side"]
    assert roof.lower[2] == pytest.approx(layout.roof_rail_height + layout.headliner)
    assert roof.lower[2] == pytest.approx(layout.headliner_height)
    for part in ("seat_cushion", "seat_back", "car_floor"):
        lo, hi = p[part].lower, p[part].upper
        assert roof.lower[0] <= lo[0] and hi[0] <= roof.upper[0], part
        assert roof.lower[1] <= lo[1] and hi[1] <= roof.upper[1], part
        assert hi[2] < roof.lower[2], part
    assert roof.lower[1] == pytest.approx(p["roof_rail"].lower[1])  # flush with the rail's outer face
    assert side.lower[2] == pytest.approx(p["roof_rail"].upper[2])
    assert side.upper[2] == pytest.approx(roof.lower[2])
    assert (side.lower[0], side.upper[0]) == pytest.approx((p["roof_rail"].lower[0], p["roof_rail"].upper[0]))


def test_roof_follows_the_headliner_value():
    base = lay.preset("car1_small_wagon")
    low = parts_of(lay.with_values(base, headliner=0.02))
    assert "roof_side" not in low  # no gap between the rail and a roof this low
    assert low["roof"].lower[2] == pytest.approx(base.roof_rail_height + 0.02)
    high = parts_of(lay.with_values(base, headliner=0.30))
    assert high["roof"].lower[2] == pytest.approx(base.roof_rail_height + 0.30)


def test_seat_and_floor_match_the_layout(layout):
    p = parts_of(layout)
    cushion = p["seat_cushion"]
    # seat top = seat base height + s
    assert cushion.upper[2] == pytest.approx(layout.seat_base_height + layout.s)
    assert (cushion.centre[0], cushion.centre[1]) == pytest.approx(layout.seat_centre[:2])
    assert cushion.centre[1] == pytest.approx(layout.seat_inboard)  # inside the car: +Y
    assert p["car_floor"].upper[2] == pytest.approx(layout.floor_height)
    assert p["car_floor"].lower[1] >= layout.sill_width - 1e-9
    assert p["ground"].upper[2] == pytest.approx(0.0)
    # the backrest is behind the cushion (rearwards = -forward) and rises above it
    back = p["seat_back"]
    assert math.copysign(1.0, back.centre[0] - cushion.centre[0]) == -layout.forward
    assert back.upper[2] > cushion.upper[2]


def test_door_plane_is_a_helper_in_y0(layout):
    p = parts_of(layout)
    plane = p["door_plane"]
    assert plane.size[1] == 0.0 and plane.centre[1] == 0.0
    assert plane.size[0] == pytest.approx(layout.door_width)
    assert (plane.lower[2], plane.upper[2]) == pytest.approx((layout.sill_height, layout.roof_rail_height))
    assert plane.render is False
    assert all(q.render for name, q in p.items() if name != "door_plane")


def test_door_side_sets_forward():
    left = parts_of(lay.preset("car1_small_wagon"))
    right = parts_of(lay.with_values(lay.preset("car1_small_wagon"), door_side="right"))
    assert left["pillar_front"].centre[0] < 0 < left["pillar_rear"].centre[0]
    assert right["pillar_front"].centre[0] > 0 > right["pillar_rear"].centre[0]
    assert left["seat_cushion"].centre[0] == pytest.approx(-right["seat_cushion"].centre[0])


def test_custom_values_move_the_parts():
    base = lay.preset("car1_small_wagon")
    tall = lay.with_values(base, d=1.2, sill_height=0.5, door_width=1.1, s=0.05)
    p = parts_of(tall)
    assert p["roof_rail"].lower[2] == pytest.approx(1.7)
    assert p["seat_cushion"].upper[2] == pytest.approx(base.seat_base_height + 0.05)
    assert p["door_plane"].size[0] == pytest.approx(1.1)


def test_box_mesh_bounds_and_outward_faces(layout):
    for part in mk.build_parts(layout):
        verts, faces = mk.box_mesh(part)
        assert verts.min(axis=0) == pytest.approx(part.lower)
        assert verts.max(axis=0) == pytest.approx(part.upper)
        if part.name == "door_plane":
            assert verts.shape == (4, 3) and len(faces) == 1
            assert np.all(verts[:, 1] == 0.0)
            continue
        assert verts.shape == (8, 3) and len(faces) == 6
        centre = np.asarray(part.centre)
        for face in faces:
            a, b, c = (verts[i] for i in face[:3])
            normal = np.cross(b - a, c - b)
            assert np.dot(normal, verts[list(face)].mean(axis=0) - centre) > 0, (part.name, face)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"d": 0.0}, "d must be greater than zero"),
        ({"sill_height": -0.1}, "sill_height must be greater than zero"),
        ({"d": 0.1}, "roof rail"),
        ({"d": math.nan}, "not a finite number"),
        ({"d": "high"}, "d must be a number, got 'high'"),
    ],
)
def test_bad_layouts_give_a_layout_error(changes, message):
    from dataclasses import replace

    bad = replace(lay.preset("car1_small_wagon"), **changes)
    with pytest.raises(LayoutError, match=message):
        mk.build_parts(bad)
