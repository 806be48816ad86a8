"""SteamVR through VMT and the VMC protocol: golden bytes, a fake VMT driver on loopback, and
the independent vmcp package decoding what we send. SteamVR and VMT cannot run here; the fake
driver speaks VMT's documented OSC."""

from __future__ import annotations

import socket
import time

import pytest
from pythonosc.udp_client import SimpleUDPClient

from bridge.config import defaults, load_config, with_overrides
from bridge.core.errors import ConfigError
from bridge.core.geometry import Pose, yaw_quat
from bridge.protocols import vmt
from bridge.runtime.app import build_session
from bridge.runtime.service import CMD_PAUSE, CMD_RESUME, Service
from bridge.sinks.steamvr_driver_shim import VMTSink, shown_twice
from bridge.sinks.vmc import VMCSink
from bridge.sources.sim import SimSource
from tests.helpers import free_udp_port, wait_for
from tests.osc_capture import OscCapture


def test_vmt_room_message_golden_bytes():
    data = vmt.room_message(2, 1, Pose((0.5, 1.0, -0.25), (0.0, 0.0, 0.0, 1.0)))
    expected = (b"/VMT/Room/Unity\x00" + b",iiffffffff\x00"
                + bytes.fromhex("00000002" "00000001" "00000000"      # index 2, enable 1, 0.0
                                "3f000000" "3f800000" "be800000"      # 0.5 1.0 -0.25
                                "00000000" "00000000" "00000000" "3f800000"))
    assert data == expected


def test_vmt_driver_frame_golden_bytes_with_pitch_and_roll():
    from bridge.core.geometry import unity_euler_to_quat
    from bridge.protocols.openvr_frame import openvr_to_unity, unity_to_openvr

    pose = Pose((0.1, 1.2, 0.3), unity_euler_to_quat(20.0, 30.0, -10.0))
    data = vmt.room_message(1, 1, pose, driver_frame=True)
    from pythonosc.osc_message import OscMessage

    args = OscMessage(data).params
    ovr = unity_to_openvr(pose)                      # the frame conversion of docs/frames.md
    back = openvr_to_unity(ovr)                      # via matrices, independently of vmt.py
    sent = Pose(tuple(args[3:6]), tuple(args[6:10]))
    # what we sent, read as OpenVR and brought back, is the Unity pose we started from
    from bridge.core.geometry import quat_rotate
    q_unity = openvr_to_unity(
        [[*r, t] for r, t in zip(_matrix(sent.rotation), sent.position, strict=True)])
    for v in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
        assert quat_rotate(q_unity.rotation, v) == pytest.approx(quat_rotate(pose.rotation, v),
                                                                 abs=1e-6)
        assert quat_rotate(back.rotation, v) == pytest.approx(quat_rotate(pose.rotation, v),
                                                              abs=1e-6)
    assert q_unity.position == pytest.approx(pose.position, abs=1e-6)


def _matrix(q):
    from bridge.core.geometry import quat_to_matrix

    return quat_to_matrix(q)


def test_vmt_driver_frame_mirrors_z():
    data = vmt.room_message(0, 1, Pose((0.0, 0.0, 1.0), yaw_quat(90.0)), driver_frame=True)
    from pythonosc.osc_message import OscMessage

    m = OscMessage(data)
    assert m.address == "/VMT/Room/Driver"
    x, y, z, _, qy, _, _ = m.params[3:]
    assert (x, y, z) == pytest.approx((0.0, 0.0, -1.0))
    # a right turn in Unity is a right turn in OpenVR: q (0, s, 0, c) -> (0, -s, 0, c)
    assert qy == pytest.approx(-yaw_quat(90.0)[1], abs=1e-6)
    with pytest.raises(ValueError, match=r"0\.\.57"):
        vmt.room_message(58, 1, Pose())


def test_a_fake_vmt_driver_sees_the_trackers_and_their_shutdown():
    listen = free_udp_port()
    with OscCapture() as driver:
        sink = VMTSink("127.0.0.1", driver.port, indices=(10, 11, 12), enable=7,
                       listen_port=listen)
        # long enough for a loaded machine; each wait ends as soon as the state is there
        svc = Service(SimSource("walk_forward", seconds=40.0, paced=True, speed=4.0), [sink])
        out = SimpleUDPClient("127.0.0.1", listen)     # the driver's status messages:
        # VMT sends Alive and then Unavailable every cycle; code 0 means all is well
        out.send_message("/VMT/Out/Alive", ["0.15", "C:/VMT"])
        out.send_message("/VMT/Out/Unavailable", [1, "Room Matrix is not set"])
        while svc.tick() and "Set Room Matrix" not in sink.state():
            pass
        assert "VMT driver 0.15 alive" in sink.state() and "Set Room Matrix" in sink.state()
        out.send_message("/VMT/Out/Alive", ["0.15", "C:/VMT"])
        out.send_message("/VMT/Out/Unavailable", [0, "OK"])
        while svc.tick() and "Room Matrix" in sink.state():
            pass
        assert "VMT driver 0.15 alive" in sink.state()
        assert "unavailable" not in sink.state() and "Room Matrix" not in sink.state()
        while svc.tick() and svc.stats.last_rig is None:      # the standing baseline
            pass
        for _ in range(20):
            svc.tick()
        driver.settle()
        sent = driver.values("/VMT/Room/Unity")
        assert {m[0] for m in sent} == {10, 11, 12} and {m[1] for m in sent} == {7}
        before = len(driver.messages)
        svc.close()                                     # shutdown: enable 0 for each
        driver.settle()
        after = [m[3] for m in driver.messages[before:]]
        assert {(a[0], a[1]) for a in after} == {(10, 0), (11, 0), (12, 0)}


def test_vmt_status_notices_a_silent_driver():
    listen = free_udp_port()
    clock = [0.0]
    sink = VMTSink("127.0.0.1", free_udp_port(), listen_port=listen, clock=lambda: clock[0])
    try:
        SimpleUDPClient("127.0.0.1", listen).send_message("/VMT/Out/Alive", ["0.15", "x"])
        wait_for(lambda: sink.receiver.received >= 1, 10, "the driver's Alive to arrive")
        sink.idle(clock[0])
        assert "alive" in sink.state()
        clock[0] = 5.0                       # nothing from the driver for 5 s
        sink.idle(clock[0])
        assert "stopped answering" in sink.state()
    finally:
        sink.close()


def test_vmt_trackers_stand_where_the_user_stands_in_the_room():
    """VMT's space is SteamVR's standing space: the in-place trackers are put back under the
    user's real headset (the recentre's anchor), not left at the room's origin."""
    from bridge.core.frames import TrackedPoses
    from bridge.sources.poses import PoseSource

    class Headset(PoseSource):
        def poll(self, now_s):
            return TrackedPoses(head=Pose((1.92, 1.62, 3.0), yaw_quat(90.0)))

    with OscCapture() as driver:
        sink = VMTSink("127.0.0.1", driver.port, listen_port=None)
        svc = Service(SimSource("stand", seconds=3.0, paced=False), [sink],
                      pose_sources=[Headset()])
        svc.run()
        driver.settle()
        hips = [m for m in driver.values("/VMT/Room/Unity") if m[0] == 0 and m[1] == 1]
        x, y, z = hips[-1][3:6]
        # under the head-bone root: 8 cm behind the headset, which faces +x (yaw 90)
        assert (x, z) == pytest.approx((1.92 - 0.08, 3.0), abs=0.03)
        assert y == pytest.approx(0.90, abs=0.05)
        q = hips[-1][6:10]
        assert Pose((0, 0, 0), tuple(q)).yaw_deg == pytest.approx(90.0, abs=2.0)


def test_vmt_disables_its_trackers_on_pause_and_on_source_loss():
    with OscCapture() as driver:
        sink = VMTSink("127.0.0.1", driver.port, listen_port=None)
        svc = Service(SimSource("walk_forward", seconds=6.0, paced=False), [sink])
        for _ in range(400):
            svc.tick()
        svc.commands.put(CMD_PAUSE)
        svc.tick()
        driver.settle()
        assert driver.values("/VMT/Room/Unity")[-1][1] == 0
        paused_at = len(driver.values("/VMT/Room/Unity"))
        for _ in range(50):
            svc.tick()
        driver.settle()
        assert len(driver.values("/VMT/Room/Unity")) == paused_at      # quiet while paused
        svc.commands.put(CMD_RESUME)                                    # and back on resume
        for _ in range(50):
            svc.tick()
        driver.settle()
        resumed = driver.values("/VMT/Room/Unity")[paused_at:]
        assert resumed and {m[0] for m in resumed} == {0, 1, 2}
        assert {m[1] for m in resumed} == {1}                           # enabled again
        svc.close()
    # source loss: no frames for a while
    with OscCapture() as driver:
        sink = VMTSink("127.0.0.1", driver.port, listen_port=None)
        sink.write(_tick(0.0))
        time.sleep(0.4)
        sink.idle(time.monotonic())
        driver.settle()
        assert [m[1] for m in driver.values("/VMT/Room/Unity")][-3:] == [0, 0, 0]
        sink.close()


def _tick(t):
    from bridge.core.calibration import Calibration
    from bridge.core.frames import LoadFrame
    from bridge.estimator import create_estimator
    from bridge.sinks.base import Tick

    est = create_estimator(Calibration.from_standing([8.75] * 8))
    frame = LoadFrame(t, (8.75,) * 8)
    return Tick(t, frame, frame.values, est.step([8.75] * 8, t), t)


def test_vmt_works_without_its_status_port(tmp_path):
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))         # VMT Manager holds 39571 while it is open
    try:
        sink = VMTSink("127.0.0.1", free_udp_port(), listen_port=taken.getsockname()[1])
        assert "the VMT driver's status" in sink.state() and "sinks.vmt.listen_port" in sink.state()
        sink.close()
    finally:
        taken.close()


def _vmcp_receive(port, send):
    from vmcp.events import (
        BoneTransformEvent,
        DeviceTransformEvent,
        RelativeTimeEvent,
        RootTransformEvent,
        StateEvent,
    )
    from vmcp.facades import on_receive
    from vmcp.osc import OSC
    from vmcp.osc.backend.osc4py3 import as_eventloop as backend

    got = []
    with OSC(backend) as osc:
        rx = osc.create_receiver("127.0.0.1", port, f"rx{port}").open()
        for ev in (RootTransformEvent, BoneTransformEvent, DeviceTransformEvent, StateEvent,
                   RelativeTimeEvent):
            on_receive(rx, ev, got.append)
        send()
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            osc.run()
            time.sleep(0.005)
    return got


def test_vmcp_decodes_our_performer_bundles():
    from vmcp.events import DeviceTransformEvent
    from vmcp.typing import DeviceType

    port = free_udp_port()

    def send():
        svc = Service(SimSource("stand", seconds=3.0, paced=False),
                      [VMCSink("127.0.0.1", port, target="performer", rate_hz=None)])
        for _ in range(300):       # baseline, then a few estimated ticks
            svc.tick()
        svc.close()

    got = _vmcp_receive(port, send)
    trackers = [e for e in got if isinstance(e, DeviceTransformEvent)]
    assert {e.joint for e in trackers} == {"slipper-hip", "slipper-left-foot",
                                          "slipper-right-foot"}
    assert all(e.device_type == DeviceType.TRACKER and not e.is_local for e in trackers)
    hip = [e for e in trackers if e.joint == "slipper-hip"][-1]
    assert hip.position.y == pytest.approx(0.90, abs=0.05)
    assert abs(hip.rotation.w) == pytest.approx(1.0, abs=0.01)


def test_vmcp_decodes_our_marionette_bundles():
    from vmcp.events import BoneTransformEvent, RootTransformEvent
    from vmcp.typing import Bone

    port = free_udp_port()

    def send():
        svc = Service(SimSource("walk_forward", seconds=2.0, paced=False),
                      [VMCSink("127.0.0.1", port, target="marionette", rate_hz=None)])
        for _ in range(420):
            svc.tick()
        svc.close()

    got = _vmcp_receive(port, send)
    roots = [e for e in got if isinstance(e, RootTransformEvent)]
    bones = [e for e in got if isinstance(e, BoneTransformEvent)]
    assert roots and roots[-1].position.z > roots[0].position.z      # the avatar walks
    assert {e.joint for e in bones} == {Bone.HIPS}          # the legs are not solved: no feet
    hips = [e for e in bones if e.joint == Bone.HIPS][-1]
    assert hips.position.y == pytest.approx(0.90, abs=0.05)          # local to the root
    from vmcp.events import RelativeTimeEvent, StateEvent
    from vmcp.typing import ModelState

    states = [e for e in got if isinstance(e, StateEvent)]
    assert states and states[-1].model_state == ModelState.LOADED
    times = [e.delta for e in got if isinstance(e, RelativeTimeEvent)]
    assert len(times) > 10 and times == sorted(times)


def test_duplicate_trackers_are_warned_and_off_by_default():
    assert shown_twice(defaults().sinks) is None
    both = with_overrides(defaults(), vmt={"enabled": True})
    assert "twice" in shown_twice(both.sinks)
    ok = with_overrides(both, vrchat={"trackers": False})
    assert shown_twice(ok.sinks) is None


def test_any_combination_of_sinks_runs_at_once(tmp_path):
    with OscCapture() as vrc, OscCapture() as vmtd, OscCapture() as vmcr:
        cfg = with_overrides(defaults(), source={"url": "sim://walk_forward?seconds=1&speed=4"},
                             vrchat={"host": "127.0.0.1", "port": vrc.port, "trackers": False},
                             vmt={"enabled": True, "port": vmtd.port, "listen_port": 0},
                             vmc={"enabled": True, "port": vmcr.port},
                             oscquery={"enabled": False}, poses={"openvr": "off",
                                                                 "vrchat": False})
        session = build_session(cfg)
        assert not any(n.startswith("warning") for n in session.notes)
        session.run()
        for cap in (vrc, vmtd, vmcr):
            cap.settle()
        assert "/input/Vertical" in vrc.addresses()
        assert not any(a.startswith("/tracking/trackers/") for a in vrc.addresses())
        assert "/VMT/Room/Unity" in vmtd.addresses()
        assert "/VMC/Ext/Tra/Pos" in vmcr.addresses()


@pytest.mark.parametrize(("text", "words"), [
    ('[[sinks.endpoint]]\nport = 9000\n[[sinks.endpoint.value]]\naddress = "/a"\n'
     'source = "nose.x"\n',
     "sinks.endpoint[0].value[0].source: 'nose.x' is not a known value"),
    ('[[sinks.endpoint]]\nport = 9000\n[[sinks.endpoint.value]]\n'
     'address = "no slash"\nsource = "waist.y"\n',
     "is not an OSC address"),
    ('[[sinks.endpoint]]\nport = 99999\n[[sinks.endpoint.value]]\naddress = "/a"\n'
     'source = "waist.y"\n',
     "sinks.endpoint[0].port"),
    ('[[sinks.endpoint]]\nport = 9000\n', "needs at least one [[sinks.endpoint.value]]"),
    ('[[sinks.endpoint]]\nport = 9000\n[[sinks.endpoint.value]]\naddress = "/a"\n'
     'source = "waist.y"\ntype = "double"\n', "type: 'double'"),
    ('[sinks.vmt]\nindices = [0, 0, 1]\n', "sinks.vmt.indices"),
    ('[sinks.vmt]\nenable = 9\n', "sinks.vmt.enable"),
    ('[sinks.vmc]\ntarget = "both"\n', "sinks.vmc.target"),
])
def test_output_config_errors_name_the_key(tmp_path, text, words):
    p = tmp_path / "c.toml"
    p.write_text("version = 2\n" + text)
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert words in str(e.value)


def test_the_shipped_endpoint_examples_load():
    from pathlib import Path

    examples = sorted((Path(__file__).parents[1] / "docs" / "examples").glob("*.toml"))
    assert len(examples) >= 3
    for ex in examples:
        cfg = load_config(ex)
        assert cfg.endpoints or cfg.vmt.enabled or cfg.vmc.enabled, ex.name


@pytest.mark.parametrize(("argv", "check"), [
    (["--vmt", "127.0.0.1"], lambda c: (c.vmt.enabled, c.vmt.port, c.vrchat.trackers)
     == (True, 39570, False)),
    (["--vmc", "127.0.0.1"], lambda c: (c.vmc.enabled, c.vmc.port, c.vmc.target)
     == (True, 0, "performer")),
    (["--vmc", "127.0.0.1", "--vmc-target", "marionette"],
     lambda c: (c.vmc.port, c.vmc.target) == (0, "marionette")),
    (["--vmc", "10.0.0.5:40000"], lambda c: (c.vmc.host, c.vmc.port) == ("10.0.0.5", 40000)),
])
def test_output_flags(argv, check):
    from bridge.ui.cli.flags import config_from_args as _config
    from bridge.ui.cli.parser import build_parser

    cfg = _config(build_parser().parse_args(["run", *argv]))
    assert check(cfg)


def test_vmc_target_alone_is_an_error():
    from bridge.ui.cli.flags import config_from_args as _config
    from bridge.ui.cli.parser import build_parser

    with pytest.raises(ConfigError, match="--vmc-target needs --vmc"):
        _config(build_parser().parse_args(["run", "--vmc-target", "marionette"]))


def test_vmc_port_follows_the_target():
    for target, port in (("marionette", 39539), ("performer", 39540)):
        sink = VMCSink("127.0.0.1", None, target=target)
        assert sink.target.endswith(f":{port}")
        sink.close()


def test_by_default_vmt_manager_keeps_its_port_and_the_driver_is_still_diagnosed():
    """VMT Manager binds 39571 (where the driver reports) and does not work when another
    program holds it: by default the sink leaves it free, and tells from its own sends whether
    a driver listens. SteamVR and VMT cannot run here: a plain UDP socket is the driver."""
    sink = VMTSink("127.0.0.1", free_udp_port())            # nobody there
    try:
        assert sink.receiver is None
        manager = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            manager.bind(("127.0.0.1", vmt.OUT_PORT))       # what VMT Manager does
        except OSError as e:   # another program on this machine holds it: not ours
            assert "39571" not in sink.state(), e
        finally:
            manager.close()
        svc = Service(SimSource("stand", seconds=30.0, paced=False), [sink])
        end = time.monotonic() + 5.0
        while "no VMT driver listens" not in sink.state() and time.monotonic() < end:
            svc.tick()
            time.sleep(0.01)
        assert "no VMT driver listens" in sink.state()
        svc.close()
    finally:
        sink.close()
    with OscCapture() as driver:
        sink = VMTSink("127.0.0.1", driver.port)
        svc = Service(SimSource("stand", seconds=3.0, paced=False), [sink])
        for _ in range(50):
            svc.tick()
            time.sleep(0.005)
        assert "port 127.0.0.1:" in sink.state() and "is open" in sink.state()
        svc.close()
