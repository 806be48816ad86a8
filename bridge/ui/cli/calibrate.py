"""``calibrate``: the guided capture on the command line, from its own source."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from bridge.config import resolve
from bridge.core.calibration import load_calibration
from bridge.core.errors import CalibrationError, ConfigError
from bridge.core.i18n import _
from bridge.core.paths import default_calibration_path
from bridge.ui.cli.flags import check_writable, one_instance, refuse_to_replace
from bridge.ui.signals import EXIT_USER_ERROR


def cmd_calibrate(args: argparse.Namespace) -> int:
    from bridge.calibration.steps import PHASE_CAPTURING, PHASE_COUNTDOWN
    from bridge.runtime.live_calibration import LiveCalibration, check_masses
    from bridge.sources import describe_source, open_source

    check_masses(None, args.mass, args.cell_mass)        # before anything is opened
    cfg = resolve(None)       # the user's config: its serial port and calibration file
    if args.source is None and describe_source(cfg.source.url).device:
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
    elif cfg.source.calibration and describe_source(args.source).device:
        out = Path(cfg.source.calibration)
        out.parent.mkdir(parents=True, exist_ok=True)
    else:
        info = describe_source(args.source)
        if not info.device:
            raise ConfigError(_("{source} is not your own device: its calibration would "
                                "replace your real one in {path}; pass --out FILE").format(
                                    source=args.source,
                                    path=default_calibration_path(info.layout.name)))
        out = default_calibration_path(info.layout.name)
        out.parent.mkdir(parents=True, exist_ok=True)
    check_writable(out, _("the calibration"))     # before the capture, not after it
    tty = sys.stdout.isatty()
    with one_instance(args, cfg), open_source(args.source) as source:
        check_masses(source, args.mass, args.cell_mass)
        # the same driver as the tray's and the dashboard's Calibrate (runtime/live_calibration)
        live = LiveCalibration(source, out, countdown_s=args.countdown, user_mass_kg=args.mass,
                               walk=args.walk, cell_mass_kg=args.cell_mass)
        live.begin()
        last_key = None
        while not live.done:
            frame = source.read(0.2)
            if frame is None:
                if source.finished:
                    break
                continue
            live.feed(frame)
            st = live.status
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
            if live.failed:
                if source.follows_calibration or not sys.stdin.isatty():
                    return EXIT_USER_ERROR
                input(_("Press Enter to retry this step (Ctrl-C to give up) "))
                live.retry()
        if tty:
            sys.stdout.write("\n")
    if live.result is None:
        print(_("calibration not finished; nothing was written"), file=sys.stderr)
        return EXIT_USER_ERROR
    print(_("calibration written to {file}").format(file=out))
    for line in live.capture.notes:
        print(_("note: {what}").format(what=line), file=sys.stderr)
    if source.unit == "counts" and args.cell_mass is None:
        print(_("note: every cell got the nominal scale (times one common factor with --mass); "
                "cells that differ by a few percent read as a twist and turn the avatar. Run "
                "again with --cell-mass KG and a reference mass to give each cell its own "
                "scale."), file=sys.stderr)
    return 0
