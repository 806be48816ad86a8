"""Where the outputs send, for any output whose kind names a discovery (``SinkKind.finds``):
given on the command line, else found by discovery before the sinks are built, and found again
later (a VRChat started after the bridge, or restarted elsewhere).

Today's one discovery is OSCQuery's (``bridge.net.vrchat_browser.VRChatBrowser``: the VRChat clients
on this PC and its network). An output wants it when no target is given for it and its section
leaves ``host`` empty; a ``port`` the section sets is kept even then, as VRChat keeps
advertising 9000 after ``--osc`` moved its input port. The factory itself says what a section
with no target found means (its defaults).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from bridge.core.i18n import _
from bridge.sinks.registry import OSCQUERY, FoundTarget, SinkKind

if TYPE_CHECKING:
    from bridge.net.vrchat_browser import VRChatBrowser
    from bridge.runtime.service import Service
    from bridge.sinks.base import Sink


@dataclass(frozen=True)
class Wanted:
    """An output whose target discovery may find: its name, and the port its section keeps
    (None: the one found)."""

    name: str
    keep_port: int | None


def wanted(kinds: Mapping[str, SinkKind], sections: Mapping[str, Any],
           given: Mapping[str, FoundTarget]) -> list[Wanted]:
    """The outputs that are on, find their target with OSCQuery, and were given none."""
    out = []
    for name, kind in kinds.items():
        section = sections.get(name)
        if (kind.finds == OSCQUERY and name not in given and getattr(section, "enabled", False)
                and not getattr(section, "host", "")):
            out.append(Wanted(name, getattr(section, "port", 0) or None))
    return out


def oscquery_note(name: str, kept_port: int | None) -> str:
    """Where a target came from when OSCQuery found it, for the user."""
    if kept_port is None:
        return _("OSCQuery: {name}").format(name=name)
    return _("OSCQuery: {name}, port {port} as set").format(name=name, port=kept_port)


def found_target(found: tuple[str, int, str], keep_port: int | None) -> FoundTarget:
    host, port, name = found
    return FoundTarget(host, keep_port or port, oscquery_note(name, keep_port))


def wait_for_targets(want: list[Wanted], browser: VRChatBrowser, wait_s: float,
                     progress: Callable[[str], None] | None) -> dict[str, FoundTarget]:
    """What OSCQuery finds within ``wait_s``, for each output that wants it (none found: the
    outputs' factories use their defaults)."""
    if not want:
        return {}
    if progress is not None and wait_s > 0:
        progress(_("looking for VRChat with OSCQuery (up to {seconds:g} s)...")
                 .format(seconds=wait_s))
    found = browser.wait(wait_s)
    if found is None:
        return {}
    return {w.name: found_target(found, w.keep_port) for w in want}


class LateTargets:
    """Carries a late discovery from zeroconf's thread to the tick, without a race: what is
    found before the service exists is kept and handed over when it does. Each wanted output's
    sinks are retargeted in the tick (``Sink.retarget``)."""

    def __init__(self, want: list[Wanted]) -> None:
        self._lock = threading.Lock()
        self._want = want
        self._service: Service | None = None
        self._sinks: dict[str, list[Sink]] = {}
        self._pending: tuple[str, int, str] | None = None

    def found(self, host: str, port: int, name: str) -> None:
        with self._lock:
            if self._service is None:
                self._pending = (host, port, name)
                return
            service, sinks = self._service, self._sinks
        for w in self._want:
            to = found_target((host, port, name), w.keep_port)
            for sink in sinks.get(w.name, []):
                service.call_soon(functools.partial(sink.retarget, to.host, to.port, to.note))

    def attach(self, service: Service, built: Mapping[str, list[Sink]]) -> None:
        """The service runs: from now on a discovery goes to the sinks ``built`` by output."""
        with self._lock:
            self._service = service
            self._sinks = {w.name: list(built.get(w.name, [])) for w in self._want}
            pending, self._pending = self._pending, None
        if pending is None:
            return
        for w in self._want:
            to = found_target(pending, w.keep_port)
            if any(s.target != f"{to.host}:{to.port}" for s in self._sinks[w.name]):
                self.found(*pending)
                return
