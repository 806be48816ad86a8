"""Reading the configuration: the file (parsed with tomllib, never evaluated), the environment
(``SLIPPER_BRIDGE_<SECTION>_<KEY>``) and the command line, with the precedence in one place
(``resolve``): flags > environment > file > defaults."""

from __future__ import annotations

import re
import tomllib
from dataclasses import Field, fields, replace
from pathlib import Path
from typing import Any

from bridge.config.migrate import BODY_KEYS_V2, SINKS_TABLE, V1_SINKS, migrate
from bridge.config.schema import (
    TOP_SECTIONS,
    Config,
    build_section,
    check_improved,
    defaults,
    section_key,
    section_types,
    shown,
)
from bridge.core.errors import ConfigError
from bridge.core.i18n import _
from bridge.core.keys import check_value, field_default
from bridge.sinks.registry import sink_kinds

ENV_PREFIX = "SLIPPER_BRIDGE_"
CONFIG_FILE = "config.toml"


def backup_path(path: str | Path) -> Path:
    """Where ``save_values`` keeps the file it replaced: ``config.toml.bak``."""
    p = Path(path)
    return p.with_name(p.name + ".bak")


def _backup_hint(p: Path) -> str:
    bak = backup_path(p)
    return ("; " + _("the file as it was before the last save is {file}").format(file=bak)
            if bak.is_file() else "")


def load_config(path: str | Path) -> Config:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        if not text.strip():
            # a file cut to nothing (a crash while an editor rewrote it): running on the
            # defaults instead of the user's port and sinks would hide that
            raise ConfigError(_("{file}: the file is empty (cut short by a crash or a full "
                                "disk?); delete it to run with the defaults").format(file=p)
                              + _backup_hint(p))
        data = tomllib.loads(text)
    except FileNotFoundError:
        raise ConfigError(_("{file}: no such config file (`slipper-bridge config init` writes "
                            "one with every default)").format(file=p)) from None
    except OSError as e:
        raise ConfigError(_("{file}: cannot read ({error})").format(file=p, error=e.strerror)
                          ) from None
    except tomllib.TOMLDecodeError as e:
        hint = ""
        if "escape" in str(e).lower() or "hex value" in str(e).lower():
            hint = "; " + _("a Windows path in \"double quotes\" needs \\\\ or forward slashes, "
                            "or use 'single quotes': url = 'C:\\Users\\you\\rec.csv'")
        elif "invalid value" in str(e).lower() and (at := re.search(r"line (\d+)", str(e))):
            # a bare word where TOML wants a value: url = COM3
            lines = text.splitlines()
            n = int(at.group(1))
            line = lines[n - 1] if 0 < n <= len(lines) else ""
            key, _eq, value = line.partition("=")
            value = value.strip()
            if _eq and value and not value.startswith(("\"", "'", "[", "{")):
                hint = "; " + _("a text value needs quotes: {key} = \"{value}\"").format(
                    key=key.strip(), value=value.split("#")[0].strip())
        raise ConfigError(_("{file}: not valid TOML ({error})").format(file=p, error=e)
                          + hint + _backup_hint(p)) from None
    except UnicodeDecodeError:
        raise ConfigError(_("{file}: not UTF-8 text").format(file=p) + _backup_hint(p)
                          ) from None
    try:
        data = migrate(data, str(p))
    except ConfigError as e:
        msg = str(e)
        raise ConfigError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
    return from_tables(data, str(p))


def from_tables(data: dict[str, Any], src: str) -> Config:
    for name in data:
        if name not in TOP_SECTIONS and name != SINKS_TABLE:
            raise ConfigError(_("{file}: [{section}]: unknown section (known: {known})").format(
                file=src, section=shown(name),
                known=", ".join([*TOP_SECTIONS, *(
                    f"{SINKS_TABLE}.{s}" if k.section is not None else f"[[{SINKS_TABLE}.{s}]]"
                    for s, k in sink_kinds().items())])))
    tables = data.get(SINKS_TABLE, {})
    if not isinstance(tables, dict):
        raise ConfigError(_("{file}: [{section}] must be a table").format(file=src,
                                                                          section=SINKS_TABLE))
    kinds = sink_kinds()
    for name in tables:
        if name not in kinds:
            raise ConfigError(_("{file}: {key}: unknown sink (known: {known})").format(
                file=src, key=f"{SINKS_TABLE}.{shown(name)}", known=", ".join(kinds)))
    parts = {name: build_section(name, cls, data.get(name, {}), src)
             for name, cls in TOP_SECTIONS.items()}
    # what the improved mode's own checks refuse (a level off above its on)
    check_improved(parts["improved"], src)
    sinks: dict[str, Any] = {}
    for name, kind in kinds.items():
        if kind.section is not None:
            sinks[name] = build_section(name, kind.section, tables.get(name, {}), src)
        else:
            assert kind.parse_list is not None
            sinks[name] = (kind.parse_list(tables[name], src, f"{SINKS_TABLE}.{name}")
                           if name in tables else ())
    return Config(**parts, sinks=sinks, path=src)


NOT_KEYS = ("CONFIG_DIR", "LOG_DIR", "GAITPDB")   # SLIPPER_BRIDGE_* that are not config keys


def env_overrides(environ: dict[str, str] | None = None) -> dict[str, dict[str, Any]]:
    """``SLIPPER_BRIDGE_SINKS_VRCHAT_PORT=9002`` and the like: the key's place in the file, dots
    as underscores, typed and checked like the file's keys. A ``SLIPPER_BRIDGE_*`` variable that
    names no key is an error (a version 1 name is told its new one), not silently ignored.
    (``SLIPPER_BRIDGE_CONFIG_DIR``, ``_LOG_DIR`` and ``_GAITPDB`` are not configuration keys.)"""
    import os

    env = os.environ if environ is None else environ
    known: dict[str, tuple[str, Field[Any]]] = {}
    for name, cls in section_types().items():
        for f in fields(cls):
            known[env_name(name, f.name)] = (name, f)
    out: dict[str, dict[str, Any]] = {}
    for var in sorted(env):
        if not var.startswith(ENV_PREFIX) or var[len(ENV_PREFIX):] in NOT_KEYS:
            continue
        if var not in known:
            raise ConfigError(_unknown_env(var, known))
        name, f = known[var]
        value = check_value(var, f, _parse_env(var, env[var], f, section_key(name)))
        out.setdefault(name, {})[f.name] = value
    return out


def _parse_env(var: str, raw: str, f: Field[Any], key: str) -> Any:
    import json

    want = type(field_default(f))
    try:
        if want is bool:
            low = raw.strip().lower()
            if low not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
                raise ValueError
            return low in ("1", "true", "yes", "on")
        if want is int:
            return int(raw)
        if want is float:
            return float(raw)
        if want is list:
            return json.loads(raw)
        return raw
    except (ValueError, json.JSONDecodeError):
        raise ConfigError(f"{var}: " + _("{value} is not a valid {key}").format(
            value=repr(raw), key=f"{key}.{f.name}")) from None


def _unknown_env(var: str, known: dict[str, tuple[str, Field[Any]]]) -> str:
    for table, keys in BODY_KEYS_V2.items():     # version 3 moved these to [body]
        for key in keys:
            if var == f"{ENV_PREFIX}{table.replace('.', '_')}_{key}".upper():
                return (f"{var}: moved to [body] in configuration version 3; use "
                        f"{env_name('body', key)}")
    rest = var[len(ENV_PREFIX):]
    for sink in V1_SINKS:      # version 1 spelled the sinks without SINKS_
        moved = f"{ENV_PREFIX}{SINKS_TABLE}_{rest}".upper()
        if rest.startswith(f"{sink.upper()}_") and moved in known:
            return f"{var}: renamed in configuration version 2; use {moved}"
    import difflib

    close = difflib.get_close_matches(var, known, n=1, cutoff=0.8)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return (f"{var}: no such configuration key{hint}; the names follow the file: "
            f"{ENV_PREFIX}<SECTION>_<KEY>, e.g. {ENV_PREFIX}SINKS_VRCHAT_PORT")


def env_name(section: str, key: str) -> str:
    return f"{ENV_PREFIX}{section_key(section).replace('.', '_')}_{key}".upper()


def resolve(file: str | Path | None, flags: dict[str, dict[str, Any]] | None = None,
            environ: dict[str, str] | None = None) -> Config:
    """The one place precedence lives: flags > environment > file > defaults. Without a file
    given, the user's config.toml is used when it exists."""
    from bridge.core.paths import config_dir

    if file is None:
        default = config_dir() / CONFIG_FILE
        file = default if default.exists() else None
    cfg = load_config(file) if file is not None else defaults()
    for name, values in env_overrides(environ).items():     # checked there, named by variable
        cfg = cfg.with_section(name, replace(cfg.section(name), **values))
    return with_overrides(cfg, **(flags or {}))


def with_overrides(cfg: Config, **sections: dict[str, Any]) -> Config:
    """Apply command-line values (None = not given) over ``cfg``, validated like the file."""
    out = cfg
    for name, values in sections.items():
        given = {k: v for k, v in values.items() if v is not None}
        if not given:
            continue
        cls = section_types()[name]
        known = {f.name: f for f in fields(cls)}
        checked = {k: check_value(f"--{name}-{k}".replace("_", "-"), known[k], v)
                   for k, v in given.items()}
        out = out.with_section(name, replace(out.section(name), **checked))
    return out


def set_values(cfg: Config, changes: dict[str, dict[str, Any]]) -> Config:
    """``cfg`` with ``{section: {key: value}}`` applied, each value checked like the file's and
    named ``section.key`` in an error (the dashboard's settings)."""
    out = cfg
    for name, values in changes.items():
        cls = section_types().get(name)
        if cls is None or not isinstance(values, dict):
            raise ConfigError(f"{name}: " + _("unknown section"))
        known = {f.name: f for f in fields(cls)}
        checked = {}
        for key, value in values.items():
            if key not in known:
                raise ConfigError(f"{section_key(name)}.{shown(key)}: " + _("unknown key"))
            checked[key] = check_value(f"{section_key(name)}.{key}", known[key], value)
        out = out.with_section(name, replace(out.section(name), **checked))
    return out
