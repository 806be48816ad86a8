"""Security (issues 10, 17): every listener on loopback unless the user chooses otherwise (and
is warned), but for OSCQuery's announced local-network address, whose ports take only this
machine (tests/test_oscquery_lan.py tries them from another host in a network namespace); the
HTTP servers' limits, and config values that are never run as code."""

from __future__ import annotations

import http.client
import os
import socket
import sys
from pathlib import Path

import pytest

from bridge.config import defaults, env_overrides, load_config, with_overrides
from bridge.core.errors import ConfigError
from bridge.net.exposure import exposure_warning
from bridge.net.http_limits import MAX_HEADER_BYTES, MAX_REQUEST_LINE
from bridge.net.mdns import MDNS_GROUP, MDNS_PORT
from bridge.runtime.app import MDNS_ALL_NOTE, build_session
from bridge.ui.dashboard import Dashboard
from bridge.ui.dashboard.launch import start_dashboard
from tests.helpers import free_tcp_port, free_udp_port

LINUX = sys.platform.startswith("linux")


def _listening_sockets() -> set[tuple[str, str, int]]:
    """(proto, address, port) of every UDP socket not connected to a peer and every listening
    TCP socket this process holds, from /proc (IPv4 only: no listener of ours is IPv6)."""
    ours = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            link = os.readlink(fd)
        except OSError:
            continue
        if link.startswith("socket:["):
            ours.add(link[len("socket:["):-1])
    found = set()
    for proto in ("udp", "tcp"):
        for line in Path(f"/proc/net/{proto}").read_text().splitlines()[1:]:
            cols = line.split()
            if cols[9] not in ours:
                continue
            if (proto == "udp" and cols[2] != "00000000:0000") or (proto == "tcp"
                                                                    and cols[3] != "0A"):
                continue           # a sender connected to its peer, or a TCP connection
            hexaddr, hexport = cols[1].split(":")
            addr = socket.inet_ntoa(bytes.fromhex(hexaddr)[::-1])
            found.add((proto, addr, int(hexport, 16)))
    return found


def _full_bridge(tmp_path, **oscquery):
    cfg = with_overrides(
        defaults(), source={"url": "sim://tour"}, poses={"openvr": "off"},
        vrchat={"port": free_udp_port(), "trackers": False},   # found by OSCQuery, else this
        oscquery={"discovery_wait_s": 0.0, **oscquery},
        vmt={"enabled": True, "port": free_udp_port(), "listen_port": free_udp_port()},
        vmc={"enabled": True, "port": free_udp_port()},
        dashboard={"enabled": True, "port": free_tcp_port()})
    before = _listening_sockets()
    session = build_session(cfg)
    assert start_dashboard(session, cfg, config_path=tmp_path / "config.toml",
                           calibration_path=None)
    opened = _listening_sockets() - before
    vmt = next(s for s in session.service.sinks if s.name == "steamvr")
    expected = {("udp", "127.0.0.1", session.receiver.port),
                ("udp", "127.0.0.1", vmt.receiver.port),
                ("tcp", "127.0.0.1", session.advertiser.http_port),
                ("tcp", "127.0.0.1", cfg.dashboard.port)}
    assert expected <= opened                           # each listener was seen
    return session, {s for s in opened if s[1] != "127.0.0.1"}


@pytest.mark.skipif(not LINUX, reason="reads the process's sockets from /proc")
def test_with_oscquery_kept_on_loopback_every_listener_is_on_loopback(tmp_path):
    session, exposed = _full_bridge(tmp_path, interfaces="loopback")
    try:
        # the only one off 127.0.0.1 is mDNS's listen socket, bound to the group's address
        # (only datagrams sent to the group; with IP_MULTICAST_ALL off, only those it joined
        # the group for: on loopback). Before issue 32 it was zeroconf's 0.0.0.0:5353, which
        # takes unicast from the whole network.
        assert exposed == {("udp", MDNS_GROUP, MDNS_PORT)}, exposed
        assert not [n for n in session.notes if n.startswith("warning:")]
    finally:
        session.close()


@pytest.mark.skipif(not LINUX, reason="reads the process's sockets from /proc")
def test_by_default_only_mdns_and_the_announced_address_leave_loopback(tmp_path):
    from bridge.net.lan import own_addresses

    session, exposed = _full_bridge(tmp_path)
    try:
        lan = session.advertiser.lan_host
        if lan is None:             # a machine with no network: loopback only, and said so
            assert exposed <= {("udp", "0.0.0.0", MDNS_PORT)}, exposed
            assert any("no local network found" in n for n in session.notes)
            return
        assert lan in own_addresses() and lan != "127.0.0.1"
        allowed = {("udp", "0.0.0.0", MDNS_PORT), ("udp", lan, session.receiver.port),
                   ("tcp", lan, session.advertiser.http_port)}
        # zeroconf binds 5353 on each interface it announces on, too
        assert {s for s in exposed if s[2] != MDNS_PORT} <= allowed, exposed
        assert ("udp", lan, session.receiver.port) in exposed
        assert ("tcp", lan, session.advertiser.http_port) in exposed
        assert not [n for n in session.notes if n.startswith("warning:")]
        assert any("answer only this machine" in n for n in session.notes)
    finally:
        session.close()


@pytest.mark.skipif(sys.platform == "darwin",
                    reason="macOS binds only 127.0.0.1 of 127/8 unless an alias is added")
def test_choosing_another_address_is_one_warning_line_naming_listener_address_and_key():
    cfg = with_overrides(defaults(), source={"url": "sim://tour"}, vrchat={"enabled": False},
                         oscquery={"enabled": False, "receive_host": "127.0.0.2",
                                   "receive_port": free_udp_port()},
                         poses={"openvr": "off", "vrchat": True})
    session = build_session(cfg)
    try:
        warnings = [n for n in session.notes if n.startswith("warning:")]
        port = session.receiver.port
    finally:
        session.close()
    assert len(warnings) == 1 and "\n" not in warnings[0]
    assert f"127.0.0.2:{port}" in warnings[0] and "oscquery.receive_host" in warnings[0]
    assert "every network interface (0.0.0.0:9001)" in exposure_warning(
        "the OSC receive port", "0.0.0.0", 9001, "oscquery.receive_host")
    assert exposure_warning("the OSC receive port", "localhost", 9001, "k") is None
    assert "oscquery.interfaces" in MDNS_ALL_NOTE and "5353" in MDNS_ALL_NOTE


# -- HTTP limits -----------------------------------------------------------------------------------

def _status(port: int, path: str = "/", headers: dict | None = None) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.request("GET", path, headers={"Host": f"127.0.0.1:{port}", **(headers or {})})
        r = conn.getresponse()
        r.read()
        return r.status
    finally:
        conn.close()


def _refuses_oversized_requests(port: int, ok_path: str) -> None:
    assert _status(port, "/" + "a" * MAX_REQUEST_LINE) == 414
    big = {f"X-Fill-{i}": "b" * 8000 for i in range(MAX_HEADER_BYTES // 8000 + 1)}
    assert _status(port, ok_path, big) == 431
    assert _status(port, ok_path) == 200                  # and it goes on serving


@pytest.fixture
def oscquery_session():
    cfg = with_overrides(defaults(), source={"url": "sim://tour"}, vrchat={"enabled": False},
                         poses={"openvr": "off"})
    session = build_session(cfg)
    yield session
    session.close()


def test_the_oscquery_server_refuses_oversized_requests(oscquery_session):
    _refuses_oversized_requests(oscquery_session.advertiser.http_port, "/?HOST_INFO")


def test_the_oscquery_server_cuts_off_a_client_that_sends_nothing(oscquery_session):
    """A connection that never sends its request must not hold a server thread for ever: the
    server closes it (after REQUEST_TIMEOUT_S), well before this client's own 10 s."""
    with socket.create_connection(("127.0.0.1", oscquery_session.advertiser.http_port),
                                  timeout=10) as c:
        assert c.recv(1) == b""                            # closed by the server
    assert _status(oscquery_session.advertiser.http_port, "/?HOST_INFO") == 200


@pytest.fixture
def dashboard(tmp_path):
    cfg = with_overrides(defaults(), source={"url": "sim://tour"}, vrchat={"enabled": False},
                         oscquery={"enabled": False}, poses={"openvr": "off", "vrchat": False})
    session = build_session(cfg)
    dash = Dashboard(session.service, cfg, tmp_path / "config.toml", None, 0).start()
    yield dash
    dash.close()
    session.close()


def test_the_dashboard_refuses_oversized_requests(dashboard):
    _refuses_oversized_requests(dashboard.port, "/api/settings")


def test_the_dashboard_refuses_a_huge_body_without_reading_it(dashboard):
    conn = http.client.HTTPConnection("127.0.0.1", dashboard.port, timeout=10)
    try:
        conn.putrequest("POST", "/api/settings", skip_host=True)
        conn.putheader("Host", f"127.0.0.1:{dashboard.port}")
        conn.putheader("Content-Type", "application/json")
        conn.putheader("Content-Length", str(10 << 20))   # announced, never sent
        conn.endheaders()
        r = conn.getresponse()
        assert r.status == 400 and b"64 KiB" in r.read()
    finally:
        conn.close()


# -- nothing is evaluated --------------------------------------------------------------------------

def test_config_values_that_look_like_code_are_only_ever_text(tmp_path):
    marker = tmp_path / "ran"
    code = f"__import__('pathlib').Path({str(marker)!r}).touch()"
    cfg_file = tmp_path / "config.toml"
    cfg_file.write_text(f'[source]\nurl = "{code}"\n[sinks.vrchat]\nhost = "{code}"\n',
                        encoding="utf-8")
    cfg = load_config(cfg_file)
    assert cfg.source.url == code and cfg.vrchat.host == code      # taken as the text it is
    # a list from the environment is JSON, never Python: code is a one-line error
    with pytest.raises(ConfigError) as e:
        env_overrides({"SLIPPER_BRIDGE_SINKS_VRCHAT_TRACKER_IDS": f"[1, 2, {code} or 3]"})
    assert "\n" not in str(e.value) and "SLIPPER_BRIDGE_SINKS_VRCHAT_TRACKER_IDS" in str(e.value)
    assert not marker.exists()
