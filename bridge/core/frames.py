"""What flows through the bridge: a frame of the 8 loads, the tracked headset and controllers,
and one estimate (docs/frames.md).

``LoadFrame.status`` bits: 0-7 the device's no-reading faults, 8-15 its flags, 16-23 the
source's saturation mask (``SATURATED_SHIFT``; runtime/cell_health.py reads them).
"""

from __future__ import annotations

from dataclasses import dataclass

from bridge.core.geometry import Pose, Vec3

SATURATED_SHIFT = 16

PHASE_DOUBLE = "double"     # both feet down
PHASE_RIGHT = "right"       # only the right foot down (left foot swinging)
PHASE_LEFT = "left"         # only the left foot down (right foot swinging)
PHASE_AIR = "air"           # neither foot down (jump, or slippers off)


@dataclass(frozen=True, slots=True)
class TrackedPoses:
    """Headset and controller poses in the room frame (internal axes). Any may be missing."""

    head: Pose | None = None
    left_hand: Pose | None = None
    right_hand: Pose | None = None


@dataclass(frozen=True, slots=True)
class RigFrame:
    """One estimate, in the world frame (travel included). See docs/frames.md.

    ``travel`` is the transform that carries the user's standing place to where the avatar has
    walked: position = midpoint of the feet on the ground, rotation = accumulated heading (the
    mean of the feet's yaw bases, without the momentary twist the waist shows).
    """

    t_s: float
    contact_r: bool
    contact_l: bool
    phase: str
    waist: Pose
    rfoot: Pose
    lfoot: Pose
    waist_yaw_deg: float
    rfoot_yaw_deg: float
    lfoot_yaw_deg: float
    heading_deg: float
    final_rot_deg: float
    cog_all: Vec3
    cog_r: Vec3
    cog_l: Vec3
    travel: Pose
    head: Pose | None = None         # head rig (paper 3.2), travel included
    left_hand: Pose | None = None    # hand rigs (paper 3.3), travel included
    right_hand: Pose | None = None
    measured: TrackedPoses | None = None   # the poses as measured (slipper frame)
    # the body the trackers show (estimator/in_place.py): its frame (the travel smoothed, in
    # the world frame) and the hip and feet in it, what a tracker at the user's real place shows
    body: Pose | None = None
    waist_in_place: Pose | None = None
    rfoot_in_place: Pose | None = None
    lfoot_in_place: Pose | None = None
    # False: nobody stands on the slippers (runtime/load_checks.py); this is the last estimate
    # held, which no output sends
    occupied: bool = True

    def in_place(self, pose: Pose) -> Pose:
        """``pose`` (world frame, travel included) with the travel taken out: where it is
        relative to the user's real place (the VRChat trackers' frame)."""
        return self.travel.inverse().compose(pose)


@dataclass(frozen=True, slots=True)
class LoadFrame:
    """One sample of the 8 cells. ``t_s`` is source time in seconds (starts near 0)."""

    t_s: float
    values: tuple[float, ...]
    seq: int = 0
    status: int = 0       # bits 0-7 no-reading faults, 8-15 device flags, 16-23 saturated
    poses: TrackedPoses | None = None   # headset/controllers recorded with it (replays)
