"""Serial ports, and which of them are slippers (the identify request of docs/protocol.md)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from bridge.protocols.slipper import IDENTIFY_REQUEST, FrameDecoder, Identity

PROBE_TIMEOUT_S = 2.0   # an Uno or Nano resets when the port opens; its bootloader takes 0.5-1.5 s


@dataclass(frozen=True)
class PortInfo:
    device: str
    vid_pid: str
    description: str


@dataclass(frozen=True)
class FoundSlippers:
    device: str
    identity: Identity


def list_ports() -> list[PortInfo]:
    from serial.tools import list_ports as lp

    out = []
    for p in sorted(lp.comports(), key=lambda p: p.device):
        vid_pid = f"{p.vid:04X}:{p.pid:04X}" if p.vid is not None and p.pid is not None else "-"
        out.append(PortInfo(p.device, vid_pid, p.description or "-"))
    return out


def probe(url: str, baud: int = 250_000, timeout_s: float = PROBE_TIMEOUT_S) -> Identity | None:
    """Ask ``url`` who it is; the Identity of slippers, or None (no answer, not slippers)."""
    return probe_why(url, baud, timeout_s)[0]


def probe_why(url: str, baud: int = 250_000, timeout_s: float = PROBE_TIMEOUT_S
              ) -> tuple[Identity | None, str]:
    """``probe``, and why there is no Identity: "" when the port opened but no slippers
    answered, else why it could not be opened (one line)."""
    import serial

    try:
        ser = serial.serial_for_url(url, baudrate=baud, timeout=0.05, write_timeout=0.5)
    except (serial.SerialException, OSError, ValueError) as e:
        return None, _open_failure(url, e)
    return _ask(ser, timeout_s), ""


def _open_failure(url: str, e: Exception) -> str:
    import errno

    err = getattr(e, "errno", None)
    if err == errno.ENOENT or "No such file" in str(e) or "FileNotFoundError" in str(e):
        return "no such port"
    if err == errno.EACCES or "Permission denied" in str(e) or "PermissionError" in str(e):
        return ("permission denied (on Linux, add your user to the 'dialout' group and log in "
                "again)")
    if err == errno.EBUSY or "busy" in str(e).lower():
        return "in use by another program"
    return " ".join(str(e).split())[:200] or type(e).__name__


def _ask(ser: Any, timeout_s: float) -> Identity | None:
    import serial

    dec = FrameDecoder()
    try:
        end = time.monotonic() + timeout_s
        next_ask = 0.0
        while time.monotonic() < end:
            now = time.monotonic()
            if now >= next_ask:
                ser.write(IDENTIFY_REQUEST)
                next_ask = now + 0.2
            for f in dec.feed(ser.read(256)):
                if isinstance(f, Identity):
                    return f
    except (serial.SerialException, OSError):
        return None
    finally:
        ser.close()
    return None


def find_slippers(baud: int = 250_000) -> FoundSlippers | None:
    for info in list_ports():
        ident = probe(info.device, baud)
        if ident is not None:
            return FoundSlippers(info.device, ident)
    return None
