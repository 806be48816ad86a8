"""Sample times from the device's counter: USB jitter and bursts removed, gaps and restarts
handled. Time is an argument, so these are exact and fast."""

from __future__ import annotations

import itertools
import random
import statistics

import pytest

from bridge.sources.sample_clock import SampleClock

TRUE_HZ = 80.6          # an HX711's own oscillator, not quite the nominal 80


@pytest.mark.parametrize(("base_s", "jitter_s"), [(0.002, 0.004), (0.010, 0.012)],
                         ids=["USB", "Bluetooth"])
def test_arrival_jitter_is_removed(base_s, jitter_s):
    # USB: 2 ms + ~4 ms of jitter; an HC-05 Bluetooth serial link: 10 ms + ~12 ms
    rng = random.Random(1)
    clock = SampleClock(80.0)
    errors, raw = [], []
    for i in range(4000):
        t = 10.0 + i / TRUE_HZ
        arrival = t + base_s + rng.expovariate(1 / jitter_s)
        est = clock.update(i & 0xFFFF, arrival)
        if i > 500:
            errors.append(est - (t + base_s))
            raw.append(arrival - (t + base_s))
    assert statistics.pstdev(raw) > 0.75 * jitter_s
    assert statistics.pstdev(errors) < statistics.pstdev(raw) / 10   # 10x steadier
    assert clock.period_s == pytest.approx(1 / TRUE_HZ, rel=1e-3)
    assert clock.period_s == pytest.approx(1 / TRUE_HZ, rel=1e-3)


def _usb(rng: random.Random, t: float) -> float:
    return (int(t / 0.016) + 1) * 0.016                 # a 16 ms latency timer


class _Bluetooth:
    """An HC-05/HC-06 serial-over-Bluetooth link (docs/hardware.md): data leaves at the
    next connection event (every 15 ms) after a radio latency of 10 ms plus an exponential
    ~12 ms, and about every 3 s a retransmission holds everything for 150 ms."""

    def __init__(self) -> None:
        self.stall_until = -1.0
        self.last = -1.0

    def __call__(self, rng: random.Random, t: float) -> float:
        a = (int((t + 0.010 + rng.expovariate(1 / 0.012)) / 0.015) + 1) * 0.015
        if rng.random() < 1 / 240:
            self.stall_until = a + 0.150
        a = max(a, self.stall_until, self.last)          # a serial link keeps the order
        self.last = a
        return a


@pytest.mark.parametrize(("link", "hz"), [(_usb, 80.0), (_Bluetooth(), TRUE_HZ)],
                         ids=["USB", "Bluetooth"])
def test_link_bursts_become_even_spacing(link, hz):
    rng = random.Random(3)
    clock = SampleClock(80.0)
    times, arrivals = [], []
    for i in range(4000):
        t = i / hz
        arrivals.append(link(rng, t))
        times.append(clock.update(i & 0xFFFF, arrivals[-1]))
    gaps = [b - a for a, b in itertools.pairwise(times[500:])]
    came = [b - a for a, b in itertools.pairwise(arrivals[500:])]
    assert max(came) - min(came) >= 0.015              # the link delivers in bursts ...
    # ... the estimates are one sample period apart, rarely off by more than 0.1 ms
    steady = sorted(abs(g - 1 / hz) for g in gaps)
    assert steady[int(0.99 * len(steady))] < 0.0001
    assert max(steady) < (0.001 if link is _usb else 0.010)   # a 150 ms stall: < 10 ms
    assert clock.period_s == pytest.approx(1 / hz, rel=5e-3)
    assert clock.dropped == 0 and clock.restarts == 0
    assert all(b > a for a, b in itertools.pairwise(times))


def test_wrap_gaps_restarts_and_repeats():
    clock = SampleClock(80.0)
    t = 0.0
    seqs = [65530, 65531, 65532, 65533, 65534, 65535, 0, 1, 2]   # wraps: one stream
    for s in seqs:
        t += 0.0125
        clock.update(s, t)
    assert clock.dropped == 0 and clock.restarts == 0
    t1 = clock.update(6, t + 4 * 0.0125)                         # 3, 4, 5 lost
    assert clock.dropped == 3
    assert clock.update(6, t + 5 * 0.0125) is None               # the same frame again
    before = t1
    after = clock.update(0, t + 10.0, boot=True)                 # the device restarted
    assert clock.restarts == 1 and after > before
    later = clock.update(1, t + 10.0125)
    assert later == pytest.approx(after + 0.0125, abs=1e-4)
    clock.update(60000, t + 10.025)                              # a jump back: a restart too
    assert clock.restarts == 2


def test_times_never_go_backwards():
    rng = random.Random(4)
    clock = SampleClock(80.0)
    last = float("-inf")
    for i in range(2000):
        arrival = i / 80.0 + rng.uniform(0, 0.03)
        t = clock.update(i & 0xFFFF, arrival)
        assert t > last
        last = t
