"""lfdpipe.io.atomic_path: a failed write leaves neither the target nor a temporary file."""

from __future__ import annotations

import os

import pytest

from lfdpipe.io import atomic_path, atomic_write_bytes, file_mode


def test_failure_leaves_no_target_and_no_temp(tmp_path):
    target = tmp_path / "sub" / "out.bin"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            assert tmp.parent == target.parent and tmp != target and tmp.is_file()
            tmp.write_bytes(b"partial")
            raise RuntimeError("boom")
    assert not target.exists()
    assert list(target.parent.iterdir()) == []


def test_failure_keeps_the_existing_target(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"new, half written")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_success_replaces_an_existing_target(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"new")
        assert target.read_bytes() == b"old"  # nothing visible before the block ends
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]
    assert os.stat(target).st_mode & 0o777 == file_mode()


def test_atomic_write_bytes_uses_it(tmp_path):
    target = tmp_path / "a" / "b.json"
    assert atomic_write_bytes(target, b"{}") == target
    assert target.read_bytes() == b"{}"
    assert [p.name for p in target.parent.iterdir()] == ["b.json"]
