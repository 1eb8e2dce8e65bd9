"""Where the motion map sits in a 3D View region, and region pixel <-> map point.

The Blender pick (blender/ops_map.py) draws the map as a square in a corner of the View's main
region and turns clicks on it into map points.  The geometry is kept here, pure, so it is tested
without Blender: with region overlap on, the toolbar, the sidebar, the redo panel (HUD) and the tool
header are drawn *over* the main region, and because window modal handlers run before region
handlers, a click on one of them would be taken by the pick if the square lay under it.  So the square
is placed clear of those occupied rectangles, and a pixel inside one of them never counts as a pick.

Rectangles are ``(x0, y0, x1, y1)`` in region pixels (origin bottom left, x1/y1 exclusive); the map
square is ``(x0, y0, side)``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol

Rect = tuple[float, float, float, float]
Square = tuple[float, float, float]

MAP_PIXELS = 280
"""Side of the map drawn in the 3D View, in pixels at UI scale 1."""
MARGIN = 20
"""Gap between the map and the region's edge or an occupied rectangle, pixels at UI scale 1."""
MIN_SIDE = 48
"""Below this side (pixels at UI scale 1) the map is not shown: too small to pick on."""


class Frame(Protocol):
    """What the geometry needs of core.plot.map_raster.MapFrame."""

    def from_unit(self, u: float, v: float) -> tuple[float, float]: ...
    def to_unit(self, point: Sequence[float]) -> tuple[float, float]: ...


def _overlaps(a: Rect, b: Rect) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def clip_rects(width: float, height: float, occupied: Iterable[Rect]) -> list[Rect]:
    """The occupied rectangles cut to the region, empty ones dropped."""
    out = []
    for x0, y0, x1, y1 in occupied:
        r = (max(x0, 0.0), max(y0, 0.0), min(x1, width), min(y1, height))
        if r[2] - r[0] > 0.5 and r[3] - r[1] > 0.5:
            out.append(r)
    return out


def map_square(width: float, height: float, occupied: Iterable[Rect] = (),
               ui_scale: float = 1.0) -> Square | None:
    """(x0, y0, side) of the map square: as large as MAP_PIXELS (at most 60 % of the region's
    shorter side), as near the bottom-left corner as it fits clear of the occupied rectangles, with
    a margin; smaller when it does not fit; None when not even MIN_SIDE fits."""
    rects = clip_rects(width, height, occupied)
    m = MARGIN * ui_scale
    side = min(MAP_PIXELS * ui_scale, 0.6 * min(width, height))
    xs = sorted({m, *(r[2] + m for r in rects)})
    ys = sorted({m, *(r[3] + m for r in rects)})
    smallest = min(MIN_SIDE * ui_scale, side)
    while side >= smallest:
        best = None
        for y in ys:
            for x in xs:
                if x + side > width or y + side > height:
                    continue
                grown = (x - m, y - m, x + side + m, y + side + m)
                if any(_overlaps(grown, r) for r in rects):
                    continue
                if best is None or x + y < best[0] + best[1]:
                    best = (x, y)
        if best is not None:
            return (best[0], best[1], side)
        side *= 0.8
    return None


def in_rects(x: float, y: float, rects: Iterable[Rect]) -> bool:
    return any(r[0] <= x < r[2] and r[1] <= y < r[3] for r in rects)


def region_to_point(square: Square, frame: Frame, x: float, y: float,
                    clamp: bool = True) -> tuple[tuple[float, float], bool]:
    """Map point under region pixel (x, y), and whether the pixel is inside the map square."""
    x0, y0, side = square
    u, v = (x - x0) / side, (y - y0) / side
    inside = 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0
    if clamp:
        u, v = min(max(u, 0.0), 1.0), min(max(v, 0.0), 1.0)
    return frame.from_unit(u, v), inside


def point_to_region(square: Square, frame: Frame, point: Sequence[float]) -> tuple[float, float]:
    """Region pixel of a map point (the inverse of region_to_point inside the square)."""
    x0, y0, side = square
    u, v = frame.to_unit(point)
    return (x0 + u * side, y0 + v * side)


def bottom_left(rects: Sequence[tuple[float, float, float, float]]) -> int | None:
    """Index of the rectangle nearest the bottom left (lowest, then leftmost): the Quad View region
    the map is drawn and picked in, matching the corner the square prefers."""
    if not rects:
        return None
    return min(range(len(rects)), key=lambda i: (rects[i][1], rects[i][0]))
