"""Head and wrists from VRChat's own OSC output (the path for Quest standalone, no SteamVR).

VRChat sends ``/tracking/vrsystem/head/pose``, ``/leftwrist/pose`` and ``/rightwrist/pose``,
six floats each: position x y z (metres) and Unity Euler angles x y z (degrees), in its tracking
space, but only to apps it found through OSCQuery, and only once the user turned on its
"Allow Sending Head and Wrist VR Tracking OSC Data" setting (and accepted its notice). Without
OSCQuery the receive port (9001, VRChat's classic output port) gets VRChat's avatar parameters
but never a pose. A pose older than ``stale_s`` is dropped: the rig then falls back
(docs/vrchat.md).
"""

from __future__ import annotations

import math

from bridge.core.frames import TrackedPoses
from bridge.core.geometry import Pose, checked_pose, unity_euler_to_quat
from bridge.core.i18n import _
from bridge.net.osc_receiver import OscReceiver
from bridge.protocols.vrchat import vrsystem_address
from bridge.sources.poses import PoseSource

STALE_S = 0.5
POSE_SETTING = "Allow Sending Head and Wrist VR Tracking OSC Data"
_PARTS = {vrsystem_address("head"): "head", vrsystem_address("leftwrist"): "left_hand",
          vrsystem_address("rightwrist"): "right_hand"}


class VRChatPoses(PoseSource):
    name = "vrchat poses"

    def __init__(self, receiver: OscReceiver, stale_s: float = STALE_S,
                 advertised: bool = True) -> None:
        """``advertised``: the receive port is announced with OSCQuery (VRChat sends its poses
        to nothing else)."""
        self.receiver = receiver
        self.stale_s = stale_s
        self.advertised = advertised
        self._latest: dict[str, tuple[float, Pose]] = {}
        self.received = 0
        self.rejected = 0     # pose messages with the wrong arguments or non-finite values
        self.ignored = 0      # other addresses (VRChat sends avatar parameters too)
        # when the run ended (close): a status asked for after it is how the poses stood then,
        # not how stale they have gone since (the final status line, issue 31)
        self._closed_at: float | None = None

    def poll(self, now_s: float) -> TrackedPoses:
        for t, address, args in self.receiver.drain():
            part = _PARTS.get(address)
            if part is None:
                self.ignored += 1
                continue
            if len(args) != 6 or not all(isinstance(a, float) and math.isfinite(a)
                                         for a in args):
                self.rejected += 1
                continue
            x, y, z, ex, ey, ez = args
            pose = checked_pose(Pose((x, y, z), unity_euler_to_quat(ex, ey, ez)))
            if pose is None:          # a head kilometres away
                self.rejected += 1
                continue
            self._latest[part] = (t, pose)
            self.received += 1
        fresh = {}
        for part, (t, pose) in self._latest.items():
            if now_s - t <= self.stale_s:
                fresh[part] = pose
        return TrackedPoses(fresh.get("head"), fresh.get("left_hand"), fresh.get("right_hand"))

    def close(self) -> None:
        """The receiver is the session's to close; this only stops the clock of ``status``."""
        if self._closed_at is None:
            self._closed_at = self.receiver._clock()

    def stale(self, now_s: float) -> bool:
        return not any(now_s - t <= self.stale_s for t, _pose in self._latest.values())

    def status(self) -> str:
        port = self.receiver.port
        if not self._latest:
            if not self.advertised:
                return _("no VRChat poses on port {port}: VRChat sends them only to apps it "
                         "finds with OSCQuery (turn oscquery.enabled on)").format(port=port)
            if self.ignored:
                return _("waiting for VRChat's poses on port {port}; VRChat's OSC arrives, its "
                         "poses do not: in VRChat turn on OSC > \"{setting}\" and accept its "
                         "notice").format(port=port, setting=POSE_SETTING)
            return _("waiting for VRChat's poses on port {port}: in VRChat turn on OSC > "
                     "\"{setting}\" and accept its notice").format(port=port,
                                                                    setting=POSE_SETTING)
        now = self._closed_at if self._closed_at is not None else self.receiver._clock()
        if self.stale(now):
            return _("VRChat's poses stale (nothing for {seconds:g} s) on port {port}").format(
                seconds=self.stale_s, port=port)
        problems = self.receiver.problems()
        if self.rejected:
            text = _("VRChat poses on port {port}: {received} received, {rejected} invalid "
                     "dropped").format(port=port, received=self.received,
                                       rejected=self.rejected)
        else:
            text = _("VRChat poses on port {port}: {received} received").format(
                port=port, received=self.received)
        return text + (f"; {problems}" if problems else "")
