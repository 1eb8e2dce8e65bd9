"""The map pick's modal, driven headless with stand-in events, areas and regions (real bpy, real
scene, real map): a vanished area, a workspace switch, an editor change, Quad View, the redo panel and
sidebar over the map, a drawing error, an exception in modal(), the drag coalesced into a preview and
the full motion on release, and draw() with gpu / blf recorded."""

from __future__ import annotations

from pathlib import Path

import bpy
import pytest
from _live_standins import BLF, GPU, Region, Screen, Workspace, context, event, quad_view, view3d

from ingress_addon.blender import compat, map_model, ops_map, ops_synthesis
from ingress_addon.core.plot import map_overlay, map_raster

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
TRAIN = ["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
         "car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1"]


@pytest.fixture
def mmap():
    from ingress_addon.blender import library_import

    library_import.import_motions(bpy.context.scene, [str(CLIPS / f"{s}.bvh") for s in TRAIN])
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    ops_synthesis.settings(bpy.context.scene).live = False
    yield map_model.load_map(bpy.context.scene)
    ops_map._draw.update(session=None, handler=None)


@pytest.fixture
def deferred(monkeypatch):
    """The live channel as in the Blender window (timers), with a clock the test moves."""
    clock = [100.0]
    monkeypatch.setattr(ops_synthesis.LIVE, "deferred", True)
    monkeypatch.setattr(ops_synthesis.LIVE, "clock", lambda: clock[0])
    yield clock
    ops_synthesis.LIVE.cancel()


def start(mmap, area, screen=None, workspaces=None):
    ws = Workspace("Layout")
    screen = screen or Screen([area])
    ctx = context(area, screen, ws)
    image = map_raster.render_motion_map(mmap, 64)
    session = ops_map.PickSession(ctx, image, workspaces=lambda: workspaces or [ws])
    ops_map._draw["session"] = session
    ws.status_text_set(ops_map.STATUS)
    return session, ctx, ws


def centre_of_square(session, area):
    region = ops_map._window_region(area)
    sq, _ = session.square(area, region)
    return region.x + sq[0] + sq[2] / 2, region.y + sq[1] + sq[2] / 2, sq


def test_click_and_drag_set_the_point(mmap):
    area = view3d()
    session, ctx, _ = start(mmap, area)
    x, y, sq = centre_of_square(session, area)
    assert session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y)) == {"RUNNING_MODAL"}
    assert map_model.get_point(ctx.scene) == pytest.approx(session.frame.from_unit(0.5, 0.5), abs=1e-5)
    assert session.modal(ctx, event("MOUSEMOVE", "NOTHING", x + sq[2] / 4, y)) == {"RUNNING_MODAL"}
    assert map_model.get_point(ctx.scene) == pytest.approx(session.frame.from_unit(0.75, 0.5), abs=1e-5)
    assert session.modal(ctx, event("LEFTMOUSE", "RELEASE", x, y)) == {"RUNNING_MODAL"}
    assert session.modal(ctx, event("MOUSEMOVE", "NOTHING", x, y)) == {"PASS_THROUGH"}  # not dragging
    assert session.modal(ctx, event("RET")) == {"FINISHED"}
    assert ops_map._draw["session"] is None


@pytest.mark.parametrize("change", ["workspace", "closed", "editor", "maximised"])
def test_pick_ends_when_its_area_is_no_longer_shown(mmap, change):
    """After a workspace switch, a closed area, an editor-type change or Ctrl+Space the pick must not
    keep swallowing clicks for a map nobody sees, nor touch the old area (freed memory)."""
    area = view3d()
    session, ctx, ws = start(mmap, area)
    x, y, _ = centre_of_square(session, area)
    before = map_model.get_point(ctx.scene)
    if change == "workspace":
        ctx.screen, ctx.workspace = Screen([view3d()]), Workspace("Animation")
    elif change == "closed":
        ctx.screen.areas.remove(area)
    elif change == "editor":
        area.type = "IMAGE_EDITOR"
    else:  # Ctrl+Space: a temporary screen with a copy of the area
        ctx.screen = Screen([view3d()])
    redraws = area.redraws
    result = session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y))
    assert result == {"FINISHED", "PASS_THROUGH"}  # the click goes on to whatever is there now
    assert map_model.get_point(ctx.scene) == before
    assert ops_map._draw["session"] is None
    assert ws.showing is None  # the status text cleared on the workspace that set it
    if change != "editor":
        assert area.redraws == redraws  # the vanished area is never touched


def test_clicks_on_the_redo_panel_and_sidebar_pass_through(mmap):
    hud = (40, 0, 300, 200)  # the redo panel, bottom left, where the map used to be
    area = view3d(hud=hud, sidebar=250)
    session, ctx, _ = start(mmap, area)
    before = map_model.get_point(ctx.scene)
    x, y, sq = centre_of_square(session, area)
    occupied = ops_map.occupied_rects(area, area.regions[0])
    assert len(occupied) == 3
    for r in occupied:  # the square is clear of toolbar, redo panel and sidebar
        assert not (sq[0] < r[2] and r[0] < sq[0] + sq[2] and sq[1] < r[3] and r[1] < sq[1] + sq[2])
    for px, py in [(100, 100), (1000 - 100, 400)]:  # on the redo panel, on the sidebar
        assert session.modal(ctx, event("LEFTMOUSE", "PRESS", px, py)) == {"PASS_THROUGH"}
        assert session.modal(ctx, event("RIGHTMOUSE", "PRESS", px, py)) == {"PASS_THROUGH"}
    assert map_model.get_point(ctx.scene) == before
    assert session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y)) == {"RUNNING_MODAL"}
    assert map_model.get_point(ctx.scene) != before


def test_quad_view_draws_and_picks_in_the_bottom_left_quadrant_only(mmap):
    area = quad_view()
    session, ctx, _ = start(mmap, area)
    bottom_left = area.regions[2]
    assert ops_map._window_region(area) is bottom_left
    x, y, sq = centre_of_square(session, area)
    assert bottom_left.y <= y < bottom_left.y + bottom_left.height
    before = map_model.get_point(ctx.scene)
    top_left = area.regions[0]  # same spot in the first-listed (top-left) quadrant
    assert session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y + top_left.y)) == {"PASS_THROUGH"}
    assert map_model.get_point(ctx.scene) == before
    assert session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y)) == {"RUNNING_MODAL"}
    gpu, blf = GPU(), BLF()
    for region in area.regions:
        drawn = session.draw(area, region, ctx.scene, gpu=gpu, blf=blf, batch_for_shader=gpu.batch_for_shader)
        assert drawn == (region is bottom_left)
    assert sum(1 for e in gpu.log if e[0] == "from_builtin" and e[1] == "IMAGE") == 1


def test_draw_records_shaders_uniforms_and_restores_blend(mmap):
    area = view3d()
    session, ctx, _ = start(mmap, area)
    region = area.regions[0]
    gpu, blf = GPU(blend="MULTIPLY"), BLF()
    assert session.draw(area, region, ctx.scene, gpu=gpu, blf=blf, batch_for_shader=gpu.batch_for_shader)
    names = [e[1] for e in gpu.log if e[0] == "from_builtin"]
    assert names == ["IMAGE", "POLYLINE_UNIFORM_COLOR"]  # the 4.x / 5.x built-in names
    tex = next(e for e in gpu.log if e[0] == "GPUTexture")
    assert tex[1] == (64, session.image.rgba.shape[0]) and tex[2] == "RGBA16F"
    assert ("uniform_sampler", "IMAGE", "image", ("texture", tex[1])) in gpu.log
    floats = {e[2] for e in gpu.log if e[0] == "uniform_float"}
    assert floats == {"viewportSize", "lineWidth", "color"}
    vp = next(e for e in gpu.log if e[0] == "uniform_float" and e[2] == "viewportSize")
    assert vp[3] == (region.width, region.height)
    blends = [e[1] for e in gpu.log if e[0] == "blend_set"]
    assert blends == ["ALPHA", "MULTIPLY"] and gpu.blend == "MULTIPLY"  # the caller's state restored
    p = map_model.get_point(ctx.scene)
    assert any(e[0] == "draw" and f"({p[0]:.2f}, {p[1]:.2f})" in e[2] for e in blf.log)
    # the texture is made once, not on every redraw
    session.draw(area, region, ctx.scene, gpu=gpu, blf=blf, batch_for_shader=gpu.batch_for_shader)
    assert sum(1 for e in gpu.log if e[0] == "GPUTexture") == 1


def test_drawing_error_ends_the_pick_at_the_next_event(mmap):
    area = view3d()
    session, ctx, ws = start(mmap, area)
    gpu = GPU(blend="NONE", fail_on="POLYLINE_UNIFORM_COLOR")
    assert not ops_map.draw_guarded(session, area, area.regions[0], ctx.scene, gpu=gpu, blf=BLF(),
                                    batch_for_shader=gpu.batch_for_shader)
    assert gpu.blend == "NONE"  # restored even though drawing failed half-way
    assert session.failed
    x, y, _ = centre_of_square(session, area)
    assert session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y)) == {"FINISHED", "PASS_THROUGH"}
    assert ops_map._draw["session"] is None and ws.showing is None


def test_exception_in_modal_cleans_up(mmap):
    area = view3d()
    session, ctx, ws = start(mmap, area)
    broken = event("LEFTMOUSE", "PRESS")
    del broken.mouse_x  # an event without coordinates: _modal raises
    assert session.modal(ctx, broken) == {"CANCELLED"}
    assert ops_map._draw["session"] is None and ws.showing is None


def test_unregister_during_a_pick_clears_it(mmap):
    area = view3d()
    session, ctx, ws = start(mmap, area)
    ops_map.unregister_extra()
    assert ops_map._draw == {"handler": None, "session": None} and session.ended and ws.showing is None


def test_drag_is_coalesced_preview_then_full_on_release(mmap, deferred, monkeypatch):
    """Mouse steps only record the point; the timer previews the latest one; release writes the full
    motion.  Before, every step ran a full synthesis and F-curve rewrite."""
    scene = bpy.context.scene
    ops_synthesis.settings(scene).live = True
    runs = []
    real = ops_synthesis.synthesize_scene

    def counting(scene, point=None, name=None, preview=False):
        runs.append((point, preview))
        return real(scene, point, name, preview)

    monkeypatch.setattr(ops_synthesis, "synthesize_scene", counting)
    area = view3d()
    session, ctx, _ = start(mmap, area)
    x, y, sq = centre_of_square(session, area)
    session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y))
    for k in range(1, 6):
        session.modal(ctx, event("MOUSEMOVE", "NOTHING", x + k * sq[2] / 20, y))
    assert runs == [] and bpy.app.timers.is_registered(ops_synthesis.LIVE._tick)
    latest = map_model.get_point(scene)
    assert ops_synthesis.LIVE.tick() == ops_synthesis.LIVE.settle  # the timer fires: a preview
    assert runs == [(pytest.approx(latest), True)]
    action = bpy.data.actions[ops_synthesis.settings(scene).last_action]
    assert action["ingress_preview"]
    fc = compat.action_fcurves(action)[0]
    keys = [k.co[0] for k in fc.keyframe_points]
    assert keys == list(ops_synthesis.preview_rows(scene.frame_end) + 1.0)  # every 3rd and the last
    session.modal(ctx, event("LEFTMOUSE", "RELEASE", x, y))
    assert runs[-1] == (pytest.approx(latest), False) and len(runs) == 2
    assert not action["ingress_preview"] and len(fc.keyframe_points) == scene.frame_end > len(keys)
    assert not bpy.app.timers.is_registered(ops_synthesis.LIVE._tick)


def test_resting_point_gets_full_quality_after_settle(mmap, deferred):
    scene = bpy.context.scene
    ops_synthesis.settings(scene).live = True
    map_model.set_point(scene, tuple(mmap.latent[0]))  # e.g. a drag on the Point field
    live = ops_synthesis.LIVE
    assert live.tick() == live.settle and live.runs[-1][1] is True
    deferred[0] += live.settle / 2
    assert 0 < live.tick() <= live.settle / 2  # still too soon
    deferred[0] += live.settle
    assert live.tick() is None and live.runs[-1] == (pytest.approx(tuple(mmap.latent[0])), False)
    action = bpy.data.actions[ops_synthesis.settings(scene).last_action]
    assert not action["ingress_preview"]


def test_file_load_and_unregister_stop_the_live_timer(mmap, deferred):
    ops_synthesis.settings(bpy.context.scene).live = True
    map_model.set_point(bpy.context.scene, tuple(mmap.latent[1]))
    assert bpy.app.timers.is_registered(ops_synthesis.LIVE._tick)
    bpy.ops.wm.read_homefile(app_template="")  # load_pre: the scene it would write to goes
    assert not bpy.app.timers.is_registered(ops_synthesis.LIVE._tick) and not ops_synthesis.LIVE.busy


def test_region_geometry_helpers():
    area = view3d(hud=(40, 0, 300, 200), sidebar=250)
    main = area.regions[0]
    rects = ops_map.occupied_rects(area, main)
    assert (0, 0, 40, 800) in rects and (40, 0, 340, 200) in rects and (750, 0, 1000, 800) in rects
    # a region that does not overlap the main one (no region overlap) is not in the way
    beside = view3d()
    beside.regions.append(Region("UI", 1000, 0, 250, 800))
    assert (1000, 0, 1250, 800) not in ops_map.occupied_rects(beside, beside.regions[0])
    assert map_overlay.in_rects(100, 100, rects)


def test_unregistering_the_addon_mid_drag_leaves_nothing_running(mmap, deferred):
    """Disabling the add-on during a pick with a live update pending: no timer, no handler, no
    drawing, no status text left behind."""
    import ingress_addon
    from ingress_addon.blender import ops_predict

    ops_synthesis.settings(bpy.context.scene).live = True
    area = view3d()
    session, ctx, ws = start(mmap, area)
    x, y, _ = centre_of_square(session, area)
    session.modal(ctx, event("LEFTMOUSE", "PRESS", x, y))
    assert bpy.app.timers.is_registered(ops_synthesis.LIVE._tick)
    handlers = [(h, fn) for h, fn in ops_synthesis._HANDLERS]
    assert all(fn in h for h, fn in handlers)
    ingress_addon.unregister()
    try:
        assert not bpy.app.timers.is_registered(ops_synthesis.LIVE._tick)
        assert not bpy.app.timers.is_registered(ops_predict.LIVE._tick)
        assert not any(fn in h for h, fn in handlers)
        assert ops_map._draw == {"handler": None, "session": None} and ws.showing is None
        assert not hasattr(bpy.types.Scene, "ingress")
    finally:
        ingress_addon.register()
