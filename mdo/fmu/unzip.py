"""Unzip folders: one per instance, named with the owning process, swept when that process is gone.

A process killed by a signal never runs its clean-up, so its folders stay behind. The name
`mdo-fmu-<pid>-<random>` says who owns a folder: the first instance a process makes removes the
folders (of this user, in the temporary directory) whose process no longer exists.
"""
from __future__ import annotations

import logging
import os
import re
import shutil
import tempfile
from pathlib import Path

log = logging.getLogger("mdo.fmu")

PREFIX = "mdo-fmu-"
_OWNED = re.compile(rf"^{re.escape(PREFIX)}(\d+)-")
_swept_in: set[int] = set()  # pids of the processes that have swept (a forked child sweeps again)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    except OSError:
        return True
    return True


def sweep_stale_dirs(root: str | os.PathLike | None = None) -> list[Path]:
    """Remove this user's unzip folders whose owning process is gone; returns what was removed."""
    base = Path(root if root is not None else tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(base))
    except OSError:
        return removed
    uid = os.getuid() if hasattr(os, "getuid") else None
    for entry in entries:
        m = _OWNED.match(entry.name)
        if not m or int(m.group(1)) == os.getpid():
            continue
        try:
            if not entry.is_dir(follow_symlinks=False) or (uid is not None and entry.stat().st_uid != uid):
                continue
        except OSError:
            continue
        if not _alive(int(m.group(1))):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    if removed:
        log.info("removed %d unzip folder(s) of FMU instances whose process is gone", len(removed))
    return removed


def make_unzip_dir() -> str:
    pid = os.getpid()
    if pid not in _swept_in:
        _swept_in.add(pid)
        sweep_stale_dirs()
    return tempfile.mkdtemp(prefix=f"{PREFIX}{pid}-")


def remove_unzip_dir(path: str) -> None:
    shutil.rmtree(path, ignore_errors=True)
