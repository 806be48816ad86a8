"""Older configuration files brought up to this version (``MIGRATIONS``); a newer one is refused
with a clear message."""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

from bridge.core.errors import ConfigError
from bridge.core.i18n import _

CONFIG_VERSION = 4
SINKS_TABLE = "sinks"
# the outputs of version 1, at the top level then: [vrchat], [vmt], [vmc], [[endpoint]]
V1_SINKS = ("vrchat", "vmt", "vmc")
V1_ENDPOINT = "endpoint"


def _v1_to_v2(data: dict[str, Any]) -> dict[str, Any]:
    """Version 2 gathered the outputs under [sinks]: [vrchat], [vmt], [vmc] became
    [sinks.vrchat], [sinks.vmt], [sinks.vmc] and [[endpoint]] became [[sinks.endpoint]]."""
    out = dict(data)
    sinks = {}
    for name in (*V1_SINKS, V1_ENDPOINT):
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


def move_to_body(data: Any, new_table: Callable[[], Any]) -> None:
    """Move version 2's keys that version 3 keeps under [body] there, in place. ``data`` is a
    parsed file: tomllib's dicts (``migrate``), or tomlkit's document, whose items keep their
    comments as they move (``edit``); ``new_table`` makes the [body] table when there is none.
    A table that is not a table (``estimator = 3``) is left for the loader to name."""
    moved = []
    for table, keys in BODY_KEYS_V2.items():
        node: Any = data
        for part in table.split("."):
            node = node.get(part) if hasattr(node, "get") else None
            if node is None:
                break
        for key in keys:
            if hasattr(node, "get") and key in node:
                moved.append((key, node[key]))
                del node[key]
    if moved:
        body = data.get("body")
        if body is None:
            body = data["body"] = new_table()
        for key, value in moved:
            body[key] = value


def _v2_to_v3(data: dict[str, Any]) -> dict[str, Any]:
    """Version 3 gathered what the outputs share about the body under [body]: the height
    ([estimator] height_m), the foot trackers' height and the head offset (both
    [sinks.vrchat])."""
    if "body" in data:
        raise ConfigError(_("[body] is a version 3 table, but the file is read as version 2: "
                            "write version = 3 at the top and move height_m, "
                            "foot_tracker_height_m and head_offset_m under [body]"))
    out = copy.deepcopy(data)     # the caller's tables stay whole
    move_to_body(out, dict)
    return out


# the estimator a file that names none gets: "paper" up to version 3, "improved" from 4 on
OLD_DEFAULT_MODE = "paper"


def _v3_to_v4(data: dict[str, Any]) -> dict[str, Any]:
    """Version 4 changed what a file that names no estimator mode gets: ``improved`` (issue
    30), where version 3 gave ``paper``. The tables are unchanged: a file that never chose a
    mode moves to the new default, one that names ``paper`` keeps it (``upgrade_notes`` says
    so once, when ``config upgrade`` brings it to version 4)."""
    return data


# version n -> a function turning a version-n table into a version n+1 table; each change of
# format adds its step here, and a test loading a file of the old version.
MIGRATIONS: dict[int, Any] = {1: _v1_to_v2, 2: _v2_to_v3, 3: _v3_to_v4}


def upgrade_notes(data: dict[str, Any], new_default_mode: str) -> list[str]:
    """What ``config upgrade`` tells the user once about a file it brings up from an older
    version (``data`` as parsed, before ``migrate``): a file that names the old default
    estimator mode keeps it, though the default is now another."""
    version = data.get("version", 1)
    est = data.get("estimator")
    mode = est.get("mode") if isinstance(est, dict) else None
    if isinstance(version, int) and version < 4 and mode == OLD_DEFAULT_MODE != new_default_mode:
        return [_("[estimator] mode = \"{mode}\" is kept as the file names it; the default is "
                  "now \"{default}\", which measures better (docs/performance.md): delete the "
                  "line, or set mode = \"{default}\", to use it").format(
                      mode=mode, default=new_default_mode)]
    return []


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
