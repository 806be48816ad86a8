"""The SteamVR pose source. SteamVR cannot run here, so its states are driven through a fake
``openvr`` module with pyopenvr's names, signatures and error types (tests/fake_openvr.py);
the real ``openvr`` package is used for the one state it can reach here: not installed."""

from __future__ import annotations

import math

import pytest
from scipy.spatial.transform import Rotation

from bridge.runtime.service import Service
from bridge.sinks.base import Sink
from bridge.sources.openvr_poses import OpenVRPoses
from bridge.sources.sim import SimSource
from tests import fake_openvr


def m34(yaw_deg=0.0, t=(0.0, 1.6, 0.0)):
    r = Rotation.from_euler("y", yaw_deg, degrees=True).as_matrix()
    return [[*r[i], t[i]] for i in range(3)]


@pytest.fixture
def vr():
    return fake_openvr.reset()


def test_poses_by_role_converted_to_unity(vr):
    vr.devices = {0: (m34(0, (0.1, 1.6, -0.2)), True), 3: (m34(0, (0.3, 1.0, -0.4)), True),
                  5: (m34(0, (-0.3, 1.0, -0.4)), True)}
    # the roles, not the indices, say which hand is which
    vr.roles = {fake_openvr.TrackedControllerRole_LeftHand: 5,
                fake_openvr.TrackedControllerRole_RightHand: 3}
    src = OpenVRPoses(fake_openvr)
    p = src.poll(0.0)
    assert p.head.position == pytest.approx((0.1, 1.6, 0.2))
    assert p.left_hand.position == pytest.approx((-0.3, 1.0, 0.4))
    assert p.right_hand.position == pytest.approx((0.3, 1.0, 0.4))
    assert src.status() == "SteamVR connected"


def test_invalid_and_disconnected_devices_are_none(vr):
    vr.devices = {0: (m34(), False)}
    invalid = fake_openvr.k_unTrackedDeviceIndexInvalid
    vr.roles = {fake_openvr.TrackedControllerRole_LeftHand: 7,
                fake_openvr.TrackedControllerRole_RightHand: invalid}
    p = OpenVRPoses(fake_openvr).poll(0.0)
    assert p.head is None and p.left_hand is None and p.right_hand is None


@pytest.mark.parametrize(("state", "words"), [
    ("not_installed", "SteamVR is not installed"),
    ("stopped", "SteamVR is not running"),
    ("no_hmd", "sees no headset"),
])
def test_each_init_failure_says_what_it_is(vr, state, words):
    vr.state = state
    src = OpenVRPoses(fake_openvr)
    assert src.poll(0.0).head is None
    assert words in src.status()
    assert "\n" not in src.status()


def test_reconnects_when_steamvr_starts_and_after_it_quits(vr):
    vr.state = "stopped"
    vr.devices = {0: (m34(), True)}
    src = OpenVRPoses(fake_openvr, retry_s=5.0)
    assert src.poll(0.0).head is None
    assert src.poll(1.0).head is None and vr.inits == 1      # waits retry_s between tries
    vr.state = "running"
    assert src.poll(5.0).head is not None and src.connects == 1
    vr.events.append(fake_openvr.VREvent_Quit)             # SteamVR shuts down mid-session
    assert src.poll(6.0).head is None
    assert "SteamVR quit" in src.status() and vr.shutdowns == 1
    vr.state = "stopped"
    assert src.poll(8.0).head is None
    vr.state = "running"
    assert src.poll(11.5).head is not None and src.connects == 2


def test_a_crashed_steamvr_is_noticed_and_reconnected(vr):
    vr.devices = {0: (m34(), True)}
    src = OpenVRPoses(fake_openvr)
    assert src.poll(0.0).head is not None
    vr.state = "stopped"                 # crashed: no error, the poses just stop
    assert src.poll(1.0).head is None and "no headset pose" in src.status()
    assert src.poll(6.0).head is None and "crashed" in src.status() and vr.shutdowns == 1
    vr.state = "running"
    assert src.poll(6.5).head is not None and src.connects == 2


def test_with_the_real_pyopenvr_structures():
    """The real package's IVRSystem with a stub function table: the array we pass must reach
    OpenVR with its full count, and what OpenVR fills in must come back as poses."""
    import ctypes
    import types

    openvr = pytest.importorskip("openvr")
    counts = []

    class Table:
        def getDeviceToAbsoluteTrackingPose(self, origin, predicted, first, count):
            counts.append(count)
            hmd = first._obj                 # the array's element 0, as OpenVR would see it
            hmd.bPoseIsValid = hmd.bDeviceIsConnected = True
            rows = ((1.0, 0.0, 0.0, 0.2), (0.0, 1.0, 0.0, 1.6), (0.0, 0.0, 1.0, -0.3))
            for i in range(3):
                for j in range(4):
                    hmd.mDeviceToAbsoluteTracking.m[i][j] = rows[i][j]

        def getTrackedDeviceIndexForControllerRole(self, role):
            return openvr.k_unTrackedDeviceIndexInvalid

        def pollNextEvent(self, event, size):
            return 0

    system = openvr.IVRSystem.__new__(openvr.IVRSystem)
    system.function_table = Table()
    mod = types.SimpleNamespace(**{k: getattr(openvr, k) for k in dir(openvr)
                                   if not k.startswith("__")})
    mod.init = lambda app_type, info=None: system
    mod.shutdown = lambda: None
    src = OpenVRPoses(mod)
    p = src.poll(0.0)
    assert counts == [openvr.k_unMaxTrackedDeviceCount]
    assert p.head is not None and p.head.position == pytest.approx((0.2, 1.6, 0.3))
    assert p.left_hand is None and isinstance(src._poses, ctypes.Array)


def test_the_service_keeps_running_without_steamvr(vr):
    vr.state = "stopped"

    class Count(Sink):
        def _write(self, tick):
            pass

    sink = Count()
    svc = Service(SimSource("walk_forward", seconds=3, paced=False), [sink],
                  pose_sources=[OpenVRPoses(fake_openvr)])
    svc.run()
    from tests.helpers import sim_frame_count

    assert sink.written == sim_frame_count("walk_forward", 3) and svc.stats.last_rig is not None
    assert svc.stats.last_rig.measured.head is None


def test_the_real_openvr_package_reports_not_installed():
    openvr = pytest.importorskip("openvr")   # installed with the test extra
    src = OpenVRPoses(openvr)
    assert src.poll(0.0).head is None
    assert src.status().startswith(("SteamVR is not installed", "SteamVR is not running"))
    # SteamVR never started also reads "not installed": it keeps asking, every 30 s
    assert src._next_try == pytest.approx(30.0) or src._next_try == pytest.approx(5.0)


def test_head_yaw_from_steamvr_reaches_the_rig(vr):
    vr.devices = {0: (m34(-30.0, (0.0, 1.62, 0.0)), True)}     # turned 30 deg right
    svc = Service(SimSource("stand", seconds=3, paced=False),
                  pose_sources=[OpenVRPoses(fake_openvr)])
    svc.run()
    # the first headset pose recentred the slippers onto it: the anchor has the head's yaw,
    # and in the slippers' frame the head looks straight ahead
    assert svc.room.pose.yaw_deg == pytest.approx(30.0)
    head = svc.stats.last_rig.measured.head
    assert head.yaw_deg == pytest.approx(0.0, abs=1e-6) and not math.isnan(head.position[1])
