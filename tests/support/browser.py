"""A headless Chromium for the report's real-browser test (Debian's chromium + chromium-driver, via selenium).

`make test` installs the two Debian packages when they are missing (see the Makefile); the flags are those
that keep Chromium off the network on a machine without internet.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
DRIVER = "/usr/bin/chromedriver"
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
         "--allow-file-access-from-files")


@contextmanager
def open_page(path: Path) -> Iterator[object]:
    """A selenium Chrome driver with ``path`` (a local HTML file) loaded; browser console logs collected."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    binary, driver_path = shutil.which("chromium") or CHROMIUM, shutil.which("chromedriver") or DRIVER
    if not Path(binary).exists() or not Path(driver_path).exists():
        raise RuntimeError("the report's browser test needs Debian's chromium and chromium-driver "
                           "(apt-get install chromium chromium-driver; `make test` does it)")
    options = webdriver.ChromeOptions()
    for flag in FLAGS:
        options.add_argument(flag)
    options.binary_location = binary
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    try:
        driver.get(path.resolve().as_uri())
        yield driver
    finally:
        driver.quit()
