"""The report in a real browser: headless Chromium (the distribution's chromium and
chromium-driver, driven by selenium) opens it at 1400 px, writes screenshots of the top, a
Nichols figure, the tables and the interactive shaping page into the report folder, and checks
through the DOM that no table is clipped and every figure loaded.

The report is built from the real model sections (admittance with Tables 2 and Eq. 10/11, FEM
with the wide Tables 4 and 5, the errata with their MathML formulas) plus a QFT design chart of
a textbook problem, in a few seconds. Set ``TRILAYER_BROWSER_REPORT`` to a report folder (e.g.
one ``trilayer reproduce`` wrote) to check that one instead.

Skipped only when chromium, chromium-driver or selenium is missing outside CI; in CI (``CI``
set) a missing browser is a failure.
"""

import os
import pathlib
import shutil

import control
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


def _need_browser():
    missing = [name for name, path in (("chromium", CHROMIUM), ("chromium-driver", DRIVER))
               if not os.path.exists(path)]
    try:
        import selenium  # noqa: F401
    except ModuleNotFoundError:
        missing.append("selenium (pip install '.[browser]')")
    if missing and not os.environ.get("CI"):
        pytest.skip(f"the browser test needs {', '.join(missing)} (apt-get install chromium "
                    "chromium-driver); not in CI, so skipped")
    assert not missing, f"CI must provide {missing} (.ci/run installs them)"


def _fixture_report(folder: pathlib.Path) -> pathlib.Path:
    from trilayer.runtime import qft
    from trilayer.runtime.model import identification, params
    from trilayer.runtime.paper import errata
    from trilayer.runtime.report import model_sections
    from trilayer.runtime.report.html import Report

    p = params.paper()
    golubev = identification.golubev(p)
    report = Report("trilayer: browser fixture")
    report.text("The real model sections and a QFT design chart, for the browser test.")
    model_sections.admittance_section(report, p, golubev)
    model_sections.fem_section(report, p, golubev)
    # a design chart of the textbook problem P = k / ((s + a)(s + b))
    omega = np.array([0.5, 2.0, 10.0, 50.0])
    rng = np.random.default_rng(1)
    k, a, b = rng.uniform(1, 10, 200), rng.uniform(1, 5, 200), rng.uniform(20, 30, 200)

    def members(w):
        s = 1j * np.asarray(w)[None, :]
        return k[:, None] / ((s + a[:, None]) * (s + b[:, None]))

    p0 = control.tf([5.5], [1.0, 28.0, 75.0])
    template = qft.response_template(members(omega), np.squeeze(p0(1j * omega)), omega)
    bset = qft.bounds(template, template.nominal, [qft.robust_stability(1.2),
                                                   qft.output_disturbance(0.5, band=(0, 5))],
                      omega, np.arange(-360.0, 0.1, 2.0))
    g = control.tf([300.0, 600.0], [1.0, 30.0, 0.0])
    w = np.logspace(-2, 3, 400)
    fig, _ = qft.plot_nichols(bset, g * p0, w, template=template, template_omega=[2.0, 10.0],
                              members=members(w) * np.squeeze(g(1j * w)))
    report.heading("Control")
    report.figure("control_example_nichols", fig, "Nichols chart of a textbook design")
    model_sections.errata_section(report, errata.symbolic())
    return report.write(folder)


@pytest.fixture(scope="module")
def report_folder(tmp_path_factory):
    given = os.environ.get("TRILAYER_BROWSER_REPORT")
    if given:
        return pathlib.Path(given)
    _need_browser()
    return _fixture_report(tmp_path_factory.mktemp("browser") / "report")


@pytest.fixture(scope="module")
def browser(report_folder, tmp_path_factory):
    _need_browser()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                "--disable-dev-shm-usage", "--window-size=1400,1000",
                f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    try:
        driver.get((report_folder / "report.html").resolve().as_uri())
        yield driver
    finally:
        driver.quit()


def test_screenshots_of_the_top_a_nichols_figure_and_the_tables(browser, report_folder):
    from selenium.webdriver.common.by import By

    shots = report_folder / "screenshots"
    shots.mkdir(exist_ok=True)
    assert browser.save_screenshot(str(shots / "top.png"))
    nichols = [img for img in browser.find_elements(By.CSS_SELECTOR, "figure img")
               if "nichols" in img.find_element(By.XPATH, "..").text.lower()]
    assert nichols, "no Nichols figure in the report"
    browser.execute_script("arguments[0].scrollIntoView()", nichols[0])
    assert nichols[0].screenshot(str(shots / "nichols.png"))
    widest = max(browser.find_elements(By.CSS_SELECTOR, "table"),
                 key=lambda table: browser.execute_script("return arguments[0].scrollWidth", table))
    browser.execute_script("arguments[0].scrollIntoView()", widest)
    assert browser.save_screenshot(str(shots / "tables.png"))
    errata = browser.find_element(By.XPATH, "//table[.//td[contains(@class, 'formula')]]")
    browser.execute_script("arguments[0].scrollIntoView()", errata)
    assert browser.save_screenshot(str(shots / "errata.png"))
    for name in ("top", "nichols", "tables", "errata"):
        assert (shots / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


CLIPPED_TABLES = """
const out = [];
for (const table of document.querySelectorAll('table')) {
  // a table may be wider than its container only inside a box that scrolls horizontally
  let box = table.parentElement, scrolls = false;
  for (let el = box; el && el !== document.body; el = el.parentElement) {
    const o = getComputedStyle(el).overflowX;
    if (o === 'auto' || o === 'scroll') { scrolls = true; break; }
  }
  const fits = table.scrollWidth <= box.clientWidth + 1;
  const onPage = table.getBoundingClientRect().left >= 0 &&
                 (scrolls || table.getBoundingClientRect().right <= document.documentElement.clientWidth + 1);
  if (!(fits || scrolls) || !onPage) out.push(table.querySelector('caption')?.textContent.slice(0, 60));
}
return out;
"""


def test_no_table_is_clipped(browser):
    assert browser.execute_script("return document.querySelectorAll('table').length") >= 5
    assert browser.execute_script(CLIPPED_TABLES) == []
    # the page itself never scrolls sideways: only the wide tables' own boxes do
    assert browser.execute_script(
        "return document.documentElement.scrollWidth <= document.documentElement.clientWidth + 1")
    # in a narrow window the wide tables scroll inside their own box and are still not clipped
    # (so the check above is not vacuous)
    browser.set_window_size(700, 1000)
    try:
        assert browser.execute_script(
            "return [...document.querySelectorAll('div.scroll')].some(b => b.scrollWidth > b.clientWidth)")
        assert browser.execute_script(CLIPPED_TABLES) == []
        assert browser.execute_script(
            "return document.documentElement.scrollWidth <= document.documentElement.clientWidth + 1")
    finally:
        browser.set_window_size(1400, 1000)


def test_every_figure_loaded_and_formulas_render(browser):
    images = browser.execute_script(
        "return [...document.images].map(i => [i.complete, i.naturalWidth, i.alt.slice(0, 40)])")
    assert images and all(done and width > 0 for done, width, _ in images), images
    # the errata formulas are MathML the browser lays out (no sympy reprs in the page)
    sizes = browser.execute_script(
        "return [...document.querySelectorAll('td.formula math')].map(m => m.getBoundingClientRect().width)")
    assert sizes and all(w > 0 for w in sizes)
    assert "Matrix(" not in browser.page_source


def test_screenshot_of_the_shaping_page_in_the_report_folder(browser, report_folder):
    """``trilayer shape`` writes the interactive page of a gallery problem beside the report; the
    page runs in the browser (its loop hook answers with finite values at every design
    frequency) and its screenshot joins the report's in ``screenshots/``."""
    from trilayer.runtime import cli

    page = report_folder / "shaping.html"
    assert cli.main(["shape", "toolbox_ex1", "--out", str(page), "--members", "20"]) == 0
    try:
        browser.get(page.resolve().as_uri())
        loop = browser.execute_script("return trilayerShaping.loopAtDesign()")
        assert len(loop["omega"]) > 0
        assert np.all(np.isfinite(loop["re"])) and np.all(np.isfinite(loop["im"]))
        shots = report_folder / "screenshots"
        shots.mkdir(exist_ok=True)
        assert browser.save_screenshot(str(shots / "shaping.png"))
        assert (shots / "shaping.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        browser.get((report_folder / "report.html").resolve().as_uri())
