"""Older configuration files brought up to this version (``MIGRATIONS``); a newer one is refused
with a clear message."""

from __future__ import annotations

from typing import Any

from bridge.config.schema import ENDPOINT, SINKS, SINKS_TABLE
from bridge.core.errors import ConfigError
from bridge.core.i18n import _

CONFIG_VERSION = 2


def _v1_to_v2(data: dict[str, Any]) -> dict[str, Any]:
    """Version 2 gathered the outputs under [sinks]: [vrchat], [vmt], [vmc] became
    [sinks.vrchat], [sinks.vmt], [sinks.vmc] and [[endpoint]] became [[sinks.endpoint]]."""
    out = dict(data)
    sinks = {}
    for name in (*SINKS, ENDPOINT):
        if name in out:
            sinks[name] = out.pop(name)
    if sinks:
        if SINKS_TABLE in out:
            raise ConfigError(_("[sinks] is a version 2 table, but the file is read as version "
                                "1 (it has {tables}): write version = 2 at the top and move "
                                "those under [sinks]").format(
                                    tables=", ".join(f"[{n}]" for n in sinks)))
        out[SINKS_TABLE] = sinks
    return out


# version n -> a function turning a version-n table into a version n+1 table; each change of
# format adds its step here, and a test loading a file of the old version.
MIGRATIONS: dict[int, Any] = {1: _v1_to_v2}


def migrate(data: dict[str, Any], src: str) -> dict[str, Any]:
    """Bring a parsed file up to CONFIG_VERSION (a file without ``version`` is version 1)."""
    version = data.pop("version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ConfigError(_("{file}: version: {version!r} is not a configuration version")
                          .format(file=src, version=version))
    if version > CONFIG_VERSION:
        raise ConfigError(_("{file}: version {version} is newer than this slipper-bridge reads "
                            "({current}); update slipper-bridge or rewrite the file").format(
                                file=src, version=version, current=CONFIG_VERSION))
    while version < CONFIG_VERSION:
        data = MIGRATIONS[version](data)
        version += 1
    return data
