"""The service tick: sinks isolated from each other, bad frames counted, baseline first."""

import math

import pytest

from bridge.core.errors import CalibrationError
from bridge.core.frames import LoadFrame
from bridge.runtime.service import Service
from bridge.sinks.base import Sink
from bridge.sources.base import IteratorSource
from bridge.sources.sim import SimSource


class Collect(Sink):
    name = "collect"

    def __init__(self, rate_hz=None):
        super().__init__(rate_hz)
        self.ticks = []
        self.closed = False

    def _write(self, tick):
        self.ticks.append(tick)

    def close(self):
        self.closed = True


class Broken(Sink):
    name = "broken"

    def _write(self, tick):
        raise OSError("receiver unreachable")


def test_a_failing_sink_does_not_stop_the_others(caplog):
    good, bad = Collect(), Broken()
    svc = Service(SimSource("walk_forward", seconds=4, paced=False), [bad, good])
    svc.run()
    n = round((2.5 + 4.0) * 100)   # the scenario's standing lead-in, then 4 s of walking
    assert len(good.ticks) == n and good.closed
    assert bad.errors == n and "receiver unreachable" in bad.last_error
    # logged, but throttled: not once per tick
    logged = [r for r in caplog.records if "receiver unreachable" in r.getMessage()]
    assert 1 <= len(logged) <= 2


def test_the_estimate_starts_after_a_standing_baseline():
    sink = Collect()
    svc = Service(SimSource("walk_forward", seconds=5, paced=False), [sink])
    svc.run()
    first = next(i for i, t in enumerate(sink.ticks) if t.rig is not None)
    assert sink.ticks[first].t_s == pytest.approx(2.0, abs=0.015)
    assert sink.ticks[-1].rig.travel.position[2] > 1.0


def test_no_baseline_until_someone_stands_on_the_slippers():
    src = SimSource("stand", seconds=10, paced=False)
    src.set_activity("empty")
    sink = Collect()
    svc = Service(src, [sink])
    for _ in range(500):   # the user steps off, then the slippers lie empty
        svc.tick()
    assert not svc.ready and "plausible" in svc.baseline.problem
    # the user steps on: the window that sees the load arrive is rejected as not still
    src.set_activity("stand")
    svc.run()
    assert svc.ready and sum(svc.calibration.standing_kg) == pytest.approx(70.0, rel=0.05)


def test_bad_frames_are_counted_and_skipped():
    n = 300
    nan_at = {i for i in range(n) if i % 50 == 7}       # a NaN cell
    short_at = {i for i in range(n) if i % 60 == 9}     # five values instead of eight

    def frames():
        for i in range(n):
            v = [8.75] * 8
            if i in nan_at:
                v[2] = math.nan
            yield LoadFrame(i * 0.01, tuple(v if i not in short_at else v[:5]), seq=i)

    src = IteratorSource("test://", frames(), paced=False)
    sink = Collect()
    Service(src, [sink]).run()
    bad = len(nan_at | short_at)
    assert bad == 11 and src.bad_frames == bad
    assert len(sink.ticks) == n - bad


def test_sink_rate_limit_follows_source_time():
    sink = Collect(rate_hz=25)
    Service(SimSource("stand", seconds=4, paced=False), [sink]).run()
    assert len(sink.ticks) == pytest.approx(100, abs=2)


def test_raw_counts_need_a_tare():
    with pytest.raises(CalibrationError, match=r"raw HX711 codes.*calibrate"):
        Service(SimSource("stand", units="counts", paced=False))
