"""The tray's logic without a desktop: its icons, its health states and its menu's actions,
driving the real service (simulated slippers, real UDP on loopback into the mock VRChat).
The pystray icon itself, under Xvfb, is tests/test_tray_xvfb.py."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import pytest

from bridge.config import defaults, load_config, with_overrides
from bridge.core.calibration import load_calibration
from bridge.core.errors import BridgeError
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.runtime.app import build_session
from bridge.runtime.health import (
    STATE_CALIBRATING,
    STATE_ERROR,
    STATE_NO_DEVICE,
    STATE_NO_RECEIVER,
    STATE_PAUSED,
    STATE_RUNNING,
    STATES,
)
from bridge.ui.tray import TrayApp
from bridge.ui.tray_icons import COLOURS, dominant_colour, draw_icon
from tests.helpers import closed_udp_port, vrchat_at

VERTICAL = "/input/Vertical"


def _session(source: str, vrchat_port: int, **sections: dict):
    cfg = with_overrides(defaults(), source={"url": source}, oscquery={"enabled": False},
                         poses={"openvr": "off", "vrchat": False}, **sections)
    return build_session(cfg, targets=vrchat_at(vrchat_port), allow_uncalibrated=True)


def _app(tmp_path: Path, session, **kw) -> TrayApp:
    opened: list[Path] = []
    app = TrayApp(session, config_path=tmp_path / "cfg" / "config.toml",
                  log_folder=tmp_path / "logs", calibration_path=kw.pop("calibration_path", None),
                  opener=kw.pop("opener", opened.append), recenter_countdown_s=0.0, **kw)
    app.opened = opened  # type: ignore[attr-defined]
    return app


def _wait(pred, timeout_s: float = 10.0, what: str = "condition") -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def _entry(app: TrayApp, text: str):
    for e in app.entries():
        if e.text.startswith(text) and e.action is not None:
            return e
    raise AssertionError(f"no menu entry {text!r} in {[e.text for e in app.entries()]}")


# -- icons ----------------------------------------------------------------------------------

def test_every_state_has_its_own_colour_and_shape() -> None:
    images = {s: draw_icon(s) for s in STATES}
    for state, img in images.items():
        assert img.size == (64, 64) and img.mode == "RGBA"
        assert dominant_colour(img) == COLOURS[state], state
    # the shapes differ too (where the colour is), so the state reads without colour vision
    masks = {s: bytes(tuple(img.getpixel((x, y)))[:3] == COLOURS[s] for y in range(64)
                      for x in range(64)) for s, img in images.items()}
    assert len(set(masks.values())) == len(STATES)
    assert len(set(COLOURS.values())) == len(STATES)
    with pytest.raises(ValueError, match="no icon"):
        draw_icon("sleeping")


# -- health and actions against the real service ---------------------------------------------

def test_menu_actions_drive_the_service(tmp_path: Path) -> None:
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        app = _app(tmp_path, _session("sim://walk_forward", mock.port))
        app.start_service()
        try:
            # the simulated user calibrated first: the estimate is ready before the first
            # health, so wait for one (the menu says "Starting..." until then)
            _wait(lambda: app.current_health().state == STATE_RUNNING
                  and app.service.ready and app.current_health().lines[0] != "Starting...",
                  what="running with an estimate")
            h = app.current_health()
            assert h.lines[0].startswith("Device: sim://walk_forward")
            assert any(line.startswith("Rate: ") and "dropped" in line for line in h.lines)
            assert any(line.startswith("vrchat: -> 127.0.0.1:") for line in h.lines)
            # with a menu (Windows, macOS, appindicator) a click on the icon does nothing, so
            # looking at it cannot stop the avatar; without one (xorg) the click pauses
            assert not any(e.default for e in app.entries())
            app.has_menu = False
            assert [e.text for e in app.entries() if e.default] == ["Pause"]
            _wait(lambda: any(abs(v[0]) > 0.05 for v in mock.values(VERTICAL)),
                  what="walking input")

            _entry(app, "Pause").action()
            _wait(lambda: app.current_health().state == STATE_PAUSED, what="paused")
            # pause zeroes the locomotion axes
            _wait(lambda: mock.last(VERTICAL) == (0.0,), 2, "zeroed axes")
            # and then sends nothing: the sink writes nothing over the next 20 ticks (counted
            # at the sink, not by a receiver that might just be slow)
            vrchat = next(s for s in app.service.sinks if s.name == "vrchat")
            written, ticks = vrchat.written, app.service.stats.ticks
            _wait(lambda: app.service.stats.ticks >= ticks + 20, what="20 more ticks")
            assert vrchat.written == written
            n = len(mock.values(VERTICAL))
            assert [e.text for e in app.entries() if e.default] == ["Resume"]
            assert any("vrchat: paused" in line for line in app.current_health().lines)

            _entry(app, "Resume").action()
            _wait(lambda: app.current_health().state == STATE_RUNNING, what="resumed")
            _wait(lambda: len(mock.values(VERTICAL)) > n, what="input again")

            _entry(app, "Recentre").action()
            _wait(lambda: app.service.room.last_recenter != "", what="a recentre")
            assert "no headset pose" in app.service.room.last_recenter

            _entry(app, "Quit").action()
            assert app.join(10)
        finally:
            app.quit()
            app.join()
            # closing left the avatar standing
            _wait(lambda: mock.last(VERTICAL) == (0.0,), 2, "zeroed axes on close")


def test_open_config_writes_defaults_and_opens_them(tmp_path: Path) -> None:
    opened: list[Path] = []
    opener = [opened.append]             # what opening a file does: swapped below for a failure
    with MockVRChat("127.0.0.1", 0) as mock:
        app = _app(tmp_path, _session("sim://stand", mock.port),
                   opener=lambda path: opener[0](path))
        app.opened = opened  # type: ignore[attr-defined]
        try:
            assert not app.config_path.exists()
            _entry(app, "Open config file").action()
            assert app.opened == [app.config_path]            # type: ignore[attr-defined]
            written = load_config(app.config_path)        # the defaults, as a valid file
            assert replace(written, path="") == replace(defaults(), path="")
            app.config_path.write_text('version = 2\n[sinks.vrchat]\nport = 9123\n')
            _entry(app, "Open config file").action()      # an existing file is not replaced
            assert load_config(app.config_path).vrchat.port == 9123
            _entry(app, "Open log folder").action()
            assert app.opened[-1] == tmp_path / "logs"         # type: ignore[attr-defined]
            assert (tmp_path / "logs").is_dir()

            def broken(path: Path) -> None:
                raise BridgeError(f"cannot open {path}: 'xdg-open' is not installed")
            opener[0] = broken
            _entry(app, "Open log folder").action()
            assert any("'xdg-open' is not installed" in e.text and e.action is None
                       for e in app.entries())                # said in the menu, not lost
        finally:
            app.session.close()


def test_a_receiver_that_is_not_there_shows(tmp_path: Path) -> None:
    app = _app(tmp_path, _session("sim://stand", closed_udp_port()))
    app.start_service()
    try:
        _wait(lambda: app.current_health().state == STATE_NO_RECEIVER, what="no receiver")
        assert "nobody receives vrchat" in app.current_health().summary
    finally:
        app.quit()
        app.join()


def test_a_source_that_ends_shows_no_device(tmp_path: Path) -> None:
    rec = tmp_path / "short.csv"
    rows = [",".join([f"{i / 100:.2f}"] + ["8.75"] * 8) for i in range(30)]
    rec.write_text("t,L0,L1,L2,L3,L4,L5,L6,L7\n" + "\n".join(rows) + "\n")
    with MockVRChat("127.0.0.1", 0) as mock:
        app = _app(tmp_path, _session(f"replay://{rec}", mock.port))
        app.start_service()
        try:
            assert app.join(10)            # the service ends with its source...
            h = app.current_health()       # ...and the tray stays, saying so
            assert h.state == STATE_NO_DEVICE and "ended" in h.summary
            assert _entry(app, "Quit")
        finally:
            app.quit()


def test_calibrate_from_the_menu_without_a_calibration(tmp_path: Path) -> None:
    """Raw HX711 codes and no calibration file: the tray starts anyway, says so, and its
    Calibrate entry captures one from the live frames, saves it and starts estimating."""
    out = tmp_path / "calibration.json"
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        session = _session("sim://stand?units=counts&speed=4&first_run=0", mock.port)
        app = _app(tmp_path, session, calibration_path=out, countdown_s=0.3)
        app.start_service()
        try:
            _wait(lambda: app.current_health().state == STATE_ERROR, what="needs calibration")
            assert app.current_health().lines[0] == "No calibration: choose Calibrate"
            assert "choose Calibrate in this menu" in app.current_health().summary
            # a backend without a menu (xorg) is not told to choose from one (issue 32)
            app.has_menu = False
            _wait(lambda: "slipper-bridge calibrate" in app.current_health().summary,
                  what="the tooltip for a backend without a menu")
            app.has_menu = True
            assert not app.service.ready and mock.last(VERTICAL) in (None, (0.0,))

            _entry(app, "Calibrate").action()
            _wait(lambda: app.current_health().state == STATE_CALIBRATING, what="calibrating")
            assert any(e.text == "Cancel calibration" for e in app.entries())
            _wait(lambda: app.service.calibrating is None, 30, "the capture to end")
            assert app.service.last_calibration.startswith("calibration complete"), \
                app.service.last_calibration
            assert str(out) in app.service.last_calibration
            cal = load_calibration(out)
            assert cal.offset_counts is not None and 60 < sum(cal.standing_kg) < 80
            _wait(lambda: app.current_health().state == STATE_RUNNING and app.service.ready,
                  what="estimating with the new calibration")
            assert any(line.startswith("calibration complete") for line in
                       app.current_health().lines)
        finally:
            app.quit()
            app.join()


def test_the_menus_calibrate_gives_each_cell_its_own_scale(tmp_path: Path) -> None:
    """``tray --cell-mass KG``: the menu's Calibrate runs the same capture as ``calibrate
    --cell-mass`` (runtime/live_calibration.py): the reference mass over each of the 8 cells in
    turn, then each cell has its own scale, as the simulated cells (up to 7 % apart) have."""
    out = tmp_path / "calibration.json"
    with MockVRChat("127.0.0.1", 0) as mock:
        session = _session("sim://stand?units=counts&speed=8&first_run=0", mock.port)
        app = _app(tmp_path, session, calibration_path=out, countdown_s=0.3,
                   cell_mass_kg=5.0, user_mass_kg=80.0)
        app.start_service()
        try:
            _entry(app, "Calibrate").action()
            _wait(lambda: app.service.calibrating is not None, what="calibrating")
            steps = list(app.service.calibrating.capture.steps)
            assert steps[1:9] == [f"scale_{k}" for k in range(8)], steps
            _wait(lambda: app.service.calibrating is None, 60, "the capture to end")
            assert app.service.last_calibration.startswith("calibration complete"), \
                app.service.last_calibration
            true = session.service.source.device.true_scale_kg_per_count()
            got = load_calibration(out).scale_kg_per_count
            assert max(true) / min(true) > 1.05
            for g, w in zip(got, true, strict=True):
                assert g == pytest.approx(w, rel=0.01)
        finally:
            app.quit()
            app.join()


def test_a_reference_mass_for_kg_slippers_is_refused_in_one_line(tmp_path: Path) -> None:
    from bridge.core.errors import ConfigError

    with MockVRChat("127.0.0.1", 0) as mock:
        session = _session("sim://stand?first_run=0", mock.port)
        try:
            with pytest.raises(ConfigError, match=r"^--cell-mass needs a source of raw HX711 "
                                                  r"codes; .* gives kg already$"):
                session.service.check_calibration(80.0, 5.0)
            with pytest.raises(ConfigError, match=r"^--mass 900: give your body mass in kg"):
                session.service.calibrate(None, user_mass_kg=900.0)
            assert session.service.calibrating is None
        finally:
            session.close()


def test_cancel_calibration_keeps_the_old_state(tmp_path: Path) -> None:
    with MockVRChat("127.0.0.1", 0) as mock:
        app = _app(tmp_path, _session("sim://stand", mock.port), countdown_s=30.0)
        app.start_service()
        try:
            _wait(lambda: app.service.ready, what="the baseline")
            _entry(app, "Calibrate").action()
            _wait(lambda: app.current_health().state == STATE_CALIBRATING, what="calibrating")
            assert all(s.paused for s in app.service.sinks if s.name == "vrchat")
            _entry(app, "Cancel calibration").action()
            _wait(lambda: app.current_health().state == STATE_RUNNING, what="running again")
            assert "cancelled" in app.service.last_calibration
            assert not any(s.paused for s in app.service.sinks)
        finally:
            app.quit()
            app.join()


def test_pause_waits_for_a_calibration_to_end(tmp_path: Path) -> None:
    """During a capture the outputs stay paused, and the menu offers no Pause/Resume: a resume
    then would send the user's stepping off and twisting to VRChat."""
    with MockVRChat("127.0.0.1", 0) as mock:
        app = _app(tmp_path, _session("sim://stand", mock.port), countdown_s=30.0)
        app.start_service()
        try:
            _wait(lambda: app.service.ready, what="the baseline")
            _entry(app, "Pause").action()
            _wait(lambda: app.service.paused, what="paused")
            _entry(app, "Calibrate").action()
            _wait(lambda: app.current_health().state == STATE_CALIBRATING, what="calibrating")
            assert not any(e.text in ("Pause", "Resume") for e in app.entries())
            from bridge.runtime.service import CMD_RESUME

            ticks = app.service.stats.ticks
            app.service.commands.put(CMD_RESUME)       # e.g. a command from elsewhere
            # the tick after the command was taken (the queue is drained at each tick's start)
            _wait(lambda: app.service.commands.empty()
                  and app.service.stats.ticks >= ticks + 2, what="the command taken")
            vrchat = next(s for s in app.service.sinks if s.name == "vrchat")
            assert vrchat.paused                       # still paused: the capture runs
            _entry(app, "Cancel calibration").action()
            _wait(lambda: not vrchat.paused, what="outputs back after the capture")
        finally:
            app.quit()
            app.join()


class FailingIcon:
    """Stands in for a pystray icon whose backend fails (pystray's own icons are exercised
    under Xvfb in test_tray_xvfb.py)."""

    def __init__(self) -> None:
        self.visible = False
        self.stopped = False
        self.icon = None
        self.title = ""

    def update_menu(self) -> None:
        raise ValueError("the backend broke")

    def stop(self) -> None:
        self.stopped = True


def test_a_failing_icon_stops_the_service_and_says_why(tmp_path: Path, caplog) -> None:
    from bridge.ui.tray import drive_icon

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        app = _app(tmp_path, _session("sim://walk_forward", mock.port))
        icon = FailingIcon()
        drive_icon(app, icon)              # returns: it must not leave a tray nobody can quit
        assert icon.stopped and app.join(1)
        assert "the tray icon failed" in (app.service_error or "")
        assert "the backend broke" in caplog.text


def test_a_failing_sink_shows_as_error(tmp_path: Path) -> None:
    from bridge.runtime.health import assess
    from bridge.sinks.base import Sink

    class Broken(Sink):
        name = "broken"

        def _write(self, tick) -> None:
            raise RuntimeError("disk full")

    with MockVRChat("127.0.0.1", 0) as mock:
        session = _session("sim://stand", mock.port)
        session.service.add_sink(Broken())
        app = _app(tmp_path, session)
        app.start_service()
        try:
            _wait(lambda: app.current_health().state == STATE_ERROR, what="the error state")
            h = app.current_health()
            assert "broken failing" in h.summary
            assert any(line.startswith("broken: ") and "errors" in line for line in h.lines)
            # the tray's own snapshot of a tick (taken in the tick thread) says so too
            assert app.status is not None
            assert assess(app.status, time.monotonic()).state == STATE_ERROR
        finally:
            app.quit()
            app.join()


def test_open_dashboard_is_in_the_menu_when_the_dashboard_runs(tmp_path: Path) -> None:
    from bridge.ui.dashboard.launch import start_dashboard

    with MockVRChat("127.0.0.1", 0) as mock:
        session = _session("sim://stand", mock.port)
        assert not any(e.text == "Open dashboard" for e in _app(tmp_path, session).entries())
        from tests.helpers import free_tcp_port

        cfg = with_overrides(defaults(), dashboard={"port": free_tcp_port()})
        url = start_dashboard(session, cfg, config_path=tmp_path / "config.toml",
                              calibration_path=None)
        assert url is not None
        urls: list[str] = []
        app = _app(tmp_path, session, browser=urls.append)
        try:
            _entry(app, "Open dashboard").action()
            assert urls == [url] and app.notice == ""
            app2 = _app(tmp_path, session, browser=lambda u: False)   # no browser to start
            _entry(app2, "Open dashboard").action()
            assert app2.notice == f"no browser could be started; open {url}"
        finally:
            session.close()


def test_the_menu_and_the_status_speak_japanese(tmp_path: Path) -> None:
    # issue 20: the language set (as the config's [ui] language or the system's would), the
    # menu, the tooltip and the status lines are Japanese, and English again after
    from bridge.core import i18n

    with MockVRChat("127.0.0.1", 0) as mock:
        i18n.set_language("ja")
        try:
            app = _app(tmp_path, _session("sim://walk_forward", mock.port))
            app.start_service()
            try:
                _wait(lambda: app.current_health().state == STATE_RUNNING
                      and app.service.ready, what="running with an estimate")
                texts = [e.text for e in app.entries()]
                for want in ("一時停止", "正面を合わせる（まっすぐ前を見てください）",
                             "キャリブレーション…", "設定ファイルを開く", "ログフォルダを開く",
                             "終了"):
                    assert want in texts, texts
                _wait(lambda: app.current_health().title()
                      == "slipper-bridge: 動作中 - トラッキングと歩行中", what="the tooltip")
                h = app.current_health()
                assert h.lines[0].startswith("デバイス: sim://walk_forward")
                assert any(line.startswith("受信 ") and "欠落" in line for line in h.lines)
                assert any("、向き " in line for line in h.lines)
                _entry(app, "一時停止").action()
                _wait(lambda: app.current_health().state == STATE_PAUSED, what="paused")
                assert app.current_health().summary == "アバターは静止しています"
                assert "再開" in [e.text for e in app.entries()]
            finally:
                app.quit()
                app.join()
        finally:
            i18n.set_language("en")
    assert [e.text for e in app.entries()][-1] == "Quit"


def test_the_menu_lists_the_vrchats_found_and_sends_to_the_one_chosen(tmp_path: Path) -> None:
    # issue 31: two VRChats advertise (python-zeroconf records on loopback, as VRChat's mDNS
    # would); the menu lists both, marks the one the output goes to, and a click moves it,
    # zeroing the axes of the one it leaves
    from bridge.net.mdns import VRCHAT_PREFIX, Mdns
    from tests.helpers import vrchat_record

    with MockVRChat("127.0.0.1", 0, keep_history=True) as first, \
            MockVRChat("127.0.0.1", 0, keep_history=True) as second:
        fake = Mdns("loopback")
        try:
            fake.zc.register_service(vrchat_record("FIRST1", "127.0.0.1", first.port))
            cfg = with_overrides(defaults(), source={"url": "sim://walk_forward?loop=1"},
                                 oscquery={"interfaces": "loopback", "discovery_wait_s": 8.0},
                                 poses={"openvr": "off", "vrchat": False})
            app = _app(tmp_path, build_session(cfg, allow_uncalibrated=True))
            app.start_service()
            try:
                _wait(lambda: any(abs(v[0]) > 0.05 for v in first.values(VERTICAL)),
                      what="walking input to the first VRChat")
                assert any(e.text == f"VRChat: {VRCHAT_PREFIX}FIRST1 (this PC)"
                           for e in app.entries())      # one found: a line, no choice
                fake.zc.register_service(vrchat_record("SECOND", "127.0.0.1", second.port))
                # both on this PC: the newest is the automatic choice
                _wait(lambda: any(abs(v[0]) > 0.05 for v in second.values(VERTICAL)),
                      what="the second VRChat taking the output")
                _wait(lambda: len(app.status.vrchats) == 2, what="both in the menu")
                listed = {e.text: e for e in app.entries() if e.checked is not None}
                assert [e.checked for e in listed.values()] == [True, False, False]
                assert list(listed)[1:] == [f"{VRCHAT_PREFIX}FIRST1 (this PC)",
                                            f"{VRCHAT_PREFIX}SECOND (this PC)"]
                # the user picks the first: it walks again, the second is left standing
                listed[f"{VRCHAT_PREFIX}FIRST1 (this PC)"].action()
                n = len(first.values(VERTICAL))
                _wait(lambda: any(abs(v[0]) > 0.05 for v in first.values(VERTICAL)[n:]),
                      what="walking input to the chosen VRChat")
                _wait(lambda: second.last(VERTICAL) == (0.0,), 2, "the left one zeroed")
                _wait(lambda: [e.checked for e in app.entries() if e.checked is not None]
                      == [False, True, False], what="the check mark on the choice")
            finally:
                app.quit()
                app.join()
        finally:
            fake.close()
