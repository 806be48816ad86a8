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
import threading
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


# A VRChat on another machine (a Quest in the same house), as far as the bridge meets it: its
# _osc._udp and _oscjson._tcp records (python-zeroconf), HOST_INFO naming its OSC input
# (http.server), and an OSC receiver (python-osc) that writes what it got to a file.
QUEST = r'''
import json, socket, sys, threading, time
from http.server import BaseHTTPRequestHandler, HTTPServer
from pythonosc.osc_packet import OscPacket
from zeroconf import IPVersion, ServiceInfo, Zeroconf

me, name, out, seconds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
udp.bind((me, 0))
udp.settimeout(0.2)
info = json.dumps({"NAME": name, "OSC_IP": me, "OSC_PORT": udp.getsockname()[1],
                   "OSC_TRANSPORT": "UDP"}).encode()

class Tree(BaseHTTPRequestHandler):
    def do_GET(self):
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.end_headers()
        self.wfile.write(info)
    def log_message(self, *a):
        pass

http = HTTPServer((me, 0), Tree)
threading.Thread(target=http.serve_forever, daemon=True).start()
zc = Zeroconf(interfaces=[me], ip_version=IPVersion.V4Only)
addr = [socket.inet_aton(me)]
zc.register_service(ServiceInfo("_osc._udp.local.", f"{name}._osc._udp.local.",
                                addresses=addr, port=udp.getsockname()[1],
                                server="quest.local."))
zc.register_service(ServiceInfo("_oscjson._tcp.local.", f"{name}._oscjson._tcp.local.",
                                addresses=addr, port=http.server_address[1],
                                server="quest.local."))
got = {"trackers": 0, "vertical": []}

end, written = time.monotonic() + seconds, 0.0
while time.monotonic() < end:
    try:
        for m in (t.message for t in OscPacket(udp.recv(65536)).messages):
            if m.address.startswith("/tracking/trackers/"):
                got["trackers"] += 1
            elif m.address == "/input/Vertical":
                got["vertical"].append(m.params[0])
    except socket.timeout:
        pass
    if time.monotonic() - written > 0.1:
        with open(out + ".tmp", "w") as f:
            json.dump(got, f)
        import os
        os.replace(out + ".tmp", out)
        written = time.monotonic()
zc.close()
'''


def test_a_second_vrchat_on_the_network_does_not_take_the_output(tmp_path):
    # issue 31: a Quest's VRChat in the house took the output and left this PC's walking.
    # The Quest is another host (a network namespace), this PC's VRChat a record on this
    # side's own address and a mock VRChat there; the bridge walks (sim://walk_forward)
    from zeroconf import IPVersion, ServiceInfo, Zeroconf

    from bridge.devtools.mock_vrchat import MockVRChat
    from bridge.net.mdns import OSC_UDP, VRCHAT_PREFIX

    require_netns()
    quest_name = f"{VRCHAT_PREFIX}QUEST1"
    with other_host_link("v", 232) as (ns, mine, theirs), \
            MockVRChat(mine, 0, keep_history=True) as here:
        script, report = tmp_path / "quest.py", tmp_path / "quest.json"
        script.write_text(QUEST)
        quest = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, str(script),
                                  theirs, quest_name, str(report), "40"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

        def at_quest() -> dict:
            try:
                return json.loads(report.read_text())
            except (OSError, ValueError):
                return {"trackers": 0, "vertical": []}

        def walking(values) -> bool:
            return any(abs(v) > 0.05 for v in values)

        cfg = with_overrides(defaults(), source={"url": "sim://walk_forward?loop=1"},
                             poses={"openvr": "off", "vrchat": False},
                             oscquery={"address": mine, "discovery_wait_s": 10.0})
        zc = None
        session = build_session(cfg)      # waits for a VRChat: the Quest is the only one
        runner = threading.Thread(target=session.run, name="bridge")
        try:
            target = session.output("vrchat").target
            assert target.startswith(f"{theirs}:"), target
            runner.start()
            wait_for(lambda: walking(at_quest()["vertical"]), 20, "the Quest walking first")
            # VRChat starts on this PC: it takes the output, and the Quest is left standing
            zc = Zeroconf(interfaces=[mine], ip_version=IPVersion.V4Only)
            zc.register_service(ServiceInfo(
                OSC_UDP, f"{VRCHAT_PREFIX}HERE01.{OSC_UDP}", addresses=[socket.inet_aton(mine)],
                port=here.port, server="thispc.local."))
            wait_for(lambda: walking(v[0] for v in here.values("/input/Vertical")), 20,
                     "this PC's VRChat walking")
            wait_for(lambda: at_quest()["vertical"][-1:] == [0.0], 5, "the Quest's zero")
            seen = at_quest()["trackers"]
            time.sleep(1.0)
            assert at_quest()["trackers"] == seen      # nothing more goes there
            assert session.output("vrchat").target == f"{mine}:{here.port}"
            # the user chooses the Quest (the tray, the dashboard, oscquery.prefer)
            session.service.discovery.choose(quest_name)
            wait_for(lambda: at_quest()["trackers"] > seen + 50, 10, "the Quest chosen")
            wait_for(lambda: walking(at_quest()["vertical"][-20:]), 10, "the Quest walking")
            wait_for(lambda: here.last("/input/Vertical") == (0.0,), 5, "this PC's zero")
        finally:
            session.service.stop()
            if runner.is_alive():
                runner.join(10)
            session.close()
            if zc is not None:
                zc.close()
            quest.kill()
            _out, err = quest.communicate(timeout=10)
            assert b"Traceback" not in err, err.decode(errors="replace")
