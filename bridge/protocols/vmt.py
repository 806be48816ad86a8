"""Virtual Motion Tracker's OSC protocol (an existing OpenVR driver; we do not write one).

App -> driver, UDP 39570:
  ``/VMT/Room/Unity``  i index, i enable, f timeoffset, f x y z, f qx qy qz qw   (Unity frame;
                       the driver converts to OpenVR and applies the room matrix set in VMT
                       Manager)
  ``/VMT/Room/Driver`` the same arguments in OpenVR's frame
Driver -> manager/app, UDP 39571:
  ``/VMT/Out/Alive``       s version, s install path
  ``/VMT/Out/Unavailable`` i code, s reason   (code 1: the room matrix is not set)

``enable``: 0 disable, 1 tracker, 2/3 left/right controller, 4 tracking reference,
5/6 left/right controller (Index compatible), 7 tracker (VIVE tracker compatible).
An index is 0..57. The driver holds the last pose of a tracker until it is told otherwise.
"""

from __future__ import annotations

import functools

from bridge.core.geometry import Pose
from bridge.protocols.osc import MessageTemplate

DRIVER_PORT = 39570
DEFAULT_INDICES = (0, 1, 2)   # our trackers' indices: the hip, the left foot, the right foot
OUT_PORT = 39571
ADDR_ROOM_UNITY = "/VMT/Room/Unity"
ADDR_ROOM_DRIVER = "/VMT/Room/Driver"
ADDR_ALIVE = "/VMT/Out/Alive"
ADDR_UNAVAILABLE = "/VMT/Out/Unavailable"
MAX_INDEX = 57

ENABLE_DISABLE = 0
ENABLE_TRACKER = 1
ENABLE_MODES = {0: "disabled", 1: "tracker", 2: "left controller", 3: "right controller",
                4: "tracking reference", 5: "left controller (Index compatible)",
                6: "right controller (Index compatible)", 7: "tracker (VIVE tracker compatible)"}
UNAVAILABLE_ROOM_MATRIX = 1


def unity_to_openvr_pose(pose: Pose) -> Pose:
    """Mirror z (docs/frames.md): position (x, y, -z), quaternion (-qx, -qy, qz, qw)."""
    x, y, z = pose.position
    qx, qy, qz, qw = pose.rotation
    return Pose((x, y, -z), (-qx, -qy, qz, qw))


@functools.lru_cache(maxsize=256)
def _room_template(index: int, enable: int, driver_frame: bool) -> MessageTemplate:
    if not 0 <= index <= MAX_INDEX:
        raise ValueError(f"VMT tracker index {index} is outside 0..{MAX_INDEX}")
    if enable not in ENABLE_MODES:
        raise ValueError(f"VMT enable mode {enable} is not one of {sorted(ENABLE_MODES)}")
    address = ADDR_ROOM_DRIVER if driver_frame else ADDR_ROOM_UNITY
    # index, enable, timeoffset, then x y z qx qy qz qw
    return MessageTemplate(address, (int(index), int(enable), 0.0), n_floats=7)


def room_message(index: int, enable: int, pose: Pose, driver_frame: bool = False) -> bytes:
    p = unity_to_openvr_pose(pose) if driver_frame else pose
    return _room_template(index, enable, driver_frame).encode(*p.position, *p.rotation)


def disable_message(index: int) -> bytes:
    """Tell the driver to drop a tracker (it would hold the last pose for ever otherwise)."""
    return room_message(index, ENABLE_DISABLE, Pose())
