"""Map rasterisation: variance shading, dots, marker, legend, PNG encoding (decoded with zlib)."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from ingress_addon.core.plot import map_raster as raster


def decode_png(data: bytes) -> np.ndarray:
    """Minimal PNG reader for our own files (8-bit RGBA, filter 0): (H, W, 4) uint8, top row first."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, kind
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    w, h, depth, colour, *_ = ihdr
    assert (depth, colour) == (8, 6)
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + 4 * w)
    assert np.all(raw[:, 0] == 0)
    return raw[:, 1:].reshape(h, w, 4)


def test_shading_monotonic_in_variance():
    var = np.linspace(0.0, 1.0, 200).reshape(1, -1)
    img = raster.shade_variance(var, 0.0, 1.0)
    g = img[0, :, 0]
    assert np.all(np.diff(g) < 0)  # strictly lighter where the variance is lower
    assert g[0] == pytest.approx(raster.LIGHT) and g[-1] == pytest.approx(raster.DARK)
    assert np.all(img[..., 3] == 1.0) and np.all(img[..., 0] == img[..., 1])
    clipped = raster.shade_variance(np.array([[-1.0, 2.0, np.nan]]), 0.0, 1.0)[0, :, 0]
    assert clipped.tolist() == pytest.approx([raster.LIGHT, raster.DARK, raster.DARK])


def test_frame_pixel_latent_round_trip():
    f = raster.MapFrame((-2.0, 2.0, -1.0, 3.0), 101, 51, row0=7)
    pts = np.array([[-2.0, -1.0], [2.0, 3.0], [0.0, 1.0]])
    px = f.to_pixel(pts)
    np.testing.assert_allclose(px, [[0, 7], [100, 57], [50, 32]])
    np.testing.assert_allclose(f.to_latent(px), pts)
    assert f.to_unit(f.from_unit(0.25, 0.75)) == pytest.approx((0.25, 0.75))


def test_dots_where_expected_with_their_colours():
    var = np.zeros((100, 120))
    bounds = (0.0, 11.9, 0.0, 9.9)  # 0.1 latent per pixel
    pts = np.array([[2.0, 3.0], [9.0, 7.0], [6.0, 1.0]])
    keys = ["A_head_first", "B_hips_first", ""]
    img = raster.render_map(var, bounds, pts, keys, vmin=0.0, vmax=1.0, dot_radius=3)
    cols = img.colours
    assert list(cols) == ["A_head_first", "B_hips_first", ""]
    assert cols["A_head_first"] == raster.PALETTE[0] and cols[""] == raster.UNLABELLED
    for (x, y), k in zip(pts, keys):
        col, row = int(round(x * 10)), int(round(y * 10))
        np.testing.assert_allclose(img.rgba[row, col, :3], cols[k], atol=1e-6)
        np.testing.assert_allclose(img.rgba[row, col + 4, :3], raster.OUTLINE, atol=1e-6)  # outline ring
        np.testing.assert_allclose(img.rgba[row, col + 7, :3], (1, 1, 1), atol=1e-6)  # background
    # row 0 is the bottom of the map: a point at small y lands in a low row index
    assert img.rgba[10, 60, 0] != 1.0 and img.rgba[90, 60, 0] == 1.0


def test_marker_drawn_at_point():
    var = np.full((80, 80), 0.5)
    img = raster.render_map(var, (0, 7.9, 0, 7.9), np.zeros((0, 2)), [], point=(4.0, 2.0), vmin=0, vmax=1)
    r = 2 * raster.default_dot_radius(80, 80) + 1
    c0, r0 = 40, 20
    np.testing.assert_allclose(img.rgba[r0, c0, :3], (0, 0, 0))  # cross-hair centre
    np.testing.assert_allclose(img.rgba[r0, c0 + int(r), :3], (1, 1, 1))  # white ring
    assert img.rgba[70, 70, 0] == pytest.approx(raster.LIGHT - (raster.LIGHT - raster.DARK) * 0.5)


def test_legend_band_below_map_with_swatches():
    var = np.zeros((160, 160))
    img = raster.render_map(var, (0, 1, 0, 1), [[0.5, 0.5], [0.2, 0.2]], ["A_head_first", "B_hips_first"],
                       legend=True, legend_title="strategy")
    band = img.frame.row0
    assert band > 0 and img.rgba.shape == (160 + band, 160, 4)
    legend = img.rgba[:band, :, :3].reshape(-1, 3)
    for rgb in img.colours.values():
        assert np.any(np.all(np.isclose(legend, rgb, atol=1e-6), axis=1))  # a swatch of each colour
    assert np.any(legend.sum(axis=1) < 0.2)  # lettering
    # the map part is unchanged by the legend: dot at (0.5, 0.5) is at map row 80
    assert tuple(img.rgba[band + 80, 80, :3]) == pytest.approx(img.colours["A_head_first"])


def test_font_covers_labels():
    for ch in "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-. :/(),":
        assert raster.FONT[ch].shape == (5, 3)
    assert len({raster.FONT[c].tobytes() for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"}) == 36


def test_png_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    rgba = rng.random((37, 53, 4)).astype(np.float32)
    path = tmp_path / "map.png"
    raster.write_png(path, rgba)
    got = decode_png(path.read_bytes())
    expect = (np.clip(rgba, 0, 1) * 255 + 0.5).astype(np.uint8)[::-1]  # PNG is top row first
    np.testing.assert_array_equal(got, expect)
    assert [p.name for p in tmp_path.iterdir()] == ["map.png"]  # no temporary left


def test_png_rgb_gets_opaque_alpha():
    got = decode_png(raster.encode_png(np.ones((2, 3, 3))))
    assert got.shape == (2, 3, 4) and np.all(got == 255)


def test_write_png_failure_leaves_nothing(tmp_path):
    with pytest.raises(ValueError):
        raster.write_png(tmp_path / "bad.png", np.zeros((4, 4)))
    assert list(tmp_path.iterdir()) == []


def test_render_motion_map_uses_absolute_shading():
    from ingress_addon.core.map import gplvm, motion_map

    rng = np.random.default_rng(0)
    y = np.vstack([rng.normal(0, 0.1, (6, 10)), rng.normal(1, 0.1, (6, 10))])
    ts = motion_map.TrainingSet(y, [f"m{i}" for i in range(12)], ["a"] * 6 + ["b"] * 6, ["car1", "car2"] * 6,
                       ["1"] * 12)
    mm = motion_map.train_map(ts, max_iters=100)
    img = raster.render_motion_map(mm, 90, point=mm.group_centres()["a"])
    var = mm.variance_grid(90)
    expect = raster.shade_variance(var, 0.0, mm.prior_variance)
    # far corner pixel: no dot, no marker
    assert img.rgba[0, 0, 0] == pytest.approx(expect[0, 0, 0])
    assert isinstance(mm.model, gplvm.GPLVM)
    by_layout = raster.render_motion_map(mm, 90, colour_by="layout")
    assert list(by_layout.colours) == ["car1", "car2"]
    with pytest.raises(ValueError):
        raster.render_motion_map(mm, 90, colour_by="subject")


def test_dots_clipped_at_the_edges():
    var = np.zeros((40, 50))
    pts = np.array([[0.0, 0.0], [4.9, 3.9], [-3.0, 1.0], [100.0, 100.0]])  # corners, and off the map
    img = raster.render_map(var, (0.0, 4.9, 0.0, 3.9), pts, ["a", "b", "c", "d"], vmin=0, vmax=1,
                            dot_radius=3)
    np.testing.assert_allclose(img.rgba[0, 0, :3], img.colours["a"])
    np.testing.assert_allclose(img.rgba[39, 49, :3], img.colours["b"])
    np.testing.assert_allclose(img.rgba[0, 3, :3], img.colours["a"])  # radius 3 along the edge
    np.testing.assert_allclose(img.rgba[0, 4, :3], raster.OUTLINE)
    coloured = ~np.all(img.rgba[..., :3] == 1.0, axis=2)
    yy, xx = np.mgrid[0:5, 0:5]
    quarter = int(np.count_nonzero(np.hypot(xx, yy) <= 4))  # disc + outline inside the image
    assert coloured.sum() == 2 * quarter  # only the two corner dots; the others are off the map
