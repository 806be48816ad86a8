"""OSCQuery: advertise our OSC receive port so VRChat sends us its poses, and find VRChat.

A small layer over python-zeroconf rather than a dependency on a young OSCQuery package: what we
need is two mDNS service records and one read-only HTTP JSON tree.

- ``_oscjson._tcp`` points at an HTTP server serving the OSCQuery tree, which has a
  ``/tracking/vrsystem`` node: VRChat sends ``/tracking/vrsystem/*/pose`` to apps that list it.
- ``_osc._udp`` points at our UDP receive port.
- VRChat itself advertises ``_osc._udp`` as ``VRChat-Client-XXXXXX``; we send to what it
  advertises (it advertises 127.0.0.1).

Where VRChat can see it: VRChat's mDNS library (MeaMod.DNS) ignores loopback interfaces, and
VRChat sends its OSC to the address of the ``_oscjson._tcp`` record it found, at HOST_INFO's
OSC_PORT (vrchat-community/osc#169; vrc-oscquery-lib's discovery). So by default
(``interfaces="all"``) the records carry this PC's network address (``lan_host``), announced on
every interface, and the tree and the receive port listen on that address too, taking only
this machine's own connections and datagrams (docs/security.md); ``"loopback"`` keeps
everything on 127.0.0.1. VRChat reads the first A record of a service, so every record carries
exactly one address, and it expects the PTR record in the answer section of a response, which
is what python-zeroconf sends for a PTR query. zeroconf's own socket binds UDP 5353 on all
addresses (needed to receive multicast); it drops mDNS packets over 8966 bytes itself.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import secrets
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple
from urllib.parse import unquote, urlsplit

from bridge.core.errors import ConfigError
from bridge.core.i18n import N_, _
from bridge.net.http_limits import LimitedRequestHandler, LocalHTTPServer
from bridge.net.port_owner import bind_failure

if TYPE_CHECKING:
    from zeroconf import Zeroconf

log = logging.getLogger(__name__)

OSC_UDP = "_osc._udp.local."
OSC_JSON = "_oscjson._tcp.local."
VRCHAT_PREFIX = "VRChat-Client-"
LOOPBACK = "127.0.0.1"
INTERFACE_CHOICES = ("loopback", "all")
ACCESS_NONE, ACCESS_READ, ACCESS_WRITE, ACCESS_READWRITE = 0, 1, 2, 3
# the attributes the OSCQuery proposal defines (HOST_INFO is answered on its own)
ATTRIBUTES = frozenset({"FULL_PATH", "CONTENTS", "TYPE", "ACCESS", "VALUE", "RANGE",
                        "DESCRIPTION", "TAGS", "EXTENDED_TYPE", "UNIT", "CRITICAL", "CLIPMODE",
                        "OVERLOADS"})


@dataclass(frozen=True)
class OscNode:
    """A method of the tree: its full path, OSC type tag (without comma) and access."""

    path: str
    osc_type: str
    access: int = ACCESS_WRITE
    description: str = ""


def build_tree(nodes: Sequence[OscNode]) -> dict[str, Any]:
    """The OSCQuery JSON tree (FULL_PATH / CONTENTS / TYPE / ACCESS) for ``nodes``."""
    root: dict[str, Any] = {"DESCRIPTION": "root node", "FULL_PATH": "/", "ACCESS": ACCESS_NONE,
                            "CONTENTS": {}}
    for node in nodes:
        parts = [p for p in node.path.split("/") if p]
        cur = root
        for i, part in enumerate(parts):
            contents = cur.setdefault("CONTENTS", {})
            full = "/" + "/".join(parts[: i + 1])
            if part not in contents:
                contents[part] = {"FULL_PATH": full, "ACCESS": ACCESS_NONE}
            cur = contents[part]
        cur.update({"TYPE": node.osc_type, "ACCESS": node.access,
                    "DESCRIPTION": node.description})
    return root


def find_node(tree: dict[str, Any], path: str) -> dict[str, Any] | None:
    cur = tree
    for part in (p for p in path.split("/") if p):
        nxt = cur.get("CONTENTS", {}).get(part)
        if nxt is None:
            return None
        cur = nxt
    return cur


class _Handler(LimitedRequestHandler):
    """GET only (anything else is 501, and no body is ever read); the request line, headers
    and time a client may take are limited (bridge/net/http_limits.py)."""

    server: _OscQueryHttpServer

    def do_GET(self) -> None:
        url = urlsplit(self.path)
        if url.query == "HOST_INFO":
            self._json(self.server.host_info)
            return
        node = find_node(self.server.tree, unquote(url.path))
        if node is None:
            self.send_error(404, "no such OSC node")
            return
        if url.query:
            attr = url.query.upper()
            if attr not in ATTRIBUTES:
                self.send_error(400, "not an OSCQuery attribute")
                return
            if attr == "VALUE" and not node.get("ACCESS", 0) & ACCESS_READ:
                # the spec: no value to read (ACCESS 0 or write-only) is 204 No Content
                self.send_response(204)
                self.send_header("Content-Length", "0")
                self.end_headers()
                return
            # the spec's own example: a pure container asked for its TYPE answers { }
            self._json({attr: node[attr]} if attr in node else {})
            return
        self._json(node)

    def _json(self, obj: Any) -> None:
        body = json.dumps(obj).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, fmt: str, *args: Any) -> None:
        log.debug("oscquery http: " + fmt, *args)


class _OscQueryHttpServer(LocalHTTPServer):
    daemon_threads = True
    tree: dict[str, Any]
    host_info: dict[str, Any]
    allow: Callable[[str], bool] | None = None
    refused = 0

    def verify_request(self, request: Any, client_address: Any) -> bool:
        """A local-network address that only this machine may use: a connection from
        anywhere else is closed unanswered (and counted)."""
        if self.allow is not None and not self.allow(client_address[0]):
            self.refused += 1
            log.info("OSCQuery: refused a connection from %s, which is not this machine",
                     client_address[0])
            return False
        return True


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


class OscQueryAdvertiser:
    """Serves the OSCQuery tree over HTTP and publishes both mDNS records.

    ``lan_host``: the local-network address to announce (VRChat's mDNS does not hear loopback,
    and VRChat sends to the ``_oscjson._tcp`` record's address, vrchat-community/osc#169). The
    tree is then served there too, at the same port, and both records and HOST_INFO carry that
    address, never 127.0.0.1. Unless ``lan_open`` (a Quest, which is another machine), only
    this machine may connect there (``allow``). Without ``lan_host`` everything is loopback.
    """

    def __init__(self, mdns: Mdns, name: str, osc_port: int, nodes: Sequence[OscNode],
                 http_port: int = 0, publish_json: bool = True,
                 osc_host: str = LOOPBACK, lan_host: str | None = None,
                 allow: Callable[[str], bool] | None = None) -> None:
        from zeroconf import ServiceInfo

        self.mdns = mdns
        self.name = name
        self.osc_port = osc_port
        self._servers: list[_OscQueryHttpServer] = []
        tree = build_tree(nodes)
        advertised = lan_host or osc_host
        host_info = {
            "NAME": name, "OSC_IP": advertised, "OSC_PORT": osc_port, "OSC_TRANSPORT": "UDP",
            "EXTENSIONS": {"ACCESS": True, "CLIPMODE": False, "RANGE": False, "TYPE": True,
                           "VALUE": False},
        }
        for host in (LOOPBACK, *([lan_host] if lan_host and lan_host != LOOPBACK else [])):
            try:
                server = _OscQueryHttpServer((host, http_port), _Handler)
            except OSError as e:
                for done in self._servers:
                    done.server_close()
                raise ConfigError(bind_failure(host, http_port, "tcp", e,
                                               _("choose another port (0: any free one)"),
                                               _("the OSCQuery tree"),
                                               lead=N_("cannot serve OSCQuery on {where}"))
                                  ) from None
            server.tree, server.host_info = tree, host_info
            if host != LOOPBACK:
                server.allow = allow
            self._servers.append(server)
            http_port = server.server_address[1]       # the LAN one takes the same port
        self._http = self._servers[0]
        self.http_port = http_port
        self.lan_host = lan_host
        self._registering: list[threading.Thread] = []   # start() fills it
        self._threads = [threading.Thread(target=srv.serve_forever, name="oscquery-http",
                                          daemon=True) for srv in self._servers]
        host = f"{name.lower()}.local."
        self._infos = [ServiceInfo(OSC_UDP, f"{name}.{OSC_UDP}",
                                   addresses=[socket.inet_aton(advertised)], port=osc_port,
                                   server=host)]
        if publish_json:
            self._infos.append(ServiceInfo(OSC_JSON, f"{name}.{OSC_JSON}",
                                           addresses=[socket.inet_aton(lan_host or LOOPBACK)],
                                           port=self.http_port, server=host))

    @property
    def refused(self) -> int:
        """Connections to the local-network address from other machines, closed unanswered."""
        return sum(srv.refused for srv in self._servers)

    def start(self) -> OscQueryAdvertiser:
        """Serve the tree now; the records are registered in the background (python-zeroconf
        probes for a name conflict and announces, 1.5-2 s a record, which the start-up would
        otherwise wait for: 3.3 s of silence measured with two records)."""
        for thread in self._threads:
            thread.start()
        self._registering = [threading.Thread(target=self._register, args=(info,),
                                              name="oscquery-register", daemon=True)
                             for info in self._infos]
        for thread in self._registering:
            thread.start()
        return self

    def _register(self, info: Any) -> None:
        try:
            self.mdns.zc.register_service(info, allow_name_change=True)
        except Exception as e:      # closed meanwhile, or the network went away
            log.info("OSCQuery: %s not announced (%s)", info.type, e)
            return
        if info is self._infos[0]:
            # another service may already have had the name: keep what was registered
            self.name = info.name.split(".")[0]
            self._http.host_info["NAME"] = self.name

    def wait_announced(self, timeout_s: float = 10.0) -> bool:
        """Block until every record is registered (tests, and tools that need it)."""
        end = time.monotonic() + timeout_s
        for thread in self._registering:
            thread.join(max(0.0, end - time.monotonic()))
        return not any(t.is_alive() for t in self._registering)

    @property
    def tree(self) -> dict[str, Any]:
        return self._http.tree

    def close(self) -> None:
        self.wait_announced(5.0)      # unregistering a record still probing would race it
        for info in self._infos:
            with contextlib.suppress(Exception):
                self.mdns.zc.unregister_service(info)
        for srv, thread in zip(self._servers, self._threads, strict=True):
            if thread.is_alive():     # shutdown() would wait for ever on a server not serving
                srv.shutdown()
                thread.join(timeout=5)
            srv.server_close()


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


def unique_name(prefix: str) -> str:
    return f"{prefix}{secrets.token_hex(3).upper()}"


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
