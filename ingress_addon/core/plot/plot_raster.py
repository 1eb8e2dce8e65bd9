"""Line plots rasterised with numpy (no matplotlib in the extension), for the report PNGs.

``line_plot`` draws curves over normalised time 0..1 with axes, ticks, a title, a legend, dashed
vertical lines at the events (labelled E1..E8) and optional horizontal reference lines (a
clearance margin).  Images follow core.plot.map_raster's convention: float32 (H, W, 4), row 0 at the
bottom, written with ``map_raster.write_png``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import font5x7 as font

INK = (0.1, 0.1, 0.1)
GRID = (0.88, 0.88, 0.88)
EVENT = (0.45, 0.45, 0.45)
COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.447, 0.698), (0.835, 0.369, 0.0), (0.0, 0.620, 0.451), (0.800, 0.475, 0.655),
    (0.902, 0.624, 0.0), (0.337, 0.706, 0.914), (0.35, 0.35, 0.35), (0.6, 0.2, 0.1),
)
"""Okabe-Ito colours (colour-blind safe), in the order the series come."""


@dataclass
class Series:
    label: str
    x: np.ndarray
    """0..1 (normalised time)."""
    y: np.ndarray
    colour: tuple[float, float, float] | None = None
    width: int = 2


def nice_ticks(lo: float, hi: float, target: int = 5) -> list[float]:
    """Round tick values (1, 2 or 5 x 10^k apart) inside lo..hi, as near ``target`` of them as can be."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return []
    if hi <= lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(target, 1)
    mag = 10.0 ** np.floor(np.log10(raw))

    def count(step: float) -> int:
        return int(np.floor(hi / step + 1e-9) - np.ceil(lo / step - 1e-9)) + 1

    step = min((m * mag for m in (1.0, 2.0, 5.0, 10.0)), key=lambda st: (abs(count(st) - target), -st))
    first = np.ceil(lo / step - 1e-9) * step
    ticks = np.arange(first, hi + step * 1e-6, step)
    return [float(round(t, 10)) + 0.0 for t in ticks]


def _fmt(v: float, step: float) -> str:
    decimals = max(0, int(-np.floor(np.log10(step) + 1e-9))) if step < 1 else 0
    text = f"{v:.{decimals}f}"
    return "0" if text in ("-0", "-0.0", "-0.00") else text


def _polyline(img: np.ndarray, xs: np.ndarray, ys: np.ndarray, rgb, width: int) -> None:
    """Connect pixel points (columns xs, rows ys); NaN breaks the line."""
    h, w = img.shape[:2]
    colour = np.asarray(rgb, dtype=np.float32)
    for k in range(len(xs) - 1):
        x0, y0, x1, y1 = xs[k], ys[k], xs[k + 1], ys[k + 1]
        if not np.isfinite([x0, y0, x1, y1]).all():
            continue
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 2
        t = np.linspace(0.0, 1.0, n)
        px = np.rint(x0 + t * (x1 - x0)).astype(int)
        py = np.rint(y0 + t * (y1 - y0)).astype(int)
        for dx in range(-(width // 2), width - width // 2):
            for dy in range(-(width // 2), width - width // 2):
                cx, cy = px + dx, py + dy
                ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
                img[cy[ok], cx[ok], :3] = colour


def line_plot(series: Sequence[Series], *, title: str, y_label: str, x_label: str = "normalised time",
              events: Sequence[tuple[float, str]] = (), hlines: Sequence[tuple[float, str, tuple]] = (),
              width: int = 760, height: int = 320, y_range: tuple[float, float] | None = None,
              scale: int = 1) -> np.ndarray:
    """An RGBA plot image (row 0 at the bottom) of ``series`` over x in 0..1."""
    s = scale
    img = np.ones((height, width, 4), dtype=np.float32)
    lh = font.H * s
    left, right, bottom, top = 64 * s, 12 * s, 38 * s, 30 * s + lh
    pw, ph = width - left - right, height - bottom - top
    if pw < 40 or ph < 40:
        raise ValueError(f"plot {width}x{height} is too small")
    ys = [np.asarray(x.y, float) for x in series] + [np.array([v for v, _, _ in hlines], float)]
    finite = np.concatenate([y[np.isfinite(y)] for y in ys]) if ys else np.zeros(0)
    if y_range is not None:
        lo, hi = y_range
    elif finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        pad = 0.06 * (hi - lo) if hi > lo else 1.0
        lo, hi = lo - pad, hi + pad
    else:
        lo, hi = 0.0, 1.0
    ticks = nice_ticks(lo, hi)
    step = ticks[1] - ticks[0] if len(ticks) > 1 else 1.0

    def col(x):
        return left + np.asarray(x, float) * (pw - 1)

    def row(y):
        return bottom + (np.asarray(y, float) - lo) / (hi - lo) * (ph - 1)

    # grid and y ticks
    for t in ticks:
        r = int(round(float(row(t))))
        img[r, left:left + pw, :3] = GRID
        label = _fmt(t, step)
        font.draw_text(img, left - 6 * s - font.text_width(label, s), r + lh // 2, label, INK, s)
        img[r, left - 4 * s:left, :3] = INK
    for xt in np.linspace(0.0, 1.0, 6):
        c = int(round(float(col(xt))))
        img[bottom:bottom + ph, c, :3] = GRID
        img[bottom - 4 * s:bottom, c, :3] = INK
        label = f"{xt:.1f}"
        font.draw_text(img, c - font.text_width(label, s) // 2, bottom - 7 * s, label, INK, s)
    # events: dashed verticals, labels staggered on two rows when close
    last_x = -1e9
    stagger = 0
    for x, name in sorted(events):
        if not np.isfinite(x):
            continue
        c = int(round(float(col(np.clip(x, 0.0, 1.0)))))
        dash = np.arange(bottom, bottom + ph)
        dash = dash[(dash // (4 * s)) % 2 == 0]
        img[dash, c, :3] = EVENT
        stagger = 1 - stagger if c - last_x < font.text_width(name, s) + 4 * s else 0
        last_x = c
        y_top = bottom + ph + lh + 2 * s + stagger * (lh + 2 * s)
        font.draw_text(img, c - font.text_width(name, s) // 2, y_top, name, EVENT, s)
    # reference lines
    for k, (v, label, rgb) in enumerate(hlines):
        r = int(round(float(row(v))))
        if 0 <= r < height:
            cols = np.arange(left, left + pw)
            cols = cols[(cols // (6 * s)) % 3 != 2]
            img[r, cols, :3] = rgb
            img[min(r + 1, height - 1), cols, :3] = rgb
            font.draw_text(img, left + 4 * s, r + lh + 3 * s, label, rgb, s)
    # curves
    for k, ser in enumerate(series):
        rgb = ser.colour or COLOURS[k % len(COLOURS)]
        _polyline(img, col(ser.x), row(ser.y), rgb, ser.width * s)
    # frame
    img[bottom, left:left + pw, :3] = INK
    img[bottom + ph - 1, left:left + pw, :3] = INK
    img[bottom:bottom + ph, left, :3] = INK
    img[bottom:bottom + ph, left + pw - 1, :3] = INK
    # title, axis labels
    font.draw_text(img, left, height - 4 * s, title, INK, s)
    font.draw_text(img, left + (pw - font.text_width(x_label, s)) // 2, 12 * s, x_label, INK, s)
    font.draw_text_up(img, 4 * s, bottom + (ph - font.text_width(y_label, s)) // 2, y_label, INK, s)
    # legend: top right, inside the plot area
    if series:
        entries = [(ser.label, ser.colour or COLOURS[k % len(COLOURS)]) for k, ser in enumerate(series)]
        lw = max(font.text_width(t, s) for t, _ in entries) + 22 * s
        x0 = left + pw - lw - 6 * s
        y_top = bottom + ph - 5 * s
        box_h = len(entries) * (lh + 3 * s) + 4 * s
        img[y_top - box_h:y_top + 2 * s, x0 - 4 * s:x0 + lw, :3] = 1.0
        for t, rgb in entries:
            r = y_top - lh // 2
            img[r - s:r + s + 1, x0:x0 + 14 * s, :3] = rgb
            font.draw_text(img, x0 + 18 * s, y_top, t, INK, s)
            y_top -= lh + 3 * s
    return img
