"""Older configuration files brought up to this version (``MIGRATIONS``); a newer one is refused
with a clear message."""

from __future__ import annotations

from typing import Any

from bridge.config.schema import ENDPOINT, SINKS, SINKS_TABLE
from bridge.core.errors import ConfigError
from bridge.core.i18n import _

CONFIG_VERSION = 3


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


# what moved to [body] in version 3: {version 2 table: keys}
BODY_KEYS_V2 = {"estimator": ("height_m",),
                f"{SINKS_TABLE}.vrchat": ("foot_tracker_height_m", "head_offset_m")}


def _v2_to_v3(data: dict[str, Any]) -> dict[str, Any]:
    """Version 3 gathered what the outputs share about the body under [body]: the height
    ([estimator] height_m), the foot trackers' height and the head offset (both
    [sinks.vrchat])."""
    out = dict(data)
    if "body" in out:
        raise ConfigError(_("[body] is a version 3 table, but the file is read as version 2: "
                            "write version = 3 at the top and move height_m, "
                            "foot_tracker_height_m and head_offset_m under [body]"))
    body: dict[str, Any] = {}
    for table, keys in BODY_KEYS_V2.items():
        parent: dict[str, Any] = out
        *above, name = table.split(".")
        for part in above:          # each level copied, so the caller's tables stay whole
            if not isinstance(parent.get(part), dict):
                break
            parent[part] = dict(parent[part])
            parent = parent[part]
        else:
            section = parent.get(name)
            if isinstance(section, dict) and any(k in section for k in keys):
                parent[name] = {k: v for k, v in section.items() if k not in keys}
                body.update({k: section[k] for k in keys if k in section})
    if body:
        out["body"] = body
    return out


# version n -> a function turning a version-n table into a version n+1 table; each change of
# format adds its step here, and a test loading a file of the old version.
MIGRATIONS: dict[int, Any] = {1: _v1_to_v2, 2: _v2_to_v3}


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
