"""core.car.clearance.min_clearance: exact although it measures only the frames its bound cannot rule out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ingress_addon.core.car import layout as core_layout
from ingress_addon.core.car.clearance import (
    ClearanceError,
    clearance_bound,
    clearance_table,
    min_clearance,
)
from ingress_addon.core.io.capture import load_capture

CLIPS = sorted((Path(__file__).resolve().parents[2] / "sample_data" / "clips").glob("*.bvh"))


@pytest.fixture(scope="module")
def captures():
    if len(CLIPS) < 6:
        pytest.skip("sample clips not there")
    return [load_capture(str(p), detect=False) for p in CLIPS[::max(1, len(CLIPS) // 6)][:6]]


@pytest.mark.parametrize("parts", [None, ("seat_cushion", "roof_rail"), ("sill",)])
def test_same_answer_as_every_frame(captures, parts):
    for cap in captures:
        m, h = cap.motion, cap.conversion.stature
        table = clearance_table(m.positions, h, cap.layout, m.joints)
        bound = clearance_bound(m.positions, h, cap.layout, m.joints, parts=parts)
        exact, _, _ = table.per_frame_min(parts)
        assert np.all(bound <= exact + 1e-12)  # a lower bound on every frame
        worst = table.worst(parts)
        assert min_clearance(m.positions, h, cap.layout, m.joints, parts=parts) == worst
        if parts is None:  # and a useful one: most frames of an ingress never come near the frame
            assert np.mean(bound > worst[0] + 1e-9) > 0.5


def test_a_tie_goes_to_the_first_frame(captures):
    cap = captures[0]
    m, h = cap.motion, cap.conversion.stature
    worst = clearance_table(m.positions, h, cap.layout, m.joints).worst()
    twice = np.concatenate([m.positions[worst[3]:worst[3] + 1], m.positions], axis=0)
    assert min_clearance(twice, h, cap.layout, m.joints) == (*worst[:3], 0)


def test_bad_requests_name_the_problem(captures):
    cap = captures[0]
    m, h = cap.motion, cap.conversion.stature
    lay = core_layout.preset("car1_small_wagon")
    with pytest.raises(ClearanceError, match="no mock-up part 'ground'"):
        min_clearance(m.positions, h, lay, m.joints, parts=("ground",))
    with pytest.raises(ClearanceError, match="no mock-up part to measure"):
        min_clearance(m.positions, h, lay, m.joints, parts=())
    with pytest.raises(ClearanceError, match="no frame could be measured"):
        min_clearance(np.full_like(m.positions, np.nan), h, lay, m.joints)
    with pytest.raises(ClearanceError, match="stature"):
        min_clearance(m.positions, 17.5, lay, m.joints)
