"""Issue 18: the live views fit the terminal, in a real one (tmux), at 80, 100 and 120 columns
and through a resize: no line the terminal had to wrap, no trail of repeated headers or status
lines. ``capture-pane -J`` joins what the terminal wrapped, so a joined line longer than the
pane is a wrapped one."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import sys
import time

import pytest

from tests.conftest import in_ci

DONE = "__slipper_done__"
_SOCKETS = itertools.count()


@pytest.fixture
def tmux(tmp_path):
    if shutil.which("tmux") is None:
        if in_ci():
            pytest.fail("CI needs tmux (apt-get install tmux)")
        pytest.skip("missing tmux (apt-get install tmux)")
    # a socket of its own per test: a server the last test killed may still be exiting on
    # a reused name ("server exited unexpectedly" on the next new-session)
    sock = f"sbt{os.getpid()}-{next(_SOCKETS)}"

    def cmd(*args: str) -> str:
        r = subprocess.run(["tmux", "-L", sock, *args], capture_output=True, text=True,
                           timeout=30)
        assert r.returncode == 0, r.stderr
        return r.stdout

    def start(argv: list[str], width: int, height: int = 40) -> None:
        line = " ".join(argv)
        cmd("new-session", "-d", "-s", "t", "-x", str(width), "-y", str(height),
            f"cd {tmp_path} && {line}; echo {DONE}; sleep 60")

    def screen() -> list[str]:
        return [ln for ln in cmd("capture-pane", "-p", "-J", "-S", "-", "-t", "t")
                .splitlines() if ln.strip()]

    def wait_done(timeout_s: float = 60) -> list[str]:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            lines = screen()
            if any(DONE in ln for ln in lines):
                return lines
            time.sleep(0.3)
        pytest.fail("the command did not finish:\n" + "\n".join(screen()))

    def wait_for(pred, what: str, timeout_s: float = 30) -> list[str]:
        """The screen once ``pred(lines)`` holds (a loaded machine starts slowly)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            lines = screen()
            if pred(lines):
                return lines
            time.sleep(0.2)
        pytest.fail(f"never saw {what}:\n" + "\n".join(screen()))

    cmd.start, cmd.screen, cmd.wait_done = start, screen, wait_done  # type: ignore[attr-defined]
    cmd.wait_for = wait_for  # type: ignore[attr-defined]
    try:
        yield cmd
    finally:
        subprocess.run(["tmux", "-L", sock, "kill-server"], capture_output=True, timeout=30)


BRIDGE = [sys.executable, "-m", "bridge"]


def _fits(lines: list[str], width: int) -> None:
    wrapped = [ln for ln in lines if len(ln) > width]
    assert not wrapped, f"wrapped at {width} columns: {wrapped}"


@pytest.mark.parametrize("width", [80, 100, 120])
def test_the_demo_view_fits_and_leaves_no_trail(tmux, width):
    tmux.start([*BRIDGE, "demo", "--seconds", "8"], width)
    # a few redraws in: the table has its rows
    live = tmux.wait_for(lambda ls: any("/tracking/trackers/3/rotation" in ln for ln in ls)
                         and not any(DONE in ln for ln in ls), "the live table")
    time.sleep(1.0)
    live = tmux.screen()
    assert sum("What VRChat would receive" in ln for ln in live) == 1, "\n".join(live)
    _fits(live, width)
    done = tmux.wait_done()
    # the last block replaced the live one in place: one header, one table
    assert not any("What VRChat would receive" in ln for ln in done), "\n".join(done)
    assert sum("What VRChat received" in ln for ln in done) == 1
    assert sum(ln.startswith("address") for ln in done) == 1
    _fits(done, width)


def test_the_run_status_fits_a_terminal_that_is_made_narrower(tmux):
    tmux.start([*BRIDGE, "run", "--source", "sim://walk_forward", "--seconds", "10",
                "--no-vrchat", "--no-oscquery", "--no-openvr"], 120)
    before = tmux.wait_for(lambda ls: any(ln.startswith("sim://walk_forward [walk_forward]")
                                          for ln in ls), "the live status while walking")
    assert sum(ln.startswith("sim://walk_forward") for ln in before) == 1, "\n".join(before)
    _fits(before, 120)
    tmux("resize-window", "-t", "t", "-x", "80", "-y", "40")
    after = tmux.wait_for(lambda ls: any(ln.startswith("sim://walk_forward") and len(ln) <= 80
                                         for ln in ls), "the status redrawn at 80 columns")
    time.sleep(0.5)
    after = tmux.screen()
    # redrawn at the new width, over every row the old line took once the terminal reflowed it
    assert sum(ln.startswith("sim://walk_forward") for ln in after) == 1, "\n".join(after)
    _fits(after, 80)
    done = tmux.wait_done()
    assert not any(ln.startswith("sim://walk_forward") for ln in done)   # the panel went
    assert sum(ln.startswith("stopped after") for ln in done) == 1
    _fits(done, 80)


def _cells(line: str) -> int:
    from rich.cells import cell_len

    return cell_len(line)


@pytest.mark.parametrize("width", [80, 120])
def test_the_run_status_in_japanese_fits_by_display_width(tmux, width):
    # issue 20: a Japanese character takes two cells; the panel and the summary at the end
    # are folded by cells, not characters, so the terminal wraps none of their lines
    env = f"LANG=ja_JP.UTF-8 SLIPPER_BRIDGE_UI_LANGUAGE=ja COLUMNS={width}"
    tmux.start(["env", *env.split(), *BRIDGE, "run", "--source", "sim://walk_forward",
                "--seconds", "6", "--no-vrchat", "--no-oscquery", "--no-openvr"], width)
    live = tmux.wait_for(lambda ls: any("向き" in ln for ln in ls)
                         and not any(DONE in ln for ln in ls), "the live status in Japanese")
    assert any("| 受信 " in ln and "| 足 右:" in ln for ln in live), "\n".join(live)
    wrapped = [ln for ln in live if _cells(ln) > width]
    assert not wrapped, f"wrapped at {width} columns: {wrapped}"
    done = tmux.wait_done()
    assert sum("秒後に停止しました" in ln for ln in done) == 1, "\n".join(done)
    wrapped = [ln for ln in done if _cells(ln) > width]
    assert not wrapped, f"wrapped at {width} columns: {wrapped}"


def test_the_demo_view_in_japanese_fits_by_display_width(tmux):
    tmux.start(["env", "LANG=ja_JP.UTF-8", "SLIPPER_BRIDGE_UI_LANGUAGE=ja", *BRIDGE, "demo",
                "--seconds", "6"], 80)
    live = tmux.wait_for(lambda ls: any("/tracking/trackers/3/rotation" in ln for ln in ls)
                         and not any(DONE in ln for ln in ls), "the live table")
    assert sum("VRChat が受け取るもの" in ln for ln in live) == 1, "\n".join(live)
    header = next(ln for ln in live if ln.startswith("アドレス"))
    row = next(ln for ln in live if ln.startswith("/tracking/trackers/3/rotation"))
    # the columns line up by cells: "頻度" ends where the rates do
    assert _cells(header[:header.index("頻度") + 2]) == row.index("/s") + 2
    done = tmux.wait_done()
    assert sum("VRChat が受け取ったもの" in ln for ln in done) == 1
    assert any(ln.startswith("デモ: sim://tour を ") for ln in done)
    wrapped = [ln for ln in live + done if _cells(ln) > 80]
    assert not wrapped, f"wrapped at 80 columns: {wrapped}"

