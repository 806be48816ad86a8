"""OSCQuery for real on loopback: python-zeroconf browsers find our advertisement, our browser
finds a VRChat-Client-* service, and the bridge sends to what it found. Only the loopback
interface is used (no multicast leaves this machine)."""

from __future__ import annotations

import json
import socket
import threading
import urllib.request

import pytest
from zeroconf import ServiceBrowser, ServiceStateChange

from bridge.config import defaults, with_overrides
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.net.mdns import OSC_JSON, OSC_UDP, VRCHAT_PREFIX, Mdns
from bridge.net.oscquery import OscNode, OscQueryAdvertiser, unique_name
from bridge.net.vrchat_browser import VRChatBrowser
from bridge.runtime.app import build_session
from tests.helpers import vrchat_record, wait_for


@pytest.fixture
def mdns():
    m = Mdns("loopback")
    yield m
    m.close()


def browse(mdns: Mdns, service_type: str, prefix: str, timeout_s: float = 5.0):
    """A plain python-zeroconf browser, independent of ours: (name, info) of the first match."""
    found: list = []
    done = threading.Event()

    def changed(zeroconf, service_type, name, state_change):
        if state_change is ServiceStateChange.Added and name.startswith(prefix):
            found.append((name, zeroconf.get_service_info(service_type, name, timeout=2000)))
            done.set()

    b = ServiceBrowser(mdns.zc, service_type, handlers=[changed])
    done.wait(timeout_s)
    b.cancel()
    return found[0] if found else (None, None)


def test_our_advertisement_is_found_and_serves_the_tree(mdns):
    other = Mdns("loopback")       # a second mDNS stack, as VRChat would be
    nodes = [OscNode("/tracking/vrsystem/head/pose", "ffffff")]
    adv = OscQueryAdvertiser(mdns, unique_name("slipper-bridge-"), 45678, nodes).start()
    try:
        name, info = browse(other, OSC_JSON, adv.name)
        assert name is not None, "our _oscjson._tcp service was not found"
        assert info.parsed_addresses() == ["127.0.0.1"]      # one A record, loopback
        assert info.port == adv.http_port
        base = f"http://127.0.0.1:{info.port}"
        tree = json.load(urllib.request.urlopen(base + "/", timeout=5))
        node = tree["CONTENTS"]["tracking"]["CONTENTS"]["vrsystem"]["CONTENTS"]["head"][
            "CONTENTS"]["pose"]
        assert node["FULL_PATH"] == "/tracking/vrsystem/head/pose" and node["TYPE"] == "ffffff"
        host_info = json.load(urllib.request.urlopen(base + "/?HOST_INFO", timeout=5))
        assert host_info["OSC_PORT"] == 45678 and host_info["OSC_TRANSPORT"] == "UDP"
        sub = json.load(urllib.request.urlopen(base + "/tracking/vrsystem", timeout=5))
        assert "head" in sub["CONTENTS"]
        # attributes as the OSCQuery proposal's examples answer them: a pure container has
        # no TYPE ({ }), a method has one, a write-only method has no value to read (204)
        assert json.load(urllib.request.urlopen(base + "/tracking?TYPE", timeout=5)) == {}
        pose = "/tracking/vrsystem/head/pose"
        assert json.load(urllib.request.urlopen(base + pose + "?TYPE", timeout=5)) == {
            "TYPE": "ffffff"}
        assert urllib.request.urlopen(base + pose + "?VALUE", timeout=5).status == 204
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(base + pose + "?NOT_AN_ATTRIBUTE", timeout=5)
        assert e.value.code == 400
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(base + "/nothing/here", timeout=5)
        assert e.value.code == 404
        name, info = browse(other, OSC_UDP, adv.name)
        assert name is not None and info.port == 45678
    finally:
        adv.close()
        other.close()


def test_our_browser_finds_a_vrchat_client(mdns):
    fake = Mdns("loopback")
    adv = OscQueryAdvertiser(fake, unique_name(VRCHAT_PREFIX), 39123, [],
                             publish_json=False).start()
    try:
        browser = VRChatBrowser(mdns)
        found = browser.wait(5.0)
        browser.close()
        assert found is not None and found[:2] == ("127.0.0.1", 39123)
        assert found[2].startswith(VRCHAT_PREFIX)
    finally:
        adv.close()
        fake.close()




def _cfg(wait_s: float, **vrchat):
    # no port set: 9000 until OSCQuery finds VRChat (nothing listens on 9000 here)
    return with_overrides(defaults(), source={"url": "sim://walk_forward?seconds=3&speed=3"},
                          vrchat=vrchat, oscquery={"discovery_wait_s": wait_s})


def test_the_bridge_sends_to_the_vrchat_it_discovers():
    with MockVRChat("127.0.0.1", 0) as mock:
        fake = Mdns("loopback")
        adv = OscQueryAdvertiser(fake, unique_name(VRCHAT_PREFIX), mock.port, [],
                                 publish_json=False).start()
        try:
            session = build_session(_cfg(5.0))
            assert session.output("vrchat").target == f"127.0.0.1:{mock.port}"
            assert "OSCQuery" in session.output("vrchat").target_note
            session.run()
            wait_for(lambda: mock.packets > 100, 10, "VRChat to receive the bridge's packets")
            assert mock.invalid == 0
        finally:
            adv.close()
            fake.close()


def test_a_port_the_user_set_is_kept_when_vrchat_is_found():
    # VRChat started with --osc=9123:127.0.0.1:9001 still advertises 9000 (vrchat-community/osc
    # issues): discovery may give the address, never replace the port the user set
    with MockVRChat("127.0.0.1", 0) as mock:
        fake = Mdns("loopback")
        adv = OscQueryAdvertiser(fake, unique_name(VRCHAT_PREFIX), 9000, [],
                                 publish_json=False).start()
        try:
            session = build_session(_cfg(5.0, port=mock.port))
            assert session.output("vrchat").target == f"127.0.0.1:{mock.port}"
            assert "OSCQuery" in session.output("vrchat").target_note
            assert f"port {mock.port} as set" in session.output("vrchat").target_note
            session.run()
            wait_for(lambda: mock.packets > 100, 10, "VRChat to receive the bridge's packets")
        finally:
            adv.close()
            fake.close()


def test_a_vrchat_that_starts_later_is_picked_up():
    cfg = _cfg(0.0)
    session = build_session(cfg)
    assert session.output("vrchat").target == "127.0.0.1:9000"     # the fallback
    with MockVRChat("127.0.0.1", 0) as mock:
        fake = Mdns("loopback")
        adv = OscQueryAdvertiser(fake, unique_name(VRCHAT_PREFIX), mock.port, [],
                                 publish_json=False).start()
        try:
            session.run()
            wait_for(lambda: mock.packets > 20, 10, "VRChat to receive the bridge's packets")
            assert session.output("vrchat").target == f"127.0.0.1:{mock.port}"
            assert mock.invalid == 0
        finally:
            adv.close()
            fake.close()


def test_the_bridge_advertises_its_pose_port():
    session = build_session(with_overrides(_cfg(0.0), vrchat={"enabled": False}))
    try:
        other = Mdns("loopback")
        # its own name: another instance's record (a run beside this one, or one whose goodbye
        # this stack missed) may be cached under the same prefix
        name, info = browse(other, OSC_UDP, session.advertiser.name)
        other.close()
        assert name is not None and info.port == session.receiver.port
        tree = session.advertiser.tree
        assert set(tree["CONTENTS"]["tracking"]["CONTENTS"]["vrsystem"]["CONTENTS"]) == {
            "head", "leftwrist", "rightwrist"}
    finally:
        session.close()


def test_a_failed_start_closes_everything_and_keeps_the_recording(tmp_path):
    import os
    import socket

    from bridge.core.errors import ConfigError

    rec = tmp_path / "old.csv"
    rec.write_text("t,L0,L1,L2,L3,L4,L5,L6,L7\n0,1,1,1,1,1,1,1,1\n")
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    fds_before = len(os.listdir("/proc/self/fd"))
    cfg = with_overrides(_cfg(0.0), oscquery={"receive_port": taken.getsockname()[1]})
    try:
        with pytest.raises(ConfigError, match=r"cannot listen for OSC on 127\.0\.0\.1"):
            build_session(cfg, record_to=str(rec))
    finally:
        taken.close()
    assert rec.read_text().count("\n") == 2                   # untouched
    assert not (tmp_path / "old.csv.meta.json").exists()
    assert len(os.listdir("/proc/self/fd")) <= fds_before     # no socket left open


def test_a_quest_setup_listens_and_advertises_where_it_is_told():
    """A Quest running VRChat on its own reaches the bridge over the LAN: the receive port binds
    the address given and the records advertise it. (Only loopback addresses are used here:
    127.0.0.2 stands in for the LAN address.)"""
    cfg = with_overrides(_cfg(0.0), vrchat={"enabled": False},
                         oscquery={"receive_host": "127.0.0.2"}, poses={"openvr": "off"})
    session = build_session(cfg)
    try:
        assert session.receiver.host == "127.0.0.2"
        assert any(n.startswith("warning: the OSC receive port listens on 127.0.0.2")
                   for n in session.notes)
        other = Mdns("loopback")
        _, info = browse(other, OSC_UDP, "slipper-bridge-")
        other.close()
        assert info.parsed_addresses() == ["127.0.0.2"]
        base = f"http://127.0.0.1:{session.advertiser.http_port}"
        host_info = json.load(urllib.request.urlopen(base + "/?HOST_INFO", timeout=5))
        assert host_info["OSC_IP"] == "127.0.0.2"
    finally:
        session.close()


def test_the_vrchat_on_this_pc_is_preferred_over_one_elsewhere_on_the_network(mdns):
    # issue 31: a Quest in the same house advertises VRChat-Client-* too; it took the output.
    # The "elsewhere" VRChat is a record naming another address (10.77.0.5); this machine is
    # 127.0.0.1 here (the session passes its own addresses, net/lan.OwnAddresses)
    fake = Mdns("loopback")
    calls: list = []
    browser = VRChatBrowser(mdns, on_found=lambda *f: calls.append(f),
                            is_local=lambda host: host == "127.0.0.1")
    quest = vrchat_record("QUEST1", "10.77.0.5", 9000)
    here = vrchat_record("HERE01", "127.0.0.1", 9000)
    quest2 = vrchat_record("QUEST2", "10.77.0.6", 9000)
    try:
        fake.zc.register_service(quest)
        wait_for(lambda: browser.found is not None, 10, "the Quest's VRChat")
        assert browser.found[:2] == ("10.77.0.5", 9000)   # none here yet: the one there is
        fake.zc.register_service(here)
        wait_for(lambda: browser.found[0] == "127.0.0.1", 10, "this PC's VRChat")
        fake.zc.register_service(quest2)
        wait_for(lambda: len(browser.seen) == 3, 10, "the second Quest")
        assert browser.found[0] == "127.0.0.1"               # a newer one elsewhere does not win
        # this PC's VRChat restarts on another port: the update is followed
        moved = vrchat_record("HERE01", "127.0.0.1", 9123)
        fake.zc.update_service(moved)
        wait_for(lambda: browser.found == ("127.0.0.1", 9123, f"{VRCHAT_PREFIX}HERE01"), 10,
                 "the updated port")
        # it closes: the newest one elsewhere takes over
        fake.zc.unregister_service(moved)
        wait_for(lambda: browser.found[0] == "10.77.0.6", 10, "the removal")
        assert [c[0] for c in calls] == ["10.77.0.5", "127.0.0.1", "127.0.0.1", "10.77.0.6"]
    finally:
        browser.close()
        fake.close()


def test_the_user_chooses_a_vrchat_elsewhere_and_goes_back(mdns):
    # issue 31: "use another machine's only when none runs here or the user chose it". The
    # choice is a name as ``targets`` lists it (the tray's and the dashboard's list);
    # ``oscquery.prefer`` gives it at start
    fake = Mdns("loopback")
    calls: list = []
    quest_name = f"{VRCHAT_PREFIX}QUEST1"
    browser = VRChatBrowser(mdns, on_found=lambda *f: calls.append(f),
                            is_local=lambda host: host == "127.0.0.1", prefer=quest_name)
    here, quest = vrchat_record("HERE01", "127.0.0.1", 9000), vrchat_record(
        "QUEST1", "10.77.0.5", 9000)
    try:
        fake.zc.register_service(here)
        wait_for(lambda: browser.found is not None, 10, "this PC's VRChat")
        assert browser.found[0] == "127.0.0.1"     # the chosen one is not seen yet
        fake.zc.register_service(quest)
        wait_for(lambda: browser.found[0] == "10.77.0.5", 10, "the chosen Quest")
        listed = {t.name: t for t in browser.targets()}
        assert set(listed) == {f"{VRCHAT_PREFIX}HERE01", quest_name}
        assert listed[f"{VRCHAT_PREFIX}HERE01"].here and not listed[quest_name].here
        assert listed[quest_name].chosen and not listed[f"{VRCHAT_PREFIX}HERE01"].chosen
        browser.choose("")                          # automatic again: this PC's
        assert browser.found[0] == "127.0.0.1" and browser.prefer == ""
        browser.choose(quest_name)                  # the tray's or the dashboard's choice
        assert browser.found[0] == "10.77.0.5"
        fake.zc.unregister_service(quest)           # it goes away: this PC's takes over
        wait_for(lambda: browser.found[0] == "127.0.0.1", 10, "the Quest's removal")
        assert browser.prefer == quest_name         # ... and the choice waits for it
        assert [c[0] for c in calls] == ["127.0.0.1", "10.77.0.5", "127.0.0.1", "10.77.0.5",
                                         "127.0.0.1"]
    finally:
        browser.close()
        fake.close()


def _host_info_server(body: bytes):
    """A VRChat's OSCQuery HTTP server as far as discovery reads it: HOST_INFO only
    (http.server, independent of ours)."""
    from http.server import BaseHTTPRequestHandler, HTTPServer

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    server = HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


def test_a_vrchat_seen_only_through_its_oscquery_tree_is_found_at_its_host_info(mdns):
    # issue 31: VRChat's HOST_INFO names its OSC input (vrc-oscquery-lib reads OSC_IP and
    # OSC_PORT there); a VRChat advertising only _oscjson._tcp was missed
    from zeroconf import ServiceInfo

    good = _host_info_server(json.dumps({"NAME": "VRChat-Client-TREE01", "OSC_IP": "127.0.0.1",
                                         "OSC_PORT": 9123, "OSC_TRANSPORT": "UDP"}).encode())
    bad = _host_info_server(b'{"OSC_PORT": true}')      # hostile: not a port
    fake = Mdns("loopback")
    browser = VRChatBrowser(mdns, is_local=lambda host: host == "127.0.0.1")
    try:
        for tag, server in (("BAD001", bad), ("TREE01", good)):
            fake.zc.register_service(ServiceInfo(
                OSC_JSON, f"{VRCHAT_PREFIX}{tag}.{OSC_JSON}",
                addresses=[socket.inet_aton("127.0.0.1")], port=server.server_address[1],
                server=f"vrchat-{tag.lower()}.local."))
        wait_for(lambda: browser.found is not None, 10, "the VRChat seen through its tree")
        assert browser.found == ("127.0.0.1", 9123, f"{VRCHAT_PREFIX}TREE01")
        assert list(browser.seen) == [f"{VRCHAT_PREFIX}TREE01"]     # the hostile one ignored
    finally:
        browser.close()
        fake.close()
        good.shutdown()
        bad.shutdown()
