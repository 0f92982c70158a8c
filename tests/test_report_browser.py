"""The demo's report in a real headless browser (Chromium from the distribution's packages, which
``.ci/run`` installs): every image decodes, nothing is requested from the network, no console
errors, and the page fits a phone's width."""

from __future__ import annotations

import json
import os
import shutil

import pytest


def _browser():
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if not (chromium and driver):
        if os.environ.get("SENSORMODELS_REQUIRE_BROWSER"):
            pytest.fail(
                "chromium and chromedriver are required here (SENSORMODELS_REQUIRE_BROWSER)"
            )
        pytest.skip("no chromium / chromedriver on this machine (.ci/run installs them)")
    from selenium import webdriver

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1280,2000",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    return webdriver.Chrome(options=options, service=webdriver.ChromeService(driver))


def test_the_demo_report_renders_in_a_real_browser(demo_run, tmp_path):
    out, _ = demo_run
    browser = _browser()
    try:
        browser.get((out / "report.html").as_uri())
        images = browser.execute_script(
            "return Array.from(document.images).map(i => [i.complete, i.naturalWidth])"
        )
        assert len(images) == 4 and all(done and width > 100 for done, width in images), images
        errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == []
        events = [json.loads(e["message"])["message"] for e in browser.get_log("performance")]
        urls = [
            m["params"]["request"]["url"]
            for m in events
            if m["method"] == "Network.requestWillBeSent"
        ]
        assert urls and all(u.startswith(("file:", "data:")) for u in urls), urls
        browser.set_window_size(390, 844)  # a phone: nothing wider than the screen
        assert browser.execute_script(
            "return document.documentElement.scrollWidth <= window.innerWidth + 1"
        )
        assert browser.save_screenshot(str(tmp_path / "report.png"))
    finally:
        browser.quit()
