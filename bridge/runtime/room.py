"""Where the slippers stand in the room: the anchor a recentre sets on the headset, and the
headset's and controllers' poses brought into the slippers' frame with it.

A recentre puts the slippers' origin under the head-bone root (not the eyes: ``[body]
head_offset_m``), facing where the headset looks. It comes after a countdown (the menu's
Recentre: the user looks straight ahead), or by itself when the headset's pose first appears or
comes back after ``AUTO_RECENTER_AFTER_S`` without one.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence

from bridge.core.frames import TrackedPoses
from bridge.core.geometry import Pose, checked_pose
from bridge.sources.poses import NO_POSES, PoseSource, merge

log = logging.getLogger("bridge.runtime.service")

AUTO_RECENTER_AFTER_S = 2.0


class RoomAnchor:
    """The slippers' origin and heading in the room (``pose``), and when to set them again."""

    def __init__(self, head_offset_m: tuple[float, float, float], auto: bool = True) -> None:
        self.pose = Pose()
        self._inv = Pose()
        self.recenter_at: float | None = None   # a recentre is due then (monotonic s)
        self.last_recenter = ""                  # what the last one did, for the user
        self.auto = auto
        x, y, z = (float(v) for v in head_offset_m)
        self._head_offset = Pose((x, y, z))
        self._head_last_seen: float | None = None

    def watch(self, poses: TrackedPoses, now: float) -> None:
        """A tick's room poses: a headset that appears (or comes back) asks for a recentre."""
        if poses.head is None:
            return
        if self.auto and (self._head_last_seen is None
                          or now - self._head_last_seen > AUTO_RECENTER_AFTER_S):
            self.recenter_at = now
        self._head_last_seen = now

    def due(self, now: float) -> bool:
        return self.recenter_at is not None and now >= self.recenter_at

    def recenter(self, head: Pose | None) -> str:
        """Set the anchor under ``head``; what was done, for the user and the log."""
        self.recenter_at = None
        if head is None:
            self.last_recenter = "no headset pose: only the VRChat alignment was reset"
        else:
            # under the head-bone root (the neck), not the eyes
            x, _y, z = head.compose(self._head_offset).position
            self.pose = Pose.from_yaw(x, 0.0, z, head.yaw_deg)
            self._inv = self.pose.inverse()
            self.last_recenter = (f"recentred on the headset: {head.yaw_deg:+.0f} deg at "
                                  f"x {x:+.2f} z {z:+.2f} m")
        log.info("%s", self.last_recenter)
        return self.last_recenter

    def to_slippers(self, p: TrackedPoses, bad: Callable[[], None]) -> TrackedPoses:
        """``p`` in the slippers' frame; a pose that is no pose (NaN, inf, a zero-length
        rotation) is dropped and ``bad`` called for it."""
        inv = self._inv

        def conv(x: Pose | None) -> Pose | None:
            if x is None:
                return None
            checked = checked_pose(x)
            if checked is None:
                bad()
                return None
            return inv.compose(checked)

        return TrackedPoses(conv(p.head), conv(p.left_hand), conv(p.right_hand))


def poll_poses(sources: Sequence[PoseSource], frame_poses: TrackedPoses | None,
               now: float) -> TrackedPoses:
    """Room-frame poses for this tick: the frame's own (a replay), then each source's."""
    poses = frame_poses
    for src in sources:
        try:
            got = src.poll(now)
        except Exception as e:     # a pose source must never take the tick down
            log.error("%s: %s", src.name, e)
            continue
        poses = merge(poses, got)
    return poses or NO_POSES
