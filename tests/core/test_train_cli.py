"""`python -m ingress_addon train`: on a few sample clips, and every kind of bad input."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from ingress_addon.cli import main
from ingress_addon.core.body.skeleton import EVENTS
from ingress_addon.core.map.motion_map import MotionMap

CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
PICK = [
    "car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
    "car3_sports_A_head_first_M95_t1", "car1_small_wagon_B_hips_first_F50_t0",
    "car4_sedan_B_hips_first_M05_t0", "car2_wagon_B_hips_first_M95_t1",
]


def _need_clips() -> None:
    missing = [p for p in PICK if not (CLIPS / f"{p}.bvh").is_file()]
    if missing:
        pytest.skip(f"sample clips not there: {', '.join(missing)}")


@pytest.fixture
def clips(tmp_path: Path) -> Path:
    """Six sample clips (3 head first, 3 hips first) with their sidecars, in a folder of their own."""
    _need_clips()
    folder = tmp_path / "clips"
    folder.mkdir()
    for stem in PICK:
        for ext in (".bvh", ".json"):
            shutil.copy(CLIPS / f"{stem}{ext}", folder / f"{stem}{ext}")
    return folder


def train(*args: str) -> int:
    return main(["train", *map(str, args)])


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_trains_model_and_png(clips, tmp_path, capsys):
    out, png = tmp_path / "model.json", tmp_path / "map.png"
    assert train(clips, "--out", out, "--png", png, "--size", 200) == 0
    text = capsys.readouterr().out
    assert "trained a map of 6 motions (A_head_first 3, B_hips_first 3)" in text
    assert "leave-one-out 1-NN strategy accuracy on the map: 100.0%" in text
    mmap = MotionMap.from_dict(json.loads(out.read_text()))
    assert mmap.n == 6 and sorted(mmap.ids) == sorted(f"{p}.bvh" for p in PICK)
    assert mmap.layouts[mmap.ids.index(f"{PICK[1]}.bvh")] == "car2_wagon"
    assert set(mmap.events[0]) == set(EVENTS) and os.path.isabs(mmap.sources[0])
    assert mmap.loo_strategy_accuracy() == 1.0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert w > 200 and h > 200  # the 200 px map plus axes, title and the legend beside it
    assert listing(tmp_path) == ["clips", "map.png", "model.json"]  # no temporary files left
    assert oct(out.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def test_deterministic(clips, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert train(clips, "--out", a, "--quiet", "--seed", 3) == 0
    assert train(clips, "--out", b, "--quiet", "--seed", 3) == 0
    assert a.read_text() == b.read_text()


def test_sidecar_events(clips, tmp_path):
    out = tmp_path / "m.json"
    assert train(clips, "--out", out, "--events", "sidecar", "--quiet") == 0
    mmap = MotionMap.from_dict(json.loads(out.read_text()))
    truth = json.loads((clips / f"{PICK[0]}.json").read_text())["events"]
    i = mmap.ids.index(f"{PICK[0]}.bvh")
    assert mmap.events[i] == {e: float(truth[e]) for e in EVENTS}


def _fails(capsys, *args) -> str:
    assert train(*args) != 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 or all(line.startswith("ingress_addon train: warning")
                                       for line in err.splitlines()[:-1])
    return err.splitlines()[-1]


def test_fewer_than_three_motions(clips, tmp_path, capsys):
    out = tmp_path / "model.json"
    err = _fails(capsys, clips / f"{PICK[0]}.bvh", clips / f"{PICK[3]}.bvh", "--out", out)
    assert "need at least 3 usable motions" in err and f"{PICK[0]}.bvh" in err and f"{PICK[3]}.bvh" in err
    assert not out.exists() and listing(tmp_path) == ["clips"]


def test_missing_events_leave_motion_out(clips, tmp_path, capsys):
    side = clips / f"{PICK[1]}.json"
    data = json.loads(side.read_text())
    data["events"]["foot2_land"] = None
    side.write_text(json.dumps(data))
    out = tmp_path / "model.json"
    assert train(clips, "--out", out, "--events", "sidecar", "--quiet") == 0
    err = capsys.readouterr().err
    assert f"{PICK[1]}.bvh (missing event(s) foot2_land)" in err
    assert f"{PICK[1]}.bvh" not in MotionMap.from_dict(json.loads(out.read_text())).ids
    # with only three files, losing one is an error naming the file left out
    out2 = tmp_path / "model2.json"
    err = _fails(capsys, *(clips / f"{p}.bvh" for p in PICK[:3]), "--out", out2, "--events", "sidecar")
    assert "need at least 3 usable motions" in err and f"left out: {PICK[1]}.bvh" in err
    assert not out2.exists()


def test_detected_events_missing_on_truncated_clip(clips, tmp_path, capsys):
    """A capture that stops before the person is in: detection misses events, the clip is left out."""
    src = clips / f"{PICK[2]}.bvh"
    lines = src.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    frames = len(lines) - start
    keep = frames // 4
    head = [f"Frames: {keep}" if line.startswith("Frames:") else line for line in lines[:start]]
    (clips / "short.bvh").write_text("\n".join(head + lines[start:start + keep]) + "\n")
    out = tmp_path / "model.json"
    assert train(clips, "--out", out, "--quiet") == 0
    err = capsys.readouterr().err
    assert "ingress_addon train: warning:" in err and "short.bvh (" in err
    assert "short.bvh" not in MotionMap.from_dict(json.loads(out.read_text())).ids


def test_nan_in_file_is_an_error_naming_it(clips, tmp_path, capsys):
    src = clips / f"{PICK[4]}.bvh"
    lines = src.read_text().splitlines()
    i = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 10
    values = lines[i].split()
    values[5] = "nan"
    lines[i] = " ".join(values)
    src.write_text("\n".join(lines) + "\n")
    out = tmp_path / "model.json"
    out.write_text("old model")
    err = _fails(capsys, clips, "--out", out)
    assert f"{PICK[4]}.bvh" in err and "nan" in err.lower()
    assert out.read_text() == "old model"  # untouched
    assert listing(tmp_path) == ["clips", "model.json"]


def test_not_bvh_is_an_error_naming_it(clips, tmp_path, capsys):
    (clips / "notes.bvh").write_text("hello\n")
    err = _fails(capsys, clips, "--out", tmp_path / "model.json")
    assert "notes.bvh" in err
    assert listing(tmp_path) == ["clips"]


def test_identical_motions_warn_and_train(clips, tmp_path, capsys):
    for ext in (".bvh", ".json"):
        shutil.copy(clips / f"{PICK[0]}{ext}", clips / f"copy{ext}")
    out = tmp_path / "model.json"
    assert train(clips, "--out", out, "--quiet") == 0
    err = capsys.readouterr().err
    assert "identical features" in err and "copy.bvh" in err and f"{PICK[0]}.bvh" in err
    assert MotionMap.from_dict(json.loads(out.read_text())).n == 7


def test_output_folder_missing(clips, tmp_path, capsys):
    err = _fails(capsys, clips, "--out", tmp_path / "nope" / "model.json")
    assert "nope" in err and "does not exist" in err


def test_empty_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    err = _fails(capsys, tmp_path / "empty", "--out", tmp_path / "m.json")
    assert "empty" in err and "no .bvh/.c3d files" in err


def test_missing_file(tmp_path, capsys):
    err = _fails(capsys, tmp_path / "ghost.bvh", "--out", tmp_path / "m.json")
    assert "ghost.bvh" in err


def test_png_failure_leaves_nothing(clips, tmp_path, capsys, monkeypatch):
    from ingress_addon.core.plot import map_raster

    def broken(*_a, **_k):
        raise OSError(28, "No space left on device", str(tmp_path / "map.png"))

    monkeypatch.setattr(map_raster, "encode_png", broken)
    out = tmp_path / "model.json"
    out.write_text("old")
    err = _fails(capsys, clips, "--out", out, "--png", tmp_path / "map.png")
    assert "map.png" in err and "No space left" in err
    assert out.read_text() == "old" and listing(tmp_path) == ["clips", "model.json"]


def test_module_entry_point(clips, tmp_path):
    """The real `python -m ingress_addon train` in a subprocess: exit status and one stderr line."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    bad = subprocess.run([sys.executable, "-m", "ingress_addon", "train", str(clips / f"{PICK[0]}.bvh"),
                          "--out", str(tmp_path / "m.json")], capture_output=True, text=True, env=env)
    assert bad.returncode == 1
    assert bad.stderr.strip().splitlines() == [bad.stderr.strip()]
    assert f"{PICK[0]}.bvh" in bad.stderr and not (tmp_path / "m.json").exists()


def test_png_decodes(clips, tmp_path):
    png = tmp_path / "map.png"
    assert train(clips, "--out", tmp_path / "m.json", "--png", png, "--size", 64, "--quiet") == 0
    data = png.read_bytes()
    idat = b""
    pos = 8
    while pos < len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        if data[pos + 4:pos + 8] == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 4 * w)
    assert np.all(raw[:, 4::4] == 255)  # opaque


def test_clips_one_level_down_are_found(clips, tmp_path, capsys):
    """`train sample_data` finds the clips in sample_data/clips: folders are searched recursively."""
    outer = tmp_path / "captures"
    (outer / "day1").mkdir(parents=True)
    (outer / "day2" / ".hidden").mkdir(parents=True)
    for k, stem in enumerate(PICK):
        day = outer / ("day1" if k % 2 else "day2")
        for ext in (".bvh", ".json"):
            shutil.copy(clips / f"{stem}{ext}", day / f"{stem}{ext}")
    shutil.copy(clips / f"{PICK[0]}.bvh", outer / "day2" / ".hidden" / "broken.bvh")  # hidden: ignored
    out = tmp_path / "m.json"
    assert train(outer, "--out", out, "--quiet", "--restarts", "1") == 0
    assert sorted(MotionMap.from_dict(json.loads(out.read_text())).ids) == sorted(f"{p}.bvh" for p in PICK)


def test_empty_folder_is_named_as_typed(tmp_path, capsys, monkeypatch):
    (tmp_path / "takes" / "none_here").mkdir(parents=True)
    (tmp_path / "takes" / "none_here" / "notes.txt").write_text("no motion")
    monkeypatch.chdir(tmp_path)
    err = _fails(capsys, os.path.join("takes", "none_here"), "--out", "m.json")
    assert err.endswith(f"train: error: {os.path.join('takes', 'none_here')}: folder has no .bvh/.c3d files "
                        "(its sub-folders were searched too)")


def test_seed_chooses_the_restarts(clips, tmp_path):
    """With restarts the seed changes the perturbed starts (and so possibly the map); same seed, same map."""
    maps = {}
    for seed in (1, 2):
        out = tmp_path / f"s{seed}.json"
        assert train(clips, "--out", out, "--quiet", "--seed", seed, "--restarts", 3) == 0
        maps[seed] = MotionMap.from_dict(json.loads(out.read_text()))
    a, b = maps[1].info, maps[2].info
    assert a["restarts"] == b["restarts"] == 3 and (a["seed"], b["seed"]) == (1, 2)
    assert a["start_neg_log_posteriors"][0] == b["start_neg_log_posteriors"][0]  # the PCA start
    assert a["start_neg_log_posteriors"][1:] != b["start_neg_log_posteriors"][1:]
    for info in (a, b):
        assert info["neg_log_posterior"] == min(info["start_neg_log_posteriors"])
    err = _fails_plain(tmp_path, "--restarts", "0")
    assert "--restarts 0: expected at least 1" in err


def _fails_plain(tmp_path, *args) -> str:
    run = subprocess.run([sys.executable, "-m", "ingress_addon", "train", str(tmp_path), "--out",
                          str(tmp_path / "x.json"), *args], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[2])
    assert run.returncode != 0
    return run.stderr


def test_not_converged_is_a_warning_in_words(clips, tmp_path, capsys):
    out = tmp_path / "m.json"
    assert train(clips, "--out", out, "--max-iters", 3, "--restarts", 1) == 0
    captured = capsys.readouterr()
    assert ("ingress_addon train: warning: the fit did not converge: it stopped at the cap of 3 iterations, "
            "so the map may still move; allow more iterations") in captured.err
    assert "not converged (see the warning)" in captured.out
    mmap = MotionMap.from_dict(json.loads(out.read_text()))
    assert any("did not converge" in w for w in mmap.warnings)
