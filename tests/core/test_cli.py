"""The batch CLI dispatcher: lazy sub-commands, usage errors, one-line error messages."""

from __future__ import annotations

import argparse
import subprocess
import sys
import types
from pathlib import Path

import pytest

from ingress_addon import cli

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def fake_command(monkeypatch):
    """Register a sub-command `fake` whose run() does what the test asks."""
    module = types.ModuleType("ingress_addon.cli.fake")
    behaviour: dict = {}

    def add_arguments(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("path")

    def run(args: argparse.Namespace) -> int:
        if "raise" in behaviour:
            raise behaviour["raise"]
        return behaviour.get("status", 0)

    module.add_arguments, module.run = add_arguments, run
    monkeypatch.setitem(sys.modules, "ingress_addon.cli.fake", module)
    monkeypatch.setitem(cli.COMMANDS, "fake", "a test command")
    return behaviour


def test_help_lists_the_commands_without_importing_them(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("demo", "inspect", "train", "synthesize", "render"):
        assert name in out


def test_usage_errors_exit_2(capsys):
    assert cli.main([]) == 2
    assert cli.main(["no-such-command"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_a_command_not_written_yet_says_so(monkeypatch, capsys):
    monkeypatch.setitem(cli.COMMANDS, "later", "not yet")
    assert cli.main(["later"]) == 2
    err = capsys.readouterr().err.strip()
    assert "'later' is not available yet" in err and len(err.splitlines()) == 1


def test_run_status_is_the_exit_status(fake_command):
    assert cli.main(["fake", "x"]) == 0
    fake_command["status"] = 3
    assert cli.main(["fake", "x"]) == 3


@pytest.mark.parametrize(
    ("exc", "expected"),
    [
        (cli.CliError("motions/a.bvh: not a BVH file"), "fake: error: motions/a.bvh: not a BVH file"),
        (FileNotFoundError(2, "No such file or directory", "model.json"),
         "fake: error: model.json: No such file or directory"),
        (ValueError("layout 'x': d must be greater than zero"), "error: layout 'x': d must be greater"),
        (RuntimeError("boom\nsecond line"), "error: RuntimeError: boom second line"),
    ],
)
def test_errors_are_one_line_on_stderr(fake_command, capsys, exc, expected):
    fake_command["raise"] = exc
    assert cli.main(["fake", "x"]) == 1
    captured = capsys.readouterr()
    assert expected in captured.err
    assert len(captured.err.strip().splitlines()) == 1
    assert captured.out == ""


def test_python_m_entry_point_without_blender():
    proc = subprocess.run([sys.executable, "-m", "ingress_addon", "--help"], cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "demo" in proc.stdout


def test_demo_without_blender_fails_clearly(tmp_path):
    try:
        import bpy  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("bpy is importable here")
    cmd = [sys.executable, "-m", "ingress_addon", "demo", "--no-build", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert "needs Blender" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.blend"))
