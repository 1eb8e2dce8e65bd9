"""Install the built extension zip with Blender's installer, then cycle disable/enable; print JSON.

Run by test_install.py in a subprocess with BLENDER_USER_RESOURCES pointing at a temporary folder:

    python tests/blender/_install_check.py ZIP OUT.json
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import traceback

import bpy

MODULE = "bl_ext.user_default.ingress_addon"
CYCLES = 3


def package_modules() -> list:
    return [m for name, m in sorted(sys.modules.items()) if name == MODULE or name.startswith(MODULE + ".")]


def from_package(obj) -> bool:
    module = getattr(obj, "__module__", None) or ""
    return module == MODULE or module.startswith(MODULE + ".")


def package_classes() -> list[type]:
    """The classes the installed package declares (blender/__init__.py MODULE_NAMES -> CLASSES)."""
    blender = sys.modules[MODULE + ".blender"]
    return [cls for module in blender._modules() for cls in getattr(module, "CLASSES", ())]


def registered_state(modules: list, classes: list[type]) -> dict:
    """Everything of the add-on that is visible in Blender right now."""
    types = {cls.__name__ for cls in classes if cls.is_registered}
    types.update(n for n in dir(bpy.types) if n.startswith("INGRESS_"))
    state: dict = {
        "types": sorted(types),
        "scene_ingress": hasattr(bpy.types.Scene, "ingress"),
        "enabled": MODULE in bpy.context.preferences.addons,
        "handlers": [],
        "timers": [],
        "menu_entries": [],
        "properties": [],
        "keymap_items": [],
    }
    for name in dir(bpy.app.handlers):
        handlers = getattr(bpy.app.handlers, name)
        if isinstance(handlers, list):
            state["handlers"] += [f"{name}: {getattr(f, '__name__', f)}" for f in handlers if from_package(f)]
    for module in modules:
        for value in list(vars(module).values()):
            if callable(value) and from_package(value) and not isinstance(value, type):
                try:
                    if bpy.app.timers.is_registered(value):
                        state["timers"].append(f"{module.__name__}.{value.__name__}")
                except (TypeError, ValueError):
                    pass
    for name in dir(bpy.types):
        cls = getattr(bpy.types, name, None)
        draw = getattr(cls, "draw", None)
        for func in getattr(draw, "_draw_funcs", ()) or ():
            if from_package(func):
                state["menu_entries"].append(f"{name}: {func.__name__}")
        rna = getattr(cls, "bl_rna", None)
        if rna is not None and not name.startswith("INGRESS_"):
            for prop in rna.properties:
                if prop.identifier.startswith("ingress"):
                    state["properties"].append(f"{name}.{prop.identifier}")
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is not None:
        for keymap in keyconfig.keymaps:
            state["keymap_items"] += [f"{keymap.name}: {k.idname}" for k in keymap.keymap_items
                                      if k.idname.startswith("ingress.")]
    return state


def expected_classes(classes: list[type]) -> dict:
    operators = [cls.bl_idname for cls in classes if issubclass(cls, bpy.types.Operator)]
    return {"classes": sorted(cls.__name__ for cls in classes), "operators": sorted(operators)}


def operators_callable(operators: list[str]) -> dict:
    found = {}
    for idname in operators:
        category, name = idname.split(".")
        try:
            found[idname] = getattr(getattr(bpy.ops, category), name).get_rna_type().identifier
        except (AttributeError, KeyError) as exc:
            found[idname] = f"missing: {exc}"
    return found


BUNDLED_SCIPY_CHECK = """
import sys, warnings
sys.path.insert(0, sys.argv[1])
warnings.simplefilter("error")  # e.g. "A NumPy version >=1.23.5 and <2.5.0 is required for this SciPy"
import numpy as np
import scipy
from scipy import linalg, optimize
from scipy.spatial.distance import cdist
a = np.array([[4.0, 1.0], [1.0, 3.0]])
assert np.allclose(a @ linalg.solve(a, [1.0, 2.0]), [1.0, 2.0])
assert abs(optimize.minimize(lambda x: (x[0] - 2.0) ** 2, [0.0]).x[0] - 2.0) < 1e-4
assert cdist([[0.0, 0.0]], [[3.0, 4.0]])[0, 0] == 5.0
print(scipy.__version__, scipy.__file__, np.__version__)
"""


def bundled_scipy(site_packages: str) -> dict:
    """Import the scipy Blender extracted from the zip (first on the path, warnings as errors) with this
    Python's numpy and call the parts the add-on uses; in a subprocess, so this one keeps its imports."""
    proc = subprocess.run([sys.executable, "-c", BUNDLED_SCIPY_CHECK, site_packages],
                          capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        return {"error": (proc.stdout + proc.stderr).strip()[-2000:]}
    version, path, numpy_version = proc.stdout.split()[-3:]
    return {"version": version, "path": path, "numpy": numpy_version, "site_packages": site_packages}


def main() -> dict:
    import addon_utils  # importable only after bpy (which puts Blender's script modules on sys.path)

    zip_path = sys.argv[1]
    errors: list[str] = []

    def handle_error(exc):
        errors.append("".join(traceback.format_exception(exc)).strip())

    result: dict = {"python": list(sys.version_info[:2]), "blender": list(bpy.app.version), "errors": errors}
    ret = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                   enable_on_install=True)
    result["install_return"] = sorted(ret)
    if MODULE not in bpy.context.preferences.addons:
        result["after_install"] = {"enabled": False}
        return result
    classes = package_classes()
    result["after_install"] = registered_state(package_modules(), classes)
    result["expected"] = expected_classes(classes)
    result["panel"] = hasattr(bpy.types, "INGRESS_PT_main")
    result["operators"] = operators_callable(result["expected"]["operators"])
    result["registered_classes"] = {cls.__name__: cls.is_registered for cls in classes}

    # The bundled wheels Blender extracted into the extensions' site-packages (under .local/).
    found = sorted((root, name) for root, dirs, _ in os.walk(os.environ["BLENDER_USER_RESOURCES"])
                   for name in dirs if name.startswith("scipy-") and name.endswith(".dist-info"))
    result["site_packages_scipy"] = [name for _, name in found]
    if len(found) == 1:
        result["bundled_scipy"] = bundled_scipy(found[0][0])

    cycles = []
    for _ in range(CYCLES):
        modules, classes = package_modules(), package_classes()
        addon_utils.disable(MODULE, default_set=True, handle_error=handle_error)
        after_disable = registered_state(modules, classes)
        addon_utils.enable(MODULE, default_set=True, handle_error=handle_error)
        after_enable = registered_state(package_modules(), package_classes())
        cycles.append({"disabled": after_disable, "enabled": after_enable,
                       "operators": operators_callable(result["expected"]["operators"])})
    result["cycles"] = cycles

    # The installed add-on works: its operator builds the mock-up in the factory scene.
    bpy.ops.wm.read_homefile(app_template="")
    try:
        result["build_mockup"] = sorted(bpy.ops.ingress.build_mockup())
        result["mockup_objects"] = sorted(o.name for o in bpy.data.objects
                                          if o.name.startswith("IngressMockup."))
    except Exception as exc:  # reported, not raised: the JSON must be written
        errors.append(f"build_mockup: {exc}")

    # Leave nothing registered (bpy 4.5 hangs at exit otherwise).
    modules, classes = package_modules(), package_classes()
    addon_utils.disable(MODULE, default_set=True, handle_error=handle_error)
    result["final"] = registered_state(modules, classes)
    return result


if __name__ == "__main__":
    try:
        outcome = main()
    except Exception:
        outcome = {"fatal": traceback.format_exc()}
    with open(sys.argv[2], "w", encoding="utf-8") as fh:
        json.dump(outcome, fh, indent=2)
    # Skip the bpy module's teardown, which can crash (4.2) or hang (4.5): see tests/blender/conftest.py.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
