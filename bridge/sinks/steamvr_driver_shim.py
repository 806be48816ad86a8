"""SteamVR trackers through Virtual Motion Tracker (VMT), an existing OpenVR driver we talk to
over OSC (bridge/protocols/vmt.py). Writing our own OpenVR driver is out of scope.

Sends the hip and both feet, in place (travel removed: SteamVR games see the user's real body,
and the avatar's walking comes from VRChat's input or the game's own locomotion), one
``/VMT/Room/Unity`` message per tracker per tick in one bundle.

The driver's state: VMT Manager binds UDP 39571, where the driver sends ``/VMT/Out/*``, and
does not work when another program holds it (VMT's docs/note_en.md), so by default the bridge
does not listen there. It then reads the driver's presence from its own sends: a driver that
does not run refuses them (ICMP port unreachable, seen by the connected send socket). Given a
``listen_port`` (VMT Manager closed, or the driver's ``SendPort`` in VMT's setting.json moved
to another port), it also reads ``/VMT/Out/Alive`` and ``/VMT/Out/Unavailable``.

VMT holds a pose until told otherwise, so on shutdown, pause and source loss every tracker we
drove gets ``enable 0``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bridge.core.i18n import N_, _, warning_line
from bridge.core.keys import non_negative, one_of, opt, port_number, port_or_zero, three_roles
from bridge.net.osc_receiver import OscReceiver
from bridge.net.udp import UdpSender
from bridge.protocols import vmt
from bridge.protocols.osc import encode_bundle
from bridge.sinks.base import Sink, Tick
from bridge.sinks.common import FOOT_TRACKER_HEIGHT_M, HoldLastValid
from bridge.sinks.registry import OutputSection, SinkContext, SinkKind

log = logging.getLogger(__name__)

STALE_S = 0.3          # no frame for this long: the trackers are disabled until frames return
ALIVE_TIMEOUT_S = 3.0  # the driver says Alive about once a second while SteamVR runs
DISABLE_REPEATS = 3
ROLES = ("hip", "left_foot", "right_foot")


class VMTSink(Sink):
    name = "steamvr"

    def __init__(self, host: str = "127.0.0.1", port: int = vmt.DRIVER_PORT,
                 indices: tuple[int, int, int] = vmt.DEFAULT_INDICES,
                 enable: int = vmt.ENABLE_TRACKER,
                 driver_frame: bool = False, listen_port: int | None = None,
                 rate_hz: float | None = None,
                 foot_tracker_height_m: float = FOOT_TRACKER_HEIGHT_M,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(rate_hz, clock)
        if len(set(indices)) != 3 or not all(0 <= i <= vmt.MAX_INDEX for i in indices):
            raise ValueError(f"VMT indices must be three different numbers 0..{vmt.MAX_INDEX}")
        if enable not in vmt.ENABLE_MODES or enable == vmt.ENABLE_DISABLE:
            raise ValueError("VMT enable mode must be 1..7")
        self.indices = dict(zip(ROLES, indices, strict=True))
        self.enable = enable
        self.driver_frame = driver_frame
        self.foot_tracker_height_m = foot_tracker_height_m
        self._sender = UdpSender(host, port)
        self._hold = HoldLastValid()
        self._driven: set[int] = set()
        self._last_write_wall: float | None = None
        self.driver_version = ""
        self.driver_state = _("no word from the VMT driver yet (is SteamVR running with VMT?)")
        self._alive_at: float | None = None
        self.unavailable = ""
        self.receiver: OscReceiver | None = None
        self.listen_note = ""
        if listen_port is not None:
            try:
                self.receiver = OscReceiver(
                    "127.0.0.1", listen_port, clock=clock, purpose=_("the VMT driver's status"),
                    fix=_("set sinks.vmt.listen_port (0: do not listen)")).start()
            except Exception as e:
                # VMT Manager listens on 39571 too while it is open: run without the status
                self.listen_note = str(e)
                log.warning("%s", self.listen_note)

    @property
    def target(self) -> str:
        return str(self._sender)

    def datagrams_sent(self) -> int | None:
        return self._sender.sent

    @property
    def held(self) -> int:
        return self._hold.held

    # -- driver status -------------------------------------------------------------------------
    def _read_driver(self) -> None:
        if self.receiver is None:
            self._driver_from_sends()
            return
        for t, address, args in self.receiver.drain():
            if address == vmt.ADDR_ALIVE:
                self._alive_at = t
                self.driver_version = _one_line(args[0]) if args else ""
            elif address == vmt.ADDR_UNAVAILABLE:
                # VMT sends this after every Alive; code 0 means "OK"
                code = int(args[0]) if args and isinstance(args[0], int) else -1
                reason = _one_line(args[1]) if len(args) > 1 else ""
                if code == 0:
                    self.unavailable = ""
                elif code == vmt.UNAVAILABLE_ROOM_MATRIX:
                    self.unavailable = _("the room matrix is not set: open VMT Manager and "
                                         "press 'Set Room Matrix'")
                else:
                    self.unavailable = _("unavailable (code {code}: {reason})").format(
                        code=code, reason=reason)
        alive = self._alive_at is not None and self._clock() - self._alive_at <= ALIVE_TIMEOUT_S
        if self._alive_at is None:
            self.driver_state = _("no word from the VMT driver yet (is SteamVR running with "
                                  "VMT?)")
        elif not alive:
            self.driver_state = _("the VMT driver stopped answering (SteamVR closed?)")
        elif self.driver_version:
            self.driver_state = _("VMT driver {version} alive").format(
                version=self.driver_version)
        else:
            self.driver_state = _("VMT driver alive")
        if self.unavailable and alive:
            self.driver_state += f", {self.unavailable}"

    def no_receiver(self) -> str:
        return ""       # the driver's state says it, in VMT's terms

    def _driver_from_sends(self) -> None:
        """Without the status port: a driver that does not run refuses our datagrams."""
        if self.refused_lately():
            self.driver_state = _("no VMT driver listens on {target} (is SteamVR running "
                                  "with VMT?)").format(target=self.target)
        elif self.written:
            self.driver_state = _("the VMT driver's port {target} is open (its status is not "
                                  "read: sinks.vmt.listen_port = 0 leaves 39571 to VMT "
                                  "Manager)").format(target=self.target)

    # -- Sink hooks -----------------------------------------------------------------------------
    def _write(self, tick: Tick) -> None:
        self._read_driver()
        self._last_write_wall = tick.wall_s
        rig = tick.rig
        if rig is None:
            return
        # in place, and in the room: VMT's space is SteamVR's standing space, where the user is
        body = tick.room_trackers(self.foot_tracker_height_m)
        assert body is not None
        msgs = []
        for role in ROLES:
            pose = self._hold.check(role, body[role])
            if pose is None:
                continue
            index = self.indices[role]
            msgs.append(vmt.room_message(index, self.enable, pose, self.driver_frame))
            self._driven.add(index)
        if msgs:
            self._sender.send(encode_bundle(msgs))

    def _idle(self, now: float) -> None:
        self._read_driver()
        last = self._last_write_wall
        if self._driven and last is not None and now - last >= STALE_S:
            log.info("VMT: no frames for %.1f s; trackers disabled", STALE_S)
            self._disable_all()

    def _pause(self) -> None:
        self._disable_all()

    def _disable_all(self) -> None:
        if not self._driven:
            return
        data = encode_bundle([vmt.disable_message(i) for i in sorted(self._driven)])
        self._driven.clear()
        self._sender.send_repeated(data, DISABLE_REPEATS)

    def state(self) -> str:
        s = f"-> {self.target} {self.rate_out_hz:.0f}/s, {self.driver_state}"
        if self.listen_note:
            s += f" ({self.listen_note})"
        return s + self.counts_note()

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self._guard(self._disable_all)
        self._sender.close()
        if self.receiver is not None:
            self.receiver.close()


def _one_line(value: object, limit: int = 60) -> str:
    """A value the driver sent, made safe for the one-line status: no line breaks, bounded."""
    return " ".join(str(value).split())[:limit]


# -- [sinks.vmt]: its keys and its factory --------------------------------------------------------

@dataclass(frozen=True)
class VMTConfig(OutputSection):
    enabled: bool = opt(False, doc=N_("SteamVR trackers through Virtual Motion Tracker"))
    port: int = opt(vmt.DRIVER_PORT, port_number)
    rate_hz: float = opt(0.0, non_negative, N_("0: every frame"))
    indices: list[int] = opt(list(vmt.DEFAULT_INDICES),  # noqa: RUF009
                             three_roles(0, 57, N_("{value}: three different VMT indices from "
                                                   "0 to 57")),
                             N_("hip, left foot, right foot"))
    enable: int = opt(vmt.ENABLE_TRACKER,
                      lambda v: None if 1 <= v <= 7 else f"{v}: choose a VMT mode 1..7",
                      N_("1 tracker, 7 VIVE-tracker compatible, 2/3/5/6 controllers"))
    frame: str = opt("unity", one_of("unity", "driver"), N_("/VMT/Room/Unity or /VMT/Room/Driver"))
    listen_port: int = opt(0, port_or_zero, N_("0: do not listen (VMT Manager needs 39571, "
                                                 "where the driver reports); a port: read the "
                                                 "driver's status there"))


def build(s: VMTConfig, ctx: SinkContext) -> list[Sink]:
    if not s.enabled:
        return []
    hip, left, right = s.indices                 # three, checked by three_roles
    sink = VMTSink(s.host, s.port, indices=(hip, left, right), enable=s.enable,
                   driver_frame=s.frame == "driver", listen_port=s.listen_port or None,
                   rate_hz=s.rate_hz or None,
                   foot_tracker_height_m=ctx.body.foot_tracker_height_m)
    ctx.notes.append(_("SteamVR trackers through VMT -> {target}, indices {indices}").format(
        target=sink.target, indices=s.indices))
    return [sink]


def shown_twice(sections: Mapping[str, Any]) -> str | None:
    """VRChat shows SteamVR trackers and its OSC trackers side by side: say so when both are
    on."""
    ours, vrchat = sections.get("vmt"), sections.get("vrchat")
    if (getattr(ours, "enabled", False) and getattr(vrchat, "enabled", False)
            and getattr(vrchat, "trackers", False)):
        return warning_line(_(
            "both SteamVR trackers (VMT) and VRChat OSC trackers are on; VRChat would show each "
            "tracker twice. Set vrchat.trackers = false (VRChat keeps the locomotion input) or "
            "turn VMT off."))
    return None


KIND = SinkKind(build, VMTConfig, doc="docs/platforms.md", warn=shown_twice)
