"""From the flags to what a command runs on: the config (flags > environment > file >
defaults), the calibration, the targets given, the instance lock, and the checks every command
makes before it writes a user's file."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from bridge.config import CONFIG_FILE, Config, resolve, with_overrides
from bridge.core.calibration import Calibration, load_calibration
from bridge.core.errors import ConfigError
from bridge.core.i18n import _, set_language
from bridge.core.paths import default_calibration_path
from bridge.protocols import vmt, vrchat
from bridge.sinks.registry import FoundTarget
from bridge.sources import describe_source

if TYPE_CHECKING:
    from bridge.runtime.instance import InstanceLock

log = logging.getLogger("bridge")


def refuse_to_replace(path: str | Path, force: bool) -> None:
    """Every command that writes a user's file refuses to replace one without --force, with
    this one line (issue 32); the check comes before anything starts, so no work is lost."""
    p = Path(path)
    # a file: a device (/dev/null, /dev/full) or a FIFO is written to on purpose
    if not force and p.is_file():
        raise ConfigError(_("{file} is already there; --force replaces it, or choose another "
                            "name").format(file=p))


def config_from_args(args: argparse.Namespace) -> Config:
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


def calibration_file(args: argparse.Namespace, cfg: Config) -> str:
    """--calibration, else the config's source.calibration ("" for neither)."""
    return args.calibration or cfg.source.calibration


def calibration_for(args: argparse.Namespace, cfg: Config) -> Calibration | None:
    """--calibration or source.calibration, else the user's file for a raw-count source or a
    device of its own layout (a board's), else None (a standing baseline)."""
    source_url = cfg.source.url
    named = calibration_file(args, cfg)
    if named:
        return load_calibration(named, "--calibration" if args.calibration
                                else "source.calibration")
    info = describe_source(source_url)
    # a raw-count source needs its tare; a device of another layout (a board) has its own file
    if info.needs_tare or (info.device and info.layout.name != "slippers"):
        path = default_calibration_path(info.layout.name)
        if path.exists():
            note(f"calibration: {path}")
            return load_calibration(path)
    return None


def note(line: str) -> None:
    """A start-up note (where the dashboard is, what was found), on stderr: on a terminal, and
    piped or run as a service too (issue 32: it said nothing until it stopped)."""
    if sys.stderr is not None:      # None under pythonw (the tray)
        print(line, file=sys.stderr, flush=True)


def same_file(a: str | Path, b: str | Path) -> bool:
    pa, pb = Path(a), Path(b)
    return pa.exists() and pb.exists() and pa.resolve() == pb.resolve()


def flag_targets(args: argparse.Namespace) -> dict[str, FoundTarget]:
    """Where outputs send as the flags give it (``--vrchat HOST[:PORT]``), by output."""
    if not getattr(args, "vrchat", None):
        return {}
    from bridge.net.udp import parse_host_port

    host, port = parse_host_port(args.vrchat, vrchat.DEFAULT_SEND_PORT)
    return {"vrchat": FoundTarget(host, port, "--vrchat")}


def check_writable(path: Path, what: str) -> None:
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


def instance_lock(args: argparse.Namespace, cfg: Config) -> InstanceLock:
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
def one_instance(args: argparse.Namespace, cfg: Config) -> Iterator[InstanceLock]:
    """The config's instance lock, held while the command runs."""
    lock = instance_lock(args, cfg)
    try:
        yield lock
    finally:
        lock.release()
