"""The service's health in one word and a few lines, for the tray and the dashboard.

``assess`` reads one tick's status snapshot (runtime/status.py) and returns an immutable
Health; it never sees the service itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.core.i18n import N_, _
from bridge.runtime.status import Status
from bridge.sinks.base import HEALTH_ERROR, HEALTH_NO_RECEIVER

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


def assess(status: Status, now: float, menu: bool = True) -> Health:
    """The state, the tooltip and the menu's lines, from one tick's snapshot. ``menu``: the
    tray has a menu to point at (False: a backend that runs only the default entry)."""
    last_frame_wall_s = status.last_frame_wall_s
    lines = [_device_line(status, now, last_frame_wall_s)]
    lines.append(_("Rate: {rate:.0f} Hz in, {dropped} dropped, {bad} bad frames").format(
        rate=status.rate_in_hz, dropped=status.dropped_frames, bad=status.bad_frames))
    est = _estimate_line(status)
    if est:
        lines.append(est)
    if status.cells:
        lines.append(status.cells)
    for o in status.outputs:
        lines.append(o.name + ": " + (_("paused") if o.paused else o.state))
    if status.missing:
        lines.append(status.missing)
    if status.last_calibration:
        lines.append(status.last_calibration)

    silent = last_frame_wall_s is None or now - last_frame_wall_s > NO_FRAMES_AFTER_S
    health = {o.name: o.health for o in status.outputs}
    if status.calibrating is not None:
        return Health(STATE_CALIBRATING, status.calibrating.line(),
                      (status.calibrating.line(), *lines))
    if status.needs_calibration:
        return Health(STATE_ERROR, _("no calibration: choose Calibrate in this menu") if menu
                      else _("no calibration: run 'slipper-bridge calibrate' or open the "
                             "dashboard"),
                      (_("No calibration: choose Calibrate"), *lines))
    if status.paused:
        return Health(STATE_PAUSED, _("the avatar stands still"), tuple(lines))
    if status.finished or not status.device_ok or silent:
        why = status.state_reason or (_("ended") if status.finished else _("no frames"))
        return Health(STATE_NO_DEVICE, _("no slippers ({why})").format(why=why), tuple(lines))
    broken = [n for n, h in health.items() if h == HEALTH_ERROR]
    if broken:
        return Health(STATE_ERROR, _("{outputs} failing").format(outputs=", ".join(broken)),
                      tuple(lines))
    missing = [n for n, h in health.items() if h == HEALTH_NO_RECEIVER]
    if missing:
        return Health(STATE_NO_RECEIVER, _("nobody receives {outputs}").format(
            outputs=", ".join(missing)), tuple(lines))
    if not status.ready:
        return Health(STATE_RUNNING, _("stand still on both slippers (baseline)"),
                      tuple(lines))
    # the summary (the tooltip) holds no live figures: each change of it is an icon update,
    # which some backends (xorg) run through their event loop; the figures are in the lines
    if not status.occupied:
        return Health(STATE_RUNNING, _("nobody on the slippers: the avatar stands still"),
                      tuple(lines))
    if status.cells:
        return Health(STATE_RUNNING, _("a load cell is failing: walking, without turns"),
                      tuple(lines))
    return Health(STATE_RUNNING, _("tracking and walking"), tuple(lines))


def _device_line(status: Status, now: float, last_frame_wall_s: float | None) -> str:
    if status.link:
        return _("Device: {device} ({status})").format(device=status.device, status=status.link)
    if last_frame_wall_s is None or now - last_frame_wall_s > NO_FRAMES_AFTER_S:
        return _("Device: {device} (no frames)").format(device=status.device)
    return _("Device: {device}").format(device=status.device)


def _estimate_line(status: Status) -> str:
    if not status.ready:
        b = status.baseline
        if b is None:
            return ""
        return _("Baseline: stand still {done:.1f}/{seconds:.1f} s").format(
            done=b.progress * b.seconds, seconds=b.seconds)
    rig = status.rig
    if rig is None:
        return ""
    if not status.occupied:
        return _("Nobody on the slippers")
    travel = math.hypot(rig.travel.position[0], rig.travel.position[2])
    feet = {(True, True): N_("Feet R down L down"), (True, False): N_("Feet R down L up"),
            (False, True): N_("Feet R up L down"), (False, False): N_("Feet R up L up")}
    return _("{feet}, heading {heading:+.0f} deg, travel {travel:.2f} m").format(
        feet=_(feet[(rig.contact_r, rig.contact_l)]), heading=rig.heading_deg, travel=travel)
