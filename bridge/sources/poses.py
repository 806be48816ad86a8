"""The PoseSource role: headset and controller poses, polled once per tick.

``poll(now_s)`` returns the latest *valid* poses (a part that is missing, invalid or stale is
None) in the room frame, internal axes. Sources never raise through the tick: a source that
lost its runtime says so in ``status()`` and keeps trying to come back.
"""

from __future__ import annotations

from bridge.core.frames import TrackedPoses

NO_POSES = TrackedPoses()


class PoseSource:
    name = "poses"

    def poll(self, now_s: float) -> TrackedPoses:
        raise NotImplementedError

    def status(self) -> str:
        return ""

    def close(self) -> None:
        """Release the runtime or socket. Safe to call twice."""


def merge(first: TrackedPoses | None, second: TrackedPoses) -> TrackedPoses:
    """Each part from ``first`` where it has one, else from ``second``."""
    if first is None:
        return second
    return TrackedPoses(first.head or second.head, first.left_hand or second.left_hand,
                        first.right_hand or second.right_hand)
