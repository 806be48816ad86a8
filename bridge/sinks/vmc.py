"""The VMC protocol, for VTuber and avatar tools (bridge/protocols/vmc.py).

Two targets:
- ``performer`` (default, port 39540): for a Performer such as VirtualMotionCapture, we act as
  an Assistant: the hip and feet as ``/VMC/Ext/Tra/Pos`` trackers (serials ``slipper-hip``,
  ``slipper-left-foot``, ``slipper-right-foot``), plus the headset as ``/VMC/Ext/Hmd/Pos`` and
  the controllers as ``/VMC/Ext/Con/Pos`` when they are tracked. In place (the user's real
  place), like SteamVR trackers.
- ``marionette`` (port 39539): for an avatar viewer, we act as a Performer: ``/VMC/Ext/Root/Pos``
  carries the travel (the avatar walks), ``/VMC/Ext/Bone/Pos`` the Hips (local to the root).
  The legs are not solved (no IK here), and a foot bone is local to its LowerLeg, so feet are
  not sent by default; ``feet_bones`` sends their rotations relative to the hips as if the legs
  were straight (with a zero local position, which receivers that apply bone positions put on
  the knee). For legs, use the performer target (docs/platforms.md).

One bundle per tick, rate-limited (default 60 Hz: some receivers choke above ~200 Hz).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from bridge.core.frames import RigFrame
from bridge.core.geometry import Pose
from bridge.core.i18n import N_, _
from bridge.core.keys import non_negative, one_of, opt, port_or_zero
from bridge.net.udp import UdpSender
from bridge.protocols import vmc
from bridge.protocols.osc import encode_bundle
from bridge.protocols.vmc import DEFAULT_RATE_HZ, TARGET_PERFORMER, TARGETS
from bridge.sinks.base import Sink, Tick
from bridge.sinks.common import FOOT_TRACKER_HEIGHT_M, HoldLastValid, to_room
from bridge.sinks.registry import OutputSection, SinkContext, SinkKind

SERIALS = {"hip": "slipper-hip", "left_foot": "slipper-left-foot",
           "right_foot": "slipper-right-foot"}
BONES = {"left_foot": "LeftFoot", "right_foot": "RightFoot"}
HMD_SERIAL = "HMD"
CONTROLLER_SERIALS = {"left_hand": "slipper-left-controller",
                      "right_hand": "slipper-right-controller"}


class VMCSink(Sink):
    name = "vmc"
    receiver_hint = N_("is the VMC app running and receiving?")

    def __init__(self, host: str = "127.0.0.1", port: int | None = None,
                 target: str = TARGET_PERFORMER, rate_hz: float | None = DEFAULT_RATE_HZ,
                 foot_tracker_height_m: float = FOOT_TRACKER_HEIGHT_M,
                 feet_bones: bool = False,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(rate_hz, clock)
        self.feet_bones = feet_bones
        if target not in TARGETS:
            raise ValueError(f"VMC target must be one of {', '.join(TARGETS)}")
        self.target_kind = target
        if port is None:
            port = vmc.PERFORMER_PORT if target == TARGET_PERFORMER else vmc.MARIONETTE_PORT
        self.foot_tracker_height_m = foot_tracker_height_m
        self._sender = UdpSender(host, port)
        self._hold = HoldLastValid()
        self._t0: float | None = None

    @property
    def target(self) -> str:
        return str(self._sender)

    def datagrams_sent(self) -> int | None:
        return self._sender.sent

    @property
    def held(self) -> int:
        return self._hold.held

    def _write(self, tick: Tick) -> None:
        rig = tick.rig
        if rig is None:
            return
        if self._t0 is None:
            self._t0 = rig.t_s
        msgs = (self._performer(tick) if self.target_kind == TARGET_PERFORMER
                else self._marionette(rig))
        msgs.append(vmc.time_message(rig.t_s - self._t0))
        self._sender.send(encode_bundle(msgs))

    def _performer(self, tick: Tick) -> list[bytes]:
        """Tracking-space poses, as a Performer's own SteamVR devices are: in place, put back
        into the room by the anchor."""
        msgs = []
        rig, anchor = tick.rig, tick.anchor
        assert rig is not None
        body = tick.room_trackers(self.foot_tracker_height_m)
        assert body is not None
        for role, serial in SERIALS.items():
            pose = self._hold.check(role, body[role])
            if pose is not None:
                msgs.append(vmc.device(vmc.ADDR_TRA, serial, pose))
        m = rig.measured
        if m is not None:
            tracked = {k: v for k, v in (("head", m.head), ("left_hand", m.left_hand),
                                         ("right_hand", m.right_hand)) if v is not None}
            room = to_room(anchor, tracked)
            head = self._hold.check("head", room.get("head"))
            if head is not None:
                msgs.append(vmc.device(vmc.ADDR_HMD, HMD_SERIAL, head))
            for role, serial in CONTROLLER_SERIALS.items():
                pose = self._hold.check(role, room.get(role))
                if pose is not None:
                    msgs.append(vmc.device(vmc.ADDR_CON, serial, pose))
        return msgs

    def _marionette(self, rig: RigFrame) -> list[bytes]:
        msgs = [vmc.ok(True)]
        root = self._hold.check("root", rig.travel)
        if root is not None:
            msgs.append(vmc.root(root))
        hips_world = self._hold.check("hips", rig.waist)
        if hips_world is None or root is None:
            return msgs
        hips = root.inverse().compose(hips_world)              # local to the root
        msgs.append(vmc.bone("Hips", hips))
        if not self.feet_bones:
            return msgs
        inv_hips = Pose((0.0, 0.0, 0.0), hips_world.rotation).inverse()
        for role, bone_name in BONES.items():
            foot = self._hold.check(role, getattr(rig, "lfoot" if role == "left_foot"
                                                  else "rfoot"))
            if foot is not None:
                # rotation relative to the hips, legs taken as straight (not solved)
                local = inv_hips.compose(Pose((0.0, 0.0, 0.0), foot.rotation))
                msgs.append(vmc.bone(bone_name, local))
        return msgs

    def state(self) -> str:
        rate = f"{self.rate_out_hz:.0f}/s"
        return f"-> {self.target} ({self.target_kind}) {rate}" + self.counts_note()

    def close(self) -> None:
        self._sender.close()


# -- [sinks.vmc]: its keys and its factory --------------------------------------------------------

@dataclass(frozen=True)
class VMCConfig(OutputSection):
    enabled: bool = opt(False, doc=N_("VMC protocol for VTuber and avatar tools"))
    port: int = opt(0, port_or_zero, N_("0: 39540 for a performer, 39539 for a marionette"))
    rate_hz: float = opt(DEFAULT_RATE_HZ, non_negative)
    target: str = opt(TARGET_PERFORMER, one_of(*TARGETS))
    feet_bones: bool = opt(False, doc=N_("marionette: also send the feet's rotations (legs not "
                                         "solved, see docs/platforms.md)"))


def build(s: VMCConfig, ctx: SinkContext) -> list[Sink]:
    if not s.enabled:
        return []
    sink = VMCSink(s.host, s.port or None, target=s.target, rate_hz=s.rate_hz or None,
                   foot_tracker_height_m=ctx.body.foot_tracker_height_m,
                   feet_bones=s.feet_bones)
    ctx.notes.append(_("VMC -> {target} ({kind})").format(target=sink.target, kind=s.target))
    return [sink]


KIND = SinkKind(build, VMCConfig, doc="docs/platforms.md")
