"""Issue 31, part 1: the trackers VRChat gets move like a body, measured on the wire.

The simulated tour (standing, stepping in place, walking forward, back and sideways, turning
both ways), calibrated as ``run`` calibrates simulated slippers, drives two VRChat sinks at once,
one per mode, over real UDP on loopback. Every datagram is decoded with python-osc (not our
encoder's code) right after the tick that sent it, and stamped with that tick's estimate time.

- No foot tracker moves faster than 5 m/s, and the hip no faster than 2 m/s, between frames.
- A foot the estimate has on the floor stays where it is in the world the avatar walks in: as
  sent, in travel mode (the trackers carry the travel); in input mode, as sent plus where the
  /input axes moved and turned the avatar, at ``walk_speed_mps`` per full axis and
  ``turn_speed_dps`` per full LookHorizontal (the config's meaning; what speed VRChat gives an
  axis is the world's, unverified: VRChat cannot run here).
"""

from __future__ import annotations

import itertools
import math
import socket
from collections import defaultdict

from pythonosc.osc_packet import OscPacket

from bridge.core.geometry import rotate_xz
from bridge.protocols.vrchat import MODE_INPUT, MODE_TRAVEL
from bridge.runtime.service import Service
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SimSource

TOP_SPEED = {1: 2.0, 2: 5.0, 3: 5.0}       # m/s: hip, left foot, right foot (issue 31)
SLIDE_PER_STANCE_M = {MODE_TRAVEL: 0.03,   # what a planted foot may drift in one stance ...
                      MODE_INPUT: 0.10}    # ... (input: the axes' dead zone slows the avatar)


class _Avatar:
    """What one mode's receiver saw: tracker positions per frame, and the avatar the axes
    moved (input mode)."""

    def __init__(self, mode: str, sink: VRChatSink) -> None:
        self.mode = mode
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.sink = sink
        self.axes = {"Vertical": 0.0, "Horizontal": 0.0, "LookHorizontal": 0.0}
        self.x = self.z = self.yaw = 0.0
        self.frames: dict[int, list[tuple[float, tuple[float, float, float], bool, tuple]]] = (
            defaultdict(list))

    def advance(self, dt: float) -> None:
        """The avatar VRChat moves with the axes it holds (input mode)."""
        p = self.sink.locomotion.params
        self.yaw += self.axes["LookHorizontal"] * p.turn_speed_dps * dt
        dx, dz = rotate_xz(self.yaw, self.axes["Horizontal"] * p.walk_speed_mps * dt,
                           self.axes["Vertical"] * p.walk_speed_mps * dt)
        self.x += dx
        self.z += dz

    def drain(self, t: float, down: dict[int, bool]) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            for m in (t.message for t in OscPacket(data).messages):
                if m.address.startswith("/input/"):
                    self.axes[m.address[7:]] = float(m.params[0])
                    continue
                parts = m.address.split("/")     # /tracking/trackers/N/position
                if parts[-1] != "position" or not parts[3].isdigit():
                    continue
                n = int(parts[3])
                x, y, z = (float(v) for v in m.params)
                wx, wz = rotate_xz(self.yaw, x, z)
                self.frames[n].append((t, (x, y, z), down.get(n, False),
                                       (self.x + wx, self.z + wz)))


def test_every_tracker_moves_like_a_body_on_the_wire_in_both_modes():
    avatars = []
    for mode in (MODE_INPUT, MODE_TRAVEL):
        sink = VRChatSink("127.0.0.1", 9, mode=mode)
        avatars.append(_Avatar(mode, sink))
        sink.retarget("127.0.0.1", avatars[-1].sock.getsockname()[1])
    src = SimSource("tour", paced=False)
    svc = Service(src, [a.sink for a in avatars], calibration=src.first_run_calibration())
    ticks, last_t = 0, None
    try:
        while svc.tick():
            rig = svc.stats.last_rig
            if rig is None:
                continue
            ticks += 1
            for a in avatars:
                if last_t is not None:
                    a.advance(rig.t_s - last_t)
                a.drain(rig.t_s, {2: rig.contact_l, 3: rig.contact_r})
            last_t = rig.t_s
    finally:
        svc.close()
        for a in avatars:
            a.sock.close()
    turned = sum(abs(a.yaw) for a in avatars)
    assert turned > 90.0, "the tour turned: the check covers turns"
    for a in avatars:
        assert len(a.frames[2]) == ticks, f"{a.mode}: a frame was not stamped with its tick"
        for n, rows in a.frames.items():
            worst = max(math.dist(p0, p1) / (t1 - t0)
                        for (t0, p0, _, _), (t1, p1, _, _) in itertools.pairwise(rows) if t1 > t0)
            assert worst <= TOP_SPEED[n], f"{a.mode}: tracker {n} moved at {worst:.2f} m/s"
            if n == 1:
                continue
            slid, most = 0.0, 0.0
            for (_, _, d0, w0), (_, _, d1, w1) in itertools.pairwise(rows):
                slid = slid + math.dist(w0, w1) if d0 and d1 else 0.0
                most = max(most, slid)
            assert most <= SLIDE_PER_STANCE_M[a.mode], (
                f"{a.mode}: foot tracker {n} slid {most:.3f} m in one stance")


def test_a_stride_placed_at_once_is_walked_and_the_other_foot_stays_planted():
    # the paper's swing: the right foot placed 0.8 m ahead in the frame it lifts (eqs 8-11),
    # the travel (the feet's midpoint) jumping with it; a NaN frame and a time step back after
    import math as m

    from bridge.core.geometry import Pose
    from bridge.estimator.in_place import InPlaceFeet

    shown = InPlaceFeet(0.1)
    waist = Pose.from_yaw(0.0, 0.9, 0.0, 0.0)
    left = Pose.from_yaw(-0.1, 0.0, 0.0, 0.0)
    frames = []
    for k in range(200):
        t = k * 0.01
        up = 20 <= k < 60
        z = 0.8 if k >= 20 else 0.0
        right = Pose.from_yaw(0.1, 0.1 if up else 0.0, z, 0.0)
        frames.append(shown.update(t, 0.0, 0.0, z / 2, waist, right, left, not up, True))
    for a, b in itertools.pairwise(frames):
        for part in ("rfoot", "lfoot"):
            step = m.dist(getattr(a, part).position, getattr(b, part).position)
            assert step <= 4.5 * 0.01 + 1e-9                           # on the wire (input)
            world = m.dist(a.body.compose(getattr(a, part)).position,
                           b.body.compose(getattr(b, part)).position)
            assert world <= 4.5 * 0.01 + 1e-9                          # travelled
        assert m.dist(a.body.compose(a.lfoot).position,
                      b.body.compose(b.lfoot).position) < 1e-9          # planted
        assert m.dist(a.body.position, b.body.position) <= 1.8 * 0.01 + 1e-9
    end = frames[-1]
    # it stepped as far as a foot reaches ahead of the body (which followed the midpoint)
    assert end.body.compose(end.rfoot).position[2] > 0.4
    bad = Pose((m.nan, 0.0, 0.0))
    assert shown.update(2.0, 0.0, 0.0, 0.4, waist, bad, left, True, True) is end
    back = shown.update(0.5, 0.0, 0.0, 0.4, waist, frames[-1].rfoot, left, True, True)
    assert all(map(m.isfinite, back.rfoot.position))
