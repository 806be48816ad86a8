"""A plain OSC capture on loopback for the sink tests: every message with its type tag, parsed
by python-osc (not by our encoder)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_packet import OscPacket

from bridge.devtools.mock_vrchat import typetag_of


class OscCapture:
    def __init__(self, port: int = 0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.messages: list[tuple[float, str, str, tuple]] = []
        self.packets = 0
        self.bundles = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def __enter__(self) -> OscCapture:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        with contextlib.suppress(OSError):
            self.sock.close()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            now = time.monotonic()
            self.packets += 1
            if OscBundle.dgram_is_bundle(data):
                self.bundles += 1
            for timed in OscPacket(data).messages:
                m = timed.message
                self.messages.append((now, m.address, typetag_of(m), tuple(m.params)))

    def settle(self, timeout_s: float = 3.0) -> None:
        end, last = time.monotonic() + timeout_s, -1
        while time.monotonic() < end and self.packets != last:
            last = self.packets
            time.sleep(0.15)

    def values(self, address: str) -> list[tuple]:
        return [m[3] for m in self.messages if m[1] == address]

    def where(self, address: str, first_arg: object) -> list[tuple]:
        return [m[3] for m in self.messages if m[1] == address and m[3] and m[3][0] == first_arg]

    def addresses(self) -> set[str]:
        return {m[1] for m in self.messages}
