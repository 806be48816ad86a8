"""Process faults (issue 10): SIGTERM and Ctrl-C (SIGINT) at any point leave VRChat's locomotion
axes at 0 and the VMT trackers disabled.

All real: a real ``python -m bridge run`` process, real signals, a mock VRChat and a stand-in
VMT driver on real UDP sockets on loopback (the driver's side decoded by python-osc, not by our
encoder), a real TCP port standing in for silent slippers and a real FIFO for a source that is
slow to open. Nothing is mocked inside the bridge.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from bridge.core.calibration import Calibration, save_calibration
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.protocols.vmt import ADDR_ROOM_DRIVER, ADDR_ROOM_UNITY, ENABLE_DISABLE
from bridge.ui.signals import EXIT_INTERRUPTED
from tests.helpers import free_tcp_port, free_udp_port, wait_for
from tests.osc_capture import OscCapture

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
BRIDGE = [sys.executable, "-m", "bridge"]
VMT_INDICES = (4, 5, 6)
AXES = ("/input/Vertical", "/input/Horizontal", "/input/LookHorizontal")


def _start(source: str, mock: MockVRChat, vmt: OscCapture, *extra: str,
           env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [*BRIDGE, "run", "--source", source, "--vrchat", f"127.0.0.1:{mock.port}",
         "--vmt", f"127.0.0.1:{vmt.port}", "--no-oscquery", "--no-openvr",
         "--vrchat-listen", str(free_udp_port()), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # the VMT status port (39571) is left alone: other runs on this machine may hold it
        env={**os.environ, "SLIPPER_BRIDGE_SINKS_VMT_LISTEN_PORT": "0",
             "SLIPPER_BRIDGE_SINKS_VMT_INDICES": json.dumps(list(VMT_INDICES)), **(env or {})})


def _vmt_enables(vmt: OscCapture) -> dict[int, list[int]]:
    """Per tracker index, the enable argument of every pose message, in order of arrival."""
    out: dict[int, list[int]] = {}
    for _, address, _, args in list(vmt.messages):
        if address in (ADDR_ROOM_UNITY, ADDR_ROOM_DRIVER):
            out.setdefault(args[0], []).append(args[1])
    return out


def _stop(p: subprocess.Popen, signals: list[int], mock: MockVRChat,
          vmt: OscCapture) -> tuple[int, str]:
    for i, sig in enumerate(signals):
        if i:
            time.sleep(0.05)         # a second Ctrl-C, while the first one is being handled
        p.send_signal(sig)
    _, err = p.communicate(timeout=30)
    time.sleep(0.2)                  # let the last datagrams land
    vmt.settle(0.5)
    return p.returncode, err


def _assert_left_standing_still(mock: MockVRChat, vmt: OscCapture) -> None:
    """Every /input axis VRChat got ends at 0; every VMT tracker that was enabled ends disabled."""
    assert mock.invalid == 0, mock.last_invalid
    for address in [a for a in mock.stats if a.startswith("/input/")]:
        assert mock.last(address) == (0.0,), f"{address} left at {mock.last(address)}"
    for index, enables in _vmt_enables(vmt).items():
        if any(e != ENABLE_DISABLE for e in enables):
            assert enables[-1] == ENABLE_DISABLE, f"VMT tracker {index} left enabled"


def _walking(mock: MockVRChat, vmt: OscCapture) -> bool:
    v = mock.last("/input/Vertical")
    driven = {i for i, e in _vmt_enables(vmt).items() if e and e[-1] != ENABLE_DISABLE}
    return bool(v and v[0] > 0.2) and driven == set(VMT_INDICES)


@pytest.mark.parametrize("signals", [[signal.SIGTERM], [signal.SIGINT], [signal.SIGHUP],
                                     [signal.SIGINT, signal.SIGINT],
                                     [signal.SIGINT] * 12],
                         ids=["SIGTERM", "Ctrl-C", "SIGHUP (the terminal closed)", "Ctrl-C twice",
                              "Ctrl-C all through the stop"])
def test_a_signal_while_walking_leaves_the_avatar_still_and_the_trackers_off(signals):
    """Simulated slippers walking forward: VRChat's Vertical axis is well above 0 and the three
    VMT trackers are driven when the signal comes. A second Ctrl-C (an impatient user) lands
    while the first one is being handled, or after it; either way the stop stays clean."""
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock, OscCapture() as vmt:
        p = _start("sim://walk_forward?speed=2", mock, vmt)
        try:
            wait_for(lambda: _walking(mock, vmt) or p.poll() is not None, 30, "walking")
            assert p.poll() is None, p.communicate()[1]
        finally:
            rc, err = _stop(p, signals, mock, vmt)
        if len(signals) == 1:
            assert rc == 0, err
        else:   # the second one may come after the service closed: 'interrupted', still clean,
            # and never an end by the signal itself (-2), wherever in the stop it lands
            assert rc in (0, EXIT_INTERRUPTED), (rc, err)
        assert "Traceback" not in err, err
        assert max(v[0] for v in mock.values("/input/Vertical")) > 0.2
        _assert_left_standing_still(mock, vmt)
        enables = _vmt_enables(vmt)
        assert set(enables) == set(VMT_INDICES)
        assert all(e[-1] == ENABLE_DISABLE for e in enables.values())


def test_a_closed_terminal_stops_a_recording_run_cleanly(tmp_path):
    """Issue 32: SIGHUP (the terminal closed) killed ``run`` in 8 ms with exit 129, the axes
    left walking and the recording's sidecar saying incomplete. Now it stops as Ctrl-C does."""
    from bridge.protocols.csv_formats import read_load_csv
    from bridge.sinks.recorder import meta_path

    rec = tmp_path / "walk.csv"
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock, OscCapture() as vmt:
        p = _start("sim://walk_forward?speed=2", mock, vmt, "--record", str(rec))
        try:
            wait_for(lambda: _walking(mock, vmt) or p.poll() is not None, 30, "walking")
            assert p.poll() is None, p.communicate()[1]
        finally:
            rc, err = _stop(p, [signal.SIGHUP], mock, vmt)
        assert rc == 0 and "Traceback" not in err, (rc, err)
        _assert_left_standing_still(mock, vmt)
    meta = json.loads(meta_path(rec).read_text())
    assert meta["complete"] is True, meta
    assert meta["frames"] == len(list(read_load_csv(rec))) > 50


def test_sigterm_before_the_first_frame_stops_cleanly(tmp_path):
    """Silent slippers: a real TCP port that takes the connection (the kernel's backlog) and never
    answers, as slippers that are plugged in but send nothing. The bridge is running (its
    dashboard answers, started after the stop handler went in) and no frame has come. SIGTERM:
    exit 0, VRChat's axes are set to 0 anyway (they latch, whatever an earlier run left), and
    VMT is told nothing (no tracker was ever enabled)."""
    cal = save_calibration(Calibration(
        standing_kg=(9.0,) * 8, twist_right_kg=(7.2, 7.2), twist_left_kg=(-7.2, -7.2),
        offset_counts=(0.0,) * 8, scale_kg_per_count=(1 / 21000,) * 8), tmp_path / "cal.json")
    dash = free_tcp_port()
    with socket.socket() as slippers, MockVRChat("127.0.0.1", 0, keep_history=True) as mock, \
            OscCapture() as vmt:
        slippers.bind(("127.0.0.1", 0))
        slippers.listen(8)
        p = _start(f"socket://127.0.0.1:{slippers.getsockname()[1]}", mock, vmt,
                   "--calibration", str(cal),
                   env={"SLIPPER_BRIDGE_DASHBOARD_ENABLED": "true",
                        "SLIPPER_BRIDGE_DASHBOARD_PORT": str(dash)})
        try:
            state = wait_for(lambda: _dashboard_state(dash) or p.poll() is not None, 30,
                             "the dashboard")
            assert p.poll() is None, p.communicate()[1]
            assert state["device"]["frames"] == 0      # the service ticks, with no frame yet
        finally:
            rc, err = _stop(p, [signal.SIGTERM], mock, vmt)
        assert rc == 0 and "Traceback" not in err, err
        assert [mock.last(a) for a in AXES] == [(0.0,)] * 3   # sent at the stop, all zero
        _assert_left_standing_still(mock, vmt)
        assert _vmt_enables(vmt) == {}


def _dashboard_state(port: int) -> dict | None:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=1.0) as r:
            return json.loads(r.read())
    except (OSError, ValueError):
        return None


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO (POSIX)")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP],
                         ids=["SIGTERM", "Ctrl-C", "SIGHUP"])
def test_a_signal_during_start_up_closes_what_was_opened(tmp_path, isolated_config, sig):
    """The signal comes while the bridge is still opening its source. Simulated: a source slow to
    open; the recording it replays is a real FIFO, whose open() waits until a writer comes (none
    does), so start-up is held there for as long as the test likes. SIGTERM does what Ctrl-C does
    there: start-up unwinds and the exit is 'interrupted' (130) with one line, not a kill (-15).
    Nothing was sent, so nothing is left moving."""
    fifo = tmp_path / "slow.csv"
    os.mkfifo(fifo)
    log = isolated_config / "logs" / "slipper-bridge.log"
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock, OscCapture() as vmt:
        p = _start(f"replay://{fifo}", mock, vmt)
        try:
            wait_for(lambda: log.exists() or p.poll() is not None, 30, "the bridge to start")
            time.sleep(0.3)          # on its way to, or waiting in, the FIFO's open()
            assert p.poll() is None, p.communicate()[1]
        finally:
            rc, err = _stop(p, [sig], mock, vmt)
        assert rc == EXIT_INTERRUPTED, (rc, err)
        assert err.strip() == "interrupted; nothing more was written"
        assert mock.packets == 0 and vmt.packets == 0


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO (POSIX)")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGHUP, signal.SIGTERM],
                         ids=["Ctrl-C", "SIGHUP", "SIGTERM"])
def test_a_signal_while_the_command_line_is_imported_is_one_line(tmp_path, sig):
    """Issue 32: a signal that came while the command line's modules were still being imported
    gave a traceback and exit -2. Held there for the test: a stand-in for a library the command
    line imports (platformdirs, first on the path) that reads a FIFO nobody writes to."""
    fifo = tmp_path / "hold"
    os.mkfifo(fifo)
    shadow = tmp_path / "shadow"
    shadow.mkdir()
    (shadow / "platformdirs.py").write_text(f"open({str(fifo)!r}).read()\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(shadow), *filter(None, [os.environ.get("PYTHONPATH")])])}
    p = subprocess.Popen([*BRIDGE, "ports"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env)
    writer = None
    try:
        def reading() -> bool:      # the stand-in has the FIFO open: it is in the import
            nonlocal writer
            try:
                writer = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
                return True
            except OSError:
                return p.poll() is not None
        wait_for(reading, 30, "the import to be held")
        assert p.poll() is None, p.communicate()
        time.sleep(0.1)
        p.send_signal(sig)
        _out, err = p.communicate(timeout=30)
    finally:
        if writer is not None:
            os.close(writer)
        if p.poll() is None:
            p.kill()
    assert p.returncode == EXIT_INTERRUPTED, (p.returncode, err)
    assert err.strip() == "interrupted; nothing more was written", err


STOP_IN_A_HANDLER = """
import os, signal, sys, threading, time
from bridge.runtime.service import Service
from bridge.sources import open_source
from bridge.core.calibration import Calibration

svc = Service(open_source("sim://stand?paced=0"), [], Calibration.from_standing([8.8] * 8))
signal.signal(signal.SIGUSR1, lambda *_a: svc.stop())
stop = threading.Event()

def pester():
    while not stop.is_set():
        os.kill(os.getpid(), signal.SIGUSR1)
        time.sleep(0.0005)

t = threading.Thread(target=pester, daemon=True)
t.start()
end = time.monotonic() + 1.0
n = 0
while time.monotonic() < end:
    svc._drain_commands()       # the tick's own get, as each tick begins
    n += 1
stop.set()
print("drained", n)
"""


def test_a_stop_asked_in_a_signal_handler_never_waits_for_the_tick():
    """Ctrl-C's handler calls ``stop`` in the main thread, which may be in the middle of the
    tick's own take from the command queue at that moment. A queue with a lock deadlocked there
    (a CI run's Ctrl-C hung for 30 s). Here the main thread does nothing but take commands while
    another thread signals it every half millisecond for a second. The old queue failed within
    that second every time it was tried: its lock, re-entered by the handlers, ended the
    process in a RecursionError (in CI, the one signal of a Ctrl-C deadlocked it instead)."""
    r = subprocess.run([sys.executable, "-c", STOP_IN_A_HANDLER], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 0 and r.stdout.startswith("drained "), r.stderr
