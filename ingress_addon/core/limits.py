"""The one table of accepted ranges, with units: every command, the sidebar and the sweep read it.

A value outside its range is refused with a message that names the value, the range and the unit,
never clamped or silently re-read in another unit.  Why each range is what it is:

* stature: the manikin is an adult of the method's proportions; the sample captures span 1.52
  (5th-percentile woman) to 1.86 m (95th-percentile man).  1.40 .. 2.10 m keeps every adult a
  design study asks about and refuses children and unit slips (0.5 m puts the head into the sill).
* layout lengths: a car door layout in metres (core.car.layout.validate adds the relations between
  them: seat above the floor, roof rail 0.3 m above the seat, ...).
* clearance margin: 0 .. 0.5 m; ergonomics margins are a few centimetres (a margin above every
  clearance flags every frame, the sidebar's widest), 20 means millimetres.
* map points: the latent space is centred and scaled to about unit spread; |x| > 1000 is junk.
* sweep sizes: a design takes about 0.15 s, so a sweep past SWEEP_CONFIRM designs (hours) must be
  confirmed (``--yes``), and past SWEEP_MAX it is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def _num(v: float) -> str:
    """A bound as a person writes it: 0.2, 1.4, 4294967295 (not 4.29497e+09)."""
    return str(int(v)) if float(v).is_integer() and abs(v) >= 1e6 else f"{v:g}"


class LimitError(ValueError):
    """A value outside its accepted range (the message names it, the range and the unit)."""


@dataclass(frozen=True)
class Limit:
    """An accepted closed range ``lo .. hi`` of one quantity in ``unit``."""

    what: str
    lo: float
    hi: float
    unit: str
    lo_open: bool = False
    """True when ``lo`` itself is refused (a length that must be greater than zero)."""

    def contains(self, value: float) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return False
        return (self.lo < value if self.lo_open else self.lo <= value) and value <= self.hi

    def describe(self, scale: float = 1.0, unit: str | None = None) -> str:
        lo = f"more than {_num(self.lo * scale)}" if self.lo_open else _num(self.lo * scale)
        return f"{lo} .. {_num(self.hi * scale)} {unit or self.unit}".rstrip()

    def check(self, value: float, name: str | None = None, *, scale: float = 1.0,
              unit: str | None = None) -> float:
        """``value`` (as float) when inside the range, else LimitError "NAME VALUE: expected ...".

        ``scale``/``unit``: the range as the user typed the value (a margin given in mm)."""
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        shown = value if isinstance(value, str) else f"{number:g}" if math.isfinite(number) else value
        if isinstance(value, bool) or not self.contains(number / scale):
            raise LimitError(f"{name or self.what} {shown}: expected {self.what} of "
                             f"{self.describe(scale, unit)}")
        return number


STATURE = Limit("a standing height", 1.40, 2.10, "m")
SKELETON_HEIGHT = Limit("a skeleton height", 0.5, 2.6, "m")
"""What a captured or rigged skeleton may measure at all: beyond it the file is in another unit."""
PERCENTILE = Limit("a stature percentile", 1.0, 99.0, "%")
MARGIN = Limit("a clearance margin", 0.0, 0.5, "m")
MAP_COORDINATE = Limit("a map coordinate", -1000.0, 1000.0, "latent units")
GRID_VALUES = Limit("a count of grid values", 1, 10_000, "values")
CHUNK_SIZE = Limit("a chunk size", 1, 100_000, "designs")
SWEEP_DESIGNS = Limit("a sweep size", 1, 10_000_000, "designs")
SWEEP_CONFIRM = 20_000
"""Designs above which a sweep runs only with --yes (about an hour at 0.15 s a design)."""
SECONDS_PER_DESIGN = 0.15
"""Rough wall time of one design on one core (benchmarks/results/sweep.md: 289-387 designs/min, so
0.16-0.21 s; 0.15 s on a quiet machine), for the estimate printed before a sweep starts."""
SEED = Limit("a seed", 0, 2**32 - 1, "")

MAX_LENGTH = 10.0
"""No length of a car door layout reaches 10 m: a bigger value is a unit mistake (mm for m) or junk."""
MAX_HEADLINER = 0.5
"""A roof more than 0.5 m above the door's upper edge is no car roof (and likely a unit mistake)."""
POSITIVE_LENGTHS = ("d", "sill_height", "sill_width", "door_width", "seat_base_height", "floor_height",
                    "seat_inboard")


def layout_field(name: str) -> Limit:
    """The range of one layout length (core.car.layout.LENGTH_FIELDS), metres."""
    if name == "headliner":
        return Limit("headliner", 0.0, MAX_HEADLINER, "m")
    if name in POSITIVE_LENGTHS:
        return Limit(name, 0.0, MAX_LENGTH, "m", lo_open=True)
    return Limit(name, -MAX_LENGTH, MAX_LENGTH, "m")


def estimate_seconds(designs: int, jobs: int = 1) -> float:
    """A rough wall time of a sweep, printed before it starts."""
    return designs * SECONDS_PER_DESIGN / max(1, jobs)


def format_duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"
