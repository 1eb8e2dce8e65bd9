"""A progress line for long work in the terminal (importing, training, rendering).

On a terminal the line is rewritten in place ("\\r"); in a log (not a tty) a line is printed at
every quarter of the work, so logs stay short.  Blender's UI progress is the operators' business
(window_manager.progress_begin/update/end).
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import time
from collections.abc import Iterator
from typing import TextIO

_OPEN: list = []
"""Progress lines written without their newline yet (an error or warning ends them first)."""


def end_open_lines() -> None:
    """End every open progress line, so that the next message starts on a line of its own."""
    for line in list(_OPEN):
        line.close()


class ProgressLine:
    """Callable (done, total) that prints "<label>: 40/150 (27%) 3.1 s"."""

    def __init__(self, label: str, stream: TextIO | None = None, quiet: bool = False) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stdout
        self.quiet = quiet
        self.start = time.perf_counter()
        self._last_tenth = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._open = False

    def __call__(self, done: int, total: int) -> None:
        if self.quiet or total <= 0:
            return
        seconds = time.perf_counter() - self.start
        text = f"{self.label}: {done}/{total} ({100 * done // total}%) {seconds:.1f} s"
        if self._tty:
            self.stream.write("\r" + text + ("\n" if done >= total else ""))
            self._set_open(done < total)
        else:
            quarter = 4 * done // total
            if quarter == self._last_tenth:
                return
            self._last_tenth = quarter
            self.stream.write(text + "\n")
        self.stream.flush()

    def _set_open(self, is_open: bool) -> None:
        self._open = is_open
        if is_open and self not in _OPEN:
            _OPEN.append(self)
        elif not is_open and self in _OPEN:
            _OPEN.remove(self)

    def close(self) -> None:
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._set_open(False)


@contextlib.contextmanager
def quiet_stdout(stderr: bool = False) -> Iterator[TextIO]:
    """Silence what Blender prints on stdout meanwhile ("Video append frame 12", "Saved: ...",
    the BVH importer's two lines per file, "Info: Saved as ..."), Python prints and C-level ones
    alike, by pointing file descriptor 1 at /dev/null; with ``stderr`` also descriptor 2 (the GPU
    set-up's "EGL Error" lines of the first render; Python errors still arrive as exceptions).
    Yields a stream to the real stdout for the progress line.  When stdout is not a real file
    (captured by a test), nothing is silenced.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        fds = [sys.stdout.fileno()] + ([sys.stderr.fileno()] if stderr else [])
    except (AttributeError, OSError, io.UnsupportedOperation):
        yield sys.stdout
        return
    saved = [os.dup(fd) for fd in fds]
    real = os.fdopen(os.dup(saved[0]), "w", buffering=1)
    try:
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(io.StringIO()):
            for fd in fds:
                os.dup2(null.fileno(), fd)
            yield real
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, keep in zip(fds, saved):
            os.dup2(keep, fd)
            os.close(keep)
        real.close()
