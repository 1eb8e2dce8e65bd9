"""Coalesced live updates: a drag fires far more updates than a frame can show.

A drag on the map, a drag on the Point field or a layout slider fires one update per mouse step
(often several per displayed frame), and the full synthesis plus rewriting the F-curves takes
45-250 ms.  Running it on each step made the window stutter, more so as the library grew.  So an
update only *records* the latest value (``request``) and makes sure a short ``bpy.app.timers``
callback (``tick``) is registered; Blender runs it once the queued events are handled, and it works
on the latest value only: a fast preview while values keep coming, then, once they have been quiet
for ``settle`` seconds (or at once on ``flush``: the mouse released, Enter), the full-quality
result.  The work function gets ``(scene_name, value, preview)`` and looks the scene up by name, so
nothing holds a pointer that a file load frees.

Background mode (``blender -b``, the bpy module, the CLI) has no event loop, so timers never run:
there ``request`` does the full-quality work at once (``deferred`` False), as before.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import bpy

SETTLE = 0.08
"""Seconds without a new value after which the full-quality result replaces the preview."""

Work = Callable[[str, Any, bool], None]
_ALL: list[LiveUpdate] = []


class LiveUpdate:
    """One coalescing channel (the map point, the layout): see the module docstring."""

    def __init__(self, name: str, work: Work, settle: float = SETTLE) -> None:
        self.name = name
        self.work = work
        self.settle = settle
        self.deferred = not bpy.app.background
        """False: request() works at once, full quality (no event loop to run the timer)."""
        self.clock: Callable[[], float] = time.perf_counter
        self.pending: tuple[str, Any] | None = None
        """The latest value not worked on yet."""
        self.unrefined: tuple[str, Any] | None = None
        """The value shown as a preview, still to be done at full quality."""
        self.last_request = 0.0
        self.runs: list[tuple[Any, bool]] = []
        """(value, preview) of the last few runs, newest last (tests and the benchmark read it)."""
        self._tick = self.tick  # one bound method object: what the timers module registers
        _ALL.append(self)

    # ------------------------------------------------------------------ requests
    def request(self, scene: Any, value: Any) -> None:
        """The value changed (an update callback calls this): work on it soon, or now in background."""
        item = (scene.name, value)
        if not self.deferred:
            self.pending = self.unrefined = None
            self._run(item, preview=False)
            return
        self.pending = item
        self.last_request = self.clock()
        if not bpy.app.timers.is_registered(self._tick):
            bpy.app.timers.register(self._tick, first_interval=0.0)

    def flush(self) -> None:
        """Do the latest value at full quality now (mouse released, pick finished)."""
        item = self.pending or self.unrefined
        self.pending = self.unrefined = None
        self._unregister()
        if item is not None:
            self._run(item, preview=False)

    def cancel(self) -> None:
        """Drop whatever is waiting and stop the timer (file load, unregister)."""
        self.pending = self.unrefined = None
        self._unregister()

    @property
    def busy(self) -> bool:
        return self.pending is not None or self.unrefined is not None

    # ------------------------------------------------------------------ the timer
    def tick(self) -> float | None:
        """Timer body: the preview of the latest value, or, once quiet, its full-quality result.
        Returns the seconds until the next call, None when nothing is left (the timer ends)."""
        if self.pending is not None:
            item, self.pending = self.pending, None
            self._run(item, preview=True)
            self.unrefined = item
            return self.settle
        if self.unrefined is not None:
            quiet = self.clock() - self.last_request
            if quiet < self.settle:
                return max(self.settle - quiet, 0.005)
            item, self.unrefined = self.unrefined, None
            self._run(item, preview=False)
        return None

    def _run(self, item: tuple[str, Any], preview: bool) -> None:
        self.runs = [*self.runs[-7:], (item[1], preview)]
        try:
            self.work(item[0], item[1], preview)
        except Exception as exc:  # a timer must never raise into Blender's loop (it would be dropped)
            print(f"ingress: live update '{self.name}' failed: {exc}")

    def _unregister(self) -> None:
        if bpy.app.timers.is_registered(self._tick):
            bpy.app.timers.unregister(self._tick)


def cancel_all() -> None:
    """Every channel dropped and its timer stopped (a file is about to load)."""
    for channel in _ALL:
        channel.cancel()
