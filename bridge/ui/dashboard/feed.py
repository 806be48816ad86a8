"""What the dashboard shows, as one JSON snapshot per published tick.

``DashboardFeed`` is a Service observer: it runs in the tick thread, reads the tick's status
snapshot there (runtime/status.py), and publishes it as JSON (already encoded) at most
``rate_hz`` times a second. The HTTP threads only ever read finished snapshots, and wait for
the next one on a condition, so a slow browser never slows the tick.

A snapshot's words (the state, the health lines, the outputs' states, the calibration's
instructions) are in the language of the page that reads it: one snapshot per language that
an open page speaks (``languages``, set by the server), built with ``i18n.speaking``.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

from bridge.core import i18n
from bridge.core.layout import MODEL_LEFT, MODEL_RIGHT
from bridge.estimator.stance import centre_of_pressure
from bridge.runtime.health import NO_FRAMES_AFTER_S, assess
from bridge.runtime.status import Status

if TYPE_CHECKING:
    from bridge.runtime.service import Service

PUBLISH_HZ = 60.0


def _r(v: float, nd: int = 4) -> float | None:
    return round(v, nd) if math.isfinite(v) else None


class DashboardFeed:
    def __init__(self, service: Service, rate_hz: float = PUBLISH_HZ,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.service = service
        self.period_s = 1.0 / rate_hz
        self._clock = clock
        self._next = 0.0
        self._cond = threading.Condition()
        self._seq = 0
        self._data: dict[str, bytes] = {}
        self._published_at: float | None = None
        self.closed = False
        # whether anyone looks: with no page open no snapshot is built (set by the server)
        self.wanted: Callable[[], bool] = lambda: True
        # the languages the open pages speak (set by the server; the user's by default)
        self.languages: Callable[[], Iterable[str]] = lambda: (i18n.language(),)
        service.observers.append(self.observe)

    # -- tick thread ------------------------------------------------------------------------------
    def observe(self, status: Callable[[], Status]) -> None:
        now = self._clock()
        if now < self._next or not self.wanted():
            return
        # on schedule, not "a period after the last one": ticks come every 10-12.5 ms, and
        # the latter would publish only every second one of a 60 Hz period
        self._next = max(self._next + self.period_s, now - self.period_s / 2)
        data = {}
        for lang in sorted(set(self.languages())):
            # the user's own language needs no switching (``_`` then costs what it did)
            with (contextlib.nullcontext() if lang == i18n.language() else i18n.speaking(lang)):
                data[lang] = json.dumps(snapshot(status(), now), separators=(",", ":")).encode()
        with self._cond:
            self._seq += 1
            self._data = data
            self._published_at = now
            self._cond.notify_all()

    # -- any thread -------------------------------------------------------------------------------
    def _in(self, lang: str | None) -> bytes:
        """The current snapshot in ``lang`` (None: the user's), or {} before there is one."""
        d = self._data
        return d.get(lang or i18n.language()) or next(iter(d.values()), b"{}")

    def latest(self, lang: str | None = None) -> tuple[int, bytes]:
        with self._cond:
            return self._seq, self._in(lang)

    def fresh(self, max_age_s: float, timeout_s: float, lang: str | None = None) -> bytes:
        """A snapshot at most ``max_age_s`` old, waiting up to ``timeout_s`` for one (the
        feed only publishes while someone looks, so the last one may be old)."""
        with self._cond:
            now = self._clock()
            if (self._published_at is not None and now - self._published_at <= max_age_s
                    and (lang or i18n.language()) in self._data):
                return self._in(lang)
            seq = self._seq
            self._cond.wait_for(lambda: self._seq != seq or self.closed, timeout_s)
            return self._in(lang)

    def wait_newer(self, seq: int, timeout_s: float, lang: str | None = None
                   ) -> tuple[int, bytes]:
        """The first snapshot after ``seq`` in ``lang`` (or the current one after
        ``timeout_s``): a page that has just asked for a language waits for the first snapshot
        in it rather than get one in another."""
        want = lang or i18n.language()
        with self._cond:
            self._cond.wait_for(lambda: (self._seq != seq and want in self._data)
                                or self.closed, timeout_s)
            return self._seq, self._in(lang)

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()
        if self.observe in self.service.observers:
            self.service.observers.remove(self.observe)


def snapshot(status: Status, now: float) -> dict[str, Any]:
    """Everything the page draws, from one tick's status."""
    health = assess(status, now)
    last = status.last_frame_wall_s
    # a device gone quiet shows no loads, rather than its last ones as if they were live
    silent = last is None or now - last > NO_FRAMES_AFTER_S
    loads = None if silent else status.loads_kg
    standing = status.standing_kg
    out: dict[str, Any] = {
        "t": _r(now, 3),
        "state": health.state, "summary": health.summary, "lines": list(health.lines),
        "mode": status.mode, "paused": status.paused,
        "device": {"name": status.device, "rate_hz": _r(status.rate_in_hz, 1),
                   "frames": status.frames, "dropped": status.dropped_frames,
                   "bad": status.bad_frames, "crc": status.crc_errors,
                   "status": status.link},
        "loads": [_r(v, 3) for v in loads] if loads is not None else None,
        # which cell each load is ("slippers": L0-L7; core/layout.py)
        "layout": {"name": status.layout.name, "cells": list(status.layout.names)},
        "standing": [_r(v, 3) for v in standing] if standing is not None else None,
        "cop": None, "rig": None, "axes": None,
        "sinks": [{"name": o.name, "state": "paused" if o.paused else o.state,
                   "health": o.health} for o in status.outputs],
        "calibration": _calibration(status),
        # the VRChats found, to choose from; null: no discovery runs
        "vrchats": None if status.vrchat_prefer is None else {
            "prefer": status.vrchat_prefer,
            "found": [{"name": v.name, "host": v.host, "port": v.port, "here": v.here,
                       "chosen": v.chosen} for v in status.vrchats]},
    }
    if loads is not None:
        cop = []
        model = status.layout.to_feet(loads)         # each foot's corners (core/layout.py)
        for cells in (model[MODEL_RIGHT], model[MODEL_LEFT]):
            c = centre_of_pressure(cells)
            cop.append(None if c is None or sum(cells) < 1.0 else [_r(c[0]), _r(c[1])])
        out["cop"] = {"r": cop[0], "l": cop[1]}
    rig = status.rig
    if rig is not None:
        def pose(p: Any, yaw: float) -> list[float | None]:
            x, y, z = p.position
            return [_r(x), _r(y), _r(z), _r(yaw, 2)]

        out["rig"] = {
            "t": _r(rig.t_s, 3), "phase": rig.phase,
            "contact": {"r": rig.contact_r, "l": rig.contact_l},
            "waist": pose(rig.waist, rig.waist_yaw_deg),
            "rfoot": pose(rig.rfoot, rig.rfoot_yaw_deg),
            "lfoot": pose(rig.lfoot, rig.lfoot_yaw_deg),
            "heading": _r(rig.heading_deg, 2), "final_rot": _r(rig.final_rot_deg, 2),
            "travel": [_r(rig.travel.position[0]), _r(rig.travel.position[2])],
            "cog": [_r(v) for v in rig.cog_all],
        }
    walking = status.axes()
    if walking is not None:
        name, axes = walking
        out["axes"] = {"vertical": _r(axes.vertical), "horizontal": _r(axes.horizontal),
                       "look_horizontal": _r(axes.look_horizontal), "sink": name}
    return out


def _calibration(status: Status) -> dict[str, Any]:
    run = status.calibrating
    if run is None:
        return {"active": False, "last": status.last_calibration,
                "complete": status.last_calibration_ok, "needed": status.needs_calibration}
    st = run.status
    return {"active": True, "steps": list(run.steps), "step": st.step,
            "index": st.step_index, "count": st.step_count,
            "phase": st.phase, "instruction": st.instruction,
            "seconds_left": _r(st.seconds_left, 2), "progress": _r(st.progress, 3),
            "message": st.message, "line": st.line(), "failed": run.failed,
            "last": status.last_calibration, "needed": status.needs_calibration}
