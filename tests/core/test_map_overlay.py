"""The map square's place in a 3D View region (clear of the toolbar, sidebar and redo panel drawn over
it) and region pixel <-> map point: the geometry the Blender pick uses, tested without Blender."""

from __future__ import annotations

import itertools

import pytest

from ingress_addon.core.plot import map_overlay as mo
from ingress_addon.core.plot.map_raster import MapFrame

FRAME = MapFrame((-2.0, 2.0, -1.0, 3.0), 200, 200)


def _overlap(square, rect) -> bool:
    x0, y0, s = square
    return x0 < rect[2] and rect[0] < x0 + s and y0 < rect[3] and rect[1] < y0 + s


def test_free_region_puts_the_full_map_bottom_left():
    x0, y0, side = mo.map_square(1000, 800)
    assert side == mo.MAP_PIXELS and (x0, y0) == (mo.MARGIN, mo.MARGIN)


def test_small_region_gets_a_smaller_map():
    assert mo.map_square(200, 150, ui_scale=2.0)[2] == pytest.approx(90.0)


def test_square_avoids_toolbar_redo_panel_and_sidebar():
    toolbar = (0, 0, 40, 800)
    hud = (40, 0, 300, 180)  # the redo panel, bottom left, right of the toolbar
    sidebar = (700, 0, 1000, 800)
    sq = mo.map_square(1000, 800, [toolbar, hud, sidebar])
    assert sq is not None and sq[2] == mo.MAP_PIXELS
    for r in (toolbar, hud, sidebar):
        assert not _overlap(sq, r)
    assert sq[0] + sq[2] <= 700 - mo.MARGIN


def test_narrow_view_with_sidebar_shrinks_or_hides_the_map():
    sidebar = (150, 0, 400, 600)  # a narrow view: the sidebar covers most of it
    sq = mo.map_square(400, 600, [(0, 0, 40, 600), sidebar])
    assert sq is not None and sq[2] < mo.MAP_PIXELS and not _overlap(sq, sidebar)
    assert mo.map_square(300, 600, [(0, 0, 300, 600)]) is None  # nothing free: no map


def test_square_never_overlaps_random_layouts():
    for w, h, hx, hy in itertools.product((500, 900), (400, 700), (40, 200), (0, 150)):
        rects = [(0, 0, 40, h), (hx, hy, hx + 250, hy + 160), (w - 260, 0, w, h)]
        sq = mo.map_square(w, h, rects)
        if sq is not None:
            assert all(not _overlap(sq, r) for r in rects)
            assert sq[0] >= 0 and sq[1] >= 0 and sq[0] + sq[2] <= w and sq[1] + sq[2] <= h


def test_pixel_point_round_trip_and_clamp():
    sq = (56.0, 20.0, 280.0)
    x0, y0, side = sq
    point, inside = mo.region_to_point(sq, FRAME, x0 + side / 2, y0 + side / 4)
    assert inside and point == pytest.approx((0.0, 0.0))
    assert mo.point_to_region(sq, FRAME, point) == pytest.approx((x0 + side / 2, y0 + side / 4))
    point, inside = mo.region_to_point(sq, FRAME, x0 - 50, y0 + side + 50)
    assert not inside and point == pytest.approx((-2.0, 3.0))


def test_in_rects_and_bottom_left():
    rects = [(0, 0, 10, 10), (20, 20, 30, 30)]
    assert mo.in_rects(5, 5, rects) and mo.in_rects(25, 29, rects) and not mo.in_rects(15, 15, rects)
    assert not mo.in_rects(10, 5, rects)  # x1 is exclusive
    quads = [(0, 400, 500, 400), (500, 400, 500, 400), (0, 0, 500, 400), (500, 0, 500, 400)]
    assert mo.bottom_left(quads) == 2 and mo.bottom_left([]) is None
