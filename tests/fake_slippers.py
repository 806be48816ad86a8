"""A fake slipper device on a real pty, for tests of the serial source (no firmware involved;
the firmware itself is tested in simavr). It streams samples frames at a set rate, answers
identify requests, and can be unplugged (its pty closed) and plugged back (a new pty behind the
same stable symlink, as /dev/serial/by-id/... names behave)."""

from __future__ import annotations

import contextlib
import os
import random
import select
import threading
import time
import tty
from pathlib import Path

from bridge.protocols.slipper import (
    FLAG_BOOT,
    FrameDecoder,
    encode_identity,
    encode_samples,
)


def pattern(k: int, n: int) -> int:
    return k * 100_000 - 400_000 + n


class FakeSlippers:
    def __init__(self, link: Path, rate_hz: float = 80.0, garbage_every: int = 0,
                 dead_channel: int | None = None, flip_every: int = 0,
                 saturated_channel: int | None = None, trickle: bool = False,
                 burst: int = 1) -> None:
        self.link = Path(link)
        self.rate_hz = rate_hz
        self.garbage_every = garbage_every
        self.dead_channel = dead_channel
        self.flip_every = flip_every              # flip one bit in every Nth frame
        self.flipped = 0
        self.saturated_channel = saturated_channel  # this channel reads the converter's rail
        self.trickle = trickle                    # write each frame in many small pieces
        self.burst = burst                        # hold frames back, write this many at once
        self._held = b""
        self._rng = random.Random(7)
        self._restart_pending = False
        self.sent = 0
        self.identify_requests = 0
        self._seq = 0
        self._skip_pending = 0
        self._boot = True
        self._master: int | None = None
        self._slave: int | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- plugging -------------------------------------------------------------------------------
    def plug(self, restart: bool = False) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()
        self.link.symlink_to(os.ttyname(slave))
        with self._lock:
            self._master, self._slave = master, slave
            if restart:
                self._seq, self._boot = 0, True

    def skip(self, frames: int) -> None:
        """Leave ``frames`` sequence numbers out, as frames lost on the wire (applied by the
        streaming thread, the only one that counts)."""
        self._skip_pending += frames

    def restart(self) -> None:
        """The firmware restarts without the port closing (a watchdog, a brown-out): its
        sequence starts again at 0 with the boot flag."""
        self._restart_pending = True

    def unplug(self) -> None:
        with self._lock:
            m, s = self._master, self._slave
            self._master = self._slave = None
        for fd in (m, s):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()

    # -- streaming ------------------------------------------------------------------------------
    def start(self) -> FakeSlippers:
        self.plug()
        self._thread = threading.Thread(target=self._loop, name="fake-slippers", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.unplug()

    def _loop(self) -> None:
        next_t = time.monotonic()
        dec = FrameDecoder()
        while not self._stop.is_set():
            period = 1.0 / self.rate_hz       # may be changed by the test
            with self._lock:
                master = self._master
            if master is None:
                time.sleep(0.01)
                next_t = time.monotonic()
                continue
            r, _, _ = select.select([master], [], [], 0)
            if r:
                with contextlib.suppress(OSError):
                    # the host's identify requests count as "other frames" for its decoder
                    dec.feed(os.read(master, 256))
                    if dec.stats.other_frames > self.identify_requests:
                        self.identify_requests = dec.stats.other_frames
                        os.write(master, encode_identity((1, 0, 0), int(self.rate_hz)))
            now = time.monotonic()
            if now < next_t:
                time.sleep(min(0.01, next_t - now))
                continue
            next_t = max(next_t + period, now - period)
            if self._restart_pending:      # applied here, by the only thread that counts
                self._restart_pending = False
                self._seq, self._boot = 0, True
            if self._skip_pending:
                skip, self._skip_pending = self._skip_pending, 0
                self._seq = (self._seq + skip) & 0xFFFF
            n = self._seq
            values = [pattern(k, n) for k in range(8)]
            faults = 0
            if self.dead_channel is not None:
                faults = 1 << self.dead_channel
                values[self.dead_channel] = 0
            if self.saturated_channel is not None:
                values[self.saturated_channel] = 0x7FFFFF
            data = encode_samples(n, values, faults, FLAG_BOOT if self._boot else 0)
            if self.garbage_every and n % self.garbage_every == 0:
                data = b"\x00\xa5garbage" + data
            if self.flip_every and n % self.flip_every == 0:
                bit = self._rng.randrange(len(data) * 8)
                flipped = bytearray(data)
                flipped[bit // 8] ^= 1 << (bit % 8)
                data = bytes(flipped)
                self.flipped += 1
            try:
                if self.trickle:       # 4 bytes a write: the host sees many short reads
                    for i in range(0, len(data), 4):
                        os.write(master, data[i:i + 4])
                        time.sleep(0.00005)
                elif self.burst > 1:   # a Bluetooth or network link: several frames at once
                    self._held += data
                    if (n + 1) % self.burst == 0:
                        os.write(master, self._held)
                        self._held = b""
                else:
                    os.write(master, data)
            except OSError:
                continue
            self._boot = False
            self._seq = (n + 1) & 0xFFFF
            self.sent += 1

