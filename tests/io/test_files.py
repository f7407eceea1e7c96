"""The one atomic write: all or nothing, and files with the mode a plain open() would give them."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from svgpipe.io import files
from svgpipe.io.files import atomic_write


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    files._umask.cache_clear()
    yield
    os.umask(old)
    files._umask.cache_clear()


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_files_get_the_umask_mode_not_mkstemps_0600(tmp_path: Path, umask_027) -> None:
    """A run folder shared with a group (a cluster project) must be readable by it: mkstemp's 0600 was kept."""
    atomic_write(tmp_path / "a.json", b"{}\n")
    atomic_write(tmp_path / "b.parquet", lambda tmp: tmp.write_bytes(b"PAR1"), durable=False)
    plain = tmp_path / "plain"
    plain.write_bytes(b"")
    assert _mode(tmp_path / "a.json") == _mode(tmp_path / "b.parquet") == _mode(plain) == 0o640


def test_a_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    atomic_write(target, b"old")

    def broken(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise RuntimeError("writer failed")

    with pytest.raises(RuntimeError):
        atomic_write(target, broken)
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
    atomic_write(target, b"new", durable=False)
    assert target.read_bytes() == b"new"
