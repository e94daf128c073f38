"""Atomic writes: the mode of the written file, and the temporaries of killed saves."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import time

import pytest

from twocars import io


@pytest.fixture
def umask():
    """Set the umask for a test, then restore it."""
    saved = os.umask(0o022)
    os.umask(saved)
    yield lambda mask: os.umask(mask)
    os.umask(saved)


@pytest.mark.skipif(os.name != "posix", reason="POSIX modes")
@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_get_the_mode_the_umask_gives(tmp_path, umask, mask, mode):
    umask(mask)
    io.write_bytes_atomic(tmp_path / "a.bin", b"x")
    io.write_json_atomic(tmp_path / "b.json", {"x": 1})
    for name in ("a.bin", "b.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == mode, name
    assert io.current_umask() == mask
    assert io.current_umask() == mask  # reading it leaves it as it was


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_the_next_write_removes_stale_temporaries_of_the_same_target(tmp_path):
    target = tmp_path / "record.json"
    host = io._HOST
    old = time.time() - 2 * io.STALE_AGE_S
    stale = [
        f".record.json.{host}-{_dead_pid()}.abcd1234.tmp",  # its writer was killed
        ".record.json.k3j4h5g6.tmp",  # the old naming, old
        f".record.json.{host}-{os.getpid()}.zzzz9999.tmp",  # this process's, old
        f".record.json.0badc0de-{os.getppid()}.q1w2e3r4.tmp",  # another host's, old
    ]
    kept = [
        f".record.json.{host}-{os.getppid()}.abcd1234.tmp",  # a live writer: never removed
        ".record.json.a1b2c3d4.tmp",  # the old naming, fresh: maybe a writer at work
        f".record.json.0badc0de-{_dead_pid()}.q1w2e3r4.tmp",  # another host's, fresh
        f".record.json.more.{host}-{_dead_pid()}.abcd1234.tmp",  # another target's
        f".other.json.{host}-{_dead_pid()}.abcd1234.tmp",
        ".record.json.tmp",
    ]
    for name in stale + kept:
        (tmp_path / name).write_bytes(b"half")
    for name in stale[1:] + kept[:1]:
        os.utime(tmp_path / name, (old, old))
    io.write_json_atomic(target, [1])
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([*kept, "record.json"])
