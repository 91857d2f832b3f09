"""A headless Chromium (Debian's package) with an IWER-emulated headset, for tests of the headset page.

Skips cleanly when Playwright, Chromium or ``node_modules/iwer`` is missing (``scripts/install.sh``
installs all three). Reusable: the end-to-end tests through the simulated robot use ``headset_page``.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator

import pytest
from iwer_helpers import IWER_BUILD, install_iwer

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--enable-unsafe-swiftshader",  # software WebGL for the XR layer, since the GPU is disabled
]


@pytest.fixture(scope="session")
def chromium_browser() -> Iterator[object]:
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    executable = shutil.which("chromium")
    if executable is None:
        pytest.skip("Debian's chromium is not installed (apt-get install chromium, or run scripts/install.sh)")
    if not IWER_BUILD.is_file():
        pytest.skip(f"IWER is missing at {IWER_BUILD} (run npm ci in the repo root)")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, headless=True, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture
def headset_page(chromium_browser) -> Iterator[Callable[[str], object]]:
    """``open(url) -> Page``: a fresh context with the emulated headset; console errors fail the test."""
    contexts, errors = [], []

    def open_page(url: str):
        context = chromium_browser.new_context()
        install_iwer(context)
        contexts.append(context)
        page = context.new_page()
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(url)
        return page

    yield open_page
    for context in contexts:
        context.close()
    assert not errors, f"the headset page raised: {errors}"
