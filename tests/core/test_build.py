"""The extension manifest and the build script's staging (no Blender needed)."""

from __future__ import annotations

import importlib.util
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def build():
    spec = importlib.util.spec_from_file_location("ingress_build", REPO / "tools" / "build.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def manifest_text() -> str:
    return (REPO / "blender_manifest.toml").read_text(encoding="utf-8")


def test_manifest_required_keys_and_values(manifest_text):
    data = tomllib.loads(manifest_text)
    for key in ("schema_version", "id", "version", "name", "tagline", "maintainer", "type", "license",
                "blender_version_min"):
        assert key in data, key
    assert data["id"] == "ingress_addon" and data["type"] == "add-on"
    assert data["version"] == "0.1.0" and data["blender_version_min"] == "4.2.0"
    assert data["license"] == ["SPDX:GPL-3.0-or-later"]
    # Blender's rule: at most 64 characters, ending in a letter, digit or closing bracket
    assert len(data["tagline"]) <= 64 and (data["tagline"][-1].isalnum() or data["tagline"][-1] in ")]}")
    assert set(data["permissions"]) == {"files"}  # honest: files only, no network
    assert "wheels" not in data  # written by the build into the staged copy


def test_manifest_top_level_keys_come_before_any_table(manifest_text):
    seen_table = False
    for line in manifest_text.splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            seen_table = True
        elif seen_table and "=" in stripped and not stripped.startswith("#"):
            key = stripped.split("=")[0].strip()
            assert key in tomllib.loads(manifest_text)["permissions"], f"top-level key {key!r} after a table"


def test_version_matches_package(manifest_text):
    import ingress_addon

    assert tomllib.loads(manifest_text)["version"] == ingress_addon.__version__


def test_wheel_specs_cover_every_platform_for_both_pythons(build, manifest_text):
    platforms = tomllib.loads(manifest_text)["platforms"]
    assert set(platforms) == {"linux-x64", "windows-x64", "macos-arm64"}
    for python in ("3.11", "3.13"):
        assert sorted(s.blender_platform for s in build.WHEELS if s.python == python) == sorted(platforms)
    assert all("==" in s.requirement and s.requirement.startswith("scipy") for s in build.WHEELS)
    assert not any(s.requirement.startswith("numpy") for s in build.WHEELS)  # Blender ships numpy


def test_staged_manifest_lists_the_wheels_before_the_first_table(build, manifest_text):
    wheels = ["./wheels/scipy-1.13.1-cp311-cp311-win_amd64.whl",
              "./wheels/scipy-1.15.3-cp313-cp313-win_amd64.whl"]
    text = build.staged_manifest_text(manifest_text, wheels)
    data = tomllib.loads(text)
    assert data["wheels"] == wheels
    assert "wheels" not in data["permissions"]
    assert text.index("wheels = [") < text.index("[permissions]")


def test_staging_refuses_a_source_manifest_with_wheels(build):
    with pytest.raises(build.BuildError, match="must not list wheels"):
        build.staged_manifest_text('id = "x"\nwheels = ["./a.whl"]\n', ["./b.whl"])


def test_check_staged_wheels(build, tmp_path):
    (tmp_path / "wheels").mkdir()
    (tmp_path / "wheels" / "a-1-cp311-cp311-win_amd64.whl").write_bytes(b"")
    build.check_staged_wheels(tmp_path, {"wheels": ["./wheels/a-1-cp311-cp311-win_amd64.whl"]})
    with pytest.raises(build.BuildError, match="lists wheels"):
        build.check_staged_wheels(tmp_path, {"wheels": []})
