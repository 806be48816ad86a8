"""Take docs/dashboard.png: the dashboard of a running demo (sim://tour), in headless Chromium.

    python tools/dashboard_screenshot.py [--out docs/dashboard.png] [--chromium /usr/bin/chromium]
    python tools/dashboard_screenshot.py --locale ja-JP --out docs/ja/dashboard.png

Starts ``slipper-bridge demo --dashboard`` on a free port, waits until the person in the
simulation walks, and photographs the page with Playwright driving the system's Chromium.
Japanese needs a CJK font for Chromium to draw it (Debian: ``fonts-noto-cjk``); without one the
page's words are boxes.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    from playwright.sync_api import sync_playwright

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "docs" / "dashboard.png")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--wait", type=float, default=9.0, help="seconds into the tour")
    ap.add_argument("--locale", default="en-US",
                    help="the browser's language (the page follows it: ja-JP for Japanese)")
    args = ap.parse_args()
    port = free_port()
    # the demo speaks the page's language too (its notes are made at start-up)
    env = {**os.environ, "SLIPPER_BRIDGE_UI_LANGUAGE": args.locale.split("-")[0]}
    demo = subprocess.Popen([sys.executable, "-m", "bridge", "demo", "--dashboard",
                             "--dashboard-port", str(port), "--seconds", str(args.wait + 20)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1050},
                                    locale=args.locale)
            for _k in range(50):
                try:
                    page.goto(f"http://127.0.0.1:{port}/")
                    break
                except Exception:
                    time.sleep(0.2)
            time.sleep(args.wait)
            page.screenshot(path=str(args.out), full_page=True)
            browser.close()
    finally:
        demo.terminate()
        demo.wait(10)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
