"""A serial port as the slipper source uses it: opened by pyserial (any of its URLs), read with
as few system calls as the platform allows, and reopened in a short-lived thread with backoff
when it goes away.

Opening runs off the reading thread because it may block for seconds (a Bluetooth COM port, an
rfc2217 server); reading stays in the caller's thread (sources/slipper_serial.py says why).
"""

from __future__ import annotations

import errno
import logging
import os
import select
import threading
from collections.abc import Callable
from typing import Any, Protocol

log = logging.getLogger("bridge.sources.slipper_serial")

READ_CHUNK = 4096
BACKOFF_S = (0.25, 0.5, 1.0, 2.0, 4.0)


class SerialPort(Protocol):
    """What the source needs of a port: pyserial's ``Serial`` (any of its URL handlers), or a
    test's fake. ``in_waiting`` is read where the port has it."""

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes, /) -> int | None: ...

    def close(self) -> None: ...


READ_TIMEOUT_S = 0.02


def serial_for_url(url: str, baud: int) -> SerialPort:
    import serial

    port: SerialPort = serial.serial_for_url(url, baudrate=baud, timeout=READ_TIMEOUT_S,
                                             write_timeout=0.5)
    return port


def backoff(attempt: int) -> float:
    """The wait before the next open after ``attempt`` failed ones."""
    return BACKOFF_S[min(attempt, len(BACKOFF_S) - 1)]


def close_quietly(ser: SerialPort, port: str) -> None:
    try:
        ser.close()
    except Exception as e:
        log.debug("closing %s: %s", port, e)


def reason(e: BaseException) -> str:
    """An exception as a few words for the user (its first line)."""
    text = str(e) or type(e).__name__
    return text.splitlines()[0][:120]


def port_reader(ser: SerialPort) -> Callable[[float], bytes]:
    """A function that waits up to the given time for bytes and returns what has arrived.

    A POSIX serial port (a USB adapter, a pty) is read straight from its descriptor: one
    select and one read per wake-up take everything that is there. pyserial's ``read`` makes
    two passes with an ioctl, a select and a read for each frame, which at 100 frames/s was a
    third of the bridge's CPU. Every other port (Windows, socket://, loop://, rfc2217://) goes
    through pyserial.
    """
    try:
        from serial.serialposix import Serial as PosixSerial
    except ImportError:           # Windows: no serialposix
        PosixSerial = None
    # exactly the POSIX class: subclasses (spy:// logs what it reads) keep their own read
    port: Any = ser               # pyserial has no types: its fd is read as it is
    fd = port.fd if PosixSerial is not None and type(ser) is PosixSerial else None
    if fd is not None:

        def read_fd(timeout_s: float) -> bytes:
            ready, _w, _x = select.select((fd,), (), (), timeout_s)
            if not ready:
                return b""
            try:
                data = os.read(fd, READ_CHUNK)
            except OSError as e:
                if e.errno in (errno.EAGAIN, errno.EINTR):
                    return b""
                raise
            if not data:     # readable with nothing to read: the device is gone (Linux)
                raise OSError(errno.EIO, "device reports readiness to read but returned no "
                              "data (device disconnected?)")
            return data

        return read_fd

    def read_pyserial(timeout_s: float) -> bytes:   # the port's own timeout applies
        waiting = getattr(ser, "in_waiting", 0)
        if not waiting and timeout_s <= 0:
            return b""                # only asked what is there already
        return ser.read(waiting or 1)

    return read_pyserial


class PortOpener:
    """Opens one port in a short-lived thread, retrying with backoff (``attempt`` failed opens
    in a row so far), and hands the open port to the reading thread (``take``). A failed open
    is told to ``on_failure`` with its reason."""

    def __init__(self, port: str, baud: int, open_port: Callable[[str, int], SerialPort],
                 reconnect: bool, on_failure: Callable[[str], None]) -> None:
        self.port, self.baud = port, baud
        self.reconnect = reconnect
        self.attempt = 0
        self.stopped = threading.Event()
        self._open_port = open_port
        self._on_failure = on_failure
        self._lock = threading.Lock()
        self._opened = threading.Condition(self._lock)
        self._handed: SerialPort | None = None   # a port the thread opened
        self._thread: threading.Thread | None = None
        self._opening = False                    # the thread is at work (under _lock)

    def start(self, delay_s: float) -> None:
        """Open the port after ``delay_s`` (unless an open is under way already)."""
        with self._lock:
            if self._opening:
                return
            self._opening = True
        self._thread = threading.Thread(target=self._run, args=(delay_s,),
                                        name=f"open {self.port}", daemon=True)
        self._thread.start()

    def take(self, timeout_s: float) -> SerialPort | None:
        """The port opened meanwhile, waiting up to ``timeout_s`` for one."""
        with self._opened:
            if self._handed is None:
                self._opened.wait(timeout_s)
            ser, self._handed = self._handed, None
        return ser

    def idle(self) -> bool:
        """Nobody is opening the port, and nothing opened waits to be taken."""
        with self._lock:
            return not self._opening and self._handed is None

    def close(self) -> None:
        """Stop opening; a port opened and not taken is closed."""
        self.stopped.set()
        with self._opened:
            self._opened.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._opened:
            handed, self._handed = self._handed, None
        if handed is not None:
            close_quietly(handed, self.port)

    def _run(self, delay_s: float) -> None:
        attempt = self.attempt
        ser = None
        try:
            if self.stopped.wait(delay_s):
                return
            while not self.stopped.is_set():
                try:
                    ser = self._open_port(self.port, self.baud)
                    return
                except Exception as e:
                    self._on_failure(reason(e))
                    if not self.reconnect:
                        return
                    self.stopped.wait(backoff(attempt))
                    attempt += 1
        finally:
            with self._opened:
                self._opening = False
                if ser is not None and self.stopped.is_set():
                    # close() gave up waiting for a slow open (a Bluetooth COM port): the
                    # port is closed here, not left open till the process ends
                    close_quietly(ser, self.port)
                elif ser is not None:
                    self._handed = ser
                self._opened.notify_all()
