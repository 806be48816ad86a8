"""mDNS for OSCQuery: one python-zeroconf instance shared by the advertiser and the browser,
on every interface (VRChat's mDNS does not hear loopback) or on loopback only, where even its
sockets stay on 127.0.0.1 (docs/security.md)."""

from __future__ import annotations

import contextlib
import importlib
import socket
import sys
import threading
from typing import TYPE_CHECKING, Any

from bridge.core.errors import ConfigError
from bridge.core.i18n import N_, _
from bridge.net.port_owner import bind_failure

if TYPE_CHECKING:
    from zeroconf import Zeroconf

# the service types OSCQuery advertises and browses, and the name VRChat's clients take
OSC_UDP = "_osc._udp.local."
OSC_JSON = "_oscjson._tcp.local."
VRCHAT_PREFIX = "VRChat-Client-"
LOOPBACK = "127.0.0.1"
INTERFACE_CHOICES = ("loopback", "all")
MDNS_PORT = 5353


MDNS_GROUP = "224.0.0.251"


_ZEROCONF_LOCK = threading.Lock()


def _loopback_sockets(*_args: Any, **_kw: Any) -> tuple[socket.socket, list[socket.socket]]:
    """python-zeroconf's sockets, kept to loopback (issue 32). Its own listen socket binds
    0.0.0.0:5353, which takes unicast from the whole network and, with the kernel's default
    IP_MULTICAST_ALL, multicast for every group any program joined on any interface. Here the
    listen socket binds the mDNS group's address (only datagrams sent to the group) with
    IP_MULTICAST_ALL off (only the membership it holds, on loopback), and the respond socket
    127.0.0.1:5353, with the options zeroconf gives its own. Not on Windows, which cannot bind a
    group address: there zeroconf's own sockets stay (docs/security.md)."""
    def reusable() -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            with contextlib.suppress(OSError):
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        return s

    member = socket.inet_aton(MDNS_GROUP) + socket.inet_aton(LOOPBACK)
    listen = reusable()
    respond = reusable()
    try:
        multicast_all = getattr(socket, "IP_MULTICAST_ALL", None)     # Linux
        if multicast_all is not None:
            listen.setsockopt(socket.IPPROTO_IP, multicast_all, 0)
        listen.bind((MDNS_GROUP, MDNS_PORT))
        listen.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, member)
        respond.bind((LOOPBACK, MDNS_PORT))
        respond.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                           socket.inet_aton(LOOPBACK))
        respond.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 255)
        respond.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
    except OSError:
        listen.close()
        respond.close()
        raise
    return listen, [respond]


def _zeroconf(interfaces: str) -> Zeroconf:  # (imported lazily)
    from zeroconf import InterfaceChoice, IPVersion, Zeroconf

    if interfaces not in INTERFACE_CHOICES:
        raise ValueError(f"mDNS interfaces must be one of {', '.join(INTERFACE_CHOICES)}")
    choice = [LOOPBACK] if interfaces == "loopback" else InterfaceChoice.All
    try:
        if interfaces == "loopback" and sys.platform != "win32":
            # its socket factory, for this one instance (private: no types for it)
            core: Any = importlib.import_module("zeroconf._core")

            with _ZEROCONF_LOCK:
                made = core.create_sockets
                core.create_sockets = _loopback_sockets
                try:
                    return Zeroconf(interfaces=choice, ip_version=IPVersion.V4Only)
                finally:
                    core.create_sockets = made
        return Zeroconf(interfaces=choice, ip_version=IPVersion.V4Only)
    except OSError as e:
        raise ConfigError(bind_failure(
            "0.0.0.0", MDNS_PORT, "udp", e, _("set oscquery.enabled = false and give VRChat's "
                                              "address with sinks.vrchat.host"),
            _("OSCQuery discovery"), lead=N_("cannot listen for mDNS on {where}"))) from None


class Mdns:
    """One Zeroconf instance shared by the advertiser and the browser of a process."""

    def __init__(self, interfaces: str = "loopback") -> None:
        self.zc = _zeroconf(interfaces)
        self._closed = False

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.zc.close()
