"""The built HTML book in a real browser (Debian's chromium driven by Playwright).

For every chapter in _toc.yml: the page loads with no JavaScript errors, its figures are there,
its math is typeset by MathJax (no raw TeX left), and every frame player's slider changes the
frame. Run after `make book` (the Makefile's test-html target does both).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
HTML = ROOT / "_build" / "html"
# sphinx-thebe registers its configuration script once per environment read; with
# sphinxcontrib-bibtex the environment is read twice, so the page declares THEBE_JS_URL twice.
# Thebe (live code on a remote kernel) is disabled in _config.yml and never loads; this one
# message is harmless and is the only one tolerated.
KNOWN_THEME_ERRORS = ("Identifier 'THEBE_JS_URL' has already been declared",)
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]


def chapters() -> list[str]:
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    return [toc["root"]] + [c["file"] for c in toc.get("chapters", [])]


def chromium_path() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("chromium not found: install Debian's chromium (make browser does it)")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    if not (HTML / "index.html").exists():
        pytest.fail(f"{HTML}/index.html missing: build the book first (make book)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.mark.parametrize("chapter", chapters())
def test_chapter_renders(browser, chapter):
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
    target = HTML / f"{chapter}.html"
    assert target.exists(), f"{target} was not built"
    page.goto(target.as_uri())
    page.wait_for_load_state("load")
    main = page.locator("main")
    assert main.count() == 1
    text = main.inner_text()
    assert "Traceback" not in text and "Error" not in text.split("\n")[0]
    # math: MathJax has typeset every math node, and no TeX delimiters are left in the text
    n_math = page.locator("main .math").count()
    if n_math:
        page.wait_for_function("document.querySelectorAll('main mjx-container').length > 0",
                               timeout=20000)
        assert page.locator("main mjx-container").count() >= n_math
        assert "\\frac" not in text and "$$" not in text and "\\dot" not in text
    # figures: every chapter notebook shows at least one figure, and each image decoded
    if chapter != chapters()[0]:
        images = page.locator("main img")
        assert images.count() >= 1, f"{chapter}: no figure"
        widths = page.eval_on_selector_all("main img", "els => els.map(e => e.naturalWidth)")
        assert all(w > 0 for w in widths), f"{chapter}: an image failed to load {widths}"
    # frame players (FuncAnimation.to_jshtml): moving the slider changes the frame shown
    for slider in page.locator("main input.anim-slider").all():
        before = _visible_frame(page, slider)
        slider.evaluate("(el) => { el.value = el.max; el.dispatchEvent(new Event('input')); }")
        after = _visible_frame(page, slider)
        assert before != after, f"{chapter}: frame player slider did not change the frame"
    errors = [e for e in errors if e not in KNOWN_THEME_ERRORS]
    assert not errors, f"{chapter}: JavaScript errors: {errors}"
    page.close()


def _visible_frame(page, slider) -> str:
    return slider.evaluate(
        "(el) => { const root = el.closest('.animation');"
        " const img = root.querySelector('img'); return img ? img.src.slice(-64) : ''; }")
