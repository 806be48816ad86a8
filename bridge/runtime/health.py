"""The service's health in one word and a few lines, for the tray (and later the dashboard).

``assess`` runs in the tick thread (a Service observer) and returns an immutable Health, so the
tray's thread only ever reads a finished snapshot, never the service's live counters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from bridge.core.i18n import N_, _
from bridge.sinks.base import HEALTH_ERROR, HEALTH_NO_RECEIVER

if TYPE_CHECKING:
    from bridge.runtime.service import Service

STATE_RUNNING = "running"
STATE_NO_DEVICE = "no device"
STATE_NO_RECEIVER = "no receiver"
STATE_PAUSED = "paused"
STATE_CALIBRATING = "calibrating"
STATE_ERROR = "error"
STATES = (STATE_RUNNING, STATE_NO_DEVICE, STATE_NO_RECEIVER, STATE_PAUSED, STATE_CALIBRATING,
          STATE_ERROR)
# each state as the user reads it (the states themselves are names the icons are keyed by)
STATE_NAMES = {STATE_RUNNING: N_("running"), STATE_NO_DEVICE: N_("no device"),
               STATE_NO_RECEIVER: N_("no receiver"), STATE_PAUSED: N_("paused"),
               STATE_CALIBRATING: N_("calibrating"), STATE_ERROR: N_("error")}
NO_FRAMES_AFTER_S = 1.0     # a device that sent nothing for this long counts as absent


@dataclass(frozen=True)
class Health:
    state: str
    summary: str                  # one line: the icon's tooltip
    lines: tuple[str, ...] = ()   # the menu's status lines

    def title(self) -> str:
        return _("slipper-bridge: {state} - {summary}").format(
            state=_(STATE_NAMES.get(self.state, self.state)), summary=self.summary)


def assess(service: Service, now: float) -> Health:
    src = service.source
    last_frame_wall_s = service.stats.last_frame_wall_s
    lines = [_device_line(service, now, last_frame_wall_s)]
    stats = service.stats
    lines.append(_("Rate: {rate:.0f} Hz in, {dropped} dropped, {bad} bad frames").format(
        rate=stats.rate_in_hz, dropped=src.dropped_frames, bad=src.bad_frames))
    est = _estimate_line(service)
    if est:
        lines.append(est)
    sinks = [s for s in service.sinks if s.is_output]
    for s in sinks:
        lines.append(s.name + ": " + (_("paused") if s.paused else s.state()))
    if service.last_calibration:
        lines.append(service.last_calibration)

    silent = last_frame_wall_s is None or now - last_frame_wall_s > NO_FRAMES_AFTER_S
    health = {s.name: s.health() for s in sinks}
    if service.calibrating is not None:
        return Health(STATE_CALIBRATING, service.calibrating.line(),
                      (service.calibrating.line(), *lines))
    if service.needs_calibration:
        return Health(STATE_ERROR, _("no calibration: choose Calibrate in this menu"),
                      (_("No calibration: choose Calibrate"), *lines))
    if service.paused:
        return Health(STATE_PAUSED, _("the avatar stands still"), tuple(lines))
    if src.finished or not src.device_ok or silent:
        why = src.state_reason or (_("ended") if src.finished else _("no frames"))
        return Health(STATE_NO_DEVICE, _("no slippers ({why})").format(why=why), tuple(lines))
    broken = [n for n, h in health.items() if h == HEALTH_ERROR]
    if broken:
        return Health(STATE_ERROR, _("{outputs} failing").format(outputs=", ".join(broken)),
                      tuple(lines))
    missing = [n for n, h in health.items() if h == HEALTH_NO_RECEIVER]
    if missing:
        return Health(STATE_NO_RECEIVER, _("nobody receives {outputs}").format(
            outputs=", ".join(missing)), tuple(lines))
    if not service.ready:
        return Health(STATE_RUNNING, _("stand still on both slippers (baseline)"),
                      tuple(lines))
    # the summary (the tooltip) holds no live figures: each change of it is an icon update,
    # which some backends (xorg) run through their event loop; the figures are in the lines
    return Health(STATE_RUNNING, _("tracking and walking"), tuple(lines))


def _device_line(service: Service, now: float, last_frame_wall_s: float | None) -> str:
    src = service.source
    link = src.status()
    if link:
        return _("Device: {device} ({status})").format(device=src.describe(), status=link)
    if last_frame_wall_s is None or now - last_frame_wall_s > NO_FRAMES_AFTER_S:
        return _("Device: {device} (no frames)").format(device=src.describe())
    return _("Device: {device}").format(device=src.describe())


def _estimate_line(service: Service) -> str:
    if not service.ready:
        b = service.baseline
        if b is None:
            return ""
        return _("Baseline: stand still {done:.1f}/{seconds:.1f} s").format(
            done=b.progress * b.seconds, seconds=b.seconds)
    rig = service.stats.last_rig
    if rig is None:
        return ""
    travel = math.hypot(rig.travel.position[0], rig.travel.position[2])
    feet = {(True, True): N_("Feet R down L down"), (True, False): N_("Feet R down L up"),
            (False, True): N_("Feet R up L down"), (False, False): N_("Feet R up L up")}
    return _("{feet}, heading {heading:+.0f} deg, travel {travel:.2f} m").format(
        feet=_(feet[(rig.contact_r, rig.contact_l)]), heading=rig.heading_deg, travel=travel)
