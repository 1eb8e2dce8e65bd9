"""The batch interface: `python -m ingress_addon COMMAND ...` (or, inside Blender, tools/blender_batch.py).

Each sub-command is a module `ingress_addon.cli.<name>` (imported only when that command runs) with

    def add_arguments(parser: argparse.ArgumentParser) -> None: ...
    def run(args: argparse.Namespace) -> int: ...   # exit status
    NEEDS_BLENDER = True                             # optional: checked before any work is done
    def check_args(args) -> None: ...                # optional: bad options refused before Blender is
                                                     # looked for (so they are refused everywhere)

`run` calls the same API functions as the operators.  It reports problems by raising CliError (or
LayoutError, OSError, ValueError) with a message that names the file and the problem; main() prints
every error, bad options included, as one line on stderr,

    ingress_addon <command>: error: <file or option>: <problem>

and returns 1 (2 for usage errors).  Warnings have the same form (``warning`` for ``error``), on
stderr too, through warn(); both start on a line of their own when a progress line is open.
Set INGRESS_DEBUG=1 to see the traceback instead.
To add a command: add its name and one-line help to COMMANDS (one line each, so that the helpers'
additions merge) and write the module.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, nullcontext

from ._progress import blender_log_filter

PROG = "python -m ingress_addon"
"""How the usage lines name the program (tools/blender_batch.py passes its own)."""
NAME = "ingress_addon"
"""How error lines name the program, whichever launcher ran it."""

COMMANDS: dict[str, str] = {
    "demo": "the product in one command: import sample_data, train, clips, reports, map, .blend",
    "inspect": "show skeleton mapping, units, frame rate, frame count and events of motion files",
    "check": "physical checks of motion files in their mock-up (body volumes vs every part, headroom, ...)",
    "train": "train a motion map from captured motions",
    "synthesize": "synthesise a motion at a map point or for a group",
    "render": "render a review clip (H.264 MP4) of a motion in the mock-up; two motions side by side",
    "report": "clearance and joint-angle report (CSV, plots, map, summary, index.html) of motions",
    "convert": "convert a C3D marker trial to a canonical-skeleton BVH (with a sidecar naming the method)",
    "sweep": "predict ingress over a grid of layouts x strategies x statures: CSV and heat maps",
}


class CliError(Exception):
    """A problem the user can fix; the message names the file and the problem."""


class UsageError(Exception):
    """A bad command line (argparse's message)."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error raises instead of printing the usage and exiting."""

    def error(self, message: str):  # type: ignore[override]
        raise UsageError(message)


def error_line(command: str | None, text: str, kind: str = "error") -> str:
    """The one error format: `ingress_addon <command>: error: <text>` (``kind`` "warning" for warnings)."""
    return f"{NAME}{' ' + command if command else ''}: {kind}: {' '.join(str(text).split())}"


def warn(command: str | None, text: str) -> None:
    """Print a warning in the one format on stderr, on its own line."""
    from ._progress import end_open_lines

    end_open_lines()
    print(error_line(command, text, "warning"), file=sys.stderr, flush=True)


def _print_error(command: str | None, text: str) -> None:
    from ._progress import end_open_lines

    end_open_lines()
    print(error_line(command, text), file=sys.stderr, flush=True)


def _command_module(name: str):
    """The module of a sub-command, or None when it is not written yet."""
    module_name = f"{__name__}.{name}"
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            return None
        raise


def _format_error(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror or exc}"
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, (CliError, ValueError, OSError)) else f"{type(exc).__name__}: {text}"


def build_parser(command: str | None = None,
                 prog: str = PROG) -> tuple[argparse.ArgumentParser, object | None]:
    """The argument parser; for `command`, its module's arguments are added (module returned)."""
    parser = _Parser(prog=prog, description="Car-ingress motion map: batch interface.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    module = None
    for name, help_text in COMMANDS.items():
        sub_parser = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            module = _command_module(name)
            if module is not None:
                module.add_arguments(sub_parser)
    return parser, module


def require_blender(what: str = "this command") -> None:
    """Raise CliError unless bpy can be imported (before any work is done)."""
    try:
        import bpy  # noqa: F401
    except ImportError:
        raise CliError(f"{what} needs Blender: run it with the bpy module (bash tools/demo.sh sets one "
                       "up: .venvs/bpy-4.5/bin/python -m ingress_addon ...) or as "
                       "`blender -b --python tools/blender_batch.py -- ...`") from None


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Run one sub-command; return the exit status (0 ok, 1 error, 2 usage / not available)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    known = command if command in COMMANDS else None
    try:
        parser, module = build_parser(known, prog)
    except Exception as exc:  # a command module failed to import
        _print_error(known, _format_error(exc))
        return 1
    if known and module is None:
        _print_error(known, f"'{known}' is not available yet (module {__name__}.{known} is not written)")
        return 2
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        _print_error(known, " ".join(str(exc).split()))
        return 2
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 0
    try:
        if hasattr(module, "check_args"):
            module.check_args(args)
        # QUIET_BLENDER_LOG: Blender's log lines kept off stdout from the import of bpy on (demo)
        with blender_log_filter() if getattr(module, "QUIET_BLENDER_LOG", False) else nullcontext():
            if getattr(module, "NEEDS_BLENDER", False):
                require_blender(f"'{known}'")
            return int(module.run(args) or 0)
    except KeyboardInterrupt:
        _print_error(known, "interrupted")
        return 130
    except Exception as exc:
        if os.environ.get("INGRESS_DEBUG"):
            raise
        _print_error(known, _format_error(exc))
        return 1


@contextmanager
def blender_session() -> Iterator[object]:
    """Yield bpy with the add-on registered (registering this package if no copy of it is).

    For commands that need Blender: run them with the bpy module (`.venvs/bpy-4.5/bin/python -m
    ingress_addon ...`) or inside Blender (`blender -b --python tools/blender_batch.py -- ...`).
    """
    require_blender()
    import bpy

    if hasattr(bpy.types.Scene, "ingress"):  # already registered (e.g. the installed extension)
        yield bpy
        return
    from .. import register, unregister

    register()
    try:
        yield bpy
    finally:
        unregister()
