"""One captured motion file, read and checked end to end without Blender.

`load_capture(path, ...)` = read_bvh + map_clip + units.convert + the JSON sidecar (if any) +
event detection.  The batch `inspect` command prints it; the Blender importer runs it on every
file *before* touching the scene, so a bad file is refused with its name and nothing is
half-imported.

Sidecar: `<file stem>.json` next to the BVH (as written by tools/make_sample_data.py), a JSON
object with optional "layout" (a preset name or a layout.py record), "strategy", "subject",
"fps" and "events" ({event id: 0-based frame}, the ground truth of generated data); for a C3D
trial also "marker_map" (as `--marker-map`), used when none is given.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..body.skeleton import EVENTS, Motion
from ..car import layout as core_layout
from ..car.layout import Layout, LayoutError
from .bvh import BvhClip, BvhError, parse_bvh, read_bvh
from .c3d import C3dError
from .marker_sets import MarkerSetError
from .naming import Mapping, MappingError, map_clip
from .units import Conversion, Offset, UnitsError, convert_motion

MOTION_EXTENSIONS = (".bvh", ".c3d")
"""Motion files: BVH skeletons, and C3D marker trials (joint centres by core.io.marker_sets)."""


class CaptureError(ValueError):
    """A file that cannot be imported; the message is "<file name>: <problem>"."""


def sidecar_path(path: str | os.PathLike) -> str:
    return os.path.splitext(os.fspath(path))[0] + ".json"


def read_sidecar(path: str | os.PathLike) -> dict[str, Any] | None:
    """The JSON sidecar of a motion file as a dict, None when there is none.

    A sidecar that exists but is broken raises CaptureError naming it (a ground truth that is
    silently ignored would be worse).
    """
    side = sidecar_path(path)
    if not os.path.isfile(side):
        return None
    name = os.path.basename(side)
    try:
        with open(side, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, UnicodeDecodeError) as exc:
        raise CaptureError(f"{name}: cannot be read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise CaptureError(f"{name}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(data, dict):
        raise CaptureError(f"{name}: expected a JSON object")
    events = data.get("events")
    if events is not None:
        if not isinstance(events, dict) or any(k not in EVENTS for k in events):
            raise CaptureError(f"{name}: 'events' must map event ids ({', '.join(EVENTS)}) to frames")
        for k, v in events.items():
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise CaptureError(f"{name}: event {k} frame must be a number, got {v!r}")
    return data


def layout_from_sidecar(data: dict[str, Any] | None, source: str) -> Layout | None:
    """The layout of a sidecar ("layout": preset name or record), None if it gives none."""
    if not data or data.get("layout") in (None, ""):
        return None
    value = data["layout"]
    try:
        if isinstance(value, str):
            return core_layout.preset(value)
        if isinstance(value, dict):
            if "name" in value and value["name"] in core_layout.PRESETS and set(value) == {"name"}:
                return core_layout.preset(value["name"])
            missing = [f for f in core_layout.LENGTH_FIELDS if f not in value]
            if missing and "name" in value and value["name"] not in core_layout.PRESETS:
                # a named car that is not a preset must say what it is: no default dimensions under a
                # name they do not belong to (an unnamed partial record is the "custom" car)
                raise CaptureError(f"{source}: layout {value['name']!r} is not a preset "
                                   f"({', '.join(core_layout.PRESETS)}) and its record lacks "
                                   f"{', '.join(missing)}")
            return core_layout.from_dict(value, source=source)
    except LayoutError as exc:
        raise CaptureError(f"{source}: {exc}") from None
    raise CaptureError(f"{source}: 'layout' must be a preset name or a layout record")


@dataclass
class Capture:
    """A motion file ready for the library: parsed, mapped, converted, with its events."""

    path: str
    clip: BvhClip
    mapping: Mapping
    conversion: Conversion
    motion: Motion
    layout: Layout
    layout_source: str
    """"sidecar", "given" (chosen at import) or "default"."""
    sidecar: dict[str, Any] | None = None
    events: Any = None
    """events.EventResult (None when detection was not asked for)."""
    warnings: list[str] = field(default_factory=list)
    bvh_text: str | None = None
    """For a C3D trial: the canonical-skeleton BVH its joint centres became (what `clip` parses,
    what Blender's BVH importer is given and what `convert` writes); None for a BVH file."""
    source_info: dict[str, Any] | None = None
    """For a C3D trial: marker set, joint-centre methods, filled gaps, lab up axis, reader facts."""

    @property
    def file_name(self) -> str:
        return os.path.basename(self.path)

    @property
    def strategy(self) -> str:
        return str((self.sidecar or {}).get("strategy", "") or "")

    @property
    def subject(self) -> str:
        """Subject id: the sidecar's "subject" (a string, or a record with an "id")."""
        value = (self.sidecar or {}).get("subject", "") or ""
        if isinstance(value, dict):
            value = value.get("id", "") or value.get("name", "")
        return str(value)


def find_motion_files(folder: str | os.PathLike) -> list[str]:
    """Motion files in a folder and its sub-folders (hidden ones left out), sorted by path."""
    found = []
    for root, dirs, files in os.walk(os.fspath(folder)):
        dirs[:] = [d for d in dirs if not d.startswith(".")]
        found.extend(os.path.join(root, f) for f in files
                     if f.lower().endswith(MOTION_EXTENSIONS) and not f.startswith("."))
    return sorted(found)


def list_motion_files(paths: list[str | os.PathLike] | str | os.PathLike) -> list[str]:
    """Expand folders to their motion files (sorted, sub-folders searched too); refuse empty folders.

    Missing paths are kept: read_bvh names them.  A folder without motion files raises CaptureError
    naming the folder as it was given (a bare last part hides which folder was meant).
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out: list[str] = []
    for p in paths:
        p = os.fspath(p)
        if os.path.isdir(p):
            found = find_motion_files(p)
            if not found:
                raise CaptureError(f"{p}: folder has no {'/'.join(MOTION_EXTENSIONS)} files "
                                   "(its sub-folders were searched too)")
            out.extend(found)
        else:
            out.append(p)
    if not out:
        raise CaptureError("no motion files given")
    return out


def load_capture(
    path: str | os.PathLike,
    *,
    layout: Layout | None = None,
    unit: str | float | None = None,
    up: str | None = None,
    offset: Offset | str | tuple | None = None,
    overrides: dict[str, str] | str | None = None,
    facing: str = "auto",
    detect: bool = True,
    use_sidecar: bool = True,
    marker_map: str | dict[str, str] | None = None,
) -> Capture:
    """Read, map, convert (and detect events on) one motion file; CaptureError names the file.

    layout: the layout chosen at import; a sidecar's layout wins when present (the file was
    captured in that car).  Without either, layout.PRESETS' first car is used.
    """
    path = os.fspath(path)
    name = os.path.basename(path)
    bvh_text = source_info = None
    try:
        if path.lower().endswith(".c3d"):
            from .c3d_capture import c3d_to_bvh

            if marker_map is None and use_sidecar:  # a trial's sidecar may carry its marker map
                marker_map = (read_sidecar(path) or {}).get("marker_map") or None
            bvh_text, source_info = c3d_to_bvh(path, unit=unit, up=up, marker_map=marker_map)
            clip = parse_bvh(bvh_text, path)
            mapping = map_clip(clip)
            motion, conversion = convert_motion(clip, mapping, "cm", "Y", offset, facing)
            conversion.warnings[:0] = list(source_info["warnings"])
            motion.meta["c3d"] = source_info
        else:
            clip = read_bvh(path)
            mapping = map_clip(clip, overrides)
            motion, conversion = convert_motion(clip, mapping, unit, up, offset, facing)
    except (BvhError, C3dError, MarkerSetError) as exc:
        raise CaptureError(str(exc)) from None
    except (MappingError, UnitsError) as exc:
        text = str(exc)
        raise CaptureError(text if text.startswith(name) else f"{name}: {text}") from None
    sidecar = read_sidecar(path) if use_sidecar else None
    side_layout = layout_from_sidecar(sidecar, os.path.basename(sidecar_path(path)))
    if side_layout is not None:
        chosen, source = side_layout, "sidecar"
    elif layout is not None:
        chosen, source = core_layout.validate(layout), "given"
    else:
        chosen, source = next(iter(core_layout.PRESETS.values())), "default"
    capture = Capture(path=path, clip=clip, mapping=mapping, conversion=conversion, motion=motion,
                      layout=chosen, layout_source=source, sidecar=sidecar,
                      warnings=list(conversion.warnings), bvh_text=bvh_text, source_info=source_info)
    motion.meta.update(layout=chosen.to_dict(), strategy=capture.strategy, subject=capture.subject)
    if detect:
        from ..feature.events import detect_events

        capture.events = detect_events(motion, chosen)
    return capture


def capture_from_joints(world: np.ndarray, fps: float, name: str, *, source_info: dict[str, Any],
                        layout=None, strategy: str = "", subject: str = "", detect: bool = True):
    """A library Capture of joint positions that come from elsewhere (a scene's armature): the
    same BVH route as a C3D trial (core.io.c3d_capture.joints_to_bvh), so the library treats both
    alike.  `name` names the motion."""
    from .c3d_capture import joints_to_bvh

    text, fit = joints_to_bvh(np.asarray(world, float), fps, name)
    clip = parse_bvh(text, name)
    mapping = map_clip(clip)
    motion, conversion = convert_motion(clip, mapping, "cm", "Y", None, "auto")
    info = {**source_info, **fit}
    conversion.warnings[:0] = list(info.get("warnings", []))
    chosen = core_layout.validate(layout) if layout is not None else next(iter(core_layout.PRESETS.values()))
    sidecar = {"strategy": strategy, "subject": subject}
    capture = Capture(path=name, clip=clip, mapping=mapping, conversion=conversion, motion=motion,
                      layout=chosen, layout_source="given" if layout is not None else "default",
                      sidecar=sidecar, warnings=list(conversion.warnings), bvh_text=text, source_info=info)
    motion.meta.update(layout=chosen.to_dict(), strategy=strategy, subject=subject, source=info)
    if detect:
        from ..feature.events import detect_events

        capture.events = detect_events(motion, chosen)
    return capture
