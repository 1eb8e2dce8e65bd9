"""The built extension zip installs into a sandboxed user folder with Blender's own installer, enables,
registers its panel and operators, and survives three disable/enable cycles without leftovers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import bpy
import pytest

REPO = Path(__file__).resolve().parents[2]
MODULE = "bl_ext.user_default.ingress_addon"
CHECK_SCRIPT = Path(__file__).with_name("_install_check.py")


def _linux_zip() -> Path:
    manifest = tomllib.loads((REPO / "blender_manifest.toml").read_text(encoding="utf-8"))
    return REPO / "build" / f"{manifest['id']}-{manifest['version']}-linux_x64.zip"


def _newest_source_mtime() -> float:
    sources = [p for p in (REPO / "ingress_addon").rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    paths = [REPO / "blender_manifest.toml", REPO / "tools" / "build.py", *sources]
    return max(p.stat().st_mtime for p in paths)


@pytest.fixture(scope="session")
def extension_zip() -> Path:
    """The linux-x64 extension zip from build/, (re)built when missing or older than the sources."""
    path = _linux_zip()
    if not path.is_file() or path.stat().st_mtime < _newest_source_mtime():
        proc = subprocess.run([sys.executable, str(REPO / "tools" / "build.py"), "--platform", "linux-x64"],
                              capture_output=True, text=True, timeout=1200)
        assert proc.returncode == 0, f"tools/build.py failed:\n{proc.stdout}\n{proc.stderr}"
    assert path.is_file()
    return path


@pytest.fixture(scope="module")
def install(extension_zip, tmp_path_factory) -> dict:
    """Run _install_check.py in a subprocess with its own BLENDER_USER_RESOURCES; its JSON result."""
    root = tmp_path_factory.mktemp("blender_user")
    out = root / "result.json"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(root / "resources"))
    proc = subprocess.run([sys.executable, str(CHECK_SCRIPT), str(extension_zip), str(out)], env=env,
                          capture_output=True, text=True, timeout=600)
    log = f"--- stdout\n{proc.stdout[-4000:]}\n--- stderr\n{proc.stderr[-4000:]}"
    assert proc.returncode == 0, log
    assert out.is_file(), log
    result = json.loads(out.read_text(encoding="utf-8"))
    assert "fatal" not in result, result.get("fatal", "") + log
    result["log"] = log
    return result


def _assert_nothing_left(state: dict, when: str) -> None:
    assert not state["enabled"], f"{when}: still enabled"
    assert state["types"] == [], f"{when}: classes left: {state['types']}"
    assert not state["scene_ingress"], f"{when}: Scene.ingress left"
    for key in ("handlers", "timers", "menu_entries", "properties", "keymap_items"):
        assert state[key] == [], f"{when}: {key} left: {state[key]}"


def test_zip_holds_the_package_and_exactly_the_wheels_its_manifest_lists(extension_zip):
    with zipfile.ZipFile(extension_zip) as zf:
        names = zf.namelist()
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode("utf-8"))
    assert "__init__.py" in names and "core/car/layout.py" in names and "blender/ui.py" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    generated = manifest["build"]["generated"]
    assert generated["platforms"] == ["linux-x64"]
    wheels = sorted(n for n in names if n.endswith(".whl"))
    assert sorted(w.removeprefix("./") for w in generated["wheels"]) == wheels
    assert [w.split("-")[2] for w in wheels] == ["cp311", "cp313"]  # Blender 4.2-5.0 and 5.1+
    assert all("manylinux" in w and "x86_64" in w for w in wheels)
    assert not [n for n in names if n.startswith("wheels/numpy")]


def test_installs_and_enables(install):
    assert install["blender"][:2] == list(bpy.app.version[:2])
    assert install["after_install"]["enabled"], f"{MODULE} not enabled after install\n{install['log']}"
    assert install["errors"] == [], "\n".join(install["errors"])


def test_panel_and_every_operator_registered(install):
    assert install["panel"], "INGRESS_PT_main is not registered"
    assert "INGRESS_OT_build_mockup" in install["expected"]["classes"]
    assert install["expected"]["operators"], "the package declares no operator"
    for idname, rna in install["operators"].items():
        assert not rna.startswith("missing"), f"{idname}: {rna}"
    assert all(install["registered_classes"].values()), install["registered_classes"]
    assert install["after_install"]["types"] == sorted(install["expected"]["classes"])
    assert install["after_install"]["scene_ingress"]


def test_bundled_scipy_wheel_for_this_python_is_installed_and_works(install, extension_zip):
    # The zip holds a cp311 (Blender 4.2-5.0) and a cp313 (5.1+) wheel: Blender must install the one
    # for the Python it runs, whichever that is, and that scipy must work with this Blender's numpy.
    assert install["python"] == list(sys.version_info[:2])  # the check ran on this test's Python
    with zipfile.ZipFile(extension_zip) as zf:
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode("utf-8"))
    wheels = manifest["build"]["generated"]["wheels"]
    tag = f"cp{sys.version_info.major}{sys.version_info.minor}"
    matching = [Path(w).name.split("-") for w in wheels if Path(w).name.split("-")[2] == tag]
    assert len(matching) == 1, (tag, wheels)
    name, version = matching[0][:2]
    assert install["site_packages_scipy"] == [f"{name}-{version}.dist-info"], install["site_packages_scipy"]
    bundled = install["bundled_scipy"]
    assert "error" not in bundled, bundled.get("error")
    assert bundled["version"] == version
    assert Path(bundled["path"]).is_relative_to(bundled["site_packages"])  # not the venv's scipy
    import numpy

    assert bundled["numpy"] == numpy.__version__


def test_disable_enable_three_times_leaves_nothing(install):
    assert len(install["cycles"]) == 3
    for i, cycle in enumerate(install["cycles"], start=1):
        _assert_nothing_left(cycle["disabled"], f"after disable #{i}")
        enabled = cycle["enabled"]
        assert enabled["enabled"] and enabled["scene_ingress"], f"after enable #{i}"
        assert enabled["types"] == sorted(install["expected"]["classes"]), f"after enable #{i}"
        assert not any(v.startswith("missing") for v in cycle["operators"].values()), cycle["operators"]
        assert enabled["handlers"] == install["after_install"]["handlers"]
    assert install["errors"] == [], "\n".join(install["errors"])
    _assert_nothing_left(install["final"], "after the final disable")


def test_installed_addon_builds_the_mockup(install):
    assert install["build_mockup"] == ["FINISHED"]
    from ingress_addon.core.car import layout as lay
    from ingress_addon.core.car import mockup as mk

    parts = mk.build_parts(lay.preset("car1_small_wagon"))
    assert len(install["mockup_objects"]) == len(parts), install["mockup_objects"]
