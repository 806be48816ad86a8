"""The configuration's sections and keys: each key's default, its check and a line of doc, and
where each section lives in the file (``[sinks.NAME]`` for an output)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

from bridge.config.checks import (
    _fraction,
    _gains3,
    _height,
    _ipv4_or_empty,
    _non_negative,
    _one_of,
    _port,
    _port_or_default,
    _port_or_zero,
    _positive,
    _tracker_ids,
    _vector3,
    _vmt_indices,
    _within,
    check_value,
    field_default,
)
from bridge.core.errors import ConfigError
from bridge.core.i18n import AUTO, LANGUAGES, N_, _
from bridge.estimator import DEFAULT_MODE, MODES
from bridge.estimator.params import DEFAULT_HEIGHT_M
from bridge.net.port_owner import DASHBOARD_PORT
from bridge.protocols import vmc, vmt, vrchat
from bridge.sinks.common import FOOT_TRACKER_HEIGHT_M, HEAD_ROOT_OFFSET_M

if TYPE_CHECKING:
    from bridge.sinks.locomotion import LocomotionParams


def opt(default: Any, check: Any = None, doc: str = "") -> Any:
    """A config key: its default, a check returning a problem (or None), a line of doc."""
    meta = {"check": check, "doc": doc}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class SourceConfig:
    url: str = opt("sim://tour", doc=N_("sim://SCENARIO, replay://FILE.csv or a serial port"))
    calibration: str = opt("", doc=N_("calibration file; empty: the one 'calibrate' writes "
                                      "(serial slippers), a standing baseline (sim, replay)"))


@dataclass(frozen=True)
class EstimatorConfig:
    mode: str = opt(DEFAULT_MODE, _one_of(*MODES),
                    N_("paper (the paper's method as written) or improved (docs/algorithm.md)"))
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
class BodyConfig:
    """What the outputs share about the user's body."""

    height_m: float = opt(DEFAULT_HEIGHT_M, _height, N_("your standing height"))
    foot_tracker_height_m: float = opt(FOOT_TRACKER_HEIGHT_M, _non_negative,
                                       N_("a foot tracker's height above the sole"))
    head_offset_m: list = opt(list(HEAD_ROOT_OFFSET_M), _vector3,  # noqa: RUF009
                              N_("headset -> head-bone root"))


@dataclass(frozen=True)
class VRChatConfig:
    enabled: bool = opt(True)
    trackers: bool = opt(True, doc=N_("send OSC trackers (false: locomotion input only, e.g. "
                                      "with SteamVR trackers through VMT)"))
    host: str = opt("", doc=N_("empty: find VRChat with OSCQuery, else 127.0.0.1"))
    port: int = opt(0, _port_or_default, N_(
        "0: 9000, or the port OSCQuery finds VRChat on; another port is kept even then (VRChat "
        "advertises 9000 after --osc moved it)"))
    mode: str = opt(vrchat.MODE_INPUT, _one_of(*vrchat.MODES))
    rate_hz: float = opt(0.0, _non_negative, N_("0: every frame"))
    head_yaw: str = opt(vrchat.HEAD_YAW_SNAP, _one_of(*vrchat.HEAD_YAW_POLICIES))
    tracker_ids: list = opt([vrchat.TRACKER_HIP, vrchat.TRACKER_LEFT_FOOT,  # noqa: RUF009
                             vrchat.TRACKER_RIGHT_FOOT], _tracker_ids,
                            N_("hip, left foot, right foot"))


@dataclass(frozen=True)
class VMTConfig:
    enabled: bool = opt(False, doc=N_("SteamVR trackers through Virtual Motion Tracker"))
    host: str = opt("127.0.0.1")
    port: int = opt(vmt.DRIVER_PORT, _port)
    indices: list = opt(list(vmt.DEFAULT_INDICES), _vmt_indices,  # noqa: RUF009
                        N_("hip, left foot, right foot"))
    enable: int = opt(vmt.ENABLE_TRACKER,
                      lambda v: None if 1 <= v <= 7 else f"{v}: choose a VMT mode 1..7",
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
    target: str = opt(vmc.TARGET_PERFORMER, _one_of(*vmc.TARGETS))
    rate_hz: float = opt(vmc.DEFAULT_RATE_HZ, _non_negative)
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
    port: int = opt(DASHBOARD_PORT, _port)


@dataclass(frozen=True)
class UiConfig:
    language: str = opt(AUTO, _one_of(AUTO, *LANGUAGES),
                        N_("auto: the system's (Windows' display language, LANG elsewhere); "
                           "en or ja"))


@dataclass(frozen=True)
class Config:
    source: SourceConfig = field(default_factory=SourceConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    body: BodyConfig = field(default_factory=BodyConfig)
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


SECTION_TYPES = {"source": SourceConfig, "estimator": EstimatorConfig, "body": BodyConfig,
                  "vrchat": VRChatConfig, "vmt": VMTConfig, "vmc": VMCConfig,
                  "locomotion": LocomotionConfig, "poses": PosesConfig,
                  "oscquery": OscQueryConfig, "dashboard": DashboardConfig, "ui": UiConfig}
SINKS = ("vrchat", "vmt", "vmc")      # [sinks.NAME] in the file, cfg.NAME in code
SINKS_TABLE = "sinks"
ENDPOINT = "endpoint"                 # [[sinks.endpoint]]


def section_key(name: str) -> str:
    """Where section ``name`` lives in the file: ``sinks.vrchat`` for a sink."""
    return f"{SINKS_TABLE}.{name}" if name in SINKS else name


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
                file=src, key=f"{section}.{key}", known=", ".join(sorted(known))))
        values[key] = check_value(f"{src}: {section}.{key}", known[key], value)
    defaults = {name: field_default(f) for name, f in known.items()}
    return cls(**{**defaults, **values})


def defaults() -> Config:
    return Config(**{name: build_section(name, cls, {}, "defaults")
                     for name, cls in SECTION_TYPES.items()})
