"""A progress line for long work in the terminal (importing, training, rendering).

On a terminal the line is rewritten in place ("\\r"); in a log (not a tty) a line is printed at
every quarter of the work, so logs stay short.  Blender's UI progress is the operators' business
(window_manager.progress_begin/update/end).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import select
import sys
import threading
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
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)()) or _is_filtered_tty(self.stream)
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



BLENDER_LOG_LINE = re.compile(r"^(?:\d+:)?\d{2,}:\d{2}\.\d{3} +[\w.]+ *\| ?(?P<message>.*)$")
"""A line of Blender's own log (5.x prints them on stdout in background mode): elapsed time, the log
area padded to a column, "|", the message, e.g. ``00:00.042  color_management | Using config ...``.
Matched by this format, not by their texts, which change from release to release."""

_LOG_PROBLEM = re.compile(r"^(WARNING|ERROR|FATAL)\b")
_filtered_tty_pipe: int | None = None
"""The inode of blender_log_filter's pipe while it stands in for a terminal (ProgressLine asks)."""


def _write_all(fd: int, data: bytes) -> None:
    while data:
        data = data[os.write(fd, data):]


def _is_filtered_tty(stream: TextIO) -> bool:
    """Whether ``stream`` writes into blender_log_filter's pipe in front of a terminal."""
    try:
        return _filtered_tty_pipe is not None and os.fstat(stream.fileno()).st_ino == _filtered_tty_pipe
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return False


@contextlib.contextmanager
def blender_log_filter() -> Iterator[None]:
    """Keep Blender's log lines (BLENDER_LOG_LINE) off stdout meanwhile: informational ones are
    dropped, warnings and errors go to stderr; everything else passes through unchanged and in order.
    Works at the file-descriptor level (Blender writes from C) through a pipe that a thread reads.
    Blender writes a log line in one piece, so an unfinished line that does not start like one (a
    progress line's "\\r...") or that stays unfinished for 0.2 s is passed on at once.
    When stdout is not a real file (captured by a test), nothing is filtered.
    """
    global _filtered_tty_pipe
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, io.UnsupportedOperation):
        yield
        return
    saved = os.dup(fd)
    read_end, write_end = os.pipe()

    def line(raw: bytes) -> None:
        text = raw.decode("utf-8", "replace").rstrip("\r\n")
        match = BLENDER_LOG_LINE.match(text)
        if match is None:
            _write_all(saved, raw)
        elif _LOG_PROBLEM.match(match["message"]):
            sys.stderr.write(text + "\n")
            sys.stderr.flush()

    def pump() -> None:
        pending = b""
        while True:
            ready, _, _ = select.select([read_end], [], [], 0.2 if pending else None)
            if not ready:  # idle inside a line: not one of Blender's
                _write_all(saved, pending)
                pending = b""
                continue
            chunk = os.read(read_end, 65536)
            if not chunk:
                break
            *lines, pending = (pending + chunk).split(b"\n")
            for raw in lines:
                line(raw + b"\n")
            if pending and not pending[:1].isdigit():
                _write_all(saved, pending)
                pending = b""
        if pending:
            line(pending)
        os.close(read_end)

    thread = threading.Thread(target=pump, name="blender-log-filter", daemon=True)
    thread.start()
    if os.isatty(saved):
        _filtered_tty_pipe = os.fstat(write_end).st_ino
    os.dup2(write_end, fd)
    os.close(write_end)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)  # the pipe's last writer closes: the thread reads to the end and stops
        thread.join(timeout=10)
        _filtered_tty_pipe = None
        os.close(saved)
