"""The VRChat OSC sink over real UDP on loopback, received by the mock VRChat (python-osc's
parser, not our encoder). VRChat itself cannot run here; the mock checks every message against
VRChat's documented API."""

from __future__ import annotations

import itertools
import math
import socket
import statistics
import time
from dataclasses import replace

import pytest

from bridge.core.calibration import Calibration
from bridge.core.frames import LoadFrame
from bridge.core.geometry import Pose
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.estimator import create_estimator
from bridge.protocols.vrchat import MODE_TRAVEL
from bridge.runtime.service import CMD_PAUSE, Service
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.base import IteratorSource
from bridge.sources.sim import SimSource
from tests.helpers import baseline_ticks, sim_frame_count

AXES = ("/input/Vertical", "/input/Horizontal", "/input/LookHorizontal")
TRACKER_ADDRESSES = {f"/tracking/trackers/{i}/{p}" for i in (1, 2, 3)
                     for p in ("position", "rotation")}


def settle(mock: MockVRChat, packets: int | None = None, timeout_s: float = 3.0) -> None:
    """Wait until the mock has taken in what was sent (or ``packets`` of it)."""
    end = time.monotonic() + timeout_s
    last = -1
    while time.monotonic() < end:
        time.sleep(0.05)
        if packets is not None and mock.packets >= packets:
            return
        if packets is None and mock.packets == last:
            return
        last = mock.packets


def held_mean(mock: MockVRChat, axis: str) -> float:
    """The axis as VRChat holds it (it latches), averaged over time while it is not zero.

    The sink sends an axis only when it changes (and every 0.5 s while moving), so a plain mean
    of the messages would weigh the ramp-up; VRChat acts on the latched value over time."""
    with mock._lock:
        hist = list(mock.history.get(axis, ()))
    moving = [(t, v[0]) for t, v in hist]
    total = weight = 0.0
    for (t0, v), (t1, _) in itertools.pairwise(moving):
        if v != 0.0:
            total += v * (t1 - t0)
            weight += t1 - t0
    return total / weight if weight else 0.0


def run_into_mock(scenario: str, seconds: float, speed: float = 4.0, estimator: str = "improved",
                  **sink_kw):
    """Play a scenario into the mock, paced at ``speed`` x real time (unpaced bursts would
    overflow the receiver's socket buffer and lose datagrams, as they would in VRChat)."""
    mock = MockVRChat("127.0.0.1", 0, keep_history=True).start()
    sink = VRChatSink("127.0.0.1", mock.port, **sink_kw)
    src = SimSource(scenario, seconds=seconds, paced=True, speed=speed)
    svc = Service(src, [sink], mode=estimator)
    svc.run()
    settle(mock)
    mock.stop()
    return mock, sink, svc


@pytest.fixture(scope="module")
def walk():
    """2.5 s standing then 3 s walking forward, paced in real time so nothing is dropped."""
    return run_into_mock("walk_forward", 3.0, speed=1.0)


def test_every_message_is_valid_vrchat_osc(walk):
    mock, _, svc = walk
    assert mock.invalid == 0, mock.last_invalid
    assert TRACKER_ADDRESSES | {"/tracking/trackers/head/position", *AXES} <= set(mock.stats)
    for addr in TRACKER_ADDRESSES | {"/tracking/trackers/head/position"}:
        assert mock.stats[addr].typetag == "fff"
    for addr in AXES:
        assert mock.stats[addr].typetag == "f"
    # one bundle per tick once the estimate runs (the first 2 s take the baseline)
    ticks_with_rig = svc.stats.frames - baseline_ticks()
    assert mock.bundles == mock.packets
    assert ticks_with_rig - 2 <= mock.bundles - 3 <= ticks_with_rig   # + 3 final zero bundles


def test_positions_are_metres_in_unity_axes(walk):
    mock, _, _ = walk
    hip = mock.values("/tracking/trackers/1/position")
    left = mock.values("/tracking/trackers/2/position")
    right = mock.values("/tracking/trackers/3/position")
    head = mock.values("/tracking/trackers/head/position")
    # hip at ~0.53 x 1.70 m, head-bone root at ~0.87 x 1.70 m, feet on the floor (ankle 8 cm)
    assert statistics.median(v[1] for v in hip) == pytest.approx(0.90, abs=0.03)
    assert statistics.median(v[1] for v in head) == pytest.approx(1.48, abs=0.03)
    assert min(v[1] for v in left) == pytest.approx(0.08, abs=0.005)
    # in-place mode: the left foot is on the left (-x), the right foot on the right (+x), and
    # nothing walks away from the user's real place
    assert statistics.median(v[0] for v in left) < 0 < statistics.median(v[0] for v in right)
    assert max(abs(v[2]) for v in hip + left + right) < 1.2


def test_walking_forward_pushes_vertical(walk):
    mock, _, _ = walk
    assert held_mean(mock, "/input/Vertical") > 0.2
    assert abs(held_mean(mock, "/input/Horizontal")) < 0.05


def test_after_shutdown_every_axis_is_zero(walk):
    mock, _, _ = walk
    for axis in AXES:
        assert mock.values(axis)[-1] == (0.0,)


@pytest.mark.parametrize(("scenario", "axis", "sign"), [
    ("turn_right", "/input/LookHorizontal", +1), ("turn_left", "/input/LookHorizontal", -1),
    ("walk_right", "/input/Horizontal", +1), ("walk_backward", "/input/Vertical", -1),
])
def test_locomotion_axes_follow_the_intent(scenario, axis, sign):
    # the paper's mode: from a standing baseline the default one does not turn (no walk)
    mock, _, _ = run_into_mock(scenario, 3.0, estimator="paper")
    assert sign * held_mean(mock, axis) > 0.1
    assert mock.invalid == 0


def test_travel_mode_sends_the_travelled_pose_and_no_input():
    mock, _, _ = run_into_mock("walk_forward", 3.0, mode=MODE_TRAVEL)
    assert not any(a.startswith("/input/") for a in mock.stats)
    hip = mock.values("/tracking/trackers/1/position")
    assert hip[-1][2] - hip[0][2] > 0.8          # the hip tracker walks forward


def test_without_a_headset_the_head_is_only_sent_to_align():
    """Issue 17: VRChat aligns the trackers' space on every head position it gets ("fully
    aligned per frame (no lerp)", its trackers doc), so an estimated head streamed every tick
    would make the trackers follow the real headset (a crouch would sink the feet). Without a
    headset pose the head goes out only with an alignment: at start, on a few ticks against
    UDP loss. (VRChat cannot run here: what it does with them is its documentation's word.)"""
    mock, _, _ = run_into_mock("stand", 4.0)
    assert mock.stats["/tracking/trackers/head/rotation"].count == 3
    assert mock.stats["/tracking/trackers/head/position"].count == 3
    assert mock.stats["/tracking/trackers/1/position"].count > 150


def _rig(est, t):
    return est.step([8.75] * 8, t)


def test_a_nan_pose_is_never_sent_the_last_valid_one_is():
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        sink = VRChatSink("127.0.0.1", mock.port)
        est = create_estimator(Calibration.from_standing([8.75] * 8))
        from bridge.sinks.base import Tick

        frame = LoadFrame(0.0, (8.75,) * 8)
        good = _rig(est, 0.0)
        sink.write(Tick(0.0, frame, frame.values, good, 0.0))
        # the poses a tracker sink reads: the shown body's (estimator/in_place.py)
        bad = replace(_rig(est, 0.01), waist_in_place=Pose((math.nan, 0.9, 0.0)))
        sink.write(Tick(0.01, frame, frame.values, bad, 0.01))
        inf = replace(_rig(est, 0.02), lfoot_in_place=Pose((0.0, math.inf, 0.0)))
        sink.write(Tick(0.02, frame, frame.values, inf, 0.02))
        sink.close()
        settle(mock)
        assert mock.invalid == 0
        hips = mock.values("/tracking/trackers/1/position")
        assert len(hips) == 3 and hips[1] == hips[0]
        # the NaN waist also spoils the head (it sits above the waist): both held, and the foot
        assert sink.held == 3 and sink.errors == 0


def test_with_no_vrchat_the_status_says_nothing_listens_there_not_an_error():
    from tests.helpers import closed_udp_port

    port = closed_udp_port()
    sink = VRChatSink("127.0.0.1", port)
    svc = Service(SimSource("walk_forward", seconds=30.0, paced=True, speed=2.0), [sink])
    end = time.monotonic() + 10
    while "nothing listens" not in sink.state() and time.monotonic() < end:
        svc.tick()
    assert (f"nothing listens on 127.0.0.1:{port} (is VRChat running with OSC on?)"
            in sink.state())
    assert "error" not in sink.state() and sink.errors == 0
    svc.close()


def test_a_receiver_that_is_down_never_stops_the_service():
    # a port nobody listens on: Linux answers each datagram with ICMP port unreachable, which
    # makes the next send on the connected socket raise ConnectionRefusedError
    from tests.helpers import closed_udp_port

    port = closed_udp_port()
    sink = VRChatSink("127.0.0.1", port)
    svc = Service(SimSource("walk_forward", seconds=2.0, paced=False), [sink])
    svc.run()
    assert svc.stats.frames == sim_frame_count("walk_forward", 2.0)   # every frame ticked
    # issue 18: no receiver is not an error; the status says where nothing listens, and why
    assert sink.refused > 10 and sink.errors == 0
    assert sink.written > 0                      # the sends in between still went out


def test_a_stalled_source_zeroes_the_axes():
    walk = SimSource("walk_forward", seconds=3.0, paced=False)
    frames = []
    while (f := walk.read()) is not None:
        frames.append(f)

    def stalled():
        yield from frames
        # the device stops sending for a second (its frames resume 1 s later)
        last = frames[-1]
        for i in range(1, 30):
            yield LoadFrame(last.t_s + 1.0 + i * 0.01, last.values, last.seq + i)

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        sink = VRChatSink("127.0.0.1", mock.port)
        svc = Service(IteratorSource("stall://", stalled(), paced=True), [sink])
        t0 = time.monotonic()
        while time.monotonic() - t0 < 30 and svc.tick():
            pass
        settle(mock)
        v = [x[0] for x in mock.values("/input/Vertical")]
        # moving before the stall, zeroed during it (3 repeats), before the frames resumed
        zero_at = max(i for i, x in enumerate(v) if x != 0.0) + 1
        assert v[zero_at:zero_at + 3] == [0.0, 0.0, 0.0]
        assert max(v[:zero_at]) > 0.2
        svc.close()


def test_pause_zeroes_the_axes_and_stops_sending():
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        sink = VRChatSink("127.0.0.1", mock.port)
        svc = Service(SimSource("walk_forward", seconds=6.0, paced=False), [sink])
        for _ in range(500):
            svc.tick()
        svc.commands.put(CMD_PAUSE)
        svc.tick()
        settle(mock)
        n = mock.packets
        for _ in range(50):
            svc.tick()
        settle(mock)
        assert mock.values("/input/Vertical")[-1] == (0.0,)
        assert mock.packets == n                       # nothing more while paused
        svc.close()


def test_the_alignment_is_sent_again_on_resume():
    from bridge.runtime.service import CMD_RESUME

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        clock = [0.0]
        sink = VRChatSink("127.0.0.1", mock.port)
        svc = Service(SimSource("stand", seconds=20.0, paced=False), [sink],
                      clock=lambda: clock[0])
        for _ in range(1200):                 # 12 s of the service's clock
            clock[0] += 0.01
            svc.tick()
        settle(mock)
        assert mock.stats["/tracking/trackers/head/rotation"].count == 3    # never periodic
        svc.commands.put(CMD_PAUSE)
        svc.tick()
        svc.commands.put(CMD_RESUME)
        for _ in range(5):
            clock[0] += 0.01
            svc.tick()
        settle(mock)
        # issue 31: the repeats are spaced (ALIGN_SPACING_S), so one burst of loss cannot take
        # them all: one in the first 50 ms, all three within 0.3 s
        assert mock.stats["/tracking/trackers/head/rotation"].count == 4
        for _ in range(25):
            clock[0] += 0.01
            svc.tick()
        settle(mock)
        assert mock.stats["/tracking/trackers/head/rotation"].count == 6
        svc.close()


def test_with_a_headset_the_head_is_its_pose_every_tick_and_the_yaw_only_at_start():
    from bridge.core.frames import TrackedPoses
    from bridge.core.geometry import quat_rotate, yaw_quat
    from bridge.sinks.base import Tick

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        clock = [0.0]
        sink = VRChatSink("127.0.0.1", mock.port, clock=lambda: clock[0])
        est = create_estimator(Calibration.from_standing([8.75] * 8))
        hmd = Pose((0.2, 1.62, 0.1), yaw_quat(30.0))
        frame = LoadFrame(0.0, (8.75,) * 8)
        ticks = 1100                          # 11 s
        for i in range(ticks):
            clock[0] = i * 0.01
            rig = est.step([8.75] * 8, i * 0.01, TrackedPoses(head=hmd))
            sink.write(Tick(i * 0.01, frame, frame.values, rig, i * 0.01))
        sink.close()
        settle(mock)
        rots = mock.values("/tracking/trackers/head/rotation")
        # on the first ticks only: VRChat eases its yaw towards each one, and a re-send while
        # the head turns would lock in the pose's latency (SlimeVR sends it on reset only)
        assert len(rots) == 3
        assert rots[0] == pytest.approx((0.0, 30.0, 0.0), abs=1e-4)
        assert mock.stats["/tracking/trackers/head/position"].count == ticks
        # the head-bone root: 10 cm below and 8 cm behind the headset, in its own frame
        off = quat_rotate(yaw_quat(30.0), (0.0, -0.10, -0.08))
        want = (0.2 + off[0], 1.62 + off[1], 0.1 + off[2])
        assert mock.last("/tracking/trackers/head/position") == pytest.approx(want, abs=1e-5)


def test_travel_mode_keeps_the_head_where_the_user_is():
    mock, _, _ = run_into_mock("walk_forward", 3.0, mode=MODE_TRAVEL)
    heads = mock.values("/tracking/trackers/head/position")
    assert max(abs(h[2]) for h in heads) < 0.3      # no travel: VRChat would undo it
    assert mock.values("/tracking/trackers/1/position")[-1][2] > 0.8


def test_walking_after_a_turn_is_still_forward_input():
    """The travel velocity is turned into the heading frame: after turning ~90 deg right, the
    user walks along world +x, which must still read as Vertical (forward), not Horizontal."""
    from bridge.offline.replay import estimate_rows
    from bridge.sinks.locomotion import Locomotion

    src = SimSource("stand", seconds=25.0, paced=False)
    frames, phase = [], "stand"
    est_rows = []
    while (f := src.read()) is not None:
        frames.append(f)
        est_rows.append((f.t_s, f.values))
        if f.t_s > 2.5 and phase == "stand":
            phase = "turn"
            src.set_activity("turn_right")
        if phase == "turn" and f.t_s > 6.5:
            phase = "walk"
            src.set_activity("walk_forward")
    rigs = list(estimate_rows(est_rows, mode="paper"))    # no walk calibration: the paper's
    loco = Locomotion()
    axes = [(r, loco.update(r.t_s, r.travel.position[0], r.travel.position[2], r.heading_deg))
            for r in rigs]
    walking = [(r, a) for r, a in axes if r.t_s > 12.0]
    assert 60 < walking[0][0].heading_deg < 150
    assert walking[-1][0].travel.position[0] - walking[0][0].travel.position[0] > 1.0   # +x
    assert statistics.mean(a.vertical for _, a in walking) > 0.2
    assert abs(statistics.mean(a.horizontal for _, a in walking)) < 0.1


def test_stepping_in_place_sends_no_movement():
    mock, _, _ = run_into_mock("step", 3.0)
    for axis in AXES:
        assert all(v == (0.0,) for v in mock.values(axis)), axis


def test_bad_travel_and_degenerate_poses_are_held_not_sent():
    from bridge.sinks.base import Tick

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        sink = VRChatSink("127.0.0.1", mock.port)
        est = create_estimator(Calibration.from_standing([8.75] * 8))
        frame = LoadFrame(0.0, (8.75,) * 8)
        sink.write(Tick(0.0, frame, frame.values, _rig(est, 0.0), 0.0))
        zero_q = replace(_rig(est, 0.01),
                         rfoot_in_place=Pose((0.1, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)))
        sink.write(Tick(0.01, frame, frame.values, zero_q, 0.01))
        huge = replace(_rig(est, 0.02), waist_in_place=Pose((1e30, 0.9, 0.0)))
        sink.write(Tick(0.02, frame, frame.values, huge, 0.02))
        nan_travel = replace(_rig(est, 0.03), travel=Pose((math.nan, 0.0, 0.0)),
                             heading_deg=math.nan)
        sink.write(Tick(0.03, frame, frame.values, nan_travel, 0.03))
        sink.close()
        settle(mock)
        assert mock.invalid == 0 and sink.errors == 0
        assert len(mock.values("/tracking/trackers/3/rotation")) == 4   # a bundle every tick
        assert sink.held >= 3


def test_exit_zeros_survive_an_earlier_port_unreachable():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    sink = VRChatSink("127.0.0.1", port)
    sink._sender.send(b"x")            # nobody listens: an ICMP error is now pending
    time.sleep(0.05)                   # not polled: asking for the error would clear it
    with MockVRChat("127.0.0.1", port, keep_history=True) as mock:
        sink.close()
        settle(mock)
        assert mock.values("/input/Vertical") == [(0.0,)] * 3


def test_a_refused_datagram_is_seen_by_a_receive_too():
    """Windows tells a UDP sender of a closed port only through recv (WSAECONNRESET); the
    sender asks with a non-blocking recv before each send, so the same check runs on Linux."""
    import time

    from bridge.net.udp import UdpSender
    from tests.helpers import closed_udp_port

    sender = UdpSender("127.0.0.1", closed_udp_port())
    try:
        sender.check_refused()                 # nothing sent yet: nothing to report
        sender._sock.send(b"hello")            # type: ignore[union-attr]  # past the check
        deadline = time.monotonic() + 2
        while True:
            try:
                sender.check_refused()
            except ConnectionRefusedError as e:
                assert "nobody listens at 127.0.0.1:" in str(e)
                break
            assert time.monotonic() < deadline, "the refusal never arrived"
            time.sleep(0.01)
        sender.check_refused()                 # reported once, then clear
    finally:
        sender.close()


def test_a_retarget_leaves_the_old_vrchat_standing_still():
    # issue 31: VRChat keeps the last /input value it got; the VRChat the output leaves must
    # not walk on with 0.3 forever
    with MockVRChat("127.0.0.1", 0, keep_history=True) as old, \
            MockVRChat("127.0.0.1", 0, keep_history=True) as new:
        sink = VRChatSink("127.0.0.1", old.port)
        svc = Service(SimSource("walk_forward", seconds=30.0, paced=False), [sink])
        for _ in range(3000):
            svc.tick()
            if sink.axes.vertical > 0.2:
                break
        settle(old)
        assert (v := old.last("/input/Vertical")) is not None and v[0] > 0.2
        sink.retarget("127.0.0.1", new.port, "OSCQuery")
        for _ in range(50):
            svc.tick()
        settle(old)
        settle(new)
        assert old.last("/input/Vertical") == (0.0,)
        assert old.last("/input/LookHorizontal") == (0.0,)
        assert (v := new.last("/input/Vertical")) is not None and v[0] > 0.2   # walks on there
        # ... and the new VRChat gets the head alignment a new receiver needs
        assert new.stats["/tracking/trackers/head/position"].count >= 1
        svc.close()
