"""Stand-ins for what background mode does not have: screens, areas, regions, events, workspaces, a
window manager and the gpu / blf modules.  They record what the add-on does to them, so the modal
code of the pick and the training can be driven headless with the real scene and real bpy."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import bpy


class Pointed:
    def as_pointer(self) -> int:
        return id(self)


class Region(Pointed):
    def __init__(self, type: str, x: float, y: float, width: float, height: float) -> None:
        self.type, self.x, self.y, self.width, self.height = type, x, y, width, height


class Area(Pointed):
    def __init__(self, regions: list[Region], type: str = "VIEW_3D") -> None:
        self.type, self.regions, self.redraws = type, regions, 0

    def tag_redraw(self) -> None:
        self.redraws += 1


def view3d(width: int = 1000, height: int = 800, hud: tuple | None = None,
           sidebar: int = 0, toolbar: int = 40) -> Area:
    """A 3D View at window (0, 0): main region, toolbar, optional redo panel (x, y, w, h) and sidebar."""
    regions = [Region("WINDOW", 0, 0, width, height), Region("TOOLS", 0, 0, toolbar, height)]
    if sidebar:
        regions.append(Region("UI", width - sidebar, 0, sidebar, height))
    if hud:
        regions.append(Region("HUD", *hud))
    return Area(regions)


def quad_view(width: int = 1000, height: int = 800) -> Area:
    w, h = width // 2, height // 2
    # Blender lists the quadrants in its own order; the bottom-left one is not the first
    return Area([Region("WINDOW", 0, h, w, h), Region("WINDOW", w, h, w, h),
                 Region("WINDOW", 0, 0, w, h), Region("WINDOW", w, 0, w, h)])


class Screen(Pointed):
    def __init__(self, areas: list[Area]) -> None:
        self.areas, self.is_animation_playing = areas, False


class Workspace(Pointed):
    def __init__(self, name: str) -> None:
        self.name, self.status = name, []

    def status_text_set(self, text: Any) -> None:
        self.status.append(text)

    @property
    def showing(self) -> Any:
        return self.status[-1] if self.status else None


class Window(Pointed):
    def __init__(self) -> None:
        self.cursor = "DEFAULT"


class WindowManager:
    """Records timers; its progress cursor acts on the *active* window, as Blender's does."""

    def __init__(self, window: Window) -> None:
        self.active, self.timers, self.removed = window, [], []

    def event_timer_add(self, step: float, window: Any = None) -> Any:
        timer = SimpleNamespace(step=step, window=window)
        self.timers.append(timer)
        return timer

    def event_timer_remove(self, timer: Any) -> None:
        self.timers.remove(timer)
        self.removed.append(timer)

    def progress_begin(self, lo: float, hi: float) -> None:
        self.active.cursor = "WAIT"

    def progress_update(self, value: float) -> None:
        self.active.cursor = "WAIT"

    def progress_end(self) -> None:
        self.active.cursor = "DEFAULT"

    def modal_handler_add(self, op: Any) -> bool:
        return True


def context(area: Area | None, screen: Screen, workspace: Workspace, wm: WindowManager | None = None,
            window: Window | None = None) -> SimpleNamespace:
    window = window or Window()
    return SimpleNamespace(scene=bpy.context.scene, area=area, screen=screen, workspace=workspace,
                           window=window, window_manager=wm or WindowManager(window),
                           preferences=SimpleNamespace(system=SimpleNamespace(ui_scale=1.0)))


def event(type: str, value: str = "PRESS", x: float = 0, y: float = 0) -> SimpleNamespace:
    return SimpleNamespace(type=type, value=value, mouse_x=x, mouse_y=y)


# ------------------------------------------------------------------------------------------
# gpu / blf recorders
# ------------------------------------------------------------------------------------------


class _Shader:
    def __init__(self, log: list, name: str) -> None:
        self.log, self.name = log, name

    def bind(self) -> None:
        self.log.append(("bind", self.name))

    def uniform_float(self, name: str, value: Any) -> None:
        self.log.append(("uniform_float", self.name, name, value))

    def uniform_sampler(self, name: str, value: Any) -> None:
        self.log.append(("uniform_sampler", self.name, name, value))


class GPU:
    """gpu with .types (Buffer, GPUTexture), .state (blend_get / blend_set) and .shader.from_builtin."""

    def __init__(self, blend: str = "MULTIPLY", fail_on: str | None = None) -> None:
        self.log: list = []
        self.blend = blend
        log = self.log
        gpu_self = self

        class _Types:
            @staticmethod
            def Buffer(fmt: str, size: int, data: Any) -> Any:  # noqa: N802 (gpu's spelling)
                log.append(("Buffer", fmt, size))
                return ("buffer", size)

            @staticmethod
            def GPUTexture(size: tuple, format: str, data: Any) -> Any:  # noqa: N802
                log.append(("GPUTexture", size, format))
                return ("texture", size)

        class _State:
            @staticmethod
            def blend_get() -> str:
                return gpu_self.blend

            @staticmethod
            def blend_set(mode: str) -> None:
                log.append(("blend_set", mode))
                gpu_self.blend = mode

        class _ShaderModule:
            @staticmethod
            def from_builtin(name: str) -> _Shader:
                log.append(("from_builtin", name))
                if name == fail_on:
                    raise RuntimeError(f"no shader {name}")
                return _Shader(log, name)

        self.types, self.state, self.shader = _Types, _State, _ShaderModule

    def batch_for_shader(self, shader: _Shader, kind: str, attrs: dict) -> Any:
        log = self.log
        log.append(("batch", shader.name, kind, sorted(attrs)))
        return SimpleNamespace(draw=lambda s: log.append(("draw", s.name, kind)))


class BLF:
    def __init__(self) -> None:
        self.log: list = []

    def __getattr__(self, name: str) -> Any:
        return lambda *args: self.log.append((name, *args))
