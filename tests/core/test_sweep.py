"""Design sweeps (review/sweep.py, plot/heatmap.py, the CLI): order, clearance, resume, merge, heat maps."""

import dataclasses
import itertools
import os
import subprocess
import sys

import numpy as np
import pytest

from ingress_addon.core.body.skeleton import JOINTS
from ingress_addon.core.body.volumes import clearances
from ingress_addon.core.car import layout as core_layout
from ingress_addon.core.car.clearance import SUPPORT_PARTS, measured_parts
from ingress_addon.core.review import sweep as core_sweep
from ingress_addon.core.synthesis import predict as core_predict

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def library():
    return core_predict.Library.from_captured(
        core_predict.load_captured(os.path.join(ROOT, "sample_data", "clips"))
    )


def _spec(**kw):
    base = dict(
        base=core_layout.preset("car1_small_wagon"),
        grid={"d": [0.85, 0.95, 1.05], "s": [-0.03, 0.05]},
        strategies=["A_head_first", "B_hips_first"],
        statures=[1.6, 1.8],
        chunk_size=5,
    )
    base.update(kw)
    return core_sweep.SweepSpec(**base)


def test_designs_follow_the_documented_order():
    spec = _spec()
    assert spec.count == 24 and spec.chunks == 5
    expected = list(
        itertools.product([0.85, 0.95, 1.05], [-0.03, 0.05], ["A_head_first", "B_hips_first"], [1.6, 1.8])
    )
    got = [
        (spec.design(i).layout.d, spec.design(i).layout.s, spec.design(i).strategy, spec.design(i).stature)
        for i in range(spec.count)
    ]
    assert got == expected
    assert list(spec.chunk_range(4)) == [20, 21, 22, 23]
    assert core_sweep.SweepSpec.from_dict(spec.to_dict()).to_dict() == spec.to_dict()


def test_parse_values_and_bad_specs():
    assert core_sweep.parse_values("0.8:1.0:3") == pytest.approx([0.8, 0.9, 1.0])
    assert core_sweep.parse_values("1,2.5") == [1.0, 2.5]
    with pytest.raises(core_sweep.SweepError, match="neither START:STOP:COUNT"):
        core_sweep.parse_values("0.8:x:3", "--grid d")
    with pytest.raises(core_sweep.SweepError, match="'roof_colour' is not a layout length"):
        _spec(grid={"roof_colour": [1.0]})
    with pytest.raises(core_sweep.SweepError, match="stature 175"):
        _spec(statures=[175.0])


def test_design_summary_uses_the_review_modules(library):
    from ingress_addon.core.car.clearance import min_clearance

    design = core_sweep.Design(0, core_layout.with_values(core_layout.preset("car3_sports"), d=0.75),
                               "A_head_first", 1.8)
    pred = core_sweep.predict_design(core_predict.Predictor(library), design)
    row = core_sweep.summarise(pred)
    dist, body, part, frame = min_clearance(pred.positions, 1.8, pred.layout)
    got = (row["min_clearance_m"], row["min_clearance_body"], row["min_clearance_part"])
    assert got == (dist, body, part)
    assert row["min_clearance_t"] == pytest.approx(frame / (pred.frames - 1))
    # the head alone, to the roof parts: never closer than the whole body to every obstacle
    ref = clearances(pred.positions, 1.8, pred.layout, parts=("roof_rail", "roof"), volumes=("head",))
    assert row["head_clearance_m"] == pytest.approx(min(c.min() for c in ref.values()), abs=1e-4)
    assert row["head_clearance_m"] >= row["min_clearance_m"]
    assert pred.fps == core_sweep.SWEEP_FPS
    # ingress time: a blend of the captured motions' times (weights sum to 1, some negative) lies
    # within [min, max] widened by the negative weights' share of the range, plus one frame
    times = dict(zip(library.ids, library.ingress))
    t = np.array([times[k] for k in pred.weights])
    neg = -sum(w for w in pred.weights.values() if w < 0)
    slack = neg * np.ptp(t) + 1.0 / pred.fps
    assert t.min() - slack <= row["ingress_s"] <= t.max() + slack
    # peak neck flexion on a hand-made pose: at one frame the head is bent 15 deg further forward of
    # the chest -> neck line than any frame of the motion, so the row's peak is exactly that bend
    pos = pred.positions.copy()
    j = {n: JOINTS.index(n) for n in ("chest", "neck", "head", "hip_l", "hip_r")}
    k = pred.frames // 2
    upper = pos[k, j["neck"]] - pos[k, j["chest"]]
    upper /= np.linalg.norm(upper)
    left = pos[k, j["hip_l"]] - pos[k, j["hip_r"]]
    fwd = np.cross(left, [0.0, 0.0, 1.0])
    fwd -= upper * (fwd @ upper)
    fwd /= np.linalg.norm(fwd)
    length = np.linalg.norm(pos[k, j["head"]] - pos[k, j["neck"]])
    bend_deg = min(row["peak_neck_flexion_deg"] + 15.0, 170.0)
    bend = np.radians(bend_deg)
    pos[k, j["head"]] = pos[k, j["neck"]] + length * (np.cos(bend) * upper + np.sin(bend) * fwd)
    bent = dataclasses.replace(pred, motion=dataclasses.replace(pred.motion, positions=pos))
    assert core_sweep.summarise(bent)["peak_neck_flexion_deg"] == pytest.approx(bend_deg, abs=1e-6)


def test_the_rows_closest_approach_on_few_frames_equals_every_frame(library):
    """The row's clearance (core.car.clearance.min_clearance, exact on the frames its bound cannot rule
    out) against the exact table over every frame, on synthesised designs near and far from obstacles."""
    from ingress_addon.core.car.clearance import clearance_table, min_clearance

    predictor = core_predict.Predictor(library)
    cases = [(0.70, 0.05, "A_head_first", 1.86), (1.10, -0.05, "B_hips_first", 1.52),
             (0.90, 0.0, "B_hips_first", 1.75)]
    for k, (d, s, strategy, stature) in enumerate(cases):
        lay = core_layout.with_values(core_layout.preset("car1_small_wagon"), d=d, s=s)
        p = core_sweep.predict_design(predictor, core_sweep.Design(k, lay, strategy, stature)).positions
        obstacles = [k for k in measured_parts(lay) if k not in SUPPORT_PARTS]
        assert min_clearance(p, stature, lay) == clearance_table(p, stature, lay, parts=obstacles).worst()


def test_run_resume_merge_and_heat_map(tmp_path, library):
    spec = _spec()
    out = str(tmp_path / "sw")
    core_sweep.plan(spec, library, out)
    assert core_sweep.run_local(out, jobs=1) == 24
    csv_a = open(core_sweep.chunk_path(out, 0), "rb").read()
    first = os.path.getmtime(core_sweep.chunk_path(out, 0))
    os.unlink(core_sweep.chunk_path(out, 3))  # as if interrupted before chunk 3 was finished
    with pytest.raises(core_sweep.SweepError, match="1 of 5 chunks not done yet \\(3\\)"):
        core_sweep.merge(out)
    calls = []
    assert core_sweep.run_local(out, jobs=1, progress=lambda *a: calls.append(a)) == 5  # only chunk 3 again
    assert calls[0] == (4, 5, 19, 24) and calls[-1] == (5, 5, 24, 24)
    assert (
        os.path.getmtime(core_sweep.chunk_path(out, 0)) == first
        and open(core_sweep.chunk_path(out, 0), "rb").read() == csv_a
    )
    csv_path, pngs = core_sweep.merge(out, ["head_clearance_m"], [("d", "s")])
    lines = open(csv_path).read().splitlines()
    assert lines[0].split(",") == list(core_sweep.COLUMNS) and len(lines) == 25
    png = open(pngs[0], "rb").read()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # a different spec in the same folder is refused
    with pytest.raises(core_sweep.SweepError, match="holds another sweep"):
        core_sweep.plan(_spec(statures=[1.7]), library, out)


def test_heat_map_field_is_the_worst_case_and_draws_the_margin_line():
    from ingress_addon.core.plot.heatmap import HeatGrid

    g = HeatGrid("head_clearance_m", "d", "s", [0.8, 0.9, 1.0], [0.0, 0.1])
    for d, s, v in (
        (0.8, 0.0, 0.05),
        (0.8, 0.0, -0.02),
        (0.9, 0.0, 0.03),
        (1.0, 0.0, 0.06),
        (0.8, 0.1, -0.05),
        (0.9, 0.1, 0.0),
        (1.0, 0.1, 0.04),
    ):
        g.add(d, s, v)
    assert g.field[0, 0] == -0.02 and g.field[1, 0] == -0.05
    img = g.render(margin=0.02)
    black = np.all(img[..., :3] == 0.0, axis=-1)
    no_line = g.render(margin=None)
    assert black.sum() > np.all(no_line[..., :3] == 0.0, axis=-1).sum()


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "ingress_addon", "sweep", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_cli_errors_are_one_line(tmp_path):
    res = _cli("--out", str(tmp_path / "x"), "--grid", "d0.8")
    assert res.returncode == 1 and "--grid 'd0.8': expected PARAM=VALUES" in res.stderr
    res = _cli("--merge", str(tmp_path / "nothing"))
    assert res.returncode == 1 and "no sweep.json" in res.stderr
    res = _cli("--out", str(tmp_path / "y"), "--grid", "d=0.9,1.0", "--strategy", "Z_unknown")
    assert res.returncode == 1 and "--strategy Z_unknown: no captured motion of this strategy" in res.stderr


def test_review_writes_the_design_motion_and_its_report(tmp_path, library):
    import json

    from ingress_addon.core.io.capture import load_capture

    spec = _spec()
    out = str(tmp_path / "sw")
    core_sweep.plan(spec, library, out)
    res = _cli("--out", out, "--review", "7", "--quiet")
    assert res.returncode == 0, res.stderr
    paths = core_sweep.review_paths(out, 7)
    summary = json.load(open(os.path.join(paths["report"], "summary.json")))
    assert summary["motions"][0]["motion"] == "design_00007"
    assert "clip.mp4" in open(os.path.join(paths["report"], "index.html")).read()
    cap = load_capture(paths["bvh"])  # the BVH reads back in the design's own layout
    design = spec.design(7)
    assert cap.layout == design.layout and cap.strategy == design.strategy
    # the report's minimum clearance is the one of the motion the design predicts at the review rate
    pred = core_sweep.predict_design(core_sweep.load_predictor(core_sweep.predictor_path(out)), design,
                                     core_sweep.REVIEW_FPS)
    from ingress_addon.core.car.clearance import min_clearance

    got = summary["motions"][0]["min_clearance"]["mm"]
    want = min_clearance(pred.positions, design.stature, design.layout)[0] * 1000
    assert got == pytest.approx(want, abs=0.01)
    res = _cli("--out", out, "--review", "24")
    assert res.returncode == 1 and "designs 0..23" in res.stderr
