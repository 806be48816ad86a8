"""Shared by the benchmarks: the machine line every one prints first, the loopback receivers
that stand for VRChat, the VMT driver and a VMC receiver, the config that points the sinks at
them (everything else that would listen or discover turned off), and the calibration of the
synthetic raw frames they feed."""

from __future__ import annotations

import os
import platform
import socket

from bridge.core.calibration import Calibration


def machine_line() -> str:
    """What the figures were measured on (docs/performance.md quotes it beside them)."""
    return (f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}, {platform.system()} {platform.release()}")


def receivers(n: int, timeout_s: float | None = None,
              buffer_bytes: int | None = None) -> list[socket.socket]:
    """``n`` UDP sockets on 127.0.0.1 (any free port): non-blocking, or with ``timeout_s``;
    ``buffer_bytes`` of receive buffer when given."""
    out = []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        if buffer_bytes:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, buffer_bytes)
        if timeout_s is None:
            s.setblocking(False)
        else:
            s.settimeout(timeout_s)
        out.append(s)
    return out


def drain(socks: list[socket.socket]) -> int:
    """Read every datagram waiting on the non-blocking ``socks``; how many there were."""
    got = 0
    for s in socks:
        try:
            while True:
                s.recv(65536)
                got += 1
        except BlockingIOError:
            pass
    return got

# raw codes of 100,000 read as 8.75 kg a cell: a 70 kg user standing still
RAW_CALIBRATION = Calibration(standing_kg=(8.75,) * 8, twist_right_kg=(7.0, 7.0),
                              twist_left_kg=(-7.0, -7.0), offset_counts=(0.0,) * 8,
                              scale_kg_per_count=(8.75e-5,) * 8)


def config_toml(source_lines: str, ports: dict[str, int],
                enabled: tuple[str, ...] = ("vrchat", "vmt", "vmc")) -> str:
    """A version-2 config: ``source_lines`` for [source], the sinks in ``enabled`` sending to
    ``ports[name]`` on 127.0.0.1, every frame (no rate limit), no listeners."""
    def on(name: str) -> str:
        return str(name in enabled).lower()

    return f"""version = 2
[source]
{source_lines}
[sinks.vrchat]
enabled = {on('vrchat')}
host = "127.0.0.1"
port = {ports['vrchat']}
head_yaw = "off"
[sinks.vmt]
enabled = {on('vmt')}
port = {ports['vmt']}
listen_port = 0
[sinks.vmc]
enabled = {on('vmc')}
port = {ports['vmc']}
rate_hz = 0.0
[poses]
openvr = "off"
vrchat = false
[oscquery]
enabled = false
[dashboard]
enabled = false
"""
