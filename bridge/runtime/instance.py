"""One bridge per configuration: a second ``run``, ``record``, ``calibrate`` or ``tray`` on
the same config file is refused with one line naming the running one (issue 32: two runs drove
VRChat side by side, and on one serial port they fought, 11 and 15 reconnects, 49 Hz instead of
80).

The lock is an OS lock on a small file next to the config (``instance-<hash>.lock`` in the
config folder; the hash is the config file's resolved path): ``fcntl.flock`` on POSIX,
``msvcrt.locking`` on Windows. The OS lets go of it when the process ends, however it ends
(kill -9, a crash, a power cut), so a stale lock never blocks the next start. The file holds
what the running one is (pid, command, source, dashboard), as JSON, for the second one's line
and for a second tray, which opens the running one's dashboard instead of starting.

Written here, not taken from a library: the two OS calls and a JSON file are all of it
(``filelock``, the field's library, locks the same way but keeps nothing a second instance can
read, and would be a new dependency for 40 lines).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import time
from pathlib import Path
from typing import IO, Any

from bridge.core.errors import BridgeError
from bridge.core.i18n import _

WIN_LOCK_OFFSET = 1 << 20


class AlreadyRunning(BridgeError):
    """Another bridge holds the lock; ``info`` is what it wrote (may be empty)."""

    def __init__(self, message: str, info: dict[str, Any]) -> None:
        super().__init__(message)
        self.info = info


def lock_path(config_path: Path, folder: Path) -> Path:
    """The lock of ``config_path`` (resolved, so two spellings of one file share it)."""
    key = str(config_path.expanduser().resolve()).encode("utf-8", "surrogateescape")
    return folder / f"instance-{hashlib.sha1(key).hexdigest()[:12]}.lock"


def describe(info: dict[str, Any]) -> str:
    """The running one in a few words: ``pid 1234: run --source COM3``."""
    pid = info.get("pid", "?")
    what = str(info.get("command", "")).strip() or "?"
    return f"pid {pid}: {what[:120]}"


class InstanceLock:
    """Held from ``acquire`` to ``release`` (or the process's end)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: IO[str] | None = None

    def acquire(self, info: dict[str, Any]) -> None:
        """Take the lock and write ``info``; AlreadyRunning if another process holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        f = open(self.path, "a+", encoding="utf-8")    # noqa: SIM115 (held for the run)
        try:
            _lock(f)
        except OSError:
            f.seek(0)
            try:
                theirs = json.loads(f.read() or "{}")
            except ValueError:
                theirs = {}
            f.close()
            if not isinstance(theirs, dict):
                theirs = {}
            raise AlreadyRunning(_(
                "another slipper-bridge is running with this config ({running}); stop it "
                "first, or give this one another --config").format(running=describe(theirs)),
                theirs) from None
        f.seek(0)
        f.truncate()
        f.write(json.dumps({**info, "pid": os.getpid(), "started": time.time()}) + "\n")
        f.flush()
        self._file = f

    def update(self, **fields: Any) -> None:
        """Add ``fields`` to what the running one says about itself (its dashboard's URL)."""
        f = self._file
        if f is None:
            return
        f.seek(0)
        try:
            info = json.loads(f.read() or "{}")
        except ValueError:
            info = {}
        info.update(fields)
        f.seek(0)
        f.truncate()
        f.write(json.dumps(info) + "\n")
        f.flush()

    def release(self) -> None:
        f, self._file = self._file, None
        if f is not None:
            with contextlib.suppress(OSError):
                f.seek(0)
                f.truncate()     # nothing left to read as if it ran
            f.close()            # closing lets go of the lock


def _lock(f: IO[str]) -> None:
    """Lock ``f`` without waiting; OSError if it is held elsewhere."""
    if sys.platform == "win32":
        import msvcrt

        # a byte far past what the file holds: Windows' locks are mandatory, and the info at
        # its start must stay readable for the second one's line
        f.seek(WIN_LOCK_OFFSET)
        try:
            msvcrt.locking(f.fileno(), msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined, unused-ignore]
        finally:
            f.seek(0)
    else:
        import fcntl

        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
