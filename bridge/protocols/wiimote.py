"""The Wii Remote HID protocol as a Wii Balance Board speaks it: pure codecs, no I/O.

Worked out from the public documentation (wiibrew.org's "Wiimote" and "Wii Balance Board"
pages) and checked against what the Linux kernel's hid-wiimote driver does; the fake board in
the tests is written from the same documentation alone. Every buffer here starts with its
report ID, as hidapi reads and writes them (no Bluetooth HIDP header byte).

Host -> board (output reports; bit 0 of the first payload byte is the rumble, always 0):
    0x11 LL                        LEDs (0x10: LED 1, the board's only one)
    0x12 TT MM                     data reporting: TT 0x04 = continuous, MM the mode (0x34)
    0x15 00                        status request (answered by 0x20)
    0x16 SS A2 A1 A0 NN D*16       write NN bytes at A2A1A0; SS 0x04 = registers
    0x17 SS A2 A1 A0 N1 N0         read N1N0 bytes (answered by 0x21 reports of <= 16)
Board -> host (input reports; BB BB the core buttons, A = 0x0008 the power button):
    0x20 BB BB LF 00 00 VV         status: LF 0x02 = an extension is connected, VV battery
    0x21 BB BB SE AH AL D*16       read data: S+1 bytes (high nibble), E error (low nibble)
    0x22 BB BB RR EE               acknowledge of output report RR, EE 0 = done
    0x34 BB BB E*19                buttons and 19 extension bytes: the board's data

The board's 19 extension bytes: four 16-bit big-endian readings, top-right, bottom-right,
top-left, bottom-left ("top" is the edge away from the power button), the temperature, a
padding byte and the battery. Its factory calibration, in the registers at 0xA40024, is the
four readings at 0 kg, at 17 kg and at 34 kg (24 bytes, the same order); a reading is kg by
the straight line through the two calibration points around it. Its extension identifier at
0xA400FA is 00 00 A4 20 04 02.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

VENDOR_ID = 0x057E
PRODUCT_IDS = (0x0306, 0x0330)     # the Wii Remote (and the board), the Wii Remote Plus
BOARD_NAME = "Nintendo RVL-WBC-01"

SET_LEDS, SET_REPORTING, STATUS_REQUEST, WRITE_MEMORY, READ_MEMORY = 0x11, 0x12, 0x15, 0x16, 0x17
STATUS, READ_DATA, ACKNOWLEDGE = 0x20, 0x21, 0x22
MODE_BUTTONS_EXT19 = 0x34
CONTINUOUS = 0x04
REGISTERS = 0x04
LED_1 = 0x10
FLAG_EXTENSION = 0x02
BUTTON_A = 0x0008                  # on the board: the power button on its front

EXT_INIT_1 = (0xA400F0, b"\x55")   # the extension's unencrypted start (two writes)
EXT_INIT_2 = (0xA400FB, b"\x00")
EXT_ID_ADDRESS, EXT_ID_SIZE = 0xA400FA, 6
BOARD_EXT_ID = bytes.fromhex("0000a4200402")
CALIBRATION_ADDRESS, CALIBRATION_SIZE = 0xA40020, 32   # 4 bytes (battery reference), 24, CRC
REFERENCE_KG = (0.0, 17.0, 34.0)

# the board's corners in its reports' order
TOP_RIGHT, BOTTOM_RIGHT, TOP_LEFT, BOTTOM_LEFT = range(4)


def set_leds(mask: int) -> bytes:
    return bytes((SET_LEDS, mask & 0xF0))


def set_reporting(mode: int = MODE_BUTTONS_EXT19, continuous: bool = True) -> bytes:
    return bytes((SET_REPORTING, CONTINUOUS if continuous else 0x00, mode))


def request_status() -> bytes:
    return bytes((STATUS_REQUEST, 0x00))


def write_registers(address: int, data: bytes) -> bytes:
    if not 1 <= len(data) <= 16:
        raise ValueError("a write carries 1 to 16 bytes")
    return (bytes((WRITE_MEMORY, REGISTERS)) + address.to_bytes(3, "big")
            + bytes((len(data),)) + data.ljust(16, b"\x00"))


def read_registers(address: int, size: int) -> bytes:
    return (bytes((READ_MEMORY, REGISTERS)) + address.to_bytes(3, "big")
            + size.to_bytes(2, "big"))


@dataclass(frozen=True)
class Status:
    buttons: int
    extension: bool
    battery: int          # the raw byte (a board's says little: BoardData.battery is better)


@dataclass(frozen=True)
class ReadData:
    buttons: int
    error: int            # 0 done, 7 a write-only register, 8 no such address
    address: int          # its low 16 bits, as the report gives them
    data: bytes


@dataclass(frozen=True)
class Acknowledge:
    buttons: int
    report: int
    error: int


@dataclass(frozen=True)
class BoardData:
    buttons: int
    raw: tuple[int, int, int, int]   # top-right, bottom-right, top-left, bottom-left
    temperature: int
    battery: int


Report = Status | ReadData | Acknowledge | BoardData


def _buttons(r: bytes) -> int:
    return int.from_bytes(r[1:3], "big") & 0x1F9F


def parse(report: bytes) -> Report | None:
    """One input report, or None for one this bridge does not read (or a short one)."""
    if not report:
        return None
    rid = report[0]
    if rid == STATUS and len(report) >= 7:
        return Status(_buttons(report), bool(report[3] & FLAG_EXTENSION), report[6])
    if rid == READ_DATA and len(report) >= 22:
        size = (report[3] >> 4) + 1
        return ReadData(_buttons(report), report[3] & 0x0F,
                        int.from_bytes(report[4:6], "big"), bytes(report[6:6 + size]))
    if rid == ACKNOWLEDGE and len(report) >= 5:
        return Acknowledge(_buttons(report), report[3], report[4])
    if rid == MODE_BUTTONS_EXT19 and len(report) >= 14:
        tr, br, tl, bl = struct.unpack_from(">4H", report, 3)
        return BoardData(_buttons(report), (tr, br, tl, bl), report[11], report[13])
    return None


def battery_bars(battery: int, reference: int) -> int:
    """0 (empty) to 4 bars from the data reports' battery byte and the calibration's
    reference for it (as the board's own Wii Fit shows them)."""
    level = battery - reference
    if level <= 0:
        return 0
    for bars, below in ((1, 0x0F), (2, 0x14), (3, 0x19)):
        if level < below:
            return bars
    return 4


@dataclass(frozen=True)
class BoardCalibration:
    """The board's factory calibration: each corner's reading at 0, 17 and 34 kg."""

    at: tuple[tuple[int, int, int, int], ...]       # (0 kg, 17 kg, 34 kg), corners each
    battery_reference: int = 0x69

    @staticmethod
    def from_registers(data: bytes) -> BoardCalibration:
        """From the 32 bytes at 0xA40020 (or the 24 of the table alone at 0xA40024). Raises
        ValueError for a table no board has: readings that do not grow with the load."""
        if len(data) >= 28:
            reference, table = data[1], data[4:28]
        elif len(data) == 24:
            reference, table = 0x69, data
        else:
            raise ValueError(f"a board's calibration is 24 or 32 bytes, not {len(data)}")
        at = tuple(struct.unpack_from(">4H", table, 8 * i) for i in range(3))
        for corner in range(4):
            c0, c17, c34 = (at[i][corner] for i in range(3))
            if not c0 < c17 < c34:
                raise ValueError(f"corner {corner}: readings {c0}, {c17}, {c34} at 0, 17 and "
                                 "34 kg do not grow with the load")
        return BoardCalibration(at, reference)

    def kg(self, raw: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
        """Each corner's load: the straight line through the two calibration points around
        its reading (extended past 34 kg, and below 0 kg, where it reads a little less than
        nothing: the loads' own checks judge that)."""
        a0, a17, a34 = self.at
        out = []
        for corner in range(4):
            r, c0, c17, c34 = raw[corner], a0[corner], a17[corner], a34[corner]
            if r < c17:
                out.append(17.0 * (r - c0) / (c17 - c0))
            else:
                out.append(17.0 + 17.0 * (r - c17) / (c34 - c17))
        return (out[0], out[1], out[2], out[3])
