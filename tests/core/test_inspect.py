"""`python -m ingress_addon inspect` and the capture loader behind it (sidecars, folders, bad files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import bvh_fixtures as fx  # noqa: E402

from ingress_addon.cli import main  # noqa: E402
from ingress_addon.core.body.skeleton import EVENTS  # noqa: E402
from ingress_addon.core.io.capture import (  # noqa: E402
    CaptureError,
    list_motion_files,
    load_capture,
    read_sidecar,
)

REPO = Path(__file__).resolve().parents[2]
CLIPS = sorted((REPO / "sample_data" / "clips").glob("*.bvh"))


def test_inspect_text_and_json(cmu_clip_path, capsys):
    cmu = cmu_clip_path
    files = [str(cmu)] + [str(p) for p in CLIPS[:1]]
    assert main(["inspect", *files]) == 0
    out = capsys.readouterr().out
    assert "unit      cmu" in out and "up axis   Y (detected)" in out and "210 at 120 fps" in out
    assert "E1 first foot off ground" in out and "PROBLEM" in out  # the CMU run never lands in a car
    assert main(["inspect", "--json", *files]) == 0
    data = json.loads(capsys.readouterr().out)
    rec = data["files"][0]
    assert rec["fps"] == 120.0 and rec["frames"] == 210 and rec["unit"]["name"] == "cmu"
    assert rec["up"] == {"axis": "Y", "detected": True}
    assert 1.4 <= rec["standing_height"] <= 2.0
    assert rec["mapping"]["joints"]["pelvis"] == "Hips"
    assert set(rec["events"]["frames"]) == set(EVENTS)
    if CLIPS:
        sample = data["files"][1]
        assert sample["unit"]["name"] == "cm" and sample["layout"]["source"] == "sidecar"
        assert sample["events"]["problems"] == []


def test_inspect_options_and_errors(tmp_path, capsys):
    good = fx.write(tmp_path / "good.bvh", fx.person_bvh(unit=0.001, up="Z"))
    bad, _ = fx.write_bad(tmp_path, "nan")
    assert main(["inspect", str(good), str(bad), "--unit", "mm", "--up", "z", "--layout", "car3_sports"]) == 1
    captured = capsys.readouterr()
    assert "unit      mm (0.001 m per unit, given)" in captured.out
    assert "layout    car3_sports (given)" in captured.out
    assert captured.err.strip() == "ingress_addon inspect: error: nan.bvh: frame 6 has a NaN value (line 125)"
    empty = tmp_path / "empty_folder"
    empty.mkdir()
    assert main(["inspect", str(empty)]) == 1
    assert "empty_folder: folder has no .bvh/.c3d files" in capsys.readouterr().err
    assert main(["inspect", str(good), "--up", "X"]) == 2  # argparse refuses it


def test_inspect_as_a_subprocess(tmp_path):
    path = fx.write(tmp_path / "walk.bvh", fx.person_bvh())
    run = subprocess.run([sys.executable, "-m", "ingress_addon", "inspect", "--json", str(path)], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["files"][0]["unit"]["name"] == "cm"


def test_folders_and_sidecars(tmp_path):
    fx.write(tmp_path / "b.bvh", fx.person_bvh())
    fx.write(tmp_path / "a.bvh", fx.person_bvh())
    fx.write(tmp_path / "notes.txt", "x")
    assert [Path(p).name for p in list_motion_files(tmp_path)] == ["a.bvh", "b.bvh"]
    with pytest.raises(CaptureError, match="no motion files"):
        list_motion_files([])
    (tmp_path / "a.json").write_text(json.dumps({"layout": "car2_wagon", "strategy": "B_hips_first",
                                                 "subject": {"id": "S1"}, "events": {"foot1_off": 3}}))
    c = load_capture(tmp_path / "a.bvh")
    assert c.layout.name == "car2_wagon" and c.layout_source == "sidecar"
    assert c.strategy == "B_hips_first" and c.subject == "S1"
    assert c.motion.meta["layout"]["name"] == "car2_wagon"
    (tmp_path / "b.json").write_text("{not json")
    with pytest.raises(CaptureError, match=r"^b\.json: not valid JSON"):
        load_capture(tmp_path / "b.bvh")
    (tmp_path / "b.json").write_text(json.dumps({"events": {"foot9_off": 3}}))
    with pytest.raises(CaptureError, match="event ids"):
        read_sidecar(tmp_path / "b.bvh")
    (tmp_path / "b.json").write_text(json.dumps({"layout": {"d": -1}}))
    with pytest.raises(CaptureError, match=r"^b\.json: .*d must be greater than zero"):
        load_capture(tmp_path / "b.bvh")


@pytest.mark.parametrize("case", sorted(fx.BAD_FILES))
def test_every_bad_file_gives_one_clear_capture_error(tmp_path, case):
    path, phrase = fx.write_bad(tmp_path, case)
    with pytest.raises(CaptureError) as info:
        load_capture(path)
    assert str(info.value).startswith(f"{path.name}: ") and phrase in str(info.value)
