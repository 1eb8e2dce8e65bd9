"""core.atomic (the one atomic write, the output-is-an-input check) and core.limits (the one table)."""

from __future__ import annotations

import os

import pytest

from ingress_addon.core import atomic, limits


def _listing(folder) -> list[str]:
    return sorted(os.listdir(folder))


def test_write_all_is_all_or_nothing_when_a_rename_fails(tmp_path, monkeypatch):
    a, b = tmp_path / "walk.bvh", tmp_path / "walk.json"
    a.write_bytes(b"old bvh")
    b.write_bytes(b"old json")
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst) == str(b) and str(src).endswith(".tmp"):
            raise OSError(28, "No space left on device", str(src))
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", flaky)
    with pytest.raises(OSError):
        atomic.write_all([(a, b"new bvh"), (b, b"new json")])
    monkeypatch.setattr(atomic.os, "replace", real)
    assert a.read_bytes() == b"old bvh" and b.read_bytes() == b"old json"
    assert _listing(tmp_path) == ["walk.bvh", "walk.json"]  # no temporary or backup left
    atomic.write_all([(a, b"new bvh"), (b, b"new json")])
    assert a.read_bytes() == b"new bvh" and b.read_bytes() == b"new json"
    assert _listing(tmp_path) == ["walk.bvh", "walk.json"]


def test_replacing_keeps_the_old_file_when_the_writer_fails(tmp_path):
    out = tmp_path / "clip.mp4"
    out.write_bytes(b"earlier clip")
    with pytest.raises(RuntimeError), atomic.replacing(out, ".mp4") as tmp:
        assert tmp.endswith(".mp4") and os.path.dirname(tmp) == str(tmp_path)
        with open(tmp, "wb") as fh:
            fh.write(b"half a cl")
        raise RuntimeError("renderer crashed")
    assert out.read_bytes() == b"earlier clip" and _listing(tmp_path) == ["clip.mp4"]


def test_errors_name_the_target_not_the_temporary_file(tmp_path):
    target = tmp_path / "no_such_folder" / "model.json"
    with pytest.raises(OSError) as info:
        atomic.write_bytes(target, b"{}")
    assert info.value.filename == str(target)
    with pytest.raises(OSError) as info:
        atomic.probe_writable(target)
    assert info.value.filename == str(target) and ".probe" not in str(info.value)


def test_refuse_clobber_protects_inputs_their_sidecars_and_other_outputs(tmp_path):
    clip = tmp_path / "a.bvh"
    clip.write_text("HIERARCHY")
    link = tmp_path / "link.bvh"
    link.symlink_to(clip)
    inputs = [str(clip)]
    atomic.refuse_clobber({"--out m.json": tmp_path / "m.json"}, inputs)  # fine
    cases = {
        str(clip): "would replace the input",
        str(tmp_path / "a.json"): "would replace the sidecar of the input",
        str(link): "would replace the input",  # the same file under another name
    }
    for out, words in cases.items():
        with pytest.raises(atomic.OutputClashError, match=words):
            atomic.refuse_clobber({f"--out {out}": out}, inputs)
    with pytest.raises(atomic.OutputClashError, match="--png x: the same file as --out x"):
        atomic.refuse_clobber({"--out x": tmp_path / "x", "--png x": tmp_path / "x"}, [])
    with pytest.raises(atomic.OutputClashError):  # a model (not a motion) has no sidecar to protect
        atomic.refuse_clobber({"--out": tmp_path / "a.json"}, inputs)
    atomic.refuse_clobber({"--out": tmp_path / "a.json"}, [], motion_inputs=False)


def test_a_foreign_json_beside_a_new_bvh_is_refused_an_earlier_output_pair_is_not(tmp_path):
    (tmp_path / "layout.json").write_text("{}")
    with pytest.raises(atomic.OutputClashError, match="no motion's sidecar"):
        atomic.refuse_foreign_sidecar("--out layout.bvh", tmp_path / "layout.bvh")
    (tmp_path / "earlier.bvh").write_text("HIERARCHY")
    (tmp_path / "earlier.json").write_text("{}")
    atomic.refuse_foreign_sidecar("--out earlier.bvh", tmp_path / "earlier.bvh")


def test_limits_name_the_value_the_range_and_the_unit():
    assert limits.STATURE.check(1.75, "--stature") == 1.75
    with pytest.raises(limits.LimitError,
                       match=r"^--stature 0\.5: expected a standing height of 1\.4 \.\. 2\.1 m$"):
        limits.STATURE.check(0.5, "--stature")
    with pytest.raises(limits.LimitError,
                       match=r"^--margin 800: expected a clearance margin of 0 \.\. 500 mm$"):
        limits.MARGIN.check(800, "--margin", scale=1000.0, unit="mm")
    assert limits.MARGIN.check(25, "--margin", scale=1000.0, unit="mm") == 25
    for bad in (float("nan"), float("inf"), "abc", True):
        assert not limits.STATURE.contains(bad)
    d = limits.layout_field("d")
    assert not d.contains(0.0) and d.contains(0.9) and not d.contains(10.5)
    assert limits.layout_field("s").contains(-0.05) and not limits.layout_field("headliner").contains(0.6)
    assert limits.format_duration(limits.estimate_seconds(10**7)) == "17.4 days"
