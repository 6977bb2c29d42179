"""``rllabel view`` in a real headless Chromium (Debian's chromium, driven by Playwright).

One server plays NBA test scene 0 with no management, the tuned force baseline and the shipped policy; the
page must draw a non-blank 3D scene, play, switch methods (the labels move), compute a value heatmap, and
free its port when the server is stopped.
"""

from __future__ import annotations

import io
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import CHROMIUM, CHROMIUM_ARGS, free_port, require_chromium, require_real_data

ROOT = Path(__file__).resolve().parents[2]
FRAME = re.compile(r"frame (\d+) / (\d+)")

pytestmark = pytest.mark.slow


def _port_is_free(port: int) -> bool:
    """Nothing answers on the port and a new server can bind it (as servers do, with SO_REUSEADDR, since
    the closed connections may linger in TIME_WAIT)."""
    with socket.socket() as c:
        if c.connect_ex(("127.0.0.1", port)) == 0:
            return False
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            s.listen()
        except OSError:
            return False
    return True


@pytest.fixture(scope="module")
def server():
    require_real_data("nba")
    require_chromium()
    port = free_port()
    cmd = [sys.executable, "-m", "rllabel.cli", "view", "--dataset", "nba", "--scene", "0", "--port", str(port),
           "--methods", f"no,force,rl={ROOT / 'policies' / 'nba.pt'}", "--heatmap-grid", "12"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    url, lines, t0 = None, [], time.time()
    while time.time() - t0 < 180:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r"(http://127\.0\.0\.1:\d+)", line)
        if m and "rllabel view" in line:
            url = m.group(1)
            break
    if url is None:
        proc.kill()
        pytest.fail("the viewer did not start:\n" + "".join(lines))
    yield proc, url, port
    if proc.poll() is None:
        proc.kill()


def _canvas(page) -> np.ndarray:
    """The page as the user sees it (the 3D canvas fills the window behind the side panel)."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(float)


def _settled(page, timeout: float = 15.0) -> np.ndarray:
    """The page once it has stopped changing (software WebGL and texture uploads take a moment)."""
    last = _canvas(page)
    t0 = time.time()
    while time.time() - t0 < timeout:
        time.sleep(0.5)
        now = _canvas(page)
        if np.array_equal(now, last):
            return now
        last = now
    return last


def _frame(page) -> int:
    text = page.get_by_text(FRAME).first.inner_text()
    return int(FRAME.search(text).group(1))


def test_viewer_in_headless_chromium(server):
    from playwright.sync_api import sync_playwright

    proc, url, port = server
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.get_by_text(FRAME).first.wait_for(timeout=60_000)
        assert _frame(page) == 0
        time.sleep(3)  # let the scene arrive and draw

        # The 3D canvas is not blank: a floor, boxes and panels of many colours.
        img = _canvas(page)
        assert img.std() > 15, "the canvas is (nearly) one colour"
        assert len(np.unique((img // 16).reshape(-1, 3), axis=0)) > 30

        # Play advances the frame counter; pause stops it.
        page.get_by_role("button", name="Play").click()
        time.sleep(3)
        page.get_by_role("button", name="Pause").click()
        frame, t0, still = _frame(page), time.time(), 0
        while time.time() - t0 < 20 and still < 2:  # on a loaded machine the last updates may still be on their way
            time.sleep(1)
            now = _frame(page)
            still = still + 1 if now == frame else 0  # settled: the same frame over two seconds running
            frame = now
        assert frame > 20, f"playing for 3 s reached frame {frame} only"
        time.sleep(1.5)
        assert _frame(page) == frame, "pause did not stop playback"

        # Switching the method moves the labels (and switching back restores the picture).
        box = (slice(160, 700), slice(0, 930))  # the court, clear of the side panel and notifications
        shown_no = _settled(page)[box]
        page.get_by_role("button", name="force", exact=True).click()
        time.sleep(1)
        shown_force = _settled(page)[box]
        page.get_by_role("button", name="no", exact=True).click()
        time.sleep(1)
        shown_no_again = _settled(page)[box]
        moved = np.abs(shown_force - shown_no).max(-1) > 40
        back = np.abs(shown_no_again - shown_no).max(-1) > 40
        assert moved.sum() > 300, f"switching to force changed only {moved.sum()} pixels"
        assert back.sum() < 0.2 * moved.sum(), "switching back to no did not restore the layout"
        assert "showing no" in page.get_by_text(FRAME).first.inner_text()

        # The shipped policy's value heatmap for a label, computed on request and drawn in the scene.
        page.get_by_role("button", name="Step back").click()  # any frame works; go to a known one
        page.get_by_text("Policy value").click()
        page.get_by_role("button", name="Value heatmap at this frame").wait_for()
        option = page.get_by_role("option", name=re.compile("Kyrie Irving"))  # a label mid-court
        for _ in range(5):  # the folder opens with an animation; retry until the list shows
            time.sleep(0.5)
            page.get_by_role("combobox").nth(1).click()
            try:
                option.wait_for(timeout=3000)
                break
            except Exception:  # noqa: BLE001 - list not open yet
                continue
        option.click()
        time.sleep(1)
        before = _settled(page)[box]
        page.get_by_role("button", name="Value heatmap at this frame").click()
        page.get_by_text("best action").first.wait_for(timeout=240_000)
        time.sleep(1)
        after = _settled(page)[box]
        if os.environ.get("RLLABEL_VIEWER_SHOTS"):
            from PIL import Image

            Image.fromarray(before.astype(np.uint8)).save(Path(os.environ["RLLABEL_VIEWER_SHOTS"]) / "before.png")
            Image.fromarray(after.astype(np.uint8)).save(Path(os.environ["RLLABEL_VIEWER_SHOTS"]) / "after.png")
        assert before.std() > 15 and after.std() > 15, "the canvas went blank"
        assert (np.abs(after - before).max(-1) > 40).sum() > 200, "the heatmap was not drawn"
        assert not errors, errors
        browser.close()

    # Stopping the server frees its port.
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) == 0
    assert _port_is_free(port)
