"""C3D trials: the reader's storage forms, the marker sets' joint centres against Vicon's own
Plug-in Gait outputs, gaps, bad files, and the C3D -> BVH -> library chain (inspect, convert)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import c3d_fixtures as cf  # noqa: E402

from ingress_addon.core.body.skeleton import EVENTS, JOINTS  # noqa: E402
from ingress_addon.core.io.c3d import read_c3d  # noqa: E402
from ingress_addon.core.io.capture import CaptureError, list_motion_files, load_capture  # noqa: E402
from ingress_addon.core.io.marker_sets import MarkerSetError, joint_centres, parse_marker_map  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def c3d_dir(data_dir) -> Path:
    return Path(data_dir) / "c3d"


@pytest.fixture(scope="module")
def robo(c3d_dir):
    return read_c3d(c3d_dir / "RoboStatic.c3d")


def test_public_files_read(c3d_dir):
    facts = {
        "RoboStatic.c3d": (560, 240.0, 137),
        "Sample_Static.c3d": (275, 100.0, 141),
        "Qualisys.c3d": (340, 200.0, 55),
    }
    for name, (frames, rate, points) in facts.items():
        t = read_c3d(c3d_dir / name)
        assert (t.frames, t.rate, len(t.labels)) == (frames, rate, points)
        assert t.units == "mm" and t.storage == "float" and t.processor == "Intel"
        assert t.points.shape == (frames, points, 3)


@pytest.mark.parametrize("processor", ["Intel", "DEC", "MIPS"])
@pytest.mark.parametrize("storage", ["float", "int"])
def test_storage_forms(tmp_path, processor, storage):
    rng = np.random.default_rng(3)
    pts = rng.uniform(-900, 900, size=(7, 3, 3))
    missing = np.zeros((7, 3), bool)
    missing[2, 1] = True
    path = cf.write_c3d(
        tmp_path / "t.c3d",
        ["A", "B", "C"],
        pts,
        rate=150.0,
        processor=processor,
        storage=storage,
        scale=0.05,
        units="mm    ",
        missing=missing,
        processing={"LLEGLENGTH": 905.0},
    )
    t = read_c3d(path)
    assert t.processor == processor and t.storage == storage
    assert t.labels == ("A", "B", "C") and t.units == "mm" and t.rate == 150.0
    tol = 1e-3 if storage == "float" else 0.05 / 2 + 1e-9  # float32 / half an int16 step
    ok = ~missing
    assert np.max(np.abs(t.points[ok] - pts[ok])) <= tol
    assert np.isnan(t.points[2, 1]).all() and not np.isnan(t.points[ok]).any()
    assert float(np.asarray(t.parameter("PROCESSING", "LLegLength")).ravel()[0]) == pytest.approx(905.0)


def test_dec_float_is_vax_f():
    """1.0 in VAX F floating point is the byte sequence 80 40 00 00 (the DEC processor type)."""
    from ingress_addon.core.io.c3d import _floats

    assert _floats(bytes([0x80, 0x40, 0, 0]), 85)[0] == 1.0
    assert cf._float_bytes([1.0], "DEC") == bytes([0x80, 0x40, 0, 0])


def test_plug_in_gait_matches_vicon(robo):
    """Davis hip + chord knee and ankle against Vicon Nexus's own outputs stored in the file."""
    jc = joint_centres(robo)
    assert jc.marker_set == "Plug-in Gait" and jc.methods["hip"].startswith("Davis")
    labels = {n: i for i, n in enumerate(robo.labels)}
    for ours, theirs in [
        ("pelvis", "PELO"),
        ("knee_l", "LFEO"),
        ("knee_r", "RFEO"),
        ("ankle_l", "LTIO"),
        ("ankle_r", "RTIO"),
    ]:
        d = np.linalg.norm(
            jc.positions[:, JOINTS.index(ours)] * 1000 - robo.points[:, labels[theirs]], axis=-1
        )
        assert np.nanmax(d) < 1.0, (ours, np.nanmax(d))
    for ours, theirs in [("wrist_l", "LRAO"), ("wrist_r", "RRAO")]:  # the wrist bar's palmar offset
        ours_mm = jc.positions[:, JOINTS.index(ours)] * 1000
        d = np.linalg.norm(ours_mm - robo.points[:, labels[theirs]], axis=-1)
        assert np.nanmax(d) < 2.0, (ours, np.nanmax(d))
    for ours, theirs in [("shoulder_l", "LCLO"), ("elbow_r", "RHUO")]:
        d = np.linalg.norm(
            jc.positions[:, JOINTS.index(ours)] * 1000 - robo.points[:, labels[theirs]], axis=-1
        )
        assert np.nanmedian(d) < 20.0, (ours, np.nanmedian(d))


def test_harrington_without_subject_measurements(c3d_dir):
    t = read_c3d(c3d_dir / "Sample_Static.c3d")
    jc = joint_centres(t)
    assert jc.methods["hip"].startswith("Harrington")
    assert any("knee width not in the file" in w for w in jc.warnings)
    labels = {n: i for i, n in enumerate(t.labels)}
    d = np.linalg.norm(jc.positions[:, 0] * 1000 - t.points[:, labels["PELO"]], axis=-1)
    assert np.nanmedian(d) < 40.0  # a different regression than Vicon's, same neighbourhood


def test_isb_set_second_vendor(c3d_dir):
    capture = load_capture(c3d_dir / "Qualisys.c3d")
    info = capture.source_info
    assert info["marker_set"] == "ISB anatomical"
    assert info["methods"]["knee"] == "mid-point of the femoral epicondyles"
    assert capture.motion.positions.shape == (340, len(JOINTS), 3)
    assert 1.4 < capture.conversion.stature < 2.0
    assert capture.events is not None and set(capture.events.frames) == set(EVENTS)


def test_cmu_41_set(c3d_dir):
    t = read_c3d(c3d_dir / "85_02.c3d")
    assert t.labels[0] == "Male:LFWT" and t.rate == 120.0
    capture = load_capture(c3d_dir / "85_02.c3d")
    info = capture.source_info
    assert info["marker_set"] == "CMU 41" and "waist markers as ASIS/PSIS" in info["methods"]["hip"]
    assert info["fit_mm"]["median"] < 15.0  # a jumping trial: the rigid skeleton vs soft-tissue scatter
    assert 1.4 < capture.conversion.stature < 2.0


def _rewrite(tmp_path, trial, labels=None, points=None, missing=None, **kw) -> str:
    pts = trial.points if points is None else points
    miss = np.isnan(pts[..., 0]) if missing is None else missing
    return cf.write_c3d(
        tmp_path / kw.pop("name", "x.c3d"),
        list(labels or trial.labels),
        np.nan_to_num(pts),
        rate=trial.rate,
        missing=miss,
        **kw,
    )


def test_gaps_filled_and_long_gaps_refused(tmp_path, robo):
    i = robo.labels.index("LKNE")
    pts = robo.points.copy()
    miss = np.isnan(pts[..., 0])
    miss[100:130, i] = True  # 30 frames at 240 Hz = 0.125 s: filled
    t = read_c3d(_rewrite(tmp_path, robo, points=pts, missing=miss, name="short.c3d"))
    jc = joint_centres(t)
    assert jc.filled == {"LKNE": 30}
    full = joint_centres(read_c3d(_rewrite(tmp_path, robo, name="whole.c3d")))  # same file, no gap
    k = JOINTS.index("knee_l")
    assert np.max(np.abs(jc.positions[100:130, k] - full.positions[100:130, k])) < 0.005
    miss[100:200, i] = True  # 0.42 s: refused, naming the marker and the frames
    path = _rewrite(tmp_path, robo, points=pts, missing=miss, name="long.c3d")
    with pytest.raises(
        CaptureError, match=r"long\.c3d: marker LKNE is missing for 0\.42 s \(frames 101-200\)"
    ):
        load_capture(path)


def test_bad_files_refused(tmp_path, robo, c3d_dir):
    good = c3d_dir / "RoboStatic.c3d"
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(good.read_bytes()[:200_000])
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(b"HIERARCHY\n" * 200)
    cases = {
        cut: r"cut\.c3d: truncated: 560 frames announced, the file holds \d+",
        junk: r"junk\.c3d: not a C3D file",
        _rewrite(tmp_path, robo, name="scale.c3d", header_scale=-0.5): r"scale\.c3d: scale mismatch",
        cf.write_c3d(tmp_path / "empty.c3d", ["A"], np.zeros((0, 1, 3))): r"empty\.c3d: no 3D data",
        cf.write_c3d(
            tmp_path / "units.c3d", ["A"], np.ones((3, 1, 3)), units="deg"
        ): r"units\.c3d: POINT:UNITS",
    }
    nan = robo.points.copy()
    nan[5, robo.labels.index("LANK")] = np.nan
    nan_file = cf.write_c3d(
        tmp_path / "nan.c3d", list(robo.labels), nan, rate=robo.rate, missing=np.zeros(nan.shape[:2], bool)
    )  # NaN written on a valid sample
    cases[nan_file] = r"nan\.c3d: marker LANK frame 6: NaN"
    renamed = [f"M{k}" for k in range(len(robo.labels))]
    cases[_rewrite(tmp_path, robo, labels=renamed, name="anon.c3d")] = (
        r"anon\.c3d: no recognisable marker set"
    )
    lower = [
        lab if lab[1:] in ("ASI", "PSI", "THI", "KNE", "TIB", "ANK", "HEE", "TOE") else f"X{k}"
        for k, lab in enumerate(robo.labels)
    ]
    cases[_rewrite(tmp_path, robo, labels=lower, name="lower.c3d")] = r"lower\.c3d: lower-body Plug-in Gait"
    for path, pattern in cases.items():
        before = sorted(p.name for p in tmp_path.iterdir())
        with pytest.raises(CaptureError, match=pattern):
            load_capture(path)
        assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_marker_map(tmp_path, robo):
    renamed = [f"M_{lab}" for lab in robo.labels]
    path = _rewrite(tmp_path, robo, labels=renamed, name="mapped.c3d")
    roles = {
        "asis_l": "LASI",
        "asis_r": "RASI",
        "psis_l": "LPSI",
        "psis_r": "RPSI",
        "knee_lat_l": "LKNE",
        "knee_lat_r": "RKNE",
        "ankle_lat_l": "LANK",
        "ankle_lat_r": "RANK",
        "toe_l": "LTOE",
        "toe_r": "RTOE",
        "c7": "C7",
        "clav": "CLAV",
        "acromion_l": "LSHO",
        "acromion_r": "RSHO",
        "elbow_lat_l": "LELB",
        "elbow_lat_r": "RELB",
        "wrist_a_l": "LWRA",
        "wrist_a_r": "RWRA",
        "head_front_l": "LFHD",
        "head_front_r": "RFHD",
        "head_back_l": "LBHD",
        "head_back_r": "RBHD",
        "knee_l": "LKNE+LTHI",
        "knee_r": "RKNE+RTHI",
        "ankle_l": "LANK+LTIB",
        "ankle_r": "RANK+RTIB",
    }
    text = ",".join(f"{k}=M_{v.replace('+', '+M_')}" for k, v in roles.items())
    capture = load_capture(path, marker_map=text)
    assert capture.source_info["marker_set"] == "marker map"
    assert capture.source_info["methods"]["knee_l"] == "marker map: mean of M_LKNE+M_LTHI"
    with pytest.raises(CaptureError, match=r"mapped\.c3d: the marker map names labels .*: M_NOPE"):
        load_capture(path, marker_map=text + ",strn=M_NOPE")
    with pytest.raises(MarkerSetError, match="unknown role 'kneecap'"):
        parse_marker_map("kneecap=LKNE")


def test_folder_listing_and_convert_round_trip(tmp_path, c3d_dir):
    src = tmp_path / "lab"
    src.mkdir()
    shutil.copy(c3d_dir / "Qualisys.c3d", src / "Qualisys.c3d")
    assert [Path(p).name for p in list_motion_files(src)] == ["Qualisys.c3d"]
    out = tmp_path / "out.bvh"
    env_py = sys.executable
    proc = subprocess.run(
        [env_py, "-m", "ingress_addon", "convert", str(src / "Qualisys.c3d"), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["c3d"]["marker_set"] == "ISB anatomical" and side["c3d"]["methods"]["hip"].startswith(
        "Harrington"
    )
    from_c3d = load_capture(src / "Qualisys.c3d")
    from_bvh = load_capture(out)
    assert np.max(np.abs(from_bvh.motion.positions - from_c3d.motion.positions)) < 1e-3
    assert from_bvh.events.frames == from_c3d.events.frames
    again = subprocess.run(
        [env_py, "-m", "ingress_addon", "convert", str(src / "Qualisys.c3d"), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert again.returncode == 1 and "exists (give --force" in again.stderr


CLIPS = ROOT / "sample_data" / "clips"
joint_centre_c3d = cf.joint_centre_c3d


def test_joint_centre_c3d_of_an_ingress(tmp_path):
    """A real ingress through the C3D route: same joints (to the rigid fit), same events as its BVH."""
    clip = "car1_small_wagon_A_head_first_F05_t0"
    path, mmap = joint_centre_c3d(tmp_path, clip, processor="MIPS", storage="int", scale=0.1)
    bvh = load_capture(CLIPS / f"{clip}.bvh")
    c3d = load_capture(path, marker_map=mmap)
    assert c3d.source_info["marker_set"] == "marker map" and c3d.layout_source == "sidecar"
    assert c3d.strategy == bvh.strategy and c3d.subject == bvh.subject
    k = [bvh.motion.joints.index(j) for j in c3d.motion.joints]
    err = np.linalg.norm(c3d.motion.positions - bvh.motion.positions[:, k], axis=-1)
    assert np.median(err) < 0.002 and err.max() < 0.01
    assert not c3d.events.problems
    assert all(abs(c3d.events.frames[e] - bvh.events.frames[e]) <= 1 for e in EVENTS)
    side = json.loads(path.with_suffix(".json").read_text())
    path.with_suffix(".json").write_text(json.dumps({**side, "marker_map": mmap}))
    again = load_capture(path)  # the marker map from the trial's sidecar
    assert np.array_equal(again.motion.positions, c3d.motion.positions)
    from ingress_addon import cli

    out = tmp_path / "converted.bvh"
    assert cli.main(["convert", str(path), "--out", str(out)]) == 0
    converted = load_capture(out)  # the trial's sidecar came along: same layout, strategy, events
    assert converted.layout_source == "sidecar" and converted.strategy == bvh.strategy
    assert converted.events.frames == c3d.events.frames


def test_train_takes_c3d(tmp_path, capsys):
    from ingress_addon import cli

    names = ["car1_small_wagon_A_head_first_F05_t0", "car2_wagon_A_head_first_M50_t0",
             "car1_small_wagon_B_hips_first_F50_t0", "car2_wagon_B_hips_first_M95_t1"]
    lab = tmp_path / "lab"
    lab.mkdir()
    maps = {joint_centre_c3d(lab, n)[1] for n in names}
    assert len(maps) == 1
    out = tmp_path / "map.json"
    code = cli.main(["train", str(lab), "--out", str(out), "--quiet", "--marker-map", maps.pop()])
    assert code == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    assert sorted(Path(i).stem for i in data["ids"]) == sorted(names)


@pytest.mark.parametrize("units, factor", [("m ", 1.0), ("cm", 100.0), ("mm  ", 1000.0)])
def test_point_units_scale_the_trial(tmp_path, units, factor):
    clip = "car2_wagon_A_head_first_M50_t0"
    m = load_capture(CLIPS / f"{clip}.bvh", detect=False).motion
    labels = [f"JC_{j}" for j in m.joints]
    path = cf.write_c3d(tmp_path / "u.c3d", labels, m.positions * factor, rate=m.fps, units=units)
    got = load_capture(path, marker_map=",".join(f"{j}=JC_{j}" for j in m.joints), detect=False)
    assert got.source_info["reader"]["units"] == units.strip()
    assert 1.4 < got.conversion.stature < 2.0
    k = [m.joints.index(j) for j in got.motion.joints]
    assert np.median(np.linalg.norm(got.motion.positions - m.positions[:, k], axis=-1)) < 0.002
