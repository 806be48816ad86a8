"""Setting up: ``ports`` (the serial ports and what answers on each), ``config`` (show, init,
upgrade) and ``steamvr`` (start with SteamVR)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.config import CONFIG_FILE, defaults, load_config, resolve, to_toml
from bridge.core.i18n import _, warning_line
from bridge.estimator import DEFAULT_MODE
from bridge.sources import describe_source
from bridge.ui.cli.flags import refuse_to_replace
from bridge.ui.signals import EXIT_USER_ERROR


def cmd_ports(args: argparse.Namespace) -> int:
    from bridge.sources.board_hid import list_boards
    from bridge.sources.serial_ports import list_ports, probe, probe_why

    targets = args.port or None
    rows = list_ports() if targets is None else []
    boards = (list_boards() or []) if targets is None else []
    if targets is None and not rows:
        print(_("no serial ports found (are the slippers plugged in? on Linux, is your user in "
                "the 'dialout' group?)"))
    for line in boards:                  # balance boards: Bluetooth HID, not serial ports
        print(line)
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
    if args.action == "install" and not describe_source(url).device:
        print(warning_line(_(
            "the configured source is {url}, not your slippers: SteamVR would start a "
            "simulated walk. Set [source] url to their port in {file} ('slipper-bridge ports' "
            "finds it; 'slipper-bridge config init' writes the file).").format(
                url=url, file=config_dir() / CONFIG_FILE)), file=sys.stderr)
    print(autostart.install() if args.action == "install" else autostart.uninstall())
    return 0
