"""The dashboard end to end in a real headless browser: Debian's Chromium driven by Playwright
(installed by .ci/run; skipped elsewhere when absent, a failure in CI). The page loads, its live
values change while sim://tour runs, the calibration wizard completes against sim://, and a gain
typed into the page reaches the estimator."""

from __future__ import annotations

import re
import shutil
import threading
import time

import pytest

from tests.conftest import in_ci
from tests.helpers import wait_for as _wait
from tests.test_dashboard import Running

expect = None      # playwright's, imported with it by the browser fixture

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


@pytest.fixture(scope="module")
def browser():
    global expect
    try:
        from playwright.sync_api import expect as pw_expect
        from playwright.sync_api import sync_playwright
    except ImportError:
        if in_ci():
            pytest.fail("CI needs playwright (the test extra)")
        pytest.skip("playwright is not installed")
    if not shutil.which(CHROMIUM):
        if in_ci():
            pytest.fail("CI needs Debian's chromium (.ci/run installs it)")
        pytest.skip("chromium is not installed")
    expect = pw_expect
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser, tmp_path, request):
    # a test may ask for its own source (indirect parametrisation): the wizard's whole flow
    # runs the simulated user at four times real time
    bridge = Running(tmp_path, getattr(request, "param", "sim://tour?loop=1"))
    pg = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.goto(f"http://127.0.0.1:{bridge.port}/")
    yield pg, bridge, errors
    pg.close()
    bridge.close()


def _text(pg, selector: str) -> str:
    return pg.locator(selector).inner_text()


def test_the_page_shows_the_live_bridge(page):
    pg, _, errors = page
    expect(pg.locator("#state")).to_have_text("running", timeout=15000)
    first = int(_text(pg, "#frames"))
    time.sleep(1.0)
    assert int(_text(pg, "#frames")) > first   # live: the count moves on
    assert 40 < float(_text(pg, "#loads-sum")) < 100
    assert _text(pg, "#link") == "live"
    assert _text(pg, "#sinks").startswith("vrchat")
    # the slippers' canvas is drawn (not blank)
    drawn = pg.evaluate("""() => {
        const c = document.getElementById('slippers');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let lit = 0; for (let i = 3; i < d.length; i += 4) if (d[i]) lit++;
        return lit; }""")
    assert drawn > 10000
    assert errors == []


@pytest.mark.parametrize("page", ["sim://board?loop=1"], indirect=True)
def test_a_board_is_drawn_as_a_board(page):
    # issue 34: the page asks the frame's layout; a board's four cells, two per foot
    pg, _, errors = page
    expect(pg.locator("#state")).to_have_text("running", timeout=15000)
    expect(pg.locator("#loads-key")).to_have_text("TL TR BL BR", timeout=15000)
    assert 40 < float(_text(pg, "#loads-sum")) < 100
    # each foot's half of the drawing: its toes above its heel, across the whole width
    # (a slipper's four cells leave a gap down the middle of each foot)
    gap = pg.evaluate("""() => {
        const c = document.getElementById('slippers'), g = c.getContext('2d');
        const x = c.width / 2 - 30 - 55;              // the middle of the left foot
        const d = g.getImageData(x - 1, 60, 3, 1).data;
        return d[3] + d[7] + d[11]; }""")
    assert gap > 0
    assert errors == []


@pytest.mark.parametrize("page", ["sim://tour?loop=1&speed=4"], indirect=True)
def test_the_wizard_completes_in_the_page(page):
    pg, bridge, errors = page
    expect(pg.locator("#state")).to_have_text("running", timeout=15000)
    pg.click("#cal-start")
    expect(pg.locator("#state")).to_have_text("calibrating", timeout=10000)
    assert pg.locator("#cal-cancel").is_visible()
    assert "stand" in _text(pg, "#cal-steps")
    # the page's own CSP forbids evaluated strings, so every wait is a locator's
    expect(pg.locator("#cal-status")).to_contain_text("calibration complete", timeout=40000)
    assert not pg.locator("#cal-cancel").is_visible()
    assert bridge.session.service.last_calibration.startswith("calibration complete")
    assert errors == []


def test_a_reference_mass_the_slippers_cannot_use_is_said_in_the_page(page):
    """The wizard's mass fields are calibrate's --mass and --cell-mass: simulated slippers that
    give kg refuse a reference mass, in one line under the wizard, and nothing starts."""
    pg, bridge, errors = page
    expect(pg.locator("#state")).to_have_text("running", timeout=15000)
    pg.fill("#cal-cell-mass", "5")
    pg.click("#cal-start")
    expect(pg.locator("#cal-status")).to_contain_text(
        "the reference mass needs a source of raw HX711 codes", timeout=10000)
    # it stays to be read: the live snapshots (several a second) do not wipe it
    n = int(_text(pg, "#frames"))
    expect(pg.locator("#frames")).not_to_have_text(str(n), timeout=10000)
    expect(pg.locator("#frames")).not_to_have_text(str(n + 1), timeout=10000)
    expect(pg.locator("#cal-status")).to_contain_text("the reference mass needs", timeout=100)
    assert bridge.session.service.calibrating is None
    assert pg.locator("#cal-options").is_visible()
    # the browser logs the refusal (the answer is a 400) and nothing else went wrong
    assert [e for e in errors if "status of 400 (Bad Request)" not in e] == []


def test_a_gain_typed_in_the_page_reaches_the_estimator(page):
    pg, bridge, errors = page
    svc = bridge.session.service
    _wait(lambda: svc.estimator is not None, what="the estimator")
    field = pg.locator('[name="estimator.theta_max_deg"]')
    field.wait_for(timeout=10000)
    field.fill("30")
    field.press("Enter")
    pg.locator("#settings-msg").filter(has_text="applied").wait_for(timeout=10000)
    _wait(lambda: svc.estimator.params.theta_max_deg == 30.0, what="the gain in the estimator")
    bad = pg.locator('[name="locomotion.dead_zone"]')
    bad.fill("7")
    bad.press("Enter")
    pg.locator("#settings-msg").filter(has_text="locomotion.dead_zone").wait_for(timeout=10000)
    assert "invalid" in bad.get_attribute("class")
    pg.click("#save")
    pg.locator("#settings-msg").filter(has_text="saved estimator.theta_max_deg").wait_for(
        timeout=10000)
    assert "theta_max_deg = 30.0" in bridge.config_path.read_text()
    # the one error is the refused dead zone, which the browser logs as a failed request
    assert errors == ["Failed to load resource: the server responded with a status of 400 "
                      "(Bad Request)"]


def test_the_page_speaks_japanese_to_a_japanese_browser_and_switches(browser, tmp_path):
    # issue 20: a browser whose language is Japanese gets the page in Japanese; the page's
    # switch turns it to English, and the choice stays on a reload
    bridge = Running(tmp_path)
    ctx = browser.new_context(locale="ja-JP", viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    try:
        pg.goto(f"http://127.0.0.1:{bridge.port}/")
        expect(pg.locator("#cal-start")).to_have_text("キャリブレーションを始める", timeout=15000)
        expect(pg.locator("#state")).to_have_text("動作中", timeout=15000)
        expect(pg.locator("#link")).to_have_text("ライブ", timeout=15000)
        assert pg.title() == "slipper-bridge ダッシュボード"
        assert pg.evaluate("document.documentElement.lang") == "ja"
        assert "重心 x/z のゲイン" in _text(pg, "#tuning")
        # the bridge speaks English; its words reach this page in the page's language
        expect(pg.locator("#summary")).to_have_text(re.compile(r"[^\x00-\x7f]"), timeout=15000)
        expect(pg.locator("#phase")).to_have_text(re.compile("^(両足|右足|左足|空中)$"))
        pg.select_option("#lang", "en")
        expect(pg.locator("#cal-start")).to_have_text("Start calibration")
        expect(pg.locator("#state")).to_have_text("running")
        assert "COG x/z gain" in _text(pg, "#tuning")
        expect(pg.locator("#summary")).to_have_text(re.compile(r"^[\x00-\x7f]+$"),
                                                    timeout=15000)
        pg.reload()
        expect(pg.locator("#cal-start")).to_have_text("Start calibration", timeout=15000)
        assert pg.locator("#lang").input_value() == "en"
        assert errors == []
    finally:
        ctx.close()
        bridge.close()


def test_the_vrchat_chosen_in_the_page_gets_the_output_and_is_saved(browser, tmp_path):
    # issue 31: the page lists the VRChats found (python-zeroconf records on loopback, as
    # VRChat's mDNS would announce them) and the one chosen gets the output; Save keeps it
    from bridge.devtools.mock_vrchat import MockVRChat
    from bridge.net.mdns import VRCHAT_PREFIX, Mdns
    from tests.helpers import vrchat_record

    vertical = "/input/Vertical"
    with MockVRChat("127.0.0.1", 0, keep_history=True) as first, \
            MockVRChat("127.0.0.1", 0, keep_history=True) as second:
        made: dict = {}

        def start() -> None:
            # not in this thread: python-zeroconf runs on the asyncio loop of the thread that
            # makes it, if one runs there, and Playwright's sync API runs one here
            made["fake"] = fake = Mdns("loopback")
            fake.zc.register_service(vrchat_record("FIRST1", "127.0.0.1", first.port))
            fake.zc.register_service(vrchat_record("SECOND", "127.0.0.1", second.port))
            made["bridge"] = Running(tmp_path, "sim://walk_forward?loop=1", discover=True)

        starter = threading.Thread(target=start)
        starter.start()
        starter.join(30)
        fake, bridge = made["fake"], made["bridge"]
        pg = browser.new_page(viewport={"width": 1400, "height": 1000})
        try:
            pg.goto(f"http://127.0.0.1:{bridge.port}/")
            choice = pg.locator('[name="oscquery.prefer"]')
            expect(choice.locator("option")).to_have_count(3, timeout=15000)
            expect(pg.locator("#vrchats")).to_contain_text(f"{VRCHAT_PREFIX}FIRST1")
            # both are on this PC: the automatic choice is the one found last, and it walks
            def walking(mock, since=0):
                return any(abs(v[0]) > 0.05 for v in mock.values(vertical)[since:])

            _wait(lambda: walking(first) or walking(second), what="walking input")
            auto, other, tag = ((first, second, "SECOND") if walking(first)
                                else (second, first, "FIRST1"))
            choice.select_option(f"{VRCHAT_PREFIX}{tag}")
            pg.locator("#settings-msg").filter(has_text="applied").wait_for(timeout=10000)
            n = len(other.values(vertical))
            _wait(lambda: walking(other, n), what="walking input to the VRChat chosen")
            _wait(lambda: auto.last(vertical) == (0.0,), 3, "the one left, zeroed")
            expect(choice.locator("option:checked")).to_contain_text("sending here",
                                                                     timeout=10000)
            pg.click("#save")
            pg.locator("#settings-msg").filter(has_text="saved oscquery.prefer").wait_for(
                timeout=10000)
            assert f'prefer = "{VRCHAT_PREFIX}{tag}"' in bridge.config_path.read_text()
        finally:
            pg.close()
            bridge.close()
            fake.close()


def test_the_page_says_when_the_bridge_has_stopped(page):
    # issue 32: the green "running" badge and the last axis stayed after the bridge stopped;
    # here the service stops while the page (and its server) stay
    pg, bridge, errors = page
    expect(pg.locator("#state")).to_have_text("running", timeout=15000)
    bridge.session.service.stop()
    bridge.thread.join(10)
    expect(pg.locator("#state")).to_have_text("not running", timeout=8000)
    expect(pg.locator("#summary")).to_contain_text("the bridge is not running")
    expect(pg.locator("body")).to_have_class(re.compile(r"\bstale\b"))
    assert errors == []
