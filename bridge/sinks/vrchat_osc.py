"""VRChat over OSC: hip and feet trackers, head alignment and locomotion input (docs/vrchat.md).

Two modes:
- ``input`` (default): the trackers show the stepping pose around the user's real place (travel
  removed) and the travel becomes VRChat input: /input/Vertical, /input/Horizontal (travel
  velocity in the heading frame) and /input/LookHorizontal (yaw rate).
- ``travel``: the trackers carry the full travelled pose; no input messages.

One bundle per tick. Values are checked before they are encoded: a non-finite pose is never
sent; the tracker's last valid pose is sent instead and the event counted. The /input axes latch
in VRChat, so they are set to 0 when movement stops, when the source stalls, on pause and on
close.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from bridge.core.geometry import Pose, yaw_quat
from bridge.core.i18n import N_, _
from bridge.core.keys import non_negative, one_of, opt, port_or_default, three_roles
from bridge.estimator.params import DEFAULT_HEIGHT_M, HEAD_ROOT_RATIO, WAIST_HEIGHT_RATIO
from bridge.net.udp import UdpSender
from bridge.protocols.vrchat import (
    AXIS_HORIZONTAL,
    AXIS_LOOK_HORIZONTAL,
    AXIS_VERTICAL,
    DEFAULT_HOST,
    DEFAULT_SEND_PORT,
    HEAD_YAW_POLICIES,
    HEAD_YAW_SNAP,
    HEAD_YAW_STREAM,
    MODE_INPUT,
    MODE_TRAVEL,
    MODES,
    TRACKER_HIP,
    TRACKER_LEFT_FOOT,
    TRACKER_RIGHT_FOOT,
    TrackerEncoder,
)
from bridge.sinks.base import Sink, Tick
from bridge.sinks.common import (
    FOOT_TRACKER_HEIGHT_M,
    HEAD_ROOT_OFFSET_M,
    HoldLastValid,
)
from bridge.sinks.locomotion import ZERO, Axes, Locomotion, LocomotionParams
from bridge.sinks.registry import OSCQUERY, FoundTarget, OutputSection, SinkContext, SinkKind

log = logging.getLogger(__name__)

ALIGN_REPEATS = 3           # an alignment goes out on this many ticks (UDP may lose one) ...
ALIGN_SPACING_S = 0.1       # ... this far apart at least: ticks that come in a burst (a start,
                            # a catch-up) left within 2 ms, as lost as one (issue 31)
STALE_S = 0.3               # no frame for this long: the axes go to 0
ZERO_REPEATS = 3            # UDP may lose one: the final zeros are sent this many times
AXIS_REFRESH_S = 0.5        # unchanged, moving axes are re-sent this often (UDP may lose one)
AXIS_CHANGE = 0.01          # a smaller change is not worth a datagram


@dataclass(frozen=True, slots=True)
class TrackerIds:
    hip: int = TRACKER_HIP
    left_foot: int = TRACKER_LEFT_FOOT
    right_foot: int = TRACKER_RIGHT_FOOT

    def __post_init__(self) -> None:
        ids = (self.hip, self.left_foot, self.right_foot)
        if any(not 1 <= i <= 8 for i in ids) or len(set(ids)) != 3:
            raise ValueError("tracker ids must be three different numbers from 1 to 8")


class VRChatSink(Sink):
    name = "vrchat"
    receiver_hint = N_("is VRChat running with OSC on?")

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_SEND_PORT,
                 mode: str = MODE_INPUT, rate_hz: float | None = None,
                 height_m: float = DEFAULT_HEIGHT_M, head_yaw: str = HEAD_YAW_SNAP,
                 trackers: TrackerIds | None = None,
                 locomotion: LocomotionParams | None = None,
                 foot_tracker_height_m: float = FOOT_TRACKER_HEIGHT_M,
                 head_offset_m: tuple[float, float, float] = HEAD_ROOT_OFFSET_M,
                 send_trackers: bool = True,
                 target_note: str = "",  # where the target came from: N_-marked, or said
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(rate_hz, clock)
        if mode not in MODES:
            raise ValueError(f"VRChat mode must be one of {', '.join(MODES)}")
        if head_yaw not in HEAD_YAW_POLICIES:
            raise ValueError(f"head_yaw must be one of {', '.join(HEAD_YAW_POLICIES)}")
        self.mode = mode
        self.send_trackers = send_trackers
        self.head_yaw = head_yaw
        self.ids = trackers or TrackerIds()
        self.head_height_m = height_m * HEAD_ROOT_RATIO
        # head-bone root to hip joint, for placing the hip under a real head
        self.torso_m = height_m * (HEAD_ROOT_RATIO - WAIST_HEIGHT_RATIO)
        self.waist_height_m = height_m * WAIST_HEIGHT_RATIO
        self.head_offset = Pose(tuple(float(v) for v in head_offset_m))  # type: ignore[arg-type]
        self.foot_tracker_height_m = foot_tracker_height_m
        self.locomotion = Locomotion(locomotion)
        self.target_note = target_note
        self._sender = UdpSender(host, port)
        self._enc = TrackerEncoder()
        self._hold = HoldLastValid()   # non-finite poses are replaced by the last valid one
        self._bad_travel = 0
        self.axes: Axes = ZERO
        self._axes_sent_nonzero = False
        self._axes_last_sent: Axes | None = None
        self._axes_last_sent_at = 0.0
        self._last_write_wall: float | None = None
        self._align_left = ALIGN_REPEATS   # ticks that still carry the alignment
        self._align_next = 0.0             # the wall time the next one may go out
        self._head_was_real = False
        self._closed = False

    # -- target ---------------------------------------------------------------------------------
    @property
    def target(self) -> str:
        return str(self._sender)

    def datagrams_sent(self) -> int | None:
        return self._sender.sent

    def retarget(self, host: str, port: int, note: str = "") -> None:
        """Send to another address from now on (OSCQuery found VRChat elsewhere). The old one
        gets zero axes first: VRChat keeps the last /input value it got, and a VRChat left with
        a walking one walks on (VRChat's OSC docs: an input held is held until reset)."""
        if (host, port) == (self._sender.host, self._sender.port):
            # the same VRChat, back (restarted): it needs the alignment again
            self.target_note = note
            self._align_left = ALIGN_REPEATS
            return
        if self.mode == MODE_INPUT and self._axes_sent_nonzero:
            with contextlib.suppress(OSError):
                self._send_axes(ZERO, ZERO_REPEATS)
        self._sender.retarget(host, port)
        self.target_note = note
        self._align_left = ALIGN_REPEATS   # a new receiver needs the alignment again
        # the note is the user's language; the log stays English
        log.info("VRChat OSC: sending to %s:%d", host, port)

    def realign(self) -> None:
        """Send the head alignment again on the next tick (recentre)."""
        self._align_left = ALIGN_REPEATS

    # -- poses ----------------------------------------------------------------------------------
    def tracker_poses(self, tick: Tick) -> dict[str, Pose]:
        """The poses to send, by role, in the frame of the mode (no validation here).

        The head is where the user's head really is in both modes: VRChat aligns the trackers'
        space by pulling the sent head onto the real headset, so a travelled head would cancel
        the travel of every tracker.
        """
        rig, body = tick.rig, tick.trackers(self.foot_tracker_height_m)
        assert rig is not None and body is not None
        waist, lf, rf = body["hip"], body["left_foot"], body["right_foot"]
        measured = rig.measured.head if rig.measured is not None else None
        if measured is not None:
            head = measured.compose(self.head_offset)
            # The hip under the real head, at the height the user's size gives below it (so
            # the avatar neither crouches nor floats), keeping the estimate's sway and twist.
            hx, hy, hz = head.position
            wx, _wy, wz = waist.position
            hip_y = min(self.waist_height_m + 0.05, max(0.3 * self.waist_height_m,
                                                        hy - self.torso_m))
            waist = Pose((hx + wx, hip_y, hz + wz), waist.rotation)
        else:
            # No headset pose: the head-bone root above the waist, facing the user's forward.
            head = Pose((waist.position[0], self.head_height_m, waist.position[2]), yaw_quat(0.0))
        if self.mode == MODE_TRAVEL:
            # only this mode asks for it
            travelled = tick.trackers(self.foot_tracker_height_m, travelled=True)
            assert travelled is not None
            waist, lf, rf = travelled["hip"], travelled["left_foot"], travelled["right_foot"]
        return {"hip": waist, "left_foot": lf, "right_foot": rf, "head": head}

    @property
    def held(self) -> int:
        return self._hold.held + self._bad_travel

    def _checked(self, role: str, pose: Pose) -> Pose | None:
        return self._hold.check(role, pose)

    # -- Sink hooks -----------------------------------------------------------------------------
    def _write(self, tick: Tick) -> None:
        rig = tick.rig
        now = tick.wall_s
        self._last_write_wall = now
        if rig is None:   # the estimator is still taking its baseline
            if self._axes_sent_nonzero:
                self._send_axes(ZERO, now=now)
            return
        enc = self._enc
        msgs: list[bytes] = []
        poses = self.tracker_poses(tick) if self.send_trackers else {}
        for role, tracker in (("hip", self.ids.hip), ("left_foot", self.ids.left_foot),
                              ("right_foot", self.ids.right_foot)):
            p = self._checked(role, poses[role]) if poses else None
            if p is not None:
                msgs += enc.pose_messages(tracker, p)
        head = self._checked("head", poses["head"]) if poses else None
        if head is not None:
            real_head = rig.measured is not None and rig.measured.head is not None
            align = self._alignment_due(real_head, now)
            # VRChat aligns the trackers' space on the head position every frame it gets one
            # (its trackers doc: "fully aligned per frame (no lerp)"), so only a measured head
            # goes out every tick; an estimated one only with an alignment, so that the real
            # headset's crouch or lean does not carry every tracker with it
            if real_head or align:
                msgs += enc.pose_messages("head", head, with_rotation=False)
            if self.head_yaw == HEAD_YAW_STREAM or (self.head_yaw == HEAD_YAW_SNAP and align):
                msgs.append(enc.head_yaw_message(head.yaw_deg))
        send_axes = False
        if self.mode == MODE_INPUT:
            travel = rig.travel.position
            if math.isfinite(travel[0]) and math.isfinite(travel[2]) and math.isfinite(
                    rig.heading_deg):
                self.axes = self.locomotion.update(rig.t_s, travel[0], travel[2],
                                                   rig.heading_deg)
            else:
                self._bad_travel += 1
                self.axes = ZERO
            send_axes = self._axes_due(self.axes, now)
            if send_axes:
                msgs += self._axis_messages(self.axes)
        if msgs:
            self._sender.send(enc.bundle(msgs))
            if send_axes:
                self._axes_sent(self.axes, now)

    def _alignment_due(self, real_head: bool, now: float) -> bool:
        """An alignment goes out at start, after a retarget, a resume or a recentre, and when a
        headset appears or goes stale, on ALIGN_REPEATS ticks ALIGN_SPACING_S apart at least
        (so that one burst of loss does not take them all); never periodically, as
        SlimeVR sends its yaw only on a reset: VRChat eases its yaw towards what it gets, and a
        re-send while the head turns would lock in the pose's latency."""
        if real_head != self._head_was_real:
            self._head_was_real = real_head
            self._align_left = ALIGN_REPEATS
        if self._align_left > 0 and now >= self._align_next:
            self._align_left -= 1
            self._align_next = now + ALIGN_SPACING_S
            return True
        return False

    def set_locomotion(self, params: LocomotionParams) -> None:
        """New speeds and dead zones (the dashboard), from the next tick on."""
        self.locomotion = Locomotion(params)

    def _axes_due(self, axes: Axes, now: float) -> bool:
        """Send the axes when they change, and every 0.5 s while moving; never stream zeros,
        which would fight the user's own thumbstick."""
        last = self._axes_last_sent
        if last is None:
            return True
        changed = max(abs(axes.vertical - last.vertical), abs(axes.horizontal - last.horizontal),
                      abs(axes.look_horizontal - last.look_horizontal)) > AXIS_CHANGE
        if changed or (axes.moving != last.moving):
            return True
        return axes.moving and now - self._axes_last_sent_at >= AXIS_REFRESH_S

    def _axes_sent(self, axes: Axes, now: float) -> None:
        self._axes_last_sent = axes
        self._axes_last_sent_at = now
        self._axes_sent_nonzero = axes.moving

    def _axis_messages(self, axes: Axes) -> list[bytes]:
        enc = self._enc
        return [enc.axis_message(AXIS_VERTICAL, axes.vertical),
                enc.axis_message(AXIS_HORIZONTAL, axes.horizontal),
                enc.axis_message(AXIS_LOOK_HORIZONTAL, axes.look_horizontal)]

    def _send_axes(self, axes: Axes, repeats: int = 1, now: float | None = None) -> None:
        """Send the axes ``repeats`` times; an error on one send (say a port-unreachable left
        over from an earlier datagram) does not stop the others. Raises the last error if no
        send went out. ``now``: the tick's time (None outside a tick: a pause, a retarget)."""
        data = self._enc.bundle(self._axis_messages(axes))
        self.axes = axes
        self._axes_sent(axes, self._clock() if now is None else now)
        self._sender.send_repeated(data, repeats)

    def _idle(self, now: float) -> None:
        if self.mode != MODE_INPUT or not self._axes_sent_nonzero:
            return
        last = self._last_write_wall
        if last is None or now - last >= STALE_S:
            log.info("VRChat OSC: no frames for %.1f s; locomotion set to 0", STALE_S)
            self.locomotion.reset()
            self._send_axes(ZERO, ZERO_REPEATS, now)

    def _pause(self) -> None:
        if self.mode == MODE_INPUT:
            self.locomotion.reset()
            self._send_axes(ZERO, ZERO_REPEATS)

    def _resume(self) -> None:
        self._align_left = ALIGN_REPEATS

    def state(self) -> str:
        # a note marked N_ (config, default) in the language of whoever reads the state
        note = f" ({_(self.target_note)})" if self.target_note else ""
        s = f"-> {self.target}{note} {self.rate_out_hz:.0f}/s"
        if self.mode == MODE_INPUT:
            a = self.axes
            s += f" V{a.vertical:+.2f} H{a.horizontal:+.2f} T{a.look_horizontal:+.2f}"
        else:
            s += " " + _("travel mode")
        return s + self.counts_note()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.mode == MODE_INPUT:
            # The axes latch in VRChat: leave them at 0, whatever happened before.
            self._guard(self._send_axes, ZERO, ZERO_REPEATS)
        self._sender.close()


# -- [sinks.vrchat]: its keys and its factory -----------------------------------------------------

@dataclass(frozen=True)
class VRChatConfig(OutputSection):
    enabled: bool = opt(True)
    host: str = opt("", doc=N_("empty: find VRChat with OSCQuery, else 127.0.0.1"))
    port: int = opt(0, port_or_default, N_(
        "0: 9000, or the port OSCQuery finds VRChat on; another port is kept even then (VRChat "
        "advertises 9000 after --osc moved it)"))
    rate_hz: float = opt(0.0, non_negative, N_("0: every frame"))
    trackers: bool = opt(True, doc=N_("send OSC trackers (false: locomotion input only, e.g. "
                                      "with SteamVR trackers through VMT)"))
    mode: str = opt(MODE_INPUT, one_of(*MODES))
    head_yaw: str = opt(HEAD_YAW_SNAP, one_of(*HEAD_YAW_POLICIES))
    tracker_ids: list[int] = opt([TRACKER_HIP, TRACKER_LEFT_FOOT,  # noqa: RUF009
                                  TRACKER_RIGHT_FOOT],
                                 three_roles(1, 8, N_("{value}: three different tracker "
                                                      "numbers from 1 to 8")),
                                 N_("hip, left foot, right foot"))


NAME = "vrchat"


def configured_target(s: VRChatConfig) -> FoundTarget:
    """Where [sinks.vrchat] sends when no target was given or found: its host, else this PC;
    its port, else VRChat's default."""
    port = s.port or DEFAULT_SEND_PORT
    if s.host:
        return FoundTarget(s.host, port, N_("config"))
    return FoundTarget(DEFAULT_HOST, port, N_("default"))


def build(s: VRChatConfig, ctx: SinkContext) -> list[Sink]:
    if not s.enabled:
        return []
    to = ctx.targets.get(NAME) or configured_target(s)
    ox, oy, oz = ctx.body.head_offset_m          # three, checked by vector3
    sink = VRChatSink(
        to.host, to.port, mode=s.mode, rate_hz=s.rate_hz or None, height_m=ctx.body.height_m,
        head_yaw=s.head_yaw, trackers=TrackerIds(*s.tracker_ids), locomotion=ctx.locomotion,
        foot_tracker_height_m=ctx.body.foot_tracker_height_m,
        head_offset_m=(ox, oy, oz), send_trackers=s.trackers, target_note=to.note)
    ctx.notes.append((_("VRChat OSC -> {target} ({note}), {mode} mode") if s.trackers else
                      _("VRChat OSC -> {target} ({note}), {mode} mode, locomotion only"))
                     .format(target=f"{to.host}:{to.port}", note=_(to.note), mode=s.mode))
    return [sink]


KIND = SinkKind(build, VRChatConfig, doc="docs/vrchat.md", finds=OSCQUERY)
