"""`report` and `render` from the command line, and the one error format of every sub-command,
through both launchers (python -m ingress_addon, tools/blender_batch.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ingress_addon import cli

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "sample_data" / "clips" / "car1_small_wagon_A_head_first_F05_t0.bvh"
LAUNCHERS = {"python -m": [sys.executable, "-m", "ingress_addon"],
             "blender_batch.py": [sys.executable, str(REPO / "tools" / "blender_batch.py"), "--"]}


def _has_bpy() -> bool:
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.parametrize("command", list(cli.COMMANDS))
def test_help_of_every_command(command, capsys):
    if cli._command_module(command) is None:
        pytest.skip(f"{command} is not written in this build")
    assert cli.main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m ingress_addon " + command)


@pytest.mark.parametrize("argv,expected", [
    (["report", str(CLIP)], "ingress_addon report: error: the following arguments are required: --out"),
    (["report", str(CLIP), "--out", "x", "--bogus"],
     "ingress_addon report: error: unrecognized arguments: --bogus"),
    (["render", str(CLIP), "--out", "a.mp4", "--engine", "povray"],
     "ingress_addon render: error: argument --engine: invalid choice: 'POVRAY'"),
    (["inspect"], "ingress_addon inspect: error: the following arguments are required: FILE"),
    (["no-such"], "ingress_addon: error: argument COMMAND: invalid choice: 'no-such'"),
])
def test_bad_options_are_one_line_in_the_one_format(argv, expected, capsys):
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(expected), captured.err
    assert len(captured.err.strip().splitlines()) == 1 and captured.out == ""


def test_report_command_writes_the_folder(tmp_path, capsys):
    out = tmp_path / "rep"
    assert cli.main(["report", str(CLIP), "--out", str(out), "--margin", "25", "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == str(out / "index.html")
    data = json.loads((out / "summary.json").read_text())
    assert data["margin_mm"] == 25.0 and data["motions"][0]["motion"] == CLIP.stem


@pytest.mark.parametrize("argv,expected", [
    (["report", "nope.bvh"], "ingress_addon report: error: nope.bvh: no such file"),
    (["report", "point:1,2"],
     "ingress_addon report: error: point:1,2: a group: or point: motion needs --model"),
    (["report", str(CLIP), "--margin", "nan"], "ingress_addon report: error: --margin nan: expected"),
])
def test_report_errors_name_the_problem_and_write_nothing(argv, expected, tmp_path, capsys):
    out = tmp_path / "rep"
    assert cli.main(argv + ["--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(expected), err
    assert len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(_has_bpy(), reason="bpy is importable here")
@pytest.mark.parametrize("launcher", list(LAUNCHERS))
def test_render_says_it_needs_blender_before_any_work(launcher, tmp_path):
    out = tmp_path / "clip.mp4"
    proc = subprocess.run(LAUNCHERS[launcher] + ["render", str(CLIP), "--out", str(out)], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.startswith("ingress_addon render: error: 'render' needs Blender")
    assert len(proc.stderr.strip().splitlines()) == 1 and proc.stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("launcher", list(LAUNCHERS))
def test_both_launchers_behave_the_same(launcher, tmp_path):
    out = tmp_path / "rep"
    proc = subprocess.run(LAUNCHERS[launcher] + ["report", str(CLIP), "--out", str(out), "--quiet"],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == str(out / "index.html")
    bad = subprocess.run(LAUNCHERS[launcher] + ["report", "--bogus"], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "ingress_addon report: error: the following arguments are required: MOTION, --out"]
