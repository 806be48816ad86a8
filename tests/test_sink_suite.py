"""One behaviour suite for every sink, over real UDP on loopback: addresses and types, units,
rates, shutdown and NaN handling. Each subclass says what its sink should look like, and names
its output in the registry (bridge/sinks/registry.py): an output without a suite fails
``test_every_output_runs_the_suite``."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import ClassVar

import pytest

from bridge.core.calibration import Calibration
from bridge.core.frames import LoadFrame
from bridge.core.geometry import Pose
from bridge.estimator import create_estimator
from bridge.runtime.service import Service
from bridge.sinks.base import Tick
from bridge.sources.sim import SimSource
from tests.helpers import baseline_ticks, sim_frame_count
from tests.osc_capture import OscCapture

SECONDS = 2.0        # of walking, after the 2.5 s lead-in
SPEED = 4.0          # paced, 4x real time: fast, and no burst overflows the receiver


class SinkSuite:
    """Subclasses set ``kind`` (the output's name in the registry), ``make`` (a sink sending to
    127.0.0.1:port) and the expectations."""

    kind: ClassVar[str] = ""

    expected: ClassVar[dict[str, str]] = {}   # address -> OSC type tag (no comma)
    rate_hz: float | None = None         # None: one bundle per estimated tick

    def make(self, port: int, **kw):
        """The sink, sending to ``port``; ``kw``: its constructor's keywords (``clock``)."""
        raise NotImplementedError

    def hip_position(self, cap: OscCapture) -> list[tuple[float, float, float]]:
        raise NotImplementedError

    def check_shutdown(self, cap: OscCapture, before: int) -> None:
        """What must (or must not) arrive after close()."""
        assert len(cap.messages) == before, "nothing may be sent after close"

    # -- the suite ------------------------------------------------------------------------------
    @pytest.fixture
    def run(self):
        with OscCapture() as cap:
            sink = self.make(cap.port)
            src = SimSource("walk_forward", seconds=SECONDS, paced=True, speed=SPEED)
            svc = Service(src, [sink])
            while svc.tick():
                pass
            cap.settle()
            before = len(cap.messages)
            self.bundles_before_close = cap.bundles
            svc.close()
            cap.settle()
            yield cap, sink, svc, before

    def test_addresses_and_types(self, run):
        cap, _, _, _ = run
        got = {}
        for _, address, tag, _args in cap.messages:
            got.setdefault(address, set()).add(tag)
        for address, tag in self.expected.items():
            assert address in got, f"{address} never sent"
            assert got[address] == {tag}, f"{address}: {got[address]} instead of {tag}"

    in_place = True     # the hip stays over the user's real place while walking forward

    def test_units_are_metres_in_unity_axes(self, run):
        cap, _, _, _ = run
        hips = self.hip_position(cap)
        assert hips
        ys = sorted(p[1] for p in hips)
        assert ys[len(ys) // 2] == pytest.approx(0.90, abs=0.05)      # hip height, metres
        if self.in_place:
            assert max(abs(p[0]) for p in hips) < 0.2
            assert max(abs(p[2]) for p in hips) < 0.3        # 1.6 m of walking taken out

    def test_rate(self, run):
        _, sink, svc, _ = run
        frames = svc.stats.frames                        # 100 Hz of source time
        assert frames == sim_frame_count("walk_forward", SECONDS)
        estimated = frames - baseline_ticks()            # the baseline takes 2 s
        if self.rate_hz is None:                         # every tick
            assert sink.written == frames
            expected_bundles = estimated
        else:                                            # rate-limited on source time
            assert sink.written == pytest.approx(frames / 100 * self.rate_hz, rel=0.05)
            expected_bundles = estimated / 100 * self.rate_hz
        # one bundle per tick that had an estimate, received over loopback
        assert self.bundles_before_close == pytest.approx(expected_bundles, rel=0.05)

    def test_shutdown(self, run):
        cap, _, _, before = run
        self.check_shutdown(cap, before)

    def test_nan_is_never_sent(self):
        with OscCapture() as cap:
            sink = self.make(cap.port)
            est = create_estimator(Calibration.from_standing([8.75] * 8))
            frame = LoadFrame(0.0, (8.75,) * 8)
            good = est.step([8.75] * 8, 0.0)
            # the world poses, and the shown body's a tracker sink reads (in_place.py)
            bad = replace(est.step([8.75] * 8, 0.01), waist=Pose((math.nan, 0.9, 0.0)),
                          lfoot=Pose((0.0, math.inf, 0.0)),
                          travel=Pose((math.nan, 0.0, 0.0)),
                          waist_in_place=Pose((math.nan, 0.9, 0.0)),
                          lfoot_in_place=Pose((0.0, math.inf, 0.0)),
                          body=Pose((math.nan, 0.0, 0.0)))
            for i, rig in enumerate((good, bad, bad, good)):
                sink.write(Tick(i * 0.1, frame, frame.values, rig, i * 0.1))
            sink.close()
            cap.settle()
            floats = [a for m in cap.messages for a in m[3] if isinstance(a, float)]
            assert floats and all(math.isfinite(a) for a in floats)

    def test_a_receiver_that_is_down_never_stops_the_service(self):
        # nobody listens: Linux answers each datagram with ICMP port unreachable, and the next
        # send on the connected socket raises ConnectionRefusedError (Windows: a reset)
        from bridge.sinks.base import HEALTH_NO_RECEIVER
        from tests.helpers import closed_udp_port

        sink = self.make(closed_udp_port())
        svc = Service(SimSource("walk_forward", seconds=2.0, paced=False), [sink])
        svc.run()                                   # closing (shutdown messages) included
        assert svc.stats.frames == sim_frame_count("walk_forward", 2.0)   # every frame ticked
        # nobody listening is where a user starts, not an error: counted apart, said once
        assert sink.refused > 0 and sink.errors == 0 and sink.last_error_refused
        assert sink.health() == HEALTH_NO_RECEIVER

    def test_a_quiet_spell_is_not_a_receiver_and_a_receiver_is(self):
        """Issue 32: the health went back to "ok" 3 s after the last refusal, whenever the sink
        had nothing to send (VRChat's flipped every 30 s with nobody listening). Now only
        datagrams that go out unrefused say a receiver is back. The service's clock (which
        its sinks read) is the test's; the sockets are real."""
        from bridge.sinks.base import HEALTH_NO_RECEIVER, HEALTH_OK
        from tests.helpers import closed_udp_port

        port = closed_udp_port()
        now = [0.0]
        sink = self.make(port)
        svc = Service(SimSource("walk_forward", seconds=3.0, paced=False), [sink],
                      clock=lambda: now[0])
        try:
            while svc.tick() and not sink.refused:
                pass
            assert sink.refused and sink.health() == HEALTH_NO_RECEIVER
            now[0] += 10.0                      # nothing sent for 10 s: nothing learned
            assert sink.health() == HEALTH_NO_RECEIVER
            with OscCapture(port) as cap:       # a receiver starts on that port
                sent = sink.datagrams_sent()
                while svc.tick() and sink.datagrams_sent() < sent + 20:
                    pass
                assert sink.datagrams_sent() >= sent + 20 and cap.port == port
                now[0] += 10.0
                assert sink.health() == HEALTH_OK
        finally:
            svc.close()


class TestVRChatSink(SinkSuite):
    kind = "vrchat"
    expected = {"/tracking/trackers/1/position": "fff", "/tracking/trackers/1/rotation": "fff",
                "/tracking/trackers/2/position": "fff", "/tracking/trackers/3/position": "fff",
                "/tracking/trackers/head/position": "fff", "/input/Vertical": "f"}

    def make(self, port, **kw):
        from bridge.sinks.vrchat_osc import VRChatSink

        return VRChatSink("127.0.0.1", port, **kw)

    def hip_position(self, cap):
        return cap.values("/tracking/trackers/1/position")

    def check_shutdown(self, cap, before):
        after = [m for m in cap.messages[before:]]
        assert after and all(m[1].startswith("/input/") and m[3] == (0.0,) for m in after)


class TestVMTSink(SinkSuite):
    kind = "vmt"
    expected = {"/VMT/Room/Unity": "iiffffffff"}   # index, enable, timeoffset, xyz, quaternion

    def make(self, port, **kw):
        from bridge.sinks.steamvr_driver_shim import VMTSink

        return VMTSink("127.0.0.1", port, listen_port=None, **kw)

    def hip_position(self, cap):
        return [m[3:6] for m in cap.where("/VMT/Room/Unity", 0) if m[1] == 1]

    def check_shutdown(self, cap, before):
        after = cap.messages[before:]
        disabled = {m[3][0] for m in after if m[1] == "/VMT/Room/Unity" and m[3][1] == 0}
        assert disabled == {0, 1, 2}, "every tracker driven must be disabled (enable 0)"
        assert all(m[3][1] == 0 for m in after)


class TestVMCPerformerSink(SinkSuite):
    kind = "vmc"
    expected = {"/VMC/Ext/Tra/Pos": "sfffffff", "/VMC/Ext/T": "f"}
    rate_hz = 60.0

    def make(self, port, **kw):
        from bridge.sinks.vmc import VMCSink

        return VMCSink("127.0.0.1", port, target="performer", **kw)

    def hip_position(self, cap):
        return [m[1:4] for m in cap.where("/VMC/Ext/Tra/Pos", "slipper-hip")]


class TestVMCMarionetteSink(SinkSuite):
    kind = "vmc"
    in_place = True     # the hips are local to the root, which carries the travel
    expected = {"/VMC/Ext/Root/Pos": "sfffffff", "/VMC/Ext/Bone/Pos": "sfffffff",
                "/VMC/Ext/OK": "i", "/VMC/Ext/T": "f"}
    rate_hz = 60.0

    def make(self, port, **kw):
        from bridge.sinks.vmc import VMCSink

        return VMCSink("127.0.0.1", port, target="marionette", **kw)

    def hip_position(self, cap):
        return [m[1:4] for m in cap.where("/VMC/Ext/Bone/Pos", "Hips")]


class TestOscEndpointSink(SinkSuite):
    kind = "endpoint"
    expected = {"/avatar/parameters/HipY": "f", "/avatar/parameters/LeftFootDown": "T",
                "/input/Vertical": "f"}
    rate_hz = 30.0

    def make(self, port, **kw):
        from bridge.sinks.osc_endpoints import EndpointSpec, OscEndpointSink, ValueSpec

        spec = EndpointSpec("test", "127.0.0.1", port, (
            ValueSpec("/avatar/parameters/HipY", "waist.y"),
            ValueSpec("/avatar/parameters/LeftFootDown", "contact_l", "bool"),
            ValueSpec("/input/Vertical", "axes.vertical", min=-1.0, max=1.0),
        ), rate_hz=30.0)
        return OscEndpointSink(spec, **kw)

    def hip_position(self, cap):
        return [(0.0, v[0], 0.0) for v in cap.values("/avatar/parameters/HipY")]

    def check_shutdown(self, cap, before):
        after = cap.messages[before:]
        # the movement axis comes to rest at 0 (it latches in receivers); nothing else is sent
        assert after and all(m[1] == "/input/Vertical" and m[3] == (0.0,) for m in after)

    def test_addresses_and_types(self, run):
        cap, _, _, _ = run
        tags = {m[2] for m in cap.messages if m[1] == "/avatar/parameters/LeftFootDown"}
        assert tags <= {"T", "F"} and tags          # a bool is OSC True/False
        assert {m[2] for m in cap.messages if m[1] == "/avatar/parameters/HipY"} == {"f"}
        assert max(v[0] for v in cap.values("/input/Vertical")) > 0.1


class TestExampleSink(SinkSuite):
    """The worked example of docs/architecture.md (tests/example_sink.py), installed only by
    tests/test_architecture.py: a new output runs this suite like the others."""

    kind = "example"
    expected = {"/example/hip": "fff", "/example/left_foot": "fff", "/example/right_foot": "fff"}

    def make(self, port, **kw):
        from tests.example_sink import ExampleSink

        return ExampleSink("127.0.0.1", port, **kw)

    def hip_position(self, cap):
        return cap.values("/example/hip")


def test_every_output_runs_the_suite_and_has_its_docs_page():
    from pathlib import Path

    from bridge.sinks.registry import sink_kinds

    covered = {cls.kind for cls in SinkSuite.__subclasses__()}
    missing = set(sink_kinds()) - covered
    assert not missing, f"outputs without a SinkSuite subclass here: {sorted(missing)}"
    root = Path(__file__).resolve().parents[1]
    for name, kind in sink_kinds().items():
        page = root / kind.doc
        assert kind.doc and page.is_file(), f"{name}: no docs page"
        assert f"sinks.{name}" in page.read_text(encoding="utf-8"), (
            f"{kind.doc} does not name [sinks.{name}]")


def test_a_sink_nobody_watches_keeps_its_memory_bounded():
    """The output-rate window is trimmed as frames are written, not only when a status line
    reads it: an unwatched run grew by 32 bytes a write (46 MB an hour with four sinks)."""
    from bridge.sinks.base import RATE_WINDOW_S, Sink

    class Null(Sink):
        name = "null"

        def _write(self, tick) -> None:
            pass

    now = [0.0]
    sink = Null(clock=lambda: now[0])
    frame = LoadFrame(0.0, (8.75,) * 8)
    for k in range(20000):                     # 200 s at 100 frames/s
        now[0] = k * 0.01
        sink.write(Tick(now[0], frame, frame.values, None, now[0]))
    assert sink.written == 20000
    assert len(sink._out_times) <= RATE_WINDOW_S / 0.01 + 1
    assert sink.rate_out_hz == pytest.approx(100.0, abs=1.0)


def test_a_tick_computes_each_body_form_once_and_keeps_them_apart():
    """Tick.body, trackers and room_trackers are computed once per tick and shared by the
    sinks; a foot tracker height of 0.0 or 1.0 m (0.0 == False, 1.0 == True as keys) is never
    taken for another form."""
    from bridge.sinks.common import BodyPoses

    est = create_estimator(Calibration.from_standing([8.75] * 8))
    rig = est.step([8.75] * 8, 0.0)
    frame = LoadFrame(0.0, (8.75,) * 8)
    tick = Tick(0.0, frame, frame.values, rig, 0.0, anchor=Pose((1.0, 0.0, 2.0)))
    low, high = tick.trackers(0.0), tick.room_trackers(1.0)
    assert isinstance(tick.body, BodyPoses) and isinstance(tick.travelled_body, BodyPoses)
    assert tick.trackers(0.0) is low and tick.room_trackers(1.0) is high     # computed once
    assert low is not None and high is not None
    assert low["left_foot"].position[1] == pytest.approx(tick.body.left_foot.position[1])
    assert high["left_foot"].position[1] == pytest.approx(low["left_foot"].position[1] + 1.0)
    assert high["hip"].position[0] == pytest.approx(low["hip"].position[0] + 1.0)  # the anchor
    none = Tick(0.0, frame, frame.values, None, 0.0)
    assert none.body is None and none.trackers(0.08) is None and none.room_trackers(0.08) is None
