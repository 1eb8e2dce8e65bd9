"""Review clips: a motion on a review rig in the mock-up, filmed and written as H.264 MP4.

The rig is the manikin's armature (blender.manikin) sized to the motion (its own link lengths), so
its forward kinematics puts the joints where the motion has them; the motion is one action on it,
at the motion's own frame rate.  Its parts are the manikin's skin capsules or the clearance volumes
of core.body.volumes (``ClipSettings.body``).  A motion the rig cannot carry (missing joints, gaps)
falls back to free capsule objects keyed per frame.  The clip's frame rate is the scene's frame
step, applied only while rendering; a rate that is not a whole fraction of the motion's (and
side-by-side clips, which share a frame count) resample the keys instead.  The motion's events and
its worst-clearance frame are timeline markers; several rigs in one scene show one at a time
(``show_body``).  The overlay text is Blender's render stamp (the note line, set per frame by a
frame-change handler while rendering), because viewport overlays do not render headless.
Workbench by default; EEVEE and Cycles on request (principled materials of the same colours).
Files are written under a temporary name and renamed when complete.

Side-by-side clips render each motion on the same number of frames (normalised time), put the
frame pairs together with numpy, and encode the pairs through the sequencer with Blender's FFmpeg.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..core.atomic import replacing
from ..core.body.skeleton import JOINTS, positions_at
from ..core.body.volumes import body_volumes, sole_line
from ..core.car.clearance import canonical_positions
from ..core.car.layout import Layout
from ..core.review import clip as review
from . import compat, mockup_scene
from . import manikin as manikin_scene
from .motion_events import marker_name

BODY_COLLECTION = "Ingress Review Body"
TAG_BODY = "ingress_review_body"
REVIEW_PROP = "ingress_review_markers"
"""On a body's collection (JSON): its event frames and worst-clearance frame on the scene's timeline."""
CLIP_PROP = "ingress_clip"
"""On a review scene: {"step": scene frames per clip frame, "fps": the clip's rate}, used while rendering."""
WORST_MARKER = "Worst clearance"
CAMERA_NAME = "Ingress Review Camera"
LIGHT_NAME = "Ingress Review Sun"
ENGINES = ("WORKBENCH", "EEVEE", "CYCLES")
BODIES = ("manikin", "volumes")
"""The parts of the review rig (one armature sized to the motion, build_rig): the manikin's skin
capsules, or the simple volumes clearance is measured on (coloured by side)."""
BODY_COLOURS = manikin_scene.SIDE_COLOURS

Progress = Callable[[int, int], None]


class RenderError(RuntimeError):
    """A clip that could not be rendered; the message names the file and the problem."""


@dataclass
class ClipSettings:
    width: int = 640
    height: int = 360
    fps: float = 30.0
    engine: str = "WORKBENCH"
    view: str = "door"
    lens: float = 24.0
    """Focal length in mm (36 mm sensor)."""
    start: int = 0
    end: int | None = None
    """Source frame range of the motion (0-based, inclusive); None = to the last frame."""
    samples: int = 16
    """EEVEE / Cycles samples (Workbench uses FXAA)."""
    frames: int | None = None
    """Exactly this many frames spread over the range (normalised time), instead of ``fps``."""
    body: str = "manikin"
    """One of BODIES; a motion a rig cannot carry (missing joints, gaps) plays on free capsules."""
    notes: list[str] = field(default_factory=list)

    def check(self) -> None:
        if not (16 <= self.width <= 7680 and 16 <= self.height <= 4320):
            raise review.ReviewError(f"resolution {self.width}x{self.height}: expected 16x16 .. 7680x4320")
        if self.width % 2 or self.height % 2:
            raise review.ReviewError(f"resolution {self.width}x{self.height}: H.264 needs even sizes")
        if not 1 <= self.fps <= 240:
            raise review.ReviewError(f"fps {self.fps:g}: expected 1 .. 240")
        if self.engine not in ENGINES:
            raise review.ReviewError(f"engine {self.engine!r}: expected one of {', '.join(ENGINES)}")
        if self.view not in review.VIEWS:
            raise review.ReviewError(f"camera {self.view!r}: expected one of {', '.join(review.VIEWS)}")
        if self.body not in BODIES:
            raise review.ReviewError(f"body {self.body!r}: expected one of {', '.join(BODIES)}")
        if not 8 <= self.lens <= 300:
            raise review.ReviewError(f"lens {self.lens:g} mm: expected 8 .. 300")


# ------------------------------------------------------------------------------------------------
# the body
# ------------------------------------------------------------------------------------------------

def _material(key: str) -> bpy.types.Material:
    return manikin_scene._material(f"Ingress Volumes {key}", BODY_COLOURS[key])


def _sphere_mesh(radius: float) -> bpy.types.Mesh:
    name = f"IngressReview.sphere_{radius * 1000:.1f}mm"
    mesh = bpy.data.meshes.get(name)
    if mesh is not None:
        return mesh
    rings, segs = 8, 16
    verts = [(0.0, 0.0, radius)]
    for i in range(1, rings):
        th = np.pi * i / rings
        for j in range(segs):
            ph = 2 * np.pi * j / segs
            st = radius * np.sin(th)
            verts.append((st * np.cos(ph), st * np.sin(ph), radius * np.cos(th)))
    verts.append((0.0, 0.0, -radius))
    faces = [(0, 1 + (j + 1) % segs, 1 + j) for j in range(segs)]
    for i in range(rings - 2):
        a, b = 1 + i * segs, 1 + (i + 1) * segs
        faces += [(a + j, a + (j + 1) % segs, b + (j + 1) % segs, b + j) for j in range(segs)]
    last, base = len(verts) - 1, 1 + (rings - 2) * segs
    faces += [(base + j, base + (j + 1) % segs, last) for j in range(segs)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    for poly in mesh.polygons:
        poly.use_smooth = True
    mesh.update()
    return mesh


def _cylinder_mesh(radius: float) -> bpy.types.Mesh:
    """Radius ``radius``, from y = 0 to y = 1 (scaled along Y to the capsule's length), open ends."""
    name = f"IngressReview.cylinder_{radius * 1000:.1f}mm"
    mesh = bpy.data.meshes.get(name)
    if mesh is not None:
        return mesh
    segs = 16
    verts = [(radius * np.cos(2 * np.pi * j / segs), y, radius * np.sin(2 * np.pi * j / segs))
             for y in (0.0, 1.0) for j in range(segs)]
    faces = [(j, (j + 1) % segs, segs + (j + 1) % segs, segs + j) for j in range(segs)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    for poly in mesh.polygons:
        poly.use_smooth = True
    mesh.update()
    return mesh


def _y_to(d: np.ndarray) -> np.ndarray:
    """(F, 4) quaternions (w, x, y, z) turning +Y onto the directions d (F, 3)."""
    n = np.linalg.norm(d, axis=1, keepdims=True)
    u = np.where(n > 1e-9, d / np.where(n > 1e-9, n, 1.0), np.array([0.0, 1.0, 0.0]))
    y = np.array([0.0, 1.0, 0.0])
    w = 1.0 + u @ y
    xyz = np.cross(y, u)
    q = np.concatenate([w[:, None], xyz], axis=1)
    flip = w < 1e-9  # pointing along -Y: half a turn about Z
    q[flip] = (0.0, 0.0, 0.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def key_object(ob: bpy.types.Object, channels: dict[str, np.ndarray], frame_start: int = 1) -> None:
    """Key ``ob``'s channels ({data path: (F, k) values}) on frames frame_start.. (linear).

    One keyframe_insert per channel makes the action and its F-curves on every Blender version;
    the values then go in with foreach_set.
    """
    for path in channels:
        ob.keyframe_insert(path, frame=frame_start)
    action = ob.animation_data.action
    action.name = ob.name
    for fc in compat.action_fcurves(action):
        values = channels[fc.data_path][:, fc.array_index]
        n = len(values)
        kp = fc.keyframe_points
        if n > len(kp):
            kp.add(n - len(kp))
        co = np.empty(2 * n, dtype=np.float32)
        co[0::2] = frame_start + np.arange(n)
        co[1::2] = values
        kp.foreach_set("co", co)
        kp.foreach_set("interpolation", np.ones(n, dtype=np.int32))  # LINEAR
        fc.update()


def find_body(scene: bpy.types.Scene, name: str = BODY_COLLECTION) -> bpy.types.Collection | None:
    for coll in scene.collection.children_recursive:
        if coll.get(TAG_BODY) == name:
            return coll
    return None


def remove_body(scene: bpy.types.Scene, name: str = BODY_COLLECTION) -> None:
    coll = find_body(scene, name)
    if coll is None:
        return
    for ob in list(coll.objects):
        action = ob.animation_data.action if ob.animation_data else None
        data = ob.data
        bpy.data.objects.remove(ob, do_unlink=True)
        if action is not None and action.users == 0:
            bpy.data.actions.remove(action)
        if isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)
        elif isinstance(data, bpy.types.Armature) and data.users == 0:
            bpy.data.armatures.remove(data)
    bpy.data.collections.remove(coll)


def build_body(scene: bpy.types.Scene, positions: np.ndarray, stature: float, *,
               joints: Sequence[str] | None = None, name: str = BODY_COLLECTION,
               frame_start: int = 1, offset: Sequence[float] = (0.0, 0.0, 0.0)) -> bpy.types.Collection:
    """The simple-volume body of a (F, J, 3) motion (metres, layout frame), keyed on frames
    frame_start.. ; replaces the scene's body of the same name.  Volumes whose joints the motion
    lacks are left out."""
    p = canonical_positions(positions, JOINTS if joints is None else joints) + np.asarray(offset, float)
    scale = scene.unit_settings.scale_length if scene.unit_settings.scale_length > 0 else 1.0
    p = p / scale
    remove_body(scene, name)
    coll = bpy.data.collections.new(name)
    coll[TAG_BODY] = name
    scene.collection.children.link(coll)
    for cap in body_volumes(p, stature / scale):
        if not (np.isfinite(cap.a).all() and np.isfinite(cap.b).all()):
            continue
        side = cap.name[-1] if cap.name[-2:] in ("_l", "_r") else "centre"
        mat = _material(side)
        ends = [("a", cap.a)] if np.allclose(cap.a, cap.b) else [("a", cap.a), ("b", cap.b)]
        for tag, pts in ends:
            ob = bpy.data.objects.new(f"{name}.{cap.name}.{tag}", _sphere_mesh(cap.radius))
            coll.objects.link(ob)
            if not ob.data.materials:
                ob.data.materials.append(mat)
            key_object(ob, {"location": pts}, frame_start)
        if len(ends) == 2:
            ob = bpy.data.objects.new(f"{name}.{cap.name}", _cylinder_mesh(cap.radius))
            coll.objects.link(ob)
            if not ob.data.materials:
                ob.data.materials.append(mat)
            ob.rotation_mode = "QUATERNION"
            d = cap.b - cap.a
            length = np.linalg.norm(d, axis=1)
            key_object(ob, {"location": cap.a, "rotation_quaternion": _y_to(d),
                            "scale": np.stack([np.ones_like(length), length, np.ones_like(length)], 1)},
                       frame_start)
    return coll


def _unused_name(name: str, ids) -> str:
    """``name``, or "name 2", "name 3" ... when another scene already uses it (never ".001")."""
    k, out = 1, name
    while ids.get(out) is not None:
        k += 1
        out = f"{name} {k}"
    return out


def build_rig(scene: bpy.types.Scene, positions: np.ndarray, stature: float, *,
              joints: Sequence[str] | None = None, name: str = BODY_COLLECTION, parts: str = "manikin",
              action_name: str | None = None, frame_start: int = 1) -> bpy.types.Collection:
    """The review rig of a (F, J, 3) motion (metres, layout frame): the manikin armature sized to the
    motion, its parts (manikin.PARTS) on its bones, the motion as one action keyed on frames
    frame_start.. ; in its own collection ``name`` (replacing the scene's body of that name).

    Raises ValueError (RigError, ManikinError) when the motion lacks a joint or has gaps: the
    caller falls back to build_body."""
    from ..core.body.manikin import ManikinError
    from . import rig_writer

    p = canonical_positions(positions, JOINTS if joints is None else joints)
    if not np.isfinite(p).all():
        raise ManikinError("the motion has missing joints or gaps: a rig cannot carry it")
    target = manikin_scene.motion_target(p, stature)
    remove_body(scene, name)
    coll = bpy.data.collections.new(_unused_name(name, bpy.data.collections))
    coll[TAG_BODY] = name
    scene.collection.children.link(coll)
    try:
        ob = manikin_scene.build_manikin(scene, name=_unused_name(name, bpy.data.objects), target=target,
                                         collection=coll, parts=parts)
        rig = rig_writer.rig_target(ob, stature)
        action = rig_writer.write_action(rig, p, _unused_name(action_name or name, bpy.data.actions),
                                         frame_start=frame_start)
        _key_soles(ob, action, p, target.stature, frame_start)
    except Exception:
        remove_body(scene, name)
        raise
    scale = scene.unit_settings.scale_length if scene.unit_settings.scale_length > 0 else 1.0
    ob.scale = (1.0 / scale,) * 3  # the rig is in metres
    return coll


def _key_soles(ob: bpy.types.Object, action: bpy.types.Action, p: np.ndarray, stature: float,
               frame_start: int) -> None:
    """Key a volumes rig's free sole bones (manikin.SOLE_BONES) heel to ball, in the motion's action."""
    from . import rig_writer

    bag = compat.fcurve_collection(action, ob.name)
    frames = frame_start + np.arange(p.shape[0], dtype=np.float32)
    for s in "lr":
        bone = manikin_scene.SOLE_BONES[f"foot_{s}"]
        if bone not in ob.pose.bones:
            continue
        heel, ball = sole_line(p[:, JOINTS.index(f"ankle_{s}")], p[:, JOINTS.index(f"toe_{s}")], stature)
        length = ob.data.bones[bone].length
        scale = np.linalg.norm(ball - heel, axis=1) / length
        for prop, values in (("location", heel), ("rotation_quaternion", _y_to(ball - heel)),
                             ("scale", np.stack([np.ones_like(scale), scale, np.ones_like(scale)], 1))):
            for i in range(values.shape[1]):
                fc = compat.new_fcurve(bag, f'pose.bones["{bone}"].{prop}', i, bone)
                co = np.empty(2 * len(frames), dtype=np.float32)
                co[0::2], co[1::2] = frames, values[:, i]
                rig_writer._set_keys(fc, co)


def body_names(scene: bpy.types.Scene) -> list[str]:
    """The review bodies (rigs or capsule sets) of a scene, by name."""
    return sorted({c[TAG_BODY] for c in scene.collection.children_recursive if c.get(TAG_BODY)})


def shown_body(scene: bpy.types.Scene) -> str | None:
    """The review body that renders (the first, if several do)."""
    for n in body_names(scene):
        coll = find_body(scene, n)
        if not coll.hide_render:
            return n
    return None


def show_body(scene: bpy.types.Scene, name: str) -> None:
    """Show one review body of the scene (viewport and render), hide the others, and put its events
    and worst-clearance frame on the timeline."""
    coll = find_body(scene, name)
    if coll is None:
        raise review.ReviewError(f"scene '{scene.name}' has no review body '{name}'")
    for other in body_names(scene):
        c = find_body(scene, other)
        c.hide_viewport = c.hide_render = other != name
    set_markers(scene, json.loads(coll.get(REVIEW_PROP, "{}")))


def set_markers(scene: bpy.types.Scene, marks: dict) -> None:
    """Replace the scene's event ("E1 ...") and worst-clearance markers by ``marks``:
    {"events": {event: scene frame}, "worst": [scene frame, mm]}."""
    for m in list(scene.timeline_markers):
        if m.name.startswith(WORST_MARKER) or (m.name[:1] == "E" and m.name[1:2].isdigit()):
            scene.timeline_markers.remove(m)
    for event, frame in marks.get("events", {}).items():
        scene.timeline_markers.new(marker_name(event), frame=int(frame))
    worst = marks.get("worst")
    if worst:
        scene.timeline_markers.new(f"{WORST_MARKER} {worst[1]:.0f} mm", frame=int(worst[0]))


def _marks(motion: review.ReviewMotion, first: int, last: int) -> dict:
    """The motion's events (0-based source frames first..last) and worst clearance, as scene frames."""
    from ..core.car.clearance import ClearanceError, clearance_table

    events = {e: 1 + int(round(f)) - first for e, f in motion.events.items()
              if f is not None and first <= f <= last}
    marks: dict = {"events": events}
    try:
        table = clearance_table(motion.positions[first:last + 1], motion.stature, motion.layout,
                                motion.joints)
        value, _volume, _part, i = table.worst()
        marks["worst"] = [1 + i, value * 1000.0]
    except (ClearanceError, ValueError):
        pass
    return marks


# ------------------------------------------------------------------------------------------------
# camera, light, render settings
# ------------------------------------------------------------------------------------------------

def place_camera(scene: bpy.types.Scene, points: np.ndarray, layout: Layout, settings: ClipSettings,
                 name: str | None = None) -> bpy.types.Object:
    """A camera of the chosen view that frames ``points`` (metres), made the scene camera (one
    camera per scene: "Ingress Review Camera <scene>")."""
    from mathutils import Matrix, Vector

    name = name or f"{CAMERA_NAME} {scene.name}"
    cam = bpy.data.objects.get(name)
    if cam is None or cam.type != "CAMERA":
        cam = bpy.data.objects.new(name, bpy.data.cameras.new(name))
    if cam.name not in scene.collection.objects:
        scene.collection.objects.link(cam)
    cam.data.lens = settings.lens
    cam.data.sensor_fit = "AUTO"
    cam.data.sensor_width = 36.0
    cam.data.clip_end = 100.0
    half = np.arctan(18.0 / settings.lens)
    aspect = settings.width / settings.height
    if aspect >= 1.0:
        fov_x, fov_y = 2 * half, 2 * np.arctan(np.tan(half) / aspect)
    else:
        fov_x, fov_y = 2 * np.arctan(np.tan(half) * aspect), 2 * half
    fit = review.fit_camera(points, review.view_direction(settings.view, layout), fov_x, fov_y)
    scale = scene.unit_settings.scale_length if scene.unit_settings.scale_length > 0 else 1.0
    loc = Vector(tuple(fit.location / scale))
    quat = Vector(tuple(fit.direction)).to_track_quat("-Z", "Y")
    cam.matrix_world = Matrix.Translation(loc) @ quat.to_matrix().to_4x4()
    scene.camera = cam
    return cam


def add_light(scene: bpy.types.Scene) -> None:
    sun = bpy.data.objects.get(LIGHT_NAME)
    if sun is None:
        data = bpy.data.lights.new(LIGHT_NAME, type="SUN")
        data.energy = 3.0
        sun = bpy.data.objects.new(LIGHT_NAME, data)
        sun.rotation_euler = (0.7, 0.2, 0.6)
    if sun.name not in scene.collection.objects:
        scene.collection.objects.link(sun)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("Ingress Review World")
    scene.world.color = (0.6, 0.62, 0.65)


def set_engine(scene: bpy.types.Scene, engine: str, samples: int) -> None:
    r = scene.render
    if engine == "WORKBENCH":
        r.engine = "BLENDER_WORKBENCH"
        scene.display.render_aa = "FXAA"
        shading = scene.display.shading
        shading.light = "STUDIO"
        shading.color_type = "MATERIAL"
        shading.show_shadows = False
        shading.show_cavity = False
        shading.background_type = "WORLD"
    elif engine == "EEVEE":
        r.engine = compat.EEVEE_ENGINE
        scene.eevee.taa_render_samples = samples
    else:
        r.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = samples
        scene.cycles.use_denoising = False


def set_stamp(scene: bpy.types.Scene) -> None:
    """Only the note line, in a size that reads at the clip's resolution."""
    r = scene.render
    for attr in dir(r):
        if attr.startswith("use_stamp_") and attr != "use_stamp_note":
            try:
                setattr(r, attr, False)
            except (AttributeError, TypeError):
                pass
    r.use_stamp = True
    r.use_stamp_note = True
    r.stamp_font_size = max(10, round(r.resolution_y * r.resolution_percentage / 100 / 30))
    r.stamp_foreground = (1.0, 1.0, 1.0, 1.0)
    r.stamp_background = (0.0, 0.0, 0.0, 0.65)


def _video_output(scene: bpy.types.Scene) -> None:
    settings = scene.render.image_settings
    compat.set_media_type(settings, "VIDEO")
    settings.file_format = "FFMPEG"
    ff = scene.render.ffmpeg
    ff.format = "MPEG4"
    ff.codec = "H264"
    ff.constant_rate_factor = "MEDIUM"
    ff.ffmpeg_preset = "REALTIME"
    ff.audio_codec = "NONE"


def _image_output(scene: bpy.types.Scene) -> None:
    settings = scene.render.image_settings
    compat.set_media_type(settings, "IMAGE")
    settings.file_format = "PNG"
    settings.color_mode = "RGB"


# ------------------------------------------------------------------------------------------------
# set up and render
# ------------------------------------------------------------------------------------------------

def clip_step(motion_fps: float, clip_fps: float) -> int | None:
    """Scene frames per clip frame when the clip's rate is a whole fraction of the motion's, else None."""
    ratio = motion_fps / clip_fps
    k = round(ratio)
    return k if k >= 1 and abs(ratio - k) < 1e-6 * ratio else None


def setup_review(scene: bpy.types.Scene, motion: review.ReviewMotion, settings: ClipSettings, *,
                 body_name: str = BODY_COLLECTION, action_name: str | None = None) -> list[str]:
    """Mock-up, body, camera, light, markers and render settings for a clip of ``motion``; the notes
    of the clip's frames.

    The body is keyed on every motion frame of the range at the motion's rate, and the clip's rate
    is the frame step used while rendering; with ``settings.frames``, or a clip rate that is not a
    whole fraction of the motion's, the keys are resampled at the clip's rate instead."""
    settings.check()
    end = motion.frames - 1 if settings.end is None else settings.end
    step = None if settings.frames is not None else clip_step(motion.fps, settings.fps)
    if step is not None:
        review.normalised_times(motion.frames, 1, settings.start, settings.end)  # checks the range
        positions = np.asarray(motion.positions[settings.start:end + 1], float)
        times = np.arange(settings.start, end + 1, step, dtype=float)
        scene_fps, first = motion.fps, settings.start
    else:
        if settings.frames is not None:
            times = review.normalised_times(motion.frames, settings.frames, settings.start, settings.end)
        else:
            times = review.clip_times(motion.frames, motion.fps, settings.fps, settings.start, settings.end)
        positions = positions_at(motion.positions, times)
        scene_fps, first, step = settings.fps, None, 1
    mockup_scene.build_mockup(scene, motion.layout)
    parts = "manikin" if settings.body == "manikin" else "volumes"
    try:
        coll = build_rig(scene, positions, motion.stature, joints=motion.joints, name=body_name, parts=parts,
                         action_name=action_name)
    except ValueError:  # RigError, ManikinError: free capsules carry it
        coll = build_body(scene, positions, motion.stature, joints=motion.joints, name=body_name)
    if first is not None:
        coll[REVIEW_PROP] = json.dumps(_marks(motion, first, end))
    else:  # resampled: the events at the nearest clip frame
        marks = {"events": {e: 1 + int(np.argmin(np.abs(times - f))) for e, f in motion.events.items()
                            if f is not None and times[0] <= f <= times[-1]}}
        coll[REVIEW_PROP] = json.dumps(marks)
    show_body(scene, body_name)
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = settings.width, settings.height, 100
    r.fps, r.fps_base = int(round(scene_fps)), round(scene_fps) / scene_fps
    scene.frame_start, scene.frame_end, scene.frame_step = 1, len(positions), 1
    scene[CLIP_PROP] = {"step": int(step), "fps": float(settings.fps)}
    joints_pts = positions.reshape(-1, 3)
    joints_pts = joints_pts[np.isfinite(joints_pts).all(1)]
    pad = 0.1 * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])  # body volumes
    frame_pts = np.concatenate([(joints_pts[:, None] + pad).reshape(-1, 3),
                                review.door_corners(motion.layout)])
    place_camera(scene, frame_pts, motion.layout, settings)
    add_light(scene)
    set_engine(scene, settings.engine, settings.samples)
    set_stamp(scene)
    notes = review.overlay_notes(times, motion.frames, motion.events, layout=motion.layout.name,
                                 what=motion.what, fps=motion.fps)
    settings.notes = notes
    return notes


def _clip_frames(scene: bpy.types.Scene) -> tuple[int, float | None]:
    """The scene's frame step while rendering and the clip's rate (None: the scene's own)."""
    clip = scene.get(CLIP_PROP)
    if not clip:
        return 1, None
    return max(int(clip.get("step", 1)), 1), float(clip["fps"]) if clip.get("fps") else None


def rendered_frames(scene: bpy.types.Scene) -> range:
    """The scene frames a clip of the scene shows (its range at the clip's frame step)."""
    step, _fps = _clip_frames(scene)
    return range(scene.frame_start, scene.frame_end + 1, step)


def _render_animation(scene: bpy.types.Scene, filepath: str, notes: Sequence[str],
                      progress: Progress | None) -> None:
    """Render the clip's frames to ``filepath``, stamping notes[k] on the k-th; the clip's frame step
    and rate are applied for the render only (the scene keeps the motion's rate)."""
    step, fps = _clip_frames(scene)
    frames = rendered_frames(scene)
    total = len(frames)

    def on_frame(sc, *_args) -> None:
        if sc != scene:
            return
        i = min(max((sc.frame_current - sc.frame_start) // step, 0), len(notes) - 1)
        sc.render.stamp_note_text = notes[i] if notes else ""

    def on_written(sc, *_args) -> None:
        if sc == scene and progress is not None:
            progress((sc.frame_current - sc.frame_start) // step + 1, total)

    r = scene.render
    kept = (scene.frame_step, r.fps, r.fps_base)
    scene.frame_step = step
    if fps is not None:
        r.fps, r.fps_base = int(round(fps)), round(fps) / fps
    r.filepath = filepath
    r.use_file_extension = False
    bpy.app.handlers.frame_change_pre.append(on_frame)
    bpy.app.handlers.render_write.append(on_written)
    try:
        with bpy.context.temp_override(scene=scene):
            bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        bpy.app.handlers.frame_change_pre.remove(on_frame)
        bpy.app.handlers.render_write.remove(on_written)
        scene.frame_step, r.fps, r.fps_base = kept


def render_clip(scene: bpy.types.Scene, out: str, notes: Sequence[str],
                progress: Progress | None = None) -> str:
    """Render the scene's frame range as an H.264 MP4 at ``out`` (temporary name, then renamed)."""
    if not bpy.app.build_options.codec_ffmpeg:
        raise RenderError(f"{out}: this Blender has no FFmpeg, so it cannot write MP4")
    out = os.path.abspath(out)
    _video_output(scene)
    with replacing(out, ".mp4") as tmp:  # the one atomic write (core.atomic)
        _render_animation(scene, tmp, notes, progress)
        if not os.path.isfile(tmp) or os.path.getsize(tmp) == 0:
            raise RenderError(f"{out}: Blender wrote no video")
    return out


def render_stills(scene: bpy.types.Scene, folder: str, notes: Sequence[str],
                  progress: Progress | None = None) -> list[str]:
    """Render the frame range as PNGs ``folder/frame_0001.png`` ...; their paths in order."""
    _image_output(scene)
    _render_animation(scene, os.path.join(folder, "frame_####.png"), notes, progress)
    scene.render.use_file_extension = True
    paths = [os.path.join(folder, f"frame_{f:04d}.png") for f in rendered_frames(scene)]
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing:
        raise RenderError(f"{missing[0]}: Blender did not write this frame")
    return paths


def _read_png(path: str) -> np.ndarray:
    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
        return px.reshape(h, w, 4)
    finally:
        bpy.data.images.remove(img)


def encode_images(paths: Sequence[str], fps: float, out: str, progress: Progress | None = None) -> str:
    """Encode PNG frames (all the same size) into an H.264 MP4 through the sequencer."""
    first = bpy.data.images.load(paths[0], check_existing=False)
    w, h = first.size
    bpy.data.images.remove(first)
    scene = bpy.data.scenes.new("Ingress Encode")
    try:
        se = scene.sequence_editor_create()
        strips = compat.sequencer_strips(se)
        strip = strips.new_image(name="frames", filepath=paths[0], channel=1, frame_start=1)
        for p in paths[1:]:
            strip.elements.append(os.path.basename(p))
        r = scene.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = w, h, 100
        r.fps, r.fps_base = int(round(fps)), round(fps) / fps
        scene.frame_start, scene.frame_end = 1, len(paths)
        r.use_stamp = False
        r.use_sequencer = True
        return render_clip(scene, out, [], progress)
    finally:
        bpy.data.scenes.remove(scene)


def render_side_by_side(motions: Sequence[review.ReviewMotion], settings: ClipSettings, out: str,
                        progress: Progress | None = None) -> str:
    """Two (or more) motions next to each other, in sync on normalised time, as one MP4.

    Each panel is width / n wide; both play over the same number of frames (the longest motion's
    duration at the clip's fps), so events at the same normalised time line up.
    """
    n = len(motions)
    if n < 2:
        raise review.ReviewError("a side-by-side clip needs two motions")
    panel_w = ((settings.width - 2 * (n - 1)) // n) // 2 * 2
    span = max(((m.frames - 1 if settings.end is None else settings.end) - settings.start) / m.fps
               for m in motions)
    frames = settings.frames or max(int(round(span * settings.fps)) + 1, 2)
    work = tempfile.mkdtemp(prefix="ingress_sbs_")
    total = frames * (n + 1)
    done = [0]

    def step(k: int, _total: int) -> None:
        if progress is not None:
            progress(done[0] + k, total)

    try:
        panels = []
        for i, m in enumerate(motions):
            scene = bpy.data.scenes.new(f"Ingress Side {i + 1}")
            try:
                s = dataclasses.replace(settings, width=panel_w, frames=frames, notes=[])
                notes = setup_review(scene, m, s, body_name=f"{BODY_COLLECTION} {i + 1}")
                folder = os.path.join(work, f"panel{i}")
                os.makedirs(folder)
                panels.append(render_stills(scene, folder, notes, step))
                done[0] += frames
            finally:
                _remove_scene(scene)
        composed = os.path.join(work, "composed")
        os.makedirs(composed)
        from ..core.plot.map_raster import write_png

        paths = []
        for f in range(frames):
            imgs = [_read_png(p[f]) for p in panels]  # rows bottom-first, like core.plot.map_raster images
            sep = np.ones((settings.height, 2, 4), dtype=np.float32)
            row = [imgs[0]]
            for img in imgs[1:]:
                row += [sep, img]
            path = os.path.join(composed, f"frame_{f + 1:04d}.png")
            write_png(path, np.concatenate(row, axis=1))
            paths.append(path)
        return encode_images(paths, settings.fps, out, lambda k, t: step(k, t))
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _remove_scene(scene: bpy.types.Scene) -> None:
    """Remove a scene made for rendering, with the collections and objects only it used."""
    objects = set(scene.objects)
    collections = set(scene.collection.children_recursive)
    bpy.data.scenes.remove(scene)
    for coll in collections:
        if coll.users == 0:
            bpy.data.collections.remove(coll)
    for ob in objects:
        if ob.users == 0:
            action = ob.animation_data.action if ob.animation_data else None
            bpy.data.objects.remove(ob)
            if action is not None and action.users == 0:
                bpy.data.actions.remove(action)

