"""`render` and `report` as a user runs them on real Blender, through both launchers: captured,
library (--blend) and synthesised motions, side by side, and the errors (one line, nothing written)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import bpy
import pytest
from _mp4 import mp4_info

from ingress_addon import cli
from ingress_addon.core.io.bvh import read_bvh

REPO = Path(__file__).resolve().parents[2]
CLIPS = REPO / "sample_data" / "clips"
CLIP = CLIPS / "car1_small_wagon_A_head_first_F05_t0.bvh"
OTHER = CLIPS / "car3_sports_B_hips_first_F05_t0.bvh"
LAUNCHERS = {"python -m": [sys.executable, "-m", "ingress_addon"],
             "blender_batch.py": [sys.executable, str(REPO / "tools" / "blender_batch.py"), "--"]}
SMALL = ["--resolution", "96x54", "--fps", "2"]
pytestmark = pytest.mark.usefixtures("addon")


def run(launcher: str, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(LAUNCHERS[launcher] + list(args), cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("command", list(cli.COMMANDS))
def test_help_is_the_same_from_both_launchers(command):
    a, b = run("python -m", command, "--help"), run("blender_batch.py", command, "--help")
    assert a.returncode == b.returncode == 0, a.stderr + b.stderr
    def body(text: str) -> str:  # the usage lines name the launcher
        return text[text.index("\n\n"):]

    assert body(a.stdout) == body(b.stdout)


@pytest.mark.parametrize("launcher", list(LAUNCHERS))
def test_render_a_captured_motion(launcher, tmp_path):
    out = tmp_path / "clip.mp4"
    proc = run(launcher, "render", str(CLIP), "--out", str(out), "--frames", "60:180", *SMALL)
    assert proc.returncode == 0, proc.stderr
    info = mp4_info(out)
    assert info["codec"] == "avc1" and info["size"] == (96, 54) and info["frames"] == 5  # 2 s at 2 fps
    lines = proc.stdout.strip().splitlines()
    assert lines[-1].startswith(f"wrote {out}")
    assert not [x for x in lines if "Video append" in x or "Saved:" in x]  # Blender's chatter is silenced
    assert proc.stderr == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]


def test_render_errors_are_one_line_and_write_nothing(tmp_path):
    last = read_bvh(CLIP).frames - 1  # the clip's own last frame, whatever sample data holds
    cases = [
        (["render", str(CLIP), "--out", str(tmp_path / "a.mp4"), "--resolution", "641x360"],
         "ingress_addon render: error: resolution 641x360: H.264 needs even sizes"),
        (["render", str(CLIP), "--out", str(tmp_path / "a.avi")],
         f"ingress_addon render: error: {tmp_path / 'a.avi'}: the clip must be an .mp4 file"),
        (["render", str(CLIP), "--out", str(tmp_path / "a.mp4"), "--frames", "100:9999"],
         f"ingress_addon render: error: frame range 100:9999 is outside the motion's frames 0:{last}"),
        (["render", "no_such_motion", "--out", str(tmp_path / "a.mp4")],
         "ingress_addon render: error: no_such_motion: not a BVH file, and no .blend to find it in"),
        (["render", str(CLIP), "--out", str(tmp_path / "a.mp4"), "--camera", "inside"],
         "ingress_addon render: error: argument --camera: invalid choice: 'inside'"),
    ]
    for argv, expected in cases:
        proc = run("python -m", *argv)
        assert proc.returncode in (1, 2) and proc.stderr.startswith(expected), (argv, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_library_motions_of_a_blend_render_and_report(tmp_path):
    from ingress_addon.blender import library_import

    bpy.ops.wm.read_homefile(app_template="")
    (action,) = library_import.import_motions(bpy.context.scene, [str(CLIP)])
    blend = tmp_path / "lib.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    name, frames, fps = action.name, action.ingress.frames, action.ingress.fps
    bpy.ops.wm.read_homefile(app_template="")
    out = tmp_path / "lib.mp4"
    proc = run("python -m", "render", name, "--blend", str(blend), "--out", str(out), "--body", "volumes",
               *SMALL)
    assert proc.returncode == 0, proc.stderr
    assert mp4_info(out)["frames"] == int((frames - 1) / fps * 2) + 1
    proc = run("blender_batch.py", "report", name, "--blend", str(blend), "--out", str(tmp_path / "rep"),
               "--quiet")
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((tmp_path / "rep" / "summary.json").read_text())["motions"][0]
    assert rec["motion"] == name and rec["layout"] == "car1_small_wagon"
    bad = run("python -m", "render", "nobody", "--blend", str(blend), "--out", str(tmp_path / "x.mp4"))
    assert bad.returncode == 1 and f"{blend}: no library motion 'nobody' (motions: {name})" in bad.stderr


def test_side_by_side_of_two_designs_synthesised(tmp_path):
    """A small model trained from four clips; one group in two layouts, side by side."""
    files = sorted(CLIPS.glob("car[13]_*_M50_t0.bvh"))
    model = tmp_path / "model.json"
    proc = run("python -m", "train", *map(str, files), "--out", str(model), "--quiet")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "designs.mp4"
    proc = run("python -m", "render", "group:A_head_first", "--model", str(model), "--layout",
               "car1_small_wagon", "--layout", "car3_sports", "--out", str(out), "--resolution", "192x54",
               "--fps", "2")
    assert proc.returncode == 0, proc.stderr
    info = mp4_info(out)
    assert info["codec"] == "avc1" and info["size"] == (2 * 94 + 2, 54)
    assert "car1_small_wagon synth. A_head_first | car3_sports synth. A_head_first" in proc.stdout
    missing = run("python -m", "render", "group:C_feet_first", "--model", str(model), "--out", str(out))
    assert missing.returncode == 1 and "no group 'C_feet_first' on the map" in missing.stderr


def test_render_two_captured_motions_side_by_side(tmp_path):
    out = tmp_path / "two.mp4"
    proc = run("blender_batch.py", "render", str(CLIP), str(OTHER), "--out", str(out), "--resolution",
               "96x54", "--fps", "2", "--body", "volumes")
    assert proc.returncode == 0, proc.stderr
    from ingress_addon.core.io.capture import load_capture

    span = max((c.clip.frames - 1) / c.clip.fps for c in map(load_capture, (CLIP, OTHER)))
    info = mp4_info(out)
    assert info["frames"] == int(round(span * 2)) + 1 and info["size"] == (2 * 46 + 2, 54)
