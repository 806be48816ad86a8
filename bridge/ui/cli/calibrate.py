"""``calibrate``: the guided capture on the command line, from its own source."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from bridge.config import resolve
from bridge.core.calibration import MAX_BODY_KG, MIN_BODY_KG, load_calibration, save_calibration
from bridge.core.errors import CalibrationError, ConfigError
from bridge.core.i18n import _
from bridge.core.paths import default_calibration_path
from bridge.ui.cli.flags import check_writable, one_instance, refuse_to_replace
from bridge.ui.signals import EXIT_USER_ERROR


def cmd_calibrate(args: argparse.Namespace) -> int:
    from bridge.calibration.capture import PHASE_CAPTURING, PHASE_COUNTDOWN, CalibrationCapture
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
    check_writable(out, _("the calibration"))     # before the capture, not after it
    tty = sys.stdout.isatty()
    if args.cell_mass is not None and not (math.isfinite(args.cell_mass)
                                           and 0.2 <= args.cell_mass <= 200):
        raise ConfigError(_("--cell-mass {mass:g}: give the reference mass in kg (0.2-200)")
                          .format(mass=args.cell_mass))
    with one_instance(args, cfg), open_source(args.source) as source:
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
