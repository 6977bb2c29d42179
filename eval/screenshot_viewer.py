"""Take the README's viewer screenshot (docs/viewer.png) in headless Chromium.

    python eval/screenshot_viewer.py [--frame 325] [--out docs/viewer.png]

Starts ``rllabel view`` on NBA test scene 0 with no management, the tuned force baseline and the shipped
policy, plays to ``--frame``, shows the shipped policy's labels with occlusions and crossings highlighted,
and saves the page. Needs Debian's chromium (``apt-get install -y chromium``) and Playwright for Python.
"""

from __future__ import annotations

import argparse
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frame", type=int, default=325)
    ap.add_argument("--method", default="rl")
    ap.add_argument("--out", default=str(ROOT / "docs" / "viewer.png"))
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "rllabel.cli", "view", "--dataset", "nba", "--scene", "0",
                             "--methods", f"no,force,rl={ROOT / 'policies' / 'nba.pt'}", "--port", str(port)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for line in proc.stdout:
            if "rllabel view:" in line:
                break
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS, headless=True)
            page = browser.new_page(viewport={"width": 1920, "height": 900})
            page.goto(f"http://127.0.0.1:{port}")
            page.get_by_text(re.compile(r"frame \d+ / \d+")).first.wait_for(timeout=60_000)
            time.sleep(2)
            for close in page.locator(".mantine-Notification-closeButton").all():  # the software-WebGL notice
                close.click()
            page.get_by_role("button", name=args.method, exact=True).click()
            slider_box = page.get_by_role("textbox").nth(0)  # the frame number beside the time slider
            slider_box.fill(str(args.frame))
            slider_box.press("Enter")
            time.sleep(4)
            page.screenshot(path=args.out)
            browser.close()
        print(f"wrote {args.out}")
    finally:
        proc.terminate()
        proc.wait(timeout=20)


if __name__ == "__main__":
    main()
