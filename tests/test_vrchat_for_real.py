"""Issue 17: behaviour around the messages that real VRChat use depends on. VRChat cannot run
here: its side is played by python-osc / plain sockets and python-zeroconf, following VRChat's
documents and vrc-oscquery-lib (docs/vrchat.md says which behaviour comes from where)."""

from __future__ import annotations

import socket
import time

from bridge.net.osc_receiver import OscReceiver
from bridge.protocols.osc import encode_message
from bridge.protocols.vrchat import vrsystem_address
from bridge.sources.vrchat_poses import POSE_SETTING, VRChatPoses
from tests.helpers import wait_for


def _send(port: int, data: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(data, ("127.0.0.1", port))


def test_no_pose_names_the_vrchat_setting_that_sends_them():
    rx = OscReceiver("127.0.0.1", 0, purpose="VRChat's pose output")
    rx.start()
    try:
        poses = VRChatPoses(rx)
        assert POSE_SETTING in poses.status()
        # VRChat's avatar parameters arrive, its poses do not: the setting is off
        _send(rx.port, encode_message("/avatar/parameters/VelocityZ", [0.0]))
        wait_for(lambda: rx.received >= 1, 5, "the parameter")
        poses.poll(time.monotonic())
        assert "its poses do not" in poses.status() and POSE_SETTING in poses.status()
        _send(rx.port, encode_message(vrsystem_address("head"),
                                      [0.1, 1.6, 0.2, 0.0, 30.0, 0.0]))
        wait_for(lambda: rx.received >= 2, 5, "the pose")
        assert poses.poll(time.monotonic()).head is not None
        assert POSE_SETTING not in poses.status()
    finally:
        rx.close()


def test_without_oscquery_the_status_says_no_pose_will_come():
    rx = OscReceiver("127.0.0.1", 0, purpose="VRChat's pose output")
    rx.start()
    try:
        status = VRChatPoses(rx, advertised=False).status()
        assert "only to apps it finds with OSCQuery" in status
    finally:
        rx.close()
