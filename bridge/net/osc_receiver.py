"""Our OSC receive ports: VRChat's pose output (the port OSCQuery names, or without OSCQuery
one the user gave) and the VMT driver's status.

A thread receives datagrams on loopback (and, for VRChat's OSCQuery, on a local-network address
that accepts only this machine: ``also_on``), parses them with python-osc and queues
``(wall_s, address, args)`` for the tick. A datagram over MAX_OSC_DATAGRAM is dropped unread;
one that does not parse (bundles nested too deep included) is dropped; when the queue is full
the oldest message is dropped. Each is counted and logged (the first at once, then at most once
a minute), never raised: a flood cannot grow memory, lag the tick or stop the receiving.
"""

from __future__ import annotations

import collections
import logging
import struct
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from pythonosc.osc_packet import OscPacket, ParseError

from bridge.core.errors import ConfigError
from bridge.core.i18n import N_, _
from bridge.core.logs import Every
from bridge.net.port_owner import bind_failure
from bridge.net.udp_listener import LOG_EVERY_S, UdpListener

log = logging.getLogger(__name__)

QUEUE_LEN = 1024
# What arrives here is small: a VRChat pose is 60 bytes, an avatar parameter or VMT's Alive
# (its version and install path) a few hundred. 8 KiB leaves room for any bundle of those.
MAX_OSC_DATAGRAM = 8192
# python-osc parses nested bundles recursively; garbage may nest them until RecursionError
PARSE_ERRORS = (ParseError, ValueError, IndexError, struct.error, RecursionError)

_parsing = threading.local()


class _PythonOscWarnings(logging.Filter):
    """python-osc skips a bundle element it cannot identify with a warning on the root logger
    that quotes its bytes: one log line per packet of a flood. While we parse, that warning
    marks the datagram malformed instead (counted and logged like any other)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if getattr(_parsing, "active", False):
            _parsing.junk = True
            return False
        return True


_FILTER = _PythonOscWarnings()


def parse(data: bytes) -> OscPacket:
    """python-osc's parse, raising ParseError for a bundle with an element it skipped."""
    logging.getLogger().addFilter(_FILTER)      # once: addFilter ignores a filter it has
    _parsing.active, _parsing.junk = True, False
    try:
        packet = OscPacket(data)
    finally:
        _parsing.active = False
    if _parsing.junk:
        raise ParseError("a bundle element is neither a message nor a bundle")
    return packet


class OscReceiver:
    def __init__(self, host: str = "127.0.0.1", port: int = 0,
                 clock: Callable[[], float] = time.monotonic,
                 purpose: str = "", fix: str | None = None,
                 also_on: Sequence[str] = (), allow_also: Callable[[str], bool] | None = None
                 ) -> None:
        """Bind ``host:port`` now; a taken port is a ConfigError naming the port, ``purpose``
        (what the port is for) and who holds it. ``also_on``: more addresses to receive on, at
        the same port, each taking only senders ``allow_also`` accepts."""
        self._clock = clock
        self._listeners: list[UdpListener] = []
        try:
            self._listener = UdpListener(host, port, self.feed, "osc-receiver", clock=clock,
                                         max_datagram=MAX_OSC_DATAGRAM)
            self._listeners.append(self._listener)
            port = self._listener.port
            for extra in also_on:
                self._listeners.append(UdpListener(
                    extra, port, self.feed, "osc-receiver", clock=clock,
                    max_datagram=MAX_OSC_DATAGRAM, allow=allow_also))
        except OSError as e:
            for listener in self._listeners:
                listener.close()
            where = also_on[len(self._listeners) - 1] if self._listeners else host
            raise ConfigError(bind_failure(where, port, "udp", e,
                                           _("choose another port") if fix is None else fix,
                                           purpose,
                                           lead=N_("cannot listen for OSC on {where}"))
                              ) from None
        self.host, self.port = self._listener.host, self._listener.port
        self.also_on = tuple(also_on)
        self.queue: collections.deque[tuple[float, str, tuple[Any, ...]]] = collections.deque(
            maxlen=QUEUE_LEN)
        self.received = 0       # messages queued
        self.malformed = 0      # datagrams that did not parse
        self.dropped = 0        # messages pushed out of a full queue (the tick fell behind)
        self._log = Every(LOG_EVERY_S)

    @property
    def oversized(self) -> int:
        """Datagrams over MAX_OSC_DATAGRAM, dropped before parsing."""
        return sum(lst.oversized for lst in self._listeners)

    @property
    def refused(self) -> int:
        """Datagrams from other machines on an address only this machine may use."""
        return sum(lst.refused for lst in self._listeners)

    def start(self) -> OscReceiver:
        for listener in self._listeners:
            listener.start()
        return self

    def feed(self, data: bytes, now: float) -> None:
        """Parse one datagram into the queue (the thread calls this; tests may too)."""
        try:
            packet = parse(data)
        except PARSE_ERRORS as e:
            self.malformed += 1
            self._throttled("malformed", now, "dropped a malformed OSC packet (%s: %s); %d "
                            "so far", type(e).__name__, e, self.malformed)
            return
        for timed in packet.messages:
            if len(self.queue) == self.queue.maxlen:
                self.dropped += 1
                self._throttled("dropped", now, "the queue is full (%d messages: the tick "
                                "is behind); dropped the oldest; %d so far", QUEUE_LEN,
                                self.dropped)
            self.queue.append((now, timed.message.address, tuple(timed.message.params)))
            self.received += 1

    def _throttled(self, kind: str, now: float, fmt: str, *args: object) -> None:
        if self._log.due(kind, now):
            log.warning("OSC in on %s:%d: " + fmt, self.host, self.port, *args)

    def problems(self) -> str:
        """What was dropped so far, for a status line ("" when nothing was)."""
        parts = [f"{n} {what}" for n, what in ((self.malformed, "malformed"),
                                               (self.oversized, "oversized"),
                                               (self.refused, "from other machines refused"),
                                               (self.dropped, "dropped (queue full)")) if n]
        return ", ".join(parts)

    def drain(self) -> list[tuple[float, str, tuple[Any, ...]]]:
        out = []
        q = self.queue
        while q:
            out.append(q.popleft())
        return out

    def close(self) -> None:
        for listener in self._listeners:
            listener.close()
