"""core.atomic.write_all where the old code left a stray file beside the user's: a target whose name
is a folder, and a failure while moving an old file aside."""

from __future__ import annotations

import os

import pytest

from ingress_addon.core import atomic


def test_a_folder_named_like_a_target_is_refused_and_nothing_changes(tmp_path):
    bvh, side = tmp_path / "mine.bvh", tmp_path / "mine.json"
    bvh.write_bytes(b"my own file")
    side.mkdir()
    (side / "notes.txt").write_text("kept")
    with pytest.raises(IsADirectoryError) as err:
        atomic.write_all([(bvh, b"new"), (side, b"{}")])
    assert err.value.filename == str(side) and "folder" in str(err.value)
    assert bvh.read_bytes() == b"my own file" and (side / "notes.txt").read_text() == "kept"
    assert sorted(os.listdir(tmp_path)) == ["mine.bvh", "mine.json"]  # no temporary, no reserved .old


def test_a_failed_move_aside_leaves_no_reserved_name(tmp_path, monkeypatch):
    a, b = tmp_path / "walk.bvh", tmp_path / "walk.json"
    a.write_bytes(b"old bvh")
    b.write_bytes(b"old json")
    real = os.replace

    def refuse_backup_of_b(src, dst):
        if str(src) == str(b) and str(dst).endswith(".old"):
            raise OSError(13, "Permission denied", str(src))
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", refuse_backup_of_b)
    with pytest.raises(OSError) as err:
        atomic.write_all([(a, b"new bvh"), (b, b"new json")])
    monkeypatch.setattr(atomic.os, "replace", real)
    assert err.value.filename == str(b)  # named by the user's file, not the temporary one
    assert a.read_bytes() == b"old bvh" and b.read_bytes() == b"old json"
    assert sorted(os.listdir(tmp_path)) == ["walk.bvh", "walk.json"]
