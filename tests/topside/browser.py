"""Headless Debian Chromium through Playwright (never `playwright install`)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


@contextmanager
def chromium() -> Iterator[Any]:
    if not shutil.which("chromium"):
        pytest.skip("Debian chromium is not installed (make debian)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            yield browser
        finally:
            browser.close()


def panel(vehicle: str, finger: str) -> str:
    return f'[data-vehicle="{vehicle}"][data-finger="{finger}"]'


def field_text(page: Any, vehicle: str, finger: str, name: str) -> str:
    return str(page.inner_text(f'{panel(vehicle, finger)} [data-field="{name}"]'))


def wait_field(page: Any, vehicle: str, finger: str, name: str, js_test: str,
               timeout_ms: float = 5000) -> None:
    """Wait until ``js_test`` (an expression of ``t``, the field's text) holds."""
    sel = f'{panel(vehicle, finger)} [data-field="{name}"]'
    page.wait_for_function(
        f"""() => {{ const e = document.querySelector('{sel}');
                    if (!e) return false; const t = e.textContent; return ({js_test}); }}""",
        timeout=timeout_ms)


@contextmanager
def dashboard(url: str, fingers: int, height: int = 1100) -> Iterator[Any]:
    """A page on the dashboard once ``fingers`` finger panels are there; on leaving,
    asserts the page raised no script error."""
    with chromium() as browser:
        page = browser.new_page(viewport={"width": 1500, "height": height})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.wait_for_function(
            f"document.querySelectorAll('[data-finger]').length >= {fingers}", timeout=15000)
        yield page
        assert not errors, errors
