"""Synthesis in the core: lengths, contacts, order rule, reproduction, collisions, files, bad input."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ingress_addon.core.body.angles import joint_angles
from ingress_addon.core.body.anthropometry import segment_lengths
from ingress_addon.core.body.manikin import Manikin, ManikinError, stature_for
from ingress_addon.core.body.skeleton import EVENTS, JOINTS, LINKS, Motion
from ingress_addon.core.body.volumes import body_volumes, exact_segment_box_distance, part_boxes
from ingress_addon.core.car.clearance import clearance_table
from ingress_addon.core.car.layout import PRESETS
from ingress_addon.core.io.bvh_export import write_bvh
from ingress_addon.core.io.capture import load_capture
from ingress_addon.core.review import checks
from ingress_addon.core.synthesis.constraints import KEEP_CAP, Contacts, Projector
from ingress_addon.core.synthesis.synthesizer import (
    CONTACT_TOL,
    Exemplar,
    SynthesisError,
    SynthesisModel,
    Synthesizer,
    exemplar_from_motion,
    load_model,
    mirror_positions,
    model_from_dict,
    synthesize_at,
    synthesize_weighted,
)

CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
I = {j: i for i, j in enumerate(JOINTS)}


@pytest.fixture(scope="module")
def exemplars() -> list[Exemplar]:
    files = sorted(CLIPS.glob("*.bvh"))[::5]
    out = []
    for f in files:
        c = load_capture(f, detect=False)
        side = c.sidecar
        out.append(exemplar_from_motion(c.motion, side["events"], c.layout, motion_id=c.file_name,
                                        label=c.strategy, subject=c.subject,
                                        stature=side["subject"]["stature"]))
    return out


@pytest.fixture(scope="module")
def synth(exemplars) -> Synthesizer:
    return Synthesizer(exemplars, Manikin.from_stature(1.62, "female"), PRESETS["car1_small_wagon"])


def _weights(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = rng.random(n) ** 4
    return w / w.sum()


def test_manikin_takes_the_anthropometry_proportions():
    m = Manikin.from_stature(1.80)
    seg = segment_lengths(1.80)
    assert m.length("knee_l") == pytest.approx(seg["thigh"], abs=1e-9)
    assert m.length("ankle_r") == pytest.approx(seg["shank"], abs=1e-9)
    assert m.length("toe_l") == pytest.approx(seg["foot_ankle_to_ball"], abs=1e-9)
    assert m.rest[I["toe_l"], 2] == pytest.approx(m.toe_height)
    assert stature_for("male", 50) == pytest.approx(1.75)
    assert stature_for("female", 5) == pytest.approx(1.52, abs=0.005)
    assert Manikin.from_rest(m.rest).stature == pytest.approx(1.80, rel=1e-9)
    with pytest.raises(ManikinError, match="metres"):
        Manikin.from_stature(1750.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_links_contacts_and_slide(synth, seed):
    res = synth.synthesize(_weights(len(synth.exemplars), seed))
    p = res.motion.positions
    lengths = res.motion.link_lengths()
    assert np.abs(lengths - synth.target.link_lengths[None, : lengths.shape[1]]).max() < 1e-4
    env, tg = synth.projector.env, synth.target
    held = res.contacts.held()
    for k, s in enumerate("lr"):
        toe = p[held[:, k], I[f"toe_{s}"]]
        lift = toe[:, 2] - env.support(toe) - tg.toe_height  # a ball touching down keeps its lift
        assert lift.min() > -1e-3 and lift.max() < CONTACT_TOL + 1e-3
        # a held (weight-bearing) ball of the foot slides at most 10 mm over a held run
        idx = np.flatnonzero(held[:, k])
        for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            if run.size > 1:
                xy = p[run, I[f"toe_{s}"], :2]
                assert np.linalg.norm(xy - xy[0], axis=1).max() <= 0.010
    seated = np.isfinite(res.contacts.pelvis_z)
    assert np.allclose(p[seated, I["pelvis"], 2], res.contacts.pelvis_z[seated], atol=1e-3)
    assert sorted(res.event_frames) == sorted(EVENTS)


def test_event_order_rule(synth):
    n = len(synth.exemplars)
    t = synth.times
    order0 = np.argsort(t[0], kind="stable")
    same = [i for i in range(n) if np.all(np.diff(t[i, order0]) >= 0)]
    other = [i for i in range(n) if i not in same]
    assert other, "the sample needs motions with another event order"
    w = np.zeros(n)
    w[0], w[other[0]] = 0.9, 0.1
    res = synth.synthesize(w)
    order = sorted(res.event_frames, key=lambda e: (res.event_frames[e], EVENTS.index(e)))
    kept = [synth.ids.index(m) for m in res.taking_part]
    for i in kept:  # every taking-part motion has the synthesised order
        times = [synth.exemplars[i].events[e] for e in order]
        assert all(a <= b for a, b in zip(times, times[1:]))
    assert abs(res.weights.sum() - 1.0) < 1e-12


def test_order_fallback_is_reported(synth):
    res = synth.synthesize(np.ones(len(synth.exemplars)))
    t = np.array([res.event_frames[e] for e in EVENTS])
    assert res.taking_part
    assert np.all(np.isfinite(res.motion.positions)) and t.min() >= 0
    # a hand-made pair whose blend has an order neither has: A has E1 < E2, E3 < E4; B has both
    # swapped; 0.6 A + 0.4 B puts E2 before E1 (as B) but E3 before E4 (as A), one pair off each
    a = np.array([0.10, 0.20, 0.30, 0.40, 0.5, 0.6, 0.7, 0.8])
    b = np.array([0.25, 0.05, 0.45, 0.35, 0.5, 0.6, 0.7, 0.8])
    two = type("Two", (), {"times": np.stack([a, b])})()
    w, order, warnings = Synthesizer.order_weights(two, np.array([0.6, 0.4]))
    assert len(warnings) == 1 and "event order" in warnings[0]
    assert "2 motion(s)" in warnings[0] and "(1 event pair(s) swapped)" in warnings[0]
    assert w == pytest.approx([0.6, 0.4])
    # with A's order in the blend (0.9 A), no fallback and B (which has another order) drops out
    w, order, warnings = Synthesizer.order_weights(two, np.array([0.9, 0.1]))
    assert warnings == [] and w == pytest.approx([1.0, 0.0]) and list(order) == list(range(8))


def test_reproduces_a_training_motion_at_its_own_weight(exemplars):
    """One-hot weights on the motion's own rig and car: retargeting, the order rule, time
    normalisation, keyframe deformation, contacts and lengths give the motion back within 1 mm.
    With the collision step on, that holds for a clip that keeps out of the mock-up itself; a clip
    that puts a volume into a part (core.review.checks.body_parts), even by a millimetre, is changed there
    (the projector allows no penetration) and is then checked to come out less deep, within 5 mm."""
    for i in range(0, len(exemplars), 3):
        ex = exemplars[i]
        w = np.zeros(len(exemplars))
        w[i] = 1.0
        plain = Synthesizer(exemplars, ex.manikin(), ex.layout, fps=ex.fps, collide=False).synthesize(w)
        assert plain.motion.frames == ex.frames and plain.event_frames == ex.events
        assert np.linalg.norm(plain.motion.positions - ex.positions, axis=-1).max() < 1e-3, ex.motion_id
        res = synthesize_weighted(exemplars, w, ex.manikin(), ex.layout, fps=ex.fps)
        own = checks.body_parts(ex.positions, ex.stature, ex.layout)
        if own["min_m"] > -1e-4:  # the clip keeps out of the mock-up: nothing for the projector to do
            assert np.linalg.norm(res.motion.positions - ex.positions, axis=-1).max() < 1e-3, ex.motion_id
        else:  # the projector clears what the clip puts into a part (checks allow 5 mm; it allows 0)
            after = checks.body_parts(res.motion.positions, ex.stature, ex.layout)
            assert after["min_m"] > own["min_m"] and after["min_m"] > -checks.PENETRATION_MAX, ex.motion_id


def test_retargeting_and_lengths_alone_reproduce_every_clip(exemplars):
    for ex in exemplars:
        proj = Projector(ex.manikin(), ex.layout)
        out = proj.project(ex.positions, None, collide=False)
        assert np.abs(out - ex.positions).max() < 1e-4, ex.motion_id


def test_collisions_are_pushed_out_with_lengths_kept():
    layout = PRESETS["car3_sports"]
    tg = Manikin.from_stature(1.86)
    pose = tg.rest.copy()
    pose[:, 1] += 0.0  # standing in the door plane, head into the roof rail
    pose[:, 2] += layout.roof_rail_height - pose[I["head_top"], 2] + 0.06
    proj = Projector(tg, layout)
    before = checks.body_parts(pose[None], tg.stature, layout)["parts"]["roof_rail"]["min_m"]
    assert before < -0.02
    out = proj.project(pose[None], Contacts.free(1))
    after = checks.body_parts(out, tg.stature, layout)["parts"]["roof_rail"]["min_m"]
    assert after > -0.005
    lengths = np.linalg.norm(out[0, [I[b] for _, b in LINKS]] - out[0, [I[a] for a, _ in LINKS]], axis=1)
    assert np.abs(lengths - tg.link_lengths).max() < 1e-4


def _accel(p: np.ndarray) -> np.ndarray:
    """(F - 2,) largest frame-to-frame velocity jump (second difference) over the joints, frames 1..F-2."""
    return np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1).max(axis=1)


@pytest.mark.parametrize("seed", [3, 4])
def test_velocity_continuous_at_keyframes(synth, seed):
    """The velocity jump at each keyframe is no larger than the largest frame-to-frame jump inside
    the measured segments around that event (the taking-part motions' own frames, on the target)."""
    res = synth.synthesize(_weights(len(synth.exemplars), seed))
    acc = _accel(res.motion.positions)
    for event, k in res.event_frames.items():
        if not 1 <= k <= len(acc):
            continue
        ref = 0.0
        for mid in res.taking_part:
            i = synth.ids.index(mid)
            ex = synth.exemplars[i]
            pos = synth.data[i, :ex.frames, : len(JOINTS) * 3].reshape(ex.frames, len(JOINTS), 3)
            frames = sorted(set(ex.events.values()) | {0, ex.frames - 1})
            at = frames.index(ex.events[event])
            lo, hi = frames[max(at - 1, 0)], frames[min(at + 1, len(frames) - 1)]
            own = _accel(pos)[max(lo, 1) - 1: hi - 1]
            ref = max(ref, float(own.max()) if own.size else 0.0)
        assert acc[k - 1] <= ref + 1e-9, event


def test_model_round_trip_and_bad_files(tmp_path, exemplars):
    ex = exemplars[0]
    back = Exemplar.from_dict(json.loads(json.dumps(ex.to_dict())))
    assert back.events == ex.events and np.abs(back.positions - ex.positions).max() < 1e-5
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(SynthesisError, match="junk.json: not a model file"):
        load_model(tmp_path / "junk.json")
    (tmp_path / "other.json").write_text(json.dumps({"format": "something"}))
    with pytest.raises(SynthesisError, match="other.json"):
        load_model(tmp_path / "other.json")
    with pytest.raises(SynthesisError, match="no such model file"):
        load_model(tmp_path / "missing.json")
    with pytest.raises(SynthesisError, match="not a motion map"):
        model_from_dict([1, 2])


def test_bad_weights(synth):
    n = len(synth.exemplars)
    with pytest.raises(SynthesisError, match="NaN"):
        synth.synthesize(np.full(n, np.nan))
    with pytest.raises(SynthesisError, match="weights"):
        synth.synthesize(np.ones(n + 1))
    w = np.zeros(n)
    with pytest.raises(SynthesisError, match="sum to zero"):
        synth.synthesize(w)


def test_exemplar_refuses_missing_joints_and_events(exemplars):
    ex = exemplars[0]
    with pytest.raises(SynthesisError, match="missing event"):
        Exemplar("x", "", "", ex.positions, 60.0, {}, ex.layout)
    bad = ex.positions.copy()
    bad[3, 2] = np.nan
    with pytest.raises(SynthesisError, match="NaN"):
        Exemplar("x", "", "", bad, 60.0, ex.events, ex.layout)


def test_bvh_export_round_trip(tmp_path, synth):
    res = synth.synthesize(_weights(len(synth.exemplars), 5))
    path = write_bvh(tmp_path / "s.bvh", res.motion.positions, res.motion.fps, synth.target,
                     {"events": res.event_frames, "layout": synth.layout.to_dict()})
    cap = load_capture(path, detect=False)
    assert cap.conversion.unit == "cm" and cap.conversion.up == "Y"
    assert np.linalg.norm(cap.motion.positions - res.motion.positions, axis=-1).max() < 1e-4
    assert cap.sidecar["events"] == res.event_frames


def _penetration(res, synth) -> float:
    return -min(0.0, checks.body_parts(res.motion.positions, synth.target.stature, synth.layout)["min_m"])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_no_volume_in_the_mockup_on_any_frame(synth, seed):
    """Random blends and one-hot weights: no body volume more than 5 mm into any solid part, lengths
    exact, held balls of the feet on their support, held runs sliding at most 10 mm."""
    n = len(synth.exemplars)
    w = _weights(n, seed) if seed % 2 == 0 else np.eye(n)[seed * 3 % n]
    res = synth.synthesize(w)
    p = res.motion.positions
    assert _penetration(res, synth) <= checks.PENETRATION_MAX
    lengths = res.motion.link_lengths()
    assert np.abs(lengths - synth.target.link_lengths[None, : lengths.shape[1]]).max() < 1e-4
    held = res.contacts.held()
    env, tg = synth.projector.env, synth.target
    for k, s in enumerate("lr"):
        toe = p[held[:, k], I[f"toe_{s}"]]
        lift = toe[:, 2] - env.support(toe) - tg.toe_height
        assert lift.min() > -1e-3 and lift.max() < 1e-3 + CONTACT_TOL  # a touching-down ball keeps its lift
        # seated at the end, the feet are on the floor within 1 mm; at a landing event the sample
        # clips' own feet may still be up to CONTACT_TOL above it (the event marks the touch-down)
        rows = np.flatnonzero(held[:, k])
        lands = [res.event_frames["foot1_land"], res.event_frames["foot2_land"]]
        for frames, tol in (([res.motion.frames - 1], 1e-3), (lands, CONTACT_TOL + 1e-3)):
            at = np.isin(rows, frames)
            ank = p[rows[at], I[f"ankle_{s}"]]
            heel = ank[:, 2] - env.support(ank) - tg.ankle_height
            assert np.all(np.minimum(np.abs(lift[at]), np.abs(heel)) < tol)
        idx = np.flatnonzero(held[:, k])
        for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            if run.size > 1:
                xy = p[run, I[f"toe_{s}"], :2]
                assert np.linalg.norm(xy - xy[0], axis=1).max() <= checks.SLIDE_MAX


# --------------------------------------------------------------------------------------------
# issue 25: margins kept, no pops, infeasible said, right-hand doors mirror-exact
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def model(exemplars):
    from ingress_addon.core.map.motion_map import build_training_set, entry_from_motion, train_map

    entries = [entry_from_motion(e.motion_id, Motion(e.positions, e.fps, JOINTS, e.motion_id), e.events,
                                 label=e.label, layout=e.layout.name) for e in exemplars]
    return SynthesisModel(train_map(build_training_set(entries), seed=0), exemplars)


def _rates(p: np.ndarray, fps: float) -> tuple[float, dict[str, float]]:
    """(largest acceleration of a joint above the knees m/s^2, {joint angle: largest angular rate
    deg/s}); rates of the
    angles' magnitudes (a signed angle such as the trunk's lean flips sign when it passes the side)."""
    body = [i for i, j in enumerate(JOINTS) if not j.startswith(("knee", "ankle", "toe"))]
    acc = float(np.linalg.norm(p[2:, body] - 2 * p[1:-1, body] + p[:-2, body], axis=-1).max()) * fps * fps
    ang = joint_angles(p)
    return acc, {k: float(np.nanmax(np.abs(np.diff(np.abs(v))))) * fps for k, v in ang.items()}


def _map_points(model, count: int, seed: int) -> np.ndarray:
    lat = model.map.latent
    lo, hi = lat.min(axis=0), lat.max(axis=0)
    return lo + np.random.default_rng(seed).random((count, 2)) * (hi - lo)


def test_no_pops_at_the_group_centres_in_every_preset(model, exemplars):
    """Every joint's acceleration and every joint angle's rate of a synthesised motion stay within
    the training motions' own largest ones (a pop - a joint pushed onto an obstacle in one frame -
    exceeds them many times: 1100 deg/s of neck flexion in car 3 before issue 25), for the group
    centres (the demo's representatives) in every preset car.  Not the legs' accelerations and the
    ankle angles: a foot leaving the ground still turns faster than the clips' (up to ~1.4x: the
    blend puts the foot into the floor and the projector lifts it)."""
    own = [_rates(e.positions, e.fps) for e in exemplars]
    acc_max = max(a for a, _ in own)
    rate_max = {k: max(r[k] for _, r in own) for k in own[0][1]}
    target = Manikin.from_stature(1.75)
    for name, layout in PRESETS.items():
        for pt in model.map.group_centres().values():
            res = synthesize_at(model, pt, target, layout)
            assert res.feasible, (name, pt, res.infeasible_reason)
            acc, rates = _rates(res.motion.positions, res.motion.fps)
            assert acc <= acc_max, (name, pt)
            for k, v in rates.items():
                if not k.startswith("ankle"):  # see the docstring
                    assert v <= rate_max[k], (name, pt, k, v, rate_max[k])


POP_TOL = 1.15
"""A motion is "as smooth" when its rates are within 15 % of the larger of the training motions'
largest and the unconstrained blend's own (the time-warped blend of a far point can be faster than
any clip by itself); a projector's pop is many times that."""


def test_the_constraint_step_adds_no_pops_at_random_map_points(model, exemplars):
    """Random map points in every preset car: the feasible results (an infeasible one is said to be
    impossible, not shown as an answer) have every joint above the knees and every joint angle but
    the ankles within POP_TOL of the training motions' largest rates or the same blend's without the
    collision step; most results are feasible."""
    own = [_rates(e.positions, e.fps) for e in exemplars]
    acc_max = max(a for a, _ in own)
    rate_max = {k: max(r[k] for _, r in own) for k in own[0][1]}
    target = Manikin.from_stature(1.75)
    points = _map_points(model, 6, 7)
    feasible = 0
    for name, layout in PRESETS.items():
        plain = Synthesizer(model.exemplars, target, layout, collide=False)
        for pt in points:
            res = synthesize_at(model, pt, target, layout)
            if not res.feasible:
                assert res.infeasible_reason and res.warnings[0].startswith("infeasible:")
                continue
            feasible += 1
            blend_acc, blend_rates = _rates(plain.synthesize(model.map.weights(pt)).motion.positions,
                                            plain.fps)
            acc, rates = _rates(res.motion.positions, res.motion.fps)
            assert acc <= POP_TOL * max(acc_max, blend_acc), (name, pt)
            for k, v in rates.items():
                if not k.startswith("ankle"):
                    assert v <= POP_TOL * max(rate_max[k], blend_rates[k]), (name, pt, k, v)
    assert feasible >= 0.75 * len(points) * len(PRESETS)


def _head_clearance(p: np.ndarray, stature: float, layout) -> np.ndarray:
    """(F,) head sphere clearance to the roof rail, cant rail and roof (m)."""
    table = clearance_table(p, stature, layout)
    cols = [table.parts.index(x) for x in ("roof_rail", "roof_side", "roof") if x in table.parts]
    caps = body_volumes(p, stature)
    head = next(c for c in caps if c.name == "head")
    boxes = part_boxes(layout)
    return np.min([exact_segment_box_distance(head.a, head.b, np.broadcast_to(boxes[table.parts[k]][0],
                                                                              head.a.shape),
                                              np.broadcast_to(boxes[table.parts[k]][1], head.a.shape))
                   for k in cols], axis=0) - head.radius


def test_a_lower_roof_keeps_the_exemplars_head_margin(model):
    """Head-first into the sports car (roof rail 100 mm lower than car 1's): the head keeps at least
    the margin the exemplars kept (up to KEEP_CAP) less 10 mm on every frame, where the projector
    alone left it on the rail's surface (0 mm); the neck bends more than in car 1."""
    centre = model.map.group_centres()["A_head_first"]
    target = Manikin.from_stature(1.75)
    low, high = PRESETS["car3_sports"], PRESETS["car1_small_wagon"]
    res = synthesize_at(model, centre, target, low)
    assert res.feasible
    head = _head_clearance(res.motion.positions, target.stature, low)
    own = []
    for mid, w in zip(model.map.ids, res.weights):
        if w > 0:
            ex = next(e for e in model.exemplars if e.motion_id == mid)
            own.append(_head_clearance(ex.positions, ex.stature, ex.layout).min())
    kept = min(min(own), KEEP_CAP)
    assert head.min() >= kept - 0.010, (head.min(), kept)
    neck_low = np.nanmax(joint_angles(res.motion.positions)["neck_flexion"])
    neck_high = np.nanmax(joint_angles(synthesize_at(model, centre, target, high).motion.positions)
                          ["neck_flexion"])
    assert neck_low > neck_high


def test_an_impossible_layout_is_said_to_be_infeasible(synth, exemplars):
    """A roof 0.63 m over the cushion for a 1.95 m man: the head cannot fit with the pelvis on the seat;
    the result says so (flag, reason, warning) instead of giving a clearance; car 1 is feasible."""
    low = replace(PRESETS["car1_small_wagon"], name="too low", d=0.75, headliner=0.0)
    w = _weights(len(exemplars), 1)
    res = synthesize_weighted(exemplars, w, Manikin.from_stature(1.95), low)
    assert not res.feasible and res.motion.meta["feasible"] is False
    assert "head cannot fit under the roof with the pelvis on the seat" in res.infeasible_reason
    assert any(x.startswith("infeasible:") for x in res.warnings)
    ok = synth.synthesize(w)
    assert ok.feasible and ok.infeasible_reason == ""


@pytest.mark.parametrize("stature", [1.55, 1.86])
def test_right_hand_door_is_the_exact_mirror_of_the_left(model, stature):
    """Synthesis for a right-door car gives the mirror image (x negated, left and right joints swapped)
    of the same request for that car with the door on the left, within 1 mm on every joint and frame,
    for random map points of both strategies' regions; the contacts are mirrored too."""
    target = Manikin.from_stature(stature)
    for name in ("car1_small_wagon", "car3_sports"):
        left = PRESETS[name]
        right = replace(left, door_side="right")
        points = list(_map_points(model, 2, int(stature * 100))) + list(model.map.group_centres().values())
        for pt in points:
            a = synthesize_at(model, pt, target, left)
            b = synthesize_at(model, pt, target, right)
            assert a.event_frames == b.event_frames
            mirrored = mirror_positions(b.motion.positions)
            assert np.linalg.norm(mirrored - a.motion.positions, axis=-1).max() < 1e-3, (name, pt)
            assert np.array_equal(a.contacts.held(), b.contacts.held()[:, ::-1])
            assert a.feasible == b.feasible
