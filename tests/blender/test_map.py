"""The motion map in real Blender: training (synchronous in background mode, and the worker-thread
job the interactive operator runs), storage in the .blend, staleness, the map point, group centres,
the preview image, and the previous map kept on failure or cancel."""

from __future__ import annotations

import json
import os
from pathlib import Path

import bpy
import numpy as np
import pytest
from _uilayout import draw_panel

from ingress_addon.blender import (  # noqa: E402
    library_import,
    map_model,
    motion_events,
    motion_read,
    ops_map,
    ops_train,
)
from ingress_addon.core.map.motion_map import Cancelled, MapInputError
from ingress_addon.core.plot import map_raster

pytestmark = pytest.mark.usefixtures("addon")

CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
STEMS = [
    "car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
    "car3_sports_A_head_first_M95_t1", "car4_sedan_A_head_first_F50_t1",
    "car1_small_wagon_B_hips_first_F50_t0", "car4_sedan_B_hips_first_M05_t0",
    "car2_wagon_B_hips_first_M95_t1", "car3_sports_B_hips_first_F05_t1",
]


@pytest.fixture
def library(addon):
    """The library module (registered by the add-on)."""
    from ingress_addon.blender import library as lib

    return lib


@pytest.fixture
def motions(library):
    files = [str(CLIPS / f"{s}.bvh") for s in STEMS]
    missing = [f for f in files if not os.path.isfile(f)]
    if missing:
        pytest.skip(f"sample clips missing: {missing}")
    return library_import.import_motions(bpy.context.scene, files)


@pytest.fixture
def trained(motions):
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    return map_model.load_map(bpy.context.scene)


def settings():
    return bpy.context.scene.ingress.map


def test_train_synchronously_in_background(motions):
    scene = bpy.context.scene
    assert bpy.app.background and not map_model.has_map(scene)
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    mmap = map_model.load_map(scene)
    assert sorted(mmap.ids) == sorted(STEMS)
    assert mmap.labels[mmap.ids.index(STEMS[0])] == "A_head_first"
    assert mmap.layouts[mmap.ids.index(STEMS[1])] == "car2_wagon"
    # what the map was fitted to is what the core's own path reads from the files (BVH reader + FK,
    # events detected), not through Blender's importer and the F-curve read-back; strategy
    # accuracy proves little here (2-D PCA also reaches 100 % on these clips).  1e-4: the actions'
    # float32 keys (~1e-7 relative) moved through unit vectors, far below any real difference
    from ingress_addon.core.map.training import load_entries

    g = mmap.model
    fitted = mmap.unscale_features(g.train * g.scale + g.mean)
    core = {e.id: e.feature for e in load_entries([str(CLIPS / f"{s}.bvh") for s in STEMS])}
    for k, s in enumerate(mmap.ids):
        assert np.abs(fitted[k] - core[f"{s}.bvh"]).max() < 1e-4, s
    assert map_model.stale_reasons(scene) == []
    assert "Map trained on 8 motions" in settings().last_message
    xmin, xmax, ymin, ymax = mmap.bounds()
    x, y = map_model.get_point(scene)
    assert xmin <= x <= xmax and ymin <= y <= ymax


def test_invoke_trains_synchronously_in_background(motions):
    assert bpy.ops.ingress.train_map("INVOKE_DEFAULT") == {"FINISHED"}
    assert map_model.load_map(bpy.context.scene).n == 8
    assert ops_train.current_job() is None


def test_model_survives_save_and_reload(trained, tmp_path):
    scene = bpy.context.scene
    bpy.ops.ingress.pick_map_point(point=(0.125, -0.25))
    text = settings().model_json
    path = str(tmp_path / "map.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(app_template="")
    assert not map_model.has_map(bpy.context.scene)
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    assert settings().model_json == text
    again = map_model.load_map(scene)
    np.testing.assert_array_equal(again.latent, trained.latent)
    np.testing.assert_array_equal(again.weights((0.1, 0.2)), trained.weights((0.1, 0.2)))
    assert map_model.get_point(scene) == pytest.approx((0.125, -0.25))
    assert map_model.stale_reasons(scene) == []


def test_stale_after_event_change_and_fresh_after_retraining(trained, motions, library):
    scene = bpy.context.scene
    action = motions[2]
    frame = library.event_frames(action)["ankle1_cross"]
    motion_events.set_event(action, "ankle1_cross", frame + 2)
    reasons = map_model.stale_reasons(scene)
    assert reasons == [f"events changed on 1 motion(s): {action.name}"]
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    assert map_model.stale_reasons(scene) == []


def test_stale_after_a_strategy_label_change(trained, motions, library):
    scene = bpy.context.scene
    action = motions[1]
    old = action.ingress.strategy
    action.ingress.strategy = "C_custom"
    assert map_model.stale_reasons(scene) == [f"strategy label changed on 1 motion(s): {action.name}"]
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    assert map_model.stale_reasons(scene) == []
    assert "C_custom" in map_model.load_map(scene).group_centres()
    action.ingress.strategy = old
    assert map_model.stale_reasons(scene) != []


def test_stale_after_motion_removed_or_added(trained, motions, library):
    scene = bpy.context.scene
    name = motions[0].name
    library_import.remove_motion(motions[0], scene)
    assert any(name in r and "gone" in r for r in map_model.stale_reasons(scene))
    library_import.import_motions(scene, [str(CLIPS / f"{STEMS[0]}.bvh")])
    assert map_model.stale_reasons(scene) == []  # same motion, same events: up to date again
    library_import.import_motions(scene, [str(CLIPS / "car1_small_wagon_A_head_first_M05_t1.bvh")])
    assert any("not in the map" in r for r in map_model.stale_reasons(scene))


def test_features_cached_until_events_change(trained, motions, library):
    scene = bpy.context.scene
    first = {e.id: e.feature for e in map_model.gather_entries(scene)}
    assert len(map_model._features) == 8
    motion_events.set_event(motions[1], "hip2_cross", library.event_frames(motions[1])["hip2_cross"] + 3)
    again = {e.id: e.feature for e in map_model.gather_entries(scene)}
    assert len(map_model._features) == 8  # the old entry of the changed motion was dropped
    changed = motions[1].name
    assert not np.array_equal(first[changed], again[changed])
    assert all(np.array_equal(first[k], again[k]) for k in first if k != changed)
    motion = motion_read.motion_positions(motions[1])
    from ingress_addon.core.feature.features import motion_feature

    np.testing.assert_array_equal(again[changed], motion_feature(motion, library.event_frames(motions[1])))


def test_flagged_motion_left_out_with_warning(motions, library):
    motion_events.set_event(motions[5], "foot2_land", None)
    assert motions[5].ingress.problems
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    mmap = map_model.load_map(bpy.context.scene)
    assert mmap.n == 7 and motions[5].name not in mmap.ids and motions[5].name in mmap.excluded
    assert map_model.stale_reasons(bpy.context.scene) == []


def test_failure_keeps_previous_map(trained, motions, library):
    scene = bpy.context.scene
    before = (settings().model_json, settings().model_token)
    for action in motions[2:]:
        motion_events.set_event(action, "hip1_cross", None)
    with pytest.raises(RuntimeError, match="need at least 3 usable motions"):
        bpy.ops.ingress.train_map()
    assert (settings().model_json, settings().model_token) == before
    assert "previous map is unchanged" in settings().last_message
    assert map_model.load_map(scene) is not None
    with pytest.raises(MapInputError):
        ops_train.train_scene(scene)
    assert (settings().model_json, settings().model_token) == before


def test_cancel_keeps_previous_map(trained):
    """Esc sets the job's cancel event; the optimiser callback the worker uses then stops the fit."""
    scene = bpy.context.scene
    before = (settings().model_json, settings().model_token)
    job = ops_train.TrainJob(scene, max_iters=500)
    seen = []
    real = job.callback

    def cancel_on_third(iteration, nll):
        seen.append(iteration)
        if iteration == 3:
            job.cancel()  # what the modal's Esc handler does
        return real(iteration, nll)

    job.callback = cancel_on_third
    job.run()
    assert job.poll() and job.outcome == "cancelled" and seen == [1, 2, 3] and job.iteration == 3
    level, msg = job.finish()
    assert level == "WARNING" and "previous map is unchanged" in msg
    assert (settings().model_json, settings().model_token) == before
    # and cancelled in a real worker thread, as the interactive operator runs it
    job = ops_train.TrainJob(scene)
    job.cancel()
    job.start()
    job.thread.join()  # no timeout: a hang is the stage timeout's (tools/test.sh), not a test's
    assert job.poll() and job.outcome == "cancelled"
    job.finish()
    assert (settings().model_json, settings().model_token) == before


def test_worker_thread_trains_and_reports_progress(motions):
    from ingress_addon.core.map.blas import _openblas_controls

    scene = bpy.context.scene
    threads = [get() for get, _ in _openblas_controls()]
    job = ops_train.TrainJob(scene)
    job.start()
    if threads:
        assert all(get() == 1 for get, _ in _openblas_controls())  # one BLAS thread while it trains
    job.thread.join()
    assert job.poll() and job.outcome == "done"
    assert [get() for get, _ in _openblas_controls()] == threads  # restored
    assert job.iteration == job.result.info["total_iterations"] and job.nll is not None  # over all restarts
    assert "iteration" in job.status_text()
    level, msg = job.finish()
    assert level == "INFO" and map_model.load_map(scene).n == 8


def test_cancel_via_core_callback_raises(motions):
    job = ops_train.TrainJob(bpy.context.scene)
    job.cancel()
    with pytest.raises(Cancelled):
        ops_train.train_map(job.training_set, callback=job.callback)


def test_point_property_and_listeners(trained):
    scene = bpy.context.scene
    seen = []

    def listener(sc, point):
        seen.append((sc.name, point))

    map_model.add_point_listener(listener)
    try:
        settings().point = (0.5, -0.75)  # typed coordinates
        assert bpy.ops.ingress.pick_map_point(point=(-1.0, 0.25)) == {"FINISHED"}
        assert bpy.ops.ingress.pick_map_point() == {"FINISHED"}  # no point given: unchanged
        assert bpy.ops.ingress.pick_map_point("INVOKE_DEFAULT") == {"FINISHED"}  # no window: unchanged
    finally:
        map_model.remove_point_listener(listener)
    assert seen == [(scene.name, (0.5, -0.75)), (scene.name, (-1.0, 0.25))]
    assert map_model.get_point(scene) == (-1.0, 0.25)


def test_group_centres(trained):
    scene = bpy.context.scene
    for label in ("A_head_first", "B_hips_first"):
        assert bpy.ops.ingress.goto_group_centre(group=label) == {"FINISHED"}
        rows = [i for i, lab in enumerate(trained.labels) if lab == label]
        expect = trained.latent[rows].mean(axis=0)
        assert map_model.get_point(scene) == pytest.approx(tuple(expect), abs=1e-6)
    assert bpy.ops.ingress.goto_group_centre(group="car3_sports", by="layout") == {"FINISHED"}
    before = map_model.get_point(scene)
    with pytest.raises(RuntimeError, match="No group 'C_knees_first'"):
        bpy.ops.ingress.goto_group_centre(group="C_knees_first")
    assert map_model.get_point(scene) == before


def test_group_centres_apart_and_certain(trained):
    a = np.array(trained.group_centres()["A_head_first"])
    b = np.array(trained.group_centres()["B_hips_first"])
    assert np.linalg.norm(a - b) > 0.5
    assert trained.certainty(a) > 0.5 and trained.certainty(b) > 0.5


def test_preview_image(trained):
    scene = bpy.context.scene
    image = map_model.render_preview(scene)
    assert image.rgba.shape == (map_model.PREVIEW_SIZE, map_model.PREVIEW_SIZE, 4)
    pcoll = map_model._preview["pcoll"]
    key = map_model._preview["key"]
    prev = pcoll[key]
    assert tuple(prev.image_size) == (map_model.PREVIEW_SIZE, map_model.PREVIEW_SIZE)
    px = np.empty(map_model.PREVIEW_SIZE ** 2 * 4, dtype=np.float32)
    prev.image_pixels_float.foreach_get(px)
    np.testing.assert_allclose(px, image.rgba.ravel(), atol=1.0 / 255 + 1e-6)  # stored as 8 bit
    assert map_model.render_preview(scene) is image  # nothing changed: not rendered again
    settings().colour_by = "layout"
    by_layout = map_model.render_preview(scene)
    assert by_layout is not image and set(by_layout.colours) == {"car1_small_wagon", "car2_wagon",
                                                                  "car3_sports", "car4_sedan"}
    assert map_model._preview["key"] != key and key not in pcoll  # a fresh preview, the old one freed
    map_model.swatch_icon_id((1.0, 0.0, 0.0))
    assert "swatch_ff0000" in pcoll


def test_pick_geometry():
    frame = map_raster.MapFrame((-2.0, 2.0, -1.0, 3.0), 200, 200)
    rect = ops_map.map_rect(1000, 800, 1.0)
    x0, y0, side = rect
    assert side == ops_map.MAP_PIXELS and x0 > 0 and y0 > 0
    point, inside = ops_map.region_to_point(rect, frame, x0 + side / 2, y0 + side / 4)
    assert inside and point == pytest.approx((0.0, 0.0))
    assert ops_map.point_to_region(rect, frame, point) == pytest.approx((x0 + side / 2, y0 + side / 4))
    point, inside = ops_map.region_to_point(rect, frame, x0 - 50, y0 + side + 50)
    assert not inside and point == pytest.approx((-2.0, 3.0))  # clamped to the map's corner
    assert ops_map.map_rect(200, 150, 2.0)[2] == pytest.approx(90.0)  # small region: 60 % of it


def test_panels_and_operators_registered():
    for name in ("INGRESS_PT_train", "INGRESS_PT_map", "INGRESS_OT_train_map", "INGRESS_OT_pick_map_point",
                 "INGRESS_OT_goto_group_centre", "INGRESS_OT_cancel_training"):
        assert hasattr(bpy.types, name), name
    assert isinstance(bpy.context.scene.ingress.map, map_model.INGRESS_PG_map)
    assert bpy.types.INGRESS_PT_map.bl_parent_id == "INGRESS_PT_main"
    assert bpy.types.INGRESS_PT_train.bl_parent_id == "INGRESS_PT_main"


def test_stored_model_is_plain_json(trained):
    data = json.loads(settings().model_json)
    assert data["format"] == "ingress_addon.motion_map" and len(data["ids"]) == 8
    assert all(isinstance(s, str) and ":" in s for s in data["stamps"])


def test_no_map_yet():
    scene = bpy.context.scene
    assert map_model.load_map(scene) is None and map_model.render_preview(scene) is None
    assert map_model.stale_reasons(scene) == []
    with pytest.raises(RuntimeError):
        bpy.ops.ingress.goto_group_centre(group="A_head_first")  # poll fails without a map


def test_panels_draw_with_real_ui_api(motions):
    from ingress_addon.blender import ui_map

    calls = draw_panel(ui_map.INGRESS_PT_map)
    assert any("No map yet" in str(c[2].get("text")) for c in calls)
    calls = draw_panel(ui_map.INGRESS_PT_train)
    assert ("operator", ("ingress.train_map",)) in [(c[0], c[1]) for c in calls]
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    texts = [str(c[2].get("text")) for c in draw_panel(ui_map.INGRESS_PT_train)]
    assert "Map up to date" in texts and any("strategy accuracy 100%" in t for t in texts)
    calls = draw_panel(ui_map.INGRESS_PT_map)
    texts = [str(c[2].get("text")) for c in calls]
    assert "A_head_first  (4)" in texts and "B_hips_first  (4)" in texts
    assert not any("Out of date" in t for t in texts)
    assert any(t.startswith("Certainty") or t.startswith("Far from the data") for t in texts)
    centre_buttons = [c[2].get("text") for c in calls
                      if c[0] == "operator" and c[1] == ("ingress.goto_group_centre",)]
    assert centre_buttons == ["A_head_first", "B_hips_first"]
    from ingress_addon.blender import library as lib

    motion_events.set_event(motions[0], "foot1_off", lib.event_frames(motions[0])["foot1_off"] + 1)
    assert any("Out of date" in str(c[2].get("text")) for c in draw_panel(ui_map.INGRESS_PT_map))
    assert any("out of date" in str(c[2].get("text")) for c in draw_panel(ui_map.INGRESS_PT_train))
    # a running job shows its progress instead of the button
    job = ops_train.TrainJob(bpy.context.scene)
    ops_train._state["job"] = job
    try:
        calls = draw_panel(ui_map.INGRESS_PT_train)
    finally:
        ops_train._state["job"] = None
    assert any(c[0] == "progress" for c in calls)
    assert ("operator", ("ingress.cancel_training",)) in [(c[0], c[1]) for c in calls]
