"""Atomic writes: a failed write names its file and leaves nothing half-written; free space is checked
before work."""

import errno
import os
from collections import namedtuple

import pytest

from mudpit.experiments.store import files


def test_a_full_disk_names_the_file_being_written(tmp_path, monkeypatch):
    """Issue 36, 7: a full disk's write raised an OSError naming no file."""

    def full(fd, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.os, "fsync", full)
    target = tmp_path / "state-000001.msgpack"
    with pytest.raises(OSError) as err:
        files.atomic_write_bytes(target, b"x" * 10)
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(target)
    assert list(tmp_path.iterdir()) == []  # no temporary left behind


def test_free_space_is_checked_before_the_work(tmp_path, monkeypatch):
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr("shutil.disk_usage", lambda path: usage(10**9, 10**9 - 2 * 10**6, 2 * 10**6))
    files.check_free_space(tmp_path, 10**6, "the next checkpoint")
    with pytest.raises(
        ValueError, match=rf"the disk of {tmp_path} is full: the next checkpoint needs 3.0 MB"
    ):
        files.check_free_space(tmp_path, 3 * 10**6, "the next checkpoint")
