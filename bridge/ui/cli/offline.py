"""The commands over files: ``replay``, ``import-gaitpdb``, ``evaluate`` and ``scenarios``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from bridge.config import load_config
from bridge.core.calibration import load_calibration
from bridge.core.errors import BridgeError, ConfigError
from bridge.core.i18n import _, ngettext, warning_line
from bridge.estimator import DEFAULT_MODE, MODES
from bridge.sources.sim import SCENARIOS
from bridge.ui.cli.flags import refuse_to_replace, same_file

if TYPE_CHECKING:
    from bridge.offline.replay import EstimatorSetup


def cmd_replay(args: argparse.Namespace) -> int:
    from bridge.offline.replay import replay_file

    tty = sys.stderr.isatty()

    def progress(rows: int, t_s: float) -> None:
        if tty:
            sys.stderr.write("\r" + _("replayed {rows} rows ({seconds:.0f} s of "
                                       "recording)").format(rows=rows, seconds=t_s))
            sys.stderr.flush()

    if not same_file(args.input, args.out):    # (replay_file says why it will not do that)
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


def cmd_import_gaitpdb(args: argparse.Namespace) -> int:
    from bridge.offline.gaitpdb import load_record, write_load_csv

    refuse_to_replace(args.out, args.force)
    rec = load_record(args.input)
    write_load_csv(rec, args.out)
    print(f"{args.out}: " + _("{rows} rows ({seconds:.1f} s), loads scaled to {kg:g} kg").format(
        rows=len(rec.t_s), seconds=rec.t_s[-1] - rec.t_s[0], kg=rec.mass_kg))
    return 0


def _evaluate_board(users: int, first_user: int, data: Path) -> int:
    """``evaluate --board``: the default mode on balance boards (docs/board.md)."""
    from bridge.offline.evaluation import board, table
    from bridge.offline.evaluation import folds as folds_mod

    progress = _Progress()
    try:
        results = board.suite(progress=progress)
    finally:
        progress.close()
    print(table(results))
    if users:
        progress = _Progress()
        try:
            pop = board.population(users, first_user, progress=progress)
        finally:
            progress.close()
        print()
        print(board.table(pop, users))
    fold_records = folds_mod.records(data)
    if any(fold_records.values()):
        progress = _Progress()
        try:
            text = board.real(fold_records, progress=progress)
        finally:
            progress.close()
        print()
        print(text)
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
    if args.board:
        return _evaluate_board(users, args.first_user, data)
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
