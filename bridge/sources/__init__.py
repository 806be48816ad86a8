"""Sources of load frames, chosen by URL. Backends are imported only when asked for, so a
missing optional package breaks only the backend that needs it.

``sim://SCENARIO``, ``replay://FILE.csv``, ``serial://PORT?baud=N``, a bare serial port
(``COM3``, ``/dev/ttyUSB0``) and pyserial's own URLs (``loop://``, ``socket://host:port``,
``rfc2217://``, ``hwgrep://``...) for the slipper device.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from bridge.core.errors import ConfigError
from bridge.core.frames import LoadFrame
from bridge.core.i18n import _
from bridge.sources.base import UNIT_COUNTS, UNIT_KG, Source
from bridge.sources.urls import parse_source_url

_SERIAL = ("bridge.sources.slipper_serial", "open_serial")
# pyserial's own URL schemes, opened by the serial source too
PYSERIAL_SCHEMES = ("loop", "socket", "rfc2217", "hwgrep", "spy", "alt", "cp2110")
# scheme -> (module, opener function)
BACKENDS: dict[str, tuple[str, str]] = {
    "sim": ("bridge.sources.sim", "open_sim"),
    "replay": ("bridge.sources.replay", "open_replay"),
    "serial": _SERIAL,
    **{s: _SERIAL for s in PYSERIAL_SCHEMES},
}


def open_source(url: str, **kw: object) -> Source:
    """Open the source named by ``url`` (``sim://tour``, ``replay://FILE.csv``, ``COM3``...)."""
    if "://" not in url and url.strip():
        from bridge.sources.slipper_serial import open_bare_port

        return open_bare_port(url.strip(), **kw)
    parsed = parse_source_url(url)
    if parsed.scheme not in BACKENDS:
        raise ConfigError(f"{url}: " + _(
            "unknown source type {scheme}; use one of {schemes} or a serial port name").format(
                scheme=repr(parsed.scheme), schemes=", ".join(f"{s}://" for s in BACKENDS)))
    module_name, func = BACKENDS[parsed.scheme]
    module = importlib.import_module(module_name)
    opener: Callable[..., Source] = getattr(module, func)
    return opener(parsed, **kw)


__all__ = ["BACKENDS", "UNIT_COUNTS", "UNIT_KG", "LoadFrame", "Source", "open_source"]
