"""A Wii Balance Board through Linux's own driver: ``board://`` on Linux when the kernel's
hid-wiimote driver has the board (``board://?via=evdev`` asks for it).

hid-wiimote brings a paired board up itself (the extension, the factory calibration) and
offers it as an input device named "Nintendo Wii Remote Balance Board". Its four weights are
the absolute axes ABS_HAT0X, ABS_HAT0Y, ABS_HAT1X and ABS_HAT1Y (top-right, bottom-right,
top-left, bottom-left), already calibrated, in units of 10 g; each SYN_REPORT ends one report.
Its battery is a power supply, ``/sys/class/power_supply/wiimote_battery_*``.

The device is read here as the kernel writes it, ``struct input_event`` from
``/dev/input/eventN`` (found by its name under ``/sys/class/input``), with no library: the
format is the kernel's ABI and the reading is one ``select`` and one ``read`` a wake-up, as the
serial port's (sources/serial_link.py). python-evdev would add a compiled dependency for
nothing this needs. Reading it needs the user in the ``input`` group (docs/board.md).

A board switched off is the device gone (ENODEV, or the end of the file): one line, and the
source looks for the board again with the same backoff as the slippers' port, source time
going on. The user stands as for ``board_hid.py`` (``?turned=1`` for the other way round).
"""

from __future__ import annotations

import errno
import logging
import os
import select
import struct
import time
from collections.abc import Callable
from pathlib import Path

from bridge.core.frames import LoadFrame
from bridge.core.i18n import _
from bridge.core.layout import BOARD
from bridge.sources.base import UNIT_KG, Source
from bridge.sources.board_hid import BoardFrames
from bridge.sources.serial_link import backoff

log = logging.getLogger(__name__)

INPUT_NAME = "Nintendo Wii Remote Balance Board"
EVENT = struct.Struct("@llHHi")   # struct input_event: struct timeval, type, code, value
EV_SYN, EV_ABS, SYN_REPORT = 0x00, 0x03, 0
# top-right, bottom-right, top-left, bottom-left (the order of the board's own reports)
AXES = {0x10: 0, 0x11: 1, 0x12: 2, 0x13: 3}
KG_PER_UNIT = 0.01
SYS_INPUT = Path("/sys/class/input")
DEV_INPUT = Path("/dev/input")
SYS_POWER = Path("/sys/class/power_supply")
RATE_HZ = 100.0
BATTERY_READ_S = 5.0


def find_board_inputs(sys_input: Path | None = None, dev_input: Path | None = None
                      ) -> list[Path]:
    """The event devices of the boards the kernel's driver offers."""
    sys_input, dev_input = sys_input or SYS_INPUT, dev_input or DEV_INPUT
    found = []
    for ev in sorted(sys_input.glob("event*")):
        try:
            name = (ev / "device" / "name").read_text(encoding="utf-8").strip()
        except OSError:
            continue
        if name == INPUT_NAME:
            found.append(dev_input / ev.name)
    return found


def battery_percent(sys_power: Path = SYS_POWER) -> int | None:
    """The first Wii Remote battery the kernel reports, in percent (None: none)."""
    for supply in sorted(sys_power.glob("wiimote_battery_*")):
        try:
            return int((supply / "capacity").read_text().strip())
        except (OSError, ValueError):
            continue
    return None


class EvdevBoardSource(Source):
    """Frames of the board's four weights (kg) from the kernel's input device."""

    unit = UNIT_KG
    layout = BOARD
    rate_hz = RATE_HZ

    def __init__(self, url: str = "board://?via=evdev", path: Path | None = None,
                 turned: bool = False, sys_input: Path | None = None,
                 dev_input: Path | None = None, sys_power: Path | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(url)
        self.path = path
        self._sys_input = sys_input or SYS_INPUT
        self._dev_input = dev_input or DEV_INPUT
        self._sys_power = sys_power or SYS_POWER
        self._clock = clock
        self._fd: int | None = None
        # the battery as last read from sysfs, and when: the status is asked up to 60 times a
        # second (the dashboard), the battery changes over hours
        self._battery: tuple[float, int | None] | None = None
        self._buf = b""
        self._axes = [0, 0, 0, 0]
        self._pending: list[LoadFrame] = []
        self._attempt = 0
        self._next_open = 0.0
        self.reconnects = 0
        self._connections = 0
        self._frames = BoardFrames(turned)
        self.state_reason = ""
        self.device: Path | None = None

    # -- the device ---------------------------------------------------------------------------
    def _open(self) -> None:
        now = time.monotonic()
        if now < self._next_open:
            return
        paths = [self.path] if self.path is not None else find_board_inputs(
            self._sys_input, self._dev_input)
        try:
            if not paths:
                raise OSError(_("the kernel offers no balance board (is it paired, connected "
                                "and switched on?)"))
            self._fd = os.open(paths[0], os.O_RDONLY | os.O_NONBLOCK)
        except OSError as e:
            why = e.strerror if e.strerror else str(e)
            if why != self.state_reason:
                log.warning("%s", _("balance board: {why}; looking for it again").format(
                    why=why))
            self.state_reason = why
            self._next_open = now + backoff(self._attempt)
            self._attempt += 1
            return
        self.device = paths[0]
        self._attempt = 0
        self._connections += 1
        if self._connections > 1:
            self.reconnects += 1
        self._frames.new_connection()
        self._buf = b""
        self.state_reason = ""
        log.info("%s", _("balance board {serial} connected").format(serial=self.device))

    def _lost(self, why: str) -> None:
        if self._fd is not None:
            os.close(self._fd)
        self._fd = None
        log.warning("%s", _("balance board: {why}; looking for it again").format(why=why))
        self.state_reason = why
        self._next_open = time.monotonic() + backoff(0)

    # -- reading ------------------------------------------------------------------------------
    def _read_internal(self, timeout_s: float | None) -> LoadFrame | None:
        end = time.monotonic() + (0.1 if timeout_s is None else timeout_s)
        while not self._pending:
            if self._fd is None:
                self._open()
                if self._fd is None:
                    time.sleep(min(0.02, max(0.0, end - time.monotonic())))
            else:
                self._poll(max(0.0, end - time.monotonic()))
            if self._pending or time.monotonic() >= end:
                break
        return self._pending.pop(0) if self._pending else None

    def _poll(self, timeout_s: float) -> None:
        assert self._fd is not None
        ready, _w, _x = select.select((self._fd,), (), (), min(timeout_s, 0.05))
        if not ready:
            return
        try:
            data = os.read(self._fd, EVENT.size * 64)
        except OSError as e:
            if e.errno in (errno.EAGAIN, errno.EINTR):
                return
            self._lost(e.strerror or str(e))       # ENODEV: switched off, out of range
            return
        if not data:
            self._lost(_("the device is gone"))
            return
        buf = self._buf + data
        n = len(buf) // EVENT.size
        for i in range(n):
            _sec, _usec, kind, code, value = EVENT.unpack_from(buf, i * EVENT.size)
            if kind == EV_ABS and code in AXES:
                self._axes[AXES[code]] = value
            elif kind == EV_SYN and code == SYN_REPORT:
                self._pending.append(self._frames.frame(
                    (self._axes[0] * KG_PER_UNIT, self._axes[1] * KG_PER_UNIT,
                     self._axes[2] * KG_PER_UNIT, self._axes[3] * KG_PER_UNIT),
                    self._clock(), self.frames_read + len(self._pending)))
        self._buf = buf[n * EVENT.size:]

    # -- the tick side ------------------------------------------------------------------------
    @property
    def device_ok(self) -> bool:
        return self._fd is not None

    def status(self) -> str:
        if self._fd is None:
            return _("board lost ({why}); looking for it").format(
                why=self.state_reason or "?") if self.state_reason else _(
                "looking for the balance board")
        now = time.monotonic()
        if self._battery is None or now - self._battery[0] >= BATTERY_READ_S:
            self._battery = (now, battery_percent(self._sys_power))
        pct = self._battery[1]
        return _("board streaming") + ("" if pct is None else f", {pct} %") + (
            ", " + _("{count} reconnects").format(count=self.reconnects)
            if self.reconnects else "")

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        super().close()
