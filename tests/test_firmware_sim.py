"""Firmware in the loop: the real compiled firmware runs in simavr under our harness, which
emulates the eight HX711 chips on its pins and checks their timing; the real serial source reads
the firmware's UART through a pty and every value is checked end to end.

The simulation runs faster than real time, so these tests count frames, not seconds."""

from __future__ import annotations

import itertools
import re
import signal
import subprocess
import time

import pytest

from bridge.sources import open_source
from tests.helpers import free_udp_port, read_n, wait_for

SIM_LIMIT_S = "60"   # simulated seconds; the tests stop the harness long before


class Harness:
    def __init__(self, binary, elf, *args):
        self.p = subprocess.Popen([str(binary), str(elf), "--seconds", SIM_LIMIT_S, *args],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        line = self.p.stderr.readline()
        m = re.match(r"PTY (\S+)", line)
        assert m, f"harness did not report its pty: {line!r}"
        self.pty = m.group(1)

    def stop(self) -> dict[str, float]:
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        _, err = self.p.communicate(timeout=30)
        m = re.search(r"SUMMARY (.*)", err)
        assert m, err
        return {k: float(v) for k, v in (kv.split("=") for kv in m.group(1).split())}


@pytest.fixture
def sim(harness_binary, firmware_elf):
    started = []

    def start(*args):
        h = Harness(harness_binary, firmware_elf, *args)
        started.append(h)
        return h

    yield start
    for h in started:
        if h.p.poll() is None:
            h.stop()


def read_frames(src, n, timeout_s=60.0):
    return read_n(src, n, timeout_s, poll_s=0.5)


def conversion_index(f, k: int = 0) -> int:
    return int(f.values[k]) + 4_000_000 - k * 1_000_000


def check_values(frames) -> None:
    """Every reading not flagged as a fault is the right channel's, and no older than the one
    before it: a misaligned or mixed-up value would fail the channel check."""
    last = [-1] * 8
    for f in frames:
        for k in range(8):
            if f.status & (1 << k):
                continue
            q, r = divmod(int(f.values[k]) + 4_000_000, 1_000_000)
            assert q == k, f"seq {f.seq}: channel {k} reads {f.values[k]}, not its own value"
            assert r >= last[k], f"seq {f.seq}: channel {k} went back from {last[k]} to {r}"
            last[k] = r


def test_every_value_arrives_intact_and_the_timing_is_right(sim):
    h = sim()
    src = open_source(f"serial://{h.pty}")
    try:
        frames = read_frames(src, 400)
        assert len(frames) == 400
        check_values(frames)
        assert all(f.status & 0xFF == 0 for f in frames[2:])   # no faults once running
        # the slowest chip paces the reads: it is read at every conversion; the fastest chip
        # (1.75 % quicker) now and then converts twice between reads, and one is skipped
        slowest = [conversion_index(f, 7) for f in frames]
        assert all(b - a == 1 for a, b in itertools.pairwise(slowest))
        fastest = [conversion_index(f, 0) for f in frames]
        steps = [b - a for a, b in itertools.pairwise(fastest)]
        assert set(steps) <= {1, 2} and steps.count(2) <= 10
        seqs = [f.seq for f in frames]
        assert all((b - a) & 0xFFFF == 1 for a, b in itertools.pairwise(seqs))
        assert src.identity is not None
        assert (src.identity.firmware, src.identity.rate_hz, src.identity.channels) == (
            "1.0.0", 80, 8)
        st = src.decoder.stats
        assert st.crc_errors == 0 and src.sample_clock.dropped == 0
    finally:
        src.close()
    s = h.stop()
    # HX711 timing as the emulated chips saw it: SCK high >= 0.2 us and < 50 us, SCK low
    # >= 0.2 us, 25 pulses a read; RATE driven high (80 samples/s); 250000 baud exactly
    assert s["short_high"] == 0 and s["long_high"] == 0 and s["short_low"] == 0
    assert s["sck_high_min"] >= 4 and s["sck_high_max"] < 800
    assert s["reads"] >= 400 and s["bad_reads"] == 0
    assert s["slow_conversions"] == 0
    assert (s["ubrr"], s["u2x"], s["baud"]) == (7, 1, 250000)


def test_a_channel_that_stops_reporting_is_flagged_and_does_not_stall(sim):
    h = sim("--dead", "3@50")
    src = open_source(f"serial://{h.pty}")
    try:
        frames = read_frames(src, 200)
        assert len(frames) == 200
        late = [f for f in frames if conversion_index(f, 7) > 60]
        assert late and all(f.status & 0xFF == 1 << 3 for f in late)
        # its last good value is held, the other channels go on counting
        assert len({f.values[3] for f in late}) == 1
        check_values(frames)
        assert conversion_index(late[-1], 7) - conversion_index(late[0], 7) == len(late) - 1
        assert "L3 (right toe-left)" in src.status()
    finally:
        src.close()
    s = h.stop()
    assert s["bad_reads"] == 0 and s["short_high"] == 0


def test_corrupted_bytes_on_the_line_are_caught(sim):
    h = sim("--corrupt-every", "101")
    src = open_source(f"serial://{h.pty}")
    try:
        frames = read_frames(src, 300)
        assert len(frames) == 300
        check_values(frames)     # nothing corrupted gets through the CRC
        st = src.decoder.stats
        assert st.crc_errors + st.bad_lengths > 5
        assert src.sample_clock.dropped > 5              # the lost frames are counted as gaps
        assert "CRC errors" in src.status() and "dropped" in src.status()
    finally:
        src.close()
    s = h.stop()
    assert s["corrupted"] > 0


def test_a_contact_that_comes_and_goes_never_gives_a_wrong_value(sim):
    """Channel 5 misses 3 of every 8 conversions. When it comes back it can become ready in the
    middle of a read and be clocked part of the way; its next reading is then misaligned. The
    firmware flags a channel once more after any frame without a reading, so such a value is
    never reported as good."""
    h = sim("--flaky", "5")
    src = open_source(f"serial://{h.pty}")
    try:
        frames = read_frames(src, 800)
        assert len(frames) == 800
        check_values(frames)
        flagged = sum(1 for f in frames if f.status & (1 << 5))
        assert 0.2 * len(frames) < flagged < 0.9 * len(frames)
    finally:
        src.close()
    h.stop()


def test_a_chip_ready_in_the_middle_of_a_read_is_never_reported_good(sim):
    """The worst case behind that rule: channel 5 only ever becomes ready at the 10th pulse of
    a read, so it is always clocked part of the way and then read misaligned. (Firmware without
    the extra flag reported about a fifth of such readings as good.)"""
    h = sim("--mid-read", "5")
    src = open_source(f"serial://{h.pty}")
    try:
        frames = read_frames(src, 300)
        assert len(frames) == 300
        check_values(frames)
        assert all(f.status & (1 << 5) for f in frames)
        assert "L5 (left heel-right)" in src.status()
    finally:
        src.close()
    h.stop()


def test_with_every_channel_unplugged_the_device_keeps_to_its_rate(harness_binary,
                                                                   firmware_elf):
    """All DOUT lines stuck high (the slipper cable pulled out): the firmware must not flood
    the line; frames go on at about 80 a second of simulated time, all flagged."""
    p = subprocess.Popen([str(harness_binary), str(firmware_elf), "--seconds", "2",
                          "--dead", "all@0"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    pty = re.match(r"PTY (\S+)", p.stderr.readline()).group(1)
    src = open_source(f"serial://{pty}")
    frames = []
    try:
        # until the harness ends (it reports its simulated time then), and what is left in
        # the line after it; not to a fixed timeout (30 s of waiting for nothing)
        deadline = time.monotonic() + 30
        while p.poll() is None and time.monotonic() < deadline:
            f = src.read(0.2)
            if f is not None:
                frames.append(f)
        frames += read_frames(src, 10_000, timeout_s=0.5)
    finally:
        src.close()
    _, err = p.communicate(timeout=30)
    sim_s = float(re.search(r"sim_s=([\d.]+)", err).group(1))
    rate = len(frames) / sim_s
    assert 60 < rate < 90, f"{len(frames)} frames in {sim_s} s of simulated time"
    assert all(f.status & 0xFF == 0xFF for f in frames[3:])


def test_ports_command_identifies_the_firmware(sim):
    import sys

    h = sim()
    r = subprocess.run([sys.executable, "-m", "bridge", "ports", h.pty], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "slippers: firmware 1.0.0, protocol 1, 80 samples/s, 8 channels, ATmega328P" in r.stdout
    r = subprocess.run([sys.executable, "-m", "bridge", "ports", "loop://"], capture_output=True,
                       text=True, timeout=60)
    assert "no answer (not slippers)" in r.stdout


def test_firmware_to_vrchat_through_the_whole_bridge(sim, tmp_path):
    """The real firmware -> pty -> serial source -> calibration -> estimator -> VRChat sink ->
    the mock VRChat, through the command line a user runs."""
    import json
    import sys

    from bridge.devtools.mock_vrchat import MockVRChat

    # a calibration that makes the harness's codes read as a 70 kg user standing still:
    # code k = k * 1e6 - 4e6 + n, so offset_k = code - 8.75 kg / scale
    scale = 1e-4
    cal = {"format": "slipper-bridge-calibration", "version": 1,
           "standing_kg": [8.75] * 8, "twist_right_kg": [3.5, 3.5],
           "twist_left_kg": [-3.5, -3.5], "scale_kg_per_count": [scale] * 8,
           "offset_counts": [k * 1_000_000 - 4_000_000 - 8.75 / scale for k in range(8)]}
    cal_path = tmp_path / "cal.json"
    cal_path.write_text(json.dumps(cal))
    h = sim()
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        r = subprocess.run([sys.executable, "-m", "bridge", "run", "--source",
                            f"serial://{h.pty}", "--calibration", str(cal_path), "--vrchat",
                            f"127.0.0.1:{mock.port}", "--no-oscquery", "--seconds", "3",
                            "--vrchat-listen", str(free_udp_port())],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert "streaming" in r.stdout and "feet R:down L:down" in r.stdout
        wait_for(lambda: len(mock.values("/tracking/trackers/1/position")) > 100, 10,
                 "VRChat to receive the hip tracker")
        assert mock.invalid == 0 and mock.stats["/tracking/trackers/1/position"].count > 100
        hip = mock.last("/tracking/trackers/1/position")
        assert hip[1] == pytest.approx(0.9, abs=0.05)       # standing still: hip at 0.9 m
        assert mock.last("/input/Vertical") == (0.0,)
