"""The pure part (ingress_addon/core) never imports Blender, directly or through its imports.

Also checks that `import ingress_addon` and the CLI dispatcher stay Blender-free, so the method can be
used from plain Python and `python -m ingress_addon --help` works without bpy.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CORE = REPO / "ingress_addon" / "core"
BLENDER_MODULES = ("bpy", "bpy_extras", "bpy_types", "mathutils", "bmesh", "gpu", "gpu_extras", "bgl", "blf",
                   "bl_math", "bl_ui", "bl_operators", "addon_utils", "aud", "idprop", "imbuf", "freestyle")

CHECK = r"""
import importlib, json, pkgutil, sys
FORBIDDEN = set(json.loads(sys.argv[1]))

class NoBlender:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in FORBIDDEN:
            raise ImportError(f"Blender module {name!r} imported from the pure part")
        return None

sys.meta_path.insert(0, NoBlender())
for name in list(sys.modules):
    if name.split(".")[0] in FORBIDDEN:
        del sys.modules[name]

import ingress_addon, ingress_addon.core, ingress_addon.cli
names = ["ingress_addon", "ingress_addon.cli"]
for info in pkgutil.walk_packages(ingress_addon.core.__path__, "ingress_addon.core."):
    names.append(info.name)
failures = {}
for name in names:
    try:
        importlib.import_module(name)
    except Exception as exc:
        failures[name] = f"{type(exc).__name__}: {exc}"
print(json.dumps({"imported": names, "failures": failures}))
"""


def test_core_imports_without_blender():
    proc = subprocess.run([sys.executable, "-c", CHECK, json.dumps(BLENDER_MODULES)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "ingress_addon.core.car.layout" in result["imported"]
    assert "ingress_addon.core.car.mockup" in result["imported"]
    assert result["failures"] == {}, "\n".join(f"{k}: {v}" for k, v in result["failures"].items())


def test_core_sources_have_no_blender_import():
    offenders = []
    for path in sorted(CORE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                if name.split(".")[0] in BLENDER_MODULES:
                    offenders.append(f"{path.relative_to(REPO)}:{node.lineno}: import {name}")
    assert not offenders, "\n".join(offenders)


def test_core_uses_relative_imports_inside_the_package():
    # Blender loads extensions as bl_ext.<repo>.ingress_addon: absolute `ingress_addon.` imports break.
    offenders = []
    for path in sorted((REPO / "ingress_addon").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith(
                    "ingress_addon"):
                offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
            elif isinstance(node, ast.Import) and any(a.name.startswith("ingress_addon") for a in node.names):
                offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert not offenders, "absolute imports of the package: " + ", ".join(offenders)
