"""The dashboard over loopback HTTP (issue 9): the page and its assets, the live event stream,
the settings applied live and saved, the calibration wizard's API, and the guards against other
pages in the browser. A real service runs sim://tour into a real mock VRChat over UDP."""

from __future__ import annotations

import http.client
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bridge.config import defaults, load_config, with_overrides
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.runtime.app import build_session
from bridge.ui.dashboard import Dashboard
from bridge.ui.dashboard.launch import start_dashboard
from tests.helpers import free_tcp_port, vrchat_at
from tests.helpers import wait_for as _wait


class Running:
    """A bridge on sim://tour with its dashboard, the service ticking in a thread."""

    def __init__(self, tmp_path: Path, source: str = "sim://tour?loop=1",
                 discover: bool = False) -> None:
        """``discover``: VRChat is found with OSCQuery on loopback (the mock is not used)."""
        self.mock = MockVRChat("127.0.0.1", 0)
        self.mock.__enter__()
        oscquery = ({"interfaces": "loopback", "discovery_wait_s": 8.0} if discover
                    else {"enabled": False})
        self.cfg = with_overrides(defaults(), source={"url": source}, oscquery=oscquery,
                                  poses={"openvr": "off", "vrchat": False})
        self.session = build_session(
            self.cfg, targets=None if discover else vrchat_at(self.mock.port))
        self.config_path = tmp_path / "config.toml"
        self.dash = Dashboard(self.session.service, self.cfg, self.config_path, None, 0,
                              countdown_s=0.3).start()
        self.port = self.dash.port
        self.thread = threading.Thread(target=self.session.run, name="test service")
        self.thread.start()

    def request(self, method: str, path: str, body: object | None = None,
                headers: dict | None = None) -> tuple[int, dict, bytes]:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=10)
        data = None if body is None else json.dumps(body).encode()
        h = {"Content-Type": "application/json"} if body is not None else {}
        h.update(headers or {})
        conn.request(method, path, body=data, headers=h)
        r = conn.getresponse()
        out = (r.status, dict(r.getheaders()), r.read())
        conn.close()
        return out

    def state(self) -> dict:
        return json.loads(self.request("GET", "/api/state")[2])

    def close(self) -> None:
        self.session.service.stop()
        self.thread.join(10)
        self.dash.close()
        self.mock.__exit__(None, None, None)


@pytest.fixture
def bridge(tmp_path):
    b = Running(tmp_path)
    yield b
    b.close()


def test_the_page_and_its_assets_come_from_the_bridge(bridge):
    status, headers, body = bridge.request("GET", "/")
    assert status == 200 and headers["Content-Type"].startswith("text/html")
    assert b"/static/dashboard.js" in body and b"http" not in body.replace(b"http-equiv", b"")
    assert "default-src 'self'" in headers["Content-Security-Policy"]   # no CDN, no inline
    for asset, ctype in (("/static/dashboard.js", "text/javascript"),
                         ("/static/dashboard.css", "text/css")):
        status, headers, body = bridge.request("GET", asset)
        assert status == 200 and headers["Content-Type"].startswith(ctype) and len(body) > 1000
    status, _, body = bridge.request("GET", "/nothing/here")
    assert status == 404 and json.loads(body)["error"] == "/nothing/here: no such page"


def test_the_state_is_the_running_service(bridge):
    s = _wait(lambda: (st := bridge.state()).get("rig") and st, what="an estimate")
    assert s["state"] == "running" and s["device"]["name"].startswith("sim://tour")
    assert len(s["loads"]) == 8 and 40 < sum(s["loads"]) < 100       # the simulated 70 kg
    assert s["rig"]["phase"] in ("double", "right", "left", "air")
    assert {k: type(v) for k, v in s["rig"]["contact"].items()} == {"r": bool, "l": bool}
    assert s["axes"]["sink"] == "vrchat"
    assert [k["name"] for k in s["sinks"]] == ["vrchat"]


def test_the_stream_carries_live_changing_snapshots(bridge):
    conn = http.client.HTTPConnection("127.0.0.1", bridge.port, timeout=10)
    conn.request("GET", "/api/stream")
    r = conn.getresponse()
    assert r.status == 200 and r.getheader("Content-Type") == "text/event-stream"
    events = []
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        line = r.fp.readline()
        if line.startswith(b"data: "):
            events.append(json.loads(line[6:]))
    conn.close()
    assert len(events) >= 15           # the rate is measured in benchmarks/bench_dashboard.py
    frames = [e["device"]["frames"] for e in events]
    assert frames == sorted(frames) and frames[-1] > frames[0]
    assert len({tuple(e["loads"]) for e in events if e["loads"]}) > 5   # the loads move


def test_a_setting_applies_live_and_is_saved_atomically(bridge):
    _wait(lambda: bridge.session.service.estimator is not None, what="the estimator")
    status, _, body = bridge.request("GET", "/api/settings")
    current = json.loads(body)
    assert current["values"]["estimator"]["theta_max_deg"] == 90.0
    status, _, body = bridge.request("POST", "/api/settings", {
        "estimator": {"theta_max_deg": 45.0, "mode": "improved"},
        "locomotion": {"walk_speed_mps": 2.0}})
    assert status == 200, body
    svc = bridge.session.service
    _wait(lambda: svc.estimator.params.theta_max_deg == 45.0, what="the new gain")
    assert svc.estimator.mode == "improved"
    assert bridge.session.output("vrchat").locomotion.params.walk_speed_mps == 2.0
    assert not bridge.config_path.exists()           # applied, not saved yet
    bridge.config_path.write_text('# mine\nversion = 2\n[estimator]\nheight_m = 1.8  # me\n')
    status, _, body = bridge.request("POST", "/api/settings/save", {})
    saved = json.loads(body)
    assert status == 200 and saved["saved"] == ["estimator.mode", "estimator.theta_max_deg",
                                                "locomotion.walk_speed_mps"]
    cfg = load_config(bridge.config_path)
    assert cfg.estimator.theta_max_deg == 45.0 and cfg.estimator.mode == "improved"
    assert cfg.body.height_m == 1.8                    # the file's own keys are kept ...
    text = bridge.config_path.read_text()
    assert text.startswith("# mine\n") and "height_m = 1.8  # me" in text   # ... and comments
    assert "sim://tour" not in text and "[source]" not in text   # the run's flags are not saved
    assert "height_m = 1.8" in Path(saved["backup"]).read_text()
    assert [p.name for p in bridge.config_path.parent.iterdir()
            if p.name.startswith("config.toml")] == sorted(["config.toml", "config.toml.bak"])


@pytest.mark.parametrize("body, message", [
    ({"estimator": {"theta_max_deg": 500}}, "estimator.theta_max_deg: 500"),
    ({"estimator": {"mode": "magic"}}, "estimator.mode: 'magic'; choose one of paper, improved"),
    ({"sinks": {"vrchat": {"port": 1}}}, "not a setting the dashboard changes"),
    ({"estimator": {"foot_step_gain": [1, 2]}}, "estimator.foot_step_gain"),
    ([1, 2], "expected an object"),
])
def test_a_bad_setting_is_one_line_and_changes_nothing(bridge, body, message):
    before = json.loads(bridge.request("GET", "/api/settings")[2])
    status, _, out = bridge.request("POST", "/api/settings", body)
    err = json.loads(out)["error"]
    assert status == 400 and message in err and "\n" not in err
    assert json.loads(bridge.request("GET", "/api/settings")[2]) == before


def test_two_changes_at_once_both_reach_the_estimator(bridge):
    svc = bridge.session.service
    _wait(lambda: svc.estimator is not None, what="the estimator")
    bodies = [{"estimator": {"theta_max_deg": 45.0}}, {"estimator": {"cog_xz_m_per_cell": 0.07}}]
    threads = [threading.Thread(target=bridge.request, args=("POST", "/api/settings", b))
               for b in bodies]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    cell = sum(svc.calibration.standing_kg) / 8
    _wait(lambda: svc.estimator.params.theta_max_deg == 45.0
          and abs(svc.estimator.params.foot_gain[0] * cell - 0.07) < 1e-9, what="both changes")


def test_bad_bodies_are_one_line_errors(bridge):
    conn = http.client.HTTPConnection("127.0.0.1", bridge.port, timeout=10)
    deep = b"[" * 100000 + b"]" * 100000
    for body, message in ((b"{nope", "not valid JSON"), (b"[" * 40000, "not valid JSON"),
                          (b'{"estimator": {"theta_max_deg": NaN}}', "not a finite number")):
        conn.request("POST", "/api/settings", body=body,
                     headers={"Content-Type": "application/json"})
        r = conn.getresponse()
        err = json.loads(r.read())["error"]
        assert r.status == 400 and message in err and "\n" not in err, err
        conn.close()
    conn.request("POST", "/api/settings", body=deep[:60000],
                 headers={"Content-Type": "application/json"})
    assert conn.getresponse().status == 400
    conn.close()
    assert bridge.state()["state"] == "running"         # and the bridge went on


def test_closing_with_streams_open_does_not_hang(tmp_path):
    b = Running(tmp_path)
    conns, responses = [], []
    closer = threading.Thread(target=b.close)
    try:
        for _ in range(3):
            c = http.client.HTTPConnection("127.0.0.1", b.port, timeout=10)
            c.request("GET", "/api/stream")
            r = c.getresponse()
            assert r.fp.readline() == b"retry: 1000\n"
            conns.append(c)
            responses.append(r)
        idle = http.client.HTTPConnection("127.0.0.1", b.port, timeout=10)
        idle.connect()                               # a browser's idle pre-connection
        conns.append(idle)
        closer.start()
        closer.join(10)
        assert not closer.is_alive()
    finally:
        if not closer.is_alive() and closer.ident is None:
            b.close()
        for c in conns:
            c.close()


def test_too_many_streams_are_refused(bridge):
    from bridge.ui.dashboard.server import MAX_STREAMS

    conns, responses = [], []      # the responses are kept: a dropped one closes its stream
    try:
        for _ in range(MAX_STREAMS + 1):
            c = http.client.HTTPConnection("127.0.0.1", bridge.port, timeout=10)
            c.request("GET", "/api/stream")
            conns.append(c)
            responses.append(c.getresponse())
        assert [r.status for r in responses] == [200] * MAX_STREAMS + [503]
        assert b"live streams are open already" in responses[-1].read()
    finally:
        for c in conns:
            c.close()


def test_other_pages_cannot_drive_the_bridge(bridge):
    status, _, body = bridge.request("GET", "/api/state", headers={"Host": "evil.example:80"})
    assert status == 403 and b"answers only to 127.0.0.1" in body
    status, _, body = bridge.request("GET", "/api/stream",
                                     headers={"Sec-Fetch-Site": "cross-site"})
    assert status == 403 and b"other sites" in body
    status, _, body = bridge.request("POST", "/api/calibration/start", {},
                                     headers={"Origin": "http://evil.example"})
    assert status == 403 and bridge.session.service.calibrating is None
    conn = http.client.HTTPConnection("127.0.0.1", bridge.port, timeout=10)
    conn.request("POST", "/api/settings", body="estimator.mode=improved",
                 headers={"Content-Type": "application/x-www-form-urlencoded"})
    assert conn.getresponse().status == 415                   # a cross-site form
    conn.close()
    status, _, body = bridge.request("POST", "/api/calibration/start", {"walk": "yes"})
    assert status == 400 and json.loads(body)["error"] == "walk: expected true or false"


def test_the_wizards_masses_are_checked_as_calibrates_are(bridge):
    """The page's two mass fields are ``calibrate --mass`` and ``--cell-mass``: a mass no
    calibration can use is refused in one line naming the field, and nothing starts."""
    def start(body):
        status, _, raw = bridge.request("POST", "/api/calibration/start", body)
        return status, json.loads(raw).get("error", "")
    assert start({"mass_kg": "80"}) == (400, "mass_kg: expected a number of kg, or null")
    status, error = start({"mass_kg": 900})
    assert status == 400 and error.startswith("your body mass 900: give your body mass in kg")
    status, error = start({"cell_mass_kg": 5})       # the simulated slippers give kg
    assert status == 400 and error.startswith("the reference mass needs a source of raw HX711")
    assert bridge.session.service.calibrating is None
    assert start({"walk": False, "mass_kg": None, "cell_mass_kg": None}) == (200, "")


def test_the_calibration_wizard_runs_through_the_api(bridge):
    _wait(lambda: bridge.session.service.estimator is not None, what="the estimator")
    status, _, _ = bridge.request("POST", "/api/calibration/start", {"walk": False})
    assert status == 200
    seen = set()

    def done():
        c = bridge.state()["calibration"]
        if c["active"]:
            seen.add(c["step"])
            assert c["steps"] == ["stand", "twist_right", "twist_left"]
        return not c["active"] and c["last"]
    last = _wait(done, timeout_s=30, what="the calibration to end")
    assert last.startswith("calibration complete"), last
    assert seen >= {"stand", "twist_left"}
    assert bridge.state()["state"] == "running"


def test_the_wizard_speaks_each_pages_language(bridge):
    # an English bridge, the wizard under way: a Japanese page reads its step in Japanese
    _wait(lambda: bridge.session.service.estimator is not None, what="the estimator")
    assert bridge.request("POST", "/api/calibration/start", {"walk": False})[0] == 200

    def during(lang: str) -> dict | None:
        c = json.loads(bridge.request("GET", f"/api/state?lang={lang}")[2])["calibration"]
        return c if c["active"] and c["step"] == "stand" else None

    ja = _wait(lambda: during("ja"), timeout_s=20, what="the stand step")
    en = _wait(lambda: during("en"), timeout_s=20, what="the stand step")
    assert ja["instruction"] == ("両方のスリッパに乗り、両足に均等に体重をかけて静かに"
                                 "立ってください。")
    assert en["instruction"] == "Stand still on both slippers, weight even on both feet."
    assert ja["line"].startswith("[1/3] ") and not ja["line"].isascii()
    assert en["line"].startswith("[1/3] stand") and en["line"].isascii()
    bridge.request("POST", "/api/calibration/cancel")


def test_a_taken_port_is_a_warning_not_a_failed_start(bridge):
    cfg = with_overrides(defaults(), dashboard={"port": bridge.port})
    assert start_dashboard(bridge.session, cfg, config_path=bridge.config_path,
                           calibration_path=None) is None
    assert "cannot listen on 127.0.0.1" in bridge.session.notes[-1]


def test_the_dashboard_command_finds_the_running_bridge(bridge):
    r = subprocess.run([sys.executable, "-m", "bridge", "dashboard", "--no-browser", "--port",
                        str(bridge.port)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"http://127.0.0.1:{bridge.port}/ (running")


def test_the_dashboard_command_without_a_bridge_is_one_line(tmp_path):
    port = free_tcp_port()             # nothing listens there
    r = subprocess.run([sys.executable, "-m", "bridge", "dashboard", "--no-browser", "--port",
                        str(port)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "no slipper-bridge dashboard answers" in r.stderr


@pytest.fixture
def fast_bridge(tmp_path):
    """The bridge with the simulated user at four times real time, for the wizard's whole flow
    (its 12 s walk) when the words and the states are what is checked."""
    b = Running(tmp_path, "sim://tour?loop=1&speed=4")
    yield b
    b.close()


def test_a_failed_step_says_why_and_retry_finishes_it(fast_bridge, monkeypatch):
    import bridge.sources.sim as sim

    bridge = fast_bridge
    _wait(lambda: bridge.session.service.estimator is not None, what="the estimator")
    real = sim.calibration_activity
    # the simulated user keeps stepping when asked to stand still
    monkeypatch.setattr(sim, "calibration_activity", lambda step, cell_mass_kg=None: "step"
                        if step == "stand" else real(step, cell_mass_kg))
    assert bridge.request("POST", "/api/calibration/start", {})[0] == 200
    failed = _wait(lambda: (c := bridge.state()["calibration"]).get("failed") and c,
                   timeout_s=20, what="the stand step to fail")
    assert failed["step"] == "stand" and "stand still and retry" in failed["message"]
    assert bridge.state()["state"] == "calibrating"        # the outputs stay paused
    monkeypatch.setattr(sim, "calibration_activity", real)   # now the user stands still
    assert bridge.request("POST", "/api/calibration/retry", {})[0] == 200
    last = _wait(lambda: not (c := bridge.state()["calibration"])["active"] and c["last"],
                 timeout_s=30, what="the calibration to end")
    assert last.startswith("calibration complete")


def test_no_snapshot_is_built_while_no_page_looks(tmp_path):
    b = Running(tmp_path)
    try:
        _wait(lambda: b.session.service.stats.frames > 30, what="frames")
        time.sleep(0.3)                              # checks an absence: more ticks, no build
        assert b.dash.feed.latest()[0] == 0          # nobody asked: nothing built
        conn = http.client.HTTPConnection("127.0.0.1", b.port, timeout=10)
        conn.request("GET", "/api/stream")
        r = conn.getresponse()
        r.fp.readline()
        r.fp.readline()
        first = json.loads(r.fp.readline()[6:])       # the first event is a full snapshot
        assert first["device"]["frames"] > 30
        conn.close()
        assert b.dash.feed.latest()[0] > 0
    finally:
        b.close()


# -- issue 20: the page's language -----------------------------------------------------------
def test_the_page_speaks_the_browsers_language_unless_told_otherwise(tmp_path):
    bridge = Running(tmp_path, "sim://stand")
    try:
        def ask(path, accept=""):
            status, _h, body = bridge.request("GET", path, headers={"Accept-Language": accept})
            assert status == 200
            return json.loads(body)

        ja = ask("/api/i18n", "ja-JP,ja;q=0.9,en;q=0.8")
        assert ja["language"] == "ja" and ja["languages"] == ["en", "ja"]
        assert ja["messages"]["Start calibration"] == "キャリブレーションを始める"
        assert ja["messages"]["running"] == "動作中"
        assert ask("/api/i18n", "fr-FR,de;q=0.5")["language"] == "en"        # neither: English
        assert ask("/api/i18n", "en;q=0.3,ja;q=0.7")["language"] == "ja"     # by q
        en = ask("/api/i18n?lang=en", "ja-JP")                                 # the switch
        assert en["language"] == "en" and en["messages"]["Start calibration"] == "Start calibration"
        assert ask("/api/i18n?lang=xx", "ja")["language"] == "ja"              # unknown: ignored
    finally:
        bridge.close()
    # the config's [ui] language is the user's choice too, over the browser's
    from bridge.config import with_overrides as over

    b2 = Running(tmp_path, "sim://stand")
    dash = Dashboard(b2.session.service, over(b2.cfg, ui={"language": "en"}),
                     tmp_path / "other.toml", None, 0).start()
    try:
        conn = http.client.HTTPConnection("127.0.0.1", dash.port, timeout=10)
        conn.request("GET", "/api/i18n", headers={"Accept-Language": "ja"})
        assert json.loads(conn.getresponse().read())["language"] == "en"
        conn.close()
    finally:
        dash.close()
        b2.close()


def _first_event(port: int, path: str, headers: dict | None = None) -> dict:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", path, headers=headers or {})
    r = conn.getresponse()
    try:
        while True:
            line = r.fp.readline()
            if line.startswith(b"data: "):
                event = json.loads(line[6:])
                if event.get("rig"):
                    return event
    finally:
        conn.close()


def test_each_page_gets_the_bridges_words_in_its_own_language(tmp_path):
    # An English bridge; one page in a Japanese browser, one switched to English: each one's
    # live state and health come in its own language, at the same time.
    from bridge.core import i18n

    assert i18n.language() == "en"
    bridge = Running(tmp_path, "sim://stand")
    try:
        got: dict[str, dict] = {}
        pages = [threading.Thread(target=lambda k=k, p=p, h=h: got.__setitem__(
            k, _first_event(bridge.port, p, h))) for k, p, h in (
                ("ja", "/api/stream", {"Accept-Language": "ja-JP,ja;q=0.9"}),
                ("en", "/api/stream?lang=en", {"Accept-Language": "ja-JP"}))]
        for t in pages:
            t.start()
        for t in pages:
            t.join(10)
        ja, en = got["ja"], got["en"]
        assert en["summary"].isascii() and not ja["summary"].isascii(), (en, ja)
        # the one that asked by its browser alone gets the same from /api/state
        status, _h, body = bridge.request("GET", "/api/state", headers={"Accept-Language": "ja"})
        assert status == 200 and not json.loads(body)["summary"].isascii()
        assert i18n.language() == "en"      # the bridge itself still speaks English
    finally:
        bridge.close()


def test_every_word_the_page_shows_is_in_the_catalogue():
    # the page marks its words with data-i18n="..." and t("..."); each must be listed for the
    # catalogue (bridge/dashboard/page_text.py), or it would stay English
    import re

    from bridge.ui.dashboard.page_text import PAGE_MESSAGES

    static = Path(__file__).resolve().parents[1] / "bridge" / "ui" / "dashboard" / "static"
    html = (static / "index.html").read_text(encoding="utf-8")
    js = (static / "dashboard.js").read_text(encoding="utf-8")
    used = set(re.findall(r'data-i18n="([^"]+)"', html)) | set(re.findall(r'\bt\("([^"]+)"', js))
    labels = set(re.findall(r'^\s*"[a-z]+\.[a-z_]+": "([^"]+)",$', js, re.M))
    assert len(used) > 30 and len(labels) == 12
    missing = sorted((used | labels) - set(PAGE_MESSAGES))
    assert not missing, f"not in PAGE_MESSAGES: {missing}"


def test_a_chunked_post_and_a_crowd_of_connections_are_each_bounded(bridge):
    """Issue 32: a chunked POST was answered 200 as {}; nothing capped how many connections
    were held (each a thread)."""
    import socket

    from bridge.net import http_limits

    with socket.create_connection(("127.0.0.1", bridge.port), timeout=10) as s:
        s.sendall(f"POST /api/settings HTTP/1.1\r\nHost: 127.0.0.1:{bridge.port}\r\n"
                  "Content-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"
                  '11\r\n{"estimator": {}}\r\n0\r\n\r\n'.encode())
        head = s.recv(4096).decode()
    assert head.startswith("HTTP/1.0 411") and "Content-Length" in head, head
    # a crowd: MAX_CONNECTIONS held open, the next ones closed at once, the bridge unharmed
    httpd = bridge.dash.httpd
    held = [socket.create_connection(("127.0.0.1", bridge.port), timeout=10)
            for _ in range(http_limits.MAX_CONNECTIONS)]
    try:
        _wait(lambda: httpd._active >= http_limits.MAX_CONNECTIONS, 10, "every slot taken")
        refused = httpd.refused_busy
        extra = socket.create_connection(("127.0.0.1", bridge.port), timeout=10)
        with extra:
            # closed at once, without a thread of its own (not after the 3 s request timeout):
            # counted as refused, not served
            assert extra.recv(1024) == b""
        assert httpd.refused_busy == refused + 1
    finally:
        for c in held:
            c.close()
    _wait(lambda: bridge.state().get("state") == "running", 10, "the dashboard again")


def test_a_client_that_trickles_its_headers_is_cut_off(bridge):
    """Issue 32: the timeout is per read, so a byte every second held a thread for ever; the
    watchdog shuts such a connection down once its request line and headers are not in by
    the deadline (2 s here, 10 s by default), and the dashboard goes on serving."""
    import socket

    httpd = bridge.dash.httpd
    httpd.request_deadline_s = 2.0
    with socket.create_connection(("127.0.0.1", bridge.port), timeout=10) as s:
        s.sendall(b"GET /api/state HTTP/1.1\r\n")
        start = time.monotonic()
        cut = False
        while time.monotonic() - start < 30.0:        # it would trickle for 30 s
            try:
                s.sendall(b"X-Slow: a\r\n")
            except OSError:
                cut = True
                break
            s.settimeout(1.0)
            try:
                if s.recv(1024) == b"":
                    cut = True
                    break
            except TimeoutError:
                pass
    assert cut and httpd.cut_slow >= 1
    assert bridge.state().get("state")                 # still serving
