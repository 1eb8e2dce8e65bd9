"""Review report of motions in a design: CSVs, PNG plots, map, summary JSON and an index.html.

Pure numpy: the same report comes from `python -m ingress_addon report` (no Blender needed for
captured motions), from the demo, and from the sidebar's Review panel.  Layout of a report folder:

    index.html                 everything below, opening from disk (relative links, no server)
    summary.json               one record per motion (see ``summary``)
    map.png                    the motion map with the motions' points (when a map is given)
    <motion>/clearance.csv     per frame: clearance to every mock-up part (mm) and the closest body part
    <motion>/angles.csv        per frame: trunk and neck flexion, hip, knee, ankle (degrees)
    <motion>/clearance.png     clearance to each obstacle over normalised time, events, margin
    <motion>/trunk_neck.png    trunk and neck flexion
    <motion>/hip_knee.png      hip and knee flexion, both sides

The folder is written under a temporary name beside the target and renamed into place at the end,
so a failed report leaves nothing half-written and an earlier report untouched.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..body.angles import angles_csv, joint_angles
from ..car.clearance import ClearanceTable, clearance_table
from ..plot.map_raster import encode_png
from ..plot.plot_raster import Series, line_plot
from .clip import ReviewMotion, event_names

DEFAULT_MARGIN = 0.03
"""Clearance margin (m) below which frames are flagged: 30 mm."""
REPORT_MARK = ".ingress_report"
"""File inside a report folder: a folder holding it may be replaced by a new report."""


class ReportError(ValueError):
    """A report that cannot be written; the message names the file and the problem."""


@dataclass
class MotionAnalysis:
    motion: ReviewMotion
    table: ClearanceTable
    angles: dict[str, np.ndarray]
    margin: float

    @property
    def x(self) -> np.ndarray:
        n = self.motion.frames
        return np.arange(n) / max(n - 1, 1)

    def event_marks(self) -> list[tuple[float, str]]:
        n = max(self.motion.frames - 1, 1)
        return [(f / n, name.split()[0]) for f, name in event_names(self.motion.events)]


def analyse(motion: ReviewMotion, margin: float = DEFAULT_MARGIN) -> MotionAnalysis:
    table = clearance_table(motion.positions, motion.stature, motion.layout, motion.joints)
    return MotionAnalysis(motion, table, joint_angles(motion.positions, motion.joints), margin)


def _peak(values: np.ndarray, fps: float) -> dict:
    if not np.isfinite(values).any():
        return {"deg": None, "frame": None, "time_s": None}
    i = int(np.nanargmax(values))
    return {"deg": round(float(values[i]), 2), "frame": i, "time_s": round(i / fps, 4)}


def summary(a: MotionAnalysis) -> dict:
    """The numbers a reviewer looks at first, JSON-ready (lengths in mm, angles in degrees)."""
    m, t = a.motion, a.table
    value, volume, part, frame = t.worst()
    per_part = {}
    for k, p in enumerate(t.parts):
        col = t.distance[:, k]
        if np.isfinite(col).any():
            i = int(np.nanargmin(col))
            per_part[p] = {"mm": round(float(col[i]) * 1000, 2), "body_part": t.volumes[t.closest[i, k]],
                           "frame": i, "support": p not in t.obstacle_parts()}
    below = t.frames_below(a.margin)
    n = max(m.frames - 1, 1)
    return {
        "motion": m.name, "what": m.what, "label": m.label, "layout": m.layout.name,
        "frames": m.frames, "fps": m.fps, "duration_s": round(m.duration, 4),
        "stature_m": round(m.stature, 4),
        "min_clearance": {"mm": round(value * 1000, 2), "body_part": volume, "mock_up_part": part,
                          "frame": frame, "time_s": round(frame / m.fps, 4),
                          "normalised_time": round(frame / n, 4)},
        "min_clearance_per_part": per_part,
        "margin_mm": round(a.margin * 1000, 2),
        "frames_below_margin": int(below.size),
        "first_frame_below_margin": int(below[0]) if below.size else None,
        "peak_trunk_flexion": _peak(a.angles["trunk_flexion"], m.fps),
        "peak_neck_flexion": _peak(a.angles["neck_flexion"], m.fps),
        "peak_hip_flexion": {s: _peak(a.angles[f"hip_flexion_{s}"], m.fps) for s in ("l", "r")},
        "peak_knee_flexion": {s: _peak(a.angles[f"knee_flexion_{s}"], m.fps) for s in ("l", "r")},
        "events": {k: (None if v is None else int(v)) for k, v in m.events.items()},
    }


def plots(a: MotionAnalysis, width: int = 760, height: int = 320) -> dict[str, np.ndarray]:
    """The report's plots as RGBA images, by file name."""
    m, t, x, ev = a.motion, a.table, a.x, a.event_marks()
    who = f"{m.layout.name}, {m.what or m.name}"
    clear = [Series(p, x, t.distance[:, t.parts.index(p)] * 1000) for p in t.obstacle_parts()]
    margin = [(a.margin * 1000, f"margin {a.margin * 1000:g} mm", (0.8, 0.0, 0.0))]
    ang = a.angles
    return {
        "clearance.png": line_plot(clear, title=f"Clearance to the door frame and roof: {who}",
                                   y_label="clearance (mm)", events=ev, hlines=margin, width=width,
                                   height=height),
        "trunk_neck.png": line_plot([Series("trunk flexion", x, ang["trunk_flexion"]),
                                     Series("neck flexion", x, ang["neck_flexion"])],
                                    title=f"Trunk and neck flexion: {who}", y_label="angle (deg)", events=ev,
                                    width=width, height=height),
        "hip_knee.png": line_plot([Series("hip left", x, ang["hip_flexion_l"]),
                                   Series("hip right", x, ang["hip_flexion_r"]),
                                   Series("knee left", x, ang["knee_flexion_l"]),
                                   Series("knee right", x, ang["knee_flexion_r"])],
                                  title=f"Hip and knee flexion: {who}", y_label="angle (deg)", events=ev,
                                  width=width, height=height),
    }


def folder_name(name: str, taken: set[str]) -> str:
    """A file-system-safe, unique sub-folder name for a motion."""
    base = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "motion"
    out, k = base, 2
    while out in taken:
        out, k = f"{base}_{k}", k + 1
    taken.add(out)
    return out


def _write(path: str, data: bytes | str) -> None:
    with open(path, "wb") as fh:
        fh.write(data.encode("utf-8") if isinstance(data, str) else data)


def _index_html(title: str, records: list[dict], subs: list[str], map_png: bool,
                clips: Mapping[str, str], notes: Sequence[str]) -> str:
    e = html.escape
    rows = []
    for rec, sub in zip(records, subs):
        mc = rec["min_clearance"]
        rows.append(
            f"<tr><td><a href='#{e(sub)}'>{e(rec['motion'])}</a></td><td>{e(rec['layout'])}</td>"
            f"<td>{e(rec['what'])}</td><td>{rec['duration_s']:.2f}</td>"
            f"<td class='{'bad' if rec['frames_below_margin'] else ''}'>{mc['mm']:.1f}</td>"
            f"<td>{e(mc['body_part'])} / {e(mc['mock_up_part'])}</td><td>{mc['frame']}</td>"
            f"<td>{rec['frames_below_margin']}</td>"
            f"<td>{rec['peak_trunk_flexion']['deg']}</td><td>{rec['peak_neck_flexion']['deg']}</td></tr>")
    parts = [
        "<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>{e(title)}</title>",
        "<style>body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:4px 8px;text-align:left}td.bad{background:#fdd}"
        "img,video{max-width:100%;border:1px solid #ddd}h2{margin-top:2em}code{background:#f4f4f4}</style>",
        "</head><body>", f"<h1>{e(title)}</h1>",
    ]
    parts += [f"<p>{e(n)}</p>" for n in notes]
    parts += ["<table><tr><th>motion</th><th>layout</th><th>strategy / point</th><th>duration (s)</th>"
              "<th>min clearance (mm)</th><th>closest body / mock-up part</th><th>at frame</th>"
              "<th>frames below margin</th><th>peak trunk flexion (deg)</th>"
              "<th>peak neck flexion (deg)</th></tr>",
              *rows, "</table>",
              "<p>Clearance: the smallest distance between the body's simple volumes and a solid part of the "
              "mock-up (negative = overlap). The minimum and the margin look at the door frame and roof "
              "(the obstacles); the seat and car floor, which the person is meant to touch, are in the "
              "CSV. All numbers: <a href='summary.json'>summary.json</a>.</p>"]
    if map_png:
        parts += ["<h2>Motion map</h2>", "<img src='map.png' alt='motion map'>"]
    for rec, sub in zip(records, subs):
        parts += [f"<h2 id='{e(sub)}'>{e(rec['motion'])}</h2>",
                  f"<p>{e(rec['layout'])}, {e(rec['what'])}: {rec['frames']} frames at {rec['fps']:g} fps "
                  f"({rec['duration_s']:.2f} s). Closest approach {rec['min_clearance']['mm']:.1f} mm "
                  f"({e(rec['min_clearance']['body_part'])} to {e(rec['min_clearance']['mock_up_part'])}) at "
                  f"frame {rec['min_clearance']['frame']}. Data: "
                  f"<a href='{e(sub)}/clearance.csv'>clearance.csv</a>, "
                  f"<a href='{e(sub)}/angles.csv'>angles.csv</a>, "
                  f"<a href='{e(sub)}/summary.json'>summary.json</a>.</p>"]
        clip = clips.get(rec["motion"])
        if clip:
            parts.append(f"<video src='{e(clip)}' controls muted loop preload='metadata'></video>")
        for png, alt in (("clearance.png", "clearance"), ("trunk_neck.png", "trunk and neck flexion"),
                         ("hip_knee.png", "hip and knee flexion")):
            parts.append(f"<p><img src='{e(sub)}/{png}' alt='{alt}'></p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_report(folder: str | os.PathLike, motions: Sequence[ReviewMotion], *,
                 margin: float = DEFAULT_MARGIN, title: str = "Ingress review",
                 map_rgba: np.ndarray | None = None,
                 clips: Mapping[str, str] | None = None, notes: Sequence[str] = (),
                 progress=None) -> dict:
    """Analyse ``motions`` and write the report folder; returns {"index": path, "motions": summaries}.

    clips: {motion name: path of its review clip}; linked relative to the folder.
    """
    if not motions:
        raise ReportError(f"{folder}: no motions to report on")
    if not np.isfinite(margin) or not -0.5 < margin < 1.0:
        raise ReportError(f"margin {margin!r} m: expected -0.5 .. 1 m")
    folder = os.path.abspath(os.fspath(folder))
    parent = os.path.dirname(folder)
    if not os.path.isdir(parent):
        raise ReportError(f"{folder}: the folder it goes in does not exist")
    if os.path.exists(folder) and not (os.path.isdir(folder) and (
            not os.listdir(folder) or os.path.exists(os.path.join(folder, REPORT_MARK)))):
        raise ReportError(f"{folder}: exists and is not an earlier report (will not overwrite it)")
    tmp = os.path.join(parent, f".{os.path.basename(folder)}.{uuid.uuid4().hex[:8]}.tmp")
    os.mkdir(tmp)
    try:
        records, subs, taken = [], [], set()
        for k, motion in enumerate(motions):
            a = analyse(motion, margin)
            rec = summary(a)
            sub = folder_name(motion.name or f"motion{k + 1}", taken)
            os.mkdir(os.path.join(tmp, sub))
            _write(os.path.join(tmp, sub, "clearance.csv"), a.table.to_csv(motion.fps, margin=margin))
            _write(os.path.join(tmp, sub, "angles.csv"), angles_csv(a.angles, motion.fps))
            for name, img in plots(a).items():
                _write(os.path.join(tmp, sub, name), encode_png(img))
            _write(os.path.join(tmp, sub, "summary.json"), json.dumps(rec, indent=2) + "\n")
            records.append(rec)
            subs.append(sub)
            if progress is not None:
                progress(k + 1, len(motions))
        if map_rgba is not None:
            _write(os.path.join(tmp, "map.png"), encode_png(map_rgba))
        rel_clips = {}
        for name, path in (clips or {}).items():
            rel_clips[name] = os.path.relpath(os.path.abspath(path), folder).replace(os.sep, "/")
        _write(os.path.join(tmp, "summary.json"),
               json.dumps({"title": title, "margin_mm": margin * 1000, "motions": records}, indent=2) + "\n")
        _write(os.path.join(tmp, "index.html"), _index_html(title, records, subs, map_rgba is not None,
                                                             rel_clips, notes))
        _write(os.path.join(tmp, REPORT_MARK), "written by ingress_addon; this folder is replaced by the "
                                                "next report written to it\n")
        old = None
        if os.path.exists(folder):
            old = os.path.join(parent, f".{os.path.basename(folder)}.{uuid.uuid4().hex[:8]}.old")
            os.rename(folder, old)
        os.rename(tmp, folder)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {"index": os.path.join(folder, "index.html"), "motions": records}
