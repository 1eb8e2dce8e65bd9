"""What a review clip shows, computed without Blender: timing, overlay text, camera framing.

* ``clip_times``: the frame times of a clip at its frame rate (core.body.skeleton.positions_at
  resamples the joints there), or a normalised time 0..1 so two motions of different lengths
  play in sync side by side;
* ``overlay_notes``: the text burnt into each frame (layout, map point or group, frame, the event
  that has just happened);
* ``fit_camera``: where a camera looking along a direction must stand so that every given point
  (the body over the whole clip, the door opening) is inside its field of view.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..body.skeleton import EVENT_LABELS, EVENTS
from ..car.layout import Layout
from ..car.mockup import door_opening

VIEWS: dict[str, tuple[float, float, float]] = {
    "door": (0.55, 1.0, -0.32),
    "side": (0.0, 1.0, -0.12),
    "front": (-1.0, 0.08, -0.15),
    "top": (0.0, 0.25, -1.0),
}
"""Viewing directions (camera -> scene) in the frame of a car facing +X (door on the right, outside -Y):
``door`` a three-quarter view from outside and behind the door, ``side`` square to the door plane,
``front`` from ahead of the car along its length, ``top`` from above.  Mirrored for a car facing -X."""


class ReviewError(ValueError):
    """Settings a clip cannot be made with."""


def clip_times(frames: int, fps_in: float, fps_out: float, start: int = 0, end: int | None = None
               ) -> np.ndarray:
    """Source frame positions (fractional, 0-based) of each output frame of ``start..end`` at fps_out."""
    if frames < 1:
        raise ReviewError("the motion has no frames")
    if fps_in <= 0 or fps_out <= 0 or not np.isfinite(fps_in) or not np.isfinite(fps_out):
        raise ReviewError(f"frame rates must be positive (motion {fps_in}, clip {fps_out})")
    end = frames - 1 if end is None else end
    if not 0 <= start <= end <= frames - 1:
        raise ReviewError(f"frame range {start}:{end} is outside the motion's frames 0:{frames - 1}")
    n = int(np.floor((end - start) / fps_in * fps_out + 1e-9)) + 1
    return start + np.arange(n) * (fps_in / fps_out)


def normalised_times(frames: int, n: int, start: int = 0, end: int | None = None) -> np.ndarray:
    """``n`` source frame positions spread evenly over ``start..end`` (normalised time 0..1)."""
    end = frames - 1 if end is None else end
    if not 0 <= start <= end <= frames - 1:
        raise ReviewError(f"frame range {start}:{end} is outside the motion's frames 0:{frames - 1}")
    return np.linspace(start, end, max(int(n), 1))


def event_names(events: Mapping[str, int | float | None]) -> list[tuple[float, str]]:
    """[(frame, "E4 first hip crosses door"), ...] of the events that have a frame, in time order."""
    out = []
    for k, e in enumerate(EVENTS, 1):
        f = events.get(e)
        if f is not None and np.isfinite(f):
            out.append((float(f), f"E{k} {EVENT_LABELS[e][2:]}"))
    return sorted(out)


def overlay_notes(times: np.ndarray, frames: int, events: Mapping[str, int | float | None], *,
                  layout: str, what: str = "", hold: float = 0.5, fps: float = 60.0) -> list[str]:
    """Per output frame: "layout | what | frame f/N | E4 first hip crosses door".

    An event's name shows from its frame for ``hold`` seconds (so it can be read), then the last
    event passed is shown as "after E4 ...".
    """
    evs = event_names(events)
    notes = []
    for t in np.asarray(times, dtype=float):
        past = [(f, name) for f, name in evs if f <= t + 1e-9]
        if not past:
            ev = "before E1"
        else:
            f, name = past[-1]
            ev = name if (t - f) / fps <= hold else f"after {name}"
        parts = [layout] + ([what] if what else []) + [f"frame {int(round(t))}/{frames - 1}", ev]
        notes.append(" | ".join(parts))
    return notes


def view_direction(view: str, layout: Layout) -> np.ndarray:
    """Unit viewing direction (camera -> scene) of a named view for this layout's car."""
    if view not in VIEWS:
        raise ReviewError(f"camera view {view!r}: expected one of {', '.join(VIEWS)}")
    d = np.array(VIEWS[view], dtype=float)
    d[0] *= layout.forward
    return d / np.linalg.norm(d)


@dataclass(frozen=True)
class CameraFit:
    location: np.ndarray
    target: np.ndarray
    direction: np.ndarray


def fit_camera(points: np.ndarray, direction: Sequence[float], fov_x: float, fov_y: float,
               margin: float = 0.08) -> CameraFit:
    """A perspective camera looking along ``direction`` that sees every point.

    The camera aims at the centre of the points' bounding box and stands back just far enough:
    for each point, with offset q from the centre, the distance D along the view must satisfy
    |q . right| <= (D + q . view) tan(fov_x / 2) and the same for up.  ``margin`` widens the
    fields by that fraction.  Angles in radians.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if pts.size == 0:
        raise ReviewError("nothing to frame")
    v = np.asarray(direction, dtype=float)
    v = v / np.linalg.norm(v)
    world_up = np.array([0.0, 0.0, 1.0]) if abs(v[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    right = np.cross(v, world_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, v)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    q = pts - centre
    tx = np.tan(fov_x / 2) / (1.0 + margin)
    ty = np.tan(fov_y / 2) / (1.0 + margin)
    depth = q @ v
    need = np.maximum(np.abs(q @ right) / tx, np.abs(q @ up) / ty) - depth
    dist = max(float(need.max()), float(-depth.min()) + 0.3)
    return CameraFit(location=centre - dist * v, target=centre, direction=v)


def door_corners(layout: Layout) -> np.ndarray:
    """The four corners of the door opening (in the door plane y = 0), for framing."""
    (x0, x1), (z0, z1) = door_opening(layout)
    return np.array([[x0, 0.0, z0], [x1, 0.0, z0], [x1, 0.0, z1], [x0, 0.0, z1]])


@dataclass
class ReviewMotion:
    """One motion to review: joint positions in the layout frame, and what to call it."""

    positions: np.ndarray
    """(F, J, 3) metres, Z up, the layout's frame; joints named by ``joints``."""
    joints: tuple[str, ...]
    fps: float
    stature: float
    layout: Layout
    events: dict
    """{event id: 0-based frame or None}."""
    what: str = ""
    """Map point, group or source shown in the overlay, e.g. "group head_first" or "point (0.5, -1.2)"."""
    name: str = ""
    label: str = ""
    """Strategy label (captured) or the group the map point belongs to."""
    point: tuple[float, float] | None = None
    """Where on the motion map it is (synthesised at, or the captured motion's latent point)."""

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def duration(self) -> float:
        return (self.frames - 1) / self.fps

    @classmethod
    def from_capture(cls, capture) -> ReviewMotion:
        """A captured motion (core.io.capture.Capture) with its detected events."""
        import os

        m = capture.motion
        events = dict(capture.events.frames) if capture.events is not None else {}
        stem = os.path.splitext(capture.file_name)[0]
        return cls(positions=m.positions, joints=tuple(m.joints), fps=float(m.fps),
                   stature=float(capture.conversion.stature), layout=capture.layout, events=events,
                   what=capture.strategy or stem, name=stem,
                   label=capture.strategy)
