"""Atomic writes: the target holds the old content or the new, never a part; no temp file
is left behind; the folder's other files are untouched."""

from __future__ import annotations

import os

import pytest

from ba2c.files import atomic_path, atomic_text, write_atomically


def test_write_replaces_the_file_and_leaves_no_temp_file(tmp_path):
    target = tmp_path / "model.zip"
    target.write_bytes(b"old")
    write_atomically(target, b"new content")
    assert target.read_bytes() == b"new content"
    write_atomically(target, "text é")
    assert target.read_text(encoding="utf-8") == "text é"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]


def test_a_failure_while_writing_keeps_the_old_file(tmp_path):
    target = tmp_path / "curve.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="disk full"), atomic_text(target) as handle:
        handle.write("half of the new")
        raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.csv"]


def test_the_temp_path_keeps_the_suffix_and_new_file_permissions(tmp_path):
    target = tmp_path / "video.gif"
    with atomic_path(target) as temp:
        assert temp.parent == tmp_path and temp.suffix == ".gif" and temp != target
        temp.write_bytes(b"GIF89a")
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
