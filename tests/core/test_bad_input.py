"""The CLI under hostile input (issue 18): each bad input is refused with exit status 1 (2 for
usage errors) and ONE line on stderr in the one format, and every input and earlier output in the
workspace is byte-identical afterwards (no file replaced, removed or added, no folder left).

The workspace (a few sample clips with their sidecars, a model trained from them, an earlier
synthesised motion, a finished two-design sweep with its merged CSV) is made once per module and
copied for every case, so a case may damage its copy first (a chunk row, sweep.json, a sidecar).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from ingress_addon import cli

CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
STEMS = [p.stem for p in sorted(CLIPS.glob("*.bvh"))[::10]]
"""Eight clips: each car, both strategies."""
CLIP = STEMS[0]


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    if len(STEMS) < 6:
        pytest.skip("the sample clips are not there")
    ws = tmp_path_factory.mktemp("bad_input_ws")
    (ws / "clips").mkdir()
    for stem in STEMS:
        for ext in (".bvh", ".json"):
            shutil.copy(CLIPS / f"{stem}{ext}", ws / "clips" / f"{stem}{ext}")
    run = [
        ["train", str(ws / "clips"), "--out", str(ws / "model.json"), "--events", "sidecar",
         "--restarts", "1", "--quiet"],
        ["synthesize", str(ws / "model.json"), "--group", "A_head_first", "--out", str(ws / "earlier.bvh"),
         "--quiet"],
        ["sweep", "--out", str(ws / "sweep"), "--motions", str(ws / "clips"), "--grid", "d=0.9,1.0",
         "--strategy", "A_head_first", "--stature", "1.75", "--chunk-size", "1", "--quiet"],
    ]
    for argv in run:
        assert cli.main(argv) == 0, argv
    assert (ws / "sweep" / "sweep.csv").is_file() and (ws / "earlier.json").is_file()
    (ws / "rep").mkdir()  # an earlier report folder that a user put an input into
    assert cli.main(["report", str(ws / "clips" / f"{CLIP}.bvh"), "--out", str(ws / "rep"), "--quiet"]) == 0
    shutil.copy(CLIPS / f"{CLIP}.bvh", ws / "rep" / "mine.bvh")
    return ws


@pytest.fixture
def ws(base: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "ws"
    shutil.copytree(base, copy)
    return copy


def snapshot(root: Path) -> dict[str, str]:
    """Every file and folder under root with the hash of its bytes."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for d in dirs:
            out[os.path.relpath(os.path.join(folder, d), root) + "/"] = "dir"
        for f in files:
            path = os.path.join(folder, f)
            with open(path, "rb") as fh:
                out[os.path.relpath(path, root)] = hashlib.sha256(fh.read()).hexdigest()
    return out


# --------------------------------------------------------------------------------------------
# damaging a case's copy of the workspace
# --------------------------------------------------------------------------------------------

def _chunk(ws: Path, k: int) -> Path:
    return ws / "sweep" / "chunks" / f"chunk_{k:05d}.csv"


def _set_cell(k: int, column: str, value: str) -> Callable[[Path], None]:
    def damage(ws: Path) -> None:
        from ingress_addon.core.review.sweep import COLUMNS

        stamp, line = _chunk(ws, k).read_text().splitlines()
        row = line.split(",")
        row[COLUMNS.index(column)] = value
        _chunk(ws, k).write_text(stamp + "\n" + ",".join(row) + "\n")
    return damage


def _copy_chunk(src: int, dst: int) -> Callable[[Path], None]:
    def damage(ws: Path) -> None:
        shutil.copy(_chunk(ws, src), _chunk(ws, dst))
    return damage


def _other_plan(ws: Path) -> None:
    """A chunk run in another folder: the same designs, other motions (another predictor)."""
    text = _chunk(ws, 1).read_text()
    _chunk(ws, 1).write_text("# plan 0123456789abcdef\n" + text.split("\n", 1)[1])


def _spec_version(ws: Path) -> None:
    path = ws / "sweep" / "sweep.json"
    data = json.loads(path.read_text())
    data["version"] = 99
    path.write_text(json.dumps(data))


def _corrupt_predictor(ws: Path) -> None:
    (ws / "sweep" / "predictor.npz").write_bytes(b"PK\x03\x04 not a zip at all")
    for k in range(2):
        _chunk(ws, k).unlink()  # so that the run has to load the predictor


def _sidecar_layout(value) -> Callable[[Path], None]:
    def damage(ws: Path) -> None:
        path = ws / "clips" / f"{CLIP}.json"
        data = json.loads(path.read_text())
        data["layout"] = value
        path.write_text(json.dumps(data))
    return damage


def _nan_latent(ws: Path) -> None:
    text = (ws / "model.json").read_text()
    data = json.loads(text)
    data["gplvm"]["latent"][0][0] = float("nan")
    (ws / "nan_model.json").write_text(json.dumps(data))


def _write(name: str, text: str) -> Callable[[Path], None]:
    def damage(ws: Path) -> None:
        (ws / name).write_text(text)
    return damage


def _in_folder(name: str, text: str) -> Callable[[Path], None]:
    def damage(ws: Path) -> None:
        (ws / "s2").mkdir()
        (ws / "s2" / name).write_text(text)
    return damage


def _foreign_json(ws: Path) -> None:
    (ws / "layouts.json").write_text('{"d": 0.9}\n')  # a user's file, no layouts.bvh beside it


# --------------------------------------------------------------------------------------------
# the cases: (id, damage or None, argv with {ws} and {clip}, exit status, stderr line regex)
# --------------------------------------------------------------------------------------------

E = "ingress_addon {}: error: "
SW = ["sweep", "--out", "{ws}/new", "--motions", "{ws}/clips", "--strategy", "A_head_first", "--quiet"]
SYN = ["synthesize", "{ws}/model.json", "--group", "A_head_first", "--quiet"]
CASES: list[tuple[str, Callable[[Path], None] | None, list[str], int, str]] = [
    # 1. synthesize replacing the model with its sidecar, or a foreign X.json
    ("synth-sidecar-is-model", None, SYN + ["--out", "{ws}/model.bvh"], 1,
     E.format("synthesize") + r"--out \S+model\.bvh: its sidecar \S+model\.json: would replace the input"),
    ("synth-foreign-json", _foreign_json, SYN + ["--out", "{ws}/layouts.bvh"], 1,
     E.format("synthesize") + r"--out \S+layouts\.bvh: its sidecar \S+layouts\.json would replace an "
                              "existing file that is no motion's sidecar"),
    # 2. train overwriting its inputs
    ("train-out-is-clip", None, ["train", "{ws}/clips", "--out", "{ws}/clips/{clip}.bvh", "--quiet"], 1,
     E.format("train") + r"--out \S+\.bvh: would replace the input \S+\.bvh"),
    ("train-out-is-sidecar", None, ["train", "{ws}/clips", "--out", "{ws}/clips/{clip}.json", "--quiet"], 1,
     E.format("train") + r"--out \S+\.json: would replace the sidecar of the input \S+\.bvh"),
    ("train-png-is-clip", None, ["train", "{ws}/clips", "--out", "{ws}/m2.json", "--png",
                                 "{ws}/clips/{clip}.bvh", "--quiet"], 1,
     E.format("train") + r"--png \S+\.bvh: would replace the input"),
    ("train-seed-negative", None, ["train", "{ws}/clips", "--out", "{ws}/m2.json", "--seed", "-1"], 1,
     E.format("train") + r"--seed -1: expected a seed of 0 \.\. 4294967295"),
    ("train-out-unwritable", None, ["train", "{ws}/clips", "--out", "/proc/model.json", "--quiet"], 1,
     E.format("train") + r"/proc/model\.json: cannot write it \("),
    # 3. merge validates what it merges
    ("merge-duplicated-row", _copy_chunk(0, 1), ["sweep", "--merge", "{ws}/sweep", "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00001\.csv row 1: design '0' where the plan has design 1"),
    ("merge-changed-id", _set_cell(1, "design", "0"), ["sweep", "--merge", "{ws}/sweep", "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00001\.csv row 1: design '0' where the plan has design 1"),
    ("merge-not-a-number", _set_cell(0, "min_clearance_m", "abc"), ["sweep", "--merge", "{ws}/sweep",
                                                                    "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00000\.csv row 1: min_clearance_m 'abc': not a number"),
    ("merge-stature-changed", _set_cell(0, "stature", "9.990000"), ["sweep", "--merge", "{ws}/sweep",
                                                                    "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00000\.csv row 1: stature is '9\.990000', the plan's design 0 has "
                         r"1\.750000"),
    ("merge-nan", _set_cell(1, "head_clearance_m", "nan"), ["sweep", "--merge", "{ws}/sweep", "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00001\.csv row 1: head_clearance_m 'nan': nan where a number belongs"),
    ("merge-layout-changed", _set_cell(1, "d", "0.950000"), ["sweep", "--merge", "{ws}/sweep", "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00001\.csv row 1: d is '0\.950000', the plan's design 1 has 1\.000000"),
    ("merge-other-plan", _other_plan, ["sweep", "--merge", "{ws}/sweep", "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00001\.csv: not run under this folder's plan \(its first line is "
                         r"'# plan 0123456789abcdef', the plan's stamp is [0-9a-f]{16}\)"),
    ("merge-spec-version", _spec_version, ["sweep", "--merge", "{ws}/sweep", "--quiet"], 1,
     E.format("sweep") + r"\S+sweep\.json: sweep spec version 99, this add-on reads version 1"),
    ("merge-time-outside", _set_cell(0, "min_clearance_t", "1.500000"), ["sweep", "--merge", "{ws}/sweep",
                                                                         "--quiet"], 1,
     E.format("sweep") + r"\S+chunk_00000\.csv row 1: min_clearance_t '1\.500000': outside 0 \.\. 1"),
    # 4 and 9. impossible bodies, one stature range
    ("synth-stature-small", None, SYN + ["--out", "{ws}/s.bvh", "--stature", "0.5"], 1,
     E.format("synthesize") + r"--stature 0\.5: expected a standing height of 1\.4 \.\. 2\.1 m$"),
    ("synth-stature-big", None, SYN + ["--out", "{ws}/s.bvh", "--stature", "2.5"], 1,
     E.format("synthesize") + r"--stature 2\.5: expected a standing height of 1\.4 \.\. 2\.1 m$"),
    ("report-stature-small", None, ["report", "group:A_head_first", "--model", "{ws}/model.json",
                                    "--stature", "0.5", "--out", "{ws}/r2", "--quiet"], 1,
     E.format("report") + r"--stature 0\.5: expected a standing height of 1\.4 \.\. 2\.1 m$"),
    ("sweep-stature-big", None, SW + ["--grid", "d=0.9,1.0", "--stature", "2.5"], 1,
     E.format("sweep") + r"--stature 2\.5: expected a standing height of 1\.4 \.\. 2\.1 m$"),
    ("sweep-stature-cm", None, SW + ["--grid", "d=0.9,1.0", "--stature", "175"], 1,
     E.format("sweep") + r"--stature 175: expected a standing height of 1\.4 \.\. 2\.1 m$"),
    # 5. unknown layout names in a sidecar
    ("inspect-unknown-layout", _sidecar_layout({"name": "car9_bus"}), ["inspect", "{ws}/clips/{clip}.bvh"], 1,
     E.format("inspect") + r"\S+\.json: layout 'car9_bus' is not a preset"),
    ("check-unknown-layout", _sidecar_layout({"name": "car9_bus"}), ["check", "{ws}/clips/{clip}.bvh"], 1,
     E.format("check") + r"\S+\.json: layout 'car9_bus' is not a preset"),
    ("report-unknown-layout", _sidecar_layout({"name": "car9_bus", "d": 1.0}),
     ["report", "{ws}/clips/{clip}.bvh", "--out", "{ws}/r2", "--quiet"], 1,
     E.format("report") + r"\S+\.json: layout 'car9_bus' is not a preset .* lacks s, "),
    # 6. a refused plan leaves no folder
    ("sweep-negative-d", None, SW + ["--grid", "d=-0.5,0.9", "--plan-only"], 1,
     E.format("sweep") + r"--grid: grid parameter d=-0\.5: expected more than 0 \.\. 10 m$"),
    ("sweep-unknown-strategy", None, SW[:-3] + ["--grid", "d=0.9,1.0", "--strategy", "Z_none", "--quiet"], 1,
     E.format("sweep") + r"--strategy Z_none: no captured motion of this strategy"),
    ("sweep-seat-too-high", None, SW + ["--grid", "s=0.0,0.6"], 1,
     E.format("sweep") + r"--grid: grid corner s=0\.6: layout 'car1_small_wagon': the roof rail"),
    ("sweep-duplicate-value", None, SW + ["--grid", "d=0.9,0.9"], 1,
     E.format("sweep") + r"--grid: grid parameter 'd': a value is given twice"),
    ("sweep-grid-huge", None, SW + ["--grid", "d=0.8:1.0:1000000000000"], 1,
     E.format("sweep") + r"--grid d: 1000000000000 values, expected 1 \.\. 10000 "
                         r"values$"),
    ("sweep-chunk-size-zero", None, SW + ["--grid", "d=0.9,1.0", "--chunk-size", "0"], 1,
     E.format("sweep") + r"--chunk-size 0: expected a chunk size of 1 \.\. 100000 designs$"),
    # 8. messages that name the file or option
    ("sweep-corrupt-predictor", _corrupt_predictor, ["sweep", "--out", "{ws}/sweep", "--quiet"], 1,
     E.format("sweep") + r"\S+predictor\.npz: not a saved sweep predictor"),
    ("sweep-layouts-object", _write("lay.json", '{"d": 0.9}'),
     SW + ["--layouts", "{ws}/lay.json"], 1,
     E.format("sweep") + r"\S+lay\.json: expected a JSON list of layout records \(objects\), got an object$"),
    ("sweep-layouts-empty", _write("lay.json", "[]"), SW + ["--layouts", "{ws}/lay.json"], 1,
     E.format("sweep") + r"\S+lay\.json: the list of layouts is empty$"),
    ("sweep-margin-mm", None, SW + ["--grid", "d=0.9,1.0", "--margin", "20"], 1,
     E.format("sweep") + r"--margin 20: expected a clearance margin of 0 \.\. 0\.5 m "
                         r"\(metres: 0\.02 is 20 mm\)$"),
    ("report-margin-too-big", None, ["report", "{ws}/clips/{clip}.bvh", "--out", "{ws}/r2", "--margin", "800",
                                     "--quiet"], 1,
     E.format("report") + r"--margin 800: expected a clearance margin of 0 \.\. 500 mm$"),
    ("render-reversed-frames", None, ["render", "{ws}/clips/{clip}.bvh", "--out", "{ws}/c.mp4", "--frames",
                                      "5:0"], 1,
     E.format("render") + r"--frames '5:0': END 0 is before START 5"),
    ("render-out-is-input", None, ["render", "{ws}/clips/{clip}.bvh", "--out", "{ws}/clips/x.mp4",
                                   "--model", "{ws}/clips/x.mp4"], 1,
     E.format("render") + r"--out \S+x\.mp4: would replace the input"),
    ("synth-nan-latent", _nan_latent, ["synthesize", "{ws}/nan_model.json", "--point", "0,0", "--out",
                                       "{ws}/s.bvh"], 1,
     E.format("synthesize") + r"nan_model\.json: saved motion map: a latent point of \S+ is not a finite"),
    ("report-out-holds-input", None, ["report", "{ws}/rep/mine.bvh", "--out", "{ws}/rep", "--quiet"], 1,
     E.format("report") + r"--out \S+rep: holds the input \S+mine\.bvh, which the new output would remove"),
    # 10. the point that leaked a RuntimeWarning and a 300-digit name
    ("synth-huge-point", None, ["synthesize", "{ws}/model.json", "--point=-1e308,-1e308", "--out",
                                "{ws}/s.bvh"], 1,
     E.format("synthesize") + r"--point '-1e308,-1e308': expected two map coordinates of -1000 \.\. 1000"),
    ("report-huge-point", None, ["report", "point:1e308,0", "--model", "{ws}/model.json", "--out",
                                 "{ws}/r2"], 1,
     E.format("report") + r"point:1e308,0: a map point is point:X,Y with two map coordinates of -1000"),
    # 11. a sweep too big to start unasked, an empty grid list, a degenerate heat map
    ("sweep-needs-yes", None, SW + ["--grid", "d=0.8:1.0:100", "--grid", "s=-0.05:0.05:100",
                                    "--grid", "door_width=0.8:1.0:10"], 1,
     E.format("sweep") + r"--yes: 100000 designs would take about 4\.2 h with 1 job; give --yes"),
    ("sweep-heatmap-same", None, SW + ["--grid", "d=0.9,1.0", "--grid", "s=0,0.02", "--heatmap", "d,d"], 1,
     E.format("sweep") + r"--heatmap 'd,d': expected two different grid parameters$"),
    ("merge-heatmap-unknown", None, ["sweep", "--merge", "{ws}/sweep", "--heatmap", "d,s", "--quiet"], 1,
     E.format("sweep") + r"--heatmap 'd,s': the sweep's grid parameters are d$"),
    ("sweep-layouts-named-like-the-plan", _in_folder("sweep.json", '[{"d": 0.9}, {"d": 1.0}]'),
     ["sweep", "--out", "{ws}/s2", "--motions", "{ws}/clips", "--layouts", "{ws}/s2/sweep.json",
      "--quiet"], 1,
     E.format("sweep") + r"--out \S+s2: its sweep\.json: would replace the input \S+s2/sweep\.json"),
    ("sweep-foreign-plan-file", _in_folder("sweep.json", '{"mine": true}'),
     ["sweep", "--out", "{ws}/s2", "--motions", "{ws}/clips", "--grid", "d=0.9,1.0", "--quiet"], 1,
     E.format("sweep") + r"\S+s2/sweep\.json: is not a sweep plan this add-on can replace"),
    ("sweep-base-list", _write("base.json", "[1, 2]"),
     SW + ["--grid", "d=0.9,1.0", "--base", "{ws}/base.json"], 1,
     E.format("sweep") + r"\S+base\.json: expected a layout record \(a JSON object\), got a list$"),
]


def _argv(argv: list[str], ws: Path) -> list[str]:
    return [a.replace("{ws}", str(ws)).replace("{clip}", CLIP) for a in argv]


@pytest.mark.parametrize("damage,argv,status,line", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_changes_nothing(ws, damage, argv, status, line, capsys, recwarn):
    if damage is not None:
        damage(ws)
    before = snapshot(ws)
    capsys.readouterr()
    assert cli.main(_argv(argv, ws)) == status
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.match(line, lines[0]), lines[0]
    assert snapshot(ws) == before
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_there_are_enough_kinds():
    assert len(CASES) >= 35 and len({c[0] for c in CASES}) == len(CASES)


# --------------------------------------------------------------------------------------------
# the rules beyond single refusals: the line after a progress line, warnings, re-planning
# --------------------------------------------------------------------------------------------

class _Terminal:
    """A stderr that says it is a terminal, so the progress line is rewritten in place ("\\r")."""

    def __init__(self) -> None:
        self.text = ""

    def write(self, s: str) -> int:
        self.text += s
        return len(s)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return True


def test_an_error_after_an_open_progress_line_starts_a_line_of_its_own(ws, monkeypatch):
    _corrupt_predictor(ws)
    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    assert cli.main(["sweep", "--out", str(ws / "sweep")]) == 1
    assert term.text.startswith("\rsweep: 0/2 chunks")
    last = term.text.split("\n")[-2]
    assert last.startswith("ingress_addon sweep: error: ") and "predictor.npz" in last, term.text


def test_warnings_are_one_format_on_stderr_and_quiet_keeps_stdout_empty(ws, capsys):
    capsys.readouterr()
    out = ws / "far.bvh"
    argv = ["synthesize", str(ws / "model.json"), "--point", "30,30", "--out", str(out), "--quiet"]
    assert cli.main(argv) == 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and lines
    assert all(line.startswith("ingress_addon synthesize: warning: ") for line in lines), lines
    assert any("far from the data" in line for line in lines)
    assert cli.main(["report", "point:30,30", "--model", str(ws / "model.json"), "--out", str(ws / "r3"),
                     "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == str(ws / "r3" / "index.html")
    lines = captured.err.strip().splitlines()
    assert lines and all(line.startswith("ingress_addon report: warning: point:30,30: ") for line in lines)


def test_a_plan_without_results_is_replaced_by_the_corrected_one(ws, capsys):
    argv = ["sweep", "--out", str(ws / "p"), "--motions", str(ws / "clips"), "--strategy", "A_head_first",
            "--plan-only", "--quiet"]
    assert cli.main(argv + ["--grid", "d=0.9,1.0"]) == 0
    assert cli.main(argv + ["--grid", "d=0.85,0.95,1.05"]) == 0
    assert json.loads((ws / "p" / "sweep.json").read_text())["grid"] == {"d": [0.85, 0.95, 1.05]}
    capsys.readouterr()
    # a plan with results is kept: the finished sweep of the workspace
    before = snapshot(ws / "sweep")
    argv[2] = str(ws / "sweep")
    assert cli.main(argv + ["--grid", "d=0.8,0.9"]) == 1
    assert "holds another sweep with results" in capsys.readouterr().err
    assert snapshot(ws / "sweep") == before


def test_a_big_sweep_is_announced_and_planned_but_runs_only_with_yes(ws, capsys):
    argv = ["sweep", "--out", str(ws / "big"), "--motions", str(ws / "clips"), "--strategy", "A_head_first",
            "--grid", "d=0.8:1.0:100", "--grid", "s=-0.05:0.05:100", "--grid", "door_width=0.8:1.0:10"]
    capsys.readouterr()
    assert cli.main(argv + ["--plan-only"]) == 0
    out = capsys.readouterr().out
    assert f"sweep: 100000 designs in 1000 chunks of 100 in {ws / 'big'}, about 4.2 h with 1 job" in out
    assert cli.main(argv[:3] + ["--jobs", "2"]) == 1  # the plan in the folder, still not confirmed
    err = capsys.readouterr().err.strip()
    assert err.startswith("ingress_addon sweep: error: --yes: 100000 designs would take about 2.1 h "
                          "with 2 jobs")


def test_a_plan_that_fails_midway_takes_back_only_what_it_made(ws, monkeypatch, capsys):
    from ingress_addon.core.review import sweep as core_sweep

    def broken(self, *_a, **_k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(core_sweep.Predictor, "kernel", broken)
    argv = ["sweep", "--motions", str(ws / "clips"), "--strategy", "A_head_first", "--grid", "d=0.9,1.0",
            "--plan-only", "--quiet", "--out"]
    (ws / "mine").mkdir()
    (ws / "mine" / "notes.txt").write_text("a user's file")
    before = snapshot(ws)
    assert cli.main(argv + [str(ws / "new")]) == 1
    assert cli.main(argv + [str(ws / "mine")]) == 1
    assert "No space left on device" in capsys.readouterr().err
    assert snapshot(ws) == before  # no new folder, no chunks/ in the user's folder, their file kept
