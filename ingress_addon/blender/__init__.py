"""The Blender layer: thin glue over `core` (properties, operators, UI, import, rig writing).

Each module listed in MODULES exposes `CLASSES` (registered in order, unregistered in reverse)
and may define `register_extra()` / `unregister_extra()` for pointers, handlers and timers.
"""

from __future__ import annotations

import importlib

MODULE_NAMES: tuple[str, ...] = (
    "props",
    "ops_mockup",
    "ui",
    "library_props", "motion_events", "ops_import", "ops_scene_action", "ui_library",
    "map_model", "ops_train", "ops_map", "ui_map",
    "ops_synthesis", "ui_synthesis",
    "ops_predict",
    "ops_review", "ui_review",
)


def _modules() -> list:
    return [importlib.import_module(f".{name}", __name__) for name in MODULE_NAMES]


def register() -> None:
    import bpy

    for module in _modules():
        for cls in getattr(module, "CLASSES", ()):
            bpy.utils.register_class(cls)
        if hasattr(module, "register_extra"):
            module.register_extra()


def unregister() -> None:
    import bpy

    for module in reversed(_modules()):
        if hasattr(module, "unregister_extra"):
            module.unregister_extra()
        for cls in reversed(getattr(module, "CLASSES", ())):
            bpy.utils.unregister_class(cls)
