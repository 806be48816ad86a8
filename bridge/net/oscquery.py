"""OSCQuery: advertise our OSC receive port so VRChat sends us its poses (finding VRChat is
net/vrchat_browser.py, the mDNS both use net/mdns.py).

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
import json
import logging
import secrets
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any
from urllib.parse import unquote, urlsplit

from bridge.core.errors import ConfigError
from bridge.core.i18n import N_, _
from bridge.net.http_limits import LimitedRequestHandler, LocalHTTPServer
from bridge.net.mdns import LOOPBACK, OSC_JSON, OSC_UDP, Mdns
from bridge.net.port_owner import bind_failure

if TYPE_CHECKING:
    pass

log = logging.getLogger(__name__)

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


def unique_name(prefix: str) -> str:
    return f"{prefix}{secrets.token_hex(3).upper()}"


