"""Issue 17: OSCQuery on a local network, tried from another host.

The other host is a network namespace joined to this one by a veth pair (iproute2): its own
interface, address and mDNS, as a Quest on the home Wi-Fi or VRChat's own mDNS would be. Its
side is python-zeroconf, urllib and a plain UDP socket, run in the namespace with
``ip netns exec``. VRChat cannot run here: the peer follows what vrc-oscquery-lib does (it
finds the ``_oscjson._tcp`` record, reads HOST_INFO from that address and sends its OSC to that
address at HOST_INFO's OSC_PORT).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from bridge.config import defaults, with_overrides
from bridge.protocols.osc import encode_message
from bridge.protocols.vrchat import vrsystem_address
from bridge.runtime.app import build_session
from tests.helpers import other_host_link, require_netns, wait_for

PEER = r'''
import json, socket, sys, time, urllib.request
from zeroconf import IPVersion, ServiceBrowser, Zeroconf

me = sys.argv[1]
zc = Zeroconf(interfaces=[me], ip_version=IPVersion.V4Only)
found = {}

class Listener:
    def add_service(self, zc, type_, name):
        if not name.startswith("slipper-bridge-"):
            return
        info = zc.get_service_info(type_, name, 3000)
        if info is not None:
            found[type_] = [info.parsed_addresses(), info.port]

    def update_service(self, zc, type_, name):
        self.add_service(zc, type_, name)

    def remove_service(self, zc, type_, name):
        pass

browser = ServiceBrowser(zc, ["_oscjson._tcp.local.", "_osc._udp.local."], Listener())
end = time.monotonic() + 15
while len(found) < 2 and time.monotonic() < end:
    time.sleep(0.1)
out = {"records": found}
if "_oscjson._tcp.local." in found:
    (addr, *_), port = found["_oscjson._tcp.local."]
    try:
        with urllib.request.urlopen(f"http://{addr}:{port}/?HOST_INFO", timeout=5) as r:
            out["host_info"] = json.load(r)
    except Exception as e:
        out["http_error"] = type(e).__name__
    osc_port = out.get("host_info", {}).get("OSC_PORT") or found["_osc._udp.local."][1]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((me, 0))
        for _ in range(3):
            s.sendto(bytes.fromhex(sys.argv[2]), (addr, osc_port))
            time.sleep(0.05)
    out["sent_to"] = [addr, osc_port]
browser.cancel()
zc.close()
print(json.dumps(out))
'''

HEAD = encode_message(vrsystem_address("head"), [0.1, 1.6, 0.2, 0.0, 30.0, 0.0])


@pytest.fixture
def other_host(tmp_path):
    """(this machine's address on the link, the other host's address, run(peer args))."""
    require_netns()
    with other_host_link("q", 231) as (ns, mine, theirs):
        script = tmp_path / "peer.py"
        script.write_text(PEER)

        def run() -> dict:
            r = subprocess.run(["ip", "netns", "exec", ns, sys.executable, str(script), theirs,
                                HEAD.hex()], capture_output=True, text=True, timeout=60)
            assert r.returncode == 0, r.stderr
            return json.loads(r.stdout.strip().splitlines()[-1])

        yield mine, theirs, run


def _session(**oscquery):
    cfg = with_overrides(defaults(), source={"url": "sim://stand?seconds=60"},
                         vrchat={"enabled": False}, poses={"openvr": "off", "vrchat": True},
                         oscquery={"discovery_wait_s": 0.0, **oscquery})
    return build_session(cfg)


def _poll_head(session):
    vr = next(p for p in session.service.pose_sources if p.name == "vrchat poses")
    return vr.poll(time.monotonic()).head


def test_on_this_pc_the_network_sees_the_bridge_but_cannot_use_it(other_host):
    mine, _theirs, run = other_host
    session = _session(address=mine)
    try:
        peer = run()
        # announced on the network with the network address, never 127.0.0.1
        assert peer["records"]["_oscjson._tcp.local."][0] == [mine]
        assert peer["records"]["_osc._udp.local."][0] == [mine]
        # ... but the other host is refused: no tree, and its datagrams are dropped, counted
        assert "host_info" not in peer and peer.get("http_error"), peer
        wait_for(lambda: session.receiver.refused >= 1, 5, "the refused datagram")
        assert session.advertiser.refused >= 1
        assert session.receiver.received == 0 and _poll_head(session) is None
        # VRChat on this PC reaches the same address: HOST_INFO names it, and its OSC arrives
        url = f"http://{mine}:{session.advertiser.http_port}/?HOST_INFO"
        with urllib.request.urlopen(url, timeout=5) as r:
            host_info = json.load(r)
        assert host_info["OSC_IP"] == mine and host_info["OSC_PORT"] == session.receiver.port
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(HEAD, (mine, host_info["OSC_PORT"]))
        wait_for(lambda: session.receiver.received >= 1, 5, "this machine's datagram")
        assert _poll_head(session) is not None
    finally:
        session.close()


def test_a_quest_on_the_network_finds_reads_and_sends_its_poses(other_host):
    mine, _theirs, run = other_host
    session = _session(receive_host=mine)
    try:
        assert any(n.startswith(f"warning: the OSC receive port listens on {mine}")
                   for n in session.notes)
        peer = run()
        assert peer["records"]["_oscjson._tcp.local."][0] == [mine]
        assert peer["host_info"]["OSC_IP"] == mine, peer
        assert peer["sent_to"] == [mine, session.receiver.port]
        wait_for(lambda: session.receiver.received >= 1, 5, "the Quest's pose")
        assert _poll_head(session) is not None and session.receiver.refused == 0
    finally:
        session.close()
