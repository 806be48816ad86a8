"""Shared by the tracker sinks (VRChat, SteamVR through VMT, VMC): the user's body as the
outputs know it ([body]), the in-place body poses and the check-and-hold of values before they
are encoded."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from bridge.core.frames import RigFrame
from bridge.core.geometry import Pose, within
from bridge.core.i18n import N_
from bridge.core.keys import height, non_negative, opt, vector3
from bridge.estimator.params import DEFAULT_HEIGHT_M

FOOT_TRACKER_HEIGHT_M = 0.08  # a foot tracker sits on the ankle, above the sole
# From a headset's pose (between the eyes) to the head-bone root, in the headset's own frame:
# about 10 cm down and 8 cm back ([body] head_offset_m).
HEAD_ROOT_OFFSET_M = (0.0, -0.10, -0.08)
MAX_ABS_VALUE = 1e5           # anything larger is not a pose (and would overflow a float32)
MIN_QUAT_NORM2 = 1e-24        # quat_normalize's bound, squared: shorter has no direction


@dataclass(frozen=True)
class BodyConfig:
    """[body]: what the outputs share about the user's body."""

    height_m: float = opt(DEFAULT_HEIGHT_M, height, N_("your standing height"))
    foot_tracker_height_m: float = opt(FOOT_TRACKER_HEIGHT_M, non_negative,
                                       N_("a foot tracker's height above the sole"))
    head_offset_m: list[float] = opt(list(HEAD_ROOT_OFFSET_M), vector3,  # noqa: RUF009
                              N_("headset -> head-bone root"))


def lift(p: Pose, dy: float) -> Pose:
    return Pose((p.position[0], p.position[1] + dy, p.position[2]), p.rotation)


class BodyPoses(NamedTuple):
    """The hip and the feet (on the ground) of one estimate, in one frame. (A NamedTuple: it
    is made for every estimated tick, and a frozen dataclass's __init__ measured slower.)"""

    hip: Pose
    left_foot: Pose
    right_foot: Pose


def grounded_body(rig: RigFrame, in_place: bool = True) -> BodyPoses:
    """Hip and feet: in the shown body's frame (the user's real place, for SteamVR, VMC and
    VRChat's input mode) or carried by it (the travelled avatar). A tick computes each once
    (``Tick.body``, ``Tick.travelled_body``), whichever sinks ask.

    They are the estimate's body as a tracker shows it (``RigFrame.body``, ``waist_in_place``,
    ``rfoot_in_place``, ``lfoot_in_place``; estimator/in_place.py): feet side by side in the
    body's frame through turns and side steps, a swinging foot displaced by a step, never a
    stride, a foot on the floor planted, and no foot faster than 5 m/s nor the hip faster than
    2 m/s, in either frame."""
    if (rig.body is not None and rig.waist_in_place is not None
            and rig.rfoot_in_place is not None and rig.lfoot_in_place is not None):
        body, waist = rig.body, rig.waist_in_place
        lf, rf = rig.lfoot_in_place, rig.rfoot_in_place
    else:   # an estimate from elsewhere, without them: its travel taken out
        body = rig.travel
        inv = body.inverse()
        waist, lf, rf = inv.compose(rig.waist), inv.compose(rig.lfoot), inv.compose(rig.rfoot)
    if in_place:
        return BodyPoses(waist, lf, rf)
    return BodyPoses(body.compose(waist), body.compose(lf), body.compose(rf))


def to_room(anchor: Pose | None, poses: dict[str, Pose]) -> dict[str, Pose]:
    """Slipper-frame poses into the room (SteamVR's standing space), for sinks whose receiver
    has no head alignment of its own: the anchor a recentre set, applied to each."""
    if anchor is None:
        return poses
    return {k: anchor.compose(v) for k, v in poses.items()}


def sendable(pose: Pose) -> bool:
    """Finite, of a sane size, and with a rotation that has a direction."""
    return within(pose, MAX_ABS_VALUE, MIN_QUAT_NORM2)


class HoldLastValid:
    """Replaces a pose that must not be sent by the last valid one of the same role."""

    def __init__(self) -> None:
        self._last: dict[str, Pose] = {}
        self.held = 0

    def check(self, role: str, pose: Pose | None) -> Pose | None:
        if pose is None:
            return None
        if within(pose, MAX_ABS_VALUE, MIN_QUAT_NORM2):     # sendable(pose)
            self._last[role] = pose
            return pose
        self.held += 1
        return self._last.get(role)

    def roles(self) -> list[str]:
        return list(self._last)
