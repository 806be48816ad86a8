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


def test_the_final_status_is_how_the_poses_stood_when_the_run_ended():
    # issue 31: the status printed after a run is read after the session closed; poses that
    # came to the end must not read as stale then
    import threading

    from bridge.config import defaults, with_overrides
    from bridge.runtime.app import build_session

    cfg = with_overrides(defaults(), source={"url": "sim://stand?seconds=30"},
                         vrchat={"enabled": False}, poses={"openvr": "off", "vrchat": True},
                         oscquery={"interfaces": "loopback", "discovery_wait_s": 0.0})
    session = build_session(cfg)
    head = encode_message(vrsystem_address("head"), [0.1, 1.6, 0.2, 0.0, 30.0, 0.0])
    stop = threading.Event()

    def vrchat() -> None:       # VRChat's pose output, at its 50 Hz, until the run ends
        while not stop.is_set():
            _send(session.receiver.port, head)
            time.sleep(0.02)

    sender = threading.Thread(target=vrchat, daemon=True)
    sender.start()
    vr = next(p for p in session.service.pose_sources if p.name == "vrchat poses")
    try:
        session.run(seconds=1.0)        # closes the session at the end
    finally:
        stop.set()
        sender.join(timeout=5)
    time.sleep(vr.stale_s + 0.3)        # the final line is printed some time after the end
    end = dict(session.service.status().poses)
    assert vr.received > 10
    assert "stale" not in end["vrchat poses"] and "received" in end["vrchat poses"], end
