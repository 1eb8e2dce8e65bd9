"""Heat maps of a sweep metric over two layout parameters, as PNG (numpy + map_raster's encoder).

The field is accumulated cell by cell while the merge streams the CSV (memory = grid cells, not
designs); per cell the minimum (the worst case over the other parameters, strategies and statures).
Drawn: a colour ramp (dark red = low, through orange and light yellow, to teal = high), a black
contour where the bilinearly interpolated field crosses the user's margin, the axes with their
end values, a title and a colour bar with its range.  Lettering uses map_raster's bitmap font.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import map_raster

RAMP = np.array(
    [
        (0.40, 0.0, 0.05),
        (0.85, 0.25, 0.10),
        (0.98, 0.70, 0.30),
        (0.98, 0.95, 0.75),
        (0.45, 0.75, 0.70),
        (0.05, 0.40, 0.45),
    ]
)
UNITS = {
    "head_clearance_m": ("MM", 1000.0),
    "min_clearance_m": ("MM", 1000.0),
    "peak_trunk_flexion_deg": ("DEG", 1.0),
    "peak_neck_flexion_deg": ("DEG", 1.0),
    "ingress_s": ("S", 1.0),
}
LABELS = {
    "head_clearance_m": "MIN HEAD CLEARANCE",
    "min_clearance_m": "MIN CLEARANCE",
    "peak_trunk_flexion_deg": "PEAK TRUNK FLEXION",
    "peak_neck_flexion_deg": "PEAK NECK FLEXION",
    "ingress_s": "INGRESS TIME",
}


def colour(values: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """RGB (..., 3) of values on the ramp between vmin and vmax."""
    x = np.clip((values - vmin) / max(vmax - vmin, 1e-12), 0.0, 1.0) * (len(RAMP) - 1)
    i = np.minimum(np.floor(x).astype(int), len(RAMP) - 2)
    a = (x - i)[..., None]
    return RAMP[i] * (1.0 - a) + RAMP[i + 1] * a


class HeatGrid:
    """Minimum of ``metric`` per (p, q) grid cell."""

    def __init__(self, metric: str, p: str, q: str, p_values: Sequence[float], q_values: Sequence[float]):
        self.metric, self.p, self.q = metric, p, q
        self.pv = np.asarray(p_values, float)
        self.qv = np.asarray(q_values, float)
        self.field = np.full((self.qv.size, self.pv.size), np.inf)
        self.infeasible = np.zeros((self.qv.size, self.pv.size), bool)
        """Cells where some design cannot be done at all (drawn crossed: its value is no margin)."""

    def add(self, p: float, q: float, value: float, feasible: bool = True) -> None:
        i = int(np.argmin(np.abs(self.pv - p)))
        j = int(np.argmin(np.abs(self.qv - q)))
        if value < self.field[j, i]:
            self.field[j, i] = value
        if not feasible:
            self.infeasible[j, i] = True

    def render(self, margin: float | None = None, cell: int = 0) -> np.ndarray:
        """(H, W, 4) float image, row 0 at the bottom (map_raster's convention)."""
        f = np.where(np.isfinite(self.field), self.field, np.nan)
        ny, nx = f.shape
        plot_w = max(240, cell * nx) if cell else max(240, min(600, 40 * nx))
        plot_h = max(240, cell * ny) if cell else max(240, min(600, 40 * ny))
        unit, factor = UNITS.get(self.metric, ("", 1.0))
        ok = np.isfinite(f)
        vmin = float(np.nanmin(f)) if ok.any() else 0.0
        vmax = float(np.nanmax(f)) if ok.any() else 1.0
        # bilinear upsampling of the cell-centred field to the plot area
        u = np.linspace(0.0, nx - 1.0, plot_w)
        v = np.linspace(0.0, ny - 1.0, plot_h)
        filled = np.where(ok, f, vmin)
        x0 = np.minimum(np.floor(u).astype(int), max(nx - 2, 0))
        y0 = np.minimum(np.floor(v).astype(int), max(ny - 2, 0))
        x1, y1 = np.minimum(x0 + 1, nx - 1), np.minimum(y0 + 1, ny - 1)
        ax, ay = (u - x0)[None, :], (v - y0)[:, None]
        up = (
            filled[y0][:, x0] * (1 - ax) * (1 - ay)
            + filled[y0][:, x1] * ax * (1 - ay)
            + filled[y1][:, x0] * (1 - ax) * ay
            + filled[y1][:, x1] * ax * ay
        )
        pad_l, pad_b, pad_t, pad_r, bar = 44, 34, 22, 70, 14
        h, w = plot_h + pad_b + pad_t, plot_w + pad_l + pad_r
        img = np.ones((h, w, 4), np.float32)
        img[pad_b : pad_b + plot_h, pad_l : pad_l + plot_w, :3] = colour(up, vmin, vmax)
        if margin is not None:
            s = np.sign(up - margin)
            edge = np.zeros_like(s, bool)
            edge[:, 1:] |= s[:, 1:] != s[:, :-1]
            edge[1:, :] |= s[1:, :] != s[:-1, :]
            area = img[pad_b : pad_b + plot_h, pad_l : pad_l + plot_w, :3]
            area[edge] = 0.0
        self._cross_infeasible(img[pad_b : pad_b + plot_h, pad_l : pad_l + plot_w, :3])
        black = (0.0, 0.0, 0.0)
        # frame
        img[pad_b - 1, pad_l - 1 : pad_l + plot_w + 1, :3] = black
        img[pad_b + plot_h, pad_l - 1 : pad_l + plot_w + 1, :3] = black
        img[pad_b - 1 : pad_b + plot_h + 1, pad_l - 1, :3] = black
        img[pad_b - 1 : pad_b + plot_h + 1, pad_l + plot_w, :3] = black
        pf = 1000.0 if self.p != "stature" else 100.0
        qf = 1000.0 if self.q != "stature" else 100.0
        map_raster.draw_text(img, pad_l, pad_b - 6, f"{self.pv[0] * pf:.0f}", black)
        hi_p = f"{self.pv[-1] * pf:.0f}"
        map_raster.draw_text(img, pad_l + plot_w - map_raster.text_width(hi_p), pad_b - 6, hi_p, black)
        xl = f"{self.p} (MM)"
        map_raster.draw_text(
            img, pad_l + (plot_w - map_raster.text_width(xl, 2)) // 2, pad_b - 16, xl, black, 2
        )
        map_raster.draw_text(img, 2, pad_b + 4, f"{self.qv[0] * qf:.0f}", black)
        map_raster.draw_text(img, 2, pad_b + plot_h, f"{self.qv[-1] * qf:.0f}", black)
        map_raster.draw_text(img, 2, pad_b + plot_h // 2 + 5, f"{self.q}", black, 2)
        map_raster.draw_text(img, 2, pad_b + plot_h // 2 - 8, "(MM)", black)
        title = f"{LABELS.get(self.metric, self.metric)} ({unit})"
        if margin is not None:
            title += f", LINE AT {margin * factor:g} {unit}"
        if self.infeasible.any():
            title += ", X INFEASIBLE"
        map_raster.draw_text(img, pad_l, h - 6, title, black, 2)
        # colour bar
        bx = pad_l + plot_w + 10
        ramp = np.linspace(vmin, vmax, plot_h)[:, None] * np.ones((1, bar))
        img[pad_b : pad_b + plot_h, bx : bx + bar, :3] = colour(ramp, vmin, vmax)
        map_raster.draw_text(img, bx + bar + 3, pad_b + 4, f"{vmin * factor:.0f}", black)
        map_raster.draw_text(img, bx + bar + 3, pad_b + plot_h, f"{vmax * factor:.0f}", black)
        return img

    def _cross_infeasible(self, area: np.ndarray) -> None:
        """A black X over each infeasible cell: the diagonals of the part of the plot nearest its
        grid point (the field is drawn bilinearly between grid points), inset a little."""
        ny, nx = self.infeasible.shape
        h, w = area.shape[:2]

        def bounds(k: int, n: int, size: int) -> tuple[float, float]:
            if n < 2:
                return 0.0, size - 1.0
            step = (size - 1.0) / (n - 1)
            return max(0.0, (k - 0.5) * step), min(size - 1.0, (k + 0.5) * step)

        for j, i in zip(*np.nonzero(self.infeasible)):
            x0, x1 = bounds(int(i), nx, w)
            y0, y1 = bounds(int(j), ny, h)
            ix, iy = 0.15 * (x1 - x0), 0.15 * (y1 - y0)
            x0, x1, y0, y1 = x0 + ix, x1 - ix, y0 + iy, y1 - iy
            steps = int(max(x1 - x0, y1 - y0)) + 2
            t = np.linspace(0.0, 1.0, steps)
            xs = np.rint(x0 + t * (x1 - x0)).astype(int)
            for ys in (np.rint(y0 + t * (y1 - y0)).astype(int), np.rint(y1 - t * (y1 - y0)).astype(int)):
                for dx in (0, 1):
                    area[ys, np.minimum(xs + dx, w - 1)] = 0.0

    def write_png(self, path: str, margin: float | None = None) -> None:
        map_raster.write_png(path, self.render(margin))
