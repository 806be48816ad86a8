"""The configuration file (TOML), validated: every error names the file, the key and the problem.

Precedence, in one place (``resolve``): command-line flags > environment variables
(``SLIPPER_BRIDGE_<SECTION>_<KEY>``) > file > defaults. The file is parsed with tomllib, never
evaluated. Unknown keys are errors, not silently ignored. The file carries ``version``; older
versions are migrated on load (``MIGRATIONS``), newer ones are refused with a clear message.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, Field, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.core.errors import ConfigError
from bridge.core.i18n import AUTO, LANGUAGES, N_, _
from bridge.estimator import DEFAULT_MODE, MODES

if TYPE_CHECKING:
    from bridge.sinks.locomotion import LocomotionParams


def _port(v: int) -> str | None:
    return None if 1 <= v <= 65535 else _("{value} is not a port (1-65535)").format(value=v)


def _port_or_zero(v: int) -> str | None:
    return None if 0 <= v <= 65535 else _(
        "{value} is not a port (0-65535, 0 = any free port)").format(value=v)


def _ipv4_or_empty(v: str) -> str | None:
    import ipaddress

    if not v:
        return None
    try:
        ipaddress.IPv4Address(v)
    except ValueError:
        return _("{value!r} is not an IPv4 address (like 192.168.1.20), nor empty").format(
            value=v)
    return None


def _port_or_default(v: int) -> str | None:
    return None if 0 <= v <= 65535 else _(
        "{value} is not a port (1-65535, or 0 for the default)").format(value=v)


def _positive(v: float) -> str | None:
    return None if v > 0 else _("{value} must be greater than 0").format(value=v)


def _non_negative(v: float) -> str | None:
    return None if v >= 0 else _("{value} must not be negative").format(value=v)


def _fraction(v: float) -> str | None:
    return None if 0 <= v < 1 else _("{value} must be within [0, 1)").format(value=v)


def _height(v: float) -> str | None:
    return None if 0.8 <= v <= 2.5 else _(
        "{value} m is not a plausible body height (0.8-2.5 m)").format(value=v)


def _one_of(*choices: str):
    def check(v: str) -> str | None:
        return None if v in choices else _("{value!r}; choose one of {choices}").format(
            value=v, choices=", ".join(choices))
    return check


def _tracker_ids(v: list) -> str | None:
    if len(v) != 3 or not all(isinstance(i, int) and not isinstance(i, bool) for i in v):
        return _("expected three whole numbers [hip, left foot, right foot]")
    if any(not 1 <= i <= 8 for i in v) or len(set(v)) != 3:
        return _("{value}: three different tracker numbers from 1 to 8").format(value=v)
    return None


def _vector3(v: list) -> str | None:
    if len(v) != 3 or not all(isinstance(x, int | float) and not isinstance(x, bool)
                              and math.isfinite(x) and abs(x) < 1.0 for x in v):
        return _("expected three numbers in metres (x right, y up, z forward), each within "
                 "1 m")
    return None


def opt(default: Any, check: Any = None, doc: str = "") -> Any:
    """A config key: its default, a check returning a problem (or None), a line of doc."""
    meta = {"check": check, "doc": doc}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


def _gains3(v: list) -> str | None:
    if len(v) != 3 or not all(isinstance(x, int | float) and not isinstance(x, bool)
                              and math.isfinite(x) and 0 <= x <= 100 for x in v):
        return _("expected three gains [x, y, z], each from 0 to 100")
    return None


def _within(lo: float, hi: float, unit: str = ""):
    def check(v: float) -> str | None:
        return None if lo <= v <= hi else f"{v}{unit} is outside {lo:g}-{hi:g}{unit}"
    return check


@dataclass(frozen=True)
class SourceConfig:
    url: str = opt("sim://tour", doc=N_("sim://SCENARIO, replay://FILE.csv or a serial port"))
    calibration: str = opt("", doc=N_("calibration file; empty: the one 'calibrate' writes "
                                      "(serial slippers), a standing baseline (sim, replay)"))


@dataclass(frozen=True)
class EstimatorConfig:
    mode: str = opt(DEFAULT_MODE, _one_of(*MODES),
                    N_("paper (the paper's method as written) or improved (docs/algorithm.md)"))
    height_m: float = opt(1.70, _height, N_("your standing height"))
    # the COG gains (eqs 1-6) as metres per one cell's standing load, so they suit any weight
    cog_xz_m_per_cell: float = opt(0.05, _within(0.001, 1.0, " m"),
                                   N_("COG x/z (AllG, G) per one cell's standing load"))
    cog_y_m_per_cell: float = opt(0.10, _within(0.001, 1.0, " m"), N_("COG y, likewise"))
    waist_gain: list = opt([1.0, 1.0, 1.0], _gains3, N_("WG, eq 7"))  # noqa: RUF009
    foot_step_gain: list = opt([10.0, 1.0, 10.0], _gains3, N_("FG, eqs 8-11"))  # noqa: RUF009
    ma_window_frames: int = opt(100, _within(1, 1000), N_("eq 7's moving average, frames"))
    theta_max_deg: float = opt(90.0, _within(1, 180, " deg"), N_("eq 16's largest turn"))
    stance_width_m: float = opt(0.20, _within(0.05, 0.6, " m"), N_("between the feet at rest"))
    max_foot_lift_m: float = opt(0.25, _within(0.0, 1.0, " m"))

    def param_overrides(self) -> dict[str, Any]:
        """The EstimatorParams.defaults_for keywords these keys stand for."""
        return {"cog_xz_m_per_cell": self.cog_xz_m_per_cell,
                "cog_y_m_per_cell": self.cog_y_m_per_cell,
                "waist_gain": tuple(float(x) for x in self.waist_gain),
                "foot_step_gain": tuple(float(x) for x in self.foot_step_gain),
                "ma_window_frames": self.ma_window_frames,
                "theta_max_deg": self.theta_max_deg, "stance_width_m": self.stance_width_m,
                "max_foot_lift_m": self.max_foot_lift_m}


@dataclass(frozen=True)
class VRChatConfig:
    enabled: bool = opt(True)
    trackers: bool = opt(True, doc=N_("send OSC trackers (false: locomotion input only, e.g. "
                                      "with SteamVR trackers through VMT)"))
    host: str = opt("", doc=N_("empty: find VRChat with OSCQuery, else 127.0.0.1"))
    port: int = opt(0, _port_or_default, N_(
        "0: 9000, or the port OSCQuery finds VRChat on; another port is kept even then (VRChat "
        "advertises 9000 after --osc moved it)"))
    mode: str = opt("input", _one_of("input", "travel"))
    rate_hz: float = opt(0.0, _non_negative, N_("0: every frame"))
    head_yaw: str = opt("snap", _one_of("snap", "stream", "off"))
    tracker_ids: list = opt([1, 2, 3], _tracker_ids, N_("hip, left foot, right foot"))  # noqa: RUF009 - opt() returns a field with a factory
    foot_tracker_height_m: float = opt(0.08, _non_negative)
    head_offset_m: list = opt([0.0, -0.10, -0.08], _vector3, N_("headset -> head-bone root"))  # noqa: RUF009


def _vmt_indices(v: list) -> str | None:
    if len(v) != 3 or not all(isinstance(i, int) and not isinstance(i, bool) for i in v):
        return _("expected three whole numbers [hip, left foot, right foot]")
    if any(not 0 <= i <= 57 for i in v) or len(set(v)) != 3:
        return _("{value}: three different VMT indices from 0 to 57").format(value=v)
    return None


@dataclass(frozen=True)
class VMTConfig:
    enabled: bool = opt(False, doc=N_("SteamVR trackers through Virtual Motion Tracker"))
    host: str = opt("127.0.0.1")
    port: int = opt(39570, _port)
    indices: list = opt([0, 1, 2], _vmt_indices, N_("hip, left foot, right foot"))  # noqa: RUF009
    enable: int = opt(1, lambda v: None if 1 <= v <= 7 else f"{v}: choose a VMT mode 1..7",
                      N_("1 tracker, 7 VIVE-tracker compatible, 2/3/5/6 controllers"))
    frame: str = opt("unity", _one_of("unity", "driver"), N_("/VMT/Room/Unity or /VMT/Room/Driver"))
    listen_port: int = opt(0, _port_or_zero, N_("0: do not listen (VMT Manager needs 39571, "
                                                 "where the driver reports); a port: read the "
                                                 "driver's status there"))
    rate_hz: float = opt(0.0, _non_negative, N_("0: every frame"))


@dataclass(frozen=True)
class VMCConfig:
    enabled: bool = opt(False, doc=N_("VMC protocol for VTuber and avatar tools"))
    host: str = opt("127.0.0.1")
    port: int = opt(0, _port_or_zero, N_("0: 39540 for a performer, 39539 for a marionette"))
    target: str = opt("performer", _one_of("performer", "marionette"))
    rate_hz: float = opt(60.0, _non_negative)
    feet_bones: bool = opt(False, doc=N_("marionette: also send the feet's rotations (legs not "
                                         "solved, see docs/platforms.md)"))


@dataclass(frozen=True)
class LocomotionConfig:
    walk_speed_mps: float = opt(1.0, _positive)
    turn_speed_dps: float = opt(90.0, _positive)
    dead_zone: float = opt(0.1, _fraction)
    window_s: float = opt(0.5, _positive)
    smoothing_s: float = opt(0.15, _non_negative)

    def params(self) -> LocomotionParams:
        """The LocomotionParams these keys stand for."""
        from bridge.sinks.locomotion import LocomotionParams

        return LocomotionParams(self.walk_speed_mps, self.turn_speed_dps, self.dead_zone,
                                self.window_s, self.smoothing_s)


@dataclass(frozen=True)
class PosesConfig:
    openvr: str = opt("auto", _one_of("auto", "on", "off"),
                      N_("SteamVR headset/controllers: auto = when the openvr package is there"))
    vrchat: bool = opt(True, doc=N_("VRChat's own pose output (/tracking/vrsystem)"))
    stale_s: float = opt(0.5, _positive, N_("a pose older than this is dropped"))


@dataclass(frozen=True)
class OscQueryConfig:
    enabled: bool = opt(True)
    interfaces: str = opt("all", _one_of("loopback", "all"),
                          N_("all: announce on this PC's networks too, with its local-network "
                             "address (VRChat's mDNS does not hear loopback); loopback: only here"))
    address: str = opt("", _ipv4_or_empty, N_("the local-network address to announce; empty: "
                                              "the default route's"))
    receive_port: int = opt(0, _port_or_zero, N_("0: any free port with OSCQuery, 9001 without"))
    receive_host: str = opt("127.0.0.1", doc=N_("where our OSC port listens; a Quest running "
                                                "VRChat on its own needs this PC's LAN address"))
    discovery_wait_s: float = opt(1.0, _non_negative)


@dataclass(frozen=True)
class DashboardConfig:
    enabled: bool = opt(True, doc=N_("serve the live dashboard on 127.0.0.1 (only this machine)"))
    port: int = opt(8765, _port)


@dataclass(frozen=True)
class UiConfig:
    language: str = opt(AUTO, _one_of(AUTO, *LANGUAGES),
                        N_("auto: the system's (Windows' display language, LANG elsewhere); "
                           "en or ja"))


@dataclass(frozen=True)
class Config:
    source: SourceConfig = field(default_factory=SourceConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    vrchat: VRChatConfig = field(default_factory=VRChatConfig)
    vmt: VMTConfig = field(default_factory=VMTConfig)
    vmc: VMCConfig = field(default_factory=VMCConfig)
    locomotion: LocomotionConfig = field(default_factory=LocomotionConfig)
    poses: PosesConfig = field(default_factory=PosesConfig)
    oscquery: OscQueryConfig = field(default_factory=OscQueryConfig)
    dashboard: DashboardConfig = field(default_factory=DashboardConfig)
    ui: UiConfig = field(default_factory=UiConfig)
    endpoints: tuple = ()
    path: str = ""


_SECTION_TYPES = {"source": SourceConfig, "estimator": EstimatorConfig,
                  "vrchat": VRChatConfig, "vmt": VMTConfig, "vmc": VMCConfig,
                  "locomotion": LocomotionConfig, "poses": PosesConfig,
                  "oscquery": OscQueryConfig, "dashboard": DashboardConfig, "ui": UiConfig}
SINKS = ("vrchat", "vmt", "vmc")      # [sinks.NAME] in the file, cfg.NAME in code
SINKS_TABLE = "sinks"
ENDPOINT = "endpoint"                 # [[sinks.endpoint]]


def section_key(name: str) -> str:
    """Where section ``name`` lives in the file: ``sinks.vrchat`` for a sink."""
    return f"{SINKS_TABLE}.{name}" if name in SINKS else name


def _default(f: Field) -> Any:
    return f.default if f.default is not MISSING else f.default_factory()  # type: ignore[misc]


def _check_value(where: str, f: Field, value: Any) -> Any:
    default = _default(f)
    want = type(default)
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if want is float and isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: " + _("{value} is not a finite number").format(value=value))
    if not isinstance(value, want) or (want is int and isinstance(value, bool)):
        wrong = {bool: N_("{value!r} is not true or false"),
                 int: N_("{value!r} is not a whole number"), float: N_("{value!r} is not a number"),
                 str: N_("{value!r} is not a string"), list: N_("{value!r} is not a list")}
        raise ConfigError(f"{where}: " + _(wrong.get(want, "{value!r}")).format(value=value))
    check = f.metadata.get("check")
    if check is not None:
        problem = check(value)
        if problem:
            raise ConfigError(f"{where}: {problem}")
    return value


def _build(name: str, cls: type, table: Any, src: str) -> Any:
    section = section_key(name)
    if not isinstance(table, dict):
        raise ConfigError(_("{file}: [{section}] must be a table").format(file=src,
                                                                          section=section))
    known = {f.name: f for f in fields(cls)}
    values = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(_("{file}: {key}: unknown key (known: {known})").format(
                file=src, key=f"{section}.{key}", known=", ".join(sorted(known))))
        values[key] = _check_value(f"{src}: {section}.{key}", known[key], value)
    defaults = {name: _default(f) for name, f in known.items()}
    return cls(**{**defaults, **values})


def defaults() -> Config:
    return Config(**{name: _build(name, cls, {}, "defaults")
                     for name, cls in _SECTION_TYPES.items()})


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
ENV_PREFIX = "SLIPPER_BRIDGE_"
CONFIG_FILE = "config.toml"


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
    return _from_tables(data, str(p))


def _from_tables(data: dict[str, Any], src: str) -> Config:
    top = [n for n in _SECTION_TYPES if n not in SINKS]
    for name in data:
        if name not in top and name != SINKS_TABLE:
            raise ConfigError(_("{file}: [{section}]: unknown section (known: {known})").format(
                file=src, section=name,
                known=", ".join([*top, *(f"{SINKS_TABLE}.{s}" for s in SINKS),
                                 f"[[{SINKS_TABLE}.{ENDPOINT}]]"])))
    sinks = data.get(SINKS_TABLE, {})
    if not isinstance(sinks, dict):
        raise ConfigError(_("{file}: [{section}] must be a table").format(file=src,
                                                                          section=SINKS_TABLE))
    for name in sinks:
        if name not in (*SINKS, ENDPOINT):
            raise ConfigError(_("{file}: {key}: unknown sink (known: {known})").format(
                file=src, key=f"{SINKS_TABLE}.{name}", known=", ".join([*SINKS, ENDPOINT])))
    parts = {name: _build(name, cls, (sinks if name in SINKS else data).get(name, {}), src)
             for name, cls in _SECTION_TYPES.items()}
    endpoints: tuple = ()
    if ENDPOINT in sinks:
        from bridge.sinks.osc_endpoints import parse_endpoints

        endpoints = parse_endpoints(sinks[ENDPOINT], src, key=f"{SINKS_TABLE}.{ENDPOINT}")
    return Config(**parts, endpoints=endpoints, path=src)


NOT_KEYS = ("CONFIG_DIR", "LOG_DIR", "GAITPDB")   # SLIPPER_BRIDGE_* that are not config keys


def env_overrides(environ: dict[str, str] | None = None) -> dict[str, dict[str, Any]]:
    """``SLIPPER_BRIDGE_SINKS_VRCHAT_PORT=9002`` and the like: the key's place in the file, dots
    as underscores, typed and checked like the file's keys. A ``SLIPPER_BRIDGE_*`` variable that
    names no key is an error (a version 1 name is told its new one), not silently ignored.
    (``SLIPPER_BRIDGE_CONFIG_DIR``, ``_LOG_DIR`` and ``_GAITPDB`` are not configuration keys.)"""
    import os

    env = os.environ if environ is None else environ
    known: dict[str, tuple[str, Field]] = {}
    for name, cls in _SECTION_TYPES.items():
        for f in fields(cls):
            known[env_name(name, f.name)] = (name, f)
    out: dict[str, dict[str, Any]] = {}
    for var in sorted(env):
        if not var.startswith(ENV_PREFIX) or var[len(ENV_PREFIX):] in NOT_KEYS:
            continue
        if var not in known:
            raise ConfigError(_unknown_env(var, known))
        name, f = known[var]
        value = _check_value(var, f, _parse_env(var, env[var], f, section_key(name)))
        out.setdefault(name, {})[f.name] = value
    return out


def _parse_env(var: str, raw: str, f: Field, key: str) -> Any:
    import json

    want = type(_default(f))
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


def _unknown_env(var: str, known: dict[str, tuple[str, Field]]) -> str:
    rest = var[len(ENV_PREFIX):]
    for sink in SINKS:      # version 1 spelled the sinks without SINKS_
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
        cfg = replace(cfg, **{name: replace(getattr(cfg, name), **values)})
    return with_overrides(cfg, **(flags or {}))


def to_toml(cfg: Config) -> str:
    """The configuration as a TOML file (``config show``, ``config init``), with each key's
    one-line doc as a comment."""
    lines = ["# " + _("slipper-bridge configuration (docs/configuration.md)"),
             f"version = {CONFIG_VERSION}"]
    for name in _SECTION_TYPES:
        lines.append("")
        lines.append(f"[{section_key(name)}]")
        section = getattr(cfg, name)
        for f in fields(section):
            value = getattr(section, f.name)
            doc = f.metadata.get("doc", "")
            lines.append(f"{f.name} = {_toml_value(value)}" + (f"    # {_(doc)}" if doc else ""))
    for e in cfg.endpoints:
        lines += ["", f"[[{SINKS_TABLE}.{ENDPOINT}]]", f"name = {_toml_value(e.name)}",
                  f"host = {_toml_value(e.host)}", f"port = {e.port}",
                  f"rate_hz = {e.rate_hz!r}", f"frame = {_toml_value(e.frame)}"]
        for v in e.values:
            lines += [f"[[{SINKS_TABLE}.{ENDPOINT}.value]]", f"address = {_toml_value(v.address)}",
                      f"source = {_toml_value(v.source)}", f"type = {_toml_value(v.type)}",
                      f"scale = {v.scale!r}", f"offset = {v.offset!r}"]
            lines += [f"{k} = {getattr(v, k)!r}" for k in ("min", "max", "rest")
                      if getattr(v, k) is not None]
    return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    # a TOML basic string: JSON's escapes are TOML's, but not its surrogate pairs
    return json.dumps(str(v), ensure_ascii=False)


def with_overrides(cfg: Config, **sections: dict[str, Any]) -> Config:
    """Apply command-line values (None = not given) over ``cfg``, validated like the file."""
    out = cfg
    for name, values in sections.items():
        given = {k: v for k, v in values.items() if v is not None}
        if not given:
            continue
        cls = _SECTION_TYPES[name]
        known = {f.name: f for f in fields(cls)}
        checked = {k: _check_value(f"--{name}-{k}".replace("_", "-"), known[k], v)
                   for k, v in given.items()}
        out = replace(out, **{name: replace(getattr(out, name), **checked)})
    return out


def set_values(cfg: Config, changes: dict[str, dict[str, Any]]) -> Config:
    """``cfg`` with ``{section: {key: value}}`` applied, each value checked like the file's and
    named ``section.key`` in an error (the dashboard's settings)."""
    out = cfg
    for name, values in changes.items():
        cls = _SECTION_TYPES.get(name)
        if cls is None or not isinstance(values, dict):
            raise ConfigError(f"{name}: " + _("unknown section"))
        known = {f.name: f for f in fields(cls)}
        checked = {}
        for key, value in values.items():
            if key not in known:
                raise ConfigError(f"{section_key(name)}.{key}: " + _("unknown key"))
            checked[key] = _check_value(f"{section_key(name)}.{key}", known[key], value)
        out = replace(out, **{name: replace(getattr(out, name), **checked)})
    return out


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
    text = _edited(p, text, {section_key(name): {key: getattr(getattr(new, name), key)
                                                for key in values}
                             for name, values in changes.items()})
    try:
        check = _from_tables(migrate(tomllib.loads(text), str(p)), str(p))
    except (tomllib.TOMLDecodeError, ConfigError) as e:
        raise ConfigError(f"{p}: " + _("the edited file would not load ({reason}); it was not "
                                       "changed").format(reason=e)) from None
    for name, values in changes.items():
        for key in values:
            if getattr(getattr(check, name), key) != getattr(getattr(new, name), key):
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
    for table, values in changes.items():
        node: Any = doc
        for part in table.split("."):
            if part not in node:
                node[part] = tomlkit.table()
            node = node[part]
        for key, value in values.items():
            node[key] = list(value) if isinstance(value, tuple) else value
    return tomlkit.dumps(doc)
