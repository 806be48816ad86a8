"""Source time that never goes backwards, for the estimator, the sinks and a recording.

A jump back (a replay spliced from two files, a device that reset without saying so) is
counted, logged, and the timeline continues one nominal period after the last frame.
"""

from __future__ import annotations

import dataclasses
import logging

from bridge.core.frames import LoadFrame

log = logging.getLogger("bridge.runtime.service")

NOMINAL_DT_S = 0.0125          # a source that does not say its rate: the firmware's 80 Hz


class SourceTimeline:
    """Places each frame of one source on a timeline that only goes forward."""

    def __init__(self, rate_hz: float | None, describe: str) -> None:
        self._dt = 1.0 / rate_hz if rate_hz else NOMINAL_DT_S
        self._describe = describe
        self._offset = 0.0              # added to source time after a jump back
        self._last: float | None = None
        self.jumps = 0                  # frames whose source time went backwards (re-timed)

    def place(self, frame: LoadFrame) -> LoadFrame:
        t = frame.t_s + self._offset
        last = self._last
        if last is not None and t <= last:
            self.jumps += 1
            # (repeats are held back by the log's throttle, bridge.core.logs)
            log.warning("%s: source time did not advance (%.3f s back); continuing from the "
                        "last frame (%d such frames)", self._describe, last - t, self.jumps)
            self._offset += last - t + self._dt
            t = frame.t_s + self._offset
        self._last = t
        return frame if t == frame.t_s else dataclasses.replace(frame, t_s=t)
