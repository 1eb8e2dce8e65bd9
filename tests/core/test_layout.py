"""The layout record: presets from the paper, validation, dict round trips."""

from __future__ import annotations

import math

import pytest

from ingress_addon.core.car import layout as lay
from ingress_addon.core.car.layout import Layout, LayoutError

PAPER = {  # Table 1 of the paper: d and s in mm
    "car1_small_wagon": (927, 0),
    "car2_wagon": (1061, 69),
    "car3_sports": (827, -36),
    "car4_sedan": (927, -36),
}


def test_presets_are_the_papers_four_cars():
    assert list(lay.PRESETS) == list(PAPER)
    for name, (d_mm, s_mm) in PAPER.items():
        layout = lay.preset(name)
        assert layout.name == name
        assert layout.d == pytest.approx(d_mm / 1000.0)
        assert layout.s == pytest.approx(s_mm / 1000.0)
        assert lay.validate(layout) is layout


def test_presets_have_a_roof_over_the_seat():
    """Every preset documents its headliner; the roof is high enough over the cushion for a seated
    95th-percentile man who reclines a little (>= 0.90 m) and not higher than a tall wagon's (<= 1.10 m)."""
    for layout in lay.PRESETS.values():
        assert 0.1 <= layout.headliner <= 0.3, layout.name
        assert layout.headliner_height == pytest.approx(layout.roof_rail_height + layout.headliner)
        assert 0.90 <= layout.headliner_height - layout.seat_height <= 1.10, layout.name
    assert lay.from_dict({"name": "old"}).headliner == Layout().headliner  # old sidecars get the default


def test_derived_heights():
    layout = lay.preset("car2_wagon")
    assert layout.roof_rail_height == pytest.approx(layout.sill_height + 1.061)
    assert layout.seat_height == pytest.approx(layout.seat_base_height + 0.069)
    assert layout.forward == -1.0
    assert lay.with_values(layout, door_side="right").forward == 1.0


def test_mm_dict():
    mm = lay.preset("car3_sports").to_mm_dict()
    assert mm["d"] == 827.0 and mm["s"] == -36.0 and mm["name"] == "car3_sports"


def test_from_dict_round_trip_and_strings():
    layout = lay.preset("car4_sedan")
    assert lay.from_dict(layout.to_dict()) == layout
    assert lay.from_dict({"d": "1.0", "s": "0.01"}).d == 1.0


def test_unknown_preset_lists_known():
    with pytest.raises(LayoutError, match="car1_small_wagon"):
        lay.preset("car9")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"d": 0.0}, "d must be greater than zero"),
        ({"d": -0.5}, "d must be greater than zero"),
        ({"sill_height": 0.0}, "sill_height must be greater than zero"),
        ({"seat_base_height": -0.1}, "seat_base_height must be greater than zero"),
        ({"door_width": 0.0}, "door_width must be greater than zero"),
        ({"d": 0.2}, "roof rail .* must be at least 0.3 m above the seat"),
        ({"s": 1.0}, "roof rail .* above the seat"),
        ({"d": math.nan}, "d is nan, not a finite number"),
        ({"s": math.inf}, "s is inf, not a finite number"),
        ({"d": 927.0}, "d = 927 is more than 10 m .lengths are in metres, not millimetres"),
        ({"seat_fore_aft": -11.0}, "seat_fore_aft = -11 is more than 10 m"),
        ({"door_side": "up"}, "door_side must be 'left' or 'right'"),
        ({"floor_height": 0.6}, "car floor|seat"),
        ({"headliner": -0.01}, "headliner .* must be between 0 and 0.5 m, got -0.01"),
        ({"headliner": 0.8}, "headliner .* must be between 0 and 0.5 m"),
        ({"headliner": math.nan}, "headliner is nan"),
    ],
)
def test_bad_values_are_refused_with_a_clear_message(changes, message):
    with pytest.raises(LayoutError, match=message):
        lay.with_values(lay.preset("car1_small_wagon"), **changes)


def test_text_is_refused():
    with pytest.raises(LayoutError, match=r"d must be a number, got 'tall'"):
        lay.from_dict({"d": "tall"})
    with pytest.raises(LayoutError, match="sill_height must be a number"):
        lay.validate(Layout(sill_height="0.4"))  # type: ignore[arg-type]
    with pytest.raises(LayoutError, match="must be a number"):
        lay.from_dict({"s": None})


def test_unknown_fields_are_refused():
    with pytest.raises(LayoutError, match="unknown layout field.*roof"):
        lay.from_dict({"roof": 1.0}, source="car.json")
    with pytest.raises(LayoutError, match="^car.json: "):
        lay.from_dict({"roof": 1.0}, source="car.json")


def test_layout_error_is_a_value_error():
    assert issubclass(LayoutError, ValueError)
