"""Atomic writes (:mod:`ovf_pin._atomic`): the old file or the new one, never a torn one."""

from __future__ import annotations

import os

import pytest

from ovf_pin import _atomic
from ovf_pin._atomic import atomic_path, write_text_atomic


def test_replaces_the_file_and_leaves_no_temporary(tmp_path):
    """After a write the file holds the new text, with a plain file's permissions."""
    path = tmp_path / "summary.json"
    path.write_text("old")
    write_text_atomic(path, "new ü")
    assert path.read_text(encoding="utf-8") == "new ü"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_failing_writer_keeps_the_old_file(tmp_path):
    """An exception while writing (a killed writer) leaves the old content and no temporary."""
    path = tmp_path / "manifest.json"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json"]


def test_temporary_keeps_the_suffix(tmp_path):
    """Writers that choose a format by suffix (savefig) see the final file's suffix."""
    with atomic_path(tmp_path / "map.png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_bytes(b"x")


def test_fsync_is_called_on_file_and_folder(tmp_path, monkeypatch):
    """The data and the rename are flushed to disk (file fsync, then folder fsync)."""
    calls = []
    real = os.fsync
    monkeypatch.setattr(_atomic.os, "fsync", lambda fd: (calls.append(fd), real(fd)))
    write_text_atomic(tmp_path / "a.txt", "x")
    assert len(calls) == 2
