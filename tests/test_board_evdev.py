"""The balance board through Linux's own driver (issue 34, part 2): the source reads the
kernel's ``struct input_event`` records from a real file descriptor. There is no Bluetooth, no
hid-wiimote and no uinput here, so the device is a FIFO under a stand-in of /sys/class/input
and /dev/input, written in the kernel's own format (linux/input.h) by the test."""

import os
import struct
import time

import pytest

from bridge.core.layout import BOARD
from bridge.sources.board_evdev import INPUT_NAME, EvdevBoardSource, find_board_inputs
from tests.helpers import read_frames

EVENT = struct.Struct("@llHHi")        # struct input_event, as <linux/input.h> lays it out
EV_SYN, EV_ABS = 0, 3
ABS_HAT0X, ABS_HAT0Y, ABS_HAT1X, ABS_HAT1Y = 0x10, 0x11, 0x12, 0x13


def report(tr_kg, br_kg, tl_kg, bl_kg) -> bytes:
    """One report of the driver: the four axes in 10 g units, then SYN_REPORT."""
    t = time.time()
    sec, usec = int(t), int((t % 1) * 1e6)
    out = b""
    for code, kg in ((ABS_HAT0X, tr_kg), (ABS_HAT0Y, br_kg), (ABS_HAT1X, tl_kg),
                     (ABS_HAT1Y, bl_kg)):
        out += EVENT.pack(sec, usec, EV_ABS, code, round(kg * 100))
    return out + EVENT.pack(sec, usec, EV_SYN, 0, 0)


@pytest.fixture
def kernel(tmp_path):
    """A stand-in of /sys/class/input with a keyboard and the board, their /dev/input nodes
    (the board's a FIFO), and /sys/class/power_supply with the board's battery."""
    sys_input, dev_input, power = tmp_path / "sys", tmp_path / "dev", tmp_path / "power"
    for n, name in (("event3", "AT Translated Set 2 keyboard"), ("event7", INPUT_NAME)):
        (sys_input / n / "device").mkdir(parents=True)
        (sys_input / n / "device" / "name").write_text(name + "\n")
    dev_input.mkdir()
    (dev_input / "event3").write_text("")
    os.mkfifo(dev_input / "event7")
    (power / "wiimote_battery_00:1f:32:aa:bb:cc").mkdir(parents=True)
    (power / "wiimote_battery_00:1f:32:aa:bb:cc" / "capacity").write_text("72\n")
    return sys_input, dev_input, power



def test_the_kernels_board_is_found_by_its_name(kernel):
    sys_input, dev_input, _power = kernel
    assert find_board_inputs(sys_input, dev_input) == [dev_input / "event7"]


def test_the_drivers_reports_are_the_users_weight_in_kg(kernel):
    sys_input, dev_input, power = kernel
    # the driver's side holds the node open (a FIFO without a writer would read as gone)
    writer = os.open(dev_input / "event7", os.O_RDWR | os.O_NONBLOCK)
    src = EvdevBoardSource(sys_input=sys_input, dev_input=dev_input, sys_power=power)
    assert read_frames(src, 1, timeout_s=0.2) == []          # opened: nothing written yet
    try:
        # a partial record across two writes is put back together
        data = b"".join(report(16.0, 19.5, 15.0, 19.5) for _ in range(10))
        os.write(writer, data[:37])
        os.write(writer, data[37:])
        frames = read_frames(src, 10)
        assert len(frames) == 10 and src.layout is BOARD
        # TL, TR, BL, BR: the user's left toes, right toes, left heel, right heel
        assert frames[-1].values == pytest.approx((15.0, 16.0, 19.5, 19.5))
        assert src.status() == "board streaming, 72 %"
    finally:
        os.close(writer)
        src.close()


def test_a_board_switched_off_is_found_again_and_time_goes_on(kernel):
    sys_input, dev_input, power = kernel
    writer = os.open(dev_input / "event7", os.O_RDWR | os.O_NONBLOCK)
    src = EvdevBoardSource(sys_input=sys_input, dev_input=dev_input, sys_power=power)
    assert src.read(0.1) is None and src.device_ok
    os.write(writer, b"".join(report(17.5, 17.5, 17.5, 17.5) for _ in range(5)))
    before = read_frames(src, 5)
    # switched off: the kernel removes the input device (its node and its sysfs entry), and
    # a reader holding it open reads its end
    os.rename(sys_input / "event7", sys_input.parent / "gone")
    os.rename(dev_input / "event7", dev_input.parent / "gone-node")
    os.close(writer)
    assert read_frames(src, 1, timeout_s=0.3) == []
    assert not src.device_ok and "the kernel offers no balance board" in src.status()
    os.rename(sys_input.parent / "gone", sys_input / "event7")           # back on
    os.rename(dev_input.parent / "gone-node", dev_input / "event7")
    writer = os.open(dev_input / "event7", os.O_RDWR | os.O_NONBLOCK)
    try:
        end = time.monotonic() + 5.0
        after = []
        while not after and time.monotonic() < end:
            os.write(writer, report(17.5, 17.5, 17.5, 17.5))
            after = read_frames(src, 1, timeout_s=0.1)
        assert after and src.reconnects == 1 and after[0].t_s > before[-1].t_s
    finally:
        os.close(writer)
        src.close()


def test_no_board_is_one_line_and_the_source_keeps_looking(tmp_path, caplog):
    src = EvdevBoardSource(sys_input=tmp_path, dev_input=tmp_path, sys_power=tmp_path)
    try:
        assert read_frames(src, 1, timeout_s=0.2) == []
        assert "the kernel offers no balance board" in src.status()
        assert caplog.text.count("the kernel offers no balance board") == 1   # said once
    finally:
        src.close()


def test_board_on_linux_reads_the_drivers_device_when_it_is_there(kernel, monkeypatch):
    from bridge.sources import board_evdev, open_source
    from bridge.sources.board_hid import BoardSource

    sys_input, dev_input, _power = kernel
    monkeypatch.setattr(board_evdev, "SYS_INPUT", sys_input)
    monkeypatch.setattr(board_evdev, "DEV_INPUT", dev_input)
    monkeypatch.setattr("sys.platform", "linux")
    for url in ("board://", "board://?via=evdev"):
        src = open_source(url)
        assert isinstance(src, EvdevBoardSource), url
        src.close()
    # a board named by its address, or hidapi asked for, is hidapi's
    for url in ("board://?via=hid", "board://?serial=00:1f:32:aa:bb:cc"):
        src = open_source(url)
        assert isinstance(src, BoardSource), url
        src.close()
    # without the driver's device, board:// is hidapi's too
    (sys_input / "event7" / "device" / "name").write_text("something else\n")
    src = open_source("board://")
    assert isinstance(src, BoardSource)
    src.close()
