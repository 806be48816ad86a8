"""A Wii Balance Board at the byte level, written from its public documentation alone
(wiibrew.org's "Wiimote" and "Wii Balance Board" pages), not from bridge/protocols/wiimote.py.

It stands in for hidapi's ``hid`` module (``enumerate``, ``device``), because no Bluetooth HID
device can be reached here: it takes the host's output reports as bytes and answers with the
input reports a board sends, so the source's whole bring-up and decoding run against it.
"""

from __future__ import annotations

import threading
import time

# a real board's factory calibration (wiibrew's example), readings at 0, 17 and 34 kg in the
# order of the data reports: top-right, bottom-right, top-left, bottom-left
CAL_0 = (0x07C3, 0x3CF8, 0x048C, 0x296B)
CAL_17 = (0x0ED2, 0x4384, 0x0B3A, 0x3069)
CAL_34 = (0x15E9, 0x4A10, 0x11EF, 0x376E)
BATTERY_REFERENCE = 0x69
BOARD_ID = bytes((0x00, 0x00, 0xA4, 0x20, 0x04, 0x02))


class FakeBoard:
    """One board (or, with ``extension=False``, a Wii Remote with nothing plugged in)."""

    def __init__(self, serial: str = "00:1f:32:00:00:01", extension: bool = True,
                 product: str = "Nintendo RVL-WBC-01") -> None:
        self.serial = serial
        self.extension = extension
        self.product = product
        self.on = True               # switched on and in range
        self.silent = False          # on, but no reports reach the host (out of range)
        # the user's load on each corner, kg: top-right, bottom-right, top-left, bottom-left
        self.kg = [0.0, 0.0, 0.0, 0.0]
        self.battery = BATTERY_REFERENCE + 0x1A      # four bars
        self.leds = 0
        self.mode: int | None = None                 # the data reporting mode asked for
        self.initialised = False
        self.writes: list[bytes] = []                # every output report, as received
        self.opened = 0
        self.lock = threading.Lock()
        self._pending: list[bytes] = []
        self._memory = bytearray(0x100)              # the extension's registers 0xA400xx
        self._memory[0x20] = 0x01
        self._memory[0x21] = BATTERY_REFERENCE
        for i, row in enumerate((CAL_0, CAL_17, CAL_34)):
            for c, v in enumerate(row):
                self._memory[0x24 + 8 * i + 2 * c: 0x26 + 8 * i + 2 * c] = v.to_bytes(2, "big")
        self._memory[0x60] = 0x1C                    # the reference temperature

    # -- what the test does to the board ----------------------------------------------------
    def press_power(self) -> None:
        """The front button: the board sends a status report, which ends the reporting mode
        until the host sets it again (wiibrew)."""
        with self.lock:
            self._pending.append(self._status())
            self.mode = None

    def raw(self) -> list[int]:
        out = []
        for c in range(4):
            kg = self.kg[c]
            c0, c17, c34 = CAL_0[c], CAL_17[c], CAL_34[c]
            r = c0 + kg * (c17 - c0) / 17 if kg < 17 else c17 + (kg - 17) * (c34 - c17) / 17
            out.append(max(0, min(0xFFFF, round(r))))
        return out

    # -- the protocol -------------------------------------------------------------------------
    def _status(self) -> bytes:
        flags = (0x02 if self.extension else 0x00) | (self.leds & 0xF0)
        return bytes((0x20, 0x00, 0x00, flags, 0x00, 0x00, 0xC0))

    def receive(self, report: bytes) -> None:
        self.writes.append(report)
        rid, payload = report[0], report[1:]
        if rid == 0x11:
            self.leds = payload[0] & 0xF0
        elif rid == 0x12:
            self.mode = payload[1]
        elif rid == 0x15:
            self._pending.append(self._status())
            self.mode = None
        elif rid == 0x16:
            space, address, size = payload[0], int.from_bytes(payload[1:4], "big"), payload[4]
            if space & 0x04 and address >> 8 == 0xA400:
                data = payload[5:5 + size]
                self._memory[address & 0xFF: (address & 0xFF) + size] = data
                if address == 0xA400FB and data == b"\x00" and self._memory[0xF0] == 0x55:
                    self.initialised = True
            self._pending.append(bytes((0x22, 0x00, 0x00, 0x16, 0x00)))
        elif rid == 0x17:
            address, size = int.from_bytes(payload[1:4], "big"), int.from_bytes(payload[4:6],
                                                                                   "big")
            self._answer_read(address, size)

    def _answer_read(self, address: int, size: int) -> None:
        if address >> 8 != 0xA400 or not self.extension:
            self._pending.append(bytes((0x21, 0x00, 0x00, 0xF8)) + address.to_bytes(3, "big")[1:]
                                 + bytes(16))
            return
        memory = bytearray(self._memory)
        memory[0xFA:0x100] = BOARD_ID if self.initialised else b"\xff" * 6
        at = address & 0xFF
        while size > 0:
            n = min(16, size)
            chunk = bytes(memory[at:at + n]).ljust(16, b"\x00")
            self._pending.append(bytes((0x21, 0x00, 0x00, ((n - 1) << 4) | 0x0))
                                 + (0xA400 + at & 0xFFFF).to_bytes(2, "big") + chunk)
            at += n
            size -= n

    def next_report(self) -> bytes | None:
        with self.lock:
            if self._pending:
                return self._pending.pop(0)
            if self.mode == 0x34:
                data = b"".join(v.to_bytes(2, "big") for v in self.raw())
                ext = data + bytes((0x19, 0x00, self.battery)) + bytes(8)
                return bytes((0x34, 0x00, 0x00)) + ext
        return None


class FakeDevice:
    """hidapi's ``hid.device`` over one FakeBoard."""

    def __init__(self, api: FakeHid) -> None:
        self._api = api
        self.board: FakeBoard | None = None

    def open_path(self, path: bytes) -> None:
        board = self._api.by_path.get(path)
        if board is None or not board.on:
            raise OSError("open failed")
        board.opened += 1
        self.board = board

    def write(self, data: list[int] | bytes) -> int:
        board = self.board
        if board is None or not board.on:
            raise OSError("write error")
        board.receive(bytes(data))
        return len(data)

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        board = self.board
        if board is None or not board.on:
            raise OSError("read error")
        report = None if board.silent else board.next_report()
        if report is None:
            time.sleep(timeout_ms / 1000.0)
            return []
        self._api.reports += 1
        return list(report[:max_length])

    def close(self) -> None:
        self.board = None


class FakeHid:
    """hidapi's module ``hid``: the boards that are paired and on."""

    def __init__(self, *boards: FakeBoard) -> None:
        self.boards = list(boards)
        self.reports = 0

    @property
    def by_path(self) -> dict[bytes, FakeBoard]:
        return {f"/dev/hidraw-fake{i}".encode(): b for i, b in enumerate(self.boards)}

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, object]]:
        if (vendor_id, product_id) != (0x057E, 0x0306):
            return []
        return [{"path": path, "vendor_id": 0x057E, "product_id": 0x0306,
                 "product_string": b.product, "serial_number": b.serial}
                for path, b in self.by_path.items() if b.on]

    def device(self) -> FakeDevice:
        return FakeDevice(self)
