"""Logging: a rotating file in the platform's log folder, a quiet console, throttled repeats.

The same message (same logger, same format string) more than once a minute is held back and
counted; the next time it gets through it says how often it came: "serial read failed
(x240 in the last 60 s)", and what is still held back when the process ends is said then,
one line per message (``report_held``). A record logged with ``extra={"always": True}`` (a
device's link going and coming back) is never held back. A log file that cannot be written
(a full disk) gives one warning on the console, and the bridge goes on; the file is tried
again a minute later. ``SLIPPER_BRIDGE_LOG_DIR`` overrides the folder.
"""

from __future__ import annotations

import contextlib
import logging
import logging.handlers
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

from bridge.core.paths import log_dir

LOG_FILE = "slipper-bridge.log"
MAX_BYTES = 1 << 20
BACKUPS = 5
THROTTLE_S = 60.0
FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class ThrottleFilter(logging.Filter):
    """Lets a given message through at most once per ``period_s``, counting the rest.

    One instance serves the console and the log file: each record is judged once (the first
    handler that asks) and every other handler gets the same answer, so the file never takes
    the console's copy of a record for a repeat."""

    def __init__(self, period_s: float = THROTTLE_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        self.period_s = period_s
        self._clock = clock
        self._seen: dict[tuple[str, str, str], tuple[float, int]] = {}
        self._last_text: dict[tuple[str, str, str], str] = {}   # the last one held back
        self._mark = f"_throttle_{id(self)}"     # this filter's verdict, kept on the record

    def filter(self, record: logging.LogRecord) -> bool:
        judged = record.__dict__.get(self._mark)
        if judged is not None:
            return bool(judged)
        passed = self._judge(record)
        record.__dict__[self._mark] = passed
        return passed

    def held(self) -> list[tuple[str, str, int]]:
        """(logger, the last held message, count) of what is held back now, to be said at the
        end."""
        return [(k[0], self._last_text.get(k, k[1]), n) for k, (_t, n) in self._seen.items()
                if n]

    def _judge(self, record: logging.LogRecord) -> bool:
        if getattr(record, "always", False):
            return True
        # the same message: same logger, same format string and the same first argument (the
        # sink or the port it is about), whatever the varying details after it
        first = str(record.args[0]) if isinstance(record.args, tuple) and record.args else ""
        key = (record.name, str(record.msg), first)
        now = self._clock()
        last = self._seen.get(key)
        if last is not None and now - last[0] < self.period_s:
            self._seen[key] = (last[0], last[1] + 1)
            try:
                self._last_text[key] = record.getMessage()
            except Exception:      # bad arguments: the handler says so when it formats one
                self._last_text[key] = str(record.msg)
            return False
        self._last_text.pop(key, None)
        held = last[1] if last is not None else 0
        self._seen[key] = (now, 0)
        if held:
            record.msg = f"{record.msg} (x{held + 1} in the last {self.period_s:g} s)"
        if len(self._seen) > 1000:          # bounded: forget the oldest half
            for k in sorted(self._seen, key=lambda k: self._seen[k][0])[:500]:
                del self._seen[k]
                self._last_text.pop(k, None)
        return True


class Every:
    """``due(kind, now)`` is True the first time for each kind, then at most once every
    ``period_s``: for a drop that can come thousands of times a second (a flood), so that no
    log record is even made for the repeats."""

    def __init__(self, period_s: float = THROTTLE_S) -> None:
        self.period_s = period_s
        self._next: dict[str, float] = {}

    def due(self, kind: str, now: float) -> bool:
        if now < self._next.get(kind, -math.inf):
            return False
        self._next[kind] = now + self.period_s
        return True


class _FileHandler(logging.handlers.RotatingFileHandler):
    """The log file. A record it cannot write (a full disk, a lost drive) is one warning line
    on the console, not logging's traceback for every record; it tries again after
    THROTTLE_S."""

    def __init__(self, *args: object, clock: Callable[[], float] = time.monotonic,
                 **kw: object) -> None:
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self._clock = clock
        self._failed_at: float | None = None

    def emit(self, record: logging.LogRecord) -> None:
        if self._failed_at is not None and self._clock() - self._failed_at < THROTTLE_S:
            return
        super().emit(record)

    def handleError(self, record: logging.LogRecord) -> None:
        err = sys.exc_info()[1]
        if not isinstance(err, OSError):    # a record that does not format: logging's own say
            super().handleError(record)
            return
        first = self._failed_at is None
        self._failed_at = self._clock()
        if first and sys.stderr is not None:
            from bridge.core.i18n import _, warning_line

            with contextlib.suppress(Exception):    # the console may be gone too
                sys.stderr.write(warning_line(_(
                    "the log file {file} cannot be written ({why}); the bridge goes on, "
                    "logging to the console").format(file=self.baseFilename,
                                                     why=err.strerror or err)) + "\n")


_THROTTLE: list[ThrottleFilter] = []


def report_held() -> None:
    """Say what the throttle still holds back (the process is ending): one line each."""
    for throttle in _THROTTLE:
        for name, msg, count in throttle.held():
            logging.getLogger(name).log(
                logging.INFO, "%s", f"{msg} (x{count} more, held back; the process ends)",
                extra={"always": True})


def setup_logging(verbose: int = 0, to_file: bool = True) -> Path | None:
    """Console at WARNING (``-v`` INFO, ``-vv`` DEBUG) and, unless ``to_file`` is False, a
    rotating file at INFO. Returns the log file's path (None when it could not be opened)."""
    root = logging.getLogger()
    root.setLevel(logging.DEBUG)
    for h in list(root.handlers):
        root.removeHandler(h)
    throttle = ThrottleFilter()
    _THROTTLE[:] = [throttle]
    if sys.stderr is not None:         # None under pythonw.exe (the tray on Windows)
        console = logging.StreamHandler()
        console.setLevel(logging.WARNING - 10 * min(2, verbose))
        console.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        console.addFilter(throttle)
        # extra={"file_only": True}: already said on the console some other way
        console.addFilter(lambda r: not getattr(r, "file_only", False))
        root.addHandler(console)
    if not to_file:
        return None
    path = log_dir() / LOG_FILE
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fh = _FileHandler(path, maxBytes=MAX_BYTES, backupCount=BACKUPS, encoding="utf-8")
    except OSError as e:
        logging.getLogger(__name__).warning("no log file (%s): %s", path, e.strerror)
        return None
    fh.setLevel(logging.DEBUG if verbose >= 2 else logging.INFO)
    fh.setFormatter(logging.Formatter(FORMAT))
    fh.addFilter(throttle)
    root.addHandler(fh)
    return path
