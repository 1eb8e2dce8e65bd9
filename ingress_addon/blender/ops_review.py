"""Review of the active library motion: clearance per frame, a marker at the worst frame, the
review clip and the report.

Thin glue: the numbers come from core.car.clearance / core.body.angles / core.review.report, the clip from
blender.render; the operators gather the settings (Scene.ingress.review), call one function and
report.  The clearance table of the active motion is cached (per action, events and placement) so
the Review panel can show the current frame's values on every redraw.
"""

from __future__ import annotations

import json
import os
from typing import Any

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from ..core import limits
from ..core.body.angles import AngleError, joint_angles
from ..core.car.clearance import ClearanceError, ClearanceTable, clearance_table
from ..core.review.clip import VIEWS, ReviewError, ReviewMotion
from ..core.review.report import DEFAULT_MARGIN, ReportError, write_report
from . import compat, library, motion_read, props
from . import render as review_render

WORST_MARKER = review_render.WORST_MARKER
"""Timeline marker name prefix at the frame of the closest approach to an obstacle (review scenes too)."""

ENGINE_ITEMS = [
    ("WORKBENCH", "Workbench", "Fast solid shading on the CPU (default)", 0),
    ("EEVEE", "EEVEE", "Real-time renderer (slow without a GPU)", 1),
    ("CYCLES", "Cycles", "Path tracer on the CPU", 2),
]
VIEW_ITEMS = [
    ("door", "Door", "Three-quarter view from outside, behind the door", 0),
    ("side", "Side", "Square to the door plane", 1),
    ("front", "Front", "Along the car from ahead of the door", 2),
    ("top", "Top", "From above", 3),
]
assert [i[0] for i in VIEW_ITEMS] == list(VIEWS)


def _redraw(self, context) -> None:
    for area in getattr(context.screen, "areas", ()) if context.screen else ():
        area.tag_redraw()


class INGRESS_PG_review(bpy.types.PropertyGroup):
    """Review settings of the scene: clearance margin, clip and report outputs"""

    __annotations__ = {
        "margin": FloatProperty(name="Margin", default=DEFAULT_MARGIN, min=limits.MARGIN.lo,
                                max=limits.MARGIN.hi, unit="LENGTH",
                                subtype="DISTANCE", update=_redraw,
                                description="Frames whose clearance to the door frame or roof is below this "
                                "are flagged"),
        "clip_path": StringProperty(name="Clip", default="//review.mp4", subtype="FILE_PATH",
                                    description="Review clip to write (H.264 MP4)"),
        "report_dir": StringProperty(name="Report", default="//review_report", subtype="DIR_PATH",
                                     description="Report folder to write (CSVs, plots, index.html)"),
        "engine": EnumProperty(name="Engine", items=ENGINE_ITEMS, default="WORKBENCH"),
        "view": EnumProperty(name="Camera", items=VIEW_ITEMS, default="door"),
        "body": EnumProperty(name="Body", default="manikin", items=[
            ("manikin", "Manikin", "The manikin (armature with body meshes) plays the motion", 0),
            ("volumes", "Volumes", "The simple volumes the clearance is measured on", 1)]),
        "width": IntProperty(name="Width", default=640, min=16, max=7680),
        "height": IntProperty(name="Height", default=360, min=16, max=4320),
        "fps": IntProperty(name="Frame Rate", default=30, min=1, max=240),
    }


def settings(scene: Any) -> INGRESS_PG_review:
    return props.settings(scene).review


# ------------------------------------------------------------------------------------------------
# the active motion as a review motion, and its cached clearance table
# ------------------------------------------------------------------------------------------------

def review_motion(action: bpy.types.Action) -> ReviewMotion:
    """A library motion (positions from its F-curves, events, layout, stature) for review."""
    ing = action.ingress
    motion = motion_read.motion_positions(action)
    events = library.event_frames(action)
    return ReviewMotion(positions=motion.positions, joints=tuple(motion.joints), fps=float(ing.fps),
                        stature=float(ing.stature) or 1.75, layout=library.action_layout(action),
                        events=events, what=ing.strategy or action.name, name=action.name, label=ing.strategy)


_cache: dict[str, tuple[tuple, ClearanceTable, dict]] = {}


def _key(action: bpy.types.Action) -> tuple:
    ing = action.ingress
    return (ing.event_version, tuple(ing.placement), ing.layout_json, ing.frames, ing.stature,
            len(compat.action_fcurves(action)))


def active_action(scene: Any) -> bpy.types.Action | None:
    if scene is None or not hasattr(scene, "ingress"):
        return None
    action = scene.ingress.library.active_action
    return action if library.is_motion(action) else None


def motion_table(action: bpy.types.Action) -> ClearanceTable:
    """The clearance table of a library motion (cached until its events, placement or layout change)."""
    key = _key(action)
    hit = _cache.get(action.name)
    if hit is not None and hit[0] == key:
        return hit[1]
    rm = review_motion(action)
    table = clearance_table(rm.positions, rm.stature, rm.layout, rm.joints)
    try:
        angles = joint_angles(rm.positions, rm.joints)
    except AngleError:
        angles = {}
    _cache.clear()  # one motion at a time: the active one
    _cache[action.name] = (key, table, angles)
    return table


def motion_angles(action: bpy.types.Action) -> dict:
    """The joint angles (degrees per frame) of a library motion, cached with its clearance table."""
    motion_table(action)
    return _cache[action.name][2]


def frame_row(scene: Any, action: bpy.types.Action, table: ClearanceTable) -> int | None:
    """Row of the table for the scene's current frame, None outside the motion."""
    i = scene.frame_current - action.ingress.frame_start
    return i if 0 <= i < table.frames else None


def mark_worst(scene: Any, action: bpy.types.Action, table: ClearanceTable) -> tuple[float, str, str, int]:
    """Put one "Worst clearance ..." timeline marker at the closest approach; returns it."""
    value, volume, part, i = table.worst()
    for m in [m for m in scene.timeline_markers if m.name.startswith(WORST_MARKER)]:
        scene.timeline_markers.remove(m)
    scene.timeline_markers.new(f"{WORST_MARKER} {value * 1000:.0f} mm", frame=action.ingress.frame_start + i)
    return value, volume, part, i


class INGRESS_OT_check_clearance(bpy.types.Operator):
    """Measure the active motion's clearance to every mock-up part and mark the worst frame on the timeline"""

    bl_idname = "ingress.check_clearance"
    bl_label = "Check Clearance"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context) -> bool:
        return active_action(context.scene) is not None

    def execute(self, context) -> set:
        scene = context.scene
        action = active_action(scene)
        try:
            table = motion_table(action)
            value, volume, part, i = mark_worst(scene, action, table)
        except (ClearanceError, library.LibraryError, ValueError) as exc:
            self.report({"ERROR"}, f"{action.name}: {exc}")
            return {"CANCELLED"}
        below = table.frames_below(settings(scene).margin)
        self.report({"WARNING" if below.size else "INFO"},
                    f"{action.name}: closest {value * 1000:.1f} mm ({volume} to {part}) at frame "
                    f"{action.ingress.frame_start + i}; {below.size} frames below the margin")
        return {"FINISHED"}


class _Progress:
    """Blender's progress (cursor / status bar) for a (done, total) callback."""

    def __init__(self, context) -> None:
        self.wm = context.window_manager
        self.started = False

    def __call__(self, done: int, total: int) -> None:
        if not self.started:
            self.wm.progress_begin(0, max(total, 1))
            self.started = True
        self.wm.progress_update(done)

    def end(self) -> None:
        if self.started:
            self.wm.progress_end()
            self.started = False


def _out_path(path: str) -> str:
    return os.path.abspath(bpy.path.abspath(path))


class INGRESS_OT_render_review_clip(bpy.types.Operator):
    """Render a review clip (H.264 MP4) of the active motion on the simple-volume body in the mock-up"""

    bl_idname = "ingress.render_review_clip"
    bl_label = "Render Review Clip"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context) -> bool:
        return active_action(context.scene) is not None

    def execute(self, context) -> set:
        scene = context.scene
        rs = settings(scene)
        action = active_action(scene)
        out = _out_path(rs.clip_path)
        if not out.lower().endswith(".mp4") or not os.path.isdir(os.path.dirname(out)):
            self.report({"ERROR"}, f"{out}: the clip must be an .mp4 file in an existing folder")
            return {"CANCELLED"}
        clip = review_render.ClipSettings(width=rs.width // 2 * 2, height=rs.height // 2 * 2, fps=rs.fps,
                                          engine=rs.engine, view=rs.view, body=rs.body)
        progress = _Progress(context)
        temp = bpy.data.scenes.new("Ingress Review")
        try:
            notes = review_render.setup_review(temp, review_motion(action), clip)
            review_render.render_clip(temp, out, notes, progress)
        except (ReviewError, review_render.RenderError, library.LibraryError, ValueError, OSError) as exc:
            self.report({"ERROR"}, f"{action.name}: {exc}")
            return {"CANCELLED"}
        finally:
            progress.end()
            review_render._remove_scene(temp)
        self.report({"INFO"}, f"Wrote {out}")
        return {"FINISHED"}


class INGRESS_OT_write_review_report(bpy.types.Operator):
    """Write the active motion's review report: clearance and angle CSVs, plots, summary and index.html"""

    bl_idname = "ingress.write_review_report"
    bl_label = "Write Report"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context) -> bool:
        return active_action(context.scene) is not None

    def execute(self, context) -> set:
        scene = context.scene
        rs = settings(scene)
        action = active_action(scene)
        folder = _out_path(rs.report_dir.rstrip("/\\") or "//review_report")
        progress = _Progress(context)
        try:
            result = write_report(folder, [review_motion(action)], margin=rs.margin,
                                  title=f"Ingress review: {action.name}", progress=progress)
        except (ReportError, ClearanceError, library.LibraryError, ValueError, OSError) as exc:
            self.report({"ERROR"}, f"{action.name}: {exc}")
            return {"CANCELLED"}
        finally:
            progress.end()
        mc = result["motions"][0]["min_clearance"]
        self.report({"INFO"}, f"Wrote {result['index']} (min clearance {mc['mm']:.1f} mm)")
        return {"FINISHED"}


class INGRESS_OT_show_review_body(bpy.types.Operator):
    """Show this motion in the review scene, its events and worst clearance as markers; hide the others"""

    bl_idname = "ingress.show_review_body"
    bl_label = "Show Motion"
    bl_options = {"REGISTER", "UNDO"}

    name: StringProperty(name="Motion", description="The review body to show")

    def execute(self, context) -> set:
        try:
            review_render.show_body(context.scene, self.name)
        except ReviewError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


def summary_lines(scene: Any) -> list[tuple[str, str]]:
    """(text, icon) rows the Review panel shows for the current frame (tested headless)."""
    action = active_action(scene)
    if action is None:
        return [("No active motion: pick one in Motions", "INFO")]
    try:
        table = motion_table(action)
    except (ClearanceError, library.LibraryError, ValueError) as exc:
        return [(f"{action.name}: {exc}", "ERROR")]
    margin = settings(scene).margin
    rows: list[tuple[str, str]] = []
    value, volume, part, i = table.worst()
    below = table.frames_below(margin)
    frame = action.ingress.frame_start + i
    rows.append((f"Closest: {value * 1000:.0f} mm, {volume} to {part}, frame {frame}",
                 "ERROR" if value < margin else "CHECKMARK"))
    rows.append((f"{below.size} of {table.frames} frames below {margin * 1000:.0f} mm", "INFO"))
    f = frame_row(scene, action, table)
    if f is None:
        rows.append((f"Frame {scene.frame_current}: outside the motion", "BLANK1"))
        return rows
    rows.append((f"Frame {scene.frame_current}:", "TIME"))
    ang = motion_angles(action)
    if ang:
        rows.append((f"trunk {ang['trunk_flexion'][f]:.0f}°, neck {ang['neck_flexion'][f]:.0f}° flexion; "
                     f"hip {ang['hip_flexion_l'][f]:.0f}/{ang['hip_flexion_r'][f]:.0f}°, "
                     f"knee {ang['knee_flexion_l'][f]:.0f}/{ang['knee_flexion_r'][f]:.0f}° (L/R)", "BLANK1"))
    for k, p in enumerate(table.parts):
        d = table.distance[f, k]
        if np.isnan(d):
            continue
        vol = table.volumes[table.closest[f, k]]
        icon = "ERROR" if d < margin and p in table.obstacle_parts() else "BLANK1"
        rows.append((f"{p}: {d * 1000:.0f} mm ({vol})", icon))
    return rows


CLASSES = (INGRESS_PG_review, INGRESS_OT_check_clearance, INGRESS_OT_render_review_clip,
           INGRESS_OT_write_review_report, INGRESS_OT_show_review_body)


def register_extra() -> None:
    props.add_settings("review", INGRESS_PG_review)


def unregister_extra() -> None:
    props.remove_settings("review")
    _cache.clear()


def describe(scene: Any) -> str:
    """The panel's rows as text (for logs and tests)."""
    return json.dumps([t for t, _ in summary_lines(scene)])
