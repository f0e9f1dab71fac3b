"""Headless Debian chromium driven by selenium, for the live map's tests.

The browser tests skip with the reason when selenium, chromium or chromedriver is missing (a
laptop); ``.ci/run`` installs them, so in CI they run.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
#: How long the page may take to show what a test waits for, on a loaded 2-core box.
PAGE_TIMEOUT_S = 30.0


def chromium_paths() -> tuple[str, str] | None:
    """(browser, driver) executables, None if either is missing."""
    browser = next((p for name in CHROMIUM_NAMES if (p := shutil.which(name))), None)
    driver = shutil.which("chromedriver")
    return None if browser is None or driver is None else (browser, driver)


def headless_chromium() -> Iterator[Any]:
    """A selenium Chrome driver on Debian's chromium (or a skip saying what is missing)."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    from selenium.webdriver.chrome.service import Service

    paths = chromium_paths()
    if paths is None:
        pytest.skip(
            "chromium and chromedriver are not installed (apt-get install chromium chromium-driver)"
        )
    options = webdriver.ChromeOptions()
    options.binary_location = paths[0]
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(flag)
    options.add_argument("--window-size=1400,900")
    driver = webdriver.Chrome(service=Service(paths[1]), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def page_state(driver: Any) -> dict[str, Any]:
    """``window.uavtrackView.state()``, or {} while the page is not up."""
    state = driver.execute_script("return window.uavtrackView ? window.uavtrackView.state() : null")
    return state or {}


def wait_for(
    driver: Any, ready: Callable[[dict[str, Any]], bool], timeout_s: float = PAGE_TIMEOUT_S
) -> dict[str, Any]:
    """Poll the page's state until ``ready`` holds; the last state in the failure."""
    deadline = time.monotonic() + timeout_s
    state: dict[str, Any] = {}
    while time.monotonic() < deadline:
        state = page_state(driver)
        if state and ready(state):
            return state
        time.sleep(0.2)
    raise AssertionError(f"the page did not get there in {timeout_s} s: {state}")
