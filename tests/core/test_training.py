"""core.map.training: the one place the CLI and the Blender library take events and build candidates."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ingress_addon.core.body.skeleton import EVENTS
from ingress_addon.core.io.capture import load_capture
from ingress_addon.core.map import training

CLIP = Path(__file__).resolve().parents[2] / "sample_data" / "clips" / "car2_wagon_A_head_first_M50_t0.bvh"


@pytest.fixture
def clip(tmp_path: Path) -> Path:
    if not CLIP.is_file():
        pytest.skip("sample clip not there")
    for ext in (".bvh", ".json"):
        shutil.copy(CLIP.with_suffix(ext), tmp_path / CLIP.with_suffix(ext).name)
    return tmp_path / CLIP.name


def _edit_sidecar(clip: Path, **events) -> dict:
    side = clip.with_suffix(".json")
    data = json.loads(side.read_text())
    data["events"].update(events)
    side.write_text(json.dumps(data))
    return data["events"]


def test_event_sources(clip):
    truth = _edit_sidecar(clip, foot1_land=float(json.loads(clip.with_suffix(".json").read_text())
                                                 ["events"]["foot1_land"]))  # 120.0 is frame 120
    capture = load_capture(str(clip))
    side = training.chosen_events(capture, "sidecar")
    assert side.from_sidecar and side.problems == []
    assert side.frames == {e: int(truth[e]) for e in EVENTS}
    assert training.chosen_events(capture, "auto").frames == side.frames  # all eight: the sidecar's
    detected = training.chosen_events(capture, "detect")
    assert not detected.from_sidecar and detected.frames == capture.events.frames
    _edit_sidecar(clip, hip2_cross=None)
    capture = load_capture(str(clip))
    assert not training.chosen_events(capture, "auto").from_sidecar  # incomplete: detected
    assert training.chosen_events(capture, "sidecar").frames["hip2_cross"] is None
    with pytest.raises(ValueError, match="events must be one of detect, sidecar, auto"):
        training.chosen_events(capture, "guess")


def _never() -> None:
    raise AssertionError("the poses of a motion that is left out must not be read")


def test_motion_entry_leaves_out_without_reading():
    frames = {e: 10 * i for i, e in enumerate(EVENTS)}
    flagged = training.motion_entry("a", frames, ["implausible order"], _never)
    assert flagged.feature is None and flagged.problems == ("implausible order",)
    gap = training.motion_entry("b", {**frames, "foot2_land": None}, [], _never)
    assert gap.problems == ("missing event(s) foot2_land",)
    # a problem already given is not repeated as "missing"
    given = ["E4 second foot lands: missing"]
    both = training.motion_entry("c", {**frames, "foot2_land": None}, given, _never)
    assert both.problems == ("E4 second foot lands: missing",)
    cached = np.arange(144.0)
    entry = training.motion_entry("d", frames, [], _never, feature=cached, stamp="s")
    assert entry.feature is cached and entry.problems == () and entry.events["foot1_off"] == 0.0

    def unreadable():
        raise KeyError("no bone 'Hips'")

    lost = training.motion_entry("e", frames, [], unreadable, unreadable=(KeyError,))
    assert lost.feature is None and lost.problems == ('"no bone \'Hips\'"',)
    with pytest.raises(KeyError):
        training.motion_entry("f", frames, [], unreadable)


def test_motion_ids_and_stamp():
    # file names as ids, the path where two files share a name
    assert training.motion_ids(["x/a.bvh", "y/a.bvh", "z/b.bvh"]) == ["x/a.bvh", "y/a.bvh", "b.bvh"]
    frames = {e: i for i, e in enumerate(EVENTS)}
    assert training.event_stamp(frames) == training.event_stamp(dict(reversed(frames.items())))
    assert training.event_stamp(frames) != training.event_stamp({**frames, "hip1_cross": 99})
