"""Layout-space prediction: weights, blending, constraint step, range reporting, errors."""

import io
import os

import numpy as np
import pytest

from ingress_addon.core.body.skeleton import JOINTS
from ingress_addon.core.car import layout as core_layout
from ingress_addon.core.synthesis import constraints
from ingress_addon.core.synthesis import predict as core_predict

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PELVIS = JOINTS.index("pelvis")


@pytest.fixture(scope="module")
def captured():
    return core_predict.load_captured(os.path.join(ROOT, "sample_data", "clips"))


@pytest.fixture(scope="module")
def predictor(captured):
    return core_predict.Predictor(core_predict.Library.from_captured(captured))


def test_cardinal_weights_reproduce_examples_and_sum_to_one():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(6, 2))
    w = core_predict.cardinal_weights(x, x)
    assert np.allclose(w, np.eye(6), atol=1e-6)
    t = rng.normal(size=(20, 2))
    wt = core_predict.cardinal_weights(x, t)
    assert np.allclose(wt.sum(axis=1), 1.0)
    # a linear function of the adverbs is reproduced exactly anywhere
    f = 0.3 + x @ np.array([1.5, -2.0])
    assert np.allclose(wt @ f, 0.3 + t @ np.array([1.5, -2.0]), atol=1e-8)


def test_gp_weights_sum_to_one_and_stay_bounded_across_colinear_points():
    # three nearly colinear layouts (as the paper's cars 3, 1, 2 in d x s): least squares blows up
    x = np.array([[-1.0, -0.9], [0.0, 0.05], [1.0, 1.1]])
    target = np.array([[0.0, -0.8]])  # off the line
    k = core_predict.LayoutKernel(linear=0.1, rbf=0.0, lengthscale=1.0)
    w = core_predict.gp_weights(x, target, k, noise=0.01)
    assert np.isclose(w.sum(), 1.0)
    assert np.max(np.abs(core_predict.cardinal_weights(x, target))) > 3.0
    assert np.max(np.abs(w)) < 1.5


def test_prediction_at_a_captured_car_is_as_close_as_another_trial(captured, predictor):
    car = next(c.layout for c in captured if c.layout.name == "car1_small_wagon")  # as captured
    pred = predictor.predict(car, strategy="A_head_first", subject="M50")
    trials = [
        core_predict.on_normalised_time(c.positions)
        for c in captured
        if c.layout.name == car.name and c.subject == "M50" and c.label == "A_head_first"
    ]
    between = core_predict.joint_error(trials[0], trials[1])
    got = core_predict.on_normalised_time(pred.positions)
    assert np.mean([core_predict.joint_error(got, t) for t in trials]) < between
    assert np.isclose(sum(pred.weights.values()), 1.0)
    assert all(v == 0.0 for v in pred.outside.values()) and not pred.extrapolating
    assert set(pred.event_t) and 0.0 < pred.event_t["foot1_off"] < pred.event_t["foot2_land"] < 1.0


def test_outside_the_range_is_reported_with_a_larger_uncertainty(predictor):
    inside = predictor.predict(
        core_layout.with_values(core_layout.preset("car1_small_wagon"), d=0.95), strategy="A_head_first"
    )
    far = predictor.predict(
        core_layout.with_values(core_layout.preset("car1_small_wagon"), d=1.30), strategy="A_head_first"
    )
    assert inside.outside["d"] == 0.0
    assert far.outside["d"] == pytest.approx(1.30 - 1.061)
    assert far.extrapolating and "d 239 mm above" in " ".join(far.warnings)
    assert far.uncertainty_m > inside.uncertainty_m > 0.0
    # a parameter nobody varied is outside too, by its difference
    wide = predictor.predict(
        core_layout.with_values(core_layout.preset("car1_small_wagon"), door_width=1.05),
        strategy="A_head_first",
    )
    assert wide.outside["door_width"] == pytest.approx(0.10)


def test_constraint_step_puts_the_pelvis_on_a_new_seat(captured, predictor):
    car = next(c.layout for c in captured if c.layout.name == "car1_small_wagon")
    base = predictor.predict(car, strategy="B_hips_first", subject="F50", layout_weighting="nearest")
    raised = predictor.predict(
        core_layout.with_values(car, seat_base_height=0.57),
        strategy="B_hips_first",
        subject="F50",
        layout_weighting="nearest",
    )
    # seat_base_height never varied: the same motions, synthesis' retargeting lifts the seated pelvis;
    # the collision pass may lift either pelvis off the cushion or backrest by up to its margin
    lift = raised.positions[-1, PELVIS, 2] - base.positions[-1, PELVIS, 2]
    assert lift == pytest.approx(0.05, abs=1e-3 + constraints.MARGIN)
    # standing outside: (nearly) unchanged; the pelvis height is mapped affinely from seated to standing
    assert abs(raised.positions[0, PELVIS, 2] - base.positions[0, PELVIS, 2]) < 0.1 * 0.05
    toes = [JOINTS.index("toe_l"), JOINTS.index("toe_r")]
    assert np.allclose(raised.positions[0, toes], base.positions[0, toes], atol=1e-6)  # still on the ground


def test_prediction_is_synthesis_with_the_layout_weights(captured, predictor):
    """One adaptation: the prediction equals issue 10's synthesize_weighted with its weights."""
    from ingress_addon.core.synthesis.synthesizer import synthesize_weighted

    car = next(c.layout for c in captured if c.layout.name == "car2_wagon")
    pred = predictor.predict(car, strategy="A_head_first", subject="M05", layout_weighting="nearest")
    lib = predictor.lib
    rows = [i for i in range(lib.n) if lib.labels[i] == "A_head_first" and lib.subjects[i] == "M05"]
    cell = [i for i in rows if lib.layout_records[i] == car]
    assert sorted(lib.ids.index(k) for k in pred.weights) == cell
    # "nearest" by its definition, not by the prediction's own numbers: the captured cell at this
    # layout, its trials alike
    w = [1.0 / len(cell) if i in cell else 0.0 for i in rows]
    ref = synthesize_weighted([predictor.exemplar(i) for i in rows], w, pred.target, car, fps=pred.fps)
    assert np.allclose(ref.motion.positions, pred.positions, atol=1e-9)
    assert ref.event_frames == pred.event_frames


@pytest.mark.parametrize("change", [dict(d=0.70, floor_height=0.30), dict(s=0.06, seat_fore_aft=-0.05),
                                    dict(seat_base_height=0.47, seat_inboard=0.45, d=0.9),
                                    dict(door_side="right", s=0.06, seat_fore_aft=-0.05)])
def test_reused_synthesiser_for_a_new_layout_equals_a_fresh_one(captured, predictor, change):
    car = next(c.layout for c in captured if c.layout.name == "car3_sports")
    if change.get("door_side") == "right":  # a right-door synthesiser moved to another right-door car
        car = core_layout.with_values(car, door_side="right")
    predictor.predict(car, strategy="B_hips_first", stature=1.8, fps=20)  # prepares the synthesiser
    other = core_layout.with_values(car, **change)  # moved there by relayout, not prepared again
    reused = predictor.predict(other, strategy="B_hips_first", stature=1.8, fps=20)
    fresh = core_predict.Predictor(predictor.lib, predictor._kernels).predict(
        other, strategy="B_hips_first", stature=1.8, fps=20
    )
    assert np.allclose(reused.positions, fresh.positions, atol=1e-9)
    assert reused.event_frames == fresh.event_frames


def test_constraint_step_keeps_the_head_clear_of_a_lower_roof_rail(captured, predictor):
    from ingress_addon.core.car.clearance import clearance_table

    low = core_layout.with_values(core_layout.preset("car3_sports"), d=0.60)
    tall = [c for c in captured if c.label == "A_head_first" and c.subject == "M95"]
    raw = min(clearance_table(c.positions, c.stature, low, parts=("roof_rail",)).distance.min() for c in tall)
    assert raw < -0.02  # any captured motion of this person would hit the lower rail
    held = predictor.predict(low, strategy="A_head_first", subject="M95")
    assert held.extrapolating
    head = held.positions[:, [JOINTS.index("head"), JOINTS.index("head_top")]]
    got = clearance_table(head, held.stature, low, joints=("head", "head_top"), parts=("roof_rail",))
    assert np.nanmin(got.distance) > -0.005  # synthesis' collision pass (5 mm bound after the lengths)


def test_links_are_the_target_manikins(predictor):
    from ingress_addon.core.body.manikin import Manikin, link_lengths_of

    body = Manikin.from_stature(1.70)
    pred = predictor.predict(core_layout.preset("car2_wagon"), strategy="A_head_first", target=body)
    from ingress_addon.core.body.skeleton import Motion

    lengths = Motion(pred.positions, pred.fps).link_lengths()
    assert np.allclose(lengths, lengths[0], atol=1e-6)
    assert np.allclose(link_lengths_of(pred.positions), body.link_lengths, atol=1e-6)
    assert pred.stature == pytest.approx(1.70)


def test_map_weights_choose_the_motions(predictor):
    ids = predictor.lib.ids
    only = {i: 1.0 for i in ids if "M95" in i and "B_hips" in i}
    assert len(only) >= 2  # else the subset check below could pass on an empty or a single choice
    pred = predictor.predict(core_layout.preset("car4_sedan"), map_weights=only, layout_weighting="none")
    assert pred.weights and set(pred.weights) <= set(only)
    assert sum(pred.weights.values()) == pytest.approx(1.0)
    # and the choice matters: the motions of another strategy give another motion
    other = {i: 1.0 for i in ids if "M95" in i and "A_head" in i}
    alt = predictor.predict(core_layout.preset("car4_sedan"), map_weights=other, layout_weighting="none")
    assert set(alt.weights) <= set(other) and not set(alt.weights) & set(pred.weights)


def test_bad_input_is_refused_with_a_message(captured, predictor):
    with pytest.raises(core_predict.PredictionError, match="no captured motion.*'C_feet_first'"):
        predictor.predict(core_layout.preset("car1_small_wagon"), strategy="C_feet_first")
    with pytest.raises(core_predict.PredictionError, match="stature"):
        predictor.predict(core_layout.preset("car1_small_wagon"), stature=17.5)
    bad = captured[0]
    broken = core_predict.Captured(
        bad.motion_id,
        bad.label,
        bad.subject,
        np.where(np.arange(bad.positions.shape[0])[:, None, None] == 5, np.nan, bad.positions),
        bad.fps,
        bad.events,
        bad.layout,
        bad.stature,
    )
    with pytest.raises(core_predict.PredictionError, match=f"{bad.motion_id}: joint positions contain NaN"):
        core_predict.Library.from_captured([broken])
    short = core_predict.Captured(
        bad.motion_id,
        bad.label,
        bad.subject,
        bad.positions,
        bad.fps,
        {k: v for k, v in bad.events.items() if k != "foot2_land"},
        bad.layout,
        bad.stature,
    )
    with pytest.raises(core_predict.PredictionError, match="missing event.*foot2_land"):
        core_predict.Library.from_captured([short])
    with pytest.raises(core_predict.PredictionError, match="no captured motions"):
        core_predict.Library.from_captured([])


def test_library_round_trip(predictor):
    buf = io.BytesIO()
    predictor.lib.save(buf)
    buf.seek(0)
    back = core_predict.Library.load(buf)
    assert back.ids == predictor.lib.ids and back.layout_records == predictor.lib.layout_records
    a = core_predict.Predictor(back).predict(
        core_layout.preset("car2_wagon"), strategy="A_head_first", subject="F05"
    )
    b = predictor.predict(core_layout.preset("car2_wagon"), strategy="A_head_first", subject="F05")
    assert np.allclose(a.positions, b.positions, atol=2e-4)  # float32 storage


def test_presets_agree_with_the_captured_layouts():
    """Every layout field a sample sidecar gives equals the preset of that car (a field the sidecar
    lacks, as the roof before the regenerated sample data, takes the Layout default and is reported
    as outside the captured range when a preset differs; benchmarks use the sidecars' own layouts)."""
    import json

    folder = os.path.join(ROOT, "sample_data", "clips")
    sidecars = sorted(p for p in os.listdir(folder) if p.endswith(".json"))
    assert sidecars
    for path in sidecars:
        with open(os.path.join(folder, path), encoding="utf-8") as fh:
            side = json.load(fh)["layout"]
        preset = core_layout.preset(side["name"]).to_dict()
        for key, value in side.items():
            assert preset[key] == (pytest.approx(value) if isinstance(value, float) else value), (
                f"{path}: {key} {value} differs from preset {side['name']}: {preset[key]}")


def test_right_door_prediction_and_sweep_row_mirror_the_left(predictor):
    """Prediction for a right-door car is the mirror image of the same request with the door on the
    left (within 1 mm on every joint and frame), and the sweep's row gives the same clearances."""
    from dataclasses import replace

    from ingress_addon.core.review import sweep as core_sweep
    from ingress_addon.core.synthesis.synthesizer import mirror_positions

    left = core_layout.preset("car3_sports")
    right = replace(left, door_side="right")
    for strategy, stature in (("A_head_first", 1.62), ("B_hips_first", 1.86)):
        a = predictor.predict(left, strategy=strategy, stature=stature, fps=20.0)
        b = predictor.predict(right, strategy=strategy, stature=stature, fps=20.0)
        assert np.linalg.norm(mirror_positions(b.positions) - a.positions, axis=-1).max() < 1e-3
        rows = [core_sweep.evaluate(predictor, core_sweep.Design(0, lay, strategy, stature))
                for lay in (left, right)]
        for col in ("min_clearance_m", "head_clearance_m", "peak_trunk_flexion_deg"):
            assert abs(rows[0][col] - rows[1][col]) < 1e-3 * (1 if col.endswith("_m") else 1000), col
        assert rows[0]["feasible"] == rows[1]["feasible"] == int(a.feasible)


def test_an_impossible_design_is_marked_in_the_row_and_the_heat_map(predictor):
    """A roof 0.63 m over the cushion for a 1.95 m man: the sweep row says infeasible with the reason,
    and the heat map crosses that cell (its pixels differ from the same field without the mark)."""
    from dataclasses import replace

    from ingress_addon.core.plot.heatmap import HeatGrid
    from ingress_addon.core.review import sweep as core_sweep

    low = replace(core_layout.preset("car1_small_wagon"), name="too low", d=0.75, headliner=0.0)
    row = core_sweep.evaluate(predictor, core_sweep.Design(0, low, "A_head_first", 1.95))
    assert row["feasible"] == 0 and "cannot fit under the roof" in row["infeasible_reason"]
    assert core_sweep.format_row(row)[core_sweep.COLUMNS.index("feasible")] == "0"
    grids = [HeatGrid("head_clearance_m", "d", "s", [0.75, 0.85], [0.0, 0.1]) for _ in range(2)]
    for k, g in enumerate(grids):
        g.add(0.75, 0.0, row["head_clearance_m"], feasible=k == 1)
        for d, s in ((0.85, 0.0), (0.75, 0.1), (0.85, 0.1)):
            g.add(d, s, 0.02)
    marked, plain = (g.render(margin=0.02) for g in grids)
    assert grids[0].infeasible[0, 0] and not grids[1].infeasible.any()
    assert np.abs(marked - plain).max() > 0.5


def test_an_impossible_design_review_says_so_first(tmp_path):
    """The review of an infeasible design (a 1.95 m man under a roof 0.63 m over the cushion) writes
    its report with the reason first, and the BVH sidecar carries the flag."""
    import json
    from dataclasses import replace

    from ingress_addon.core.review import sweep as core_sweep

    lib = core_predict.Library.from_captured(core_predict.load_captured(
        sorted(os.path.join(ROOT, "sample_data", "clips", f) for f in os.listdir(
            os.path.join(ROOT, "sample_data", "clips")) if f.endswith(".bvh") and "A_head_first" in f)[::4]))
    low = replace(core_layout.preset("car1_small_wagon"), name="too low", d=0.75, headliner=0.0)
    spec = core_sweep.SweepSpec(base=low, strategies=["A_head_first"], statures=[1.95])
    out = str(tmp_path / "sw")
    core_sweep.plan(spec, lib, out)
    predictor = core_sweep.load_predictor(core_sweep.predictor_path(out))
    paths = core_sweep.review(spec, predictor, out, 0, fps=15.0)
    html = open(os.path.join(paths["report"], "index.html"), encoding="utf-8").read()
    assert "INFEASIBLE: the head cannot fit under the roof" in html
    side = json.load(open(os.path.splitext(paths["bvh"])[0] + ".json", encoding="utf-8"))
    assert side["feasible"] is False and "roof" in side["infeasible_reason"]
