"""The `synthesize` command: from a model written by `train --out` to a BVH with its sidecar."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ingress_addon import cli
from ingress_addon.core.io.capture import load_capture

CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"


def test_train_then_synthesize_bvh(tmp_path, capsys):
    files = [str(f) for f in sorted(CLIPS.glob("*.bvh"))[::10]]
    model = tmp_path / "map.json"
    assert cli.main(["train", *files, "--out", str(model), "--events", "sidecar", "--quiet"]) == 0
    data = json.loads(model.read_text())
    assert len(data["exemplars"]["motions"]) == len(data["ids"])
    out = tmp_path / "s.bvh"
    args = ["synthesize", str(model), "--point", "0.1,-0.2", "--stature", "1.68", "--out", str(out)]
    assert cli.main(args) == 0
    side = json.loads((tmp_path / "s.json").read_text())
    cap = load_capture(out, detect=False)
    assert sorted(side["events"]) == sorted(cap.sidecar["events"])
    assert abs(cap.conversion.stature - 1.68) < 0.1 and np.all(np.isfinite(cap.motion.positions))
    group = data["labels"][0]
    assert cli.main(["synthesize", str(model), "--group", group, "--out", str(tmp_path / "g.bvh")]) == 0
    capsys.readouterr()
    assert cli.main(["synthesize", str(model), "--group", "nope", "--out", str(tmp_path / "n.bvh")]) == 1
    assert "no such group" in capsys.readouterr().err
    assert not (tmp_path / "n.bvh").exists()


def test_synthesize_refuses_bad_models(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("hello")
    out = tmp_path / "x.bvh"
    assert cli.main(["synthesize", str(bad), "--point", "0,0", "--out", str(out)]) == 1
    assert "bad.json: not a model file" in capsys.readouterr().err
    assert not out.exists()
    assert cli.main(["synthesize", str(bad), "--point", "0,0", "--out", str(tmp_path / "x.txt")]) == 1
    assert ".bvh, .blend, .fbx or .glb" in capsys.readouterr().err
