"""The motion map inside the .blend: `scene.ingress.map` (INGRESS_PG_map) and its Python API.

Storage: the trained ``core.map.motion_map.MotionMap`` is kept as its JSON text in the hidden string
property ``scene.ingress.map.model_json`` (saved with the scene, restored by undo, no extra
datablock for the user to stumble on), with ``model_token`` changing on every store so that the
parsed model can be cached per token.  Nothing else is needed to rebuild the map after a reload.

The chosen map point is ``scene.ingress.map.point`` (two floats, typed in the panel or set by the
pick operator and "go to group centre").  Other features react to it with
``add_point_listener(fn)``: ``fn(scene, (x, y))`` runs on the main thread whenever the point is
set, whether from the UI or from Python (an RNA update callback; it also works in background mode,
where the message bus does not).

Staleness: ``current_stamps(scene)`` asks the motion library which motions would be used for
training now and their event-version stamps; ``stale_reasons(scene)`` compares them with the
stamps the model was trained on.

API (used by the operators, the panel, the batch commands and the tests)::

    load_map(scene) -> MotionMap | None        store_map(scene, mmap)      clear_map(scene)
    set_point(scene, (x, y))                   get_point(scene)
    gather_entries(scene) -> list[MotionEntry] current_stamps(scene)       stale_reasons(scene)
    render_preview(scene) -> MapImage | None   (also refreshes the sidebar preview image)
    fit_warnings(scene) -> list[str]           (what makes the stored map doubtful, in words)

Features: ``gather_entries`` reads each motion's joint positions from its action's F-curves
(``motion_read.motion_positions``: the core's forward kinematics, core/body/kinematics.py, the same
code that reads a BVH file) and its layout, so the feature is in the car's frame
(core/feature/features.py); each entry is built by ``core.map.training.motion_entry``, as the
``train`` command builds one per file.
"""

from __future__ import annotations

import hashlib
import json
import uuid
from collections.abc import Callable
from typing import Any

import bpy
from bpy.props import EnumProperty, FloatVectorProperty, IntProperty, StringProperty

from ..core.map.motion_map import DEFAULT_RESTARTS, MotionEntry, MotionMap
from ..core.map.training import entry_problems, motion_entry
from ..core.plot import map_raster
from . import library, motion_read, props

PREVIEW_SIZE = 150
"""Pixels of the sidebar map preview (square)."""

COLOUR_BY_ITEMS = [
    ("label", "Strategy", "Colour the motions by their strategy label", 0),
    ("layout", "Layout", "Colour the motions by the car layout they were captured in", 1),
]

_point_listeners: list[Callable[[Any, tuple[float, float]], None]] = []
_cache: dict[str, Any] = {"token": None, "map": None}
_features: dict[tuple, Any] = {}
"""Motion features by (action pointer, name, stamp): computing one reads the action's poses
(tens of ms each), so a retraining only recomputes the motions whose events changed."""
_preview: dict[str, Any] = {"pcoll": None, "key": None, "state": None, "swatches": {}}


# ------------------------------------------------------------------------------------------
# properties
# ------------------------------------------------------------------------------------------


def _on_point(self: INGRESS_PG_map, context: Any) -> None:
    scene = self.id_data
    point = (float(self.point[0]), float(self.point[1]))
    for fn in list(_point_listeners):
        try:
            fn(scene, point)
        except Exception as exc:  # a broken listener must not break the others or the UI
            print(f"ingress: map point listener {fn!r} failed: {exc}")
    _tag_redraw()


def _on_colour_by(self: INGRESS_PG_map, context: Any) -> None:
    _tag_redraw()


class INGRESS_PG_map(bpy.types.PropertyGroup):
    """The trained motion map of this scene and the chosen point on it"""

    __annotations__ = {
        "model_json": StringProperty(
            name="Map Model",
            description="The trained motion map (JSON), written by Train Map",
            default="",
            options={"HIDDEN"},
        ),
        "model_token": StringProperty(
            name="Map Model Token", description="Changes on every training", default="",
            options={"HIDDEN"},
        ),
        "point": FloatVectorProperty(
            name="Map Point",
            description="The chosen point on the motion map (latent coordinates); synthesis follows it",
            size=2,
            default=(0.0, 0.0),
            precision=3,
            step=1,
            update=_on_point,
        ),
        "colour_by": EnumProperty(
            name="Colour By", description="What the colours of the dots on the map show",
            items=COLOUR_BY_ITEMS, default="label", update=_on_colour_by,
        ),
        "seed": IntProperty(
            name="Seed", description="Seed of the restarts: training fits from the PCA start and from "
            "Restarts - 1 starts perturbed with this seed, and keeps the best fit (the same seed and "
            "motions give the same map; with 1 restart the seed changes nothing)",
            default=0, min=0,
        ),
        "restarts": IntProperty(
            name="Restarts", description="How many starts the training fits from (the PCA start plus "
            "seeded perturbations of it); the best fit is kept. More restarts can find a better map and "
            "take longer",
            default=DEFAULT_RESTARTS, min=1, soft_max=16,
        ),
        "max_iters": IntProperty(
            name="Max Iterations", description="Cap on the optimiser iterations of the training",
            default=1000, min=1, soft_max=5000,
        ),
        "last_message": StringProperty(
            name="Last Training Message", description="Outcome of the last training", default="",
            options={"HIDDEN"},
        ),
    }


def _settings(scene: Any) -> INGRESS_PG_map:
    return props.settings(scene).map


# ------------------------------------------------------------------------------------------
# model storage
# ------------------------------------------------------------------------------------------


def has_map(scene: Any) -> bool:
    return bool(_settings(scene).model_json)


def load_map(scene: Any) -> MotionMap | None:
    """The scene's trained map (parsed once per training, then cached), or None."""
    group = _settings(scene)
    text = group.model_json
    if not text:
        return None
    key = f"{scene.as_pointer()}:{group.model_token}:{len(text)}"
    if _cache["token"] != key:
        try:
            mmap = MotionMap.from_dict(json.loads(text))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"scene '{scene.name}': the stored motion map cannot be read: {exc}") from None
        _cache.update(token=key, map=mmap)
    return _cache["map"]


def store_map(scene: Any, mmap: MotionMap, *, move_point: bool = True) -> None:
    """Store a trained map in the scene; with move_point, put the point at the first group centre
    (or the map's centre) when the old point lies outside the new map."""
    group = _settings(scene)
    text = json.dumps(mmap.to_dict(), separators=(",", ":"))
    token = uuid.uuid4().hex
    group.model_json = text
    group.model_token = token
    _cache.update(token=f"{scene.as_pointer()}:{token}:{len(text)}", map=mmap)
    if move_point:
        xmin, xmax, ymin, ymax = mmap.bounds()
        x, y = group.point
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            centres = mmap.group_centres()
            target = next(iter(centres.values())) if centres else (0.5 * (xmin + xmax), 0.5 * (ymin + ymax))
            set_point(scene, target)
    _tag_redraw()


def clear_map(scene: Any) -> None:
    group = _settings(scene)
    group.model_json = ""
    group.model_token = ""
    _tag_redraw()


def set_point(scene: Any, point: tuple[float, float]) -> None:
    """Set the chosen map point (runs the point listeners)."""
    _settings(scene).point = (float(point[0]), float(point[1]))


def get_point(scene: Any) -> tuple[float, float]:
    p = _settings(scene).point
    return (float(p[0]), float(p[1]))


def add_point_listener(fn: Callable[[Any, tuple[float, float]], None]) -> None:
    """Call ``fn(scene, (x, y))`` whenever the map point is set (main thread).  Idempotent."""
    if fn not in _point_listeners:
        _point_listeners.append(fn)


def remove_point_listener(fn: Callable[[Any, tuple[float, float]], None]) -> None:
    if fn in _point_listeners:
        _point_listeners.remove(fn)


# ------------------------------------------------------------------------------------------
# the library's motions
# ------------------------------------------------------------------------------------------


def motion_stamp(action: Any) -> str:
    """Event stamp of a library motion: its event version plus a digest of its events and source
    (so that a motion deleted and imported again under the same name is not taken for the old one)."""
    ing = action.ingress
    text = json.dumps([library.event_frames(action), ing.source_file, int(ing.frames)], sort_keys=True)
    return f"{int(ing.event_version)}:{hashlib.sha1(text.encode()).hexdigest()[:8]}"


def _problems(action: Any, events: dict) -> list[str]:
    """Why training leaves the motion out (core.map.training.entry_problems), [] when it is used."""
    return entry_problems(events, [p for p in action.ingress.problems.splitlines() if p.strip()])


def gather_entries(scene: Any) -> list[MotionEntry]:
    """Every library motion as a training candidate (core.map.training.motion_entry, as for files),
    its feature computed here (main thread) or taken from the cache.

    Flagged motions, motions without all events and motions whose poses cannot be read come back
    with ``problems`` set, so that the training set leaves them out with a warning naming them.
    """
    out = []
    used: set[tuple] = set()
    for action in library.library_actions():
        ing = action.ingress
        events = library.event_frames(action)
        problems = _problems(action, events)
        stamp = motion_stamp(action)
        key = (action.as_pointer(), action.name, stamp, ing.layout_json)  # car frame: layout
        cached = None if problems else _features.get(key)
        computing = not problems and cached is None
        entry = motion_entry(action.name, events, problems, lambda a=action: motion_read.motion_positions(a),
                             label=ing.strategy, layout=ing.layout_name, stamp=stamp,
                             source=bpy.path.abspath(ing.source_file),
                             car_layout=library.action_layout(action) if computing else None,
                             feature=None if cached is None else cached.copy(),
                             unreadable=(library.LibraryError,))
        if not problems:
            used.add(key)
            if computing and entry.feature is not None:
                _features[key] = entry.feature.copy()
        out.append(entry)
    for key in [k for k in _features if k not in used]:
        del _features[key]
    return out


def fit_warnings(scene: Any) -> list[str]:
    """The stored map's fit warnings (degenerate data, no convergence; gplvm.check_data), [] if none."""
    try:
        mmap = load_map(scene)
    except ValueError:
        return []
    return [] if mmap is None else [str(w) for w in mmap.info.get("warnings", ())]


def current_stamps(scene: Any) -> dict[str, str]:
    """{motion id: event stamp} of the motions that training would use now (cheap: no features)."""
    out = {}
    for action in library.library_actions():
        if not _problems(action, library.event_frames(action)):
            out[action.name] = motion_stamp(action)
    return out


def stale_reasons(scene: Any) -> list[str]:
    """Why the stored map no longer matches the library ([] when up to date or no map)."""
    mmap = load_map(scene)
    if mmap is None:
        return []
    # Labels do not move the map, but its colours, legend and group centres come from them.
    labels = {a.name: a.ingress.strategy for a in library.library_actions()}
    relabelled = [m for m, lab in zip(mmap.ids, mmap.labels) if m in labels and labels[m] != lab]
    reasons = mmap.stale_reasons(current_stamps(scene))
    if relabelled:
        reasons.append(f"strategy label changed on {len(relabelled)} motion(s): {', '.join(relabelled)}")
    return reasons


# ------------------------------------------------------------------------------------------
# preview image for the sidebar
# ------------------------------------------------------------------------------------------


def render_preview(scene: Any, size: int = PREVIEW_SIZE) -> map_raster.MapImage | None:
    """Render the map (with the point) and put it into the sidebar preview; None without a map."""
    mmap = load_map(scene)
    if mmap is None:
        return None
    group = _settings(scene)
    state = (_cache["token"], group.colour_by, tuple(round(v, 6) for v in group.point), size)
    if _preview["state"] == state and _preview.get("image") is not None:
        return _preview["image"]
    grid_key = (_cache["token"], size)
    if _preview.get("grid_key") != grid_key:
        _preview["grid"] = mmap.variance_grid(size)
        _preview["grid_key"] = grid_key
    image = map_raster.render_motion_map(mmap, size, colour_by=group.colour_by, point=get_point(scene),
                                         variance=_preview["grid"])
    _preview["image"] = image
    _preview["state"] = state
    _set_preview_pixels(image)
    return image


def _set_preview_pixels(image: map_raster.MapImage) -> None:
    pcoll = _preview["pcoll"]
    if pcoll is None:
        return
    old = _preview["key"]
    key = "map_b" if old == "map_a" else "map_a"  # a fresh preview (and icon id) forces a redraw
    if key in pcoll:
        del pcoll[key]
    prev = pcoll.new(key)
    h, w = image.rgba.shape[:2]
    prev.image_size = (w, h)
    prev.image_pixels_float.foreach_set(image.rgba.ravel())
    if old in pcoll:
        del pcoll[old]
    _preview["key"] = key


def preview_icon_id() -> int:
    """Icon id of the current map preview (0 when there is none, e.g. in background mode)."""
    pcoll, key = _preview["pcoll"], _preview["key"]
    if pcoll is None or key not in pcoll:
        return 0
    return pcoll[key].icon_id


def swatch_icon_id(rgb: tuple[float, float, float]) -> int:
    """Icon id of a small square of colour ``rgb`` (for the legend rows)."""
    pcoll = _preview["pcoll"]
    if pcoll is None:
        return 0
    key = "swatch_" + "".join(f"{int(round(c * 255)):02x}" for c in rgb)
    if key not in pcoll:
        import numpy as np

        prev = pcoll.new(key)
        px = np.empty((16, 16, 4), dtype=np.float32)
        px[...] = (*map_raster.OUTLINE, 1.0)
        px[2:14, 2:14, :3] = rgb
        prev.icon_size = (16, 16)
        prev.icon_pixels_float.foreach_set(px.ravel())
        prev.image_size = (16, 16)
        prev.image_pixels_float.foreach_set(px.ravel())
    return pcoll[key].icon_id


def _tag_redraw() -> None:
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return
    for window in wm.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


# ------------------------------------------------------------------------------------------
# registration
# ------------------------------------------------------------------------------------------

CLASSES = (INGRESS_PG_map,)


def register_extra() -> None:
    import bpy.utils.previews

    props.add_settings("map", INGRESS_PG_map)
    _preview.update(pcoll=bpy.utils.previews.new(), key=None, state=None, image=None, grid_key=None)


def unregister_extra() -> None:
    import bpy.utils.previews

    pcoll = _preview["pcoll"]
    if pcoll is not None:
        bpy.utils.previews.remove(pcoll)
    _preview.update(pcoll=None, key=None, state=None, image=None, grid_key=None, grid=None)
    _cache.update(token=None, map=None)
    _features.clear()
    _point_listeners.clear()
    props.remove_settings("map")
