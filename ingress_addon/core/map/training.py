"""Training entry points: captured motions -> training candidates -> a trained map (docs/method.md §5).

One place for what the ``train`` command, the benchmarks and the Blender library share: where the 8
events come from (``EVENT_SOURCES``, ``chosen_events``: detection or the file's sidecar), the
candidates read from files (``load_entries``), the synthesis exemplars a model file embeds
(``synthesis_exemplar``, ``model_record``) and the whole run (``train_files``).  The CLI keeps only
its arguments and messages; the Blender library imports with ``chosen_events`` too, so a motion gets
the same events whether it is trained from files or from the .blend.  Pure Python, no bpy.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..body.skeleton import EVENTS, Motion
from ..car import layout as core_layout
from ..io.capture import Capture, load_capture
from .motion_map import (
    DEFAULT_MAX_ITERS,
    DEFAULT_RESTARTS,
    MotionEntry,
    MotionMap,
    build_training_set,
    entry_from_motion,
    train_map,
)

EVENT_SOURCES = ("detect", "sidecar", "auto")
"""``detect``: the automatic detection; ``sidecar``: the file's sidecar events (hand-marked, ground
truth or an exported synthesis); ``auto``: the sidecar's when it gives all eight, else detected."""


def check_event_source(events: str) -> None:
    """ValueError naming the choices when ``events`` is not one of EVENT_SOURCES."""
    if events not in EVENT_SOURCES:
        raise ValueError(f"events must be one of {', '.join(EVENT_SOURCES)}, got {events!r}")


@dataclass(frozen=True)
class ChosenEvents:
    """The events a capture is used with: 0-based frames (None: missing) and why they are doubtful."""

    frames: dict[str, int | None]
    problems: list[str]
    from_sidecar: bool


def _frame(value: Any) -> int | None:
    """A sidecar event as a frame index: whole numbers only (JSON may spell 120 as 120.0)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value:
        return None
    return int(value) if float(value).is_integer() else None


def chosen_events(capture: Capture, events: str) -> ChosenEvents:
    """The capture's events from the source asked for (see EVENT_SOURCES).

    From the sidecar: its frames, and the problem "its sidecar gives no events" when it has none
    (missing single events are left for the caller's checks); detected: the detection's frames and
    problems (``capture.events``, which ``load_capture`` fills unless asked not to detect).
    """
    check_event_source(events)
    side = (capture.sidecar or {}).get("events") or {}
    side = side if isinstance(side, Mapping) else {}
    frames = {e: _frame(side.get(e)) for e in EVENTS}
    complete = all(f is not None for f in frames.values())
    if events == "sidecar" or (events == "auto" and complete):
        return ChosenEvents(frames, [] if side else ["its sidecar gives no events"], True)
    detected = capture.events
    if detected is None:  # read with detect=False
        return ChosenEvents({e: None for e in EVENTS}, ["its events were not detected"], False)
    return ChosenEvents(dict(detected.frames), [str(p) for p in detected.problems], False)


def event_stamp(frames: Mapping[str, int | None]) -> str:
    """Digest of a motion's event frames: a map records it per motion to tell when it is stale."""
    text = json.dumps({e: frames.get(e) for e in EVENTS}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def motion_ids(files: list[str]) -> list[str]:
    """File names as ids; the path as given where two files share a name."""
    names = [os.path.basename(f) for f in files]
    return [n if names.count(n) == 1 else f for n, f in zip(names, files)]


def entry_problems(frames: Mapping[str, int | None], problems: Sequence[str]) -> list[str]:
    """Why a candidate is left out of training ([]: it is used): its problems, else its missing events."""
    probs = [str(p) for p in problems]
    missing = [e for e in EVENTS if frames.get(e) is None]
    if missing and not probs:
        probs.append(f"missing event(s) {', '.join(missing)}")
    return probs


def motion_entry(motion_id: str, frames: Mapping[str, int | None], problems: Sequence[str],
                 read: Callable[[], Motion], *, label: str = "", layout: str = "", stamp: str = "",
                 source: str = "", car_layout: core_layout.Layout | None = None,
                 feature: np.ndarray | None = None,
                 unreadable: tuple[type[Exception], ...] = ()) -> MotionEntry:
    """One training candidate, the same for a file (``load_entries``) and a .blend motion (the Blender
    library's ``gather_entries``), so both leave out the same motions with the same reasons.

    A motion with problems, or (having none) missing events, comes back without a feature and is
    left out by the training set, naming the reason; its poses are not read.  Otherwise ``feature``
    (a cached one) is used as given, or ``read()`` gives the motion and its 144-D feature is computed
    (``entry_from_motion``: MapInputError naming the motion when it cannot be); an exception of a
    type in ``unreadable`` from ``read()`` leaves the motion out with its message.
    """
    probs = entry_problems(frames, problems)
    if probs:
        return MotionEntry(motion_id, None, label, layout, stamp, tuple(probs), None, source)
    if feature is not None:
        return MotionEntry(motion_id, feature, label, layout, stamp, (),
                           {e: float(frames[e]) for e in EVENTS}, source)
    try:
        motion = read()
    except unreadable as exc:
        return MotionEntry(motion_id, None, label, layout, stamp, (str(exc),), None, source)
    return entry_from_motion(motion_id, motion, frames, label=label, layout=layout, stamp=stamp,
                             source=source, car_layout=car_layout)


def load_entries(files: list[str], *, layout: core_layout.Layout | None = None, events: str = "detect",
                 unit: str | None = None, up: str | None = None,
                 exemplars: dict | None = None, marker_map: str | None = None) -> list[MotionEntry]:
    """One training candidate per file; CaptureError / MapInputError name the file.

    ``exemplars``: a dict to fill with {motion id: synthesis Exemplar} of the motions that could be
    used (what the model file embeds so that ``synthesize`` works from it)."""
    check_event_source(events)
    entries = []
    for path, motion_id in zip(files, motion_ids(files)):
        capture = load_capture(path, layout=layout, unit=unit, up=up, detect=events != "sidecar",
                               marker_map=marker_map)
        chosen = chosen_events(capture, events)
        frames, problems = chosen.frames, chosen.problems
        entries.append(motion_entry(motion_id, frames, problems, lambda c=capture: c.motion,
                                    label=capture.strategy, layout=capture.layout.name,
                                    stamp=event_stamp(frames), source=os.path.abspath(path),
                                    car_layout=capture.layout))
        if exemplars is not None and not problems and entries[-1].feature is not None:
            exemplars[motion_id] = synthesis_exemplar(capture, motion_id, frames)
    return entries


def synthesis_exemplar(capture: Capture, motion_id: str, frames: dict):
    """The capture as a synthesis exemplar, or None when it lacks a canonical joint (arms, crown)."""
    from ..synthesis.synthesizer import SynthesisError, exemplar_from_motion

    stature = ((capture.sidecar or {}).get("subject") or {})
    stature = stature.get("stature") if isinstance(stature, dict) else None
    try:
        return exemplar_from_motion(capture.motion, frames, capture.layout, motion_id=motion_id,
                                    label=capture.strategy, subject=capture.subject, stature=stature)
    except SynthesisError:
        return None


@dataclass
class TrainResult:
    motion_map: MotionMap
    warnings: list[str] = field(default_factory=list)
    read_seconds: float = 0.0
    """Reading the files, detecting events, computing features."""
    train_seconds: float = 0.0
    exemplars: dict = field(default_factory=dict)
    """{motion id: synthesis Exemplar} (None where a motion cannot be synthesised from)."""


def train_files(files: list[str], *, seed: int = 0, max_iters: int = DEFAULT_MAX_ITERS,
                layout: core_layout.Layout | None = None, events: str = "detect", unit: str | None = None,
                up: str | None = None, callback=None, restarts: int = DEFAULT_RESTARTS,
                marker_map: str | None = None) -> TrainResult:
    """Read the files and train a map (the API behind the command); ``warnings`` are the map's:
    motions left out, identical motions, and the fit's (degenerate data, not converged)."""
    start = time.perf_counter()
    exemplars: dict = {}
    ts = build_training_set(load_entries(files, layout=layout, events=events, unit=unit, up=up,
                                         exemplars=exemplars, marker_map=marker_map))
    read = time.perf_counter()
    mmap = train_map(ts, seed=seed, max_iters=max_iters, callback=callback, restarts=restarts)
    return TrainResult(mmap, list(mmap.warnings), read - start, time.perf_counter() - read,
                       exemplars=exemplars)


def model_record(mmap: MotionMap, exemplars: dict | None = None) -> dict:
    """The model file's record: the map, plus its motions for synthesis when all of them have one."""
    record = mmap.to_dict()
    if exemplars and all(exemplars.get(i) is not None for i in mmap.ids):
        from ..synthesis.synthesizer import SynthesisModel

        record = SynthesisModel(mmap, [exemplars[i] for i in mmap.ids]).to_dict()
    return record
