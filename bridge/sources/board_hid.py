"""A Wii Balance Board over Bluetooth HID, read with hidapi: ``board://``.

The board is paired with the computer first (docs/hardware.md, "A Wii Balance Board"). The
source then finds it among the HID devices (Nintendo's vendor id, the board's product name),
brings it up as the Wii Remote protocol asks (protocols/wiimote.py): LED 1 on, a status report
to see the board's extension is there, the extension's unencrypted start, its identifier
checked (a Wii Remote is refused in one line), the factory calibration read, and continuous
reports of the four weights asked for. Each report becomes one frame of the board's layout
(core/layout.py: TL, TR, BL, BR, in kg): the factory calibration replaces the slippers' tare.

The user stands facing away from the power button, as Wii Fit has the board placed ("the
power light facing away from the television"): the board's top edge is then under the toes,
its right under the right foot. ``?turned=1`` is for standing the other way round.

A board that is switched off, runs out of batteries or goes out of range is a lost link, as an
unplugged slipper cable is: one line, and the source looks for it again in the background
(sources/serial_link.py's ``PortOpener``, with its backoff), source time going on. With two
boards on, the first is read and the line names the others (``?serial=ADDRESS`` picks one).

On Linux the kernel's hid-wiimote driver also offers a paired board as an input device, and
``board://`` reads that one when it is there (sources/board_evdev.py); this source is the one
for Windows and macOS, and for Linux without the driver (``?via=hid``).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable
from typing import Any, Protocol

from bridge.core.errors import ConfigError
from bridge.core.frames import LoadFrame
from bridge.core.i18n import _
from bridge.core.layout import BOARD
from bridge.protocols import wiimote
from bridge.protocols.wiimote import Acknowledge, BoardCalibration, BoardData, ReadData, Status
from bridge.sources.base import UNIT_KG, Source, SourceInfo
from bridge.sources.serial_link import PortOpener, backoff, close_quietly, reason
from bridge.sources.urls import SourceUrl

log = logging.getLogger(__name__)

RATE_HZ = 100.0              # a Wii Remote's continuous reports over Bluetooth
READ_TIMEOUT_MS = 20
REPLY_TIMEOUT_S = 1.0        # for each answer of the bring-up
SILENCE_S = 1.0              # no report this long from a streaming board: the link is lost
REPORT_SIZE = 32

STATE_LOOKING = "looking for the board"
STATE_STREAMING = "streaming"
STATE_LOST = "lost"


class HidDevice(Protocol):
    """What the source needs of hidapi's ``hid.device`` (or a test's fake board)."""

    def open_path(self, path: bytes) -> None: ...

    def write(self, data: list[int] | bytes) -> int: ...

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]: ...

    def close(self) -> None: ...


class HidApi(Protocol):
    """hidapi's module ``hid``: ``enumerate`` and ``device``."""

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]: ...

    def device(self) -> HidDevice: ...


class BoardNotFound(OSError):
    pass


class BoardFrames:
    """A board's readings as frames of its layout, for either way of reading it (hidapi here,
    the kernel's driver in board_evdev.py): the corners in the user's order (``turned``: the
    user stands facing the power button), and source time from the arrivals, going on across
    reconnects."""

    def __init__(self, turned: bool) -> None:
        self.turned = turned
        self._t0: float | None = None
        self._t_last: float | None = None
        self._t_offset = 0.0

    def new_connection(self) -> None:
        """A new link: its first frame comes one period after the last one of the old."""
        self._t_offset = self._t_last + 1.0 / RATE_HZ if self._t_last is not None else 0.0
        self._t0 = None

    def frame(self, corners_kg: tuple[float, float, float, float], now: float,
              seq: int) -> LoadFrame:
        """``corners_kg``: top-right, bottom-right, top-left, bottom-left (the board's own
        order); the frame's values: TL, TR, BL, BR (core/layout.py's ``BOARD``)."""
        tr, br, tl, bl = corners_kg
        kg = (br, bl, tr, tl) if self.turned else (tl, tr, bl, br)
        if self._t0 is None:
            self._t0 = now - self._t_offset
        t = now - self._t0
        if self._t_last is not None and t <= self._t_last:
            t = self._t_last + 1e-6
        self._t_last = t
        return LoadFrame(t_s=t, values=kg, seq=seq & 0xFFFF)


def _hidapi() -> HidApi:
    try:
        import hid
    except ImportError:
        raise ConfigError(_("board:// needs hidapi: pip install 'slipper-bridge[board]'")
                          ) from None
    api: HidApi = hid
    return api


def find_boards(api: HidApi) -> list[dict[str, Any]]:
    """The paired boards hidapi sees (each an ``enumerate`` entry): Nintendo's Wii Remote
    devices named as the board, or not named at all (some stacks give no product string:
    the bring-up's extension check tells those apart)."""
    found = []
    for pid in wiimote.PRODUCT_IDS:
        for d in api.enumerate(wiimote.VENDOR_ID, pid):
            if (d.get("product_string") or "") in (wiimote.BOARD_NAME, ""):
                found.append(d)
    return found


def list_boards() -> list[str] | None:
    """A line for each paired board hidapi sees, with the URL that reads it (``ports``);
    None when hidapi is not installed."""
    try:
        api = _hidapi()
    except ConfigError:
        return None
    lines = []
    for b in find_boards(api):
        serial = str(b.get("serial_number") or "")
        url = f"board://?serial={serial}" if serial else "board://"
        lines.append(f"{url:34s} {b.get('vendor_id', 0):04x}:{b.get('product_id', 0):04x} "
                     f"{b.get('product_string') or '?'}  -> " + _("a balance board"))
    return lines


class BoardLink:
    """An open board, brought up: one input report per ``read``, its calibration kept. The
    source reads it through serial_link's protocol (``read``, ``write``, ``close``)."""

    def __init__(self, device: HidDevice, serial: str, others: list[str],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.device = device
        self.serial = serial
        self.others = others
        self._clock = clock
        self.calibration = self._bring_up()

    def read(self, size: int = REPORT_SIZE) -> bytes:
        return bytes(self.device.read(size, READ_TIMEOUT_MS))

    def write(self, data: bytes, /) -> int | None:
        return self.device.write(data)

    def close(self) -> None:
        self.device.close()

    def _answer(self, kinds: tuple[type, ...]) -> Any:
        end = self._clock() + REPLY_TIMEOUT_S
        while self._clock() < end:
            report = wiimote.parse(self.read())
            if isinstance(report, kinds):
                return report
        raise OSError(_("the board did not answer (is it switched on?)"))

    def _write_registers(self, address: int, data: bytes) -> None:
        self.write(wiimote.write_registers(address, data))
        ack = self._answer((Acknowledge,))
        if ack.error:
            raise OSError(_("the board refused a write ({code})").format(code=ack.error))

    def _read_registers(self, address: int, size: int) -> bytes:
        self.write(wiimote.read_registers(address, size))
        got: dict[int, bytes] = {}
        while sum(len(v) for v in got.values()) < size:
            r = self._answer((ReadData,))
            if r.error:
                raise OSError(_("the board could not read {address:#08x} ({code})").format(
                    address=address, code=r.error))
            got[r.address] = r.data
        return b"".join(got[k] for k in sorted(got))[:size]

    def _bring_up(self) -> BoardCalibration:
        self.write(wiimote.set_leds(wiimote.LED_1))
        self.write(wiimote.request_status())
        status = self._answer((Status,))
        if not status.extension:
            raise BoardNotFound(_("this is a Wii Remote, not a balance board"))
        self._write_registers(*wiimote.EXT_INIT_1)
        self._write_registers(*wiimote.EXT_INIT_2)
        ext = self._read_registers(wiimote.EXT_ID_ADDRESS, wiimote.EXT_ID_SIZE)
        if ext != wiimote.BOARD_EXT_ID:
            raise BoardNotFound(_("the Wii Remote's extension {ident} is not a balance "
                                  "board").format(ident=ext.hex()))
        try:
            calibration = BoardCalibration.from_registers(
                self._read_registers(wiimote.CALIBRATION_ADDRESS, wiimote.CALIBRATION_SIZE))
        except ValueError as e:
            raise OSError(_("the board's factory calibration is unreadable: {why}").format(
                why=e)) from None
        self.write(wiimote.set_reporting())
        return calibration


def open_board_link(api: HidApi, serial: str | None,
                    clock: Callable[[], float] = time.monotonic) -> BoardLink:
    """Find a board (the one of Bluetooth address ``serial``, or the first), open it and bring
    it up. Raises OSError with the reason in words."""
    boards = find_boards(api)
    if serial:
        chosen = [b for b in boards if (b.get("serial_number") or "").lower() == serial.lower()]
    else:
        chosen = boards
    if not chosen:
        raise BoardNotFound(_("no balance board found: is it paired and switched on (its "
                              "power button lights LED 1)?") if not serial else
                            _("no balance board {serial} found").format(serial=serial))
    board = chosen[0]
    others = [str(b.get("serial_number") or b.get("path")) for b in boards if b is not board]
    device = api.device()
    device.open_path(board["path"])
    try:
        return BoardLink(device, str(board.get("serial_number") or ""), others, clock)
    except BaseException:
        close_quietly(device, "board")  # type: ignore[arg-type]
        raise


class BoardSource(Source):
    """Frames of the board's four weights (kg), from a board found through hidapi."""

    unit = UNIT_KG
    layout = BOARD
    rate_hz = RATE_HZ

    def __init__(self, url: str = "board://", serial: str | None = None, turned: bool = False,
                 api: HidApi | None = None, clock: Callable[[], float] = time.monotonic,
                 reconnect: bool = True) -> None:
        super().__init__(url)
        self.serial = serial
        self._clock = clock
        api = api or _hidapi()
        self.state = STATE_LOOKING
        self.state_reason = ""
        self.reconnects = 0
        self._battery: int | None = None     # the last report's battery byte
        self.link: BoardLink | None = None
        self._connections = 0
        self._frames = BoardFrames(turned)
        self._last_report = 0.0
        self._opener = PortOpener("board", 0, lambda _p, _b: open_board_link(api, serial, clock),
                                  reconnect, lambda why: self._set_state(STATE_LOST, why))
        self._opener.start(delay_s=0.0)

    # -- reading ------------------------------------------------------------------------------
    def _read_internal(self, timeout_s: float | None) -> LoadFrame | None:
        end = time.monotonic() + (0.1 if timeout_s is None else timeout_s)
        while True:
            link = self.link
            if link is None:
                self._wait_for_board(max(0.0, end - time.monotonic()))
            else:
                frame = self._poll(link)
                if frame is not None:
                    return frame
            if time.monotonic() >= end or self.finished:
                return None

    def _poll(self, link: BoardLink) -> LoadFrame | None:
        try:
            report = wiimote.parse(link.read())
        except Exception as e:             # switched off, out of range: hidapi's read fails
            self._lost(reason(e))
            return None
        now = self._clock()
        if isinstance(report, BoardData):
            self._last_report = now
            self._battery = report.battery
            return self._frames.frame(link.calibration.kg(report.raw), now, self.frames_read)
        if isinstance(report, Status):
            # a status report (the power button, a battery change) stops the reports: ask again
            self._last_report = now
            try:
                link.write(wiimote.set_reporting())
            except Exception as e:
                self._lost(reason(e))
            return None
        if now - self._last_report > SILENCE_S:
            self._lost(_("no report for {seconds:g} s").format(seconds=SILENCE_S))
        return None

    def _wait_for_board(self, timeout_s: float) -> None:
        link = self._opener.take(timeout_s)
        if link is None:
            if self._opener.idle() and not self._opener.stopped.is_set():
                if not self._opener.reconnect:
                    self.finished = True
                else:
                    self._opener.start(backoff(self._opener.attempt))
            return
        assert isinstance(link, BoardLink)
        self.link = link
        self._connections += 1
        if self._connections > 1:
            self.reconnects += 1
        self._opener.attempt = 0
        self._frames.new_connection()
        self._last_report = self._clock()
        self._set_state(STATE_STREAMING, "")
        log.info("%s", _("balance board {serial} connected").format(serial=link.serial or "?"))
        if link.others:
            log.warning("%s", _("more than one balance board is on; reading {serial}, not "
                                "{others} (board://?serial=ADDRESS picks one)").format(
                                    serial=link.serial or "?", others=", ".join(link.others)))

    def _lost(self, why: str) -> None:
        link, self.link = self.link, None
        if link is not None:
            close_quietly(link, "board")
        self._set_state(STATE_LOST, why)
        if not self._opener.reconnect:
            self.finished = True
            return
        self._opener.start(delay_s=backoff(self._opener.attempt))
        self._opener.attempt += 1

    def _set_state(self, state: str, why: str) -> None:
        if (state, why) != (self.state, self.state_reason) and state == STATE_LOST:
            log.warning("%s", _("balance board: {why}; looking for it again").format(why=why))
        self.state, self.state_reason = state, why

    # -- the tick side ------------------------------------------------------------------------
    @property
    def device_ok(self) -> bool:
        return self.state == STATE_STREAMING

    @property
    def battery_bars(self) -> int | None:
        """0 to 4 bars from the last report (None before one), read when asked, not per
        report."""
        link = self.link
        if self._battery is None or link is None:
            return None
        return wiimote.battery_bars(self._battery, link.calibration.battery_reference)

    def status(self) -> str:
        if self.state == STATE_STREAMING:
            level = self.battery_bars
            bars = "" if level is None else ", " + _("battery {bars}/4").format(bars=level)
            return _("board streaming") + bars + (
                ", " + _("{count} reconnects").format(count=self.reconnects)
                if self.reconnects else "")
        if self.state == STATE_LOST:
            return _("board lost ({why}); looking for it").format(why=self.state_reason)
        return _("looking for the balance board")

    def close(self) -> None:
        self._opener.close()
        link, self.link = self.link, None
        if link is not None:
            close_quietly(link, "board")
        super().close()


def describe_board(url: SourceUrl) -> SourceInfo:
    """The user's own board, in kg: its factory calibration replaces the tare."""
    return SourceInfo(layout=BOARD, device=True, unit=UNIT_KG)


def open_board(url: SourceUrl, **kw: Any) -> Source:
    """``board://`` (the first board found) or ``board://?serial=ADDRESS``; ``turned=1``;
    ``via=hid`` or ``via=evdev`` (default: Linux's own driver when it has a board and no
    ``serial`` is named, else hidapi)."""
    serial = url.params.pop("serial", None) or None
    turned = url.take_bool("turned", False)
    via = url.take_choice("via", "auto", ("auto", "hid", "evdev"))
    url.reject_unused()
    if "api" not in kw and (via == "evdev" or (
            via == "auto" and serial is None and sys.platform.startswith("linux"))):
        from bridge.sources.board_evdev import EvdevBoardSource, find_board_inputs

        if via == "evdev" or find_board_inputs():
            return EvdevBoardSource(url.text, turned=turned)
    return BoardSource(url.text, serial=serial, turned=turned, **kw)
