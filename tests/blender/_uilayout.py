"""Draw a panel headless: background mode has no UILayout, so a recorder stands in for one and checks
every call against the real UILayout RNA (the function exists, every keyword is one of its parameters,
every property set exists; `prop(data, name)` names a real property of `data`).

    from _uilayout import draw_panel
    calls = draw_panel(ui.INGRESS_PT_mockup)      # [(function, args, kwargs), ...]
    texts(calls), operators(calls)
"""

from __future__ import annotations

import bpy

CONTAINERS = ("row", "column", "box", "split", "column_flow", "grid_flow")


class RecordingLayout:
    def __init__(self, calls: list) -> None:
        object.__setattr__(self, "calls", calls)

    def __setattr__(self, name, value):
        assert name in bpy.types.UILayout.bl_rna.properties, f"UILayout has no property {name!r}"
        object.__setattr__(self, name, value)

    def __getattr__(self, name):
        functions = bpy.types.UILayout.bl_rna.functions
        assert name in functions, f"UILayout has no function {name!r}"
        params = {p.identifier for p in functions[name].parameters}

        def call(*args, **kwargs):
            unknown = set(kwargs) - params
            assert not unknown, f"UILayout.{name}() has no parameter(s) {unknown}"
            if name == "prop":
                data, prop = args[0], args[1]
                assert prop in data.bl_rna.properties, f"{data!r} has no property {prop!r}"
            if "icon" in kwargs:
                icons = bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys()
                assert kwargs["icon"] in icons, f"unknown icon {kwargs['icon']!r}"
            self.calls.append((name, args, kwargs))
            if name in CONTAINERS:
                return RecordingLayout(self.calls)
            if name == "operator":
                return OperatorProps(args[0] if args else kwargs["operator"])
            return None

        return call


class OperatorProps:
    def __init__(self, idname: str) -> None:
        module, name = idname.split(".")
        object.__setattr__(self, "_rna", getattr(getattr(bpy.ops, module), name).get_rna_type())

    def __setattr__(self, name, value):
        assert name in self._rna.properties, f"operator has no property {name!r}"


def draw_panel(panel_cls, context=None) -> list:
    """Call panel_cls.draw with a recording layout; returns the recorded calls."""
    context = context or bpy.context
    calls: list = []
    panel = type("P", (), {"layout": RecordingLayout(calls)})()
    if hasattr(panel_cls, "poll"):
        assert panel_cls.poll(context), f"{panel_cls.__name__}.poll() is False"
    panel_cls.draw(panel, context)
    return calls


def texts(calls: list) -> list[str]:
    return [str(kwargs["text"]) for _, _, kwargs in calls if "text" in kwargs]


def operators(calls: list) -> list[str]:
    return [args[0] if args else kwargs["operator"] for name, args, kwargs in calls if name == "operator"]
