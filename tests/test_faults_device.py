"""Device faults (issue 10): what a user's slippers can do wrong, and what the bridge does.

Through a real pty (tests/fake_slippers.py, the serial source reading it as a USB port):
bit flips, frames trickled a byte at a time, a firmware restart without the port closing, a
saturated channel, a tick that falls behind. Through the simulator and the real estimator: a
dead cell while the user walks. Unplugging, a stalled device, garbage and a dead channel's
status are in tests/test_serial_source.py; the real firmware's own faults in
tests/test_firmware_sim.py.
"""

from __future__ import annotations

import itertools
import math
import time

import pytest

from bridge.core.calibration import Calibration
from bridge.core.frames import SATURATED_SHIFT, LoadFrame
from bridge.runtime.service import Service
from bridge.sinks.base import Sink, Tick
from bridge.sources import open_source
from bridge.sources.base import IteratorSource
from bridge.sources.sim import SimSource
from bridge.ui.status_line import format_status
from tests.fake_slippers import FakeSlippers, pattern
from tests.helpers import onsets, read_n


def intact(f: LoadFrame) -> bool:
    return f.values == tuple(float(pattern(k, f.seq)) for k in range(8))


@pytest.fixture
def make_device(tmp_path):
    made = []

    def make(**kw):
        dev = FakeSlippers(tmp_path / f"tty{len(made)}", **kw).start()
        made.append(dev)
        return dev

    yield make
    for dev in made:
        dev.stop()


def test_bit_flips_are_caught_never_passed_on(make_device):
    dev = make_device(flip_every=3)
    src = open_source(f"serial://{dev.link}")
    try:
        frames = read_n(src, 120)
        assert len(frames) == 120 and dev.flipped >= 30
        # A flipped bit anywhere (sync, length, payload, CRC) never yields a wrong sample.
        assert all(intact(f) for f in frames)
        st = src.decoder.stats
        assert st.crc_errors + st.garbage_bytes > 0
        # about a third of the frames are lost to the flips, and counted as such
        assert src.sample_clock.dropped >= 20
        assert "dropped" in src.status()
    finally:
        src.close()


def test_frames_trickled_a_byte_at_a_time_arrive_whole(make_device):
    dev = make_device(trickle=True)
    src = open_source(f"serial://{dev.link}")
    try:
        frames = read_n(src, 60)
        assert len(frames) == 60 and all(intact(f) for f in frames)
        gaps = [b.t_s - a.t_s for a, b in itertools.pairwise(frames[20:])]
        assert max(abs(g - 0.0125) for g in gaps) < 0.002     # times stay steady
        assert src.decoder.stats.crc_errors == 0
    finally:
        src.close()


def test_a_firmware_restart_on_an_open_port_goes_on_without_a_jump(make_device):
    dev = make_device()
    src = open_source(f"serial://{dev.link}")
    try:
        before = read_n(src, 80)
        dev.restart()                      # sequence back to 0, boot flag, port still open
        after = read_n(src, 80)
        assert len(after) == 80
        assert any(f.seq < 40 for f in after)               # the restart happened
        times = [f.t_s for f in before + after]
        assert all(b > a for a, b in itertools.pairwise(times))    # source time goes on
        assert times[-1] - times[0] < (len(times) + 10) * 0.0125   # ... without a jump
        assert src.sample_clock.dropped < 10                # not 65 000 "lost" frames
    finally:
        src.close()


class Keep(Sink):
    name = "keep"

    def __init__(self, delay_s: float = 0.0, device: FakeSlippers | None = None) -> None:
        super().__init__()
        self.ticks: list[Tick] = []
        self.sent_then: list[int] = []    # how many frames the device had sent at each tick
        self.delay_s = delay_s
        self.device = device

    def _write(self, tick: Tick) -> None:
        self.ticks.append(tick)
        if self.device is not None:
            self.sent_then.append(self.device.sent)
        if self.delay_s:
            time.sleep(self.delay_s)          # a loaded machine: the tick takes this long


CAL = Calibration(standing_kg=(8.75,) * 8, twist_right_kg=(7.0, 7.0),
                  twist_left_kg=(-7.0, -7.0), offset_counts=(-400_000.0,) * 8,
                  scale_kg_per_count=(1e-4,) * 8)


def test_a_tick_that_falls_behind_skips_frames_instead_of_lagging(make_device):
    dev = make_device()
    src = open_source(f"serial://{dev.link}")
    keep = Keep(delay_s=0.03, device=dev)     # 30 ms a tick for 12.5 ms frames
    svc = Service(src, [keep], calibration=CAL)
    try:
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            svc.tick()
    finally:
        svc.close()
    # the output follows the input: the frame a tick works on is a few frames old (it waited
    # at most 50 ms), not seconds behind; the median over the last second, so one stall of
    # this slow machine does not decide it
    lags = sorted((sent - 1 - t.frame.seq) % 65536
                  for sent, t in zip(keep.sent_then[-33:], keep.ticks[-33:], strict=True))
    assert lags[len(lags) // 2] <= 6
    assert src.queue_drops > 30 and "skipped (the tick fell behind)" in src.status()
    assert src.dropped_frames >= src.queue_drops
    # one frame per tick: never several frames' worth batched into one output
    seqs = [t.frame.seq for t in keep.ticks]
    assert len(seqs) == len(set(seqs))


def test_bursts_from_the_link_are_worked_off_not_skipped(make_device):
    dev = make_device(burst=8)                # 100 ms of frames in one write, as a BT link
    src = open_source(f"serial://{dev.link}")
    try:
        frames = read_n(src, 160)
        assert len(frames) == 160 and all(intact(f) for f in frames)
        assert src.queue_drops == 0 and "skipped" not in src.status()
        assert [f.seq for f in frames] == list(range(frames[0].seq, frames[0].seq + 160))
    finally:
        src.close()


def test_a_saturated_channel_is_named_and_estimated(make_device):
    dev = make_device(saturated_channel=2)
    src = open_source(f"serial://{dev.link}")
    keep = Keep()
    svc = Service(src, [keep], calibration=CAL)
    try:
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            svc.tick()
        status = format_status(svc.status())
    finally:
        svc.close()
    assert src.channel_saturations[2] > 50
    assert "L2 (right heel-left) saturated" in status
    assert "estimating L2 (right heel-left) from the foot's other cells" in status
    assert all(t.frame.status >> SATURATED_SHIFT == 1 << 2 for t in keep.ticks)
    # the rail is ~840 kg on this calibration; the estimator never saw it
    assert keep.ticks[-1].loads_kg[2] > 500                  # as measured (recorded)
    rig = keep.ticks[-1].rig
    assert rig is not None and math.hypot(*rig.waist.position[::2]) < 0.5


def run_faulty(scenario: str, fault, seconds: float = 10.0) -> tuple[list, Service]:
    """The simulated user through the real service and estimator. ``fault(values, t_s)`` may
    change a frame's loads in place and returns its status bits, as a real device would send."""
    sim = SimSource(scenario, seconds=seconds, paced=False)

    def frames():
        for f in sim._frames:
            values = list(f.values)
            status = fault(values, f.t_s)
            yield LoadFrame(f.t_s, tuple(values), f.seq, status)

    keep = Keep()
    svc = Service(IteratorSource("sim", frames(), paced=False), [keep],
                  calibration=sim.true_calibration())
    while svc.tick():
        pass
    return [t.rig for t in keep.ticks if t.rig is not None], svc


def walk(scenario: str, dead_cell: int | None, flagged: bool = True) -> tuple[list, Service]:
    """From 2 s on, ``dead_cell`` stops reading: the firmware repeats its last value and
    flags it (``flagged=False``: the repeated value taken at its word)."""
    held: list[float] = []

    def fault(values, t_s):
        if dead_cell is None or t_s < 2.0:
            return 0
        if not held:
            held.append(values[dead_cell])
        values[dead_cell] = held[0]
        return (1 << dead_cell) if flagged else 0

    return run_faulty(scenario, fault)


def travel(rig) -> float:
    return math.hypot(rig.travel.position[0], rig.travel.position[2])


@pytest.mark.parametrize("cell", [1, 5, 7])
def test_a_dead_cell_degrades_the_estimate_instead_of_breaking_it(cell):
    ok, _ = walk("walk_forward", None)
    dead, svc = walk("walk_forward", cell)
    foot = "contact_r" if cell < 4 else "contact_l"
    steps_ok = onsets([getattr(r, foot) for r in ok])
    # the foot with the dead cell still steps, the avatar still walks ahead, and no turn
    # appears from nowhere
    assert onsets([getattr(r, foot) for r in dead]) >= 0.8 * steps_ok
    assert travel(dead[-1]) > 0.8 * travel(ok[-1])
    assert abs(dead[-1].heading_deg) < 15.0
    assert "estimating L" in format_status(svc.status())
    # without the device's flag the repeated value is caught from the loads themselves
    # (runtime/load_checks.py): named, and estimated around the same way
    naive, svc = walk("walk_forward", cell, flagged=False)
    assert onsets([getattr(r, foot) for r in naive]) >= 0.8 * steps_ok
    assert travel(naive[-1]) > 0.8 * travel(ok[-1])
    assert abs(naive[-1].heading_deg) < 15.0
    st = svc.status()
    assert f"L{cell} " in st.cells and "stuck at one value" in st.cells
    # ... and so do the tray's menu and the dashboard's lines (runtime/health.assess; the
    # walk has ended here, so the tooltip says that first)
    from bridge.runtime.health import assess

    assert st.cells in assess(st, st.wall_s).lines


def test_a_whole_dead_foot_stands_still():
    def cable_loose(values, t_s):          # the left slipper's cable comes loose at 2 s
        if t_s < 2.0:
            return 0
        values[4:8] = [0.0] * 4
        return 0xF0

    rigs, _ = run_faulty("step", cable_loose, seconds=8.0)
    dead = [r for r in rigs if r.t_s > 2.5]
    # the dead foot is held down (no phantom steps, no slide); the other foot still steps
    assert all(r.contact_l for r in dead)
    assert onsets([r.contact_r for r in dead]) >= 3
    assert travel(dead[-1]) < 0.3


@pytest.mark.parametrize("mode", ["paper", "improved"])
def test_a_live_run_that_takes_its_own_baseline_is_its_replay_row_for_row(tmp_path, mode):
    """One pipeline (bridge/runtime/pipeline.py): a live run without a calibration file holds
    its first 2 s back for the standing baseline, then estimates them as a replay of its
    recording does, each row with its own head pose and its own dead-cell mask. So from the
    baseline on, every live estimate is the replay's, to the last digit. (Before the one
    pipeline, the live run estimated the held rows with the unfilled dead cell and the last
    head pose, and its heading differed from the replay's for the rest of the run.)"""
    from bridge.core.frames import TrackedPoses
    from bridge.core.geometry import Pose
    from bridge.offline.replay import estimate_rows, recorded_calibration
    from bridge.protocols.csv_formats import output_row, read_load_csv
    from bridge.sinks.recorder import RecorderSink

    sim = SimSource("walk_forward", seconds=5.0, paced=False)
    dead_from_s = 0.5            # inside the 2 s baseline window
    held: list[float] = []

    def frames():
        for f in sim._frames:
            values, status = list(f.values), 0
            if f.t_s >= dead_from_s:
                held[:] = held or [values[5]]
                values[5], status = held[0], 1 << 5
            # a headset that turns while the baseline is taken
            head = Pose.from_yaw(0.0, 1.6, 0.0, 20.0 * f.t_s)
            yield LoadFrame(f.t_s, tuple(values), f.seq, status,
                            poses=TrackedPoses(head, None, None))

    path = tmp_path / "own-baseline.csv"
    keep = Keep()
    live = Service(IteratorSource("sim", frames(), paced=False), [keep],
                   mode=mode)
    live.add_sink(RecorderSink(path, source_url="sim"))
    while live.tick():
        pass
    live.close()
    live_rows = [(t.t_s, output_row(t.rig)) for t in keep.ticks if t.rig is not None]
    first_s = live_rows[0][0]
    assert first_s >= 2.0        # the first estimate waited for the baseline

    cal = recorded_calibration(path)
    assert cal is not None       # the live baseline went into the recording's metadata
    rows = [(r.t_s, r.loads_kg, r.poses, r.status) for r in read_load_csv(path)]
    replayed = [output_row(rig) for rig in estimate_rows(rows, cal, mode=mode)]
    assert len(replayed) == len(rows) == len(keep.ticks)
    assert [row for _t, row in live_rows] == replayed[len(rows) - len(live_rows):]


def test_a_recording_with_a_dead_cell_replays_to_the_live_estimate(tmp_path):
    """live == replay: the recording keeps the measured loads and the status bits, and both
    the offline replay and a replay through the service estimate the dead cell the same way."""
    from bridge.offline.replay import estimate_rows
    from bridge.protocols.csv_formats import read_load_csv
    from bridge.sinks.recorder import RecorderSink

    sim = SimSource("walk_forward", seconds=8.0, paced=False)
    cal = sim.true_calibration()
    held: list[float] = []

    def frames():
        for f in sim._frames:
            values, status = list(f.values), 0
            if f.t_s >= 2.0:
                held[:] = held or [values[5]]
                values[5], status = held[0], 1 << 5
            yield LoadFrame(f.t_s, tuple(values), f.seq, status)

    rec = RecorderSink(tmp_path / "dead.csv", source_url="sim")
    keep = Keep()
    live = Service(IteratorSource("sim", frames(), paced=False), [keep, rec], calibration=cal)
    while live.tick():
        pass
    live.close()
    live_last = keep.ticks[-1].rig
    rows = list(read_load_csv(tmp_path / "dead.csv"))
    assert any(r.status == 1 << 5 for r in rows)
    offline = list(estimate_rows(((r.t_s, r.loads_kg, r.poses, r.status) for r in rows), cal))
    keep2 = Keep()
    replayed = Service(open_source(f"replay://{tmp_path / 'dead.csv'}?paced=0"), [keep2],
                       calibration=cal)
    while replayed.tick():
        pass
    for last in (offline[-1], keep2.ticks[-1].rig):
        assert last.travel.position == pytest.approx(live_last.travel.position, abs=1e-6)
        assert last.heading_deg == pytest.approx(live_last.heading_deg, abs=1e-6)
    assert live_last.travel.position[2] > 2.0       # and the live walk did walk
