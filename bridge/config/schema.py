"""The configuration's sections and keys: each key's default, its check and a line of doc, and
where each section lives in the file (``[sinks.NAME]`` for an output)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, make_dataclass, replace
from typing import TYPE_CHECKING, Any, cast

from bridge.config.migrate import SINKS_TABLE
from bridge.core.errors import ConfigError
from bridge.core.i18n import AUTO, LANGUAGES, N_, _
from bridge.core.keys import (
    check_value,
    field_default,
    fraction,
    gains3,
    ipv4_or_empty,
    non_negative,
    one_of,
    opt,
    port_number,
    port_or_zero,
    positive,
    vrchat_name_or_empty,
    within,
)
from bridge.estimator import DEFAULT_MODE, MODES, ImprovedParams
from bridge.estimator.params import COG_XZ_M_PER_CELL, COG_Y_M_PER_CELL, EstimatorParams
from bridge.net.port_owner import DASHBOARD_PORT
from bridge.sinks.common import BodyConfig
from bridge.sinks.locomotion import LocomotionParams
from bridge.sinks.registry import sink_kinds

if TYPE_CHECKING:
    from bridge.sinks.steamvr_driver_shim import VMTConfig
    from bridge.sinks.vmc import VMCConfig
    from bridge.sinks.vrchat_osc import VRChatConfig

ENDPOINT = "endpoint"                 # [[sinks.endpoint]]

# each default below is the component's own, written once there (tests/test_config.py ties
# every key to it)
_EST = EstimatorParams()
_LOCO = LocomotionParams()


@dataclass(frozen=True)
class SourceConfig:
    url: str = opt("sim://tour", doc=N_("sim://SCENARIO, replay://FILE.csv or a serial port"))
    calibration: str = opt("", doc=N_("calibration file; empty: the one 'calibrate' writes "
                                      "(serial slippers, a balance board: each its own), a "
                                      "standing baseline (sim, replay)"))


@dataclass(frozen=True)
class EstimatorConfig:
    mode: str = opt(DEFAULT_MODE, one_of(*MODES),
                    N_("paper (the paper's method as written) or improved (docs/algorithm.md)"))
    # the COG gains (eqs 1-6) as metres per one cell's standing load, so they suit any weight
    cog_xz_m_per_cell: float = opt(COG_XZ_M_PER_CELL, within(0.001, 1.0, " m"),
                                   N_("COG x/z (AllG, G) per one cell's standing load"))
    cog_y_m_per_cell: float = opt(COG_Y_M_PER_CELL, within(0.001, 1.0, " m"),
                                  N_("COG y, likewise"))
    waist_gain: list[float] = opt(list(_EST.waist_gain), gains3, N_("WG, eq 7"))  # noqa: RUF009
    foot_step_gain: list[float] = opt(list(_EST.foot_step_gain), gains3,  # noqa: RUF009
                               N_("FG, eqs 8-11"))
    ma_window_frames: int = opt(_EST.ma_window_frames, within(1, 1000),
                                N_("eq 7's moving average, frames (paper mode only)"))
    theta_max_deg: float = opt(_EST.theta_max_deg, within(1, 180, " deg"),
                               N_("eq 16's largest turn"))
    stance_width_m: float = opt(_EST.stance_width_m, within(0.05, 0.6, " m"),
                                N_("between the feet at rest"))
    max_foot_lift_m: float = opt(_EST.max_foot_lift_m, within(0.0, 1.0, " m"))

    def param_overrides(self) -> dict[str, Any]:
        """The EstimatorParams.defaults_for keywords these keys stand for."""
        return {"cog_xz_m_per_cell": self.cog_xz_m_per_cell,
                "cog_y_m_per_cell": self.cog_y_m_per_cell,
                "waist_gain": tuple(float(x) for x in self.waist_gain),
                "foot_step_gain": tuple(float(x) for x in self.foot_step_gain),
                "ma_window_frames": self.ma_window_frames,
                "theta_max_deg": self.theta_max_deg, "stance_width_m": self.stance_width_m,
                "max_foot_lift_m": self.max_foot_lift_m}


# the improved mode's own levels that are None in ImprovedParams (from the walk calibration, else
# the population prior) are 0 here: TOML has no None
AUTO_LEVEL = 0.0
AUTO_LEVEL_DOC = N_("0: the mode's own level (your walk's, else the population prior's)")


def _improved_section() -> type:
    """[improved]: every ImprovedParams field, its default ImprovedParams' own (written once
    there; docs/algorithm.md says which measurement set each)."""
    out: list[tuple[str, type, Any]] = []
    for f in fields(ImprovedParams):
        d: Any = f.default
        doc = f.metadata.get("doc", "")
        if d is None:
            # the key's own line, then what 0 means (one sentence each, translated apart)
            out.append((f.name, float, opt(AUTO_LEVEL, non_negative,
                                           f"{doc}|{AUTO_LEVEL_DOC}" if doc else AUTO_LEVEL_DOC)))
        elif isinstance(d, bool):
            out.append((f.name, bool, opt(d, doc=doc)))
        elif isinstance(d, int):
            out.append((f.name, int, opt(d, within(0, 1000), doc)))
        else:
            out.append((f.name, float, opt(float(d), non_negative, doc)))
    return make_dataclass("ImprovedConfig", out, frozen=True)


ImprovedConfig = _improved_section()


def improved_params(section: Any) -> dict[str, Any]:
    """The ImprovedParams keywords an [improved] section stands for (0 levels: None)."""
    auto = {f.name for f in fields(ImprovedParams) if f.default is None}
    return {f.name: (None if f.name in auto and getattr(section, f.name) == AUTO_LEVEL
                     else getattr(section, f.name)) for f in fields(section)}


def check_improved(section: Any, where: str = "") -> None:
    """Raise ConfigError if ImprovedParams would refuse an [improved] section (a level off above
    its on), naming ``where`` (a file) when given."""
    try:
        ImprovedParams(**improved_params(section))
    except ValueError as e:
        raise ConfigError((f"{where}: " if where else "") + _("[improved]: {problem}").format(
            problem=e)) from None


def mode_params(cfg: Config) -> dict[str, dict[str, Any]]:
    """Each estimator mode's own parameters by mode name, as the config gives them."""
    return {"improved": improved_params(cfg.improved)}


@dataclass(frozen=True)
class LocomotionConfig:
    walk_speed_mps: float = opt(_LOCO.walk_speed_mps, positive)
    turn_speed_dps: float = opt(_LOCO.turn_speed_dps, positive)
    dead_zone: float = opt(_LOCO.dead_zone, fraction)
    window_s: float = opt(_LOCO.window_s, positive)
    smoothing_s: float = opt(_LOCO.smoothing_s, non_negative)

    def params(self) -> LocomotionParams:
        """The LocomotionParams these keys stand for."""
        return LocomotionParams(self.walk_speed_mps, self.turn_speed_dps, self.dead_zone,
                                self.window_s, self.smoothing_s)


@dataclass(frozen=True)
class PosesConfig:
    openvr: str = opt("auto", one_of("auto", "on", "off"),
                      N_("SteamVR headset/controllers: auto = when the openvr package is there"))
    vrchat: bool = opt(True, doc=N_("VRChat's own pose output (/tracking/vrsystem)"))
    stale_s: float = opt(0.5, positive, N_("a pose older than this is dropped"))


@dataclass(frozen=True)
class OscQueryConfig:
    enabled: bool = opt(True)
    interfaces: str = opt("all", one_of("loopback", "all"),
                          N_("all: announce on this PC's networks too, with its local-network "
                             "address (VRChat's mDNS does not hear loopback); loopback: only here"))
    address: str = opt("", ipv4_or_empty, N_("the local-network address to announce; empty: "
                                              "the default route's"))
    receive_port: int = opt(0, port_or_zero, N_("0: any free port with OSCQuery, none without "
                                                "(VRChat sends its poses only with it)"))
    receive_host: str = opt("127.0.0.1", doc=N_("where our OSC port listens; a Quest running "
                                                "VRChat on its own needs this PC's LAN address"))
    discovery_wait_s: float = opt(1.0, non_negative)
    prefer: str = opt("", vrchat_name_or_empty,
                      N_("the VRChat to send to while it is seen (its name, as the tray and the "
                         "dashboard list them); empty: the one on this PC, else the one found "
                         "last"))


@dataclass(frozen=True)
class DashboardConfig:
    enabled: bool = opt(True, doc=N_("serve the live dashboard on 127.0.0.1 (only this machine)"))
    port: int = opt(DASHBOARD_PORT, port_number)


@dataclass(frozen=True)
class UiConfig:
    language: str = opt(AUTO, one_of(AUTO, *LANGUAGES),
                        N_("auto: the system's (Windows' display language, LANG elsewhere); "
                           "en or ja"))


def _default_sinks() -> dict[str, Any]:
    return {name: kind.section() if kind.section is not None else ()
            for name, kind in sink_kinds().items()}


@dataclass(frozen=True)
class Config:
    source: SourceConfig = field(default_factory=SourceConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    improved: Any = field(default_factory=ImprovedConfig)
    body: BodyConfig = field(default_factory=BodyConfig)
    locomotion: LocomotionConfig = field(default_factory=LocomotionConfig)
    poses: PosesConfig = field(default_factory=PosesConfig)
    oscquery: OscQueryConfig = field(default_factory=OscQueryConfig)
    dashboard: DashboardConfig = field(default_factory=DashboardConfig)
    ui: UiConfig = field(default_factory=UiConfig)
    # each output's section by its name in sink_kinds(): [sinks.NAME] (a dataclass), or the
    # [[sinks.NAME]] tables (a tuple)
    sinks: dict[str, Any] = field(default_factory=_default_sinks)
    path: str = ""

    # the outputs every entry point knows by name (a new one is read with ``section``)
    @property
    def vrchat(self) -> VRChatConfig:
        return cast("VRChatConfig", self.sinks["vrchat"])

    @property
    def vmt(self) -> VMTConfig:
        return cast("VMTConfig", self.sinks["vmt"])

    @property
    def vmc(self) -> VMCConfig:
        return cast("VMCConfig", self.sinks["vmc"])

    @property
    def endpoints(self) -> tuple[Any, ...]:
        return cast(tuple[Any, ...], self.sinks[ENDPOINT])

    def section(self, name: str) -> Any:
        """Section ``name``: a top-level one (``body``) or an output's (``vrchat``)."""
        return self.sinks[name] if name in sink_kinds() else getattr(self, name)

    def without_outputs(self, keep: tuple[str, ...] = ()) -> Config:
        """This configuration with every output off but those in ``keep`` (``record``): a
        [sinks.NAME] section gets ``enabled = false``, a list of [[sinks.NAME]] goes."""
        sinks = {name: value if name in keep else (
            replace(value, enabled=False) if sink_kinds()[name].section is not None else ())
            for name, value in self.sinks.items()}
        return replace(self, sinks=sinks)

    def with_section(self, name: str, value: Any) -> Config:
        """This configuration with section ``name`` replaced by ``value``."""
        if name in sink_kinds():
            return replace(self, sinks={**self.sinks, name: value})
        if name == "improved":
            # the environment, the flags and the dashboard's settings come this way: checked
            # as a file's [improved] is
            check_improved(value)
        return replace(self, **{name: value})


TOP_SECTIONS = {"source": SourceConfig, "estimator": EstimatorConfig,
                "improved": ImprovedConfig, "body": BodyConfig,
                "locomotion": LocomotionConfig, "poses": PosesConfig,
                "oscquery": OscQueryConfig, "dashboard": DashboardConfig, "ui": UiConfig}


def section_types() -> dict[str, type]:
    """Every section with keys, by name, in the file's order: the user's and the estimator's,
    each output's [sinks.NAME] (read from the sinks' registry when asked, so a new output needs
    nothing here), then the rest."""
    out: dict[str, type] = {}
    for name, cls in TOP_SECTIONS.items():
        out[name] = cls
        if name == "body":
            out.update({sink: kind.section for sink, kind in sink_kinds().items()
                        if kind.section is not None})
    return out


def shown(name: object) -> str:
    """A key or section name as a one-line error shows it: as written when it is printable,
    else quoted with its escapes (a TOML key may hold a newline)."""
    s = str(name)
    return s if s.isprintable() else repr(s)


def section_key(name: str) -> str:
    """Where section ``name`` lives in the file: ``sinks.vrchat`` for a sink."""
    return f"{SINKS_TABLE}.{name}" if name in sink_kinds() else name


def build_section(name: str, cls: type, table: Any, src: str) -> Any:
    section = section_key(name)
    if not isinstance(table, dict):
        raise ConfigError(_("{file}: [{section}] must be a table").format(file=src,
                                                                          section=section))
    known = {f.name: f for f in fields(cls)}
    values = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(_("{file}: {key}: unknown key (known: {known})").format(
                file=src, key=f"{section}.{shown(key)}", known=", ".join(sorted(known))))
        values[key] = check_value(f"{src}: {section}.{key}", known[key], value)
    defaults = {name: field_default(f) for name, f in known.items()}
    return cls(**{**defaults, **values})


def defaults() -> Config:
    return Config()
