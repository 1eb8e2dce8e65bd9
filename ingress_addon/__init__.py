"""ingress_addon: visualise and synthesise car-ingress motion strategies (Kawachi et al., AIST).

Importing this package does not import bpy: the method lives in `core` (numpy/scipy only) and can
be used from plain Python.  Blender calls `register()`, which loads the Blender layer lazily.
"""

__version__ = "0.1.0"


def register() -> None:
    from . import blender

    blender.register()


def unregister() -> None:
    from . import blender

    blender.unregister()
