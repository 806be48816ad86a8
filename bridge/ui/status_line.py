"""The live status on a terminal (quiet when the output is not a TTY): a short first line
(source, rate, feet, heading, waist, travel) and one line per pose source and output, each
cut to the terminal's width (bridge/liveview.py); ``format_status`` is the same as one line,
for the summary a run prints at its end."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, TextIO

from bridge.core.i18n import _
from bridge.sinks.base import Sink, Tick
from bridge.ui.liveview import LiveBlock

if TYPE_CHECKING:
    from bridge.runtime.service import Service

STATUS_PERIOD_S = 0.2


def format_status(service: Service) -> str:
    """One line: source, rate in, contacts, heading, waist, travel, bad frames, sinks."""
    return " | ".join(_parts(service, flat=True))


def status_lines(service: Service) -> list[str]:
    """The live panel: the estimate's line, then one line per pose source and output."""
    return _parts(service, flat=False)


def _parts(service: Service, flat: bool) -> list[str]:
    src = service.source
    parts = [src.describe()]
    if src.current_activity:
        parts[0] += f" [{src.current_activity}]"
    parts.append(_("in {rate:5.1f} Hz").format(rate=service.stats.rate_in_hz))
    link = src.status()
    if link:
        parts.append(link)
    cells = service.cell_health.describe()
    if cells:
        parts.append(cells)
    rig = service.stats.last_rig
    if not service.ready:
        b = service.baseline
        if b is not None and b.problem and b.progress == 0.0:
            parts.append(_("waiting: stand on both slippers"))
        elif b is not None:
            parts.append(_("baseline: stand still {done:.1f}/{seconds:.1f} s").format(
                done=b.progress * b.seconds, seconds=b.seconds))
    elif rig is not None:
        w = rig.waist.position
        travel = math.hypot(rig.travel.position[0], rig.travel.position[2])
        parts.append(_("feet R:{right} L:{left}").format(
            right=_("down") if rig.contact_r else _("up  "),
            left=_("down") if rig.contact_l else _("up  ")))
        parts.append(_("heading {heading:+7.1f} deg").format(heading=rig.heading_deg))
        parts.append(_("waist x{x:+6.2f} z{z:+6.2f} m").format(x=w[0], z=w[2]))
        parts.append(_("travel {travel:5.2f} m").format(travel=travel))
    parts.append(_("bad {count}").format(count=src.bad_frames))
    more = []
    if service.recenter_at is not None:
        left = max(0.0, service.recenter_at - service._clock())
        more.append(_("recentre in {seconds:.0f} s: look straight ahead").format(seconds=left))
    for ps in service.pose_sources:
        st = ps.status()
        if st:
            more.append(f"{ps.name}: {st}")
    for s in service.sinks:
        state = s.state() if s.is_output else ""
        if state:
            more.append(f"{s.name}: {state}")
    if flat:
        return parts + more
    return [" | ".join(parts)] + ["  " + m for m in more]


class StatusLine(Sink):
    """Rewrites one terminal line a few times a second. Bind it to the service before running."""

    name = "status"
    is_output = False

    def __init__(self, stream: TextIO | None = None, force: bool = False,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        self.stream = stream or sys.stderr
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self._clock = clock
        self._next = 0.0
        self._service: Service | None = None
        self._view = LiveBlock(self.stream, force=force) if self.enabled else None

    def bind(self, service: Service) -> None:
        self._service = service

    def _idle(self) -> None:
        self._redraw()       # a stalled device must show as such, not freeze the old line

    def _write(self, tick: Tick) -> None:
        self._redraw()

    def _redraw(self) -> None:
        if not self.enabled or self._service is None:
            return
        now = self._clock()
        if now < self._next:
            return
        self._next = now + STATUS_PERIOD_S
        if self._view is None:
            self._view = LiveBlock(self.stream, force=True)
        self._view.draw("\n".join(status_lines(self._service)))

    def close(self) -> None:
        if self._view is not None:
            # the run prints its own summary line: the panel goes, nothing is left half-drawn
            self._view.clear()
            self._view = None
