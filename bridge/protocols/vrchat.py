"""VRChat's OSC API as far as slipper-bridge speaks or checks it (docs/vrchat.md).

Trackers: ``/tracking/trackers/{1..8}/position|rotation`` and ``/tracking/trackers/head/...``,
each exactly three floats: position in metres in Unity's frame, rotation as Unity Euler degrees
(applied Z, X, Y). Locomotion: ``/input/*`` axes are floats in [-1, 1] and latch until changed.
Pose output (VRChat -> us): ``/tracking/vrsystem/{head,leftwrist,rightwrist}/pose``, six floats.
"""

from __future__ import annotations

from collections.abc import Sequence

from bridge.core.geometry import Pose, quat_to_unity_euler
from bridge.protocols.osc import encode_bundle, encode_floats, osc_string

DEFAULT_HOST = "127.0.0.1"
DEFAULT_SEND_PORT = 9000      # VRChat listens here
DEFAULT_RECEIVE_PORT = 9001   # VRChat sends here (when OSCQuery is off)

# The tracker ids SlimeVR uses; other apps (and users' calibrations) rely on them.
TRACKER_HIP = 1
TRACKER_LEFT_FOOT = 2
TRACKER_RIGHT_FOOT = 3
MAX_TRACKERS = 8

# How the bridge walks the avatar: the /input axes, or trackers that travel.
MODE_INPUT = "input"
MODE_TRAVEL = "travel"
MODES = (MODE_INPUT, MODE_TRAVEL)

# How the head's yaw aligns VRChat's tracking space (docs/vrchat.md).
HEAD_YAW_SNAP = "snap"      # single messages, far apart: each one snaps the alignment
HEAD_YAW_STREAM = "stream"  # every tick: VRChat eases towards it
HEAD_YAW_OFF = "off"
HEAD_YAW_POLICIES = (HEAD_YAW_SNAP, HEAD_YAW_STREAM, HEAD_YAW_OFF)

AXIS_VERTICAL = "/input/Vertical"             # +1 forward
AXIS_HORIZONTAL = "/input/Horizontal"         # +1 right
AXIS_LOOK_HORIZONTAL = "/input/LookHorizontal"  # +1 turn right

# Every /input axis VRChat documents (floats in [-1, 1]) and button (int 0/1).
INPUT_AXES = frozenset({
    "Vertical", "Horizontal", "LookHorizontal", "UseAxisRight", "GrabAxisRight", "MoveHoldFB",
    "SpinHoldCwCcw", "SpinHoldUD", "SpinHoldLR",
})
INPUT_BUTTONS = frozenset({
    "MoveForward", "MoveBackward", "MoveLeft", "MoveRight", "LookLeft", "LookRight", "Jump",
    "Run", "ComfortLeft", "ComfortRight", "DropRight", "UseRight", "GrabRight", "DropLeft",
    "UseLeft", "GrabLeft", "PanicButton", "QuickMenuToggleLeft", "QuickMenuToggleRight", "Voice",
})
VRSYSTEM_POSES = ("head", "leftwrist", "rightwrist")


def tracker_address(tracker: int | str, part: str) -> str:
    return f"/tracking/trackers/{tracker}/{part}"


def known_tracker_addresses() -> frozenset[str]:
    ids: list[int | str] = [*range(1, MAX_TRACKERS + 1), "head"]
    return frozenset(tracker_address(i, p) for i in ids for p in ("position", "rotation"))


def vrsystem_address(part: str) -> str:
    return f"/tracking/vrsystem/{part}/pose"


class TrackerEncoder:
    """Encodes one tick's trackers, head alignment and axes as one OSC bundle.

    Address strings are encoded once. Values must already be finite Python floats (the sink
    checks and holds); this class only lays out bytes.
    """

    def __init__(self) -> None:
        self._addr: dict[str, bytes] = {}
        # (tracker, part) -> its encoded address: the string is not even formatted per message
        self._tracker: dict[tuple[int | str, str], bytes] = {}

    def _a(self, address: str) -> bytes:
        b = self._addr.get(address)
        if b is None:
            b = self._addr[address] = osc_string(address)
        return b

    def _t(self, tracker: int | str, part: str) -> bytes:
        b = self._tracker.get((tracker, part))
        if b is None:
            b = self._tracker[(tracker, part)] = self._a(tracker_address(tracker, part))
        return b

    def pose_messages(self, tracker: int | str, pose: Pose,
                      with_rotation: bool = True) -> list[bytes]:
        out = [encode_floats(self._t(tracker, "position"), pose.position)]
        if with_rotation:
            out.append(encode_floats(self._t(tracker, "rotation"),
                                     quat_to_unity_euler(pose.rotation)))
        return out

    def head_yaw_message(self, yaw_deg: float) -> bytes:
        """Head alignment rotation, yaw only (VRChat only uses the head's yaw)."""
        return encode_floats(self._a(tracker_address("head", "rotation")), (0.0, yaw_deg, 0.0))

    def axis_message(self, address: str, value: float) -> bytes:
        return encode_floats(self._a(address), (value,))

    @staticmethod
    def bundle(messages: Sequence[bytes]) -> bytes:
        return encode_bundle(messages)
