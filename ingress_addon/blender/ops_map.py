"""Choose the map point: pick on the map in the 3D View, or jump to a group centre.

INGRESS_OT_pick_map_point
    Interactive (``invoke``): draws the map in the bottom-left corner of the 3D View (a ``gpu``
    POST_PIXEL draw handler) and runs modal: a click or a drag inside the map sets
    ``scene.ingress.map.point`` continuously (synthesis follows it through the point listeners,
    coalesced: ops_synthesis.LIVE previews while the mouse moves, full quality on release);
    Enter, Space or a right-click finishes; Esc restores the point the pick started from.  Other
    events pass through, so the view can still be navigated.
    ``execute`` (scripts, background mode, redo panel): sets the point to the ``point`` property,
    the way typed coordinates would.
INGRESS_OT_goto_group_centre
    Sets the point to the mean map position of a strategy group's (or a layout's) motions.

The modal state lives in ``PickSession`` (plain Python, driven headless by the tests with stand-in
events, areas and regions).  It never keeps an area or region between events, only their
``as_pointer()`` numbers, and looks them up again in the window's current screen on every event:
after a workspace switch, an editor-type change, Ctrl+Space or a closed area the lookup fails and
the pick ends (keeping the point) instead of swallowing clicks for an invisible map or touching
freed memory.  The square is placed clear of the regions drawn over the view (toolbar, sidebar,
redo panel: core/plot/map_overlay.py), clicks on those pass through, and in Quad View the map is
drawn and picked in the bottom-left quadrant only.  The drawing is guarded: nothing is drawn in
background mode, where any ``gpu`` call raises; a drawing error ends the pick at the next event.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatVectorProperty, StringProperty

from ..core.plot import map_overlay, map_raster
from ..core.plot.map_overlay import MAP_PIXELS, point_to_region, region_to_point  # noqa: F401
from . import map_model

STATUS = "Map: click or drag to choose the point · Enter / right-click: done · Esc: cancel"


def map_rect(region_width: int, region_height: int, ui_scale: float = 1.0,
             occupied: tuple = ()) -> tuple[float, float, float] | None:
    """(x0, y0, side) of the square map drawn in a region (map_overlay.map_square)."""
    return map_overlay.map_square(region_width, region_height, occupied, ui_scale)


# ------------------------------------------------------------------------------------------
# areas and regions, looked up afresh on every event
# ------------------------------------------------------------------------------------------


def _find(items: Any, pointer: int) -> Any:
    return next((x for x in items if x.as_pointer() == pointer), None)


def _window_region(area: Any) -> Any:
    """The WINDOW region the map lives in: the only one, or in Quad View the bottom-left one."""
    regions = [r for r in area.regions if r.type == "WINDOW"]
    i = map_overlay.bottom_left([(r.x, r.y, r.width, r.height) for r in regions])
    return None if i is None else regions[i]


def occupied_rects(area: Any, region: Any) -> list[tuple[float, float, float, float]]:
    """Rectangles of the area's other regions drawn over ``region`` (region overlap: toolbar,
    sidebar, redo panel, tool header), in ``region``'s pixels."""
    out = []
    for r in area.regions:
        if r.type == "WINDOW" or r.width <= 1 or r.height <= 1:
            continue
        rect = (r.x - region.x, r.y - region.y, r.x - region.x + r.width, r.y - region.y + r.height)
        if rect[0] < region.width and rect[2] > 0 and rect[1] < region.height and rect[3] > 0:
            out.append(rect)
    return out


# ------------------------------------------------------------------------------------------
# the pick
# ------------------------------------------------------------------------------------------

_draw: dict[str, Any] = {"handler": None, "session": None}


def _draw_callback() -> None:
    session = _draw["session"]
    if session is None or bpy.app.background:
        return
    draw_guarded(session, bpy.context.area, bpy.context.region, bpy.context.scene)


def draw_guarded(session: PickSession, area: Any, region: Any, scene: Any, **modules: Any) -> bool:
    """Draw; on an error remove the handler and mark the session failed, so that the next event ends
    the pick instead of leaving it running on a map nobody sees."""
    try:
        return session.draw(area, region, scene, **modules)
    except Exception as exc:  # never let a drawing problem spam or break the viewport
        print(f"ingress: map drawing failed: {exc}")
        session.failed = f"the map could not be drawn ({exc})"
        _remove_handler()
        return False


def _remove_handler() -> None:
    if _draw["handler"] is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_draw["handler"], "WINDOW")
    _draw["handler"] = None


class PickSession:
    """The running pick (see the module docstring); the operator only forwards to it."""

    def __init__(self, context: Any, image: map_raster.MapImage,
                 workspaces: Callable[[], Any] = lambda: bpy.data.workspaces) -> None:
        self.area_ptr = context.area.as_pointer()
        self.workspace_ptr = context.workspace.as_pointer() if context.workspace is not None else 0
        self.workspaces = workspaces
        self.start = map_model.get_point(context.scene)
        self.scale = float(context.preferences.system.ui_scale)
        self.image = image
        self.frame = image.frame
        self.texture = None
        self.dragging = False
        self.failed = ""
        self.ended = False

    # lookups -------------------------------------------------------------------------------
    def locate(self, context: Any) -> tuple[Any, Any] | None:
        """(area, map region) if the pick's area is still shown as a 3D View in this window."""
        screen = getattr(context, "screen", None)
        if screen is None:
            return None
        area = _find(screen.areas, self.area_ptr)
        if area is None or area.type != "VIEW_3D":
            return None
        region = _window_region(area)
        return None if region is None else (area, region)

    def square(self, area: Any, region: Any) -> tuple[tuple[float, float, float] | None, list]:
        occupied = occupied_rects(area, region)
        return map_rect(region.width, region.height, self.scale, occupied), occupied

    # events --------------------------------------------------------------------------------
    def modal(self, context: Any, event: Any) -> set:
        try:
            return self._modal(context, event)
        except Exception as exc:  # Blender would free the operator without cancel(): clean up here
            print(f"ingress: map pick failed: {exc}")
            self.end(context)
            return {"CANCELLED"}

    def _modal(self, context: Any, event: Any) -> set:
        from . import ops_synthesis

        found = None if self.failed else self.locate(context)
        if found is None:  # the map is not visible any more: end, keep the point, pass the event on
            ops_synthesis.LIVE.flush()
            self.end(context)
            return {"FINISHED", "PASS_THROUGH"}
        area, region = found
        area.tag_redraw()
        scene = context.scene
        if event.type == "ESC" and event.value == "PRESS":
            map_model.set_point(scene, self.start)
            ops_synthesis.LIVE.flush()
            self.end(context)
            return {"CANCELLED"}
        if event.type in {"RET", "NUMPAD_ENTER", "SPACE"} and event.value == "PRESS":
            ops_synthesis.LIVE.flush()
            self.end(context)
            return {"FINISHED"}
        sq, occupied = self.square(area, region)
        x, y = event.mouse_x - region.x, event.mouse_y - region.y
        over_map = (sq is not None and 0 <= x < region.width and 0 <= y < region.height
                    and not map_overlay.in_rects(x, y, occupied))
        if event.type == "RIGHTMOUSE" and event.value == "PRESS" and over_map:
            ops_synthesis.LIVE.flush()
            self.end(context)
            return {"FINISHED"}
        if event.type == "LEFTMOUSE":
            if event.value == "PRESS" and over_map:
                point, inside = region_to_point(sq, self.frame, x, y)
                if inside:
                    self.dragging = True
                    map_model.set_point(scene, point)
                    return {"RUNNING_MODAL"}
            if event.value == "RELEASE" and self.dragging:
                self.dragging = False
                ops_synthesis.LIVE.flush()  # the full-quality motion for where the mouse let go
                return {"RUNNING_MODAL"}
        if event.type == "MOUSEMOVE" and self.dragging and sq is not None:
            point, _ = region_to_point(sq, self.frame, x, y)
            map_model.set_point(scene, point)
            return {"RUNNING_MODAL"}
        return {"PASS_THROUGH"}

    def end(self, context: Any) -> None:
        """Remove the drawing, clear the status text where it was set, redraw the area if shown."""
        if self.ended:
            return
        self.ended = True
        _remove_handler()
        if _draw["session"] is self:
            _draw["session"] = None
        self.texture = None
        workspace = _find(self.workspaces(), self.workspace_ptr) if self.workspace_ptr else None
        if workspace is not None:
            workspace.status_text_set(None)
        found = self.locate(context)
        if found is not None:
            found[0].tag_redraw()

    # drawing ------------------------------------------------------------------------------
    def draw(self, area: Any, region: Any, scene: Any, gpu: Any = None, blf: Any = None,
             batch_for_shader: Any = None) -> bool:
        """Draw the map if this is the pick's region (True when drawn).  gpu, blf and
        batch_for_shader default to Blender's modules (the tests pass recorders)."""
        if area is None or region is None or area.as_pointer() != self.area_ptr:
            return False
        mine = _window_region(area)
        if mine is None or mine.as_pointer() != region.as_pointer():
            return False  # Quad View: only the bottom-left quadrant
        sq, _ = self.square(area, region)
        if sq is None:
            return False
        if gpu is None:
            import blf
            import gpu
            from gpu_extras.batch import batch_for_shader
        x0, y0, side = sq
        rgba = self.image.rgba
        h, w = rgba.shape[:2]
        if self.texture is None:
            data = rgba.astype("float32").ravel()
            try:
                buf = gpu.types.Buffer("FLOAT", data.size, data)
            except TypeError:  # a build without buffer-protocol support
                buf = gpu.types.Buffer("FLOAT", data.size, data.tolist())
            self.texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=buf)
        blend = gpu.state.blend_get()
        gpu.state.blend_set("ALPHA")
        try:
            shader = gpu.shader.from_builtin("IMAGE")
            quad = [(x0, y0), (x0 + side, y0), (x0 + side, y0 + side), (x0, y0 + side)]
            uv = [(0, 0), (1, 0), (1, 1), (0, 1)]
            batch = batch_for_shader(shader, "TRI_FAN", {"pos": quad, "texCoord": uv})
            shader.bind()
            shader.uniform_sampler("image", self.texture)
            batch.draw(shader)

            # outline, ring and cross-hair with the poly-line shader (line widths work on every backend)
            line = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
            line.bind()
            line.uniform_float("viewportSize", (region.width, region.height))

            def stroke(points: list, width: float, colour: tuple, kind: str = "LINE_STRIP") -> None:
                line.uniform_float("lineWidth", width)
                line.uniform_float("color", colour)
                batch_for_shader(line, kind, {"pos": points}).draw(line)

            stroke(quad + [quad[0]], 1.0 * self.scale, (0.05, 0.05, 0.05, 1.0))
            p = map_model.get_point(scene)
            px, py = point_to_region(sq, self.frame, p)
            r = 7.0 * self.scale
            circle = [(px + r * math.cos(2 * math.pi * k / 24), py + r * math.sin(2 * math.pi * k / 24))
                      for k in range(25)]
            stroke(circle, 4.0 * self.scale, (0.0, 0.0, 0.0, 1.0))
            stroke(circle, 2.0 * self.scale, (1.0, 1.0, 1.0, 1.0))
            cross = [(px - r * 0.6, py), (px + r * 0.6, py), (px, py - r * 0.6), (px, py + r * 0.6)]
            stroke(cross, 1.0 * self.scale, (0.0, 0.0, 0.0, 1.0), "LINES")
        finally:
            gpu.state.blend_set(blend)

        font = 0
        blf.size(font, 11 * self.scale)
        blf.color(font, 1.0, 1.0, 1.0, 1.0)
        blf.position(font, x0, y0 + side + 6 * self.scale, 0)
        blf.draw(font, f"Map point ({p[0]:.2f}, {p[1]:.2f}) · drag to move · Enter done · Esc cancel")
        return True


class INGRESS_OT_pick_map_point(bpy.types.Operator):
    """Choose the map point: click or drag on the map shown in the 3D View (Enter: done, Esc: cancel)"""

    bl_idname = "ingress.pick_map_point"
    bl_label = "Pick on Map"
    bl_options = {"REGISTER", "UNDO"}

    point: FloatVectorProperty(name="Point", description="Map point (latent coordinates)", size=2,
                               precision=3)

    _session: PickSession | None = None

    @classmethod
    def poll(cls, context: Any) -> bool:
        if context.scene is None or not hasattr(context.scene, "ingress"):
            return False
        return map_model.has_map(context.scene)

    def execute(self, context: Any) -> set:
        # Without a given point (e.g. invoked where there is no window to pick in) keep the current one.
        if self.properties.is_property_set("point"):
            map_model.set_point(context.scene, tuple(self.point))
        else:
            self.point = map_model.get_point(context.scene)
        return {"FINISHED"}

    def invoke(self, context: Any, event: Any) -> set:
        if bpy.app.background or context.window is None:
            return self.execute(context)
        area = context.area
        if area is None or area.type != "VIEW_3D" or _window_region(area) is None:
            self.report({"ERROR"}, "Pick on Map works in a 3D View")
            return {"CANCELLED"}
        if _draw["session"] is not None:
            self.report({"WARNING"}, "A map pick is already running")
            return {"CANCELLED"}
        try:
            mmap = map_model.load_map(context.scene)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        region = _window_region(area)
        side = map_overlay.MAP_PIXELS * context.preferences.system.ui_scale
        size = int(max(32, min(512, round(min(side, 0.6 * min(region.width, region.height))))))
        group = map_model.props.settings(context.scene).map
        session = PickSession(context, map_raster.render_motion_map(mmap, size, colour_by=group.colour_by))
        self._session = session
        _draw["session"] = session
        _draw["handler"] = bpy.types.SpaceView3D.draw_handler_add(_draw_callback, (), "WINDOW", "POST_PIXEL")
        context.window_manager.modal_handler_add(self)
        if context.workspace is not None:
            context.workspace.status_text_set(STATUS)
        area.tag_redraw()
        return {"RUNNING_MODAL"}

    def modal(self, context: Any, event: Any) -> set:
        result = self._session.modal(context, event)
        if "FINISHED" in result:
            self.point = map_model.get_point(context.scene)
        if self._session.failed:
            self.report({"WARNING"}, f"Pick on Map ended: {self._session.failed}")
        return result

    def cancel(self, context: Any) -> None:
        if self._session is not None:
            self._session.end(context)


class INGRESS_OT_goto_group_centre(bpy.types.Operator):
    """Move the map point to the centre of a group: the representative motion of that strategy"""

    bl_idname = "ingress.goto_group_centre"
    bl_label = "Go to Group Centre"
    bl_options = {"REGISTER", "UNDO"}

    group: StringProperty(name="Group", description="Strategy label (or layout name) of the group")
    by: EnumProperty(name="By", items=[("label", "Strategy", "Groups by strategy label", 0),
                                        ("layout", "Layout", "Groups by car layout", 1)], default="label")
    quiet: BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def poll(cls, context: Any) -> bool:
        return (context.scene is not None and hasattr(context.scene, "ingress")
                and map_model.has_map(context.scene))

    @classmethod
    def description(cls, context: Any, properties: Any) -> str:
        if properties.group:
            return f"Move the map point to the centre of the '{properties.group}' group"
        return cls.__doc__

    def execute(self, context: Any) -> set:
        try:
            mmap = map_model.load_map(context.scene)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        centres = mmap.group_centres(self.by)
        if self.group not in centres:
            known = ", ".join(centres) or "none"
            self.report({"ERROR"}, f"No group '{self.group}' on the map (groups: {known})")
            return {"CANCELLED"}
        map_model.set_point(context.scene, centres[self.group])
        if not self.quiet:
            c = centres[self.group]
            self.report({"INFO"}, f"Map point at the centre of '{self.group}' ({c[0]:.3f}, {c[1]:.3f})")
        return {"FINISHED"}


CLASSES = (INGRESS_OT_pick_map_point, INGRESS_OT_goto_group_centre)


def unregister_extra() -> None:
    """Disabling the add-on during a pick: end it (drawing, status text) before its class goes."""
    session = _draw["session"]
    if session is not None:
        session.end(bpy.context)
    _remove_handler()
    _draw["session"] = None
