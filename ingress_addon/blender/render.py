"""Review clips: a motion on the simple-volume body in the mock-up, filmed and written as H.264 MP4.

The body is the one the clearance numbers are measured on (core.body capsules): one cylinder and
two end spheres per capsule, keyed per clip frame, so any motion (captured, from the library, or
synthesised) plays without a rig.  The overlay text is Blender's render stamp (the note line,
set per frame by a frame-change handler while rendering), because viewport overlays do not render
headless.  Workbench by default; EEVEE and Cycles on request.  Files are written under a temporary
name and renamed when complete.

Side-by-side clips render each motion on the same number of frames (normalised time), put the
frame pairs together with numpy, and encode the pairs through the sequencer with Blender's FFmpeg.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..core import review
from ..core.body import body_volumes
from ..core.clearance import canonical_positions
from ..core.layout import Layout
from ..core.skeleton import JOINTS
from . import compat, mockup_scene
from .library import action_fcurves

BODY_COLLECTION = "Ingress Review Body"
TAG_BODY = "ingress_review_body"
CAMERA_NAME = "Ingress Review Camera"
LIGHT_NAME = "Ingress Review Sun"
ENGINES = ("WORKBENCH", "EEVEE", "CYCLES")
BODIES = ("manikin", "volumes")
"""What plays the motion: the manikin (blender.manikin: an armature with body meshes, the motion
fitted onto its bones) or the simple volumes clearance is measured on (exactly the joint positions)."""
BODY_COLOURS = {
    "centre": (0.86, 0.70, 0.55, 1.0),
    "l": (0.90, 0.50, 0.30, 1.0),
    "r": (0.35, 0.60, 0.85, 1.0),
}
"""Trunk and head; left limbs warm, right limbs cool, so the two sides read apart."""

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
    """One of BODIES; a motion the manikin cannot carry (missing joints) falls back to the volumes."""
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
    name = f"IngressReview.body_{key}"
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = BODY_COLOURS[key]
    return mat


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
    action.name = f"IngressReview.{ob.name}"
    for fc in action_fcurves(action):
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
        bpy.data.objects.remove(ob, do_unlink=True)
        if action is not None and action.users == 0:
            bpy.data.actions.remove(action)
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

def setup_review(scene: bpy.types.Scene, motion: review.ReviewMotion, settings: ClipSettings, *,
                 body_name: str = BODY_COLLECTION) -> list[str]:
    """Mock-up, body, camera, light and render settings for a clip of ``motion``; the per-frame notes."""
    settings.check()
    if settings.frames is not None:
        times = review.normalised_times(motion.frames, settings.frames, settings.start, settings.end)
    else:
        times = review.clip_times(motion.frames, motion.fps, settings.fps, settings.start, settings.end)
    positions = review.resample(motion.positions, times)
    mockup_scene.build_mockup(scene, motion.layout)
    build_body(scene, positions, motion.stature, joints=motion.joints, name=body_name)
    if settings.body == "manikin" and set(JOINTS) <= set(motion.joints):
        resampled = dataclasses.replace(motion, positions=canonical_positions(positions, motion.joints),
                                        joints=JOINTS)
        try:
            add_manikin(scene, resampled, f"{body_name} manikin")
        except ValueError:  # RigError, ManikinError: the volumes carry it
            pass
        else:
            volumes = find_body(scene, body_name)
            volumes.hide_viewport = volumes.hide_render = True
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = settings.width, settings.height, 100
    r.fps, r.fps_base = int(round(settings.fps)), round(settings.fps) / settings.fps
    scene.frame_start, scene.frame_end, scene.frame_step = 1, len(times), 1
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


def _temp_beside(path: str, suffix: str) -> str:
    folder, name = os.path.split(os.path.abspath(path))
    return os.path.join(folder, f".{os.path.splitext(name)[0]}.{uuid.uuid4().hex[:8]}{suffix}")


def _render_animation(scene: bpy.types.Scene, filepath: str, notes: Sequence[str],
                      progress: Progress | None) -> None:
    """Render scene.frame_start..frame_end to ``filepath``, stamping notes[frame - 1] on each frame."""
    total = scene.frame_end - scene.frame_start + 1

    def on_frame(sc, *_args) -> None:
        if sc != scene:
            return
        i = min(max(sc.frame_current - 1, 0), len(notes) - 1)  # notes[0] is frame 1
        sc.render.stamp_note_text = notes[i] if notes else ""

    def on_written(sc, *_args) -> None:
        if sc == scene and progress is not None:
            progress(sc.frame_current - sc.frame_start + 1, total)

    scene.render.filepath = filepath
    scene.render.use_file_extension = False
    bpy.app.handlers.frame_change_pre.append(on_frame)
    bpy.app.handlers.render_write.append(on_written)
    try:
        with bpy.context.temp_override(scene=scene):
            bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        bpy.app.handlers.frame_change_pre.remove(on_frame)
        bpy.app.handlers.render_write.remove(on_written)


def render_clip(scene: bpy.types.Scene, out: str, notes: Sequence[str],
                progress: Progress | None = None) -> str:
    """Render the scene's frame range as an H.264 MP4 at ``out`` (temporary name, then renamed)."""
    if not bpy.app.build_options.codec_ffmpeg:
        raise RenderError(f"{out}: this Blender has no FFmpeg, so it cannot write MP4")
    out = os.path.abspath(out)
    tmp = _temp_beside(out, ".mp4")
    _video_output(scene)
    try:
        _render_animation(scene, tmp, notes, progress)
        if not os.path.isfile(tmp) or os.path.getsize(tmp) == 0:
            raise RenderError(f"{out}: Blender wrote no video")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def render_stills(scene: bpy.types.Scene, folder: str, notes: Sequence[str],
                  progress: Progress | None = None) -> list[str]:
    """Render the frame range as PNGs ``folder/frame_0001.png`` ...; their paths in order."""
    _image_output(scene)
    _render_animation(scene, os.path.join(folder, "frame_####.png"), notes, progress)
    scene.render.use_file_extension = True
    frames = range(scene.frame_start, scene.frame_end + 1)
    paths = [os.path.join(folder, f"frame_{f:04d}.png") for f in frames]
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
        from ..core.map_raster import write_png

        paths = []
        for f in range(frames):
            imgs = [_read_png(p[f]) for p in panels]  # rows bottom-first, like core.map_raster images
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


def add_manikin(scene: bpy.types.Scene, motion: review.ReviewMotion, name: str, *, sex: str = "male",
                percentile: float | None = 50.0) -> bpy.types.Collection:
    """The manikin (blender.manikin: an armature with body meshes) of the motion's stature, with the
    motion as its action, in its own collection ``name`` of this scene (issue 10's builder puts
    every manikin in one shared collection; a review scene shows only its own)."""
    from . import manikin as manikin_scene
    from . import rig_writer

    ob = manikin_scene.build_manikin(scene, motion.stature, sex, percentile, name=name)
    rig = rig_writer.rig_target(ob, motion.stature)
    rig_writer.write_action(rig, motion.positions, f"{name} motion")
    coll = bpy.data.collections.get(name) or bpy.data.collections.new(name)
    coll[TAG_BODY] = name
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    shared = bpy.data.collections.get(manikin_scene.COLLECTION)
    for o in [ob, *ob.children]:
        if shared is not None and o.name in shared.objects:
            shared.objects.unlink(o)
        if o.name not in coll.objects:
            coll.objects.link(o)
    if shared is not None and len(shared.objects) == 0:
        if shared.name in scene.collection.children:
            scene.collection.children.unlink(shared)
        if shared.users == 0:
            bpy.data.collections.remove(shared)
    return coll
