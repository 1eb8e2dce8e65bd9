"""The batch demo with the bpy module: one mock-up .blend per preset, readable back in Blender."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import bpy
import pytest
from _mp4 import mp4_info

from ingress_addon.blender import mockup_scene, props
from ingress_addon.core.car import layout as lay
from ingress_addon.core.car.mockup import build_parts

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.usefixtures("addon")


def _subset(tmp_path: Path, patterns: list[str]) -> Path:
    clips = tmp_path / "clips"
    clips.mkdir()
    for pattern in patterns:
        for bvh in sorted((REPO / "sample_data" / "clips").glob(pattern)):
            for path in (bvh, bvh.with_suffix(".json")):
                (clips / path.name).write_bytes(path.read_bytes())
    return clips


@pytest.mark.parametrize("entry", [["-m", "ingress_addon"], [str(REPO / "tools" / "blender_batch.py"), "--"]],
                         ids=["python -m", "blender_batch.py"])
def test_demo_writes_a_mockup_blend_per_preset(tmp_path, entry):
    clips = _subset(tmp_path, ["car[23]_*_M50_t0.bvh"])
    out = tmp_path / "demo"
    cmd = [sys.executable, *entry, "demo", "--no-build", "--out", str(out), "--preset", "car2_wagon",
           "--preset", "car3_sports", "--samples", str(clips), "--no-clips"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert sorted(report["mockups"]["files"]) == ["car2_wagon", "car3_sports"]
    assert report["mockups"]["layouts_mm"]["car2_wagon"]["d"] == 1061.0
    for name in ("car2_wagon", "car3_sports"):
        path = out / f"mockup_{name}.blend"
        assert path.is_file()
        bpy.ops.wm.open_mainfile(filepath=str(path))
        scene = bpy.context.scene
        assert props.layout_from_scene(scene) == lay.preset(name)
        assert mockup_scene.built_layout(scene) == lay.preset(name).to_dict()
        assert len(mockup_scene.mockup_objects(scene)) == len(build_parts(lay.preset(name)))
        assert scene.camera is not None
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left


def test_demo_is_the_whole_product(tmp_path):
    """Import, train, representatives per layout and strategy, a compressed .blend with review scenes,
    clips (and the side by side), reports and the index, on a subset of sample_data; quiet output."""
    clips = _subset(tmp_path, ["car[13]_*_M50_t0.bvh", "car[13]_*_F05_t1.bvh"])
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "ingress_addon", "demo", "--no-build", "--out", str(out),
           "--preset", "car1_small_wagon", "--preset", "car3_sports", "--samples", str(clips),
           "--clip-resolution", "96x54", "--clip-fps", "2"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    assert all(line.startswith("demo") for line in lines), [x for x in lines if not x.startswith("demo")]
    assert any(line.startswith("demo: import: 16/16") for line in lines)  # 8 checked, 8 imported
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    step = report["library_map"]
    assert step["motions"] == 8 and step["trained_on"] == 8 and step["flagged"] == {}
    assert sorted(step["group_centres"]) == ["A_head_first", "B_hips_first"]
    reps = report["representatives"]["motions"]
    assert sorted(reps) == [f"{lay} {lab}" for lay in ("car1_small_wagon", "car3_sports")
                            for lab in ("A_head_first", "B_hips_first")]
    assert (out / "motion_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name, path in report["clips"].items():
        assert mp4_info(path)["codec"] == "avc1", name
    assert "side_by_side" in report["clips"]
    for rec in report["reports"].values():
        index = Path(rec["index"])
        assert index.is_file() and (index.parent / "map.png").is_file()
        assert "<video" in index.read_text()
    assert (out / "index.html").is_file()
    blend = out / "ingress_demo.blend"
    assert blend.read_bytes()[:4] in (b"\x28\xb5\x2f\xfd", b"\x1f\x8b\x08\x00")  # zstd / gzip: compressed
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    from ingress_addon.blender import library, map_model, render

    assert len(library.library_actions()) == 8
    main = bpy.data.scenes["Ingress demo"]
    mmap = map_model.load_map(main)
    assert mmap is not None and mmap.n == 8 and not map_model.stale_reasons(main)
    review = bpy.data.scenes["Review car3_sports"]
    assert render.find_body(review, "car3_sports A_head_first") is not None
    assert review.camera is not None and len(mockup_scene.mockup_objects(review)) > 0
    # the representatives are synthesised at the group centres and play on the manikin
    assert report["representatives"]["synthesised"] is True
    manikin = bpy.data.collections["car3_sports A_head_first"]
    assert manikin.name in review.collection.children
    (arm,) = [o for o in manikin.objects if o.type == "ARMATURE"]
    assert arm.animation_data.action is not None and len(arm.children) > 0
    assert "car1_small_wagon A_head_first" not in review.collection.children


def test_demo_names_a_missing_sample_folder(tmp_path):
    missing = tmp_path / "nowhere"
    cmd = [sys.executable, "-m", "ingress_addon", "demo", "--no-build", "--out", str(tmp_path / "demo"),
           "--preset", "car1_small_wagon", "--samples", str(missing)]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and str(missing) in proc.stderr


def test_demo_reports_an_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    cmd = [sys.executable, "-m", "ingress_addon", "demo", "--no-build", "--out", str(blocker / "demo")]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    assert str(blocker / "demo") in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
