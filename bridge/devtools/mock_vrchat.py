"""A stand-in for VRChat's OSC input: listens like VRChat, validates every message against the
API and shows what arrives. Used by ``slipper-bridge mock-vrchat``, the demo and the tests.

It checks what VRChat would silently ignore: an unknown address, a tracker value that is not
exactly three finite floats, an axis that is not one float within [-1, 1], a button that is not
an int 0/1, a packet that does not parse.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_message import OscMessage
from pythonosc.parsing import osc_types

from bridge.core.i18n import _, ljust_cells, rjust_cells
from bridge.net.exposure import exposure_warning
from bridge.net.osc_receiver import PARSE_ERRORS, parse
from bridge.net.port_owner import bind_failure
from bridge.net.udp_listener import UdpListener
from bridge.protocols.vrchat import INPUT_AXES, INPUT_BUTTONS, known_tracker_addresses

log = logging.getLogger(__name__)

RATE_WINDOW_S = 1.0
HISTORY_LEN = 20000
RECEIVE_BUFFER_BYTES = 4 << 20
_TRACKERS = known_tracker_addresses()


@dataclass
class AddressStats:
    count: int = 0
    last: tuple[Any, ...] = ()
    typetag: str = ""
    times: deque[float] = field(default_factory=deque)

    def rate_hz(self, now: float) -> float:
        while self.times and now - self.times[0] > RATE_WINDOW_S:
            self.times.popleft()
        return len(self.times) / RATE_WINDOW_S


def typetag_of(msg: OscMessage) -> str:
    """The message's OSC type tag without the comma ('' when it has none)."""
    dgram = msg.dgram
    _address, index = osc_types.get_string(dgram, 0)
    if index >= len(dgram):
        return ""
    tag, _end = osc_types.get_string(dgram, index)
    return tag[1:] if tag.startswith(",") else ""


def check_message(address: str, tag: str, args: tuple[Any, ...]) -> str | None:
    """Why VRChat would reject or misread this message, or None when it is valid."""
    if address in _TRACKERS:
        if tag != "fff":
            return f"{address}: expected three floats (,fff), got ,{tag}"
        if not all(math.isfinite(v) for v in args):
            return f"{address}: non-finite value {args}"
        return None
    if address.startswith("/input/"):
        name = address[len("/input/"):]
        if name in INPUT_AXES:
            if tag != "f":
                return f"{address}: an axis takes one float (,f), got ,{tag}"
            v = args[0]
            if not math.isfinite(v) or not -1.0 <= v <= 1.0:
                return f"{address}: {v} is outside [-1, 1]"
            return None
        if name in INPUT_BUTTONS:
            if tag != "i" or args[0] not in (0, 1):
                return f"{address}: a button takes one int 0 or 1, got ,{tag} {args}"
            return None
        return f"{address}: unknown input"
    if address.startswith(("/avatar/parameters/", "/chatbox/")):
        return None   # not ours to check
    return f"{address}: unknown address"


class MockVRChat:
    """Receives OSC on a UDP port and keeps per-address statistics. Thread-safe reads."""

    def __init__(self, host: str = "127.0.0.1", port: int = 9000, keep_history: bool = False,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self.keep_history = keep_history
        self.stats: dict[str, AddressStats] = {}
        self.history: dict[str, deque[tuple[float, tuple[Any, ...]]]] = {}
        self.packets = 0
        self.bundles = 0
        self.messages = 0
        self.invalid = 0
        self.invalid_reasons: Counter[str] = Counter()
        self.last_invalid = ""
        self._lock = threading.Lock()
        try:
            # A burst from an unpaced replay should queue, not be dropped by the kernel.
            self._listener = UdpListener(host, port, self.handle_datagram, "mock-vrchat",
                                         recv_buffer=RECEIVE_BUFFER_BYTES, clock=clock)
        except OSError as e:
            raise OSError(e.errno, bind_failure(host, port, "udp", e, _("choose another --port"),
                                                _("the mock VRChat"))) from None
        self.host, self.port = self._listener.host, self._listener.port
        warning = exposure_warning(_("the mock VRChat"), host, self.port, "--host")
        if warning:
            log.warning("%s", warning.removeprefix("warning: "))

    # -- lifecycle ----------------------------------------------------------------------------
    def start(self) -> MockVRChat:
        self._listener.start()
        return self

    def stop(self) -> None:
        self._listener.close()

    def __enter__(self) -> MockVRChat:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- validation ---------------------------------------------------------------------------
    def handle_datagram(self, data: bytes, now: float) -> None:
        with self._lock:
            self.packets += 1
            try:
                packet = parse(data)
            except PARSE_ERRORS as e:
                # python-osc raises more than ParseError on garbage (UnicodeDecodeError on a
                # non-UTF-8 address, RecursionError on bundles nested deep): none of it may
                # stop the receiving thread
                self._reject(f"malformed packet ({type(e).__name__})")
                return
            if OscBundle.dgram_is_bundle(data):
                self.bundles += 1
            for timed in packet.messages:
                self._handle_message(timed.message, now)

    def _reject(self, reason: str) -> None:
        self.invalid += 1
        self.last_invalid = reason
        key = reason.split(":")[0]
        self.invalid_reasons[key] += 1

    def _handle_message(self, msg: OscMessage, now: float) -> None:
        self.messages += 1
        try:
            tag = typetag_of(msg)
        except Exception as e:
            self._reject(f"{msg.address}: unreadable type tag ({e})")
            return
        args = tuple(msg.params)
        problem = check_message(msg.address, tag, args)
        if problem is not None:
            self._reject(problem)
            return
        st = self.stats.get(msg.address)
        if st is None:
            st = self.stats[msg.address] = AddressStats()
        st.count += 1
        st.last = args
        st.typetag = tag
        st.times.append(now)
        if self.keep_history:
            h = self.history.setdefault(msg.address, deque(maxlen=HISTORY_LEN))
            h.append((now, args))

    # -- reading ------------------------------------------------------------------------------
    def last(self, address: str) -> tuple[Any, ...] | None:
        with self._lock:
            st = self.stats.get(address)
            return st.last if st else None

    def values(self, address: str) -> list[tuple[Any, ...]]:
        with self._lock:
            return [v for _t, v in self.history.get(address, ())]

    def table(self) -> str:
        """A live view: one row per address with its rate and latest values."""
        now = self._clock()
        with self._lock:
            rows = [ljust_cells(_("address"), 38) + " " + rjust_cells(_("rate"), 7) + "  "
                    + _("latest")]
            for addr in sorted(self.stats):
                st = self.stats[addr]
                vals = " ".join(f"{v:+8.3f}" if isinstance(v, float) else str(v)
                                for v in st.last)
                rows.append(f"{addr:38s} {st.rate_hz(now):5.0f}/s  {vals}")
            counts = _("{packets} packets, {bundles} bundles, {messages} messages, {invalid} "
                       "invalid").format(packets=self.packets, bundles=self.bundles,
                                         messages=self.messages, invalid=self.invalid)
            if self.invalid:
                counts += " " + _("(last: {message})").format(message=self.last_invalid)
            rows.append(counts)
            return "\n".join(rows)

    def summary(self) -> str:
        with self._lock:
            kinds = ", ".join(f"{k} x{n}" for k, n in self.invalid_reasons.most_common(3))
            text = _("mock VRChat received {packets} packets ({messages} messages) on "
                     "{addresses} addresses; {invalid} invalid").format(
                         packets=self.packets, messages=self.messages,
                         addresses=len(self.stats), invalid=self.invalid)
            if kinds:
                text += " " + _("({kinds}; last: {message})").format(kinds=kinds,
                                                                     message=self.last_invalid)
            return text
