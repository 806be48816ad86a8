"""The slipper device over a serial port (USB), or any pyserial URL.

``serial://PORT?baud=N`` (``serial://COM3``, ``serial:///dev/ttyUSB0``), a bare port name
(``COM3``, ``/dev/ttyACM0``) or a pyserial URL (``loop://``, ``socket://host:port``,
``rfc2217://host:port``, ``hwgrep://PATTERN``) -- ports are opened with ``serial_for_url``.

The tick's own thread reads the port: it decodes frames (bridge.protocols.slipper), turns the
device's sequence numbers into steady sample times (SampleClock) and returns LoadFrames of raw
HX711 codes. When the port goes away (unplugged) it says so, and a background thread reopens it
with backoff until it returns (sources/serial_link.py: opening, reading, backoff); the service
keeps ticking meanwhile (and VRChat's axes go to 0 on the idle ticks).
Garbage, CRC errors, sequence gaps and channels that stop reporting are counted, never raised.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from bridge.core.errors import ConfigError
from bridge.core.frames import SATURATED_SHIFT, LoadFrame
from bridge.core.i18n import N_, _
from bridge.protocols.slipper import (
    FLAG_BOOT,
    IDENTIFY_REQUEST,
    INT24_MAX,
    INT24_MIN,
    FrameDecoder,
    Identity,
    SampleFrame,
)
from bridge.sources.base import UNIT_COUNTS, Source
from bridge.sources.sample_clock import SampleClock
from bridge.sources.serial_link import (
    PortOpener,
    SerialPort,
    backoff,
    close_quietly,
    port_reader,
    reason,
    serial_for_url,
)
from bridge.sources.urls import SourceUrl, parse_source_url

log = logging.getLogger(__name__)

DEFAULT_BAUD = 250_000
NOMINAL_RATE_HZ = 80.0
QUEUE_LEN = 64                 # a hard cap; the age limit below normally acts first
MAX_AGE_S = 0.05               # a frame that waited this long is skipped when a newer one waits:
                               # a slow tick skips frames (counted) instead of falling behind
READ_TIMEOUT_S = 0.02
IDENTIFY_TIMEOUT_S = 1.0

# an HX711 code on a rail (INT24_MIN, INT24_MAX of the protocol): saturated, or a floating input
SILENCE_S = 1.0          # an open port that gives no valid frame for this long is reopened
STARTUP_GRACE_S = 3.0    # ... counted from the first frame; before it, this long


class _Silent(Exception):
    """The port is open but nothing valid comes out of it."""

STATE_CONNECTING = "connecting"
STATE_STREAMING = "streaming"
STATE_SILENT = "silent"
STATE_LOST = "lost"
# each state as the user reads it
STATE_NAMES = {STATE_CONNECTING: N_("connecting"), STATE_STREAMING: N_("streaming"),
               STATE_SILENT: N_("silent"), STATE_LOST: N_("lost")}


class SlipperSerialSource(Source):
    """Reads in the caller's thread; only opening a port (which may block for seconds on a
    Bluetooth COM port or an rfc2217 server) runs in a short-lived thread.

    One thread for both reading and the tick means one wake-up per frame: a reader thread
    handing frames to the tick cost a second wake-up and a lock hand-over for every frame,
    about a third of the bridge's CPU at 100 frames/s (docs/performance.md).
    """

    rate_hz: float

    unit = UNIT_COUNTS

    def __init__(self, port: str, baud: int = DEFAULT_BAUD, url: str | None = None,
                 reconnect: bool = True, clock: Callable[[], float] = time.monotonic,
                 open_port: Callable[[str, int], SerialPort] = serial_for_url,
                 wait_for_device: bool = False) -> None:
        super().__init__(url or port)
        self.port = port
        self.baud = baud
        self.rate_hz = NOMINAL_RATE_HZ
        self.reconnect = reconnect
        self._clock = clock
        self._open_port = open_port
        self.decoder = FrameDecoder()
        self.sample_clock = SampleClock(NOMINAL_RATE_HZ)
        self._dropped_before = 0      # what earlier sample clocks counted (a new connection,
                                      # a new rate): the count a user sees never goes back
        self.identity: Identity | None = None
        self.state = STATE_CONNECTING
        self._streamed = False      # a frame came once: a later loss is a lost connection
        self.state_reason = ""
        self.reconnects = 0
        self.queue_drops = 0
        self.channel_faults = [0] * self.layout.n
        self.faulty_now = 0           # bit k: channel k gave no reading in the latest frame
        self.saturated_now = 0        # bit k: channel k's code is on the converter's rail
        self.channel_saturations = [0] * self.layout.n
        self.duplicates = 0
        self._t0: float | None = None
        self._t_last: float | None = None
        self._t_offset = 0.0
        self._frames_this_connection = 0
        self._queue: deque[tuple[float, LoadFrame]] = deque()   # (arrival, frame)
        self._ser: SerialPort | None = None      # the port being read (the caller's thread)
        self._read: Callable[[float], bytes] | None = None
        self._asked = self._last_frame = 0.0
        self._connections = 0
        # opening (which may block for seconds) runs in a short-lived thread: serial_link.py
        self._opener = PortOpener(port, baud, open_port, reconnect,
                                  lambda why: self._set_state(STATE_LOST, why))
        if wait_for_device:
            self._opener.start(delay_s=0.0)
        else:
            # Open once now, so a mistyped or absent port is a clear error at start-up; later
            # losses (unplugging) are retried in the background.
            try:
                self._adopt(open_port(port, baud))
            except Exception as e:
                raise ConfigError(_(
                    "cannot open the serial port {port}: {reason} ('slipper-bridge ports' lists "
                    "the serial ports; add ?wait=1 to wait for the device)").format(
                        port=port, reason=reason(e))) from None

    # -- reading (the caller's thread) --------------------------------------------------------
    def _read_internal(self, timeout_s: float | None) -> LoadFrame | None:
        # the deadline is wall time: ``clock`` (injectable) only stamps arrivals
        end = time.monotonic() + (READ_TIMEOUT_S if timeout_s is None else timeout_s)
        q = self._queue
        if q and self._ser is not None:
            self._poll(0.0)     # frames left from before: take in what arrived meanwhile
        while True:
            if q:
                # The output follows the input: a frame that has waited more than MAX_AGE_S
                # is skipped and counted when a newer one waits. A tick that falls behind (a
                # loaded machine) so skips frames instead of working them off one by one with
                # a growing lag; a burst that arrived together (a Bluetooth or network link, a
                # USB adapter's latency timer) is worked off at once, none skipped.
                if len(q) > 1:
                    now = self._clock()
                    while len(q) > 1 and now - q[0][0] > MAX_AGE_S:
                        q.popleft()
                        self.queue_drops += 1
                return q.popleft()[1]
            left = end - time.monotonic()
            if left <= 0 or self.finished or self._opener.stopped.is_set():
                return None
            if self._ser is None:
                self._wait_for_port(left)
            else:
                self._poll(min(left, READ_TIMEOUT_S))

    def _poll(self, timeout_s: float) -> None:
        """One read from the open port: frames go to the queue; a lost or silent port is
        closed and reopened in the background."""
        assert self._read is not None
        try:
            data = self._read(timeout_s)
            now = self._clock()
            if (self.identity is None and now - self._asked > IDENTIFY_TIMEOUT_S
                    and self._ser is not None):
                self._ser.write(IDENTIFY_REQUEST)
                self._asked = now
            frames_before = self._frames_this_connection
            if data:
                self._feed(data, now)
            if self._frames_this_connection != frames_before:
                self._last_frame = now
                return
            # an Uno or Nano resets when the port opens: give its bootloader time first
            limit = SILENCE_S if self._frames_this_connection else STARTUP_GRACE_S
            if now - self._last_frame > limit:
                # Open, but no valid frame: a hung adapter or device. Reopen the port.
                raise _Silent(f"no valid frame for {limit:g} s")
        except _Silent as e:
            self._lost(STATE_SILENT, str(e))
        except Exception as e:   # unplugged: SerialException / OSError from read
            self._lost(STATE_LOST, reason(e))

    def _adopt(self, ser: SerialPort) -> None:
        """Start streaming from a freshly opened port: a new connection is a new stream (no
        half frame, no sequence to continue), and source time goes on from the last one."""
        self._ser = ser
        self._read = port_reader(ser)
        self._connections += 1
        if self._connections > 1:
            self.reconnects += 1
        self._set_state(STATE_CONNECTING)
        self.decoder = FrameDecoder(stats=self.decoder.stats)
        self._new_sample_clock()
        self._t_offset = self._t_last + 1.0 / self.rate_hz if self._t_last is not None else 0.0
        self._t0 = None
        self._frames_this_connection = 0
        self._asked = self._last_frame = self._clock()
        try:
            ser.write(IDENTIFY_REQUEST)
        except Exception as e:
            self._lost(STATE_LOST, reason(e))

    def _lost(self, state: str, reason: str) -> None:
        self._set_state(state, reason)
        streamed = self._frames_this_connection > 0
        self._close_port()
        if not self.reconnect:
            self.finished = True
            return
        # Back off unless the connection really streamed: a port that opens and fails at once
        # (a socket:// peer that hangs up) must not spin.
        if streamed:
            self._opener.attempt = 0
            self._opener.start(delay_s=0.0)
        else:
            self._opener.start(delay_s=backoff(self._opener.attempt))
            self._opener.attempt += 1

    def _wait_for_port(self, timeout_s: float) -> None:
        opener = self._opener
        ser = opener.take(timeout_s)
        if ser is not None:
            if opener.stopped.is_set():
                close_quietly(ser, self.port)
            else:
                self._adopt(ser)
        elif opener.idle() and not self.finished and not opener.stopped.is_set():
            if not self.reconnect:
                self.finished = True            # the opener gave up (reconnect=False)
            else:                               # nobody is opening: start again
                opener.start(backoff(opener.attempt))

    # -- the tick side ------------------------------------------------------------------------
    def describe(self) -> str:
        return self.url

    @property
    def dropped_frames(self) -> int:
        return self._dropped_before + self.sample_clock.dropped + self.queue_drops

    def _new_sample_clock(self) -> None:
        """A new stream's clock (a reconnect, a new rate); its predecessor's count is kept."""
        self._dropped_before += self.sample_clock.dropped
        self.sample_clock = SampleClock(self.rate_hz)

    @property
    def crc_errors(self) -> int:
        return self.decoder.stats.crc_errors

    @property
    def device_ok(self) -> bool:
        return self.state == STATE_STREAMING

    def status(self) -> str:
        """A few words for the status line: link state, identity, errors, dead cells."""
        st = self.decoder.stats
        state = (_("waiting for the slippers") if self.state == STATE_LOST and not self._streamed
                 else _(STATE_NAMES.get(self.state, self.state)))
        parts = [_("{state} ({reason})").format(state=state, reason=self.state_reason)
                 if self.state_reason else state]
        dropped = self._dropped_before + self.sample_clock.dropped
        if dropped:
            parts.append(_("{count} dropped").format(count=dropped))
        if self.queue_drops:
            parts.append(_("{count} skipped (the tick fell behind)").format(
                count=self.queue_drops))
        if st.crc_errors:
            parts.append(_("{count} CRC errors").format(count=st.crc_errors))
        if st.garbage_bytes:
            parts.append(_("{count} garbage bytes").format(count=st.garbage_bytes))
        if self.reconnects:
            parts.append(_("{count} reconnects").format(count=self.reconnects))
        if self.faulty_now:
            parts.append(_("no reading from {cells}").format(
                cells=self.layout.describe(self.faulty_now)))
        if self.saturated_now:
            parts.append(_("{cells} saturated (a broken wire?)").format(
                cells=self.layout.describe(self.saturated_now)))
        return ", ".join(parts)

    def close(self) -> None:
        """Call from the thread that reads (the service closes its source in its own tick
        thread); from another thread, stop the service instead."""
        self._opener.close()
        self._close_port()

    def _set_state(self, state: str, reason: str = "") -> None:
        if (state, reason) != (self.state, self.state_reason):
            # a link going and coming back is always said, however often (logs.py)
            if state in (STATE_LOST, STATE_SILENT):
                # a device not there yet was never lost: it is waited for
                what = ("silent" if state == STATE_SILENT else "connection lost"
                        if self._streamed else "not there yet")
                log.warning("slippers on %s: %s (%s); retrying", self.port, what, reason,
                            extra={"always": True})
            elif state == STATE_STREAMING:
                self._streamed = True
                log.info("slippers on %s: streaming", self.port, extra={"always": True})
        self.state, self.state_reason = state, reason

    def _close_port(self) -> None:
        ser, self._ser, self._read = self._ser, None, None
        if ser is not None:
            close_quietly(ser, self.port)

    def _feed(self, data: bytes, now: float) -> None:
        for frame in self.decoder.feed(data):
            if isinstance(frame, Identity):
                self._identified(frame)
            else:
                self._sample(frame, now)

    def _identified(self, ident: Identity) -> None:
        if ident != self.identity:
            log.info("%s: %s", self.port, ident.describe())
        self.identity = ident
        if ident.rate_hz > 0 and abs(ident.rate_hz - self.rate_hz) > 0.5:
            self.rate_hz = float(ident.rate_hz)
            self._new_sample_clock()

    def _sample(self, f: SampleFrame, arrival: float) -> None:
        self._set_state(STATE_STREAMING)
        self._frames_this_connection += 1
        t = self.sample_clock.update(f.seq, arrival, boot=bool(f.flags & FLAG_BOOT))
        if t is None:           # the same frame again (an echo, a resend): not a new sample
            self.duplicates += 1
            return
        if self._t0 is None:
            self._t0 = t - self._t_offset
        self.faulty_now = f.faults
        if f.faults:
            for k in range(self.layout.n):
                if f.faults & (1 << k):
                    self.channel_faults[k] += 1
        saturated = 0
        if max(f.values) >= INT24_MAX or min(f.values) <= INT24_MIN:   # rarely: look closer
            for k, v in enumerate(f.values):
                if v >= INT24_MAX or v <= INT24_MIN:
                    saturated |= 1 << k
                    self.channel_saturations[k] += 1
        self.saturated_now = saturated
        t_rel = t - self._t0
        if self._t_last is not None and t_rel <= self._t_last:
            t_rel = self._t_last + 1e-6      # source time never goes backwards, reconnects too
        self._t_last = t_rel
        frame = LoadFrame(t_s=t_rel, values=tuple(map(float, f.values)), seq=f.seq,
                          status=f.faults | (f.flags << 8) | (saturated << SATURATED_SHIFT))
        q = self._queue
        if len(q) >= QUEUE_LEN:
            q.popleft()
            self.queue_drops += 1
        q.append((arrival, frame))


def is_serial_target(text: str) -> bool:
    """True for a bare port name (COM3, /dev/ttyUSB0) that should open as a serial port."""
    return "://" not in text and bool(text.strip())


def open_serial(url: SourceUrl, **kw: Any) -> SlipperSerialSource:
    """``serial://PORT?baud=N`` or a pyserial URL scheme (loop://, socket://, hwgrep://...)."""
    if url.scheme == "serial":
        if not url.target:
            raise ConfigError(f"{url.text}: " + _("give a port, e.g. serial://COM3 or "
                                                  "serial:///dev/ttyUSB0"))
        baud = url.take_int("baud", DEFAULT_BAUD, 300, 4_000_000)
        wait = url.take_bool("wait", False)
        url.reject_unused()
        return SlipperSerialSource(url.target, baud, url=url.text, wait_for_device=wait, **kw)
    # a pyserial URL: handed over whole, its own options included
    return SlipperSerialSource(url.text, DEFAULT_BAUD, url=url.text, **kw)


def open_bare_port(port: str, **kw: Any) -> SlipperSerialSource:
    return open_serial(parse_source_url(f"serial://{port}"), **kw)
