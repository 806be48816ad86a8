"""The outputs the bridge can send to, by name: each one's ``[sinks.NAME]`` keys and its factory.

``SINK_KINDS`` is to sinks what ``bridge.sources.BACKENDS`` is to sources: the config reads and
checks ``[sinks.NAME]`` with the entry's ``section`` dataclass (or parses ``[[sinks.NAME]]``
tables with its ``parse_list``), and ``bridge.runtime.app`` builds every entry in turn with its
``build``, which returns the sinks it opened (none when the section is off). Adding an output is
its sink module, one entry here, its docs page and the shared sink suite
(docs/architecture.md, "Adding things"). A factory imports its sink module only when it builds
one, so the config stays light to load.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from bridge.config.checks import (
    non_negative,
    one_of,
    opt,
    port_number,
    port_or_default,
    port_or_zero,
    tracker_ids,
    vmt_indices,
)
from bridge.config.toml_text import toml_value
from bridge.core.i18n import N_, _, ngettext
from bridge.protocols import vmc, vmt, vrchat

if TYPE_CHECKING:
    from bridge.config.schema import BodyConfig
    from bridge.sinks.base import Sink
    from bridge.sinks.locomotion import LocomotionParams


@dataclass(frozen=True)
class VRChatConfig:
    enabled: bool = opt(True)
    trackers: bool = opt(True, doc=N_("send OSC trackers (false: locomotion input only, e.g. "
                                      "with SteamVR trackers through VMT)"))
    host: str = opt("", doc=N_("empty: find VRChat with OSCQuery, else 127.0.0.1"))
    port: int = opt(0, port_or_default, N_(
        "0: 9000, or the port OSCQuery finds VRChat on; another port is kept even then (VRChat "
        "advertises 9000 after --osc moved it)"))
    mode: str = opt(vrchat.MODE_INPUT, one_of(*vrchat.MODES))
    rate_hz: float = opt(0.0, non_negative, N_("0: every frame"))
    head_yaw: str = opt(vrchat.HEAD_YAW_SNAP, one_of(*vrchat.HEAD_YAW_POLICIES))
    tracker_ids: list[int] = opt([vrchat.TRACKER_HIP, vrchat.TRACKER_LEFT_FOOT,  # noqa: RUF009
                             vrchat.TRACKER_RIGHT_FOOT], tracker_ids,
                            N_("hip, left foot, right foot"))


@dataclass(frozen=True)
class VMTConfig:
    enabled: bool = opt(False, doc=N_("SteamVR trackers through Virtual Motion Tracker"))
    host: str = opt("127.0.0.1")
    port: int = opt(vmt.DRIVER_PORT, port_number)
    indices: list[int] = opt(list(vmt.DEFAULT_INDICES), vmt_indices,  # noqa: RUF009
                        N_("hip, left foot, right foot"))
    enable: int = opt(vmt.ENABLE_TRACKER,
                      lambda v: None if 1 <= v <= 7 else f"{v}: choose a VMT mode 1..7",
                      N_("1 tracker, 7 VIVE-tracker compatible, 2/3/5/6 controllers"))
    frame: str = opt("unity", one_of("unity", "driver"), N_("/VMT/Room/Unity or /VMT/Room/Driver"))
    listen_port: int = opt(0, port_or_zero, N_("0: do not listen (VMT Manager needs 39571, "
                                                 "where the driver reports); a port: read the "
                                                 "driver's status there"))
    rate_hz: float = opt(0.0, non_negative, N_("0: every frame"))


@dataclass(frozen=True)
class VMCConfig:
    enabled: bool = opt(False, doc=N_("VMC protocol for VTuber and avatar tools"))
    host: str = opt("127.0.0.1")
    port: int = opt(0, port_or_zero, N_("0: 39540 for a performer, 39539 for a marionette"))
    target: str = opt(vmc.TARGET_PERFORMER, one_of(*vmc.TARGETS))
    rate_hz: float = opt(vmc.DEFAULT_RATE_HZ, non_negative)
    feet_bones: bool = opt(False, doc=N_("marionette: also send the feet's rotations (legs not "
                                         "solved, see docs/platforms.md)"))


@dataclass
class SinkContext:
    """What a factory may use besides its own section: the shared ``[body]``, the locomotion
    settings, where VRChat was found (OSCQuery, the flags or the config: bridge.runtime.app),
    and ``notes``, a line per output for the user."""

    body: BodyConfig
    locomotion: LocomotionParams
    vrchat_target: tuple[str, int, str] = (vrchat.DEFAULT_HOST, vrchat.DEFAULT_SEND_PORT,
                                           N_("default"))
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class SinkKind:
    """One output: ``build(section, context)`` opens its sinks. Its keys are a ``section``
    dataclass (``[sinks.NAME]``), or a list of ``[[sinks.NAME]]`` tables that ``parse_list(items,
    file, key)`` checks and ``write_list`` writes."""

    build: Callable[[Any, SinkContext], list[Sink]]
    section: type | None = None
    parse_list: Callable[[Any, str, str], tuple[Any, ...]] | None = None
    # and, for such a list, ``write_list(items, key)``: its TOML lines (``config show``)
    write_list: Callable[[Any, str], list[str]] | None = None
    doc: str = ""            # its page in docs/, which names its keys (a test checks)


def _vrchat(s: VRChatConfig, ctx: SinkContext) -> list[Sink]:
    if not s.enabled:
        return []
    from bridge.sinks.vrchat_osc import TrackerIds, VRChatSink

    host, port, note = ctx.vrchat_target
    ox, oy, oz = ctx.body.head_offset_m          # three, checked by vector3
    sink = VRChatSink(
        host, port, mode=s.mode, rate_hz=s.rate_hz or None, height_m=ctx.body.height_m,
        head_yaw=s.head_yaw, trackers=TrackerIds(*s.tracker_ids), locomotion=ctx.locomotion,
        foot_tracker_height_m=ctx.body.foot_tracker_height_m,
        head_offset_m=(ox, oy, oz), send_trackers=s.trackers, target_note=note)
    ctx.notes.append((_("VRChat OSC -> {target} ({note}), {mode} mode") if s.trackers else
                      _("VRChat OSC -> {target} ({note}), {mode} mode, locomotion only"))
                     .format(target=f"{host}:{port}", note=_(note), mode=s.mode))
    return [sink]


def _vmt(s: VMTConfig, ctx: SinkContext) -> list[Sink]:
    if not s.enabled:
        return []
    from bridge.sinks.steamvr_driver_shim import VMTSink

    hip, left, right = s.indices                 # three, checked by vmt_indices
    sink = VMTSink(s.host, s.port, indices=(hip, left, right), enable=s.enable,
                   driver_frame=s.frame == "driver", listen_port=s.listen_port or None,
                   rate_hz=s.rate_hz or None,
                   foot_tracker_height_m=ctx.body.foot_tracker_height_m)
    ctx.notes.append(_("SteamVR trackers through VMT -> {target}, indices {indices}").format(
        target=sink.target, indices=s.indices))
    return [sink]


def _vmc(s: VMCConfig, ctx: SinkContext) -> list[Sink]:
    if not s.enabled:
        return []
    from bridge.sinks.vmc import VMCSink

    sink = VMCSink(s.host, s.port or None, target=s.target, rate_hz=s.rate_hz or None,
                   foot_tracker_height_m=ctx.body.foot_tracker_height_m,
                   feet_bones=s.feet_bones)
    ctx.notes.append(_("VMC -> {target} ({kind})").format(target=sink.target, kind=s.target))
    return [sink]


def _endpoints(specs: tuple[Any, ...], ctx: SinkContext) -> list[Sink]:
    if not specs:
        return []
    from bridge.sinks.osc_endpoints import OscEndpointSink

    out: list[Sink] = []
    for spec in specs:
        sink = OscEndpointSink(spec, ctx.locomotion)
        out.append(sink)
        ctx.notes.append(ngettext("OSC endpoint {name} -> {target} ({count} value)",
                                  "OSC endpoint {name} -> {target} ({count} values)",
                                  len(spec.values)).format(name=spec.name, target=sink.target,
                                                           count=len(spec.values)))
    return out


def _parse_endpoints(items: Any, src: str, key: str) -> tuple[Any, ...]:
    from bridge.sinks.osc_endpoints import parse_endpoints

    return parse_endpoints(items, src, key=key)


def _write_endpoints(specs: tuple[Any, ...], key: str) -> list[str]:
    lines: list[str] = []
    for e in specs:
        lines += ["", f"[[{key}]]", f"name = {toml_value(e.name)}",
                  f"host = {toml_value(e.host)}", f"port = {e.port}",
                  f"rate_hz = {e.rate_hz!r}", f"frame = {toml_value(e.frame)}"]
        for v in e.values:
            lines += [f"[[{key}.value]]", f"address = {toml_value(v.address)}",
                      f"source = {toml_value(v.source)}", f"type = {toml_value(v.type)}",
                      f"scale = {v.scale!r}", f"offset = {v.offset!r}"]
            lines += [f"{k} = {getattr(v, k)!r}" for k in ("min", "max", "rest")
                      if getattr(v, k) is not None]
    return lines


ENDPOINT = "endpoint"                 # [[sinks.endpoint]]
# name -> its keys and its factory, built in this order (the status lists them so)
SINK_KINDS: dict[str, SinkKind] = {
    "vrchat": SinkKind(_vrchat, VRChatConfig, doc="docs/vrchat.md"),
    "vmt": SinkKind(_vmt, VMTConfig, doc="docs/platforms.md"),
    "vmc": SinkKind(_vmc, VMCConfig, doc="docs/platforms.md"),
    ENDPOINT: SinkKind(_endpoints, parse_list=_parse_endpoints, write_list=_write_endpoints,
                       doc="docs/platforms.md"),
}
