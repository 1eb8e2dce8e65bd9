"""What a review clip shows, without Blender: timing, resampling, overlay notes, camera framing."""

from __future__ import annotations

import numpy as np
import pytest

from ingress_addon.core.body.skeleton import positions_at as resample
from ingress_addon.core.car import layout as core_layout
from ingress_addon.core.review.clip import (
    ReviewError,
    clip_times,
    door_corners,
    fit_camera,
    normalised_times,
    overlay_notes,
    view_direction,
)


def test_clip_times_follow_the_clip_rate():
    t = clip_times(frames=301, fps_in=60.0, fps_out=30.0)
    assert len(t) == 151 and t[0] == 0 and t[-1] == 300 and np.allclose(np.diff(t), 2.0)
    t = clip_times(frames=301, fps_in=60.0, fps_out=25.0, start=30, end=150)
    assert t[0] == 30 and t[-1] <= 150 and len(t) == 51  # 2 s at 25 fps, both ends
    with pytest.raises(ReviewError, match="outside"):
        clip_times(100, 60.0, 30.0, start=50, end=100)
    with pytest.raises(ReviewError, match="frame rates"):
        clip_times(100, 60.0, 0.0)


def test_normalised_times_and_resample():
    t = normalised_times(frames=11, n=21)
    assert t[0] == 0 and t[-1] == 10 and len(t) == 21
    p = np.zeros((11, 2, 3))
    p[:, 0, 0] = np.arange(11) * 0.1  # x moves 0.1 m per frame
    q = resample(p, t)
    np.testing.assert_allclose(q[:, 0, 0], t * 0.1, atol=1e-12)
    np.testing.assert_allclose(resample(p, [12.0])[0, 0, 0], 1.0)  # clamped at the last frame


def test_overlay_notes_name_events_as_they_happen():
    events = {"foot1_off": 10, "ankle1_cross": 40, "hip1_cross": None}
    notes = overlay_notes(np.array([0.0, 10.0, 20.0, 80.0]), 100, events, layout="car1_small_wagon",
                          what="group head_first", hold=0.5, fps=60.0)
    assert notes[0] == "car1_small_wagon | group head_first | frame 0/99 | before E1"
    assert notes[1].endswith("frame 10/99 | E1 first foot off ground")
    assert notes[2].endswith("E1 first foot off ground")  # within half a second
    assert notes[3].endswith("frame 80/99 | after E2 first ankle crosses door")


def _project(fit, points, fov_x, fov_y):
    v = fit.direction
    right = np.cross(v, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, v)
    rel = points - fit.location
    depth = rel @ v
    return (rel @ right) / depth / np.tan(fov_x / 2), (rel @ up) / depth / np.tan(fov_y / 2), depth


@pytest.mark.parametrize("view", ["door", "side", "front"])
def test_fit_camera_sees_every_point_and_is_tight(view):
    rng = np.random.default_rng(1)
    layout = core_layout.preset("car3_sports")
    pts = np.concatenate([rng.uniform([-1, -1.5, 0], [1, 0.8, 1.8], (200, 3)), door_corners(layout)])
    fov_x, fov_y = np.radians(60.0), np.radians(36.0)
    fit = fit_camera(pts, view_direction(view, layout), fov_x, fov_y, margin=0.0)
    u, w, depth = _project(fit, pts, fov_x, fov_y)
    assert np.all(depth > 0)
    assert np.all(np.abs(u) <= 1 + 1e-9) and np.all(np.abs(w) <= 1 + 1e-9)
    assert max(np.abs(u).max(), np.abs(w).max()) == pytest.approx(1.0, abs=1e-9)  # no closer would do


def test_views_mirror_with_the_car_direction():
    left, right = core_layout.preset("car1_small_wagon"), core_layout.preset("car2_wagon")
    a, b = view_direction("door", left), view_direction("door", right)
    assert a[1] == pytest.approx(b[1]) and a[2] == pytest.approx(b[2])
    assert a[0] * left.forward == pytest.approx(b[0] * right.forward)
    with pytest.raises(ReviewError, match="camera view"):
        view_direction("inside", left)
