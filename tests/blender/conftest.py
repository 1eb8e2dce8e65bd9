"""Blender tests: run with the real bpy module (one run per supported Blender version).

- The whole folder is skipped when bpy cannot be imported (e.g. in .venvs/core).
- Every test starts and ends with a fresh factory scene (`wm.read_homefile(app_template="")`).
- Request the `addon` fixture (or `pytestmark = pytest.mark.usefixtures("addon")`) to have the in-repo
  package registered; it is unregistered at the end of the session.
- At the end of the session nothing of the add-on may remain registered: leftovers are removed and
  reported as an error.
- The process then ends with os._exit(pytest's status), skipping the bpy module's own teardown: bpy
  4.2.23 segfaults at exit once any property with an `update=` callback was registered (even a bare
  PropertyGroup, registered and unregistered), and bpy 4.5.17 hangs at exit while an operator or panel
  class is still registered.  Neither happens in the Blender program; both would fail a passing run.
"""

from __future__ import annotations

import os
import sys

import pytest

try:
    import bpy
except ImportError:  # not a Blender environment: collect nothing here
    bpy = None
    collect_ignore_glob = ["test_*.py"]


def _leftovers() -> list[str]:
    names = [name for name in dir(bpy.types) if name.startswith("INGRESS_")]
    if hasattr(bpy.types.Scene, "ingress"):
        names.append("Scene.ingress")
    return names


@pytest.fixture(scope="session", autouse=True)
def _nothing_left_registered():
    yield
    if bpy is None:
        return
    leftovers = _leftovers()
    for name in leftovers:
        if name == "Scene.ingress":
            del bpy.types.Scene.ingress
        else:
            bpy.utils.unregister_class(getattr(bpy.types, name))
    assert not leftovers, f"still registered at the end of the tests: {leftovers}"


@pytest.fixture(scope="session")
def addon():
    """The in-repo ingress_addon package, registered for the session (yields the package)."""
    import ingress_addon

    ingress_addon.register()
    yield ingress_addon
    bpy.ops.wm.read_homefile(app_template="")
    ingress_addon.unregister()


@pytest.fixture(autouse=True)
def fresh_scene():
    """A fresh factory-startup file (cube, camera, light) before and after each test."""
    bpy.ops.wm.read_homefile(app_template="")
    yield bpy.context.scene
    bpy.ops.wm.read_homefile(app_template="")


@pytest.fixture(scope="session")
def blender_version() -> tuple[int, int, int]:
    return tuple(bpy.app.version)


def pytest_sessionfinish(session, exitstatus):
    session.config._ingress_exitstatus = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    status = getattr(config, "_ingress_exitstatus", None)
    if bpy is None or status is None:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
