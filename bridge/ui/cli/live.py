"""The commands that run the bridge live: ``run``, ``record``, ``tray`` and ``dashboard``."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from bridge.config import CONFIG_FILE, Config, resolve, with_overrides
from bridge.core import i18n
from bridge.core.calibration import Calibration
from bridge.core.errors import BridgeError, ConfigError
from bridge.core.i18n import _, fill_cells, is_warning, warning_line
from bridge.core.paths import default_calibration_path
from bridge.sinks.registry import FoundTarget
from bridge.sources import describe_source
from bridge.ui.cli.flags import (
    calibration_file,
    calibration_for,
    config_from_args,
    flag_targets,
    instance_lock,
    note,
    one_instance,
    refuse_to_replace,
    same_file,
)
from bridge.ui.signals import EXIT_RECORDING_STOPPED, stop_on_signals

if TYPE_CHECKING:
    from bridge.runtime.instance import InstanceLock
    from bridge.ui.status_line import StatusLine

log = logging.getLogger("bridge")


def serve_dashboard(session: object, cfg: Config, args: argparse.Namespace,
                     calibration_path: Path | None = None) -> str | None:
    from bridge.core.paths import config_dir
    from bridge.ui.dashboard.launch import start_dashboard

    if calibration_path is None and describe_source(cfg.source.url).device:
        cal_file = calibration_file(args, cfg)
        calibration_path = (Path(cal_file) if cal_file else default_calibration_path(
            describe_source(cfg.source.url).layout.name))
    return start_dashboard(session, cfg,  # type: ignore[arg-type]
                           config_path=Path(cfg.path) if cfg.path else config_dir() / CONFIG_FILE,
                           calibration_path=calibration_path,
                           countdown_s=getattr(args, "countdown", 3.0))


def cmd_run(args: argparse.Namespace, record_to: str | None = None,
            only_record: bool = False) -> int:
    from bridge.runtime.app import build_session
    from bridge.ui.status_line import StatusLine, format_status, status_lines

    cfg = config_from_args(args)
    if only_record:
        # VRChat follows --vrchat (cmd_record); every other output is off
        cfg = with_overrides(cfg.without_outputs(keep=("vrchat",)),
                             dashboard={"enabled": bool(args.dashboard)})
    if record_to and cfg.source.url.startswith("replay://") and same_file(
            cfg.source.url[len("replay://"):].split("?")[0], record_to):
        raise ConfigError(_("{file}: recording over the file being replayed would destroy it; "
                            "choose another output").format(file=record_to))
    if record_to:
        refuse_to_replace(record_to, getattr(args, "force", False))
    target = flag_targets(args)
    calibration = calibration_for(args, cfg)
    status = StatusLine()
    with one_instance(args, cfg) as lock:
        session = build_session(cfg, calibration=calibration, record_to=record_to,
                                targets=target, extra_sinks=[status], progress=note)
        service = session.service
        status.bind(service.status)
        # from here on a signal stops the service (its first tick sees it), which closes the
        # session: the axes go to 0 and the trackers off whenever it comes
        with stop_on_signals(service.stop):
            try:
                url = serve_dashboard(session, cfg, args)
                if url:
                    lock.update(dashboard=url)
            except BaseException:
                session.close()
                raise
            for line in session.notes:
                if is_warning(line):
                    print(line, file=sys.stderr)
                else:
                    note(line)
            started = time.monotonic()
            session.run(seconds=args.seconds)
    elapsed = time.monotonic() - started
    end = service.status()
    head = _("stopped after {seconds:.1f} s, {frames} frames").format(
        seconds=elapsed, frames=end.frames)
    if sys.stdout.isatty():
        # the panel's lines, folded to the terminal's width at word boundaries (a one-line
        # summary of 250 characters is a block the terminal wraps anywhere at 80-120 columns)
        import shutil

        width = max(40, shutil.get_terminal_size().columns - 1)
        lines = status_lines(end)
        print(head)
        for line in ["  " + lines[0].split(" | ", 1)[1], *lines[1:]]:
            print(fill_cells(line, width, subsequent_indent="      ", break_on_hyphens=False))
    else:
        print(f"{head} | " + format_status(end).split(" | ", 1)[1])
    rec = session.recorder
    recording_failed = rec is not None and bool(rec.stopped)    # a write failed (a full disk)
    if rec is not None and rec.stopped:
        print(warning_line(_("the recording {file} {why}; the rows before that are kept")
                           .format(file=rec.path, why=rec.stopped)), file=sys.stderr)
    if not end.ready:
        b = end.baseline
        assert b is not None        # without a calibration the service takes a baseline
        text = _("no estimate was made: the standing baseline needs {seconds:g} s of standing "
                 "still on both slippers").format(seconds=b.seconds)
        print(warning_line(f"{text} ({b.problem})" if b.problem else text), file=sys.stderr)
    if end.error is not None:
        raise end.error
    # the bridge ran on, but the recording asked for is incomplete: a script must notice
    return EXIT_RECORDING_STOPPED if recording_failed else 0


def cmd_record(args: argparse.Namespace) -> int:
    """``run`` with only the recording: no VRChat, OSCQuery, SteamVR/VMC trackers or dashboard
    unless asked, and no existing recording replaced without --force."""
    out = Path(args.out)
    args.no_vrchat = not args.vrchat
    args.no_oscquery = True
    args.mode = args.height = None
    args.vmt = args.vmc = args.vmc_target = args.vrchat_mode = args.vrchat_listen = None
    return cmd_run(args, record_to=str(out), only_record=True)


def cmd_tray(args: argparse.Namespace) -> int:
    from bridge.runtime.instance import describe as describe_instance
    from bridge.ui.tray import import_pystray

    cfg = config_from_args(args)
    from bridge.runtime.instance import AlreadyRunning

    try:
        lock = instance_lock(args, cfg)
    except AlreadyRunning as e:
        # a second tray: the running one's dashboard, brought forward, instead of a second icon
        url = e.info.get("dashboard")
        if not isinstance(url, str) or not url.startswith("http://127.0.0.1:"):
            raise
        import webbrowser

        webbrowser.open(url)
        print(_("slipper-bridge is running already ({running}); its dashboard: {url}").format(
            running=describe_instance(e.info), url=url))
        return 0
    try:
        import_pystray()    # a missing extra or desktop is an error before anything opens
        return _tray_locked(args, cfg, lock)
    finally:
        lock.release()


def _tray_locked(args: argparse.Namespace, cfg: Config, lock: InstanceLock) -> int:
    from bridge.ui.status_line import StatusLine

    calibration = calibration_for(args, cfg)
    info = describe_source(cfg.source.url)
    simulated = not info.device
    # a calibration from the menu replaces the file in use (or the user's), never with a
    # calibration of simulated slippers unless --calibration names where it goes
    cal_file = calibration_file(args, cfg)
    cal_path = (Path(cal_file) if cal_file
                else None if simulated else default_calibration_path(info.layout.name))
    # quiet unless the tray was started from a terminal (started at log-in, its stderr is a
    # session log that a line every 5 s would fill)
    status = StatusLine(plain=False)
    target = flag_targets(args)
    if args.record:
        refuse_to_replace(args.record, args.force)
    return _run_tray(args, cfg, calibration, cal_path, status, target, lock)


def _run_tray(args: argparse.Namespace, cfg: Config, calibration: Calibration | None,
              cal_path: Path | None, status: StatusLine, target: dict[str, FoundTarget],
              lock: InstanceLock) -> int:
    from bridge.core.paths import config_dir, log_dir
    from bridge.runtime.app import build_session
    from bridge.runtime.live_calibration import check_masses
    from bridge.ui.tray import TrayApp, run_tray

    check_masses(None, args.mass, args.cell_mass)       # before anything is opened
    session = build_session(cfg, calibration=calibration, targets=target,
                            extra_sinks=[status], allow_uncalibrated=True,
                            record_to=args.record)
    status.bind(session.service.status)
    try:                            # till the tray runs (and closes it), a signal closes it here
        # the menu's Calibrate would refuse a reference mass for kg slippers: say so now
        session.service.check_calibration(args.mass, args.cell_mass)
        url = serve_dashboard(session, cfg, args, calibration_path=cal_path)
        if url:
            lock.update(dashboard=url)
        for line in session.notes:  # no terminal to print them on: they go to the log file
            if is_warning(line):
                log.warning("%s", line.removeprefix("warning: "))
            else:
                log.info("%s", line)
        app = TrayApp(session,
                      config_path=Path(cfg.path) if cfg.path else config_dir() / CONFIG_FILE,
                      log_folder=log_dir(), calibration_path=cal_path,
                      countdown_s=args.countdown, user_mass_kg=args.mass,
                      cell_mass_kg=args.cell_mass)
    except BaseException:
        session.close()
        raise
    started = time.monotonic()
    rc = run_tray(app, seconds=args.seconds)
    print(_("stopped after {seconds:.1f} s, {frames} frames").format(
        seconds=time.monotonic() - started, frames=session.service.status().frames))
    if app.service_error:
        print(_("slipper-bridge: error: {message}").format(message=app.service_error),
              file=sys.stderr)
    return rc


def cmd_dashboard(args: argparse.Namespace) -> int:
    import json
    import urllib.error
    import urllib.request
    import webbrowser

    port = args.port or resolve(args.config).dashboard.port
    url = f"http://127.0.0.1:{port}/"
    try:
        with urllib.request.urlopen(url + f"api/state?lang={i18n.language()}",
                                    timeout=2.0) as r:
            state = json.loads(r.read())
    except (urllib.error.URLError, OSError, ValueError):
        raise BridgeError(_("no slipper-bridge dashboard answers on {url}; start the bridge "
                            "('slipper-bridge tray' or 'run'), or give its --port").format(
                                url=url)) from None
    print(_("{url} ({state}: {summary})").format(url=url, state=state.get("state", "?"),
                                                 summary=state.get("summary", "")))
    if not args.no_browser and not webbrowser.open(url):
        print(_("could not start a browser; open {url} yourself").format(url=url),
              file=sys.stderr)
    return 0
