"""Take the usage guide's report screenshot (docs/report.png) in headless Chromium.

    python eval/screenshot_report.py [--report results/demo/report/index.html] [--out docs/report.png]

Opens the report that ``make demo`` wrote (its verdict, headline table and first figures) and saves the top
of the page. Needs Debian's chromium (``apt-get install -y chromium``) and Playwright for Python.
"""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report", default=str(ROOT / "results" / "demo" / "report" / "index.html"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "report.png"))
    ap.add_argument("--height", type=int, default=1100)
    args = ap.parse_args()
    report = Path(args.report).resolve()
    if not report.is_file():
        raise SystemExit(f"no report at {report}: run make demo first")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS, headless=True)
        page = browser.new_page(viewport={"width": 1400, "height": args.height})
        page.goto(report.as_uri())
        page.wait_for_load_state("load")
        page.screenshot(path=args.out)
        browser.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
