"""The Wii Balance Board source (issue 34, part 2) against a fake board written from the
protocol's public documentation (tests/fake_board.py). No Bluetooth HID device can be reached
here, so hidapi's module is the fake; the real hidapi is asked for boards once (it finds none)."""

import itertools
import logging
import math
import time

import pytest

from bridge.core.layout import BOARD
from bridge.protocols import wiimote
from bridge.sources import describe_source, open_source
from bridge.sources.board_hid import BoardSource
from tests.fake_board import CAL_0, CAL_17, CAL_34, FakeBoard, FakeHid
from tests.helpers import read_frames

# the user's load on each corner, kg: top-right, bottom-right, top-left, bottom-left
STANDING = [16.0, 19.5, 15.0, 19.5]


def _standing_board() -> FakeBoard:
    """A board with the user standing on it (``STANDING``)."""
    board = FakeBoard()
    board.kg = list(STANDING)
    return board



def test_the_factory_calibration_turns_readings_into_kg():
    table = b"".join(v.to_bytes(2, "big") for row in (CAL_0, CAL_17, CAL_34) for v in row)
    cal = wiimote.BoardCalibration.from_registers(table)
    assert cal.kg(CAL_0) == (0.0, 0.0, 0.0, 0.0)
    assert cal.kg(CAL_17) == (17.0, 17.0, 17.0, 17.0)
    assert cal.kg(CAL_34) == (34.0, 34.0, 34.0, 34.0)
    half = tuple((a + b) // 2 for a, b in zip(CAL_17, CAL_34, strict=True))
    assert cal.kg(half) == pytest.approx((25.5,) * 4, abs=0.01)
    with pytest.raises(ValueError, match="do not grow"):
        wiimote.BoardCalibration.from_registers(table[8:16] + table[0:8] + table[16:])
    assert [wiimote.battery_bars(0x69 + d, 0x69) for d in (0, 5, 0x10, 0x15, 0x1A)] == [
        0, 1, 2, 3, 4]


def test_a_board_streams_the_users_weight_in_its_layout():
    board = _standing_board()
    src = BoardSource(api=FakeHid(board))
    try:
        frames = read_frames(src, 50)
        assert len(frames) == 50 and src.layout is BOARD and src.unit == "kg"
        # TL, TR, BL, BR: the user's left toes, right toes, left heel, right heel
        assert frames[-1].values == pytest.approx((15.0, 16.0, 19.5, 19.5), abs=0.02)
        assert all(b.t_s > a.t_s for a, b in itertools.pairwise(frames))
        # the bring-up the documentation asks for, in its order
        ids = [w[0] for w in board.writes]
        assert ids[:2] == [0x11, 0x15] and ids[-1] == 0x12 and board.initialised
        assert board.writes[-1] == bytes((0x12, 0x04, 0x34)) and board.leds == 0x10
        assert src.status() == "board streaming, battery 4/4" and src.device_ok
    finally:
        src.close()


def test_standing_the_other_way_round_is_an_option():
    board = _standing_board()
    src = open_source("board://?turned=1", api=FakeHid(board))
    try:
        f = read_frames(src, 5)[-1]
        # turned: the board's bottom edge is under the toes, its left under the right foot
        assert f.values == pytest.approx((19.5, 19.5, 16.0, 15.0), abs=0.02)
    finally:
        src.close()


def test_the_power_button_does_not_stop_the_stream():
    board = _standing_board()
    src = BoardSource(api=FakeHid(board))
    try:
        assert len(read_frames(src, 10)) == 10
        board.press_power()          # a status report: the board stops reporting till asked
        assert len(read_frames(src, 10)) == 10
        assert board.writes.count(bytes((0x12, 0x04, 0x34))) == 2
    finally:
        src.close()


def test_a_board_switched_off_and_on_again_is_found_again_and_time_goes_on(caplog):
    board = _standing_board()
    src = BoardSource(api=FakeHid(board))
    try:
        before = read_frames(src, 20)
        with caplog.at_level(logging.WARNING):
            board.on = False
            assert read_frames(src, 1, timeout_s=0.3) == []
        assert "balance board: read error; looking for it again" in caplog.text
        assert not src.device_ok and "looking for it" in src.status()
        board.on = True
        after = read_frames(src, 20, timeout_s=5.0)
        assert len(after) == 20 and src.reconnects == 1 and board.opened == 2
        assert after[0].t_s > before[-1].t_s
    finally:
        src.close()


def test_a_board_out_of_range_is_a_lost_link_not_a_hang():
    board = _standing_board()
    src = BoardSource(api=FakeHid(board))
    try:
        assert len(read_frames(src, 5)) == 5
        board.silent = True
        end = time.monotonic() + 5.0
        while src.device_ok and time.monotonic() < end:
            src.read(0.05)
        assert not src.device_ok and "no report for 1 s" in src.status()
        board.silent = False
        assert len(read_frames(src, 5, timeout_s=5.0)) == 5
    finally:
        src.close()


def test_a_wii_remote_is_refused_in_one_line_and_a_second_board_is_named(caplog):
    remote = FakeBoard(serial="00:1f:32:00:00:09", extension=False, product="")
    src = BoardSource(api=FakeHid(remote))
    try:
        assert read_frames(src, 1, timeout_s=0.5) == []
        assert src.status() == ("board lost (this is a Wii Remote, not a balance board); "
                                "looking for it")
    finally:
        src.close()
    first, second = FakeBoard(), FakeBoard(serial="00:1f:32:00:00:02")
    for b in (first, second):
        b.kg = list(STANDING)
    with caplog.at_level(logging.WARNING):
        src = BoardSource(api=FakeHid(first, second))
        try:
            assert len(read_frames(src, 3)) == 3
        finally:
            src.close()
    assert "reading 00:1f:32:00:00:01, not 00:1f:32:00:00:02" in caplog.text
    assert first.opened == 1 and second.opened == 0
    src = open_source("board://?serial=00:1F:32:00:00:02", api=FakeHid(first, second))
    try:
        assert len(read_frames(src, 3)) == 3 and second.opened == 1
    finally:
        src.close()


def test_the_board_is_the_users_device_in_kg_and_runs_the_pipeline():
    from bridge.runtime.service import Service

    info = describe_source("board://")
    assert info.layout is BOARD and info.device and not info.needs_tare
    board = _standing_board()
    svc = Service(BoardSource(api=FakeHid(board)), [])
    end = time.monotonic() + 10.0
    while not svc.ready and time.monotonic() < end:
        svc.tick()
    try:
        assert svc.ready
        cal = svc.pipeline.calibration
        assert cal is not None and cal.layout == "board"
        assert sum(cal.standing_kg) == pytest.approx(70.0, abs=0.1)
        for _ in range(20):
            svc.tick()
        rig = svc.stats.last_rig
        assert rig is not None and rig.contact_r and rig.contact_l
        assert all(math.isfinite(v) for v in rig.waist.position)
    finally:
        svc.close()


def test_the_real_hidapi_is_asked_and_finds_no_board_here():
    hid = pytest.importorskip("hid")     # the test extra installs it
    from bridge.sources.board_hid import find_boards

    assert find_boards(hid) == []
    src = BoardSource(api=hid)
    try:
        assert read_frames(src, 1, timeout_s=0.5) == []
        assert "no balance board found" in src.status()
    finally:
        src.close()


def test_ports_lists_the_paired_boards_with_the_url_that_reads_them(monkeypatch, capsys):
    from bridge.sources import board_hid, serial_ports
    from bridge.ui.cli import main

    hid = FakeHid(FakeBoard(), FakeBoard(serial="00:1f:32:00:00:02"))
    monkeypatch.setattr(board_hid, "_hidapi", lambda: hid)
    monkeypatch.setattr(serial_ports, "list_ports", lambda: [])
    assert main(["ports", "--no-probe"]) == 0
    out = capsys.readouterr().out
    assert "no serial ports found" in out
    assert "board://?serial=00:1f:32:00:00:01" in out and "board://?serial=00:1f:32:00:00:02" in out
    assert "057e:0306 Nintendo RVL-WBC-01  -> a balance board" in out
