"""The command line's arguments: every command's flags, their checks and help, and a parser
that answers a mistyped flag or command with one line (and a "did you mean")."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import NoReturn

from bridge import __version__
from bridge.config import CONFIG_FILE, resolve
from bridge.core.i18n import N_, _, wrap_cells
from bridge.core.paths import default_calibration_path
from bridge.estimator import DEFAULT_MODE, MODES
from bridge.net.port_owner import DASHBOARD_PORT
from bridge.protocols import vrchat
from bridge.ui.signals import EXIT_USER_ERROR

DEFAULT_SOURCE = "sim://tour"


DEMO_SOURCE = "sim://tour"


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


def _add_record_args(p: argparse.ArgumentParser) -> None:
    """``run``'s and ``tray``'s recording, which only replaces a file when asked."""
    p.add_argument("--record", metavar="FILE.csv", help=_("also record the loads to FILE.csv"))
    p.add_argument("--force", action="store_true",
                   help=_("replace the --record file if it exists"))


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
    _add_record_args(run)

    tray = sub.add_parser("tray", help=_("run the bridge in the background with a tray icon and "
                                       "menu (extra 'tray')"))
    _add_live_args(tray, _("default: {source}").format(source=_default_source()))
    _add_record_args(tray)
    tray.add_argument("--countdown", type=COUNTDOWN, default=3.0, metavar="S",
                      help=_("calibration from the menu: seconds to get ready before each step "
                           "(default: %(default)s)"))
    tray.add_argument("--mass", type=MASS, metavar="KG",
                      help=_("calibration from the menu: your body mass, as calibrate --mass"))
    tray.add_argument("--cell-mass", type=MASS, metavar="KG",
                      help=_("calibration from the menu: a reference mass for each cell's own "
                           "scale, as calibrate --cell-mass"))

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
                            "else {path}, or for a balance board {board}, which a "
                            "calibration replaces)").format(
                                path=default_calibration_path(),
                                board=default_calibration_path("board").name))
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
    ev.add_argument("--board", action="store_true",
                    help=_("measure the default mode on a balance board instead: the suite on "
                         "a rigid, a middling and a soft simulated board, the board users of "
                         "the held-out population and the real walks through a board"))

    sub.add_parser("scenarios", help=_("list the simulated scenarios (sim://NAME)"))
    dash = sub.add_parser("dashboard", help=_("open the running bridge's live dashboard in the "
                                            "browser"))
    dash.add_argument("--config", metavar="FILE", help=_("the config (its [dashboard] port)"))
    dash.add_argument("--port", type=PORT, metavar="PORT", help=_("the dashboard's port"))
    dash.add_argument("--no-browser", action="store_true",
                      help=_("only check that it answers and print its address"))
    return ap
