"""The interactive training's modal (TrainSession) driven headless with a recording window manager,
stand-in workspaces, screens and events, and a real worker thread: timer removed, no stuck cursor,
Esc only over the sidebar, the status text cleared on the workspace that set it, cancel() and
unregister releasing everything (BLAS limit included); and Train Map not re-run by redo."""

from __future__ import annotations

import time
from pathlib import Path

import bpy
import pytest
from _live_standins import Screen, Window, WindowManager, Workspace, context, event, view3d

from ingress_addon.blender import map_model, ops_train
from ingress_addon.core.map import blas

pytestmark = pytest.mark.usefixtures("addon")
CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
TRAIN = ["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
         "car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1"]


@pytest.fixture
def motions():
    from ingress_addon.blender import library_import

    library_import.import_motions(bpy.context.scene, [str(CLIPS / f"{s}.bvh") for s in TRAIN])
    yield
    ops_train.unregister_extra()  # whatever a failed test left running


def blas_threads() -> list[int]:
    return [int(get()) for get, _ in blas._openblas_controls()]


def start(max_iters: int = 400):
    win = Window()
    wm = WindowManager(win)
    layout, anim = Workspace("Layout"), Workspace("Animation")
    area = view3d(sidebar=250)
    ctx = context(area, Screen([area]), layout, wm, win)
    job = ops_train.TrainJob(bpy.context.scene, max_iters=max_iters)
    session = ops_train.TrainSession(ctx, job, workspaces=lambda: [layout, anim])
    session.begin(ctx)
    return session, ctx, wm, layout, anim


def run_to_end(session, ctx, limit: float = 120.0):
    t_end = time.monotonic() + limit  # a bound on waiting for the worker, not a timing assertion
    while time.monotonic() < t_end:
        result, report = session.modal(ctx, event("TIMER", "NOTHING"))
        if report is not None:
            return result, report
        time.sleep(0.02)
    raise AssertionError("training did not finish")


def test_finished_training_releases_everything_and_pushes_one_undo_step(motions):
    before_blas = blas_threads()
    bpy.ops.ed.undo_push(message="imported")
    session, ctx, wm, layout, anim = start()
    assert len(wm.timers) == 1 and ops_train.current_job() is session.job
    assert layout.showing.startswith("Training map")
    ctx.workspace = anim  # the user switches tabs while it trains
    wm.active = Window()  # and another window gets the focus
    result, (level, msg) = run_to_end(session, ctx)
    assert result == {"FINISHED"} and level in {"INFO", "WARNING"} and "Map trained" in msg
    assert wm.timers == [] and len(wm.removed) == 1
    assert layout.showing is None  # cleared where it was set, though another tab is current
    assert anim.status == []  # never written on the tab that did not start it
    assert ctx.window.cursor == "DEFAULT"  # no progress cursor left on the starting window
    assert ops_train.current_job() is None and ops_train._state["session"] is None
    assert not session.job.blas_limited and blas_threads() == before_blas
    assert map_model.has_map(bpy.context.scene)
    bpy.ops.ed.undo()  # the stored map is its own undo step
    assert not map_model.has_map(bpy.context.scene)


def test_esc_cancels_only_over_the_sidebar_and_not_during_playback(motions):
    session, ctx, wm, layout, _ = start(max_iters=5000)
    job = session.job
    try:
        main_region = ctx.area.regions[0]
        sidebar = next(r for r in ctx.area.regions if r.type == "UI")
        assert session.modal(ctx, event("ESC", "PRESS", 300, 300))[0] == {"PASS_THROUGH"}
        assert not job.cancel_event.is_set()
        ctx.screen.is_animation_playing = True
        over = (sidebar.x + 10, sidebar.y + 10)
        assert main_region.width > over[0]  # the sidebar overlaps the main region here
        assert session.modal(ctx, event("ESC", "PRESS", *over))[0] == {"PASS_THROUGH"}
        assert not job.cancel_event.is_set()  # Esc stops playback, not the training
        ctx.screen.is_animation_playing = False
        assert session.modal(ctx, event("ESC", "PRESS", *over))[0] == {"RUNNING_MODAL"}
        assert job.cancel_event.is_set() and layout.showing.startswith("Cancelling")
        result, (level, msg) = run_to_end(session, ctx)
        assert result == {"CANCELLED"} and "cancelled" in msg
        assert not map_model.has_map(bpy.context.scene)
    finally:
        session.end(ctx)


def test_cancel_releases_timer_status_worker_and_blas(motions):
    """cancel() (file load, window closed) while the worker runs."""
    before_blas = blas_threads()
    session, ctx, wm, layout, _ = start(max_iters=5000)
    job = session.job
    t_end = time.monotonic() + 60
    while job.iteration == 0 and time.monotonic() < t_end:  # wait until it is inside the fit
        session.modal(ctx, event("TIMER", "NOTHING"))
        time.sleep(0.01)
    assert job.blas_limited or job.outcome is not None
    session.end(ctx)  # what INGRESS_OT_train_map.cancel() does
    assert wm.timers == [] and layout.showing is None
    assert job.thread is None or not job.thread.is_alive()
    assert not job.blas_limited and blas_threads() == before_blas
    assert ops_train.current_job() is None and not map_model.has_map(bpy.context.scene)


def test_unregister_while_a_job_runs(motions):
    before_blas = blas_threads()
    session, ctx, wm, layout, _ = start(max_iters=5000)
    job = session.job
    ops_train.unregister_extra()  # disabling the add-on mid-training
    assert wm.timers == [] and layout.showing is None
    assert job.thread is None or not job.thread.is_alive()
    assert not job.blas_limited and blas_threads() == before_blas
    assert ops_train._state == {"job": None, "session": None}


def test_exception_in_modal_ends_the_session(motions):
    session, ctx, wm, layout, _ = start(max_iters=5000)
    ctx.screen = None  # _redraw_panels copes; make poll() raise instead
    session.job.poll = lambda: (_ for _ in ()).throw(RuntimeError("boom"))
    result, (level, msg) = session.modal(ctx, event("TIMER", "NOTHING"))
    assert result == {"CANCELLED"} and level == "ERROR" and "boom" in msg
    assert wm.timers == [] and layout.showing is None and ops_train.current_job() is None
    assert not session.job.blas_limited


def test_train_map_is_not_redone_or_repeated(motions):
    """No REGISTER / UNDO: the Adjust Last Operation panel and Repeat Last would re-run execute(),
    a fit on the main thread with the window frozen.  Undo still works (the job pushes the step)."""
    # what Blender read at registration: REGISTER puts it in the redo/repeat list, UNDO shows the panel
    flags = bpy.ops.ingress.train_map.bl_options  # the flags of the registered operator type
    assert "REGISTER" not in flags and "UNDO" not in flags
    assert {"REGISTER", "UNDO"} <= bpy.ops.ingress.synthesize.bl_options  # (the check can see flags)
    bpy.ops.ed.undo_push(message="imported")
    assert bpy.ops.ingress.train_map("EXEC_DEFAULT", True) == {"FINISHED"}
    assert map_model.has_map(bpy.context.scene)
    bpy.ops.ed.undo()  # exactly one step: one undo is back before the training
    assert not map_model.has_map(bpy.context.scene)
    bpy.ops.ed.redo()
    assert map_model.has_map(bpy.context.scene)
