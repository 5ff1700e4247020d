"""Debian's chromium driven by Playwright (never ``playwright install``): skipped with one line when the
browser is missing, except under CI=true, where a missing browser fails the test."""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager

import pytest

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def require_chromium() -> None:
    why = None
    if not (os.path.exists(CHROMIUM) and shutil.which(CHROMIUM)):
        why = f"no {CHROMIUM} (Debian: apt-get install chromium)"
    else:
        try:
            import playwright.sync_api  # noqa: F401
        except ImportError:
            why = "the playwright package is not installed (requirements/dev.txt)"
    if why and os.environ.get("CI") == "true":
        pytest.fail(f"browser test under CI=true: {why}")
    if why:
        pytest.skip(why)


def launch(p):
    return p.chromium.launch(executable_path=CHROMIUM, args=ARGS)


@contextmanager
def browser_page(**page_args):
    """A new page of Debian's chromium (call ``require_chromium`` first, so a missing browser skips before any
    set-up); the browser is closed on the way out. ``page_args`` go to ``new_page`` (e.g. ``viewport``)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = launch(p)
        try:
            yield browser.new_page(**page_args)
        finally:
            browser.close()
