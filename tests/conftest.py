"""Shared fixtures: the real-data folder, leak checks, an isolated config directory."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GAITPDB = Path(os.environ.get("SLIPPER_BRIDGE_GAITPDB",
                             REPO.parent / "shared" / "data" / "gaitpdb"))
GAITPDB_RECORDS = ("GaCo01_01", "GaPt03_01", "JuCo01_01", "SiCo01_01")


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


@pytest.fixture(scope="session")
def gaitpdb_dir() -> Path:
    """The PhysioNet records in ../shared. Skipped when absent, except in CI where it must exist."""
    if not (GAITPDB / "format.txt").exists():
        if in_ci():
            pytest.fail(f"CI needs the gaitpdb records at {GAITPDB}")
        pytest.skip(f"gaitpdb records not found at {GAITPDB}")
    return GAITPDB


@pytest.fixture(autouse=True)
def isolated_config(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    """Never touch the real user's config folder."""
    d = tmp_path_factory.mktemp("config")
    monkeypatch.setenv("SLIPPER_BRIDGE_CONFIG_DIR", str(d))
    monkeypatch.setenv("SLIPPER_BRIDGE_LOG_DIR", str(d / "logs"))
    # every command a test starts would serve a dashboard on the same port; the dashboard's
    # own tests turn it on with a port of their own
    monkeypatch.setenv("SLIPPER_BRIDGE_DASHBOARD_ENABLED", "false")
    return d


# The end-to-end modules: real browsers, X servers, network namespaces, the firmware in its
# simulator, whole commands as processes. ``python3 -m pytest -m "not slow"`` leaves them out
# for a quick local run (README); CI runs everything.
SLOW_MODULES = frozenset({
    "test_dashboard_browser", "test_tray_xvfb", "test_oscquery_lan", "test_liveview_tmux",
    "test_firmware_sim", "test_firmware_host", "test_first_run", "test_faults_process",
    "test_vrchat_for_real", "test_one_instance", "test_fuzz_atheris", "test_heldout",
    "test_realdata", "test_benchmarks_run",
})


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.module is not None and item.module.__name__.rsplit(".", 1)[-1] in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def no_thread_leaks():
    """Fail a test that leaves a thread running (python-zeroconf's verify_threads_ended)."""
    before = set(threading.enumerate())
    yield
    leaked = [t for t in threading.enumerate() if t not in before and t.is_alive()]
    for t in leaked:
        t.join(timeout=2.0)
    leaked = [t for t in leaked if t.is_alive()]
    assert not leaked, f"threads left running: {leaked}"


# --- native tools: the firmware, its simulator harness, the protocol's C tests -------------------

import shutil  # noqa: E402
import subprocess  # noqa: E402

FIRMWARE_DIR = REPO / "firmware"
HARNESS_SRC = REPO / "tests" / "firmware" / "hx711_harness.c"
PROTOCOL_TEST_SRC = REPO / "tests" / "firmware" / "test_protocol.c"


def _need(tools: list[str], packages: str) -> None:
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        msg = f"missing {', '.join(missing)} (apt-get install {packages})"
        if in_ci():
            pytest.fail("CI needs " + msg)
        pytest.skip(msg)


def _build(cmd: list[str], what: str) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        pytest.fail(f"building {what} failed:\n{r.stdout}\n{r.stderr}")


@pytest.fixture(scope="session")
def native_build_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("native")


@pytest.fixture(scope="session")
def protocol_test_binary(native_build_dir: Path) -> Path:
    """The C header's unit tests, built with g++ and address/undefined-behaviour sanitizers."""
    _need(["g++"], "g++")
    out = native_build_dir / "test_protocol"
    _build(["g++", "-x", "c++", "-std=c++17", "-Wall", "-Wextra", "-Werror",
            "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            f"-I{FIRMWARE_DIR / 'slipper'}", str(PROTOCOL_TEST_SRC), "-o", str(out)],
           "the protocol tests")
    return out


@pytest.fixture(scope="session")
def firmware_elf(native_build_dir: Path) -> Path:
    """The real firmware, built with Debian's Arduino toolchain (firmware/build.sh)."""
    _need(["arduino-builder", "avr-gcc", "avr-size"],
          "gcc-avr avr-libc arduino-core-avr arduino-builder")
    out = native_build_dir / "firmware"
    _build(["bash", str(FIRMWARE_DIR / "build.sh"), str(out)], "the firmware")
    return out / "slipper.ino.elf"


@pytest.fixture(scope="session")
def harness_binary(native_build_dir: Path) -> Path:
    """The simavr harness that emulates the 8 HX711 chips (tests/firmware/hx711_harness.c)."""
    _need(["gcc"], "gcc")
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        msg = "missing simavr headers (apt-get install simavr libsimavr2 libsimavr-dev)"
        if in_ci():
            pytest.fail("CI needs " + msg)
        pytest.skip(msg)
    out = native_build_dir / "hx711_harness"
    _build(["gcc", "-O2", "-Wall", "-Wextra", "-Werror", "-I/usr/include/simavr",
            str(HARNESS_SRC), "-o", str(out), "-lsimavr", "-lpthread"], "the simavr harness")
    return out


# --- a desktop for the tray: Xvfb with a real XEmbed system tray (trayer) ------------------------

@pytest.fixture(scope="session")
def x_display():
    """An Xvfb display for the session; yields its DISPLAY."""
    _need(["Xvfb", "trayer", "xdotool", "xwininfo"], "xvfb trayer xdotool x11-utils")
    pytest.importorskip("Xlib", reason="python-xlib comes with the tray extra")
    r, w = os.pipe()
    xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "640x480x24",
                             "-nolisten", "tcp"], pass_fds=(w,), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    try:
        if not number:
            pytest.fail("Xvfb did not start")
        yield f":{number}"
    finally:
        _end(xvfb)


@pytest.fixture
def x_tray_display(x_display: str):
    """``x_display`` with a fresh trayer owning the system tray selection (a new one per test:
    trayer squeezes an icon that docks after another one left to 1 pixel wide)."""
    import time

    import Xlib.display

    tray = subprocess.Popen(["trayer", "--edge", "top", "--align", "right", "--widthtype",
                             "request", "--height", "32"], env={**os.environ, "DISPLAY": x_display},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    d = Xlib.display.Display(x_display)
    atom = d.intern_atom(f"_NET_SYSTEM_TRAY_S{d.get_default_screen()}")
    try:
        end = time.monotonic() + 15
        while d.get_selection_owner(atom) == 0:
            if time.monotonic() > end or tray.poll() is not None:
                pytest.fail("trayer did not take the system tray selection")
            time.sleep(0.05)
        time.sleep(0.5)      # trayer takes the selection before it is ready to embed
        yield x_display
    finally:
        _end(tray)
        end = time.monotonic() + 5
        while d.get_selection_owner(atom) != 0 and time.monotonic() < end:
            time.sleep(0.05)
        d.close()


def _end(p: subprocess.Popen) -> None:
    p.terminate()
    try:
        p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
