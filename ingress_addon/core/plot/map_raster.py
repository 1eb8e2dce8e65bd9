"""Rasterise the motion map into an RGBA image, and write PNG files (pure numpy + zlib).

Image convention: float32 (H, W, 4) in 0..1, **row 0 at the bottom** (the map's ymin), as
``gplvm.variance_grid`` returns it and as Blender's image / preview pixels expect.  ``encode_png``
flips the rows, since PNG stores the top row first.

What is drawn:

* predictive-variance shading, grey: lighter = more certain (Lawrence's figures), linear in the
  variance between ``vmin`` (white) and ``vmax`` (dark grey), strictly decreasing in between;
* one dot per motion, coloured by its group key (strategy label or layout) with a dark outline;
  colours come from the Okabe-Ito colour-blind-safe palette in sorted-key order, unlabelled
  motions are grey;
* the chosen point: a white ring with a black outline and a cross-hair;
* optionally a legend band under the map (swatch + name per group, then a variance bar), lettered
  with a tiny built-in 3 x 5 bitmap font (upper case, digits, ``_ - . : / ( ) ,``).  The Blender
  panel draws its legend as UI rows instead.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "MapFrame",
    "MapImage",
    "category_colours",
    "encode_png",
    "render_map",
    "render_motion_map",
    "shade_variance",
    "write_png",
]

PALETTE: tuple[tuple[float, float, float], ...] = tuple(
    (r / 255.0, g / 255.0, b / 255.0)
    for r, g, b in (
        (230, 159, 0),    # orange
        (0, 114, 178),    # blue
        (0, 158, 115),    # bluish green
        (204, 121, 167),  # reddish purple
        (213, 94, 0),     # vermillion
        (86, 180, 233),   # sky blue
        (240, 228, 66),   # yellow
        (120, 60, 20),    # brown
    )
)
"""Okabe-Ito colours (colour-blind safe), brown added for an eighth group; then it cycles."""
UNLABELLED = (0.55, 0.55, 0.55)
OUTLINE = (0.08, 0.08, 0.08)
LIGHT = 1.0
DARK = 0.22


# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MapFrame:
    """Where the map sits in the image and which latent rectangle it shows.

    Pixel (column i, row j) of the map area has its centre at latent
    x = xmin + i (xmax - xmin) / (width - 1), y = ymin + j (ymax - ymin) / (height - 1), the same
    sampling as ``gplvm.variance_grid``.  ``row0`` is the first image row of the map area (the
    legend band, if any, lies below it).
    """

    bounds: tuple[float, float, float, float]
    width: int
    height: int
    row0: int = 0

    def to_pixel(self, points: Any) -> np.ndarray:
        """Latent (M, 2) -> fractional pixel (column, image row) (M, 2)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        xmin, xmax, ymin, ymax = self.bounds
        col = (p[:, 0] - xmin) / (xmax - xmin) * (self.width - 1)
        row = (p[:, 1] - ymin) / (ymax - ymin) * (self.height - 1) + self.row0
        return np.stack([col, row], axis=1)

    def to_latent(self, pixels: Any) -> np.ndarray:
        """Fractional pixel (column, image row) (M, 2) -> latent (M, 2)."""
        q = np.atleast_2d(np.asarray(pixels, dtype=float))
        xmin, xmax, ymin, ymax = self.bounds
        x = xmin + q[:, 0] / (self.width - 1) * (xmax - xmin)
        y = ymin + (q[:, 1] - self.row0) / (self.height - 1) * (ymax - ymin)
        return np.stack([x, y], axis=1)

    def from_unit(self, u: float, v: float) -> tuple[float, float]:
        """Latent point at fractions (u, v) in 0..1 of the map area (0, 0 = bottom left)."""
        xmin, xmax, ymin, ymax = self.bounds
        return (xmin + u * (xmax - xmin), ymin + v * (ymax - ymin))

    def to_unit(self, point: Sequence[float]) -> tuple[float, float]:
        """Fractions (u, v) of the map area of a latent point (outside 0..1 when off the map)."""
        xmin, xmax, ymin, ymax = self.bounds
        return ((point[0] - xmin) / (xmax - xmin), (point[1] - ymin) / (ymax - ymin))


@dataclass
class MapImage:
    """A rendered map: ``rgba`` (H, W, 4) float32, row 0 at the bottom; ``frame`` maps pixels to
    latent points; ``colours`` {group key: rgb} in legend order (unlabelled last, as "")."""

    rgba: np.ndarray
    frame: MapFrame
    colours: dict[str, tuple[float, float, float]] = field(default_factory=dict)


def category_colours(keys: Sequence[str]) -> dict[str, tuple[float, float, float]]:
    """{key: rgb} for the distinct keys, sorted, palette order; "" (no label) is grey, last."""
    named = sorted({k for k in keys if k})
    out = {k: PALETTE[i % len(PALETTE)] for i, k in enumerate(named)}
    if any(not k for k in keys):
        out[""] = UNLABELLED
    return out


# --------------------------------------------------------------------------------------------
# drawing primitives (all in place on a (H, W, 4) float image, row 0 at the bottom)
# --------------------------------------------------------------------------------------------


def shade_variance(variance: np.ndarray, vmin: float | None = None, vmax: float | None = None) -> np.ndarray:
    """Grey RGBA image of a variance grid: vmin -> LIGHT (white), vmax -> DARK, linear between.

    Defaults: the grid's own min and max.  NaN shows as DARK (unknown).
    """
    var = np.asarray(variance, dtype=np.float64)
    lo = float(np.nanmin(var)) if vmin is None else float(vmin)
    hi = float(np.nanmax(var)) if vmax is None else float(vmax)
    span = hi - lo if hi > lo else 1.0
    t = np.clip((var - lo) / span, 0.0, 1.0)
    t = np.where(np.isfinite(t), t, 1.0)
    g = (LIGHT - (LIGHT - DARK) * t).astype(np.float32)
    out = np.empty(var.shape + (4,), dtype=np.float32)
    out[..., 0] = g
    out[..., 1] = g
    out[..., 2] = g
    out[..., 3] = 1.0
    return out


def _patch(img: np.ndarray, cx: float, cy: float, reach: float):
    h, w = img.shape[:2]
    c0, c1 = max(int(np.floor(cx - reach)), 0), min(int(np.ceil(cx + reach)) + 1, w)
    r0, r1 = max(int(np.floor(cy - reach)), 0), min(int(np.ceil(cy + reach)) + 1, h)
    if c0 >= c1 or r0 >= r1:
        return None
    yy, xx = np.mgrid[r0:r1, c0:c1]
    dist = np.hypot(xx - cx, yy - cy)
    return (slice(r0, r1), slice(c0, c1)), dist


def draw_disc(img: np.ndarray, cx: float, cy: float, radius: float, rgb: Sequence[float],
              outline: Sequence[float] | None = OUTLINE, width: float = 1.0) -> None:
    """A filled disc of ``radius`` pixels at (column cx, row cy) with an outline ring ``width`` wide."""
    got = _patch(img, cx, cy, radius + width + 1)
    if got is None:
        return
    sl, dist = got
    view = img[sl]
    if outline is not None:
        view[dist <= radius + width, :3] = outline
    view[dist <= radius, :3] = rgb


def _disc_stamp(radius: float, width: float = 1.0) -> tuple[np.ndarray, np.ndarray, int]:
    """Boolean (fill, outline) masks of a disc centred on a pixel, and their half size."""
    half = int(np.ceil(radius + width))
    yy, xx = np.mgrid[-half:half + 1, -half:half + 1]
    dist = np.hypot(xx, yy)
    fill = dist <= radius
    return fill, (dist <= radius + width) & ~fill, half


def stamp_discs(img: np.ndarray, centres: np.ndarray, colours: Sequence[Sequence[float]], radius: float,
                outline: Sequence[float] = OUTLINE, width: float = 1.0) -> None:
    """Many discs at once, each snapped to its nearest pixel (one precomputed mask for all of them);
    later discs are drawn over earlier ones."""
    h, w = img.shape[:2]
    fill, ring, half = _disc_stamp(radius, width)
    for (cx, cy), rgb in zip(np.rint(centres).astype(int), colours):
        r0, r1, c0, c1 = cy - half, cy + half + 1, cx - half, cx + half + 1
        if r1 <= 0 or c1 <= 0 or r0 >= h or c0 >= w:
            continue
        mr0, mc0 = max(0, -r0), max(0, -c0)
        mr1, mc1 = fill.shape[0] - max(0, r1 - h), fill.shape[1] - max(0, c1 - w)
        view = img[max(r0, 0):min(r1, h), max(c0, 0):min(c1, w), :3]
        view[ring[mr0:mr1, mc0:mc1]] = outline
        view[fill[mr0:mr1, mc0:mc1]] = rgb


def draw_marker(img: np.ndarray, cx: float, cy: float, radius: float) -> None:
    """The chosen point: white ring with black edges and a short black cross-hair in the middle."""
    got = _patch(img, cx, cy, radius + 2.5)
    if got is None:
        return
    sl, dist = got
    view = img[sl]
    view[np.abs(dist - radius) <= 2.0, :3] = (0.0, 0.0, 0.0)
    view[np.abs(dist - radius) <= 1.0, :3] = (1.0, 1.0, 1.0)
    rr, cc = np.mgrid[sl]
    arm = max(radius - 2.5, 1.0)
    cross = ((np.abs(rr - cy) <= 0.5) | (np.abs(cc - cx) <= 0.5)) & (dist <= arm)
    view[cross, :3] = (0.0, 0.0, 0.0)


# 3 x 5 bitmap font: five rows (top first) of three columns per glyph.
_FONT_ROWS: dict[str, tuple[str, ...]] = {
    "A": (".#.", "#.#", "###", "#.#", "#.#"), "B": ("##.", "#.#", "##.", "#.#", "##."),
    "C": (".##", "#..", "#..", "#..", ".##"), "D": ("##.", "#.#", "#.#", "#.#", "##."),
    "E": ("###", "#..", "##.", "#..", "###"), "F": ("###", "#..", "##.", "#..", "#.."),
    "G": (".##", "#..", "#.#", "#.#", ".##"), "H": ("#.#", "#.#", "###", "#.#", "#.#"),
    "I": ("###", ".#.", ".#.", ".#.", "###"), "J": ("..#", "..#", "..#", "#.#", ".#."),
    "K": ("#.#", "#.#", "##.", "#.#", "#.#"), "L": ("#..", "#..", "#..", "#..", "###"),
    "M": ("#.#", "###", "###", "#.#", "#.#"), "N": ("##.", "#.#", "#.#", "#.#", "#.#"),
    "O": (".#.", "#.#", "#.#", "#.#", ".#."), "P": ("##.", "#.#", "##.", "#..", "#.."),
    "Q": (".#.", "#.#", "#.#", "##.", ".##"), "R": ("##.", "#.#", "##.", "#.#", "#.#"),
    "S": (".##", "#..", ".#.", "..#", "##."), "T": ("###", ".#.", ".#.", ".#.", ".#."),
    "U": ("#.#", "#.#", "#.#", "#.#", "###"), "V": ("#.#", "#.#", "#.#", "#.#", ".#."),
    "W": ("#.#", "#.#", "###", "###", "#.#"), "X": ("#.#", "#.#", ".#.", "#.#", "#.#"),
    "Y": ("#.#", "#.#", ".#.", ".#.", ".#."), "Z": ("###", "..#", ".#.", "#..", "###"),
    "0": ("###", "#.#", "#.#", "#.#", "###"), "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("##.", "..#", ".#.", "#..", "###"), "3": ("##.", "..#", ".#.", "..#", "##."),
    "4": ("#.#", "#.#", "###", "..#", "..#"), "5": ("###", "#..", "##.", "..#", "##."),
    "6": (".##", "#..", "###", "#.#", "###"), "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"), "9": ("###", "#.#", "###", "..#", "##."),
    "_": ("...", "...", "...", "...", "###"), "-": ("...", "...", "###", "...", "..."),
    ".": ("...", "...", "...", "...", ".#."), " ": ("...", "...", "...", "...", "..."),
    ":": ("...", ".#.", "...", ".#.", "..."), "/": ("..#", "..#", ".#.", "#..", "#.."),
    "(": (".#.", "#..", "#..", "#..", ".#."), ")": (".#.", "..#", "..#", "..#", ".#."),
    ",": ("...", "...", "...", ".#.", "#.."), "?": ("##.", "..#", ".#.", "...", ".#."),
    "+": ("...", ".#.", "###", ".#.", "..."), "=": ("...", "###", "...", "###", "..."),
}
FONT: dict[str, np.ndarray] = {ch: np.array([[c == "#" for c in row] for row in rows])
                               for ch, rows in _FONT_ROWS.items()}
GLYPH_W, GLYPH_H = 3, 5


def text_width(text: str, scale: int = 1) -> int:
    return max(len(text) * (GLYPH_W + 1) - 1, 0) * scale


def draw_text(img: np.ndarray, x: int, y_top: int, text: str, rgb: Sequence[float], scale: int = 1) -> None:
    """Letter ``text`` with the 3 x 5 font, top-left corner of the first glyph at (x, y_top)."""
    h, w = img.shape[:2]
    for k, ch in enumerate(text.upper()):
        glyph = FONT.get(ch, FONT["?"])
        gx = x + k * (GLYPH_W + 1) * scale
        for r in range(GLYPH_H):
            for c in range(GLYPH_W):
                if not glyph[r, c]:
                    continue
                row_hi = y_top - r * scale
                r0, r1 = max(row_hi - scale + 1, 0), min(row_hi + 1, h)
                c0, c1 = max(gx + c * scale, 0), min(gx + (c + 1) * scale, w)
                if r0 < r1 and c0 < c1:
                    img[r0:r1, c0:c1, :3] = rgb


# --------------------------------------------------------------------------------------------
# the map
# --------------------------------------------------------------------------------------------


def default_dot_radius(width: int, height: int) -> float:
    """Dot radius in pixels for a map of this size: 2 px at 150, 5 px at 400."""
    return max(2.0, float(round(min(width, height) / 80.0)))


def render_map(
    variance: np.ndarray,
    bounds: tuple[float, float, float, float],
    points: Any,
    keys: Sequence[str],
    *,
    point: Sequence[float] | None = None,
    colours: Mapping[str, Sequence[float]] | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
    dot_radius: float | None = None,
    legend: bool = False,
    legend_title: str = "",
) -> MapImage:
    """Compose shading, dots and marker (and optionally a legend band) into one image.

    ``variance`` (ny, nx) sampled over ``bounds`` like ``gplvm.variance_grid``; ``points`` (N, 2)
    latent positions with one group key each in ``keys``; ``point`` the chosen latent point.
    """
    var = np.asarray(variance)
    ny, nx = var.shape
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(keys) != pts.shape[0]:
        raise ValueError(f"{pts.shape[0]} points but {len(keys)} keys")
    cols = dict(colours) if colours is not None else category_colours(keys)
    radius = float(dot_radius) if dot_radius is not None else default_dot_radius(nx, ny)

    map_rgba = shade_variance(var, vmin, vmax)
    scale = max(1, int(round(min(nx, ny) / 160.0)))
    band = _legend_height(cols, nx, scale) if legend else 0
    if band:
        rgba = np.ones((ny + band, nx, 4), dtype=np.float32)
        rgba[band:] = map_rgba
    else:
        rgba = map_rgba
    frame = MapFrame(tuple(float(b) for b in bounds), nx, ny, band)

    pix = frame.to_pixel(pts) if pts.size else np.zeros((0, 2))
    # draw unlabelled first so coloured groups stay on top
    order = sorted(range(len(keys)), key=lambda i: bool(keys[i]))
    sub = rgba[band:]
    if order:
        centres = pix[order] - np.array([0.0, band])
        stamp_discs(sub, centres, [cols.get(keys[i], UNLABELLED) for i in order], radius)
    if point is not None:
        c = frame.to_pixel([point])[0]
        draw_marker(sub, c[0], c[1] - band, radius * 2.0 + 1.0)
    if band:
        _draw_legend(rgba[:band], cols, scale, legend_title)
    return MapImage(rgba=rgba, frame=frame, colours=cols)


def _legend_rows(cols: Mapping[str, Any], width: int, scale: int) -> list[list[str]]:
    rows: list[list[str]] = [[]]
    x = 2 * scale
    for key in cols:
        need = (GLYPH_H + 3) * scale + text_width(key or "unlabelled", scale) + 4 * scale
        if rows[-1] and x + need > width:
            rows.append([])
            x = 2 * scale
        rows[-1].append(key)
        x += need
    return rows


def _legend_height(cols: Mapping[str, Any], width: int, scale: int) -> int:
    line = (GLYPH_H + 3) * scale
    return (len(_legend_rows(cols, width, scale)) + 2) * line + 2 * scale


def _draw_legend(band: np.ndarray, cols: Mapping[str, Sequence[float]], scale: int, title: str) -> None:
    h, w = band.shape[:2]
    line = (GLYPH_H + 3) * scale
    y_top = h - 1 - 2 * scale
    ink = (0.05, 0.05, 0.05)
    if title:
        draw_text(band, 2 * scale, y_top, title, ink, scale)
    y_top -= line
    for row in _legend_rows(cols, w, scale):
        x = 2 * scale
        for key in row:
            sw = GLYPH_H * scale
            r1, r0 = y_top + 1, y_top + 1 - sw
            band[max(r0 - 1, 0):r1 + 1, max(x - 1, 0):x + sw + 1, :3] = OUTLINE
            band[max(r0, 0):r1, x:x + sw, :3] = cols[key]
            x += sw + 3 * scale
            label = key or "unlabelled"
            draw_text(band, x, y_top, label, ink, scale)
            x += text_width(label, scale) + 4 * scale
        y_top -= line
    # variance bar: "certain" (light) .. "no data" (dark)
    x = 2 * scale
    draw_text(band, x, y_top, "certain", ink, scale)
    x += text_width("certain", scale) + 2 * scale
    right = "no data"
    bar_w = max(w - x - text_width(right, scale) - 4 * scale, 4)
    ramp = np.linspace(LIGHT, DARK, bar_w, dtype=np.float32)
    r0, r1 = max(y_top + 1 - GLYPH_H * scale, 0), y_top + 1
    band[max(r0 - 1, 0):r1 + 1, x - 1:x + bar_w + 1, :3] = OUTLINE
    band[r0:r1, x:x + bar_w, :3] = ramp[None, :, None]
    draw_text(band, x + bar_w + 2 * scale, y_top, right, ink, scale)


def render_motion_map(
    motion_map: Any,
    size: int | tuple[int, int] = 150,
    *,
    colour_by: str = "label",
    point: Sequence[float] | None = None,
    legend: bool = False,
    bounds: tuple[float, float, float, float] | None = None,
    variance: np.ndarray | None = None,
) -> MapImage:
    """Render a ``motion_map.MotionMap``: dots coloured by strategy ``label`` or ``layout``.

    Shading is absolute: variance 0 is white, the map's prior variance (no data) dark grey, so two
    renders of the same map agree.  Pass ``variance`` (from ``motion_map.variance_grid(size,
    bounds)``) to reuse a grid when only the point moves.
    """
    b = bounds or motion_map.bounds()
    var = variance if variance is not None else motion_map.variance_grid(size, b)
    keys = motion_map.labels if colour_by == "label" else motion_map.layouts
    if colour_by not in ("label", "layout"):
        raise ValueError(f"colour_by must be 'label' or 'layout', got {colour_by!r}")
    title = "strategy" if colour_by == "label" else "layout"
    return render_map(var, b, motion_map.latent, keys, point=point, vmin=0.0,
                      vmax=motion_map.prior_variance, legend=legend, legend_title=title)


# --------------------------------------------------------------------------------------------
# PNG
# --------------------------------------------------------------------------------------------


def _chunk(kind: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(kind + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def encode_png(rgba: np.ndarray) -> bytes:
    """8-bit RGBA PNG bytes of a float (H, W, 4) image in 0..1 with row 0 at the bottom."""
    img = np.asarray(rgba)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"need an (H, W, 3|4) image, got shape {img.shape}")
    h, w, c = img.shape
    u8 = (np.clip(np.nan_to_num(img[::-1], nan=0.0), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    if c == 3:
        u8 = np.concatenate([u8, np.full((h, w, 1), 255, np.uint8)], axis=2)
    raw = np.zeros((h, 1 + 4 * w), dtype=np.uint8)  # filter type 0 on every row
    raw[:, 1:] = u8.reshape(h, 4 * w)
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr)
            + _chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + _chunk(b"IEND", b""))


def write_png(path: str | os.PathLike, rgba: np.ndarray) -> None:
    """Write ``encode_png(rgba)`` to ``path`` atomically (a temporary file, then a rename)."""
    from ..atomic import write_bytes

    write_bytes(path, encode_png(rgba))


# --------------------------------------------------------------------------------------------
# the map as a figure: axes, ticks, title and a legend in the data's own spelling
# --------------------------------------------------------------------------------------------


def render_map_figure(
    motion_map: Any,
    size: int = 480,
    *,
    colour_by: str = "label",
    points: Mapping[str, Sequence[float]] | None = None,
    title: str | None = None,
    variance: np.ndarray | None = None,
    scale: int = 1,
) -> np.ndarray:
    """The motion map for a report or the README: RGBA (row 0 at the bottom).

    A ``size`` x ``size`` map with latent-axis ticks, a title (what was trained on, how many
    motions), and a legend on the right: each group with its count, the chosen ``points``
    ({label: (x, y)}, numbered markers on the map and named in the legend) and the variance bar.
    """
    from . import font5x7 as f
    from .plot_raster import _fmt, nice_ticks

    s = max(1, int(scale))
    keys = motion_map.labels if colour_by == "label" else motion_map.layouts
    b = motion_map.bounds()
    if points:
        pts = np.array([list(p) for p in points.values()], dtype=float)
        b = (min(b[0], pts[:, 0].min() - 0.5), max(b[1], pts[:, 0].max() + 0.5),
             min(b[2], pts[:, 1].min() - 0.5), max(b[3], pts[:, 1].max() + 0.5))
    image = render_motion_map(motion_map, size, colour_by=colour_by, bounds=b, variance=variance)
    lh = f.H * s
    cols = image.colours
    counts = {k: list(keys).count(k) for k in cols}
    entries = [(f"{k or 'unlabelled'} ({counts[k]})", cols[k]) for k in cols]
    chosen = list((points or {}).items())
    legend_w = max([f.text_width(t, s) for t, _ in entries]
                   + [f.text_width(f"{i + 1} {name}", s) for i, (name, _) in enumerate(chosen)]
                   + [f.text_width("certain   no data", s)]) + 30 * s
    left, bottom, top, right = 52 * s, 40 * s, 28 * s + lh, legend_w + 16 * s
    width, height = left + size + right, bottom + size + top
    img = np.ones((height, width, 4), dtype=np.float32)
    img[bottom:bottom + size, left:left + size] = image.rgba
    frame = MapFrame(tuple(float(v) for v in b), size, size, 0)
    for i, (_name, p) in enumerate(chosen):
        c = frame.to_pixel([p])[0]
        view = img[bottom:bottom + size, left:left + size]
        r = default_dot_radius(size, size) * 2.0 + 1.0
        draw_marker(view, c[0], c[1], r)
        label = str(i + 1)
        tx, ty = int(c[0] + r + 3 * s), int(c[1] + lh // 2)
        view[max(ty - lh - s, 0):ty + 2 * s, max(tx - 2 * s, 0):tx + f.text_width(label, s) + 2 * s, :3] = 1.0
        f.draw_text(view, tx, ty, label, (0.0, 0.0, 0.0), s)
    ink = (0.1, 0.1, 0.1)
    xmin, xmax, ymin, ymax = b
    for t in nice_ticks(xmin, xmax):
        c = left + int(round((t - xmin) / (xmax - xmin) * (size - 1)))
        img[bottom - 4 * s:bottom, c, :3] = ink
        lab = _fmt(t, 0.5)
        f.draw_text(img, c - f.text_width(lab, s) // 2, bottom - 7 * s, lab, ink, s)
    for t in nice_ticks(ymin, ymax):
        r = bottom + int(round((t - ymin) / (ymax - ymin) * (size - 1)))
        img[r, left - 4 * s:left, :3] = ink
        lab = _fmt(t, 0.5)
        f.draw_text(img, left - 6 * s - f.text_width(lab, s), r + lh // 2, lab, ink, s)
    img[bottom - 1, left - 1:left + size + 1, :3] = ink
    img[bottom + size, left - 1:left + size + 1, :3] = ink
    img[bottom - 1:bottom + size + 1, left - 1, :3] = ink
    img[bottom - 1:bottom + size + 1, left + size, :3] = ink
    f.draw_text(img, left + (size - f.text_width("latent 1", s)) // 2, 12 * s, "latent 1", ink, s)
    f.draw_text_up(img, 4 * s, bottom + (size - f.text_width("latent 2", s)) // 2, "latent 2", ink, s)
    if title is None:
        layouts = sorted(set(motion_map.layouts))
        colour = "strategy" if colour_by == "label" else "layout"
        title = (f"Motion map: GPLVM of {motion_map.n} motions in {len(layouts)} layout"
                 f"{'s' if len(layouts) != 1 else ''}, colour = {colour}")
    f.draw_text(img, left, height - 6 * s, title[: max((width - left) // (f.ADVANCE * s), 1)], ink, s)
    # legend
    x0 = left + size + 14 * s
    y = bottom + size - 2 * s
    heading = "strategy" if colour_by == "label" else "layout"
    f.draw_text(img, x0, y, heading, ink, s)
    y -= lh + 6 * s
    for text, rgb in entries:
        sw = lh
        img[y - sw:y + 1, x0:x0 + sw + 2, :3] = OUTLINE
        img[y - sw + 1:y, x0 + 1:x0 + sw + 1, :3] = rgb
        f.draw_text(img, x0 + sw + 8 * s, y, text, ink, s)
        y -= lh + 6 * s
    if chosen:
        y -= 4 * s
        f.draw_text(img, x0, y, "chosen points", ink, s)
        y -= lh + 6 * s
        for i, (name, p) in enumerate(chosen):
            f.draw_text(img, x0, y, f"{i + 1} {name}", ink, s)
            y -= lh + 2 * s
            xy = ", ".join(f"{v:.2f}" if abs(v) >= 0.005 else "0.00" for v in p[:2])
            f.draw_text(img, x0 + 12 * s, y, f"({xy})", (0.35, 0.35, 0.35), s)
            y -= lh + 6 * s
    y -= 4 * s
    f.draw_text(img, x0, y, "variance", ink, s)
    y -= lh + 4 * s
    bar_w = legend_w - 30 * s
    ramp = np.linspace(LIGHT, DARK, bar_w, dtype=np.float32)
    if y - lh > 0:
        img[y - lh - 1:y + 1, x0 - 1:x0 + bar_w + 1, :3] = OUTLINE
        img[y - lh:y, x0:x0 + bar_w, :3] = ramp[None, :, None]
        y -= lh + 4 * s
        f.draw_text(img, x0, y, "certain", ink, s)
        f.draw_text(img, x0 + bar_w - f.text_width("no data", s), y, "no data", ink, s)
    return img
