"""The ``slipper-bridge`` command line."""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from bridge import __version__
from bridge.config import (
    CONFIG_FILE,
    Config,
    defaults,
    load_config,
    resolve,
    to_toml,
    with_overrides,
)
from bridge.core import i18n
from bridge.core.calibration import (
    MAX_BODY_KG,
    MIN_BODY_KG,
    Calibration,
    load_calibration,
    save_calibration,
)
from bridge.core.errors import BridgeError, CalibrationError, ConfigError
from bridge.core.i18n import (
    N_,
    _,
    fill_cells,
    is_warning,
    ngettext,
    set_language,
    warning_line,
    wrap_cells,
)
from bridge.core.paths import default_calibration_path
from bridge.estimator import DEFAULT_MODE, MODES
from bridge.net.port_owner import DASHBOARD_PORT
from bridge.protocols import vmt, vrchat
from bridge.sources.sim import SCENARIOS
from bridge.ui.signals import (
    EXIT_BROKEN_PIPE,
    EXIT_INTERRUPTED,
    EXIT_RECORDING_STOPPED,
    EXIT_USER_ERROR,
    interrupt_on_signals,
    stop_on_signals,
)

if TYPE_CHECKING:
    from bridge.offline.replay import EstimatorSetup
    from bridge.runtime.instance import InstanceLock
    from bridge.ui.status_line import StatusLine

DEFAULT_SOURCE = "sim://tour"
DEMO_SOURCE = "sim://tour"

log = logging.getLogger("bridge")


# -- arguments ----------------------------------------------------------------------------------

def _number(kind: Callable[[str], float], lo: float, hi: float, what: str,
            lo_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a number within [lo, hi] (``lo_open``: above lo), or one line saying
    what it must be, under the option's own name."""

    def parse(text: str) -> float:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                _("{text!r} is not a number").format(text=text)) from None
        if not (lo < v if lo_open else lo <= v) or not v <= hi or v != v:
            raise argparse.ArgumentTypeError(f"{text}: {_(what)}")
        return v

    return parse


SECONDS = _number(float, 0.0, 1e7, N_("expected a duration above 0 seconds"), lo_open=True)
COUNTDOWN = _number(float, 0.0, 600.0, N_("expected 0 to 600 seconds"))
HEIGHT = _number(float, 0.8, 2.5, N_("not a plausible body height (0.8-2.5 m)"))
MASS = _number(float, 0.0, 500.0, N_("expected a mass above 0 kg"), lo_open=True)
PORT = _number(int, 1, 65535, N_("not a port (1-65535)"))
BAUD = _number(int, 1, 10_000_000, N_("expected a baud rate above 0"))
FIRST_USER = _number(int, 1, 1_000_000, N_("expected a user number of 1 or more"))

def _add_estimator_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--calibration", metavar="FILE",
                   help=_("calibration JSON (raw-count sources default to the one 'calibrate' "
                        "wrote; sim/replay sources take a standing baseline from the first 2 s)"))
    p.add_argument("--mode", choices=MODES,
                   help=_("estimator mode: paper (the paper's method as written) or "
                          "improved (docs/algorithm.md); default {mode}").format(
                              mode=DEFAULT_MODE))
    p.add_argument("--height", type=HEIGHT, metavar="M", help=_("your height in metres (1.70)"))


def _add_live_args(p: argparse.ArgumentParser, source_help: str) -> None:
    p.add_argument("--source", metavar="URL", help=source_help)
    p.add_argument("--seconds", type=SECONDS, metavar="N", help=_("stop after N seconds"))
    p.add_argument("--config", metavar="FILE", help=_("a slipper-bridge TOML configuration"))
    p.add_argument("--vrchat", metavar="HOST:PORT",
                   help=_("send VRChat OSC here (default: found by OSCQuery, else 127.0.0.1:9000)"))
    p.add_argument("--no-vrchat", action="store_true", help=_("do not send to VRChat"))
    p.add_argument("--vmt", metavar="HOST:PORT",
                   help=_("also send SteamVR trackers through Virtual Motion Tracker "
                        "(127.0.0.1:39570)"))
    p.add_argument("--vmc", metavar="HOST:PORT",
                   help=_("also send VMC protocol (a performer listens on 39540, a marionette "
                        "on 39539)"))
    p.add_argument("--vmc-target", choices=("performer", "marionette"))
    p.add_argument("--vrchat-mode", choices=("input", "travel"),
                   help=_("input: walk with /input axes (default); travel: travelled trackers"))
    p.add_argument("--no-oscquery", action="store_true",
                   help=_("no OSCQuery advertisement or discovery"))
    p.add_argument("--vrchat-listen", metavar="[HOST:]PORT",
                   help=_("UDP port for VRChat's pose output (default, or 0: any free one, "
                        "which OSCQuery advertises; with --no-oscquery none unless given); a "
                        "HOST other than 127.0.0.1 (e.g. this PC's LAN address for a Quest) "
                        "listens there"))
    p.add_argument("--no-openvr", action="store_true", help=_("do not read SteamVR's poses"))
    _add_estimator_args(p)


def _default_source() -> str:
    """What --source defaults to, as the help should say it: the config file's source (with
    the file), else the built-in one. A config that cannot be read says nothing here; the
    command itself reports it."""
    try:
        cfg = resolve(None)
    except Exception:
        return _("the config file's source.url, else {source}").format(source=DEFAULT_SOURCE)
    if getattr(cfg, "path", None):
        return _("{source} from {file}").format(source=cfg.source.url, file=cfg.path)
    return _("{source} (built in)").format(source=cfg.source.url)


class _Formatter(argparse.HelpFormatter):
    """argparse's help, wrapped to the terminal by display width: a Japanese character takes
    two cells and a line may break between two of them (argparse counts characters and breaks
    at spaces only)."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        if text.isascii():          # English as argparse has always laid it out
            return super()._split_lines(text, width)
        return wrap_cells(text, width)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.isascii():
            return super()._fill_text(text, width, indent)
        return "\n".join(indent + line for line in wrap_cells(text, width))


class _Parser(argparse.ArgumentParser):
    """argparse, with a mistake on one line (the option, what is wrong, where to look) instead
    of the usage block above it."""

    def __init__(self, *args: object, **kw: object) -> None:
        kw.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kw)  # type: ignore[arg-type]

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, _("{prog}: error: {message} (see {prog} --help)").format(
            prog=self.prog, message=message + self._did_you_mean(message)) + "\n")

    def _did_you_mean(self, message: str) -> str:
        """For an unknown option, the nearest one this command line knows ("" if none)."""
        import difflib

        bad = [w.strip(":;,.'\"()") for w in message.replace(",", " ").split()
               if w.startswith("--")]
        if not bad:
            return ""
        known: set[str] = set()
        parsers = [self]
        while parsers:
            p = parsers.pop()
            for action in p._actions:
                known.update(o for o in action.option_strings if o.startswith("--"))
                if isinstance(action, argparse._SubParsersAction):
                    parsers.extend(action.choices.values())
        unknown = [w.split("=")[0] for w in bad if w.split("=")[0] not in known]
        if not unknown:          # a known option named in another mistake (a missing --out)
            return ""
        close = difflib.get_close_matches(unknown[0], sorted(known), n=1, cutoff=0.75)
        return "; " + _("did you mean {option}?").format(option=close[0]) if close else ""


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(
        prog="slipper-bridge",
        description=_("Full-body tracking and walking in VR from a pair of load-sensing slippers."))
    ap.add_argument("--version", action="version", version=f"slipper-bridge {__version__}",
                    help=_("show program's version number and exit"))
    ap.add_argument("-v", "--verbose", action="count", default=0, help=_("more log output"))
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    demo = sub.add_parser("demo", help=_("simulated slippers -> estimator -> VRChat OSC -> a "
                                       "built-in mock VRChat, shown live (~30 s)"))
    demo.add_argument("--seconds", type=SECONDS, metavar="N",
                      help=_("stop after N seconds (the tour repeats until then)"))
    demo.add_argument("--source", default=DEMO_SOURCE, metavar="URL",
                      help=_("default: %(default)s (about 30 s; sim://tour?loop=1 repeats it "
                             "until Ctrl-C)"))
    demo.add_argument("--vrchat-mode", choices=("input", "travel"), default="input")
    demo.add_argument("--dashboard", action="store_true",
                      help=_("also serve the live dashboard (open the URL it prints)"))
    demo.add_argument("--dashboard-port", type=PORT, default=DASHBOARD_PORT, metavar="PORT")

    run = sub.add_parser("run", help=_("run the bridge live"))
    _add_live_args(run, _("a serial port, sim://SCENARIO, replay://FILE.csv (default: "
                          "{source})").format(source=_default_source()))
    run.add_argument("--record", metavar="FILE.csv", help=_("also record the loads to FILE.csv"))
    run.add_argument("--force", action="store_true",
                     help=_("replace the --record file if it exists"))

    tray = sub.add_parser("tray", help=_("run the bridge in the background with a tray icon and "
                                       "menu (extra 'tray')"))
    _add_live_args(tray, _("default: {source}").format(source=_default_source()))
    tray.add_argument("--record", metavar="FILE.csv", help=_("also record the loads to FILE.csv"))
    tray.add_argument("--force", action="store_true",
                      help=_("replace the --record file if it exists"))
    tray.add_argument("--countdown", type=COUNTDOWN, default=3.0, metavar="S",
                      help=_("calibration from the menu: seconds to get ready before each step "
                           "(default: %(default)s)"))

    rec = sub.add_parser("record", help=_("record loads from a source to CSV (replay's input); "
                                        "sends nothing unless asked"),
                         description=_("Record the slippers' loads (and the headset's pose when "
                                     "SteamVR runs) to OUT.csv, for replay. Nothing is sent to "
                                     "VRChat, advertised or served unless asked."))
    rec.add_argument("out", metavar="OUT.csv")
    rec.add_argument("--source", metavar="URL",
                     help=_("what to record (default: {source})").format(
                         source=_default_source()))
    rec.add_argument("--seconds", type=SECONDS, metavar="N", help=_("stop after N seconds"))
    rec.add_argument("--force", action="store_true", help=_("replace OUT.csv if it exists"))
    rec.add_argument("--calibration", metavar="FILE",
                     help=_("calibration JSON for a raw-count source (default: the one "
                          "'calibrate' wrote)"))
    rec.add_argument("--config", metavar="FILE", help=_("a slipper-bridge TOML configuration"))
    rec.add_argument("--vrchat", metavar="HOST:PORT",
                     help=_("also send to VRChat while recording"))
    rec.add_argument("--dashboard", action="store_true",
                     help=_("also serve the live dashboard"))
    rec.add_argument("--no-openvr", action="store_true", help=_("do not read SteamVR's poses"))
    for hidden in ("--no-vrchat", "--no-oscquery"):      # what record always does now
        rec.add_argument(hidden, action="store_true", help=argparse.SUPPRESS)

    rep = sub.add_parser("replay", help=_("run the estimator offline over a recording"))
    rep.add_argument("input", metavar="IN.csv")
    rep.add_argument("--out", required=True, metavar="OUT.csv")
    rep.add_argument("--force", action="store_true", help=_("replace OUT.csv if it exists"))
    rep.add_argument("--config", metavar="FILE",
                     help=_("build the estimator from this config's [estimator] and [body] "
                            "height instead of what the recording ran with"))
    _add_estimator_args(rep)

    cal = sub.add_parser("calibrate", help=_("capture a calibration (tare, stand, walk, twists)"))
    cal.add_argument("--source", metavar="URL",
                     help=_("the slippers: a serial port, or e.g. sim://stand?units=counts "
                          "(default: the config's serial port, else the first serial port "
                          "that answers as slippers)"))
    cal.add_argument("--no-walk", dest="walk", action="store_false",
                     help=_("leave out the walk (12 s of walking in place after standing); "
                            "without it the default estimator does not turn you"))
    # the walk was a choice before it became a step of every calibration (issue 30)
    cal.add_argument("--walk", dest="walk", action="store_true", help=argparse.SUPPRESS)
    cal.add_argument("--mass", type=MASS, metavar="KG",
                     help=_("your body mass; sets the scale of raw-count sources"))
    cal.add_argument("--out", metavar="FILE",
                     help=_("where to write it (default: the config's source.calibration, "
                            "else {path}, which a calibration replaces)").format(
                                path=default_calibration_path()))
    cal.add_argument("--force", action="store_true", help=_("replace --out FILE if it exists"))
    cal.add_argument("--cell-mass", type=MASS, metavar="KG",
                     help=_("a reference mass to set each cell's own scale (raw-count sources): "
                          "you put it over each of the 8 cells in turn"))
    cal.add_argument("--countdown", type=COUNTDOWN, default=3.0, metavar="S",
                     help=_("seconds to get ready before each step (default: %(default)s)"))

    mock = sub.add_parser("mock-vrchat", help=_("listen like VRChat, validate and show what "
                                              "arrives"))
    mock.add_argument("--host", default="127.0.0.1")
    mock.add_argument("--port", type=PORT, default=vrchat.DEFAULT_SEND_PORT)
    mock.add_argument("--oscquery", action="store_true",
                      help=_("advertise as VRChat-Client-... so the bridge finds it"))
    mock.add_argument("--oscquery-interfaces", choices=("loopback", "all"), default="loopback")
    mock.add_argument("--seconds", type=SECONDS, metavar="N", help=_("stop after N seconds"))

    ports = sub.add_parser("ports", help=_("list serial ports and find the slippers among them"))
    ports.add_argument("port", nargs="*", help=_("ports or URLs to probe (default: every serial "
                                                "port found)"))
    ports.add_argument("--no-probe", action="store_true",
                       help=_("only list; send nothing to the ports"))
    ports.add_argument("--baud", type=BAUD, default=250_000)

    conf = sub.add_parser("config", help=_("the configuration file: init, show, validate, "
                                         "upgrade, path"))
    conf.add_argument("action", choices=("init", "show", "validate", "upgrade", "path"))
    conf.add_argument("--config", metavar="FILE",
                      help=_("default: {file} in the user's config folder").format(
                          file=CONFIG_FILE))
    conf.add_argument("--force", action="store_true", help=_("init: replace an existing file"))

    svr = sub.add_parser("steamvr", help=_("start with SteamVR: install or uninstall the "
                                         "application manifest"))
    svr.add_argument("action", choices=("install", "uninstall"))

    imp = sub.add_parser("import-gaitpdb",
                         help=_("convert a PhysioNet gaitpdb walking record to a load recording"))
    imp.add_argument("input", metavar="RECORD.txt")
    imp.add_argument("out", metavar="OUT.csv")
    imp.add_argument("--force", action="store_true", help=_("replace OUT.csv if it exists"))

    ev = sub.add_parser("evaluate", help=_("measure the estimator modes on the scenario suite "
                                         "and the real gaitpdb recordings"))
    ev.add_argument("--mode", choices=(*MODES, "both"), default="both",
                    help=_("a mode, or both side by side on the same inputs (default)"))
    ev.add_argument("--gaitpdb", metavar="DIR",
                    help=_("PhysioNet gaitpdb records (default: ../shared/data/gaitpdb beside "
                         "the project, when present)"))
    ev.add_argument("--users", type=int, default=None, metavar="N",
                    help=_("simulated users of the randomised held-out population (default "
                         "12; 0 leaves the held-out rows out)"))
    ev.add_argument("--first-user", type=FIRST_USER, default=1, metavar="K",
                    help=_("the first simulated user (seed) of the population (default 1: the "
                         "table of docs/performance.md; 13 with --users 28: its 28 more)"))
    ev.add_argument("--data", metavar="DIR",
                    help=_("the folder holding gaitpdb/ and gaitpdb-more/ for the real folds "
                         "(default: ../shared/data beside the project)"))

    sub.add_parser("scenarios", help=_("list the simulated scenarios (sim://NAME)"))
    dash = sub.add_parser("dashboard", help=_("open the running bridge's live dashboard in the "
                                            "browser"))
    dash.add_argument("--config", metavar="FILE", help=_("the config (its [dashboard] port)"))
    dash.add_argument("--port", type=PORT, metavar="PORT", help=_("the dashboard's port"))
    dash.add_argument("--no-browser", action="store_true",
                      help=_("only check that it answers and print its address"))
    return ap


# -- helpers ------------------------------------------------------------------------------------

def refuse_to_replace(path: str | Path, force: bool) -> None:
    """Every command that writes a user's file refuses to replace one without --force, with
    this one line (issue 32); the check comes before anything starts, so no work is lost."""
    p = Path(path)
    # a file: a device (/dev/null, /dev/full) or a FIFO is written to on purpose
    if not force and p.is_file():
        raise ConfigError(_("{file} is already there; --force replaces it, or choose another "
                            "name").format(file=p))


def _config(args: argparse.Namespace) -> Config:
    from bridge.net.udp import parse_host_port

    # flags > environment > file (--config, else the user's config.toml) > defaults
    cfg = resolve(getattr(args, "config", None))
    set_language(cfg.ui.language)      # the file named with --config has its say too
    src = getattr(args, "source", None)
    to_vmt = parse_host_port(args.vmt, vmt.DRIVER_PORT) if getattr(args, "vmt", None) else None
    if getattr(args, "vmc_target", None) and not getattr(args, "vmc", None) and not (
            cfg.vmc.enabled):
        raise ConfigError(_("--vmc-target needs --vmc HOST[:PORT] (or [sinks.vmc] enabled = "
                            "true)"))
    listen = None
    if getattr(args, "vrchat_listen", None):
        text = args.vrchat_listen
        # 0: any free port (what OSCQuery advertises)
        listen = parse_host_port(text if ":" in text else f"127.0.0.1:{text}", allow_any=True)
    # no port given: 0, which picks the target's own (39540 performer, 39539 marionette)
    vmc = parse_host_port(args.vmc, 0) if getattr(args, "vmc", None) else None
    return with_overrides(
        cfg,
        source={"url": src},
        vmt={"enabled": True, "host": to_vmt[0], "port": to_vmt[1]} if to_vmt else {},
        vmc={"enabled": True if vmc else None, "host": vmc[0] if vmc else None,
             "port": vmc[1] if vmc else None, "target": getattr(args, "vmc_target", None)},
        estimator={"mode": getattr(args, "mode", None)},
        body={"height_m": getattr(args, "height", None)},
        vrchat={"enabled": False if getattr(args, "no_vrchat", False) else None,
                "mode": getattr(args, "vrchat_mode", None),
                # --vmt: SteamVR gets the trackers, so VRChat's own OSC trackers go off (VRChat
                # would show each tracker twice); VRChat keeps the locomotion input
                "trackers": False if to_vmt else None},
        oscquery={"enabled": False if getattr(args, "no_oscquery", False) else None,
                  "receive_host": listen[0] if listen else None,
                  "receive_port": listen[1] if listen else None},
        # without VRChat there is no VRChat pose output to listen for
        poses={"openvr": "off" if getattr(args, "no_openvr", False) else None,
               "vrchat": False if getattr(args, "no_vrchat", False) else None},
    )


def _calibration_file(args: argparse.Namespace, cfg: Config) -> str:
    """--calibration, else the config's source.calibration ("" for neither)."""
    return args.calibration or cfg.source.calibration


def _calibration_for(args: argparse.Namespace, cfg: Config) -> Calibration | None:
    """--calibration or source.calibration, else the user's file for a raw-count source, else
    None (a standing baseline)."""
    source_url = cfg.source.url
    named = _calibration_file(args, cfg)
    if named:
        return load_calibration(named, "--calibration" if args.calibration
                                else "source.calibration")
    if "units=counts" in source_url or not source_url.startswith(("sim://", "replay://")):
        path = default_calibration_path()
        if path.exists():
            _note(f"calibration: {path}")
            return load_calibration(path)
    return None


def _note(line: str) -> None:
    """A start-up note (where the dashboard is, what was found), on stderr: on a terminal, and
    piped or run as a service too (issue 32: it said nothing until it stopped)."""
    if sys.stderr is not None:      # None under pythonw (the tray)
        print(line, file=sys.stderr, flush=True)


def _same_file(a: str | Path, b: str | Path) -> bool:
    pa, pb = Path(a), Path(b)
    return pa.exists() and pb.exists() and pa.resolve() == pb.resolve()


# -- commands -----------------------------------------------------------------------------------

def _start_dashboard(session: object, cfg: Config, args: argparse.Namespace,
                     calibration_path: Path | None = None) -> str | None:
    from bridge.core.paths import config_dir
    from bridge.ui.dashboard.launch import start_dashboard

    if calibration_path is None and not cfg.source.url.startswith(("sim://", "replay://")):
        cal_file = _calibration_file(args, cfg)
        calibration_path = Path(cal_file) if cal_file else default_calibration_path()
    return start_dashboard(session, cfg,  # type: ignore[arg-type]
                           config_path=Path(cfg.path) if cfg.path else config_dir() / CONFIG_FILE,
                           calibration_path=calibration_path,
                           countdown_s=getattr(args, "countdown", 3.0))


def _instance_lock(args: argparse.Namespace, cfg: Config) -> InstanceLock:
    """The config's instance lock, taken: a second bridge on the same config is refused with
    one line naming the running one (runtime/instance.py: AlreadyRunning)."""
    from bridge.core.paths import config_dir
    from bridge.runtime.instance import InstanceLock, lock_path

    path = Path(cfg.path) if cfg.path else config_dir() / CONFIG_FILE
    lock = InstanceLock(lock_path(path, config_dir()))
    source = getattr(args, "source", None) or cfg.source.url
    lock.acquire({"command": f"{args.command} --source {source}"})
    # the only bridge on this config now: what a killed save left beside its files goes
    from bridge.core.atomic import sweep_leftovers

    folders = {config_dir(), path.parent}
    if cfg.source.calibration:
        folders.add(Path(cfg.source.calibration).parent)
    swept = sum(sweep_leftovers(f) for f in folders)
    if swept:
        log.info("removed %d temporary file(s) an interrupted save left", swept)
    return lock


@contextlib.contextmanager
def _one_instance(args: argparse.Namespace, cfg: Config) -> Iterator[InstanceLock]:
    """The config's instance lock, held while the command runs."""
    lock = _instance_lock(args, cfg)
    try:
        yield lock
    finally:
        lock.release()


def cmd_run(args: argparse.Namespace, record_to: str | None = None,
            only_record: bool = False) -> int:
    from bridge.net.udp import parse_host_port
    from bridge.runtime.app import build_session
    from bridge.ui.status_line import StatusLine, format_status, status_lines

    cfg = _config(args)
    if only_record:
        # VRChat follows --vrchat (cmd_record); every other output is off
        cfg = with_overrides(cfg.without_outputs(keep=("vrchat",)),
                             dashboard={"enabled": bool(args.dashboard)})
    if record_to and cfg.source.url.startswith("replay://") and _same_file(
            cfg.source.url[len("replay://"):].split("?")[0], record_to):
        raise ConfigError(_("{file}: recording over the file being replayed would destroy it; "
                            "choose another output").format(file=record_to))
    if record_to:
        refuse_to_replace(record_to, getattr(args, "force", False))
    target = parse_host_port(args.vrchat, vrchat.DEFAULT_SEND_PORT) if args.vrchat else None
    calibration = _calibration_for(args, cfg)
    status = StatusLine()
    with _one_instance(args, cfg) as lock:
        session = build_session(cfg, calibration=calibration, record_to=record_to,
                                vrchat_target=target, extra_sinks=[status], progress=_note)
        service = session.service
        status.bind(service.status)
        # from here on a signal stops the service (its first tick sees it), which closes the
        # session: the axes go to 0 and the trackers off whenever it comes
        with stop_on_signals(service.stop):
            try:
                url = _start_dashboard(session, cfg, args)
                if url:
                    lock.update(dashboard=url)
            except BaseException:
                session.close()
                raise
            for line in session.notes:
                if is_warning(line):
                    print(line, file=sys.stderr)
                else:
                    _note(line)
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

    cfg = _config(args)
    from bridge.runtime.instance import AlreadyRunning

    try:
        lock = _instance_lock(args, cfg)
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
    from bridge.net.udp import parse_host_port
    from bridge.ui.status_line import StatusLine

    calibration = _calibration_for(args, cfg)
    simulated = cfg.source.url.startswith(("sim://", "replay://"))
    # a calibration from the menu replaces the file in use (or the user's), never with a
    # calibration of simulated slippers unless --calibration names where it goes
    cal_file = _calibration_file(args, cfg)
    cal_path = (Path(cal_file) if cal_file
                else None if simulated else default_calibration_path())
    # quiet unless the tray was started from a terminal (started at log-in, its stderr is a
    # session log that a line every 5 s would fill)
    status = StatusLine(plain=False)
    target = parse_host_port(args.vrchat, vrchat.DEFAULT_SEND_PORT) if args.vrchat else None
    if args.record:
        refuse_to_replace(args.record, args.force)
    return _run_tray(args, cfg, calibration, cal_path, status, target, lock)


def _run_tray(args: argparse.Namespace, cfg: Config, calibration: Calibration | None,
              cal_path: Path | None, status: StatusLine, target: tuple[str, int] | None,
              lock: InstanceLock) -> int:
    from bridge.core.paths import config_dir, log_dir
    from bridge.runtime.app import build_session
    from bridge.ui.tray import TrayApp, run_tray

    session = build_session(cfg, calibration=calibration, vrchat_target=target,
                            extra_sinks=[status], allow_uncalibrated=True,
                            record_to=args.record)
    status.bind(session.service.status)
    try:                            # till the tray runs (and closes it), a signal closes it here
        url = _start_dashboard(session, cfg, args, calibration_path=cal_path)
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
                      countdown_s=args.countdown)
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


def cmd_demo(args: argparse.Namespace) -> int:
    from bridge.devtools.mock_vrchat import MockVRChat
    from bridge.runtime.app import build_session
    from bridge.sinks.base import Sink, Tick
    from bridge.ui.liveview import LiveBlock
    from bridge.ui.status_line import status_lines

    source = args.source
    if args.seconds is not None and source == DEMO_SOURCE:
        source += "?loop=1"     # a --seconds longer than the tour: it goes round again
    cfg = with_overrides(defaults(), source={"url": source},
                         vrchat={"mode": args.vrchat_mode}, oscquery={"enabled": False},
                         poses={"openvr": "off", "vrchat": False})
    view = LiveBlock(sys.stdout)

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        class DemoView(Sink):
            name = "view"
            is_output = False          # the terminal's view, not an output (no dashboard row)
            period_s = 0.25

            def __init__(self) -> None:
                super().__init__()
                self._next = 0.0

            def _write(self, tick: Tick) -> None:
                now = time.monotonic()
                if now >= self._next:
                    self._next = now + self.period_s
                    view.draw(_("What VRChat would receive (a mock VRChat on {address}):")
                              .format(address=f"127.0.0.1:{mock.port}")
                              + f"\n{mock.table()}\n\n"
                              + "\n".join(status_lines(service.status())))

            def state(self) -> str:
                return ""

        session = build_session(cfg, vrchat_target=("127.0.0.1", mock.port),
                                vrchat_note=N_("the demo's mock VRChat"), extra_sinks=[DemoView()])
        service = session.service
        # from here a signal stops the service, which closes the session (as in cmd_run)
        with stop_on_signals(service.stop):
            if args.dashboard:
                import tempfile

                from bridge.ui.dashboard.launch import start_dashboard

                # the demo's Save goes to a scratch file, never to the user's own config
                scratch = Path(tempfile.mkdtemp(prefix="slipper-bridge-demo-")) / CONFIG_FILE
                try:
                    url = start_dashboard(
                        session, with_overrides(cfg, dashboard={"port": args.dashboard_port}),
                        config_path=scratch, calibration_path=None)
                except BaseException:
                    session.close()
                    raise
                print(_("dashboard: {url}").format(url=url) if url else session.notes[-1],
                      flush=True)
            started = time.monotonic()
            session.run(seconds=args.seconds)
        time.sleep(0.2)   # let the last datagrams (the zeroed axes) arrive
        view.draw(_("What VRChat received (mock VRChat on {address}):").format(
            address=f"127.0.0.1:{mock.port}") + f"\n{mock.table()}")
        view.close()
    import shutil

    width = max(40, shutil.get_terminal_size().columns - 1)
    print(_("demo: {seconds:.1f} s of {source}, {frames} frames").format(
        seconds=time.monotonic() - started, source=args.source,
        frames=service.status().frames))
    print(fill_cells(mock.summary(), width, initial_indent="  ", subsequent_indent="    "))
    for axis in ("/input/Vertical", "/input/Horizontal", "/input/LookHorizontal"):
        vals = [v[0] for v in mock.values(axis)]
        if vals:
            print(f"  {axis:24s} " + _("min {low:+.2f}  max {high:+.2f}  last {last:+.2f}")
                  .format(low=min(vals), high=max(vals), last=vals[-1]))
    return 1 if mock.invalid else 0


def cmd_mock_vrchat(args: argparse.Namespace) -> int:
    from bridge.devtools.mock_vrchat import MockVRChat
    from bridge.ui.liveview import LiveBlock

    try:
        mock = MockVRChat(args.host, args.port)
    except OSError as e:
        raise BridgeError(str(e.strerror or e)) from None
    view = LiveBlock(sys.stdout)
    stop = {"now": False}
    adv = mdns = None
    with mock, stop_on_signals(lambda: stop.update(now=True)):
        if args.oscquery:
            from bridge.net.oscquery import (
                VRCHAT_PREFIX,
                Mdns,
                OscNode,
                OscQueryAdvertiser,
                unique_name,
            )
            from bridge.protocols.vrchat import known_tracker_addresses

            mdns = Mdns(args.oscquery_interfaces)
            nodes = [OscNode(a, "fff") for a in sorted(known_tracker_addresses())]
            adv = OscQueryAdvertiser(mdns, unique_name(VRCHAT_PREFIX), mock.port, nodes).start()
            print(_("advertising {name} over OSCQuery").format(name=adv.name), file=sys.stderr)
        print(_("mock VRChat listening on {address} (Ctrl-C to stop)").format(
            address=f"{mock.host}:{mock.port}"), file=sys.stderr)
        started = time.monotonic()
        try:
            while not stop["now"]:
                if args.seconds is not None and time.monotonic() - started >= args.seconds:
                    break
                view.draw(mock.table())
                time.sleep(0.25)
        finally:
            view.close()
            if adv is not None:
                adv.close()
            if mdns is not None:
                mdns.close()
    print(mock.summary())
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from bridge.offline.replay import replay_file

    tty = sys.stderr.isatty()

    def progress(rows: int, t_s: float) -> None:
        if tty:
            sys.stderr.write("\r" + _("replayed {rows} rows ({seconds:.0f} s of "
                                       "recording)").format(rows=rows, seconds=t_s))
            sys.stderr.flush()

    if not _same_file(args.input, args.out):    # (replay_file says why it will not do that)
        refuse_to_replace(args.out, args.force)
    cal = load_calibration(args.calibration, "--calibration") if args.calibration else None
    setup = _replay_setup(args)
    summary = replay_file(args.input, args.out, calibration=cal, mode=setup.mode,
                          height_m=setup.height_m, param_overrides=setup.param_overrides,
                          mode_params=setup.mode_params, progress=progress,
                          sidecar=getattr(args, "sidecar", True))
    if tty:
        sys.stderr.write("\r\x1b[K")
    for w in summary.warnings:
        print(warning_line(w), file=sys.stderr)
    from bridge.estimator import ESTIMATORS

    missing = ESTIMATORS[setup.mode].missing(summary.calibration,
                                             setup.mode_params.get(setup.mode))
    if missing:
        print(warning_line(_(missing)), file=sys.stderr)
    print(f"{args.out}: {summary.line()}")
    return 0


def _replay_setup(args: argparse.Namespace) -> EstimatorSetup:
    """The estimator a replay builds: the one the recording ran with (its sidecar), else the
    defaults; --config, then --mode and --height, replace it, each said once on stderr."""
    from dataclasses import replace

    from bridge.offline.replay import EstimatorSetup, recorded_setup

    try:
        recorded = recorded_setup(Path(args.input))
    except BridgeError as e:
        if not (args.config or args.mode):
            raise BridgeError(_("{problem}; or pass --config FILE or --mode to replay without "
                                "it").format(problem=e)) from None
        # what the user gave replaces it anyway: said, and replayed without it
        print(warning_line(_("{problem}; replaying with what you gave").format(problem=e)),
              file=sys.stderr)
        recorded = None
        args.sidecar = False
    if recorded is None and not args.config and not args.mode:
        from bridge.sinks.recorder import meta_path

        if meta_path(Path(args.input)).exists():
            print(_("the recording does not say which estimator made it (recorded before "
                    "issue 30, when the default was paper); replaying with {mode}, the "
                    "default: pass --mode paper for the old one").format(mode=DEFAULT_MODE),
                  file=sys.stderr)
    setup = recorded or EstimatorSetup()
    if args.config:
        cfg = load_config(args.config)
        from bridge.config.schema import mode_params

        setup = EstimatorSetup(cfg.estimator.mode, cfg.body.height_m,
                               cfg.estimator.param_overrides(), mode_params(cfg), args.config)
        if recorded is not None:
            print(_("--config {file}: its estimator ({mode}) and height ({height:.2f} m) replace "
                    "the recording's ({old_mode}, {old_height:.2f} m)").format(
                        file=args.config, mode=setup.mode, height=setup.height_m,
                        old_mode=recorded.mode, old_height=recorded.height_m), file=sys.stderr)
    if args.mode and args.mode != setup.mode:
        if recorded is not None or args.config:
            print(_("--mode {mode} replaces the {old} mode of {origin}").format(
                mode=args.mode, old=setup.mode, origin=setup.origin), file=sys.stderr)
        setup = replace(setup, mode=args.mode)
    if args.height is not None and args.height != setup.height_m:
        if recorded is not None or args.config:
            print(_("--height {height:.2f} replaces the height of {origin} ({old:.2f} m)").format(
                height=args.height, origin=setup.origin, old=setup.height_m), file=sys.stderr)
        setup = replace(setup, height_m=args.height)
    if recorded is not None and recorded.changes:
        print(warning_line(ngettext(
            "the estimator was retuned {count} time during the recording; the replay uses "
            "the settings it started with",
            "the estimator was retuned {count} times during the recording; the replay uses "
            "the settings it started with", recorded.changes).format(count=recorded.changes)),
            file=sys.stderr)
    return setup


def cmd_calibrate(args: argparse.Namespace) -> int:
    from bridge.calibration.capture import (
        PHASE_CAPTURING,
        PHASE_COUNTDOWN,
        CalibrationCapture,
    )
    from bridge.sources import open_source

    if args.mass is not None and not (math.isfinite(args.mass)
                                      and MIN_BODY_KG <= args.mass <= MAX_BODY_KG):
        raise ConfigError(_("--mass {mass:g}: give your body mass in kg ({lo:g}-{hi:g})")
                          .format(mass=args.mass, lo=MIN_BODY_KG, hi=MAX_BODY_KG))
    cfg = resolve(None)       # the user's config: its serial port and calibration file
    if args.source is None and not cfg.source.url.startswith(("sim://", "replay://")):
        args.source = cfg.source.url
    if args.source is None:
        from bridge.sources.serial_ports import find_slippers

        found = find_slippers()
        if found is None:
            raise ConfigError(_("no slippers found on any serial port; plug them in, or pass "
                                "--source PORT ('slipper-bridge ports' lists the ports)"))
        args.source = found.device
        print(_("using the slippers on {port} ({identity})").format(
            port=found.device, identity=found.identity.describe()))
    if args.out:
        out = Path(args.out)
        if out.is_file() and not args.force:
            # a calibration there is what a new one replaces (calibrating again); anything
            # else is a file of the user's
            try:
                load_calibration(out)
            except (CalibrationError, OSError):
                refuse_to_replace(out, args.force)
    elif cfg.source.calibration and not args.source.startswith("sim://"):
        out = Path(cfg.source.calibration)
        out.parent.mkdir(parents=True, exist_ok=True)
    else:
        if args.source.startswith("sim://"):
            raise ConfigError(_("a calibration of simulated slippers would replace your real "
                                "one in {path}; pass --out FILE").format(
                                    path=default_calibration_path()))
        out = default_calibration_path()
        out.parent.mkdir(parents=True, exist_ok=True)
    _check_writable(out, _("the calibration"))     # before the capture, not after it
    tty = sys.stdout.isatty()
    if args.cell_mass is not None and not (math.isfinite(args.cell_mass)
                                           and 0.2 <= args.cell_mass <= 200):
        raise ConfigError(_("--cell-mass {mass:g}: give the reference mass in kg (0.2-200)")
                          .format(mass=args.cell_mass))
    with _one_instance(args, cfg), open_source(args.source) as source:
        if args.cell_mass is not None and source.unit != "counts":
            raise ConfigError(_("--cell-mass needs a source of raw HX711 codes; {source} "
                                "gives kg already").format(source=args.source))
        capture = CalibrationCapture(units=source.unit, user_mass_kg=args.mass,
                                     countdown_s=args.countdown, cell_mass_kg=args.cell_mass,
                                     walk=args.walk)
        last_key = None
        while not capture.done:
            source.follow_calibration_step(capture.step, args.cell_mass)
            frame = source.read(0.2)
            if frame is None:
                if source.finished:
                    break
                continue
            st = capture.feed(frame.values, frame.t_s, frame.status & 0xFF)
            # On a terminal the countdown ticks in place; elsewhere one line per phase.
            # the walk's progress is its clean steps so far
            key = (st.step, st.phase, math.ceil(st.seconds_left) if tty else None, st.strides)
            if key != last_key:
                if tty and st.phase in (PHASE_COUNTDOWN, PHASE_CAPTURING):
                    sys.stdout.write("\r\x1b[K" + st.line())
                else:
                    sys.stdout.write(("\n" if tty and last_key else "") + st.line() + "\n")
                sys.stdout.flush()
                last_key = key
            if capture.failed:
                if source.follows_calibration or not sys.stdin.isatty():
                    return EXIT_USER_ERROR
                input(_("Press Enter to retry this step (Ctrl-C to give up) "))
                capture.retry()
        if tty:
            sys.stdout.write("\n")
    if capture.result is None:
        print(_("calibration not finished; nothing was written"), file=sys.stderr)
        return EXIT_USER_ERROR
    try:
        save_calibration(capture.result, out)
    except OSError as e:
        raise CalibrationError(_("{file}: cannot write the calibration ({error}); the previous "
                                 "calibration, if any, is unchanged").format(
                                     file=out, error=e.strerror or e)) from None
    print(_("calibration written to {file}").format(file=out))
    if source.unit == "counts" and args.cell_mass is None:
        print(_("note: every cell got the nominal scale (times one common factor with --mass); "
                "cells that differ by a few percent read as a twist and turn the avatar. Run "
                "again with --cell-mass KG and a reference mass to give each cell its own "
                "scale."), file=sys.stderr)
    return 0


def _check_writable(path: Path, what: str) -> None:
    """A ConfigError now if ``path`` could not be written later: no folder, not a folder, or
    no permission (a scratch file is made and removed beside it)."""
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise ConfigError(_("{file}: a folder; give a file name for {what}").format(
            file=path, what=what))
    if not folder.is_dir():
        raise ConfigError(_("{file}: cannot write {what} there (the folder {folder} does not "
                            "exist)").format(file=path, what=what, folder=folder))
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".slipper-check-"):
            pass
    except OSError as e:
        raise ConfigError(_("{file}: cannot write {what} there ({error})").format(
            file=path, what=what, error=e.strerror or e)) from None


def cmd_ports(args: argparse.Namespace) -> int:
    from bridge.sources.serial_ports import list_ports, probe, probe_why

    targets = args.port or None
    rows = list_ports() if targets is None else []
    if targets is None and not rows:
        print(_("no serial ports found (are the slippers plugged in? on Linux, is your user in "
                "the 'dialout' group?)"))
        return 0
    for info in rows:
        line = f"{info.device:16s} {info.vid_pid:9s} {info.description}"
        if not args.no_probe:
            ident = probe(info.device, args.baud)
            line += "  -> " + (ident.describe() if ident else _("no answer (not slippers)"))
        print(line)
    rc = 0
    for t in targets or []:
        ident, why = probe_why(t, args.baud)
        if why:
            print(f"{t:16s} -> " + _("cannot open it: {why}").format(why=why))
            rc = EXIT_USER_ERROR
            continue
        print(f"{t:16s} -> " + (ident.describe() if ident else _("no answer (not slippers)")))
    return rc


def cmd_config(args: argparse.Namespace) -> int:
    from bridge.core.atomic import atomic_write_text
    from bridge.core.paths import config_dir

    path = Path(args.config) if args.config else config_dir() / CONFIG_FILE
    if args.action == "path":
        print(path)
        return 0
    if args.action == "init":
        refuse_to_replace(path, args.force)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, to_toml(defaults()))
        print(_("wrote the defaults to {file}").format(file=path))
        return 0
    if args.action == "validate":
        load_config(path)
        print(_("{file}: valid").format(file=path))
        return 0
    if args.action == "upgrade":
        return _upgrade_config(path)
    # show: what a run would use, after the environment and the file
    print(to_toml(resolve(path if path.exists() else None)), end="")
    return 0


def _upgrade_config(path: Path) -> int:
    """Rewrite an older file in the current version (config.edit.upgrade_file); say what
    happened."""
    from bridge.config import CONFIG_VERSION, upgrade_file

    done = upgrade_file(path, DEFAULT_MODE)
    if done.backup is None:
        print(_("{file}: already version {version}").format(file=path, version=CONFIG_VERSION))
        return 0
    for note in done.notes:
        print(f"{path}: {note}")
    if done.in_place:
        print(_("{file}: upgraded from version {old} to {new} in place (comments kept); the old "
                "file is {backup}").format(file=path, old=done.old_version, new=CONFIG_VERSION,
                                           backup=done.backup))
        return 0
    print(_("{file}: upgraded from version {old} to {new} (every key written out, comments "
            "not kept); the old file is {backup}").format(file=path, old=done.old_version,
                                                          new=CONFIG_VERSION,
                                                          backup=done.backup))
    return 0


def cmd_steamvr(args: argparse.Namespace) -> int:
    from bridge.core.paths import config_dir
    from bridge.ui import autostart

    url = resolve(None).source.url
    if args.action == "install" and url.startswith(("sim://", "replay://")):
        print(warning_line(_(
            "the configured source is {url}, not your slippers: SteamVR would start a "
            "simulated walk. Set [source] url to their port in {file} ('slipper-bridge ports' "
            "finds it; 'slipper-bridge config init' writes the file).").format(
                url=url, file=config_dir() / CONFIG_FILE)), file=sys.stderr)
    print(autostart.install() if args.action == "install" else autostart.uninstall())
    return 0


def cmd_import_gaitpdb(args: argparse.Namespace) -> int:
    from bridge.offline.gaitpdb import load_record, write_load_csv

    refuse_to_replace(args.out, args.force)
    rec = load_record(args.input)
    write_load_csv(rec, args.out)
    print(f"{args.out}: " + _("{rows} rows ({seconds:.1f} s), loads scaled to {kg:g} kg").format(
        rows=len(rec.t_s), seconds=rec.t_s[-1] - rec.t_s[0], kg=rec.mass_kg))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from bridge.offline.evaluation import SUITE, evaluate, heldout, legend, table
    from bridge.offline.evaluation import folds as folds_mod

    gaitpdb: Path | None
    if args.gaitpdb:
        given = Path(args.gaitpdb)
        if not given.is_dir() or not any(given.glob("*_??.txt")):
            raise ConfigError(f"{given}: " + _("no gaitpdb records (*_NN.txt) there"))
        gaitpdb = given
    else:
        default = folds_mod.shared_data() / "gaitpdb"
        gaitpdb = default if any(default.glob("*_??.txt")) else None
    users = heldout.DEFAULT_USERS if args.users is None else args.users
    if users < 0:
        raise ConfigError("--users: " + _("expected 0 or more simulated users"))
    data = Path(args.data) if args.data else folds_mod.shared_data()
    if args.data and not data.is_dir():
        raise ConfigError(f"{data}: " + _("no such folder (expected one holding gaitpdb/ and "
                                          "gaitpdb-more/)"))
    modes = MODES if args.mode == "both" else (args.mode,)
    n = len(SUITE) + (len(list(gaitpdb.glob("*_??.txt"))) if gaitpdb else 0)
    print(ngettext("{cases} cases x {modes} mode; real records: {records}",
                   "{cases} cases x {modes} modes; real records: {records}", len(modes)).format(
        cases=n, modes=len(modes), records=gaitpdb or _("none found")), file=sys.stderr)
    progress = _Progress()
    try:
        results = evaluate(modes, gaitpdb, progress=progress)
    finally:
        progress.close()
    print(table(results))
    print(legend())
    if users == 0:
        return 0
    fold_records = folds_mod.records(data)
    found = sum(len(v) for v in fold_records.values())
    print(_("held out: {users} simulated users (bridge/loadgen.py), {records} real records in "
            "folds under {data}").format(users=users, records=found, data=data),
          file=sys.stderr)
    progress = _Progress()
    try:
        pop = heldout.population(modes, users, first_seed=args.first_user, progress=progress)
        real = heldout.real(modes, {k: v for k, v in fold_records.items() if v}, progress)
    finally:
        progress.close()
    text, _met = heldout.held_out_table(pop, real, modes, users, args.first_user)
    print()
    print(text)
    print(heldout.LEGEND)
    return 0


class _Progress:
    """Where a long command is: one line redrawn in place on a terminal, else a line each."""

    def __init__(self) -> None:
        from bridge.ui.liveview import LiveBlock

        self._view = LiveBlock(sys.stderr)

    def __call__(self, line: str) -> None:
        if self._view.enabled:
            self._view.draw(line)
        else:
            print(f"  {line}", file=sys.stderr, flush=True)

    def close(self) -> None:
        self._view.clear()


def cmd_scenarios() -> int:
    from bridge.sources.sim import TOUR

    for name in SCENARIOS:
        print(name)
    print(_("tour plays: {parts}").format(parts=", ".join(f"{n} {d:g}s" for n, d in TOUR)))
    return 0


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
            from bridge.ui.launch import silence_stdout

            silence_stdout()
            return EXIT_BROKEN_PIPE
        except OSError as e:
            where = f"{e.filename}: " if e.filename else ""
            return _fail(f"{where}{e.strerror or e}")
        except KeyboardInterrupt:
            print("\n" + _("interrupted; nothing more was written"), file=sys.stderr)
            return EXIT_INTERRUPTED


def entry() -> None:
    """The console command's entry, kept for old installs (bridge/ui/launch.py)."""
    from bridge.ui.launch import entry as launch

    launch()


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


if __name__ == "__main__":
    sys.exit(main())
