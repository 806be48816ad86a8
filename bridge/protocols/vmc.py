"""The VMC protocol (Virtual Motion Capture), as far as slipper-bridge sends it: pure encoders.

OSC over UDP, Unity's frame, quaternions x y z w.
- To a **Performer** (e.g. VirtualMotionCapture; we act as an Assistant), port 39540:
  ``/VMC/Ext/Tra/Pos`` (s serial, 7 floats) for trackers, ``/VMC/Ext/Hmd/Pos`` and
  ``/VMC/Ext/Con/Pos`` for the headset and controllers, world (tracking-space) poses.
- To a **Marionette** (e.g. an avatar viewer; we act as a Performer), port 39539:
  ``/VMC/Ext/OK`` (i 1 = model loaded), ``/VMC/Ext/T`` (f time), ``/VMC/Ext/Root/Pos``
  (s "root", 7 floats) and ``/VMC/Ext/Bone/Pos`` (s HumanBodyBones name, 7 floats, local to the
  bone's parent).
"""

from __future__ import annotations

import functools

from bridge.core.geometry import Pose
from bridge.protocols.osc import MessageTemplate, encode_message

PERFORMER_PORT = 39540     # Assistant -> Performer
MARIONETTE_PORT = 39539    # Performer -> Marionette
TARGET_PERFORMER = "performer"
TARGET_MARIONETTE = "marionette"
TARGETS = (TARGET_PERFORMER, TARGET_MARIONETTE)
DEFAULT_RATE_HZ = 60.0

ADDR_TRA = "/VMC/Ext/Tra/Pos"
ADDR_HMD = "/VMC/Ext/Hmd/Pos"
ADDR_CON = "/VMC/Ext/Con/Pos"
ADDR_ROOT = "/VMC/Ext/Root/Pos"
ADDR_BONE = "/VMC/Ext/Bone/Pos"
ADDR_OK = "/VMC/Ext/OK"
ADDR_TIME = "/VMC/Ext/T"


def pose_args(name: str, pose: Pose) -> list[str | float]:
    return [name, *(float(v) for v in pose.position), *(float(v) for v in pose.rotation)]


@functools.lru_cache(maxsize=64)
def _device_template(address: str, serial: str) -> MessageTemplate:
    return MessageTemplate(address, (serial,), n_floats=7)


def device(address: str, serial: str, pose: Pose) -> bytes:
    """``/VMC/Ext/{Tra,Hmd,Con}/Pos`` (s serial, px py pz qx qy qz qw)."""
    return _device_template(address, serial).encode(*pose.position, *pose.rotation)


def root(pose: Pose) -> bytes:
    return encode_message(ADDR_ROOT, pose_args("root", pose))


def bone(name: str, local: Pose) -> bytes:
    return encode_message(ADDR_BONE, pose_args(name, local))


def ok(loaded: bool = True) -> bytes:
    return encode_message(ADDR_OK, [1 if loaded else 0])


def time_message(t_s: float) -> bytes:
    return encode_message(ADDR_TIME, [float(t_s)])
