"""Configurable OSC endpoints: rig values mapped onto address templates from the config, for
platforms without a built-in sink (avatar parameters, world or app endpoints, ChilloutVR's
input, Resonite's OSC components). docs/platforms.md has examples.

    [[sinks.endpoint]]
    name = "cvr-input"
    host = "127.0.0.1"
    port = 9000
    rate_hz = 30
    [[sinks.endpoint.value]]
    address = "/input/Vertical"
    source = "axes.vertical"
    type = "float"          # float | int | bool
    scale = 1.0             # sent = clamp(value * scale + offset, min, max)
    offset = 0.0
    min = -1.0
    max = 1.0

Sources are names from a fixed table (``SOURCES``), never expressions: the config is data.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bridge.core.errors import ConfigError
from bridge.core.frames import RigFrame
from bridge.core.geometry import Pose
from bridge.core.i18n import _, ngettext
from bridge.core.toml_text import toml_value
from bridge.net.udp import UdpSender
from bridge.protocols.osc import encode_bundle, encode_message
from bridge.sinks.base import Sink, Tick
from bridge.sinks.common import lift
from bridge.sinks.locomotion import Axes, Locomotion, LocomotionParams
from bridge.sinks.registry import SinkContext, SinkKind

TYPES = ("float", "int", "bool")
STALE_S = 0.3        # no frame for this long: values with a rest value go to it
REST_REPEATS = 3
FRAMES = ("in_place", "world")
_PARTS = ("waist", "lfoot", "rfoot", "head", "lhand", "rhand")
_COMPONENTS = ("x", "y", "z", "yaw")


def _part_pose(rig: RigFrame, tick: Tick, part: str, in_place: bool) -> Pose | None:
    if part in ("waist", "lfoot", "rfoot"):
        grounded = tick.body if in_place else tick.travelled_body
        assert grounded is not None
        if part == "waist":
            return grounded.hip
        # the foot itself, on the ground (lifted by 0, as the trackers' feet are by their height)
        return lift(grounded.left_foot if part == "lfoot" else grounded.right_foot, 0.0)
    pose = {"head": rig.head, "lhand": rig.left_hand, "rhand": rig.right_hand}[part]
    if pose is None:
        return None
    return rig.in_place(pose) if in_place else pose


def _component(pose: Pose | None, comp: str) -> float | None:
    if pose is None:
        return None
    if comp == "yaw":
        return pose.yaw_deg
    return pose.position["xyz".index(comp)]


# (the estimate, its tick, the locomotion axes, in place?) -> the value
Getter = Callable[[RigFrame, Tick, Axes, bool], float | None]


def _pose_getter(part: str, comp: str) -> Getter:
    return lambda rig, tick, ax, ip: _component(_part_pose(rig, tick, part, ip), comp)


SOURCES: dict[str, Getter] = {f"{p}.{c}": _pose_getter(p, c) for p in _PARTS for c in _COMPONENTS}
SOURCES.update({
    "contact_r": lambda rig, tick, ax, ip: 1.0 if rig.contact_r else 0.0,
    "contact_l": lambda rig, tick, ax, ip: 1.0 if rig.contact_l else 0.0,
    "heading": lambda rig, tick, ax, ip: rig.heading_deg,
    "final_rot": lambda rig, tick, ax, ip: rig.final_rot_deg,
    "travel.x": lambda rig, tick, ax, ip: rig.travel.position[0],
    "travel.z": lambda rig, tick, ax, ip: rig.travel.position[2],
    "axes.vertical": lambda rig, tick, ax, ip: ax.vertical,
    "axes.horizontal": lambda rig, tick, ax, ip: ax.horizontal,
    "axes.look": lambda rig, tick, ax, ip: ax.look_horizontal,
})


@dataclass(frozen=True)
class ValueSpec:
    address: str
    source: str
    type: str = "float"
    scale: float = 1.0
    offset: float = 0.0
    min: float | None = None
    max: float | None = None
    rest: float | None = None     # sent on stop, pause and source loss (default 0 for axes.*)

    def __post_init__(self) -> None:
        # movement axes latch in the receivers we know: they rest at 0 unless told otherwise
        if self.rest is None and self.source.startswith("axes."):
            object.__setattr__(self, "rest", 0.0)


@dataclass(frozen=True)
class EndpointSpec:
    name: str
    host: str
    port: int
    values: tuple[ValueSpec, ...]
    rate_hz: float = 30.0
    frame: str = "in_place"


def _num(where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(f"{where}: " + _("{value} is not a finite number").format(value=repr(v)))
    return float(v)


def _valid_address(a: str) -> bool:
    return a.startswith("/") and not any(ch in a for ch in " #*,?[]{}\x00")


def parse_endpoints(items: Any, src: str, key: str = "sinks.endpoint"
                    ) -> tuple[EndpointSpec, ...]:
    """Validate ``[[sinks.endpoint]]`` tables; errors name the file, the endpoint and the key."""
    if not isinstance(items, list):
        raise ConfigError(f"{src}: {key}: " + _("use [[{key}]] tables").format(key=key))
    out = []
    for i, e in enumerate(items):
        where = f"{src}: {key}[{i}]"
        if not isinstance(e, dict):
            raise ConfigError(f"{where}: " + _("must be a table"))
        unknown = sorted(set(e) - {"name", "host", "port", "rate_hz", "frame", "value"})
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: " + _("unknown key"))
        name = e.get("name", f"endpoint{i}")
        host = e.get("host", "127.0.0.1")
        port = e.get("port")
        if not isinstance(name, str) or not isinstance(host, str):
            raise ConfigError(f"{where}: " + _("name and host are strings"))
        if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
            raise ConfigError(f"{where}.port: " + _("{port} is not a port (1-65535)").format(
                port=repr(port)))
        rate = _num(f"{where}.rate_hz", e.get("rate_hz", 30.0))
        if rate < 0:
            raise ConfigError(f"{where}.rate_hz: " + _("must not be negative"))
        frame = e.get("frame", "in_place")
        if frame not in FRAMES:
            raise ConfigError(f"{where}.frame: " + _("{option}; choose one of {choices}").format(
                option=repr(frame), choices=", ".join(FRAMES)))
        values = e.get("value", [])
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: " + _("needs at least one [[{table}]]").format(
                table=f"{key}.value"))
        specs = []
        for j, v in enumerate(values):
            vw = f"{where}.value[{j}]"
            if not isinstance(v, dict):
                raise ConfigError(f"{vw}: " + _("must be a table"))
            unknown = sorted(set(v) - {"address", "source", "type", "scale", "offset", "min",
                                       "max", "rest"})
            if unknown:
                raise ConfigError(f"{vw}.{unknown[0]}: " + _("unknown key"))
            address, source = v.get("address"), v.get("source")
            if not isinstance(address, str) or not _valid_address(address):
                raise ConfigError(f"{vw}.address: " + _(
                    "{address} is not an OSC address (/like/this, no spaces or wildcards)")
                    .format(address=repr(address)))
            if source not in SOURCES:
                raise ConfigError(f"{vw}.source: " + _(
                    "{source} is not a known value (e.g. lfoot.y, waist.yaw, axes.vertical, "
                    "contact_r, heading)").format(source=repr(source)))
            typ = v.get("type", "float")
            if typ not in TYPES:
                raise ConfigError(f"{vw}.type: " + _("{option}; choose one of {choices}").format(
                    option=repr(typ), choices=", ".join(TYPES)))
            lo = _num(f"{vw}.min", v["min"]) if "min" in v else None
            hi = _num(f"{vw}.max", v["max"]) if "max" in v else None
            if lo is not None and hi is not None and lo > hi:
                raise ConfigError(f"{vw}: " + _("min {lo:g} is above max {hi:g}").format(
                    lo=lo, hi=hi))
            rest = _num(f"{vw}.rest", v["rest"]) if "rest" in v else None
            specs.append(ValueSpec(address, source, typ, _num(f"{vw}.scale", v.get("scale", 1.0)),
                                   _num(f"{vw}.offset", v.get("offset", 0.0)), lo, hi, rest))
        out.append(EndpointSpec(name, host, port, tuple(specs), rate, frame))
    return tuple(out)


class OscEndpointSink(Sink):
    def __init__(self, spec: EndpointSpec, locomotion: LocomotionParams | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(spec.rate_hz or None, clock)
        self.spec = spec
        self.name = f"osc:{spec.name}"
        self._sender = UdpSender(spec.host, spec.port)
        self._loco = Locomotion(locomotion)
        self.skipped = 0        # values not sent this tick (missing or not finite)
        self._needs_axes = any(v.source.startswith("axes.") for v in spec.values)
        self._last_write: float | None = None
        self._resting = True    # nothing sent yet: nothing to put to rest

    @property
    def target(self) -> str:
        return str(self._sender)

    def datagrams_sent(self) -> int | None:
        return self._sender.sent

    def _write(self, tick: Tick) -> None:
        rig = tick.rig
        if rig is None:
            return
        axes = Axes()
        if self._needs_axes:
            axes = self._loco.update(rig.t_s, rig.travel.position[0], rig.travel.position[2],
                                     rig.heading_deg)
        in_place = self.spec.frame == "in_place"
        msgs = []
        for v in self.spec.values:
            raw = SOURCES[v.source](rig, tick, axes, in_place)
            x = None if raw is None else raw * v.scale + v.offset
            if x is None or not math.isfinite(x):      # scaling may overflow too
                self.skipped += 1
                continue
            msgs.append(self._message(v, x))
        if msgs:
            self._sender.send(encode_bundle(msgs))
        self._last_write = tick.wall_s
        self._resting = False

    @staticmethod
    def _message(v: ValueSpec, x: float) -> bytes:
        """Clamp, then type: an int rounds half to even, a bool is true from 0.5 on."""
        if v.min is not None:
            x = max(v.min, x)
        if v.max is not None:
            x = min(v.max, x)
        arg: float | int | bool
        if v.type == "float":
            arg = float(x)
        elif v.type == "int":
            arg = round(max(-(2.0**31), min(2.0**31 - 1, x)))
        else:
            arg = x >= 0.5
        return encode_message(v.address, [arg])

    def _send_rest(self) -> None:
        """The rest values (movement axes to 0): on stop, pause, and when frames stop."""
        msgs = [self._message(v, v.rest) for v in self.spec.values if v.rest is not None]
        if msgs and not self._resting:
            self._resting = True
            self._loco.reset()
            self._sender.send_repeated(encode_bundle(msgs), REST_REPEATS)

    def _idle(self, now: float) -> None:
        if self._last_write is not None and now - self._last_write >= STALE_S:
            self._send_rest()

    def _pause(self) -> None:
        self._send_rest()

    def state(self) -> str:
        skipped = (", " + _("{count} values skipped").format(count=self.skipped)
                   if self.skipped else "")
        return f"-> {self.target} {self.rate_out_hz:.0f}/s" + skipped + self.counts_note()

    def set_locomotion(self, params: LocomotionParams) -> None:
        """New speeds and dead zones (the dashboard), from the next tick on."""
        self._loco = Locomotion(params)

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self._guard(self._send_rest)
        self._sender.close()


# -- [[sinks.endpoint]]: its tables and its factory -----------------------------------------------

def build(specs: tuple[EndpointSpec, ...], ctx: SinkContext) -> list[Sink]:
    out: list[Sink] = []
    for spec in specs:
        sink = OscEndpointSink(spec, ctx.locomotion)
        out.append(sink)
        ctx.notes.append(ngettext("OSC endpoint {name} -> {target} ({count} value)",
                                  "OSC endpoint {name} -> {target} ({count} values)",
                                  len(spec.values)).format(name=spec.name, target=sink.target,
                                                           count=len(spec.values)))
    return out


def write_endpoints(specs: tuple[EndpointSpec, ...], key: str) -> list[str]:
    """The TOML lines of ``specs`` as [[KEY]] tables (``config show``)."""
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


KIND = SinkKind(build, parse_list=parse_endpoints, write_list=write_endpoints,
                doc="docs/platforms.md")
