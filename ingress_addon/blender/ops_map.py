"""Choose the map point: pick on the map in the 3D View, or jump to a group centre.

INGRESS_OT_pick_map_point
    Interactive (``invoke``): draws the map in the bottom-left corner of the 3D View (a ``gpu``
    POST_PIXEL draw handler) and runs modal: a click or a drag inside the map sets
    ``scene.ingress.map.point`` continuously (synthesis follows it through the point listeners);
    Enter, Space or a right-click finishes; Esc restores the point the pick started from.  Other
    events pass through, so the view can still be navigated.
    ``execute`` (scripts, background mode, redo panel): sets the point to the ``point`` property,
    the way typed coordinates would.
INGRESS_OT_goto_group_centre
    Sets the point to the mean map position of a strategy group's (or a layout's) motions.

The drawing is guarded: nothing is drawn in background mode, where any ``gpu`` call raises.  The
geometry (where the map is in the region, region pixel <-> map point) is plain Python,
``map_rect`` and ``region_to_point``, and is tested headless.
"""

from __future__ import annotations

import math
from typing import Any

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatVectorProperty, StringProperty

from ..core.plot import map_raster
from . import map_model

MAP_PIXELS = 280
"""Side of the map drawn in the 3D View, in pixels at UI scale 1."""
MARGIN = 20
TOOLBAR_MARGIN = 56


def map_rect(region_width: int, region_height: int, ui_scale: float = 1.0) -> tuple[float, float, float]:
    """(x0, y0, side) of the square map drawn in a region: bottom left, clear of the toolbar."""
    side = min(MAP_PIXELS * ui_scale, 0.6 * min(region_width, region_height))
    return (TOOLBAR_MARGIN * ui_scale, MARGIN * ui_scale, max(side, 16.0))


def region_to_point(rect: tuple[float, float, float], frame: map_raster.MapFrame, x: float, y: float,
                    clamp: bool = True) -> tuple[tuple[float, float], bool]:
    """Map point under region pixel (x, y), and whether the pixel is inside the map square."""
    x0, y0, side = rect
    u, v = (x - x0) / side, (y - y0) / side
    inside = 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0
    if clamp:
        u, v = min(max(u, 0.0), 1.0), min(max(v, 0.0), 1.0)
    return frame.from_unit(u, v), inside


def point_to_region(rect: tuple[float, float, float], frame: map_raster.MapFrame,
                    point: tuple[float, float]) -> tuple[float, float]:
    x0, y0, side = rect
    u, v = frame.to_unit(point)
    return (x0 + u * side, y0 + v * side)


# ------------------------------------------------------------------------------------------
# drawing (interactive only)
# ------------------------------------------------------------------------------------------

_draw: dict[str, Any] = {"handler": None, "op": None}


def _draw_callback() -> None:
    op = _draw["op"]
    if op is None or bpy.app.background:
        return
    try:
        op.draw_map()
    except Exception as exc:  # never let a drawing problem spam or break the viewport
        print(f"ingress: map drawing failed: {exc}")
        _remove_handler()


def _remove_handler() -> None:
    if _draw["handler"] is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_draw["handler"], "WINDOW")
    _draw.update(handler=None, op=None)


def _window_region(area: Any) -> Any:
    return next((r for r in area.regions if r.type == "WINDOW"), None)


class INGRESS_OT_pick_map_point(bpy.types.Operator):
    """Choose the map point: click or drag on the map shown in the 3D View (Enter: done, Esc: cancel)"""

    bl_idname = "ingress.pick_map_point"
    bl_label = "Pick on Map"
    bl_options = {"REGISTER", "UNDO"}

    point: FloatVectorProperty(name="Point", description="Map point (latent coordinates)", size=2,
                               precision=3)

    _texture = None
    _frame: map_raster.MapFrame | None = None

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
        if _draw["op"] is not None:
            self.report({"WARNING"}, "A map pick is already running")
            return {"CANCELLED"}
        try:
            mmap = map_model.load_map(context.scene)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._area = area
        self._start = map_model.get_point(context.scene)
        self._dragging = False
        self._scale = context.preferences.system.ui_scale
        region = _window_region(area)
        rect = map_rect(region.width, region.height, self._scale)
        size = int(max(32, min(512, round(rect[2]))))
        group = map_model.props.settings(context.scene).map
        self._image = map_raster.render_motion_map(mmap, size, colour_by=group.colour_by)
        self._frame = self._image.frame
        self._texture = None
        _draw["op"] = self
        _draw["handler"] = bpy.types.SpaceView3D.draw_handler_add(_draw_callback, (), "WINDOW", "POST_PIXEL")
        context.window_manager.modal_handler_add(self)
        context.workspace.status_text_set("Map: click or drag to choose the point · Enter / right-click: "
                                          "done · Esc: cancel")
        area.tag_redraw()
        return {"RUNNING_MODAL"}

    # geometry -----------------------------------------------------------------------------
    def _rect(self) -> tuple[float, float, float]:
        region = _window_region(self._area)
        return map_rect(region.width, region.height, self._scale)

    def _event_point(self, event: Any) -> tuple[tuple[float, float], bool]:
        region = _window_region(self._area)
        x, y = event.mouse_x - region.x, event.mouse_y - region.y
        return region_to_point(self._rect(), self._frame, x, y)

    # modal --------------------------------------------------------------------------------
    def modal(self, context: Any, event: Any) -> set:
        self._area.tag_redraw()
        if event.type == "ESC" and event.value == "PRESS":
            map_model.set_point(context.scene, self._start)
            self._end(context)
            return {"CANCELLED"}
        if event.type in {"RET", "NUMPAD_ENTER", "SPACE", "RIGHTMOUSE"} and event.value == "PRESS":
            self.point = map_model.get_point(context.scene)
            self._end(context)
            return {"FINISHED"}
        if event.type == "LEFTMOUSE":
            point, inside = self._event_point(event)
            if event.value == "PRESS" and inside:
                self._dragging = True
                map_model.set_point(context.scene, point)
                return {"RUNNING_MODAL"}
            if event.value == "RELEASE" and self._dragging:
                self._dragging = False
                return {"RUNNING_MODAL"}
        if event.type == "MOUSEMOVE" and self._dragging:
            point, _ = self._event_point(event)
            map_model.set_point(context.scene, point)
            return {"RUNNING_MODAL"}
        return {"PASS_THROUGH"}

    def cancel(self, context: Any) -> None:
        self._end(context)

    def _end(self, context: Any) -> None:
        _remove_handler()
        self._texture = None
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        self._area.tag_redraw()

    # drawing ------------------------------------------------------------------------------
    def draw_map(self) -> None:
        import blf
        import gpu
        from gpu_extras.batch import batch_for_shader

        if bpy.context.area != self._area:
            return
        x0, y0, side = self._rect()
        rgba = self._image.rgba
        h, w = rgba.shape[:2]
        if self._texture is None:
            data = rgba.astype("float32").ravel()
            try:
                buf = gpu.types.Buffer("FLOAT", data.size, data)
            except TypeError:  # a build without buffer-protocol support
                buf = gpu.types.Buffer("FLOAT", data.size, data.tolist())
            self._texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=buf)
        gpu.state.blend_set("ALPHA")
        shader = gpu.shader.from_builtin("IMAGE")
        quad = [(x0, y0), (x0 + side, y0), (x0 + side, y0 + side), (x0, y0 + side)]
        uv = [(0, 0), (1, 0), (1, 1), (0, 1)]
        batch = batch_for_shader(shader, "TRI_FAN", {"pos": quad, "texCoord": uv})
        shader.bind()
        shader.uniform_sampler("image", self._texture)
        batch.draw(shader)

        # outline, ring and cross-hair with the poly-line shader (line widths work on every backend)
        line = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
        region = bpy.context.region
        line.bind()
        line.uniform_float("viewportSize", (region.width, region.height))

        def stroke(points: list, width: float, colour: tuple, kind: str = "LINE_STRIP") -> None:
            line.uniform_float("lineWidth", width)
            line.uniform_float("color", colour)
            batch_for_shader(line, kind, {"pos": points}).draw(line)

        stroke(quad + [quad[0]], 1.0 * self._scale, (0.05, 0.05, 0.05, 1.0))
        px, py = point_to_region((x0, y0, side), self._frame, map_model.get_point(bpy.context.scene))
        r = 7.0 * self._scale
        circle = [(px + r * math.cos(2 * math.pi * k / 24), py + r * math.sin(2 * math.pi * k / 24))
                  for k in range(25)]
        stroke(circle, 4.0 * self._scale, (0.0, 0.0, 0.0, 1.0))
        stroke(circle, 2.0 * self._scale, (1.0, 1.0, 1.0, 1.0))
        cross = [(px - r * 0.6, py), (px + r * 0.6, py), (px, py - r * 0.6), (px, py + r * 0.6)]
        stroke(cross, 1.0 * self._scale, (0.0, 0.0, 0.0, 1.0), "LINES")
        gpu.state.blend_set("NONE")

        font = 0
        blf.size(font, 11 * self._scale)
        blf.color(font, 1.0, 1.0, 1.0, 1.0)
        blf.position(font, x0, y0 + side + 6 * self._scale, 0)
        p = map_model.get_point(bpy.context.scene)
        blf.draw(font, f"Map point ({p[0]:.2f}, {p[1]:.2f}) · drag to move · Enter done · Esc cancel")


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
    _remove_handler()
