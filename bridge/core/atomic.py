"""Atomic file writes: a reader sees the old file or the new one, never half of either."""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any, TextIO, cast


@contextlib.contextmanager
def _atomic(path: str | os.PathLike[str], opener: Callable[[int], IO[Any]]) -> Iterator[IO[Any]]:
    """``opener(fd)`` on a temporary file beside ``path``, renamed over ``path`` on success.

    If the block raises, the temporary file is removed and ``path`` is left as it was. A failed
    write (a full disk) names no file; it is raised naming ``path``, the file the user knows,
    rather than nothing or the temporary name.
    """
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(errno.EISDIR, f"{target} is a folder, not a file", str(target))
    if not target.parent.is_dir():
        raise FileNotFoundError(errno.ENOENT, f"the folder {target.parent} does not exist",
                                str(target.parent))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as e:      # the folder is not writable: say so of the file the user named
        raise OSError(e.errno, e.strerror, str(target)) from None
    try:
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        with contextlib.suppress(OSError):
            os.chmod(tmp, 0o666 & ~_umask())
        with opener(fd) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.errno is not None and e.filename in (None, tmp):
            raise OSError(e.errno, e.strerror, str(target)) from e
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], encoding: str = "utf-8") -> Iterator[TextIO]:
    """Open a temporary file beside ``path`` for writing; rename it over ``path`` on success.

    If the block raises, the temporary file is removed and ``path`` is left as it was.
    """
    with _atomic(path, lambda fd: os.fdopen(fd, "w", encoding=encoding, newline="")) as f:
        yield cast(TextIO, f)


@functools.cache
def _umask() -> int:
    """The process umask, read once (reading it means setting it, which is not thread-safe)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_umask()  # read at import, before any thread starts


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename."""
    with atomic_open(path, encoding) as f:
        f.write(text)


def atomic_copy(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
    """Copy ``src`` to ``dst`` byte for byte (its times and mode too) via a temporary file and a
    rename: a copy that fails half way (a full disk) leaves the old ``dst`` as it was."""
    with open(src, "rb") as s, _atomic(dst, lambda fd: os.fdopen(fd, "wb")) as f:
        shutil.copyfileobj(s, f)
    with contextlib.suppress(OSError):
        shutil.copystat(src, dst)


# what _atomic's mkstemp leaves when the process is killed between its write and its rename:
# ".NAME.XXXXXXXX.tmp" (mkstemp's eight random characters)
_LEFTOVER = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")
LEFTOVER_AGE_S = 60.0       # a write takes milliseconds: older than this, nobody is writing it


def sweep_leftovers(folder: str | os.PathLike[str], older_than_s: float = LEFTOVER_AGE_S) -> int:
    """Remove the temporary files an atomic write left in ``folder`` when its process was
    killed (issue 32: 30 of 50 kills during a calibration save left one). Only files of that
    exact form, and older than ``older_than_s``; returns how many went."""
    import time

    removed = 0
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    for e in entries:
        if not _LEFTOVER.match(e.name):
            continue
        with contextlib.suppress(OSError):
            if e.is_file(follow_symlinks=False) and now - e.stat().st_mtime > older_than_s:
                os.unlink(e.path)
                removed += 1
    return removed
