"""The review report: numbers consistent with the clearance and angle tables, files that read back,
plots and the map figure, and a folder written all or nothing."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from ingress_addon.core.io.capture import load_capture
from ingress_addon.core.plot import font5x7, plot_raster
from ingress_addon.core.review.clip import ReviewMotion
from ingress_addon.core.review.report import REPORT_MARK, ReportError, analyse, summary, write_report

CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
CLIP = CLIPS / "car1_small_wagon_A_head_first_F05_t0.bvh"


@pytest.fixture(scope="module")
def motion() -> ReviewMotion:
    return ReviewMotion.from_capture(load_capture(CLIP))


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    return w, h


def png_pixels(data: bytes) -> np.ndarray:
    """Decode our own PNGs (filter 0 on every row): (H, W, 4) uint8, top row first."""
    w, h = png_size(data)
    pos, idat = 8, b""
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        if data[pos + 4:pos + 8] == b"IDAT":
            idat += data[pos + 8:pos + 8 + length]
        pos += 12 + length
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 4 * w)
    return raw[:, 1:].reshape(h, w, 4)


def test_summary_agrees_with_the_tables(motion):
    """Against core.body.volumes.clearances (capsule-to-box per volume and part, not the report's
    batched table): the closest approach, where and when, and the frames under the margin."""
    from ingress_addon.core.body.volumes import clearances
    from ingress_addon.core.car.clearance import canonical_positions

    a = analyse(motion, margin=0.03)
    s = summary(a)
    obstacles = a.table.obstacle_parts()
    ref = clearances(canonical_positions(motion.positions, motion.joints), motion.stature, motion.layout,
                     parts=obstacles)
    (volume, part), c = min(ref.items(), key=lambda kv: np.nanmin(kv[1]))
    frame = int(np.nanargmin(c))
    got = s["min_clearance"]
    assert got["mm"] == pytest.approx(float(c[frame]) * 1000, abs=0.01)  # the summary's 0.01 mm rounding
    assert (got["body_part"], got["mock_up_part"], got["frame"]) == (volume, part, frame)
    assert got["time_s"] == pytest.approx(frame / motion.fps, abs=1e-4)
    per_frame = np.nanmin(np.stack(list(ref.values())), axis=0)
    assert s["frames_below_margin"] == int(np.sum(per_frame < 0.03))
    assert s["peak_trunk_flexion"]["deg"] == pytest.approx(np.nanmax(a.angles["trunk_flexion"]), abs=0.01)
    assert s["duration_s"] == pytest.approx((motion.frames - 1) / motion.fps, abs=1e-4)
    assert s["min_clearance_per_part"]["seat_cushion"]["support"] is True
    assert s["min_clearance_per_part"]["roof_rail"]["support"] is False


def test_report_folder_reads_back(motion, tmp_path):
    other = ReviewMotion.from_capture(load_capture(CLIPS / "car3_sports_B_hips_first_F05_t0.bvh"))
    rgba = np.ones((20, 30, 4), np.float32)
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"not really a video")
    result = write_report(tmp_path / "rep", [motion, other], margin=0.025, map_rgba=rgba,
                          clips={motion.name: str(clip)}, title="Two designs")
    rep = tmp_path / "rep"
    data = json.loads((rep / "summary.json").read_text())
    assert [m["motion"] for m in data["motions"]] == [motion.name, other.name]
    assert data["margin_mm"] == pytest.approx(25.0)
    for m in (motion, other):
        rows = list(csv.DictReader(io.StringIO((rep / m.name / "clearance.csv").read_text())))
        assert len(rows) == m.frames
        rec = next(r for r in data["motions"] if r["motion"] == m.name)
        best = min(float(r["min_obstacle_clearance_mm"]) for r in rows)
        assert best == pytest.approx(rec["min_clearance"]["mm"], abs=0.01)
        angles = list(csv.DictReader(io.StringIO((rep / m.name / "angles.csv").read_text())))
        assert max(float(r["trunk_flexion_deg"]) for r in angles) == pytest.approx(
            rec["peak_trunk_flexion"]["deg"], abs=0.01)
        for png in ("clearance.png", "trunk_neck.png", "hip_knee.png"):
            assert png_size((rep / m.name / png).read_bytes()) == (760, 320)
    assert png_size((rep / "map.png").read_bytes()) == (30, 20)
    page = (rep / "index.html").read_text()
    assert "Two designs" in page and f"{motion.name}/clearance.png" in page and "map.png" in page
    assert "src='../clip.mp4'" in page  # relative, so it opens from disk
    assert "http" not in page.replace("http-equiv", "")
    assert result["index"] == str(rep / "index.html")


def test_report_is_all_or_nothing(motion, tmp_path):
    target = tmp_path / "rep"
    write_report(target, [motion])
    first = (target / "summary.json").read_text()
    # a failing report (a NaN margin) leaves the earlier one untouched, and no temporary
    with pytest.raises(ReportError, match="margin"):
        write_report(target, [motion], margin=float("nan"))
    bad = dataclasses.replace(motion, positions=motion.positions[:, :3], joints=motion.joints[:3])
    with pytest.raises(ValueError):
        write_report(target, [bad])
    assert (target / "summary.json").read_text() == first
    assert sorted(os.listdir(tmp_path)) == ["rep"]
    # an existing folder that is not a report is not replaced
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(ReportError, match="not an earlier report"):
        write_report(other, [motion])
    assert (other / "notes.txt").read_text() == "keep me" and (target / REPORT_MARK).is_file()
    with pytest.raises(ReportError, match="no motions"):
        write_report(tmp_path / "empty", [])


def test_nice_ticks():
    assert plot_raster.nice_ticks(0.0, 10.0) == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    assert plot_raster.nice_ticks(-13.0, 47.0) == [-10.0, 0.0, 10.0, 20.0, 30.0, 40.0]
    assert plot_raster.nice_ticks(0.01, 0.06) == pytest.approx([0.01, 0.02, 0.03, 0.04, 0.05, 0.06])


def test_line_plot_puts_a_curve_where_it_belongs():
    """A flat series at y = 5 on a 0..10 axis crosses the middle of the plot area in its colour."""
    red = (1.0, 0.0, 0.0)
    img = plot_raster.line_plot([plot_raster.Series("flat", np.array([0.0, 1.0]), np.array([5.0, 5.0]), red)],
                                title="t", y_label="y", y_range=(0.0, 10.0), width=400, height=300)
    bottom, top = 38, 30 + font5x7.H
    ph = 300 - bottom - top
    row = int(round(bottom + 0.5 * (ph - 1)))
    col = 64 + 100  # well inside the plot, left of the legend
    assert tuple(img[row, col, :3]) == red
    assert tuple(img[row + 5, col, :3]) != red


def test_font_keeps_the_data_spelling():
    a, big_a = font5x7.GLYPHS["a"], font5x7.GLYPHS["A"]
    assert a.shape == big_a.shape == (font5x7.H, font5x7.W) and not np.array_equal(a, big_a)
    img = np.zeros((10, 40, 4), np.float32)
    font5x7.draw_text(img, 0, 9, "head_first", (1, 1, 1))
    assert img[..., 0].sum() > 0
    assert font5x7.text_width("head_first") == 10 * font5x7.ADVANCE - 1
