"""The live status on a terminal (quiet when the output is not a TTY): a short first line
(source, rate, feet, heading, waist, travel) and one line per pose source and output, each
cut to the terminal's width (bridge/liveview.py); ``format_status`` is the same as one line,
for the summary a run prints at its end."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

from bridge.core.i18n import _
from bridge.runtime.status import Status
from bridge.sinks.base import Sink, Tick
from bridge.ui.liveview import LiveBlock

STATUS_PERIOD_S = 0.2
PLAIN_PERIOD_S = 5.0    # without a terminal (piped, a service): one plain line this often


def format_status(status: Status) -> str:
    """One line: source, rate in, contacts, heading, waist, travel, bad frames, sinks."""
    return " | ".join(_parts(status, flat=True))


def status_lines(status: Status) -> list[str]:
    """The live panel: the estimate's line, then one line per pose source and output."""
    return _parts(status, flat=False)


def _parts(status: Status, flat: bool) -> list[str]:
    parts = [status.device]
    if status.activity:
        parts[0] += f" [{status.activity}]"
    parts.append(_("in {rate:5.1f} Hz").format(rate=status.rate_in_hz))
    if status.link:
        parts.append(status.link)
    if status.cells:
        parts.append(status.cells)
    rig = status.rig
    if not status.ready:
        b = status.baseline
        if b is not None and b.problem and b.progress == 0.0:
            parts.append(_("waiting: stand on both slippers"))
        elif b is not None:
            parts.append(_("baseline: stand still {done:.1f}/{seconds:.1f} s").format(
                done=b.progress * b.seconds, seconds=b.seconds))
    elif not status.occupied:
        parts.append(_("nobody on the slippers: the avatar stands still"))
    elif rig is not None:
        w = rig.waist.position
        travel = math.hypot(rig.travel.position[0], rig.travel.position[2])
        parts.append(_("feet R:{right} L:{left}").format(
            right=_("down") if rig.contact_r else _("up  "),
            left=_("down") if rig.contact_l else _("up  ")))
        parts.append(_("heading {heading:+7.1f} deg").format(heading=rig.heading_deg))
        parts.append(_("waist x{x:+6.2f} z{z:+6.2f} m").format(x=w[0], z=w[2]))
        parts.append(_("travel {travel:5.2f} m").format(travel=travel))
    parts.append(_("bad {count}").format(count=status.bad_frames))
    more = []
    if status.missing:
        more.append(status.missing)
    if status.recenter_in_s is not None:
        more.append(_("recentre in {seconds:.0f} s: look straight ahead").format(
            seconds=status.recenter_in_s))
    for name, text in status.poses:
        more.append(f"{name}: {text}")
    for o in status.outputs:
        if o.state:
            more.append(f"{o.name}: {o.state}")
    if flat:
        return parts + more
    return [" | ".join(parts)] + ["  " + m for m in more]


class StatusLine(Sink):
    """Rewrites one terminal line a few times a second; without a terminal (piped, run as a
    service) writes one plain line every PLAIN_PERIOD_S instead, so a log shows the bridge is
    alive (issue 32). ``bind`` it to the service's ``status`` before running."""

    name = "status"
    is_output = False

    def __init__(self, stream: TextIO | None = None, force: bool = False,
                 clock: Callable[[], float] = time.monotonic, plain: bool = True) -> None:
        super().__init__(clock=clock)
        self.stream = stream or sys.stderr
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        # no terminal, but somewhere to write (None under pythonw): the plain lines
        self.plain = plain and not self.enabled and self.stream is not None
        self._next = 0.0
        self._plain_next: float | None = None
        self._status: Callable[[], Status] | None = None
        self._view = LiveBlock(self.stream, force=force) if self.enabled else None

    def bind(self, status: Callable[[], Status]) -> None:
        """Read the status from ``status`` (``Service.status``)."""
        self._status = status

    def _idle(self, now: float) -> None:
        self._redraw(now)    # a stalled device must show as such, not freeze the old line

    def _write(self, tick: Tick) -> None:
        self._redraw(tick.wall_s)

    def _redraw(self, now: float) -> None:
        if self._status is None:
            return
        if self.plain:
            self._plain_line(now)
            return
        if not self.enabled:
            return
        if now < self._next:
            return
        self._next = now + STATUS_PERIOD_S
        if self._view is None:
            self._view = LiveBlock(self.stream, force=True)
        self._view.draw("\n".join(status_lines(self._status())))

    def _plain_line(self, now: float) -> None:
        if self._plain_next is None:        # the first one a period after the start
            self._plain_next = now + PLAIN_PERIOD_S
        if now < self._plain_next or self._status is None:
            return
        self._plain_next = now + PLAIN_PERIOD_S
        try:
            self.stream.write(format_status(self._status()) + "\n")
            self.stream.flush()
        except (OSError, ValueError):       # the reader went away: the bridge runs on
            self.plain = False

    def close(self) -> None:
        if self._view is not None:
            # the run prints its own summary line: the panel goes, nothing is left half-drawn
            self._view.clear()
            self._view = None
