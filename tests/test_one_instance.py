"""Issue 32: a second bridge on the same config is refused with one line naming the running
one, a second tray brings the running one's dashboard forward, and the lock never outlives the
process (a kill -9 leaves nothing that blocks the next start). Real processes, real OS locks
(flock), a real UDP mock VRChat."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys

import pytest

from bridge.core.paths import config_dir
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.runtime.instance import InstanceLock, lock_path
from tests.helpers import wait_for

BRIDGE = [sys.executable, "-m", "bridge"]
QUIET = ["--no-oscquery", "--no-openvr"]


def _run(mock: MockVRChat, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([*BRIDGE, "run", "--source", "sim://stand?loop=1", "--vrchat",
                             f"127.0.0.1:{mock.port}", *QUIET, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_second_bridge_on_one_config_is_refused_and_a_killed_one_leaves_no_lock(tmp_path):
    with MockVRChat("127.0.0.1", 0) as mock:
        first = _run(mock)
        try:
            wait_for(lambda: mock.packets > 20 or first.poll() is not None, 30, "the first run")
            assert first.poll() is None, first.communicate()
            for argv in (["run", "--source", "sim://stand?seconds=5", "--vrchat",
                          f"127.0.0.1:{mock.port}", *QUIET],
                         ["record", "--source", "sim://stand?seconds=1&paced=0", "--no-openvr",
                          "take.csv"],
                         ["calibrate", "--source", "sim://stand?paced=0", "--countdown", "0.2",
                          "--out", "cal.json"]):
                r = subprocess.run([*BRIDGE, *argv], capture_output=True, text=True, timeout=60,
                                   cwd=tmp_path)
                assert r.returncode == 2, (argv, r.stderr)
                assert r.stderr.strip() == (
                    "slipper-bridge: error: another slipper-bridge is running with this config "
                    f"(pid {first.pid}: run --source sim://stand?loop=1); stop it first, or give "
                    "this one another --config"), r.stderr
            assert first.poll() is None            # the first one runs on, undisturbed
            assert list(tmp_path.iterdir()) == []  # and the refused ones wrote nothing
        finally:
            first.send_signal(signal.SIGKILL)      # no clean-up at all
            first.wait(30)
        # the OS let go of the lock with the process: the next one starts
        second = _run(mock)
        try:
            n = mock.packets
            wait_for(lambda: mock.packets > n + 20 or second.poll() is not None, 30,
                     "the next run")
            assert second.poll() is None, second.communicate()
        finally:
            second.send_signal(signal.SIGTERM)
            _, err = second.communicate(timeout=30)
        assert second.returncode == 0, err


@pytest.mark.skipif(sys.platform == "win32", reason="a POSIX browser script")
def test_a_second_tray_brings_the_running_ones_dashboard_forward(tmp_path):
    # the running one: this test holds the lock, as a tray with its dashboard would, and the
    # "browser" is a script that writes down what it was asked to open ($BROWSER, which
    # Python's webbrowser honours)
    lock = InstanceLock(lock_path(config_dir() / "config.toml", config_dir()))
    lock.acquire({"command": "tray --source COM3"})
    lock.update(dashboard="http://127.0.0.1:8765/")
    opened = tmp_path / "opened.txt"
    browser = tmp_path / "browser.sh"
    browser.write_text(f"#!/bin/sh\necho \"$1\" >> {opened}\n")
    browser.chmod(browser.stat().st_mode | stat.S_IEXEC)
    try:
        r = subprocess.run([*BRIDGE, "tray"], capture_output=True, text=True, timeout=60,
                           env={**os.environ, "BROWSER": str(browser)})
    finally:
        info = json.loads(lock.path.read_text())
        lock.release()
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == (f"slipper-bridge is running already (pid {os.getpid()}: tray "
                                "--source COM3); its dashboard: http://127.0.0.1:8765/")
    wait_for(lambda: opened.exists(), 10, "the browser")
    assert opened.read_text().strip() == "http://127.0.0.1:8765/"
    assert info["dashboard"] == "http://127.0.0.1:8765/" and info["pid"] == os.getpid()
    assert lock.path.read_text() == ""     # released: nothing left to read as running


def test_what_a_killed_save_left_is_swept_at_the_next_start():
    # issue 32: kill -9 during a calibration or dashboard save left ".NAME.XXXXXXXX.tmp" files
    # (one empty, mode 0600); the next bridge on the config removes them, and only them
    import time

    folder = config_dir()
    folder.mkdir(parents=True, exist_ok=True)
    old = [folder / ".calibration.json.k2j4_x9q.tmp", folder / ".config.toml.abcd1234.tmp"]
    for p in old:
        p.write_text("")
        p.chmod(0o600)
        os.utime(p, (time.time() - 3600, time.time() - 3600))
    fresh = folder / ".config.toml.zzzz9999.tmp"   # a save under way right now: kept
    fresh.write_text("")
    mine = folder / "notes.tmp"                    # not an atomic write's: kept
    mine.write_text("mine")
    os.utime(mine, (time.time() - 3600, time.time() - 3600))
    r = subprocess.run([*BRIDGE, "run", "--source", "sim://stand?seconds=0.5&paced=0",
                        "--no-vrchat", *QUIET], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert not any(p.exists() for p in old)
    assert fresh.exists() and mine.read_text() == "mine"
