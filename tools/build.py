#!/usr/bin/env python3
"""Build the ingress_addon extension zips with Blender's own extension builder.

    python tools/build.py                  # -> build/ingress_addon-<version>-<platform>.zip
    python tools/build.py --out DIR        # zips into DIR instead
    python tools/build.py --platform linux-x64

Steps:
1. download the pinned scipy wheels for every platform and Python version (cached in build/wheels/);
2. stage blender_manifest.toml + the ingress_addon/ package (no __pycache__) + the wheels into
   build/stage/, writing the `wheels = [...]` list into the staged manifest (before any table);
3. run `blender_ext.py build --split-platforms` (from the bpy wheel of a venv) and then
   `blender_ext.py validate` on every zip, with every blender_ext.py found (4.2, 4.5, 5.0).

Numpy is not bundled: Blender ships it.  Wheels are never committed.  Needs Python >= 3.11 with pip,
and a bpy wheel installed in one of .venvs/bpy-* (`bash tools/envs.sh`) or in the running Python,
or --blender-ext PATH.  Exit status 0 only when every zip was built and validated.
"""

from __future__ import annotations

import argparse
import fcntl
import glob
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "ingress_addon"
MANIFEST = ROOT / "blender_manifest.toml"
BUILD = ROOT / "build"


@dataclass(frozen=True)
class WheelSpec:
    requirement: str
    """pip requirement, pinned (name==version)."""
    python: str
    """Python version the wheel is for ("3.11" for Blender 4.2-5.0, "3.13" for Blender 5.1+)."""
    pip_platform: str
    """Platform tag passed to `pip download --platform`."""
    blender_platform: str
    """Blender's platform name (manifest `platforms`)."""


SCIPY_PY311 = "scipy==1.13.1"
"""Last scipy with wheels for Python 3.11 that supports numpy 1.26 and 2.x alike (Blender 4.2-5.0)."""
SCIPY_PY313 = "scipy==1.18.1"
"""scipy for Blender 5.1+ (Python 3.13): it accepts numpy 2.0-2.7 (bpy 5.1.2-5.3.1 bring numpy 2.5.5, which
scipy 1.15.3 warns about).  Its Linux wheel is manylinux_2_28, the glibc floor of Blender 5.x itself."""

WHEELS: tuple[WheelSpec, ...] = (
    WheelSpec(SCIPY_PY311, "3.11", "manylinux_2_17_x86_64", "linux-x64"),
    WheelSpec(SCIPY_PY311, "3.11", "win_amd64", "windows-x64"),
    WheelSpec(SCIPY_PY311, "3.11", "macosx_12_0_arm64", "macos-arm64"),
    WheelSpec(SCIPY_PY313, "3.13", "manylinux_2_28_x86_64", "linux-x64"),
    WheelSpec(SCIPY_PY313, "3.13", "win_amd64", "windows-x64"),
    WheelSpec(SCIPY_PY313, "3.13", "macosx_12_0_arm64", "macos-arm64"),
)

STAGE_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo", ".*")


class BuildError(RuntimeError):
    """The build could not produce a valid extension."""


def log(message: str) -> None:
    print(f"build: {message}", flush=True)


# Blender's builder -----------------------------------------------------------------------------
def find_blender_ext(venvs: Path | None = None) -> list[Path]:
    """Every blender_ext.py available: the running Python's bpy first, then .venvs/bpy-* (newest first)."""
    found: list[Path] = []
    spec = importlib.util.find_spec("bpy")
    if spec is not None and spec.origin:
        found.extend(sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py")))
    venvs = venvs or Path(os.environ.get("INGRESS_VENVS", ROOT / ".venvs"))
    pattern = str(venvs / "bpy-*" / "lib" / "python3*" / "site-packages" / "bpy" / "*" / "scripts"
                  / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py")
    found.extend(Path(p) for p in sorted(glob.glob(pattern), reverse=True))
    unique: list[Path] = []
    for path in found:
        if path.resolve() not in [u.resolve() for u in unique]:
            unique.append(path)
    return unique


def blender_ext_version(path: Path) -> str:
    """The Blender version a blender_ext.py belongs to (the `bpy/<ver>/` folder name)."""
    return path.parents[4].name


def run_blender_ext(blender_ext: Path, *args: str) -> str:
    proc = subprocess.run([sys.executable, str(blender_ext), *args], capture_output=True, text=True)
    output = (proc.stdout + proc.stderr).strip()
    # blender_ext reports errors as "FATAL_ERROR: ..." or "ERROR: ..." lines.
    if proc.returncode != 0 or re.search(r"^(FATAL_)?ERROR", output, re.MULTILINE):
        raise BuildError(f"blender_ext.py ({blender_ext_version(blender_ext)}) {args[0]} failed:\n{output}")
    return output


# Wheels ----------------------------------------------------------------------------------------
def wheel_cache_dir(spec: WheelSpec, cache: Path) -> Path:
    name = spec.requirement.replace("==", "-")
    return cache / f"{name}-py{spec.python}-{spec.pip_platform}"


def download_wheel(spec: WheelSpec, cache: Path) -> Path:
    """The wheel file for a spec, downloaded with pip into the cache on first use."""
    folder = wheel_cache_dir(spec, cache)
    existing = sorted(folder.glob("*.whl"))
    if len(existing) == 1:
        return existing[0]
    if folder.exists():
        shutil.rmtree(folder)
    tmp = Path(tempfile.mkdtemp(prefix=".download-", dir=cache))
    try:
        cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
               "--only-binary=:all:", "--no-deps", "--python-version", spec.python,
               "--implementation", "cp", "--platform", spec.pip_platform, "--dest", str(tmp),
               spec.requirement]
        log(f"downloading {spec.requirement} for Python {spec.python} {spec.pip_platform}")
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wheels = sorted(tmp.glob("*.whl"))
        if proc.returncode != 0 or len(wheels) != 1:
            raise BuildError(f"pip download {spec.requirement} ({spec.python}, {spec.pip_platform}) failed:\n"
                             f"{proc.stdout}{proc.stderr}")
        tmp.rename(folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return next(folder.glob("*.whl"))


# Staging ---------------------------------------------------------------------------------------
def staged_manifest_text(source: str, wheel_paths: list[str]) -> str:
    """The source manifest with a `wheels = [...]` list inserted before its first table."""
    data = tomllib.loads(source)
    if "wheels" in data:
        raise BuildError(f"{MANIFEST.name}: must not list wheels itself; the build writes them")
    lines = source.splitlines(keepends=True)
    first_table = next((i for i, line in enumerate(lines) if re.match(r"\s*\[", line)), len(lines))
    block = "wheels = [\n" + "".join(f'  "{p}",\n' for p in wheel_paths) + "]\n\n"
    text = "".join(lines[:first_table]) + block + "".join(lines[first_table:])
    if tomllib.loads(text).get("wheels") != wheel_paths:
        raise BuildError("internal error: the staged manifest does not list the staged wheels")
    return text


def stage(stage_dir: Path, wheels: list[Path]) -> dict:
    """Fill stage_dir with manifest + package + wheels; return the staged manifest as a dict."""
    if stage_dir.exists():
        shutil.rmtree(stage_dir)
    shutil.copytree(PACKAGE, stage_dir, ignore=STAGE_IGNORE)
    (stage_dir / "wheels").mkdir()
    rel = []
    for wheel in wheels:
        shutil.copy2(wheel, stage_dir / "wheels" / wheel.name)
        rel.append(f"./wheels/{wheel.name}")
    text = staged_manifest_text(MANIFEST.read_text(encoding="utf-8"), rel)
    (stage_dir / "blender_manifest.toml").write_text(text, encoding="utf-8")
    return tomllib.loads(text)


def check_staged_wheels(stage_dir: Path, manifest: dict) -> None:
    """The staged manifest lists exactly the wheels in stage/wheels/."""
    listed = sorted(Path(p).name for p in manifest.get("wheels", []))
    present = sorted(p.name for p in (stage_dir / "wheels").glob("*"))
    if listed != present:
        raise BuildError(f"staged manifest lists wheels {listed} but stage/wheels has {present}")


def check_zip(zip_path: Path, expected_wheels: list[str]) -> None:
    """A built zip: manifest at the root, package __init__.py, and exactly its platform's wheels."""
    with zipfile.ZipFile(zip_path) as zf:
        names = set(zf.namelist())
        for required in ("blender_manifest.toml", "__init__.py", "core/car/layout.py", "blender/__init__.py"):
            if required not in names:
                raise BuildError(f"{zip_path.name}: missing {required}")
        if any("__pycache__" in n for n in names):
            raise BuildError(f"{zip_path.name}: contains __pycache__")
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode("utf-8"))
    generated = manifest.get("build", {}).get("generated", {})
    listed = sorted(Path(p).name for p in generated.get("wheels", manifest.get("wheels", [])))
    in_zip = sorted(Path(n).name for n in names if n.endswith(".whl"))
    if listed != in_zip:
        raise BuildError(f"{zip_path.name}: manifest lists {listed} but the zip holds {in_zip}")
    if in_zip != sorted(expected_wheels):
        raise BuildError(f"{zip_path.name}: holds wheels {in_zip}, expected {sorted(expected_wheels)}")


# Main ------------------------------------------------------------------------------------------
def build(out_dir: Path = BUILD, platforms: list[str] | None = None, blender_ext: Path | None = None,
          validate: bool = True) -> list[Path]:
    """Build (and validate) the extension zips into out_dir; return their paths."""
    cache = BUILD / "wheels"
    cache.mkdir(parents=True, exist_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    tools = [blender_ext] if blender_ext else find_blender_ext()
    if not tools:
        raise BuildError("no blender_ext.py found: run `bash tools/envs.sh bpy-4.5` (or pass --blender-ext)")
    manifest_platforms = tomllib.loads(MANIFEST.read_text(encoding="utf-8"))["platforms"]
    platforms = platforms or manifest_platforms
    unknown = sorted(set(platforms) - set(manifest_platforms))
    if unknown:
        raise BuildError(f"unknown platform(s) {unknown}; the manifest declares {manifest_platforms}")

    with open(BUILD / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one build at a time in this checkout
        specs = [spec for spec in WHEELS if spec.blender_platform in platforms]
        wheels = [download_wheel(spec, cache) for spec in specs]
        stage_dir = BUILD / "stage"
        manifest = stage(stage_dir, wheels)
        if platforms != manifest_platforms:
            # Building a subset: narrow the staged manifest so --split-platforms builds only those.
            text = (stage_dir / "blender_manifest.toml").read_text(encoding="utf-8")
            text = re.sub(r"^platforms = .*$", "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]",
                          text, count=1, flags=re.MULTILINE)
            (stage_dir / "blender_manifest.toml").write_text(text, encoding="utf-8")
            manifest = tomllib.loads(text)
        check_staged_wheels(stage_dir, manifest)
        log(f"staged {sum(1 for _ in stage_dir.rglob('*.py'))} Python files and {len(wheels)} wheels "
            f"in {stage_dir.relative_to(ROOT) if stage_dir.is_relative_to(ROOT) else stage_dir}")

        builder = tools[0]
        with tempfile.TemporaryDirectory(prefix=".zips-", dir=BUILD) as tmp:
            log(f"building with blender_ext.py from Blender {blender_ext_version(builder)}")
            run_blender_ext(builder, "build", "--source-dir", str(stage_dir), "--output-dir", tmp,
                            "--split-platforms")
            built = sorted(Path(tmp).glob("*.zip"))
            version = manifest["version"]
            expected = sorted(f"{manifest['id']}-{version}-{p.replace('-', '_')}.zip" for p in platforms)
            if sorted(z.name for z in built) != expected:
                raise BuildError(f"expected zips {expected}, blender_ext.py wrote {[z.name for z in built]}")
            for zip_path in built:
                platform = zip_path.stem.rsplit("-", 1)[1].replace("_", "-")
                check_zip(zip_path, [w.name for s, w in zip(specs, wheels) if s.blender_platform == platform])
                if validate:
                    for tool in tools:
                        run_blender_ext(tool, "validate", str(zip_path))
            results = []
            for zip_path in built:
                target = out_dir / zip_path.name
                os.replace(zip_path, target)
                results.append(target)
    if validate:
        log(f"validated {len(results)} zip(s) with blender_ext.py from Blender "
            f"{', '.join(blender_ext_version(t) for t in tools)}")
    for path in results:
        log(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=BUILD, help="folder for the zips (default: build/)")
    parser.add_argument("--platform", action="append", dest="platforms",
                        help="build only this platform (repeatable): linux-x64, windows-x64, macos-arm64")
    parser.add_argument("--blender-ext", type=Path, help="path to Blender's blender_ext.py")
    parser.add_argument("--no-validate", action="store_true", help="skip blender_ext.py validate")
    args = parser.parse_args(argv)
    try:
        build(args.out.resolve(), args.platforms, args.blender_ext, validate=not args.no_validate)
    except (BuildError, OSError, KeyError, tomllib.TOMLDecodeError) as exc:
        print(f"build: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
