"""Training set validation, the trained motion map, its JSON record, staleness, groups and LOO."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _poses import standing

from ingress_addon.core.body.skeleton import EVENTS, JOINTS, Motion
from ingress_addon.core.feature.features import MOTION_DIM
from ingress_addon.core.map import gplvm, motion_map
from ingress_addon.core.map.motion_map import MapInputError, MotionEntry

EVENT_FRAMES = {e: 2 + 3 * k for k, e in enumerate(EVENTS)}


def synthetic_motion(seed: int, group: int, frames: int = 30) -> Motion:
    """A jittered standing pose; group 1 leans the trunk and bends the knees (a distinct 'strategy')."""
    rng = np.random.default_rng(seed)
    base = standing()
    if group == 1:
        upper = [JOINTS.index(j) for j in ("chest", "neck", "head", "head_top", "shoulder_l", "elbow_l",
                                          "wrist_l", "shoulder_r", "elbow_r", "wrist_r")]
        base[upper, 0] += 0.25
        for side in ("l", "r"):
            base[JOINTS.index(f"knee_{side}"), 0] += 0.15
    pos = base[None] + rng.normal(scale=0.02, size=(frames, len(JOINTS), 3))
    return Motion(pos, fps=60.0, name=f"syn{seed}")


def synthetic_entries(n: int = 12) -> list[motion_map.MotionEntry]:
    out = []
    for i in range(n):
        g = i % 2
        out.append(motion_map.entry_from_motion(f"clip_{i:02d}.bvh", synthetic_motion(i, g), EVENT_FRAMES,
                                       label=("A_head_first", "B_hips_first")[g],
                                       layout=f"car{i % 4 + 1}", stamp=1, source=f"/data/clip_{i:02d}.bvh"))
    return out


@pytest.fixture(scope="module")
def trained() -> motion_map.MotionMap:
    return motion_map.train_map(motion_map.build_training_set(synthetic_entries()), seed=0)


def test_entry_from_motion_features():
    e = synthetic_entries(1)[0]
    assert e.feature.shape == (MOTION_DIM,) and e.problems == () and e.stamp == "1"


def test_missing_events_are_left_out_with_a_warning():
    entries = synthetic_entries(6)
    events = dict(EVENT_FRAMES, foot2_land=None)
    entries.append(motion_map.entry_from_motion("broken.bvh", synthetic_motion(99, 0), events))
    entries.append(MotionEntry("flagged.bvh", entries[0].feature, problems=("events out of order",)))
    ts = motion_map.build_training_set(entries)
    assert ts.n == 6 and "broken.bvh" not in ts.ids
    assert "foot2_land" in ts.excluded["broken.bvh"]
    assert ts.excluded["flagged.bvh"] == "events out of order"
    assert any("broken.bvh" in w and "flagged.bvh" in w for w in ts.warnings)


def test_fewer_than_three_usable_motions_is_an_error():
    entries = synthetic_entries(2) + [MotionEntry("x.bvh", None, problems=("missing event(s) ...",))]
    with pytest.raises(MapInputError, match=r"at least 3 usable motions.*got 2.*left out: x\.bvh"):
        motion_map.build_training_set(entries)


def test_nan_feature_is_an_error_naming_the_motion():
    entries = synthetic_entries(4)
    bad = entries[2].feature.copy()
    bad[20] = np.nan
    entries[2] = MotionEntry("clip_nan.bvh", bad, "A_head_first")
    with pytest.raises(MapInputError, match=r"clip_nan\.bvh.*NaN.*index 20, ankle1_cross\.") as info:
        motion_map.build_training_set(entries)
    assert info.value.motion == "clip_nan.bvh"


def test_nan_positions_are_an_error_naming_the_motion():
    motion = synthetic_motion(1, 0)
    motion.positions[EVENT_FRAMES["hip1_cross"], 3, 1] = np.nan
    with pytest.raises(MapInputError, match=r"^nan_clip\.bvh: cannot compute the motion feature"):
        motion_map.entry_from_motion("nan_clip.bvh", motion, EVENT_FRAMES)


def test_identical_motions_warn_and_training_goes_on():
    entries = synthetic_entries(6)
    entries.append(MotionEntry("copy.bvh", entries[3].feature.copy(), entries[3].label))
    ts = motion_map.build_training_set(entries)
    assert ts.n == 7
    assert any("clip_03.bvh and copy.bvh have identical features" in w for w in ts.warnings)
    mm = motion_map.train_map(ts, max_iters=200)
    assert np.all(np.isfinite(mm.latent))
    assert np.linalg.norm(mm.latent[3] - mm.latent[6]) < 1e-3


def test_all_identical_is_an_error():
    f = synthetic_entries(1)[0].feature
    with pytest.raises(MapInputError, match="identical features"):
        motion_map.build_training_set([MotionEntry(f"c{i}", f.copy()) for i in range(4)])


def test_duplicate_ids_are_an_error():
    entries = synthetic_entries(4)
    entries[1] = MotionEntry(entries[0].id, entries[1].feature)
    with pytest.raises(MapInputError, match="listed twice"):
        motion_map.build_training_set(entries)


def test_feature_scaling_keeps_euclidean_similarity():
    ts = motion_map.build_training_set(synthetic_entries())
    mean, scale = motion_map.feature_scaling(ts.features)
    scaled = (ts.features - mean) / scale
    assert np.mean(scaled.var(axis=0)) == pytest.approx(1.0)
    raw_d = np.linalg.norm(ts.features[0] - ts.features[1:], axis=1)
    new_d = np.linalg.norm(scaled[0] - scaled[1:], axis=1)
    np.testing.assert_allclose(new_d, raw_d / scale, rtol=1e-12)


def test_training_records_what_it_used(trained):
    assert trained.latent.shape == (12, 2)
    assert trained.ids[0] == "clip_00.bvh" and trained.stamps == ["1"] * 12
    assert trained.labels[:2] == ["A_head_first", "B_hips_first"]
    assert trained.info["iterations"] > 0


def test_training_is_deterministic(trained):
    again = motion_map.train_map(motion_map.build_training_set(synthetic_entries()), seed=0)
    np.testing.assert_array_equal(again.latent, trained.latent)


def test_groups_and_loo(trained):
    centres = trained.group_centres()
    assert set(centres) == {"A_head_first", "B_hips_first"}
    a = trained.latent[[i for i, lab in enumerate(trained.labels) if lab == "A_head_first"]].mean(axis=0)
    assert centres["A_head_first"] == pytest.approx(tuple(a))
    assert trained.loo_strategy_accuracy() == 1.0
    assert set(trained.group_centres("layout")) == {"car1", "car2", "car3", "car4"}
    assert trained.nearest(trained.latent[5]) == "clip_05.bvh"


def test_loo_counts_errors():
    x = np.array([[0.0, 0], [0.1, 0], [5, 0], [5.1, 0], [0.05, 0.01]])
    ts = motion_map.TrainingSet(np.zeros((5, 3)), [f"m{i}" for i in range(5)], ["a", "a", "b", "b", "b"],
                       [""] * 5, [""] * 5)
    mm = motion_map.MotionMap(model=_fake_model(x), ids=ts.ids, labels=ts.labels, layouts=ts.layouts,
                     stamps=ts.stamps, feature_mean=np.zeros(3), feature_scale=1.0)
    # m4 ('b') sits between the two 'a's: it is misclassified, and both 'a's have m4 as nearest
    assert mm.loo_strategy_accuracy() == pytest.approx(1 - 3 / 5)
    assert motion_map.MotionMap(model=_fake_model(x), ids=ts.ids, labels=[""] * 4 + ["a"], layouts=ts.layouts,
                       stamps=ts.stamps, feature_mean=np.zeros(3),
                       feature_scale=1.0).loo_strategy_accuracy() is None


def _fake_model(latent: np.ndarray) -> gplvm.GPLVM:
    n = latent.shape[0]
    return gplvm.GPLVM(latent=latent, train=np.zeros((n, 3)), mean=np.zeros(3), scale=np.ones(3),
                       rbf_variance=1.0, lengthscale=1.0, bias_variance=0.1, white_variance=0.01)


def test_json_round_trip(trained):
    text = json.dumps(trained.to_dict())
    back = motion_map.MotionMap.from_dict(json.loads(text))
    np.testing.assert_array_equal(back.latent, trained.latent)
    np.testing.assert_array_equal(back.feature_mean, trained.feature_mean)
    assert back.feature_scale == trained.feature_scale and back.ids == trained.ids
    assert back.events == trained.events and back.events[3] == {e: float(f) for e, f in EVENT_FRAMES.items()}
    assert back.sources[3] == "/data/clip_03.bvh"
    pts = np.array([[0.1, -0.2], [1.0, 0.5]])
    np.testing.assert_array_equal(back.variance(pts), trained.variance(pts))
    np.testing.assert_array_equal(back.weights(pts), trained.weights(pts))


def test_from_dict_refuses_foreign_and_newer():
    with pytest.raises(ValueError, match="not a saved motion map"):
        motion_map.MotionMap.from_dict({"format": "something"})
    with pytest.raises(ValueError, match="newer"):
        motion_map.MotionMap.from_dict({"format": motion_map.FORMAT_NAME, "version": 99})
    with pytest.raises(ValueError, match="incomplete"):
        motion_map.MotionMap.from_dict({"format": motion_map.FORMAT_NAME, "version": 1})


def test_stale(trained):
    current = trained.stamp_map()
    assert not trained.is_stale(current) and trained.stale_reasons(current) == []
    changed = dict(current, **{"clip_03.bvh": "2"})
    assert trained.is_stale(changed)
    assert "events changed on 1 motion(s): clip_03.bvh" in trained.stale_reasons(changed)
    more = dict(current, new_clip="1")
    assert "not in the map: new_clip" in " ".join(trained.stale_reasons(more))
    fewer = {k: v for k, v in current.items() if k != "clip_00.bvh"}
    assert "gone or now left out: clip_00.bvh" in " ".join(trained.stale_reasons(fewer))
    assert not trained.is_stale({k: int(v) for k, v in current.items()})  # stamps compare as text


def test_weights(trained):
    raw = motion_map.build_training_set(synthetic_entries()).features
    p = trained.latent[4]
    w = trained.weights(p)  # the GPLVM's default (smoothing): the blend is the posterior mean
    assert w.shape == (12,) and w.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(w @ raw, trained.predict(p)[0], atol=1e-9)
    w0 = trained.weights(p, smoothing=False)  # interpolating: the motion itself at its own point
    assert w0.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(w0 @ raw, raw[4], atol=1e-4)


def test_variance_low_at_motions_high_far_away(trained):
    near = trained.variance(trained.latent[0])
    far = trained.variance(trained.latent[0] + 50.0)
    assert near < 0.2 * trained.prior_variance
    assert far == pytest.approx(trained.prior_variance, rel=1e-6)
    assert trained.certainty(trained.latent[0]) > 0.8 and trained.certainty((50.0, 50.0)) < 1e-6


def test_bounds_contain_motions(trained):
    xmin, xmax, ymin, ymax = trained.bounds()
    assert xmax - xmin == pytest.approx(ymax - ymin)
    assert np.all((trained.latent[:, 0] > xmin) & (trained.latent[:, 0] < xmax))
    assert np.all((trained.latent[:, 1] > ymin) & (trained.latent[:, 1] < ymax))


def test_cancel_through_callback_raises_and_returns_nothing():
    ts = motion_map.build_training_set(synthetic_entries())
    seen = []

    def cb(it, nll):
        seen.append((it, nll))
        return it < 3

    with pytest.raises(motion_map.Cancelled):
        motion_map.train_map(ts, callback=cb)
    assert [s[0] for s in seen] == [1, 2, 3] and all(np.isfinite(s[1]) for s in seen)


def test_blas_threads_limited_during_fit_and_restored():
    from ingress_addon.core.map import blas

    controls = blas._openblas_controls()
    if not controls:
        pytest.skip("no OpenBLAS found in this process (not Linux, or another BLAS)")
    before = [get() for get, _ in controls]
    during = []

    def cb(it, nll):
        during.append([get() for get, _ in controls])
        return it < 2

    with pytest.raises(motion_map.Cancelled):
        motion_map.train_map(motion_map.build_training_set(synthetic_entries()), callback=cb)
    assert during and all(v == [1] * len(controls) for v in during)
    assert [get() for get, _ in controls] == before  # restored, even after a cancel
    restore = blas.limit_blas_threads(1)
    restore()
    assert [get() for get, _ in controls] == before
