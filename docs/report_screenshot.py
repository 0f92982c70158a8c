"""The demo's report as a browser shows it: writes ``docs/img/demo-report.png`` (laptop width)
and ``docs/img/demo-report-phone.png``.

Run from the repository root after ``sensormodels demo --out sensormodels-demo``:
``python docs/report_screenshot.py [sensormodels-demo]``. Needs chromium and chromedriver (the
distribution's packages, as ``.ci/run`` installs them) and selenium.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from selenium import webdriver

sys.path.insert(0, str(Path(__file__).parent))
from _logs import IMG


def main() -> None:
    report = Path(sys.argv[1] if len(sys.argv) > 1 else "sensormodels-demo") / "report.html"
    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium") or "chromium"
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
    ):
        options.add_argument(arg)
    driver = shutil.which("chromedriver") or "chromedriver"
    browser = webdriver.Chrome(options=options, service=webdriver.ChromeService(driver))
    try:
        for name, (width, height) in {
            "demo-report": (1280, 2600),
            "demo-report-phone": (390, 2600),
        }.items():
            browser.set_window_size(width, height)
            browser.get(report.resolve().as_uri())
            browser.save_screenshot(str(IMG / f"{name}.png"))
    finally:
        browser.quit()


if __name__ == "__main__":
    main()
