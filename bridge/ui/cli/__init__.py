"""The ``slipper-bridge`` command line: one module per command group (``live``, ``demo``,
``offline``, ``calibrate``, ``setting_up``), their arguments (``parser``) and what the flags
mean for the config (``flags``); this module dispatches to them."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from bridge.config import resolve
from bridge.core.errors import BridgeError
from bridge.core.i18n import _, set_language
from bridge.ui.cli.calibrate import cmd_calibrate
from bridge.ui.cli.demo import cmd_demo, cmd_mock_vrchat
from bridge.ui.cli.live import cmd_dashboard, cmd_record, cmd_run, cmd_tray
from bridge.ui.cli.offline import cmd_evaluate, cmd_import_gaitpdb, cmd_replay, cmd_scenarios
from bridge.ui.cli.parser import build_parser
from bridge.ui.cli.setting_up import cmd_config, cmd_ports, cmd_steamvr
from bridge.ui.signals import (
    EXIT_BROKEN_PIPE,
    EXIT_INTERRUPTED,
    EXIT_USER_ERROR,
    interrupt_on_signals,
    silence_stdout,
)

log = logging.getLogger("bridge")


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "demo": cmd_demo,
    "run": lambda a: cmd_run(a, record_to=a.record),
    "record": lambda a: cmd_record(a),
    "tray": cmd_tray,
    "replay": cmd_replay,
    "calibrate": cmd_calibrate,
    "mock-vrchat": cmd_mock_vrchat,
    "ports": cmd_ports,
    "config": cmd_config,
    "steamvr": cmd_steamvr,
    "import-gaitpdb": cmd_import_gaitpdb,
    "evaluate": cmd_evaluate,
    "dashboard": cmd_dashboard,
    "scenarios": lambda a: cmd_scenarios(),
}


def _language_setting(argv: Sequence[str]) -> str:
    """[ui] language of the config the command will read (``--config FILE``, else the user's
    own file; ``SLIPPER_BRIDGE_UI_LANGUAGE`` over either), read before the arguments are
    parsed so that the help and their errors speak it too; "auto" when there is none or it
    cannot be read (the command itself reports that)."""
    file = None
    for i, a in enumerate(argv):
        if a == "--config" and i + 1 < len(argv):
            file = argv[i + 1]
        elif a.startswith("--config="):
            file = a.split("=", 1)[1]
    try:
        return resolve(file).ui.language
    except Exception:
        return "auto"


def main(argv: Sequence[str] | None = None) -> int:
    from bridge.core.logs import report_held

    try:
        return _main(argv)
    finally:
        report_held()       # what the log's throttle still held back, said before the end


def _main(argv: Sequence[str] | None) -> int:
    from bridge.core.logs import setup_logging

    # a stop signal from here on, until the bridge runs, interrupts the start-up (Ctrl-C's way)
    with interrupt_on_signals():
        try:
            set_language(_language_setting(sys.argv[1:] if argv is None else list(argv)))
            ap = build_parser()
            args = ap.parse_args(argv)
            # a file log for the long-running commands; the quick ones only talk to the console
            setup_logging(args.verbose, to_file=args.command in ("run", "record", "calibrate",
                                                                        "tray"))
            if args.command is None:
                ap.print_help()
                return EXIT_USER_ERROR
            return COMMANDS[args.command](args)
        except BridgeError as e:
            return _fail(str(e))
        except BrokenPipeError:
            # the reader of the output went away (``scenarios | head -1``): end quietly, as a
            # tool that SIGPIPE ends does
            silence_stdout()
            return EXIT_BROKEN_PIPE
        except OSError as e:
            where = f"{e.filename}: " if e.filename else ""
            return _fail(f"{where}{e.strerror or e}")
        except KeyboardInterrupt:
            print("\n" + _("interrupted; nothing more was written"), file=sys.stderr)
            return EXIT_INTERRUPTED


def _fail(message: str) -> int:
    """One line on the console, and in the log file; with no console at all (the tray started
    by SteamVR through pythonw.exe) a message box, so the error is not lost."""
    log.error("%s", message, extra={"file_only": True})    # the log file keeps it too
    if sys.stderr is not None:
        print(_("slipper-bridge: error: {message}").format(message=message), file=sys.stderr)
    elif sys.platform == "win32":
        import ctypes

        MB_ICONERROR = 0x10
        ctypes.windll.user32.MessageBoxW(None, message, "slipper-bridge", MB_ICONERROR)  # type: ignore[attr-defined]
    return EXIT_USER_ERROR


__all__ = ["build_parser", "main"]
