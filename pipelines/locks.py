"""Build locks, the liveness of the processes that hold them, and what builds leave behind: one
process builds an artefact while any other that asks for it waits (and says for whom); the
temporary directories of dead builds are swept, those of live ones left alone; a damaged
artefact is moved aside for inspection, a cleared one renamed away before it is deleted."""

from __future__ import annotations

import fcntl
import os
import shutil
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .progress import Progress, ensure


@contextmanager
def build_lock(path: Path, what: str, progress: Progress | None = None) -> Iterator[None]:
    """Hold the exclusive lock file ``path`` for building ``what`` (``stage/key``); a second
    process waits, saying whom it waits for, and then reuses the result."""
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            # another process is building this very artefact: say so, then wait for it
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            t0 = time.perf_counter()
            stage = what.split("/", 1)[0]
            ensure(progress).message(f"{stage}: waiting for {holder} (building {what}); its result will be reused")
            fcntl.flock(fh, fcntl.LOCK_EX)
            ensure(progress).message(f"{stage}: waited {time.perf_counter() - t0:.1f} s for the other build")
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}")
        fh.flush()
        try:
            yield
        finally:
            fh.seek(0)
            fh.truncate()
            fh.flush()
            fcntl.flock(fh, fcntl.LOCK_UN)


def lock_is_held(path: Path) -> bool:
    """Whether a process holds the lock file ``path`` right now."""
    if not path.exists():
        return False
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fh, fcntl.LOCK_UN)
    return False


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fsync_dir(path: Path) -> None:
    """Every file of ``path`` and the directory itself on disk (before the rename that publishes it)."""
    for member in path.iterdir():
        if member.is_file():
            with open(member, "rb") as fh:
                os.fsync(fh.fileno())
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def move_aside(stage_dir: Path, path: Path) -> Path:
    """A damaged artefact is kept for inspection, out of the store's way (``.damaged/``)."""
    aside = stage_dir / ".damaged" / f"{path.name}-{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:4]}"
    aside.parent.mkdir(parents=True, exist_ok=True)
    os.rename(path, aside)
    return aside


def discard(path: Path) -> None:
    """Remove an artefact directory: renamed away first, so nothing half-deleted looks valid."""
    aside = path.parent / f".trash-{path.name}-{uuid.uuid4().hex[:8]}"
    os.rename(path, aside)
    shutil.rmtree(aside, ignore_errors=True)


def sweep_stale(stage_dir: Path) -> None:
    """Remove temporary directories left by processes that no longer exist."""
    for tmp in stage_dir.glob(".tmp-*"):
        try:
            pid = int(tmp.name.split("-")[2])
        except (IndexError, ValueError):
            continue
        if not pid_alive(pid):
            shutil.rmtree(tmp, ignore_errors=True)
    for trash in stage_dir.glob(".trash-*"):
        shutil.rmtree(trash, ignore_errors=True)
