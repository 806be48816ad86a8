"""This machine's own addresses, and which one a device on the local network reaches it at.

VRChat's mDNS library does not listen on loopback interfaces, and VRChat sends its OSC to the
address of the ``_oscjson._tcp`` service it found (vrchat-community/osc#169, docs/vrchat.md): so
the bridge announces itself on the local network with a local-network address, even when
VRChat runs on this same PC. The addresses come from ``ifaddr`` (the library python-zeroconf
itself enumerates interfaces with).
"""

from __future__ import annotations

import contextlib
import ipaddress
import socket

# TEST-NET-1 (RFC 5737): never routed, so "connecting" a UDP socket there only asks the kernel
# which source address its default route would use; no packet is sent.
_PROBE = ("192.0.2.254", 9)


def own_addresses() -> set[str]:
    """Every IPv4 address of this machine's interfaces, loopback included."""
    import ifaddr

    out = {"127.0.0.1"}
    for adapter in ifaddr.get_adapters():
        for ip in adapter.ips:
            if isinstance(ip.ip, str):
                out.add(ip.ip)
    return out


def lan_addresses() -> list[str]:
    """The IPv4 addresses of this machine on a network (not loopback, not link-local), in
    the order the interfaces are listed."""
    import ifaddr

    out = []
    for adapter in ifaddr.get_adapters():
        for ip in adapter.ips:
            if not isinstance(ip.ip, str):
                continue
            a = ipaddress.IPv4Address(ip.ip)
            if not (a.is_loopback or a.is_link_local or a.is_unspecified) and ip.ip not in out:
                out.append(ip.ip)
    return out


def primary_lan_address() -> str | None:
    """The address of the interface the default route leaves by (the home network, usually),
    else the first local-network address, else None (no network at all)."""
    lan = lan_addresses()
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.connect(_PROBE)
        addr: str = s.getsockname()[0]
        if addr in lan:
            return addr
    return lan[0] if lan else None


class OwnAddresses:
    """Is a peer this machine? Re-reads the interfaces when an unknown address shows up (an
    interface may come up after the start), at most once a ``refresh_s``."""

    def __init__(self, refresh_s: float = 5.0) -> None:
        import time

        self._clock = time.monotonic
        self._refresh_s = refresh_s
        self._addresses = own_addresses()
        self._read_at = self._clock()

    def __contains__(self, address: object) -> bool:
        if address in self._addresses:
            return True
        now = self._clock()
        if now - self._read_at >= self._refresh_s:
            self._addresses, self._read_at = own_addresses(), now
            return address in self._addresses
        return False
