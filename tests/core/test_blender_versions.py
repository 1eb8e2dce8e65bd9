"""Blender version checks live in one place (ingress_addon/blender/compat.py): no other module of the
add-on reads bpy.app.version or spells a version-specific identifier compat.py decides."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "ingress_addon"
COMPAT = PACKAGE / "blender" / "compat.py"
DECIDED_IN_COMPAT = ("app.version", "BLENDER_EEVEE", ".media_type", ".sequences", "action_group=",
                     "group_name=", "action_slot =")


def test_only_compat_reads_the_version_or_spells_what_it_decides():
    assert COMPAT.is_file()
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == COMPAT:
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            code = line.split("#", 1)[0]
            where = f"{path.relative_to(PACKAGE)}:{n}"
            offenders += [f"{where}: {word}" for word in DECIDED_IN_COMPAT if word in code]
    assert offenders == []


def test_compat_itself_decides_them():
    text = COMPAT.read_text(encoding="utf-8")
    assert all(word in text for word in ("bpy.app.version", "BLENDER_EEVEE_NEXT", "media_type", ".sequences"))


def _tested_versions() -> list[tuple[int, int, int]]:
    """The bpy versions the test command pins (tools/envs.sh)."""
    text = (PACKAGE.parent / "tools" / "envs.sh").read_text(encoding="utf-8")
    return sorted(tuple(int(x) for x in v.split(".")) for v in re.findall(r"bpy==(\d+\.\d+\.\d+)", text))


def test_manifest_range_test_command_and_readme_name_the_tested_versions():
    tested = _tested_versions()
    assert len(tested) == 6 and len({v[:2] for v in tested}) == 6, tested
    manifest = tomllib.loads((PACKAGE.parent / "blender_manifest.toml").read_text(encoding="utf-8"))
    newest = tested[-1]
    assert manifest["blender_version_min"] == "%d.%d.0" % tested[0][:2]
    assert manifest["blender_version_max"] == "%d.%d.0" % (newest[0], newest[1] + 1)  # exclusive
    test_sh = (PACKAGE.parent / "tools" / "test.sh").read_text(encoding="utf-8")
    default = re.search(r'INGRESS_BLENDERS:-([0-9. ]+)\}', test_sh)
    assert default is not None and default[1].split() == ["%d.%d" % v[:2] for v in tested]
    intro = (PACKAGE.parent / "README.md").read_text(encoding="utf-8").split("\n\n", 2)[1]
    assert all("%d.%d" % v[:2] in intro for v in tested), intro
