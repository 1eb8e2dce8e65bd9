"""The car mock-up layout: a small record of the door opening and the seat.

Frame (shared by the whole add-on, docs/method.md §7): metres, right-handed, Z up, ground at z = 0.
The *door plane* is the vertical plane y = 0 through the outer edge of the sill; the person starts
outside (y < 0) and sits down inside (y > 0).  The door opening is centred on x = 0.  The car's
forward direction depends on which side of the car the door is on: for a door on the car's left
(the passenger side in Japan, as in the paper) forward is -X, for a door on the right it is +X, so
that "outside" is always -Y.

The paper gives d (roof-rail height above the sill top) and s (seat height offset); the rest are
mock-up parameters with documented defaults (docs/method.md §2).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from ..limits import MAX_HEADLINER, MAX_LENGTH, POSITIVE_LENGTHS

DOOR_SIDES = ("left", "right")


class LayoutError(ValueError):
    """A layout value is missing, not a number, or physically impossible."""


@dataclass(frozen=True)
class Layout:
    """A door/seat layout.  All lengths in metres."""

    name: str = "custom"
    d: float = 0.927
    """Roof-rail height above the top of the door sill."""
    s: float = 0.0
    """Vertical seat offset from the seat base height (the paper's s)."""
    sill_height: float = 0.40
    """Top of the door sill above the ground."""
    sill_width: float = 0.12
    """Depth of the sill across the door plane (into the car); wider sills mean more lateral travel."""
    door_width: float = 0.95
    """Clear width of the door opening between the pillars, along the car."""
    seat_base_height: float = 0.52
    """Seat cushion top above the ground at s = 0."""
    door_side: str = "left"
    """Side of the car the door is on ("left" or "right"); sets the car's forward direction."""
    floor_height: float = 0.28
    """Car floor (where the feet land) above the ground."""
    seat_inboard: float = 0.50
    """Distance of the seat cushion centre from the door plane, into the car."""
    seat_fore_aft: float = -0.10
    """Seat cushion centre along the car's forward axis, from the door opening centre."""
    headliner: float = 0.18
    """Height of the roof's inner surface (headliner) over the seat above the roof rail's lower edge:
    inside the car the roof is higher than the door's upper edge, so a seated person's head may be
    above rail height but must stay under the headliner (headroom)."""

    # Derived quantities --------------------------------------------------------------------
    @property
    def seat_height(self) -> float:
        """Seat cushion top above the ground."""
        return self.seat_base_height + self.s

    @property
    def roof_rail_height(self) -> float:
        """Lower edge of the roof rail above the ground."""
        return self.sill_height + self.d

    @property
    def headliner_height(self) -> float:
        """The roof's inner surface over the seat above the ground."""
        return self.roof_rail_height + self.headliner

    @property
    def forward(self) -> float:
        """Sign of the car's forward direction along X (+1 or -1)."""
        return -1.0 if self.door_side == "left" else 1.0

    @property
    def seat_centre(self) -> tuple[float, float, float]:
        """Centre of the seat cushion's top face, world coordinates."""
        return (self.forward * self.seat_fore_aft, self.seat_inboard, self.seat_height)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_mm_dict(self) -> dict[str, Any]:
        """Lengths in millimetres, as an ergonomist reads them."""
        return {k: (round(v * 1000.0, 3) if isinstance(v, float) else v) for k, v in asdict(self).items()}

    def validated(self) -> Layout:
        """Return self after checking every value; raise LayoutError naming the problem."""
        return validate(self)


# MAX_LENGTH, MAX_HEADLINER, POSITIVE_LENGTHS: the one table of limits (core.limits)

LENGTH_FIELDS = tuple(f.name for f in fields(Layout) if f.type in ("float", float))


def validate(layout: Layout) -> Layout:
    """Check that a layout is made of finite numbers and describes a buildable car."""
    for name in LENGTH_FIELDS:
        value = getattr(layout, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise LayoutError(f"layout '{layout.name}': {name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise LayoutError(f"layout '{layout.name}': {name} is {value!r}, not a finite number")
        if abs(value) > MAX_LENGTH:
            raise LayoutError(f"layout '{layout.name}': {name} = {value:g} is more than {MAX_LENGTH:g} m "
                              f"(lengths are in metres, not millimetres)")
    for name in POSITIVE_LENGTHS:
        if getattr(layout, name) <= 0.0:
            raise LayoutError(
                f"layout '{layout.name}': {name} must be greater than zero, got {getattr(layout, name)}"
            )
    if layout.headliner < 0.0 or layout.headliner > MAX_HEADLINER:
        raise LayoutError(f"layout '{layout.name}': headliner (the roof over the seat above the roof rail) "
                          f"must be between 0 and {MAX_HEADLINER:g} m, got {layout.headliner:g}")
    if layout.door_side not in DOOR_SIDES:
        raise LayoutError(f"layout '{layout.name}': door_side must be 'left' or 'right', "
                          f"got {layout.door_side!r}")
    if layout.seat_height <= layout.floor_height:
        raise LayoutError(f"layout '{layout.name}': the seat ({layout.seat_height:.3f} m) must be "
                          f"above the car floor ({layout.floor_height:.3f} m)")
    if layout.roof_rail_height <= layout.seat_height + 0.3:
        raise LayoutError(
            f"layout '{layout.name}': the roof rail ({layout.roof_rail_height:.3f} m) must be at least "
            f"0.3 m above the seat ({layout.seat_height:.3f} m)"
        )
    if layout.floor_height > layout.sill_height:
        raise LayoutError(f"layout '{layout.name}': the car floor ({layout.floor_height:.3f} m) must "
                          f"not be above the sill top ({layout.sill_height:.3f} m)")
    if layout.seat_inboard <= layout.sill_width:
        raise LayoutError(f"layout '{layout.name}': the seat centre must be inboard of the sill")
    return layout


def from_dict(data: dict[str, Any], *, source: str = "layout") -> Layout:
    """Build and validate a layout from a mapping (JSON sidecar, scene properties, CLI).

    Unknown keys are refused so that a misspelt field is not silently ignored.
    """
    known = {f.name for f in fields(Layout)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise LayoutError(f"{source}: unknown layout field(s) {', '.join(unknown)}")
    values: dict[str, Any] = {}
    for key, value in data.items():
        if key in LENGTH_FIELDS:
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise LayoutError(f"{source}: {key} must be a number, got {value!r}") from None
        values[key] = value
    return validate(Layout(**values))


def _mm(name: str, d_mm: float, s_mm: float, headliner_mm: float) -> Layout:
    return Layout(name=name, d=d_mm / 1000.0, s=s_mm / 1000.0, headliner=headliner_mm / 1000.0)


PRESETS: dict[str, Layout] = {
    layout.name: layout
    for layout in (
        _mm("car1_small_wagon", 927, 0, 200),
        _mm("car2_wagon", 1061, 69, 180),
        _mm("car3_sports", 827, -36, 170),
        _mm("car4_sedan", 927, -36, 160),
    )
}
"""The paper's four cars (Table 1: d, s in mm); the other values are the mock-up defaults.

The paper's mock-up has a door frame but no roof, so the headliner heights are this add-on's
choice (no study gives them for these cars): the roof over the seat is 160-200 mm above the rail,
which leaves headliner-to-cushion heights of 0.91 (sports car) to 1.05 m (wagon), the range in which
a seated 95th-percentile man (seated head top ~0.94 m above the cushion when upright) has a few
centimetres of headroom in the tall wagons and must recline or slump a little in the sports car."""


def preset(name: str) -> Layout:
    """A preset by name; raises LayoutError listing the known names."""
    try:
        return PRESETS[name]
    except KeyError:
        raise LayoutError(f"unknown layout preset {name!r}; known: {', '.join(PRESETS)}") from None


def with_values(layout: Layout, **changes: Any) -> Layout:
    """A validated copy with some values changed."""
    return validate(replace(layout, **changes))
