"""Writing files so that nothing written is lost: a temporary file, then a rename.

The temporary of ``dir/name`` is ``dir/.name.<host>-<pid>.XXXXXXXX.tmp``: a save killed
half-way leaves it behind, and the next write of the same target removes it once it is
stale (its writer, on this host, is dead; or it is older than ``STALE_AGE_S``), never the
file of a writer still at work. Written files get the mode the umask gives (as ``open``
would), not ``mkstemp``'s 0600. JSON is strict: a non-finite float is written as ``null``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import socket
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

STALE_AGE_S = 60.0
"""A temporary older than this is stale, unless its writer (on this host) is alive."""

_HOST = hashlib.sha1(socket.gethostname().encode()).hexdigest()[:8]
_UMASK_LOCK = threading.Lock()


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (readers see the old file or the new one)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    prefix = f".{path.name}.{_HOST}-{os.getpid()}."
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=prefix, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented, strict JSON (NaN and infinities as ``null``), atomically."""
    text = json.dumps(finite_or_none(obj), indent=2, sort_keys=True, allow_nan=False)
    write_bytes_atomic(path, (text + "\n").encode())


def finite_or_none(obj: Any) -> Any:
    """``obj`` with every non-finite float (a missing figure) replaced by ``None``."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_none(v) for v in obj]
    return obj


def current_umask() -> int:
    """The process's umask, read without changing it where the OS allows (Linux)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:  # elsewhere: set a strict mask for a moment, then restore it
        mask = os.umask(0o077)
        os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's), or cannot tell: keep its file
    return True


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the stale temporaries of ``path`` left by killed saves; returns them."""
    pattern = re.compile(
        rf"\.{re.escape(path.name)}\.(?:([0-9a-f]{{8}})-(\d+)\.)?[a-z0-9_]{{8}}\.tmp"
    )
    removed: list[Path] = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if not match:
            continue
        host, pid = match.group(1), match.group(2)
        try:
            if not entry.is_file(follow_symlinks=False):
                continue
            old = now - entry.stat(follow_symlinks=False).st_mtime > STALE_AGE_S
        except OSError:
            continue  # gone already
        if host == _HOST and pid is not None and int(pid) != os.getpid():
            stale = not _pid_alive(int(pid))  # its writer is dead: nobody will rename it
        else:
            stale = old  # this process's, another host's, or the old naming: by age only
        if stale:
            try:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
            except FileNotFoundError:
                pass
    return removed
