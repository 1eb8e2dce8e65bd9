"""Geometry of the car mock-up, computed from a layout without Blender.

The Blender layer only instances these parts; tests check the numbers here and in the scene.
Every solid part is an axis-aligned box (the mock-up in the paper is a rectangular door frame
and a seat); the door plane is a rectangle in y = 0 that is shown but never rendered.
The roof (not in the paper's mock-up, layout.headliner) is a panel over the car floor whose lower
face is the headliner, joined to the roof rail by a vertical cant rail ("roof_side") so that the
door opening stays a closed frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layout import Layout, validate

FRAME_THICKNESS = 0.04
"""Cross-section of the roof rail and pillars (m)."""
SILL_BOTTOM = 0.15
"""Height of the sill's lower face above the ground (ground clearance of the rocker)."""
GROUND_SIZE = 6.0
FLOOR_LENGTH = 1.6
FLOOR_DEPTH = 1.1
SEAT_SIZE = (0.50, 0.50, 0.12)
"""Cushion length (along the car), width (across) and thickness."""
BACKREST_SIZE = (0.10, 0.50, 0.65)
ROOF_THICKNESS = 0.03
"""Thickness of the roof panel over the seat (m); its lower face is the headliner."""


@dataclass(frozen=True)
class Part:
    """One mock-up part: an axis-aligned box (or a plane when one size is zero)."""

    name: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    render: bool = True
    """False for helpers such as the door plane: visible in the viewport, never in renders."""

    @property
    def lower(self) -> np.ndarray:
        return np.asarray(self.centre) - 0.5 * np.asarray(self.size)

    @property
    def upper(self) -> np.ndarray:
        return np.asarray(self.centre) + 0.5 * np.asarray(self.size)


def _box(name: str, lower: tuple[float, float, float], upper: tuple[float, float, float],
         render: bool = True) -> Part:
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    return Part(name, tuple(map(float, (lo + hi) / 2)), tuple(map(float, hi - lo)), render)


def build_parts(layout: Layout) -> list[Part]:
    """All parts of the mock-up for a layout, in metres, Z up (see layout.py for the frame)."""
    layout = validate(layout)
    half_w = layout.door_width / 2.0
    t = FRAME_THICKNESS
    sill_z = layout.sill_height
    roof_z = layout.roof_rail_height
    fwd = layout.forward
    seat_x, seat_y, seat_z = layout.seat_centre
    cushion_l, cushion_w, cushion_t = SEAT_SIZE
    back_l, back_w, back_h = BACKREST_SIZE
    back_x = seat_x - fwd * (cushion_l / 2 + back_l / 2)
    floor_y0 = layout.sill_width
    parts = [
        _box("ground", (-GROUND_SIZE / 2, -GROUND_SIZE / 2, -0.01), (GROUND_SIZE / 2, GROUND_SIZE / 2, 0.0)),
        _box("roof_rail", (-half_w - t, -t / 2, roof_z), (half_w + t, t / 2, roof_z + t)),
        # the pillar on +X is the front one when the car faces +X (door on the right)
        _box("pillar_front" if fwd > 0 else "pillar_rear",
             (half_w, -t / 2, sill_z), (half_w + t, t / 2, roof_z)),
        _box("pillar_rear" if fwd > 0 else "pillar_front",
             (-half_w - t, -t / 2, sill_z), (-half_w, t / 2, roof_z)),
        _box("sill", (-half_w - t, 0.0, min(SILL_BOTTOM, sill_z / 2)),
             (half_w + t, layout.sill_width, sill_z)),
        _box("car_floor", (-FLOOR_LENGTH / 2, floor_y0, layout.floor_height - 0.02),
             (FLOOR_LENGTH / 2, floor_y0 + FLOOR_DEPTH, layout.floor_height)),
        _box("seat_cushion", (seat_x - cushion_l / 2, seat_y - cushion_w / 2, seat_z - cushion_t),
             (seat_x + cushion_l / 2, seat_y + cushion_w / 2, seat_z)),
        _box("seat_back", (back_x - back_l / 2, seat_y - back_w / 2, seat_z - cushion_t),
             (back_x + back_l / 2, seat_y + back_w / 2, seat_z - cushion_t + back_h)),
        _box("door_plane", (-half_w, 0.0, sill_z), (half_w, 0.0, roof_z), render=False),
        _box("roof", (-FLOOR_LENGTH / 2, -t / 2, layout.headliner_height),
             (FLOOR_LENGTH / 2, floor_y0 + FLOOR_DEPTH, layout.headliner_height + ROOF_THICKNESS)),
    ]
    if layout.headliner > t:  # the cant rail between the top of the roof rail and the roof panel
        parts.append(_box("roof_side", (-half_w - t, -t / 2, roof_z + t),
                          (half_w + t, t / 2, layout.headliner_height)))
    return sorted(parts, key=lambda p: p.name)


def door_opening(layout: Layout) -> tuple[tuple[float, float], tuple[float, float]]:
    """Clear opening in the door plane: ((x_min, x_max), (z_min, z_max))."""
    half_w = layout.door_width / 2.0
    return (-half_w, half_w), (layout.sill_height, layout.roof_rail_height)


def box_mesh(part: Part) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    """Vertices and quad faces of a part (8 verts / 6 faces, or 4 / 1 for a plane)."""
    lo, hi = part.lower, part.upper
    flat = [i for i, s in enumerate(part.size) if s == 0.0]
    if flat:
        axis = flat[0]
        u, v = [i for i in range(3) if i != axis]
        corners = []
        for a, b in ((lo[u], lo[v]), (hi[u], lo[v]), (hi[u], hi[v]), (lo[u], hi[v])):
            p = np.array(lo, float)
            p[u], p[v] = a, b
            corners.append(p)
        return np.array(corners), [(0, 1, 2, 3)]
    verts = np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return verts, faces
