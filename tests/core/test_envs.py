"""tools/envs.sh picks the Python each environment needs (3.11 for bpy 4.2-5.0, 3.13 for 5.1-5.3) and
says which is missing; no environment is created here (--python / --python-version only look)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ENVS = Path(__file__).resolve().parents[2] / "tools" / "envs.sh"


def _envs(*args: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(ENVS), *args], capture_output=True, text=True, timeout=60,
                          env={**os.environ, **env})


@pytest.mark.parametrize(("name", "version"), [("core", "3.11"), ("core-np2", "3.11"), ("bpy-4.2", "3.11"),
                                               ("bpy-5.0", "3.11"), ("bpy-5.1", "3.13"), ("bpy-5.3", "3.13")])
def test_each_environment_names_its_python(name, version):
    proc = _envs("--python-version", name)
    assert proc.returncode == 0 and proc.stdout.strip() == version


def test_an_explicit_interpreter_is_used_when_it_is_that_version():
    me = "%d.%d" % sys.version_info[:2]
    var = "PYTHON313" if me == "3.13" else "PYTHON311"
    if me not in ("3.11", "3.13"):
        pytest.fail(f"the pure tests run on Python 3.11 or 3.13, not {me}")
    proc = _envs("--python", "bpy-5.3" if me == "3.13" else "bpy-4.5", **{var: sys.executable})
    assert proc.returncode == 0 and proc.stdout.strip() == sys.executable


def test_a_wrong_explicit_interpreter_is_named_not_replaced(tmp_path):
    fake = tmp_path / "python3.13"
    proc = _envs("--python", "bpy-5.3", PYTHON313=str(fake))
    assert proc.returncode == 1 and proc.stdout == ""
    assert proc.stderr.strip() == f"envs: PYTHON313={fake} is not a working Python 3.13"


def test_unknown_environment_is_a_usage_error():
    proc = _envs("--python", "bpy-9.9")
    assert proc.returncode == 2 and "unknown environment 'bpy-9.9'" in proc.stderr
