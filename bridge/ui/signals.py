"""The signals that stop the bridge, and the exit status after one (docs/cli.md, "Exit status").

A stop is asked for by:

- POSIX: SIGINT (Ctrl-C), SIGTERM (``kill``, a service manager) and SIGHUP (the terminal was
  closed, an SSH session ended);
- Windows: Ctrl-C (SIGINT), Ctrl-Break (SIGBREAK), and the console's close, log-off and
  shut-down events. Windows ends a process once its console handler returns from one of
  those, so the handler (``SetConsoleCtrlHandler``) asks for the stop and then waits for the
  command to finish (``done``), at most ``CONSOLE_GRACE_S``: the avatar is left standing and
  the recording closed before the window goes.

While a command starts (``interrupt_on_signals``), each of them interrupts it as Ctrl-C does:
what was opened is closed again and the exit is EXIT_INTERRUPTED with one line. While the
bridge runs (``stop_on_signals``), each asks for the clean stop; one that comes after the stop
began is counted (``LATE_SIGNALS``), nothing else.

Exit status: 0 ran and stopped (the source ended, ``--seconds`` passed, or a stop signal came
while running); 2 a user's error (one line); 3 ran, but the recording stopped early;
130 interrupted while starting (by any of the signals above); 141 the reader of the output
went away (``| head``), quietly.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

EXIT_USER_ERROR = 2
EXIT_RECORDING_STOPPED = 3     # run/record ran to the end, but the recording stopped early
EXIT_INTERRUPTED = 130         # a stop signal while starting (128 + SIGINT, as shells say)
EXIT_BROKEN_PIPE = 141         # the reader of the output went away (128 + SIGPIPE)

CONSOLE_GRACE_S = 4.5          # Windows kills a closing console's process after about 5 s

STOP_SIGNALS: tuple[int, ...] = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGBREAK")
    if hasattr(signal, name))

LATE_SIGNALS = [0]             # signals that came after the stop was under way
done = threading.Event()       # set when the command has finished (the console handler waits)

_console: dict[str, Callable[[], None] | None] = {"action": None}
_console_keep: list[object] = []     # the ctypes callback, kept alive


def _late_signal(signum: int, frame: object) -> None:
    LATE_SIGNALS[0] += 1


def _install(handler: Any) -> list[tuple[int, Any]]:
    """Put ``handler`` on every stop signal; the previous handlers, to put back."""
    previous: list[tuple[int, Any]] = []
    for sig in STOP_SIGNALS:
        with contextlib.suppress(ValueError, OSError):   # not the main thread (a test)
            previous.append((sig, signal.signal(sig, handler)))
    return previous


def _interrupt_main() -> None:
    import _thread

    _thread.interrupt_main()


@contextlib.contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """While a command starts: every stop signal raises KeyboardInterrupt, as Ctrl-C does.
    A handler the bridge's run put in meanwhile (``stop_on_signals``: a late signal is counted)
    stays; only this one's are taken back."""
    previous = _install(signal.default_int_handler)
    _console["action"] = _interrupt_main
    _console_handler()
    try:
        yield
    finally:
        for sig, old in previous:
            with contextlib.suppress(ValueError, OSError):
                if signal.getsignal(sig) is signal.default_int_handler:
                    signal.signal(sig, old)


def count_late_signals() -> None:
    """From here to the process's end a stop signal is counted, nothing else (the command has
    finished; what it opened is closed)."""
    _console["action"] = None
    _install(_late_signal)


def ignore_signals() -> None:
    """The interpreter is about to end: stop signals are ignored at the OS level. A Python
    handler is no use now: finalising puts the OS's default back in its place, and a Ctrl-C
    that lands then ends the process by SIGINT (exit -2; seen under load, with a Ctrl-C
    every 50 ms through the stop)."""
    _console["action"] = None
    _install(signal.SIG_IGN)


@contextlib.contextmanager
def stop_on_signals(stop: Callable[[], None]) -> Iterator[None]:
    """While the bridge runs: every stop signal asks for the clean stop (``stop``).

    Once the stop has been asked for, a signal can only be a second, impatient one: from here
    to the process's end it is counted and nothing else. Putting the previous handler back
    instead let a Ctrl-C that came while the summary printed, or just after ``main`` returned,
    raise KeyboardInterrupt at the top level, and Python then ends by SIGINT (exit -2) instead
    of 130 (seen once in a CI run on a loaded machine)."""
    installed = [sig for sig, _old in _install(lambda *_args: stop())]
    _console["action"] = stop
    try:
        yield
    finally:
        _console["action"] = None
        for sig in installed:
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, _late_signal)


def _console_handler() -> None:
    """Windows only: the console's close, log-off and shut-down events, once per process."""
    if sys.platform != "win32" or _console_keep:
        return
    import ctypes
    from ctypes import wintypes

    close, logoff, shutdown = 2, 5, 6     # CTRL_CLOSE_EVENT, CTRL_LOGOFF_EVENT, ..._SHUTDOWN_

    @ctypes.WINFUNCTYPE(wintypes.BOOL, wintypes.DWORD)
    def handler(event: int) -> bool:
        if event not in (close, logoff, shutdown):
            return False            # Ctrl-C and Ctrl-Break: the signal handlers above
        action = _console["action"]
        if action is not None:
            action()
        # this thread returning ends the process: wait for the command to finish first
        done.wait(CONSOLE_GRACE_S)
        return True

    _console_keep.append(handler)
    # (Windows only; mypy reads this on Linux too)
    ctypes.windll.kernel32.SetConsoleCtrlHandler(  # type: ignore[attr-defined, unused-ignore]
        handler, True)


def silence_stdout() -> None:
    """The reader of the output went away: stdout goes to the null device, so that the
    interpreter's last flush does not say so again."""
    import os

    with contextlib.suppress(OSError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
