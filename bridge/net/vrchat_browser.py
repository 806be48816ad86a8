"""Finding VRChat: the ``VRChat-Client-*`` services on this PC and its network, each one's OSC
input (its ``_osc._udp`` record, or the HOST_INFO of its ``_oscjson._tcp`` one, as
vrc-oscquery-lib reads it), and which of them the output goes to."""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

from bridge.net.mdns import OSC_JSON, OSC_UDP, VRCHAT_PREFIX, Mdns

if TYPE_CHECKING:
    pass

log = logging.getLogger("bridge.net.oscquery")


MAX_HOST_INFO = 64 * 1024      # a peer's HOST_INFO is a few hundred bytes


def fetch_host_info(host: str, port: int, timeout_s: float) -> tuple[str, int] | None:
    """(OSC_IP, OSC_PORT) from the OSCQuery server at host:port (HOST_INFO), or None when it
    does not answer, answers with something else, or names no UDP port. OSC_IP may be empty
    (not given). The peer is any machine on the network: bounded, checked, never trusted."""
    import ipaddress
    import urllib.request

    try:
        with urllib.request.urlopen(f"http://{host}:{port}/?HOST_INFO",
                                    timeout=timeout_s) as r:
            data = json.loads(r.read(MAX_HOST_INFO + 1)[:MAX_HOST_INFO])
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict):
        return None
    osc_port, osc_ip = data.get("OSC_PORT"), data.get("OSC_IP", "")
    transport = data.get("OSC_TRANSPORT", "UDP")
    if (not isinstance(osc_port, int) or isinstance(osc_port, bool)
            or not 0 < osc_port < 65536 or transport != "UDP" or not isinstance(osc_ip, str)):
        return None
    if osc_ip:
        try:
            ipaddress.IPv4Address(osc_ip)
        except ValueError:
            return None
    return osc_ip, osc_port


class FoundVRChat(NamedTuple):
    """A VRChat seen on the network: where its OSC input is, whether it runs on this PC, and
    whether it is the one the output goes to."""

    name: str
    host: str
    port: int
    here: bool
    chosen: bool


class VRChatBrowser:
    """Browses ``_osc._udp`` and ``_oscjson._tcp`` for ``VRChat-Client-*`` and reports where to
    send: the one the user chose (``prefer``, a name as ``targets`` lists it) while it is seen,
    else the VRChat on this PC whenever one runs here (``is_local`` of its address), else the
    one found last.

    Every VRChat on the network advertises itself (a Quest in the same house too), so the first
    or the newest is not the user's: issue 31 found a second VRChat taking the output. Services
    that are updated (a new port) or removed (VRChat closed) change the choice as well; a removed
    target with nothing else found stays the target (VRChat restarting comes back there). Where a
    VRChat's ``_oscjson._tcp`` record is seen, its HOST_INFO (OSC_IP, OSC_PORT) says where its
    OSC input is, as vrc-oscquery-lib reads it; that wins over its ``_osc._udp`` record, and a
    VRChat seen only that way is found too.

    ``on_found(host, port, name)`` runs in zeroconf's thread (or the HOST_INFO reader's)
    whenever the choice changes: hand it to the tick through the service's command queue, never
    act on it there.
    """

    def __init__(self, mdns: Mdns, on_found: Callable[[str, int, str], None] | None = None,
                 resolve_timeout_ms: int = 1500,
                 is_local: Callable[[str], bool] | None = None, prefer: str = "") -> None:
        # on_found is given here, before browsing starts, so no discovery can slip past it.
        from zeroconf import ServiceBrowser

        self.mdns = mdns
        self._on_found = on_found
        self._timeout_ms = resolve_timeout_ms
        self._is_local = is_local or (lambda host: host.startswith("127."))
        self.prefer = prefer
        self.found: tuple[str, int, str] | None = None
        # each VRChat seen and not removed, by its name, from either record: where to send
        self._udp: dict[str, tuple[str, int]] = {}
        self._json: dict[str, tuple[str, int]] = {}
        self._stamp: dict[str, int] = {}        # when each was last seen (order of finding)
        self._seq = 0
        self._present = False       # whether ``found`` is among them (False: gone, or none yet)
        self._lock = threading.Lock()
        self._event = threading.Event()
        self._browser = ServiceBrowser(mdns.zc, OSC_UDP, handlers=[self._changed])
        self._json_browser = ServiceBrowser(mdns.zc, OSC_JSON, handlers=[self._changed])

    @property
    def seen(self) -> dict[str, tuple[str, int, str]]:
        """Every VRChat seen and not removed, oldest first: {name: (host, port, name)}, its
        HOST_INFO's OSC address where read, else its ``_osc._udp`` record's."""
        with self._lock:
            return self._seen()

    def _seen(self) -> dict[str, tuple[str, int, str]]:
        names = sorted(set(self._udp) | set(self._json), key=lambda n: self._stamp.get(n, 0))
        out = {}
        for n in names:
            host, port = self._json[n] if n in self._json else self._udp[n]
            out[n] = (host, port, n)
        return out

    def _changed(self, zeroconf: Any, service_type: str, name: str,
                 state_change: Any) -> None:
        from zeroconf import ServiceStateChange

        if not name.startswith(VRCHAT_PREFIX):
            return
        # the name is the peer's: one line, bounded, before it reaches a status line or log
        label = " ".join(name.split(".")[0].split())[:64]
        table = self._udp if service_type == OSC_UDP else self._json
        if state_change is ServiceStateChange.Removed:
            with self._lock:
                table.pop(label, None)
            log.info("OSCQuery: %s (%s) is gone", label, service_type)
            self._choose()
            return
        info = zeroconf.get_service_info(service_type, name, timeout=self._timeout_ms)
        if info is None or not info.parsed_addresses():
            log.info("OSCQuery: %s found but could not be resolved", name)
            return
        host = info.parsed_addresses()[0]   # VRChat uses the first A record; so do we
        if service_type == OSC_UDP:
            self._put(self._udp, label, host, int(info.port))
            return
        # its OSCQuery tree: HOST_INFO names its OSC input; read off zeroconf's thread
        threading.Thread(target=self._read_host_info, args=(label, host, int(info.port)),
                         name="oscquery-host-info", daemon=True).start()

    def _read_host_info(self, label: str, host: str, http_port: int) -> None:
        info = fetch_host_info(host, http_port, self._timeout_ms / 1000.0)
        if info is None:
            log.info("OSCQuery: %s's HOST_INFO at %s:%d could not be read", label, host,
                     http_port)
            return
        osc_ip, osc_port = info
        # an unspecified address is the record's own, and so is a loopback one from another
        # machine (its own loopback, not ours)
        if osc_ip in ("", "0.0.0.0") or (osc_ip.startswith("127.") and not self._is_local(host)):
            osc_ip = host
        self._put(self._json, label, osc_ip, osc_port)

    def _put(self, table: dict[str, tuple[str, int]], label: str, host: str, port: int) -> None:
        with self._lock:
            table[label] = (host, port)
            self._seq += 1
            self._stamp[label] = self._seq
        log.info("OSCQuery: found %s at %s:%d", label, host, port)
        self._choose()

    def targets(self) -> tuple[FoundVRChat, ...]:
        """Every VRChat seen, oldest first, for the user to choose from (the tray, the
        dashboard)."""
        with self._lock:
            found, seen = self.found, self._seen().values()
        return tuple(FoundVRChat(n, h, p, self._is_local(h), (h, p, n) == found)
                     for h, p, n in seen)

    def choose(self, name: str) -> None:
        """Send to the VRChat called ``name`` while it is seen ("": this PC's, else the newest),
        from now on; ``on_found`` runs if that changes the target."""
        with self._lock:
            self.prefer = name
        self._choose()

    def _choose(self) -> None:
        with self._lock:
            found = list(self._seen().values())
            local = [f for f in found if self._is_local(f[0])]
            chosen = [f for f in found if f[2] == self.prefer]
            best = (chosen or local or found)[-1] if found else self.found
            present = best in found
            back = present and not self._present     # the target, gone and come back
            self._present = present
            if best is None or (best == self.found and not back):
                return
            self.found = best
        self._event.set()
        if self._on_found is not None:
            self._on_found(*best)

    def wait(self, timeout_s: float) -> tuple[str, int, str] | None:
        self._event.wait(timeout_s)
        return self.found

    def close(self) -> None:
        self._browser.cancel()
        self._json_browser.cancel()
