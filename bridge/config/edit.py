"""Writing the configuration: a whole file with every default and its doc (``to_toml``), and the
user's own file edited in place with tomlkit (``save_values``), atomically, with a backup."""

from __future__ import annotations

import logging
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from bridge.config.load import backup_path, from_tables, load_config, set_values
from bridge.config.migrate import (
    CONFIG_VERSION,
    SINKS_TABLE,
    migrate,
    move_to_body,
    upgrade_notes,
)
from bridge.config.schema import (
    Config,
    defaults,
    section_key,
    section_types,
)
from bridge.core.errors import ConfigError
from bridge.core.i18n import _
from bridge.core.toml_text import toml_value as _toml_value
from bridge.sinks.registry import sink_kinds

log = logging.getLogger(__name__)


def to_toml(cfg: Config) -> str:
    """The configuration as a TOML file (``config show``, ``config init``), with each key's
    one-line doc as a comment."""
    lines = ["# " + _("slipper-bridge configuration (docs/configuration.md)"),
             f"version = {CONFIG_VERSION}"]
    for name in section_types():
        lines.append("")
        lines.append(f"[{section_key(name)}]")
        section = cfg.section(name)
        for f in fields(section):
            value = getattr(section, f.name)
            doc = f.metadata.get("doc", "")
            # a doc of several sentences ("a|b") is translated sentence by sentence
            text = "; ".join(_(part) for part in doc.split("|")) if doc else ""
            lines.append(f"{f.name} = {_toml_value(value)}" + (f"    # {text}" if text else ""))
    for name, kind in sink_kinds().items():     # the outputs kept as [[sinks.NAME]] tables
        if kind.write_list is not None:
            lines += kind.write_list(cfg.section(name), f"{SINKS_TABLE}.{name}")
    return "\n".join(lines) + "\n"


def save_values(path: str | Path, changes: dict[str, dict[str, Any]]) -> Path | None:
    """Write ``changes`` into the config file at ``path`` (created with the defaults when
    missing), atomically; the previous file is kept as ``config.toml.bak``. Only the keys in
    ``changes`` change: the rest of the file, comments included, stays as it was, and what the
    environment or the command line set is not written. The new text is read back and checked
    before it replaces the file. Returns the backup's path, or None when there was no file.
    """
    from bridge.core.atomic import atomic_copy, atomic_write_text

    p = Path(path)
    exists = p.exists()
    base = load_config(p) if exists else defaults()
    new = set_values(base, changes)
    text = p.read_text(encoding="utf-8") if exists else to_toml(base)
    text = _edited(p, text, {section_key(name): {key: getattr(new.section(name), key)
                                                for key in values}
                             for name, values in changes.items()})
    try:
        check = from_tables(migrate(tomllib.loads(text), str(p)), str(p))
    except (tomllib.TOMLDecodeError, ConfigError) as e:
        raise ConfigError(f"{p}: " + _("the edited file would not load ({reason}); it was not "
                                       "changed").format(reason=e)) from None
    for name, values in changes.items():
        for key in values:
            if getattr(check.section(name), key) != getattr(new.section(name), key):
                raise ConfigError(f"{p}: " + _("{key} could not be written in place; it was not "
                                               "changed").format(key=f"{section_key(name)}.{key}"))
    backup = backup_path(p)
    if exists:      # atomically too: a full disk must not cut the previous backup short
        atomic_copy(p, backup)
    else:
        p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(p, text)
    return backup if exists else None


def _edited(p: Path, text: str, changes: dict[str, dict[str, Any]]) -> str:
    """``text`` with each ``changes[table][key]`` set, edited in place with tomlkit (the
    library for editing TOML without losing it): comments, order, dotted keys
    (``vrchat.port = 9001`` under ``[sinks]``) and multi-line arrays stay as the user wrote
    them; a missing table is added. Values are as checked (an int given for a float key is
    written 30.0)."""
    import tomlkit
    from tomlkit.exceptions import TOMLKitError

    try:
        doc = tomlkit.parse(text)
    except TOMLKitError as e:
        raise ConfigError(f"{p}: " + _("cannot edit in place ({reason}); it was not changed")
                          .format(reason=e)) from None
    version = doc.get("version", 1)
    if version != CONFIG_VERSION:
        # what `config upgrade` would say once, said once here (the log and the console)
        from bridge.estimator import DEFAULT_MODE

        for note in upgrade_notes(doc.unwrap(), DEFAULT_MODE):
            log.warning("%s: %s", p, note)
    if version != CONFIG_VERSION and not _upgraded(doc):
        raise ConfigError(_("{file} is configuration version {version}: `slipper-bridge config "
                            "upgrade` rewrites it as version {current} (the old file is kept); "
                            "then it can be changed here").format(
                                file=p, version=version, current=CONFIG_VERSION))
    for table, values in changes.items():
        node: Any = doc
        for part in table.split("."):
            if part not in node:
                node[part] = tomlkit.table()
            node = node[part]
        for key, value in values.items():
            node[key] = list(value) if isinstance(value, tuple) else value
    return tomlkit.dumps(doc)


@dataclass(frozen=True)
class Upgrade:
    """What ``upgrade_file`` did: the file's version before, where the old file was kept (None:
    it was current already, nothing written), what changed in meaning, and whether the file
    was edited in place (comments kept) or written out whole."""

    old_version: int
    backup: Path | None
    notes: tuple[str, ...]
    in_place: bool


def upgrade_file(path: Path, default_mode: str) -> Upgrade:
    """Rewrite an older configuration file in the current version, atomically, after a copy of
    it beside it (``FILE.vN.bak``, ``.bak.1``... so an earlier upgrade's backup is kept too).
    Raises ConfigError for a file that does not load (``load_config``)."""
    from bridge.core.atomic import atomic_copy, atomic_write_text

    cfg = load_config(path)          # validates, migrating in memory
    text = path.read_text(encoding="utf-8")
    parsed = tomllib.loads(text)
    version = parsed.get("version", 1)
    if version == CONFIG_VERSION:
        return Upgrade(version, None, (), False)
    backup = path.with_name(f"{path.name}.v{version}.bak")
    n = 1
    while backup.exists():
        backup = path.with_name(f"{path.name}.v{version}.bak.{n}")
        n += 1
    atomic_copy(path, backup)        # whole or not at all (a full disk), then the rewrite
    in_place = upgraded_text(text)
    notes = tuple(upgrade_notes(parsed, default_mode))
    atomic_write_text(path, in_place if in_place is not None else to_toml(cfg))
    return Upgrade(version, backup, notes, in_place is not None)


def upgraded_text(text: str) -> str | None:
    """``text`` (a configuration file of an older version) brought to CONFIG_VERSION in place,
    comments, order and layout kept; None when a step on the way is a rewrite (version 1)."""
    import tomlkit

    doc = tomlkit.parse(text)
    return tomlkit.dumps(doc) if _upgraded(doc) else None


def _upgraded(doc: Any) -> bool:
    """Upgrade a tomlkit document in place to CONFIG_VERSION where that keeps it as written:
    version 2's keys that version 3 moved to [body] move there, each with its own comment;
    version 3 becomes 4 as it is.
    False (and ``doc`` unchanged) for a version this cannot do so (1: ``config upgrade``
    rewrites it)."""
    import tomlkit

    version = doc.get("version", 1)
    if version == CONFIG_VERSION:
        return True
    if version not in (2, 3):
        return False
    if version == 2:
        move_to_body(doc, tomlkit.table)
    # version 3 -> 4 changes no table (what a file naming no estimator mode gets)
    doc["version"] = CONFIG_VERSION
    return True
