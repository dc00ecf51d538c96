"""The built documentation site: every public name has a page, the links hold, the
tutorials ran, and a real headless browser finds the navigation, the search and a figure.

The site is built by ``.ci/run`` (README, "Documentation")::

    python -m sphinx -W --keep-going -b html docs docs/_build/html
    SECOPT_DOCS_SITE=docs/_build/html python -m pytest tests/test_docs_site.py -n0

Without ``SECOPT_DOCS_SITE`` these tests are skipped (the README test command does not
build the site). The browser tests need Chromium and its WebDriver
(``docs/install-browser.sh``) and selenium (the docs extra).
"""

from __future__ import annotations

import importlib
import os
import posixpath
import re
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITE = (
    Path(os.environ["SECOPT_DOCS_SITE"]).resolve() if os.environ.get("SECOPT_DOCS_SITE") else None
)
TUTORIALS = sorted(p.stem for p in (ROOT / "docs" / "tutorials").glob("[0-9][0-9]_*.py"))

pytestmark = pytest.mark.skipif(SITE is None, reason="SECOPT_DOCS_SITE (a built site) not set")


def _inventory() -> set[str]:
    from sphinx.util.inventory import InventoryFile

    with open(SITE / "objects.inv", "rb") as fh:
        inventory = InventoryFile.load(fh, "", posixpath.join)
    data = inventory.data if hasattr(inventory, "data") else inventory
    return {name for entries in data.values() for name in entries}


def test_the_site_was_built():
    assert (SITE / "index.html").is_file(), f"no index.html under {SITE}"


def _docs_module(name: str):
    """A module of docs/ (its extension or scripts), imported from its file."""
    sys.path[:0] = [str(ROOT / "docs"), str(ROOT / "docs" / "_ext")]
    try:
        return importlib.import_module(name)
    finally:
        del sys.path[:2]


def test_every_public_name_and_module_has_a_page():
    import pkgutil

    import secopt

    documented = _inventory()
    public_name = _docs_module("secopt_docs").public_name
    for name in secopt.__all__:
        assert f"{public_name(name)[2]}.{name}" in documented, name

    for info in pkgutil.walk_packages(secopt.__path__, "secopt."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            assert info.name in documented, info.name


def test_no_broken_internal_link():
    assert _docs_module("check_links").broken_links(SITE) == []


@pytest.mark.parametrize("tutorial", TUTORIALS)
def test_each_tutorial_ran_and_shows_its_output(tutorial):
    page = (SITE / "generated" / "tutorials" / f"{tutorial}.html").read_text()
    assert "sphx-glr-script-out" in page  # printed output captured during the build
    assert "Total running time of the script" in page


def test_tutorials_cover_the_ten_topics():
    assert len(TUTORIALS) == 10


@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip("selenium.webdriver")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if not (chromium and driver_path):
        pytest.skip("Chromium and chromedriver are needed: run docs/install-browser.sh")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1280,1600"):
        options.add_argument(flag)
    service = webdriver.ChromeService(executable_path=driver_path)
    driver = webdriver.Chrome(options=options, service=service)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def _wait(driver, condition, timeout=30):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout).until(condition)


def test_browser_index_has_the_navigation(browser):
    from selenium.webdriver.common.by import By

    browser.get((SITE / "index.html").as_uri())
    assert "secopt" in browser.title
    nav = browser.find_element(By.CSS_SELECTOR, ".sidebar-tree")
    captions = {e.text.strip().lower() for e in nav.find_elements(By.CSS_SELECTOR, ".caption")}
    assert {"tutorials", "theory", "reference"} <= captions, captions
    links = {a.text.strip() for a in nav.find_elements(By.TAG_NAME, "a")}
    assert {"The solvers", "API reference", "Command line"} <= links, links


def test_browser_api_page_links_every_public_name(browser):
    from selenium.webdriver.common.by import By

    import secopt

    browser.get((SITE / "api" / "index.html").as_uri())
    shown = {a.text.strip() for a in browser.find_elements(By.CSS_SELECTOR, "table a.reference")}
    assert {f"secopt.{name}" for name in secopt.__all__} <= shown


def test_browser_search_finds_a_function(browser):
    from selenium.webdriver.common.by import By

    browser.get((SITE / "search.html").as_uri() + "?q=solve_lp")

    def results(driver):
        items = driver.find_elements(By.CSS_SELECTOR, "#search-results li a")
        return items or False

    found = _wait(browser, results)
    assert any("solve_lp" in a.text or "secopt.solvers.average.lp" in a.text for a in found)


def test_browser_renders_a_tutorial_figure(browser):
    from selenium.webdriver.common.by import By

    browser.get((SITE / "generated" / "tutorials" / "02_paper_numerical_section.html").as_uri())
    images = browser.find_elements(
        By.CSS_SELECTOR, "img.sphx-glr-single-img, img.sphx-glr-multi-img"
    )
    assert images, "no figure on the page"
    widths = [browser.execute_script("return arguments[0].naturalWidth", img) for img in images]
    assert all(w > 100 for w in widths), widths  # each image loaded and decoded
    text = browser.find_element(By.CSS_SELECTOR, "article[role=main]").text
    assert re.search(r"5\.650021", text)  # Table I's exact own error at T = 1, printed by the run


def test_intersphinx_links_reach_each_project():
    """Types and names link to their own projects' pages (intersphinx), with addresses
    that are whole (an inventory's '$' expanded)."""
    hrefs = set()
    for page in SITE.rglob("*.html"):
        hrefs.update(re.findall(r'href="(https://[^"]+)"', page.read_text(errors="replace")))
    for site in (
        "https://docs.python.org/3/",
        "https://numpy.org/doc/stable/",
        "https://docs.scipy.org/doc/scipy/",
        "https://www.cvxpy.org/",
        "https://pandas.pydata.org/docs/",
        "https://distributed.dask.org/en/stable/",
    ):
        assert any(h.startswith(site) for h in hrefs), site
    assert not [h for h in hrefs if "$" in h]
