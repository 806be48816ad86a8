"""The serial source on real ptys: a fake device streams frames; unplug and replug it."""

from __future__ import annotations

import itertools
import time

import pytest

from bridge.core.errors import ConfigError
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.runtime.service import Service
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources import open_source
from bridge.sources.slipper_serial import STATE_LOST, STATE_STREAMING
from tests.fake_slippers import FakeSlippers, pattern
from tests.helpers import read_n, wait_for


@pytest.fixture
def device(tmp_path):
    dev = FakeSlippers(tmp_path / "ttySLIPPERS").start()
    yield dev
    dev.stop()



def test_frames_arrive_as_raw_codes_with_steady_times(device):
    src = open_source(f"serial://{device.link}")
    try:
        frames = read_n(src, 80)
        assert len(frames) == 80 and src.unit == "counts"
        for f in frames:
            assert f.values == tuple(float(pattern(k, f.seq)) for k in range(8))
        # times come from the sequence numbers: 12.5 ms apart within a fraction of a ms
        gaps = [b.t_s - a.t_s for a, b in itertools.pairwise(frames[40:])]
        assert max(abs(g - 0.0125) for g in gaps) < 0.002
        assert src.identity is not None and src.identity.rate_hz == 80
        assert device.identify_requests >= 1
        assert src.state == STATE_STREAMING and "streaming" in src.status()
    finally:
        src.close()


def test_garbage_is_counted_and_skipped(tmp_path):
    dev = FakeSlippers(tmp_path / "tty", garbage_every=5).start()
    src = open_source(f"serial://{dev.link}")
    try:
        frames = read_n(src, 60)
        assert len(frames) == 60
        assert all(f.values[3] == pattern(3, f.seq) for f in frames)
        assert src.decoder.stats.garbage_bytes > 0 and "garbage bytes" in src.status()
    finally:
        src.close()
        dev.stop()


def test_a_dead_channel_is_named_in_the_status(tmp_path):
    dev = FakeSlippers(tmp_path / "tty", dead_channel=5).start()
    src = open_source(f"serial://{dev.link}")
    try:
        frames = read_n(src, 20)
        assert all(f.status & 0xFF == 1 << 5 for f in frames)
        assert "L5 (left heel-right)" in src.status() and src.channel_faults[5] >= 20
    finally:
        src.close()
        dev.stop()


def test_unplug_and_replug_mid_stream(device):
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        src = open_source(f"serial://{device.link}")
        from bridge.core.calibration import Calibration

        cal = Calibration(standing_kg=(8.75,) * 8, twist_right_kg=(7.0, 7.0),
                          twist_left_kg=(-7.0, -7.0), offset_counts=(-400_000.0,) * 8,
                          scale_kg_per_count=(1e-4,) * 8)
        svc = Service(src, [VRChatSink("127.0.0.1", mock.port)], calibration=cal)

        def run_for(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                svc.tick()

        run_for(1.0)
        before = svc.stats.frames
        assert before > 50
        device.unplug()
        run_for(1.0)                                   # the service keeps ticking
        assert src.state == STATE_LOST and "lost" in src.status()
        assert svc.stats.frames - before < 5
        assert mock.last("/input/Vertical") == (0.0,)  # the idle ticks zeroed the axes
        t_before = svc.stats.last_rig.t_s
        device.plug(restart=True)                      # the device comes back, restarted
        try:
            run_for(2.0)
            assert src.state == STATE_STREAMING and src.reconnects == 1
            assert svc.stats.frames - before > 80
            # a new connection is a new stream (its sequence restarted), but source time goes
            # on: no jump back, no thousands of "dropped" frames
            assert svc.stats.last_rig.t_s > t_before
            assert src.sample_clock.dropped < 5
        finally:
            svc.close()


def test_a_port_that_goes_silent_is_reopened(tmp_path, caplog):
    dev = FakeSlippers(tmp_path / "tty").start()
    src = open_source(f"serial://{dev.link}")
    try:
        assert len(read_n(src, 20)) == 20
        dev.rate_hz = 0.2            # the device hangs: one frame every 5 s
        end = time.monotonic() + 1.6
        while time.monotonic() < end:   # the service keeps asking for frames meanwhile
            src.read(0.1)
        assert src.reconnects >= 1 and "reconnects" in src.status()
        assert any("silent (no valid frame for 1 s)" in r.getMessage() for r in caplog.records)
        dev.rate_hz = 80.0
        assert len(read_n(src, 20, timeout_s=10)) == 20
        assert src.state == STATE_STREAMING and src.reconnects >= 1
    finally:
        src.close()
        dev.stop()


def test_a_missing_port_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match=r"cannot open the serial port .*ports"):
        open_source(f"serial://{tmp_path}/nothing")
    # with wait=1 it waits for the device instead
    src = open_source(f"serial://{tmp_path}/later?wait=1")
    try:
        assert src.read(0.3) is None and src.state == STATE_LOST
    finally:
        src.close()


def test_loop_url_goes_through_serial_for_url():
    src = open_source("loop://")
    try:
        # loop:// echoes what is written: our own identify request comes back, decoded as a
        # frame of a type the host ignores, never as samples
        def echoed() -> bool:
            assert src.read(0.1) is None
            return src.decoder.stats.other_frames >= 1

        wait_for(echoed, 10, "our identify request to come back")
        assert src.decoder.stats.crc_errors == 0
    finally:
        src.close()


def test_the_dropped_count_survives_a_reconnect(device):
    # issue 32: the dropped-frames count started again from 0 at every reconnect
    src = open_source(f"serial://{device.link}")

    def after_a_read(check):
        def pred():
            src.read(0.05)          # the source advances only as it is read, as in a tick
            return check()
        return pred

    try:
        wait_for(after_a_read(lambda: src.state == STATE_STREAMING), 10, "streaming")
        device.skip(7)
        wait_for(after_a_read(lambda: src.dropped_frames >= 7), 10, "the lost frames counted")
        lost = src.dropped_frames
        device.unplug()
        wait_for(after_a_read(lambda: src.state == STATE_LOST), 10, "lost")
        device.plug(restart=True)
        wait_for(after_a_read(lambda: src.reconnects == 1 and src.state == STATE_STREAMING),
                 10, "back")
        import re

        shown = re.search(r"(\d+) dropped", src.status())
        assert src.dropped_frames >= lost and shown and int(shown.group(1)) >= lost, (
            src.status())
    finally:
        src.close()


def test_a_device_not_there_yet_is_waited_for_not_lost(tmp_path, caplog):
    """Issue 32: while waiting (?wait=1) for slippers not plugged in yet, the log said
    "connection lost" of a connection that never was."""
    import logging

    src = open_source(f"serial://{tmp_path / 'ttyNOTYET'}?wait=1")
    try:
        with caplog.at_level(logging.WARNING):
            wait_for(lambda: src.read(0.05) is None and src.state == STATE_LOST, 10,
                     "the first failed open")
        assert src.status().startswith("waiting for the slippers")
        said = [r.getMessage() for r in caplog.records]
        assert any("not there yet" in m for m in said), said
        assert not any("connection lost" in m for m in said), said
    finally:
        src.close()
