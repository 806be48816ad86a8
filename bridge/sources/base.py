"""The Source role: something that yields timestamped frames of loads, one per cell of its
sensor layout (``layout``: the slippers' eight unless it says otherwise).

The base class owns the shared work (timeout loop, validation, counting bad frames, pacing);
a backend fills in ``_read_internal``. Bad frames are counted and skipped, never raised.
What a source is before it is opened (its layout, whether it is the user's own device, its
unit) is a ``SourceInfo``: the command line asks it of a URL (``sources.describe_source``)
instead of guessing from the scheme.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from bridge.core.calibration import Calibration
from bridge.core.frames import LoadFrame
from bridge.core.layout import SLIPPERS, SensorLayout

UNIT_KG = "kg"
UNIT_COUNTS = "counts"


@dataclass(frozen=True)
class SourceInfo:
    """What a source is, known from its URL before it is opened."""

    layout: SensorLayout = SLIPPERS
    # the user's own hardware: its calibration is the user's file, and a calibration of it
    # replaces that file (not a simulation's, nor a recording's)
    device: bool = True
    # UNIT_COUNTS: raw converter codes, which need a calibration with a tare to be loads
    unit: str = UNIT_COUNTS

    @property
    def needs_tare(self) -> bool:
        return self.unit == UNIT_COUNTS


class Source:
    """Base of every source. Use as a context manager; ``read()`` returns a frame or None."""

    unit: str = UNIT_KG
    rate_hz: float | None = None
    # the cells its frames give, in order (core/layout.py)
    layout: SensorLayout = SLIPPERS
    # a simulated user who does what each calibration step asks (``follow_calibration_step``)
    follows_calibration: bool = False
    # what a simulated user is doing now, for the status line (None: no simulated user)
    current_activity: str | None = None
    # why the device link is in the state it is in ("unplugged"), for the tray; "" if no reason
    state_reason: str = ""

    def __init__(self, url: str) -> None:
        self.url = url
        self.frames_read = 0
        self.bad_frames = 0
        self.finished = False  # a finite source (replay, scripted scenario) has ended
        # why a finite source ended early (a broken file): raised by the run when it is over
        self.error: Exception | None = None

    def read(self, timeout_s: float | None = None) -> LoadFrame | None:
        """The next valid frame, or None on timeout or end. Invalid frames are counted, skipped."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            frame = self._read_internal(remaining)
            if frame is None:
                return None
            if (len(frame.values) == self.layout.n and math.isfinite(frame.t_s)
                    and all(math.isfinite(v) for v in frame.values)):
                self.frames_read += 1
                return frame
            self.bad_frames += 1
            if deadline is not None and time.monotonic() >= deadline:
                return None

    def _read_internal(self, timeout_s: float | None) -> LoadFrame | None:
        raise NotImplementedError

    def describe(self) -> str:
        return self.url

    def status(self) -> str:
        """The device link's state in a few words, for the status line, the tray and the
        dashboard ("" for a source without a link of its own)."""
        return ""

    def follow_calibration_step(self, step: str | None, cell_mass_kg: float | None = None
                                ) -> None:
        """Do what calibration step ``step`` asks (None: go back to what this source did
        before). Only a simulated user can (``follows_calibration``); a device ignores it."""

    def first_run_calibration(self) -> Calibration | None:
        """The calibration a new user of this source takes before the first run (stand, walk,
        twists), when the source can take it by itself: a simulated user does, on a twin of
        its slippers, so that a run without a calibration file starts calibrated as a real
        user's first run does. None: it cannot (a device needs the user)."""
        return None

    @property
    def dropped_frames(self) -> int:
        """Frames the device sent that never reached the tick (sequence gaps, a full queue)."""
        return 0

    @property
    def crc_errors(self) -> int:
        """Frames the device sent that failed their checksum (a device with a wire format)."""
        return 0

    @property
    def device_ok(self) -> bool:
        """False while a device source has no working link (unplugged, silent)."""
        return not self.finished

    def close(self) -> None:
        """Release the device or file. Safe to call twice."""

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class IteratorSource(Source):
    """A source over an iterator of frames, optionally paced to the wall clock.

    Pacing is kept apart from generation (as python-can's MessageSync re-times any message
    iterable): the frames carry their own ``t_s`` and, when ``paced``, each is released when the
    wall clock reaches it. ``clock`` and ``sleep`` are injectable for tests.
    """

    def __init__(self, url: str, frames: Iterator[LoadFrame], paced: bool = True,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, speed: float = 1.0) -> None:
        super().__init__(url)
        if not speed > 0:
            raise ValueError("speed must be positive")
        self._frames = frames
        self.paced = paced
        self.speed = speed
        self._clock = clock
        self._sleep = sleep
        self._t0_wall: float | None = None
        self._t0_src: float | None = None
        self._pending: LoadFrame | None = None

    def _read_internal(self, timeout_s: float | None) -> LoadFrame | None:
        if self._pending is None:
            self._pending = next(self._frames, None)
            if self._pending is None:
                self.finished = True
                return None
        frame = self._pending
        if self.paced:
            now = self._clock()
            if self._t0_wall is None:
                self._t0_wall, self._t0_src = now, frame.t_s
            assert self._t0_src is not None
            wait = (self._t0_wall + (frame.t_s - self._t0_src) / self.speed) - now
            if wait > 0:
                if timeout_s is not None and wait > timeout_s:
                    self._sleep(timeout_s)
                    return None
                self._sleep(wait)
        self._pending = None
        return frame
