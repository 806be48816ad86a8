"""Sources of load frames, chosen by URL. Backends are imported only when asked for, so a
missing optional package breaks only the backend that needs it.

``sim://SCENARIO``, ``replay://FILE.csv``, ``board://`` (a Wii Balance Board, through
hidapi), ``serial://PORT?baud=N``, a bare serial port
(``COM3``, ``/dev/ttyUSB0``) and pyserial's own URLs (``loop://``, ``socket://host:port``,
``rfc2217://``, ``hwgrep://``...) for the slipper device.

Installed packages add schemes through the ``slipper_bridge.sources`` entry-point group (as
python-can's ``can.interface``): the entry's name is the scheme, its value the opener, which
takes the parsed URL (``bridge.sources.urls.SourceUrl``)::

    [project.entry-points."slipper_bridge.sources"]
    ramp = "ramp_source:open_ramp"          # ramp://?seconds=4

A built-in scheme is never replaced by one installed. What a source is before it is opened
(``describe_source``: its sensor layout, whether it is the user's own device, its unit) comes
from its backend's describer; an installed opener may carry one as its ``describe``
attribute, and one without is taken for a device of the slippers' layout giving raw codes.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from bridge.core.errors import ConfigError
from bridge.core.frames import LoadFrame
from bridge.core.i18n import _
from bridge.sources.base import UNIT_COUNTS, UNIT_KG, Source, SourceInfo
from bridge.sources.urls import parse_source_url

_SERIAL = ("bridge.sources.slipper_serial", "open_serial")
# pyserial's own URL schemes, opened by the serial source too
PYSERIAL_SCHEMES = ("loop", "socket", "rfc2217", "hwgrep", "spy", "alt", "cp2110")
# scheme -> (module, opener function)
BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("bridge.sources.sim", "open_sim"),
    "replay": ("bridge.sources.replay", "open_replay"),
    "board": ("bridge.sources.board_hid", "open_board"),
    "serial": _SERIAL,
    **{s: _SERIAL for s in PYSERIAL_SCHEMES},
}


# scheme -> (module, describer function): what the source is, from its URL alone
DESCRIBERS: dict[str, tuple[str, str]] = {
    "sim": ("bridge.sources.sim", "describe_sim"),
    "replay": ("bridge.sources.replay", "describe_replay"),
    "board": ("bridge.sources.board_hid", "describe_board"),
}

ENTRY_POINT_GROUP = "slipper_bridge.sources"


def _installed(scheme: str) -> Callable[..., Source] | None:
    """The opener an installed package declares for ``scheme``, None when none does."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP, name=scheme):
        try:
            opener: Callable[..., Source] = ep.load()
        except Exception as e:
            raise ConfigError(_("{scheme}:// is installed by a package that fails to load "
                                "({value}: {problem})").format(
                                    scheme=scheme, value=ep.value, problem=e)) from None
        return opener
    return None


def schemes() -> list[str]:
    """Every source scheme: the built-in ones, then the installed ones."""
    from importlib.metadata import entry_points

    installed = sorted({ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)} - set(BACKENDS))
    return [*BACKENDS, *installed]


def open_source(url: str, **kw: object) -> Source:
    """Open the source named by ``url`` (``sim://tour``, ``replay://FILE.csv``, ``COM3``...)."""
    if "://" not in url and url.strip():
        from bridge.sources.slipper_serial import open_bare_port

        return open_bare_port(url.strip(), **kw)
    parsed = parse_source_url(url)
    if parsed.scheme in BACKENDS:
        module_name, func = BACKENDS[parsed.scheme]
        opener: Callable[..., Source] | None = getattr(importlib.import_module(module_name), func)
    else:
        opener = _installed(parsed.scheme)
    if opener is None:
        raise ConfigError(f"{url}: " + _(
            "unknown source type {scheme}; use one of {schemes} or a serial port name").format(
                scheme=repr(parsed.scheme), schemes=", ".join(f"{s}://" for s in schemes())))
    return opener(parsed, **kw)


def describe_source(url: str) -> SourceInfo:
    """What the source ``url`` names is, without opening it: the command line asks this
    instead of guessing from the scheme (a serial port and any unknown scheme: the user's
    slippers, giving raw codes)."""
    if "://" not in url:
        return SourceInfo()                    # a bare serial port: the slippers
    try:
        parsed = parse_source_url(url)
    except ConfigError:
        return SourceInfo()                    # opening it will say what is wrong
    if parsed.scheme in DESCRIBERS:
        module_name, func = DESCRIBERS[parsed.scheme]
        describe: Callable[..., SourceInfo] = getattr(importlib.import_module(module_name), func)
        return describe(parsed)
    if parsed.scheme not in BACKENDS:
        try:
            opener = _installed(parsed.scheme)
        except ConfigError:
            opener = None
        own = getattr(opener, "describe", None)
        if callable(own):
            info = own(parsed)
            if isinstance(info, SourceInfo):
                return info
    return SourceInfo()


__all__ = ["BACKENDS", "DESCRIBERS", "ENTRY_POINT_GROUP", "UNIT_COUNTS", "UNIT_KG", "LoadFrame",
           "Source", "SourceInfo", "describe_source", "open_source", "schemes"]
