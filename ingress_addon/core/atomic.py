"""The one way the add-on writes a file, and the one check that an output is not an input.

A user's files are sacred: an output appears whole or not at all (written to a temporary name
beside the target, flushed to disk, renamed over it with ``os.replace``, which is atomic on one
file system), and a command never writes over one of its inputs or an input's companion (a BVH's
JSON sidecar, the model it reads).  Every writer in the add-on goes through here.
"""

from __future__ import annotations

import contextlib
import errno
import os
import uuid
from collections.abc import Iterable, Iterator, Mapping, Sequence


class OutputClashError(ValueError):
    """An output path that would replace one of the command's inputs (or an input's companion)."""


def temp_beside(path: str | os.PathLike, suffix: str = ".tmp") -> str:
    """A new empty file beside ``path`` with the usual permissions (mkstemp would make it 0600).

    Its name starts with a dot and the target's name, so a stray one is easy to recognise."""
    target = os.path.abspath(os.fspath(path))
    folder, name = os.path.split(target)
    while True:
        tmp = os.path.join(folder, f".{name}.{uuid.uuid4().hex[:10]}{suffix}")
        try:
            with open(tmp, "xb"):
                return tmp
        except FileExistsError:  # pragma: no cover - a 40-bit collision
            continue
        except OSError as exc:
            raise as_target_error(exc, os.fspath(path)) from None


def as_target_error(exc: OSError, target: str) -> OSError:
    """The error named by the file the user asked for, not by the temporary name beside it."""
    return OSError(exc.errno, f"cannot write it ({exc.strerror or exc})", target)


def probe_writable(path: str | os.PathLike) -> None:
    """Raise OSError (naming ``path``) unless a file can be made beside it: checked before the work,
    so an unwritable destination is refused at once rather than after minutes of training."""
    os.unlink(temp_beside(path, ".probe"))


def _fsync(path: str) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _unlink_quietly(path: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


@contextlib.contextmanager
def replacing(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[str]:
    """Yield a temporary path beside ``path`` for a writer that needs a file name (BVH, .blend,
    MP4); when the block succeeds the file is synced and renamed over ``path``, else removed.
    ``suffix`` keeps the extension a writer may insist on."""
    target = os.path.abspath(os.fspath(path))
    tmp = temp_beside(target, suffix)
    try:
        yield tmp
        _fsync(tmp)
        os.replace(tmp, target)
    finally:
        _unlink_quietly(tmp)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: the old file stays intact until the new one is whole."""
    write_all([(path, data)])


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    write_all([(path, text.encode(encoding))])


def write_all(targets: Sequence[tuple[str | os.PathLike, bytes]]) -> None:
    """Write several files as one: a main output and its companions (a BVH and its sidecar, a model
    and its picture).  All are written to temporary files first; only then are they renamed into
    place, and should a rename fail the files already replaced are put back."""
    paths = [os.path.abspath(os.fspath(p)) for p, _ in targets]
    for path, (given, _) in zip(paths, targets):
        if os.path.isdir(path):  # a folder is never replaced by a file (nor moved aside for one)
            raise OSError(errno.EISDIR, "cannot write it (a folder has that name)", os.fspath(given))
    temps: list[str] = []
    backups: list[tuple[str, str]] = []
    try:
        for path, (given, data) in zip(paths, targets):
            tmp = temp_beside(given)
            temps.append(tmp)
            try:
                with open(tmp, "wb") as fh:
                    fh.write(data)
                    fh.flush()
                    os.fsync(fh.fileno())
            except OSError as exc:
                raise as_target_error(exc, os.fspath(given)) from None
        if len(paths) > 1:
            for path in paths:
                if os.path.exists(path):
                    backup = temp_beside(path, ".old")
                    try:
                        os.replace(path, backup)
                    except OSError as exc:  # the reserved name must not stay beside the user's file
                        _unlink_quietly(backup)
                        raise as_target_error(exc, path) from None
                    backups.append((path, backup))
        try:
            for path, tmp in zip(paths, temps):
                os.replace(tmp, path)
        except BaseException:
            for path, backup in backups:
                os.replace(backup, path)
            backups.clear()
            raise
        for _, backup in backups:
            _unlink_quietly(backup)
        backups.clear()
    finally:
        for tmp in temps:
            _unlink_quietly(tmp)
        for path, backup in backups:  # interrupted between the two renames: the old file back
            if not os.path.exists(path):
                os.replace(backup, path)
            else:
                _unlink_quietly(backup)


def bvh_sidecar(path: str | os.PathLike) -> str:
    """The JSON sidecar beside a motion file (``walk.bvh`` -> ``walk.json``)."""
    return os.path.splitext(os.fspath(path))[0] + ".json"


def _same(a: str, b: str) -> bool:
    if os.path.abspath(a) == os.path.abspath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def refuse_clobber(outputs: Mapping[str, str | os.PathLike], inputs: Iterable[str | os.PathLike],
                   *, motion_inputs: bool = True) -> None:
    """Raise OutputClashError when an output is an input, or the sidecar of an input motion file
    (``motion_inputs``).  ``outputs`` maps how the message names each output (``"--out x.bvh"``,
    ``"--out x.bvh: its sidecar x.json"``) to its path.  Outputs are compared with each other too,
    so a picture cannot replace the model written beside it."""
    protected: dict[str, str] = {}
    for inp in inputs:
        inp = os.fspath(inp)
        protected.setdefault(os.path.abspath(inp), f"the input {inp}")
        if motion_inputs and inp.lower().endswith(".bvh"):
            protected.setdefault(os.path.abspath(bvh_sidecar(inp)), f"the sidecar of the input {inp}")
    seen: dict[str, str] = {}
    for label, out in outputs.items():
        out = os.fspath(out)
        for path, what in protected.items():
            if _same(out, path):
                raise OutputClashError(f"{label}: would replace {what}; choose another file")
        for path, other in seen.items():
            if _same(out, path):
                raise OutputClashError(f"{label}: the same file as {other}")
        seen[os.path.abspath(out)] = label


def refuse_foreign_sidecar(label: str, bvh: str | os.PathLike) -> None:
    """A BVH output writes ``X.json`` beside ``X.bvh``: refuse when that JSON exists without its
    BVH, since then it is some other file (a model, a layout), not an earlier output's sidecar."""
    side = bvh_sidecar(bvh)
    if os.path.exists(side) and not os.path.exists(os.fspath(bvh)):
        raise OutputClashError(f"{label}: its sidecar {side} would replace an existing file that is no "
                          "motion's sidecar; choose another name")
