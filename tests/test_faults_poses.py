"""Pose faults (issue 10): NaN and infinite poses, rotations of zero length, absurd positions,
matrices that are not rotations, source time going backwards. SteamVR quitting, crashing and
coming back is in tests/test_openvr_source.py (its runtime is a stand-in there: SteamVR cannot
run here).

Everything after the pose source is real: the service, the estimator, the VRChat, VMT and VMC
sinks, loopback UDP, and python-osc decoding what arrived.
"""

from __future__ import annotations

import itertools
import math

import pytest

from bridge.core.frames import LoadFrame, TrackedPoses
from bridge.core.geometry import Pose, yaw_quat
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.protocols import vmt
from bridge.protocols.openvr_frame import openvr_to_unity
from bridge.runtime.service import Service
from bridge.sinks.steamvr_driver_shim import VMTSink
from bridge.sinks.vmc import VMCSink
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.base import IteratorSource
from bridge.sources.poses import PoseSource
from bridge.sources.sim import SimSource
from tests import fake_openvr
from tests.osc_capture import OscCapture
from tests.test_faults_device import Keep

NAN, INF = float("nan"), float("inf")

GOOD = Pose((0.1, 1.6, 0.2), yaw_quat(20.0))
BAD = {
    "NaN position": Pose((NAN, 1.6, 0.0), GOOD.rotation),
    "infinite position": Pose((0.0, INF, 0.0), GOOD.rotation),
    "NaN rotation": Pose(GOOD.position, (NAN, 0.0, 0.0, 1.0)),
    "zero-length rotation": Pose(GOOD.position, (0.0, 0.0, 0.0, 0.0)),
    "absurd position": Pose((3e9, 1.6, 0.0), GOOD.rotation),
}


class Scripted(PoseSource):
    """Stands in for a pose runtime (SteamVR, VRChat's output) that hands out bad values: one
    good head and hands, then each bad one in turn."""

    name = "scripted"

    def __init__(self) -> None:
        self._cycle = itertools.cycle([GOOD, *BAD.values()])

    def poll(self, now_s: float) -> TrackedPoses:
        p = next(self._cycle)
        # a controller of twice unit length is a valid rotation, only not normalised
        hand = Pose((0.3, 1.0, 0.3), tuple(2.0 * q for q in GOOD.rotation))
        return TrackedPoses(head=p, left_hand=hand, right_hand=p)


def quats(messages, offset):
    """The quaternions (x y z w) at ``offset`` of each message's arguments."""
    return [m[offset:offset + 4] for m in messages]


def test_bad_poses_never_reach_a_receiver_and_the_bridge_runs_on():
    sim = SimSource("step", seconds=6.0, paced=False)
    loads = list(sim._frames)
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock, \
            OscCapture() as vmt_rx, OscCapture() as vmc_rx:
        keep = Keep()
        sinks = [VRChatSink("127.0.0.1", mock.port, head_yaw="stream"),
                 VMTSink("127.0.0.1", vmt_rx.port, listen_port=None),
                 VMCSink("127.0.0.1", vmc_rx.port, rate_hz=None), keep]
        svc = Service(IteratorSource("sim", iter(loads), paced=False), sinks,
                      calibration=sim.true_calibration(), pose_sources=[Scripted()],
                      auto_recenter=False)
        while svc.tick():
            pass
        svc.close()
        for rx in (vmt_rx, vmc_rx):
            rx.settle()
    frames = len(keep.ticks)
    assert frames == len(loads)          # every frame went through
    # every bad head and right hand was dropped and counted; the good ones and the
    # unnormalised left hand went through
    assert svc.stats.bad_poses == pytest.approx(2 * frames * len(BAD) / (len(BAD) + 1), abs=4)
    rigs = [t.rig for t in keep.ticks if t.rig is not None]
    assert all(r.waist.is_finite() and math.isfinite(r.heading_deg) for r in rigs)
    # what arrived: VRChat's mock found nothing to reject, every value finite
    assert mock.invalid == 0 and mock.messages > 0
    for address in mock.stats:
        assert all(math.isfinite(v) for args in mock.values(address) for v in args
                   if isinstance(v, float)), address
    # VMT and VMC: finite, and every rotation of unit length
    vmt_msgs = vmt_rx.values(vmt.ADDR_ROOM_UNITY)
    vmc_msgs = [m[3] for m in vmc_rx.messages if m[1].endswith("/Pos")]
    assert vmt_msgs and vmc_msgs
    for q in quats(vmt_msgs, 6) + quats(vmc_msgs, 4):
        assert all(math.isfinite(v) for v in q)
        assert math.sqrt(sum(v * v for v in q)) == pytest.approx(1.0, abs=1e-5)
    # the measured head VMC passes on is the good one, whatever came after it
    heads = vmc_rx.values("/VMC/Ext/Hmd/Pos")
    assert heads and all(h[1:4] == pytest.approx(GOOD.position, abs=1e-5) for h in heads)


@pytest.mark.parametrize("matrix", [
    [[0.0] * 4] * 3,                                           # a driver's "valid" zeros
    [[NAN, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
    [[2.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0]],   # scaled
])
def test_a_steamvr_pose_that_is_not_a_pose_is_dropped_not_a_reconnect(matrix):
    with pytest.raises(ValueError, match=r"not a rotation|zero or non-finite"):
        openvr_to_unity(matrix)
    from bridge.sources.openvr_poses import OpenVRPoses

    vr = fake_openvr.reset()        # stands in for SteamVR, which cannot run here
    vr.devices = {0: ([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.6], [0.0, 0.0, 1.0, 0.0]], True)}
    src = OpenVRPoses(fake_openvr, retry_s=0.0)
    try:
        assert src.poll(0.0).head is not None        # connected, a good headset pose
        vr.devices = {0: (matrix, True)}             # ... then garbage, flagged valid
        for i in range(5):
            got = src.poll(0.1 * (i + 1))
            assert got.head is None
        # a bad pose is a dropped pose, counted; SteamVR is still connected, not restarted
        assert src.connected and src.connects == 1
        assert src.rejected == 5 and "5 invalid poses dropped" in src.status()
    finally:
        src.close()


def test_source_time_going_backwards_is_retimed_not_fatal():
    loads = list(SimSource("walk_forward", seconds=8.0, paced=False)._frames)
    cal = SimSource("walk_forward", paced=False).true_calibration()

    def frames():
        for f in loads:
            t = f.t_s if f.t_s < 4.0 else f.t_s - 3.0     # the clock jumps 3 s back at 4 s
            if 5.0 < f.t_s < 5.5:
                t = 1.0                                   # ... then stands still
            yield LoadFrame(t, f.values, f.seq)

    for mode in ("paper", "improved"):
        keep = Keep()
        svc = Service(IteratorSource("sim", frames(), paced=False), [keep],
                      calibration=cal, mode=mode)
        while svc.tick():
            pass
        ts = [t.t_s for t in keep.ticks]
        assert len(ts) == len(loads)                       # no frame lost, none fatal
        assert all(b > a for a, b in itertools.pairwise(ts))   # sinks see time go on
        assert svc.stats.time_jumps >= 2 and svc.stats.estimator_errors == 0
        last = keep.ticks[-1].rig
        assert last is not None and last.travel.position[2] > 1.0   # still walked ahead


def test_an_estimator_failure_is_logged_and_the_bridge_runs_on(caplog):
    sim = SimSource("stand", seconds=3.0, paced=False)
    loads = list(sim._frames)
    keep = Keep()
    svc = Service(IteratorSource("sim", iter(loads), paced=False), [keep],
                  calibration=sim.true_calibration())
    real_step = svc.estimator.step
    calls = itertools.count()

    def flaky(*args):
        if next(calls) == 100:
            raise ZeroDivisionError("a bug")
        return real_step(*args)

    svc.estimator.step = flaky                  # a bug on one frame
    while svc.tick():
        pass
    assert svc.stats.estimator_errors == 1
    assert any("the estimator failed (ZeroDivisionError); restarting it" in r.getMessage()
               for r in caplog.records)
    assert len(keep.ticks) == len(loads)        # every frame still reached the sinks
    assert keep.ticks[-1].rig is not None       # and the restarted estimator estimates
