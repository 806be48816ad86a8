"""The console command's entry (``slipper-bridge`` and ``python -m bridge``), kept small: its
signal handling is in place before the command line's imports run, so a stop signal that comes
while they do ends the start-up with one line and EXIT_INTERRUPTED, never a traceback
(bridge/ui/signals.py)."""

from __future__ import annotations

import sys

from bridge.ui import signals


def _flush(rc: int) -> int:
    """The output, written now rather than at the interpreter's exit (a pipe buffers it): a
    reader that went away (``scenarios | head -1``) ends the command quietly, EXIT_BROKEN_PIPE,
    instead of an "Exception ignored ... BrokenPipeError" at the exit."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        signals.silence_stdout()
        return signals.EXIT_BROKEN_PIPE
    except (OSError, ValueError, AttributeError):   # no stdout at all (pythonw), or closed
        pass
    return rc


def entry() -> None:
    """``main``, then the exit. Everything is closed once ``main`` returns, so a signal that
    comes now (a second, impatient Ctrl-C after the first one's clean stop, a SIGHUP as the
    terminal closes) is counted instead of killing the interpreter's last steps."""
    rc, finished = signals.EXIT_INTERRUPTED, False
    with signals.interrupt_on_signals():
        try:
            from bridge.ui.cli import main

            rc = main()
            finished = True
            signals.count_late_signals()
            rc = _flush(rc)
        except KeyboardInterrupt:
            if finished:            # after main's end: counted, as any later one
                signals.count_late_signals()
            else:                   # before main could catch it (its imports)
                print("\ninterrupted; nothing more was written", file=sys.stderr)
    signals.ignore_signals()
    signals.done.set()
    sys.exit(rc)
