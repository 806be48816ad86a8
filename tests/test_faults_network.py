"""Network faults (issue 10): ports taken at start, oversized and malformed packets on our OSC
receive port, and a flood of them. Everything is real: UDP and TCP sockets on 127.0.0.1, the
port holder a real process of its own. (A receiver that is down is
tests/test_vrchat_sink.py::test_a_receiver_that_is_down_never_stops_the_service.)"""

from __future__ import annotations

import contextlib
import logging
import os
import random
import socket
import subprocess
import sys
import threading
import time

import pytest

from bridge.config import defaults, with_overrides
from bridge.core.errors import ConfigError
from bridge.net.osc_receiver import MAX_OSC_DATAGRAM, QUEUE_LEN, OscReceiver
from bridge.net.port_owner import holder
from bridge.protocols.osc import encode_bundle, encode_message
from bridge.protocols.vrchat import vrsystem_address
from bridge.runtime.app import build_session
from bridge.sinks.steamvr_driver_shim import VMTSink
from bridge.sources.vrchat_poses import VRChatPoses
from bridge.ui.dashboard.launch import start_dashboard
from tests.helpers import free_udp_port, wait_for

LINUX = sys.platform.startswith("linux")
HEAD = vrsystem_address("head")
HEAD_POSE = [0.1, 1.6, 0.2, 0.0, 90.0, 0.0]

HOLDER = """
import socket, sys
kind = socket.SOCK_DGRAM if sys.argv[1] == "udp" else socket.SOCK_STREAM
s = socket.socket(socket.AF_INET, kind)
s.bind(("127.0.0.1", 0))
if kind == socket.SOCK_STREAM:
    s.listen()
print(s.getsockname()[1], flush=True)
sys.stdin.read()
"""


@contextlib.contextmanager
def port_held_by_another_process(proto: str):
    """(port, process): a real process of its own holding a port on 127.0.0.1 until the end."""
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, proto], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        port = int(proc.stdout.readline())
        yield port, proc
    finally:
        proc.stdin.close()
        proc.wait(timeout=10)
        proc.stdout.close()


def process_name() -> str:
    """What Linux calls the holder (its executable's name, cut to 15 characters): worked out
    here from how it was started, not read back from /proc as the code under test does."""
    return os.path.basename(sys.executable)[:15]


def _quiet_cfg(**over):
    """A session with nothing but what a test asks for (no OSCQuery, no VRChat output)."""
    base = {"source": {"url": "sim://tour?loop=1"}, "vrchat": {"enabled": False},
            "oscquery": {"enabled": False}, "poses": {"openvr": "off", "vrchat": False}}
    for k, v in over.items():
        base[k] = {**base.get(k, {}), **v}
    return with_overrides(defaults(), **base)


# -- ports in use at start -------------------------------------------------------------------------

@pytest.mark.skipif(not LINUX, reason="the holder is named from /proc on Linux only")
def test_a_taken_receive_port_names_the_port_its_use_and_the_holder():
    with port_held_by_another_process("udp") as (port, proc):
        cfg = _quiet_cfg(poses={"vrchat": True}, oscquery={"receive_port": port})
        with pytest.raises(ConfigError) as e:
            build_session(cfg)
    msg = str(e.value)
    assert "\n" not in msg
    assert f"127.0.0.1:{port}" in msg and "VRChat's pose output" in msg
    assert f"{process_name()} (pid {proc.pid}" in msg
    assert "oscquery.receive_port" in msg                 # and how to fix it


@pytest.mark.skipif(not LINUX, reason="the holder is named from /proc on Linux only")
def test_a_taken_dashboard_port_is_a_warning_naming_the_holder(tmp_path):
    with port_held_by_another_process("tcp") as (port, proc):
        cfg = _quiet_cfg(dashboard={"enabled": True, "port": port})
        session = build_session(cfg)
        try:
            url = start_dashboard(session, cfg, config_path=tmp_path / "config.toml",
                                  calibration_path=None)
        finally:
            session.close()
    assert url is None                                    # the bridge started all the same
    warning = session.notes[-1]
    assert warning.startswith("warning: dashboard: cannot listen on 127.0.0.1:")
    assert f":{port} (TCP)" in warning and f"pid {proc.pid}" in warning
    assert "[dashboard] port" in warning


@pytest.mark.skipif(not LINUX, reason="the holder is named from /proc on Linux only")
def test_a_taken_vmt_status_port_leaves_the_trackers_running_and_names_the_holder():
    with port_held_by_another_process("udp") as (port, proc):
        sink = VMTSink("127.0.0.1", free_udp_port(), listen_port=port)
        try:
            state = sink.state()
        finally:
            sink.close()
    assert "the VMT driver's status" in state and "sinks.vmt.listen_port" in state
    assert f"127.0.0.1:{port}" in state and f"pid {proc.pid}" in state


def test_without_proc_the_hint_is_the_command_that_finds_the_holder():
    assert "`netstat -ano -p UDP | findstr :9001`" in holder(9001, "udp", platform="win32")
    assert "`lsof -nP -iTCP:8765 -sTCP:LISTEN`" in holder(8765, "tcp", platform="darwin")
    # a well-known port says who usually holds it
    assert "VRChat" in holder(9001, "udp", platform="win32")
    assert "VMT Manager" in holder(39571, "udp", platform="darwin")


# -- oversized and malformed packets ---------------------------------------------------------------

def _nested_bundles(depth: int) -> bytes:
    """Bundles in bundles: python-osc recurses per level and gives up with RecursionError."""
    d = encode_message("/a", [1.0])
    for _ in range(depth):
        d = encode_bundle([d])
    return d


def _exactly(size: int) -> bytes:
    """A valid OSC message of exactly ``size`` bytes (a string argument fills it)."""
    head = encode_message("/avatar/parameters/Fill", ["x"])
    return encode_message("/avatar/parameters/Fill", ["x" * (size - len(head) + 1)])


MALFORMED = [
    b"\x00", b"hello", b"#bundle\x00", b"/x\x00\x00,s\x00\x00abc",           # cut short
    b"/\xff\xfe\x00,f\x00\x00\x00\x00\x00\x00",                            # not UTF-8
    b"#bundle\x00" + b"\x00" * 8 + b"\x7f\xff\xff\xff",                      # size past the end
    _nested_bundles(400),                                                  # under 8 KiB
]


@pytest.fixture
def receiver():
    rx = OscReceiver("127.0.0.1", 0).start()
    yield rx
    rx.close()


@pytest.fixture
def sender():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield s
    s.close()


def _seen(rx: OscReceiver) -> int:
    return rx.received + rx.malformed + rx.oversized


def _wait_seen(rx: OscReceiver, n: int, timeout_s: float = 10.0) -> None:
    """Until the receiver has taken in ``n`` datagrams (wait_for's 50 ms steps, but finer:
    a round is taken in within a millisecond or two)."""
    end = time.monotonic() + timeout_s
    while _seen(rx) < n:
        assert time.monotonic() < end, f"the receiver took in {_seen(rx)} of {n} datagrams"
        time.sleep(0.001)


def test_oversized_and_malformed_datagrams_are_counted_and_valid_ones_still_arrive(
        receiver, sender, caplog):
    assert len(_nested_bundles(400)) < MAX_OSC_DATAGRAM
    to = ("127.0.0.1", receiver.port)
    with caplog.at_level(logging.WARNING, logger="bridge.net"):
        for data in [*MALFORMED, *MALFORMED]:
            sender.sendto(data, to)
        sender.sendto(b"\x00" * (MAX_OSC_DATAGRAM + 1), to)
        sender.sendto(encode_message("/avatar/parameters/Big", ["y" * 60000]), to)
        sender.sendto(_exactly(MAX_OSC_DATAGRAM), to)            # the limit itself is fine
        sender.sendto(encode_message(HEAD, HEAD_POSE), to)
        wait_for(lambda: _seen(receiver) >= 2 * len(MALFORMED) + 4, 10, "every datagram")
    assert receiver.malformed == 2 * len(MALFORMED)
    assert receiver.oversized == 2
    addresses = [a for _, a, _ in receiver.drain()]
    assert addresses == ["/avatar/parameters/Fill", HEAD]
    # each kind of drop is logged once, naming the port, not once per datagram
    said = [r.getMessage() for r in caplog.records]
    assert sum("malformed" in m for m in said) == 1
    assert sum("longer than 8192 bytes" in m for m in said) == 1
    assert all(f":{receiver.port}" in m for m in said)
    assert receiver.problems() == f"{2 * len(MALFORMED)} malformed, 2 oversized"


# -- floods ----------------------------------------------------------------------------------------

def test_a_flood_is_counted_and_bounded_and_the_next_pose_is_still_applied(receiver, sender):
    """Thousands of valid, malformed and oversized datagrams while nobody drains the queue.
    Sent in rounds the receiver has taken in (loopback drops nothing then), so every count
    is exact."""
    to = ("127.0.0.1", receiver.port)
    rng = random.Random(10)
    valid = encode_message("/avatar/parameters/Flood", [0.5])
    rounds, per_round = 150, 20
    for r in range(rounds):
        for _ in range(per_round):
            sender.sendto(valid, to)
            sender.sendto(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40))), to)
        sender.sendto(b"\xff" * (MAX_OSC_DATAGRAM + 100), to)
        _wait_seen(receiver, (r + 1) * (2 * per_round + 1))
    n = rounds * per_round
    # random bytes may happen to parse as OSC: whatever did not, was counted as malformed
    assert receiver.received + receiver.malformed == 2 * n
    assert receiver.malformed > n * 0.9
    assert receiver.oversized == rounds
    assert len(receiver.queue) == QUEUE_LEN                 # bounded ...
    assert receiver.dropped == receiver.received - QUEUE_LEN   # ... and what fell out counted
    sender.sendto(encode_message(HEAD, HEAD_POSE), to)
    wait_for(lambda: receiver.received > n, 10, "the pose after the flood")
    poses = VRChatPoses(receiver).poll(time.monotonic())
    assert poses.head is not None
    assert poses.head.position == pytest.approx((0.1, 1.6, 0.2))


def test_an_unpaced_flood_on_the_running_bridge_never_stops_it():
    """A running bridge's receive port is flooded as fast as a socket can send (the kernel
    drops what does not fit); VRChat's next head pose still reaches the service."""
    port = free_udp_port()
    cfg = _quiet_cfg(poses={"vrchat": True}, oscquery={"receive_port": port})
    session = build_session(cfg)
    service, rx = session.service, session.receiver
    runner = threading.Thread(target=session.run, name="test service")
    runner.start()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        to = ("127.0.0.1", port)
        wait_for(lambda: service.stats.frames > 0, 10, "the service to tick")
        datagrams = [encode_message("/avatar/parameters/Flood", [1.0]), b"garbage",
                     _nested_bundles(400), b"\x00" * 20000]
        sent = 0
        for i in range(20000):
            with contextlib.suppress(BlockingIOError):
                s.sendto(datagrams[i % len(datagrams)], to)
                sent += 1
        frames_after_flood = service.stats.frames
        poses_sent = 0

        def head_applied():
            nonlocal poses_sent
            s.sendto(encode_message(HEAD, HEAD_POSE), to)
            poses_sent += 1
            head = service.room_poses.head
            return head is not None and head.position == pytest.approx((0.1, 1.6, 0.2))

        wait_for(head_applied, 15, "the head pose after the flood")
        wait_for(lambda: service.stats.frames > frames_after_flood, 10, "more ticks")
        assert rx.malformed > 0 and rx.oversized > 0            # counted, not raised
        assert rx.received + rx.malformed + rx.oversized <= sent + poses_sent   # none invented
        assert len(rx.queue) <= QUEUE_LEN
        assert runner.is_alive()
    finally:
        s.close()
        service.stop()
        runner.join(10)
    assert not runner.is_alive()
