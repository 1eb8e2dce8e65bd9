"""The Train panel's knobs in real Blender: the seed picks the restarts, and a doubtful fit is shown
to the user (operator report, last message, Train and Map panels), in words."""

from __future__ import annotations

from pathlib import Path

import bpy
import pytest
from _uilayout import draw_panel, texts

from ingress_addon.blender import map_model, ops_train, ui_map

pytestmark = pytest.mark.usefixtures("addon")

CLIPS = Path(__file__).resolve().parents[2] / "sample_data" / "clips"
STEMS = [
    "car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
    "car3_sports_A_head_first_M95_t1", "car1_small_wagon_B_hips_first_F50_t0",
    "car4_sedan_B_hips_first_M05_t0", "car2_wagon_B_hips_first_M95_t1",
]


@pytest.fixture
def motions():
    from ingress_addon.blender import library_import

    return library_import.import_motions(bpy.context.scene, [str(CLIPS / f"{s}.bvh") for s in STEMS])


def test_seed_and_restarts_reach_the_fit(motions):
    group = bpy.context.scene.ingress.map
    group.restarts, group.seed = 3, 7
    mmap = ops_train.train_scene(bpy.context.scene)
    info = mmap.info
    assert (info["restarts"], info["seed"], mmap.seed) == (3, 7, 7)
    assert len(info["start_neg_log_posteriors"]) == 3
    assert info["neg_log_posterior"] == min(info["start_neg_log_posteriors"])
    again = ops_train.train_scene(bpy.context.scene, seed=8)
    assert again.info["start_neg_log_posteriors"][0] == info["start_neg_log_posteriors"][0]  # PCA start
    assert again.info["start_neg_log_posteriors"][1:] != info["start_neg_log_posteriors"][1:]
    # the seed is greyed out with a single start (it then changes nothing), the text says so
    assert "with 1 restart the seed changes nothing" in type(group).bl_rna.properties["seed"].description


def test_unconverged_fit_is_reported_and_shown_in_both_panels(motions):
    scene = bpy.context.scene
    scene.ingress.map.max_iters = 3
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    want = "the fit did not converge: it stopped at the cap of 3 iterations"
    assert want in scene.ingress.map.last_message
    assert any(want in w for w in map_model.fit_warnings(scene))
    for panel in (ui_map.INGRESS_PT_train, ui_map.INGRESS_PT_map):
        shown = " ".join(texts(draw_panel(panel)))
        assert "Warning: the fit did not converge" in shown, panel.__name__
    scene.ingress.map.max_iters = 1000
    assert bpy.ops.ingress.train_map() == {"FINISHED"}
    assert map_model.fit_warnings(scene) == []
    assert "Warning" not in " ".join(texts(draw_panel(ui_map.INGRESS_PT_map)))
