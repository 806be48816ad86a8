"""Issue 31 part 3: nothing on the start-up path waits on DNS.

The bridge runs in a network namespace (iproute2) on a network whose resolver never answers:
the namespace's resolv.conf (``/etc/netns/NS/resolv.conf``, which ``ip netns exec`` mounts over
/etc/resolv.conf) names a UDP socket of this test that records every query and answers none.
Before the fix, ``http.server``'s ``server_bind`` asked it for the LAN address's name
(``socket.getfqdn``) and nothing was sent or announced until the lookup gave up.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tests.helpers import other_host_link, require_netns

# what runs inside the namespace: the bridge's own session (OSCQuery on the namespace's
# network address, as by default on a home network; the VRChat sink to a local receiver)
BRIDGE = r'''
import json, socket, sys, threading, time
t0 = time.monotonic()
me = sys.argv[1]
rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
rx.bind(("127.0.0.1", 0))
rx.settimeout(20.0)
from bridge.config import defaults, with_overrides
from bridge.runtime.app import build_session
cfg = with_overrides(defaults(), source={"url": "sim://stand?seconds=20"},
                     vrchat={"host": "127.0.0.1", "port": rx.getsockname()[1]},
                     poses={"openvr": "off", "vrchat": True},
                     oscquery={"address": me, "discovery_wait_s": 0.0})
session = build_session(cfg)
built = time.monotonic() - t0
threading.Thread(target=session.run, kwargs={"seconds": 3.0}, daemon=True).start()
data, _ = rx.recvfrom(65536)
first = time.monotonic() - t0
session.close()
print(json.dumps({"built_s": built, "first_datagram_s": first, "http_port":
                  session.advertiser.http_port, "first": data[:40].decode("latin-1")}))
'''


class SilentResolver:
    """A DNS server that records the queries it gets and answers none."""

    def __init__(self, host: str) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 53))
        self.sock.settimeout(0.2)
        self.queries: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, _addr = self.sock.recvfrom(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            self.queries.append(data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()


@pytest.fixture
def namespace_without_dns(tmp_path):
    """(run the bridge in the namespace -> its JSON line, the resolver that never answers)."""
    require_netns()
    with other_host_link("d", 232) as (ns, mine, theirs):
        etc = Path("/etc/netns") / ns
        etc.mkdir(parents=True, exist_ok=True)
        resolver = None
        try:
            # one try of one second: without the fix the run still ends, and says how long
            (etc / "resolv.conf").write_text(
                f"nameserver {mine}\noptions timeout:1 attempts:1\n")
            resolver = SilentResolver(mine)
            script = tmp_path / "bridge_in_ns.py"
            script.write_text(BRIDGE)
            root = str(Path(__file__).resolve().parents[1])

            def run() -> dict:
                env = {**os.environ, "PYTHONPATH": root}
                r = subprocess.run(["ip", "netns", "exec", ns, sys.executable, str(script),
                                    theirs], capture_output=True, text=True, timeout=120,
                                   env=env)
                assert r.returncode == 0, r.stderr
                return json.loads(r.stdout.strip().splitlines()[-1])

            yield run, resolver
        finally:
            if resolver is not None:
                resolver.close()
            shutil.rmtree(etc, ignore_errors=True)


def test_start_up_asks_no_dns_on_a_network_whose_resolver_does_not_answer(
        namespace_without_dns):
    run, resolver = namespace_without_dns
    out = run()
    # the OSCQuery tree listens on the network address and the trackers went out ...
    assert out["http_port"] > 0 and "/tracking/trackers/" in out["first"], out
    # ... and nothing asked the resolver on the way (it would have waited out its timeouts)
    assert resolver.queries == [], (len(resolver.queries), out)
    print(f"built in {out['built_s']:.2f} s, first tracker datagram "
          f"{out['first_datagram_s']:.2f} s after the process started")
