"""The interactive loop-shaping page (``trilayer shape``, :mod:`trilayer.runtime.qft.shaping_page`).

Python side: Controller JSON round trips, the editable form, the bound curves, input checks, a
self-contained page. Browser side (headless Chromium from the distribution, driven by selenium
and chromium-driver; required when ``CI`` is set, skipped elsewhere only if Chromium is absent):
the page's loop, violations and closed-loop envelopes equal the Python computation; scripted
drags (selenium ActionChains on a handle) and keys change the controller by the documented
rules and the loop as Python computes it for that controller; the exported JSON, loaded back
with ``Controller.from_json``, reproduces the page's loop at every design frequency to 1e-9
relative. A screenshot of the page is written beside it, and into ``<folder>/screenshots/`` when
``TRILAYER_BROWSER_REPORT`` names a report folder (as for tests/test_report_browser.py).
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

import control
import numpy as np
import pytest

from trilayer.runtime import qft
from trilayer.runtime.qft import (ComplexPole, ComplexZero, Controller, Differentiator, Gain, Integrator, LeadLag,
                                  Notch, RealPole, RealZero, SecondOrder)
from trilayer.runtime.qft import shaping_page as sp
from trilayer.runtime.paper.shaping import write_shaping_page

ROOT = pathlib.Path(__file__).resolve().parent.parent
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")

# ---- a small generic problem: P = k / (s (s + a)), k in [1, 10], a in [1, 5] ------------------------
K, A = np.meshgrid([1.0, 3.0, 10.0], [1.0, 2.0, 5.0])
K, A = K.ravel(), A.ravel()
DESIGN_OMEGA = np.array([0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 50.0])
GRID = np.geomspace(1e-2, 1e3, 160)
PHASES = np.arange(-360.0, 0.1, 5.0)
SPECS = (qft.robust_stability(1.2), qft.output_disturbance(0.5, band=(0.0, 1.0)),
         qft.control_effort(40.0, band=(0.0, 100.0)),
         qft.TrackingSpec(control.tf([4.2], [1.0, 4.0]), control.tf([0.95], [1.0, 2.0, 1.0]), band=(0.0, 10.0)))
PREFILTER = Controller((Gain(1.0), RealPole(3.0)))
#: every element type of the page (the integrator and differentiator cancel) plus a LeadLag it splits
CONTROLLER = Controller((Gain(8.0), RealZero(0.8), RealPole(60.0), LeadLag(3.0, 30.0), ComplexZero(7.0, 0.35),
                         ComplexPole(200.0, 0.45), Integrator(2), Differentiator(2)))


def plants(omega: np.ndarray) -> np.ndarray:
    s = 1j * np.asarray(omega)
    return K[:, None] / (s[None, :] * (s[None, :] + A[:, None]))


def nominal(omega: np.ndarray) -> np.ndarray:
    s = 1j * np.asarray(omega)
    return 1.0 / (s * (s + 1.0))


@pytest.fixture(scope="module")
def bset():
    return qft.bounds(plants(DESIGN_OMEGA), nominal, SPECS, DESIGN_OMEGA, PHASES)


def design_loop(ctrl: Controller) -> np.ndarray:
    return ctrl.at_omega(DESIGN_OMEGA) * nominal(DESIGN_OMEGA)


def rel_err(a, b) -> float:
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    return float(np.max(np.abs(a - b) / np.abs(b)))


# ---- Controller JSON ----------------------------------------------------------------------------------------
ALL_ELEMENTS = Controller((Gain(-2.5), Integrator(2), Differentiator(1), RealZero(3.0), RealZero(-4.0), RealPole(7.0),
                           ComplexZero(5.0, 0.2), ComplexPole(50.0, -0.3), LeadLag(1.0, 9.0),
                           Notch(12.0, 0.05, 0.6), SecondOrder(3.0, 0.4, 8.0, 0.7)))


def test_controller_json_round_trip_is_exact():
    assert Controller.from_json(Controller((Integrator(np.int64(2)),)).to_json()) == Controller((Integrator(2),))
    text = ALL_ELEMENTS.to_json()
    back = Controller.from_json(text)
    assert back == ALL_ELEMENTS
    assert Controller.from_json(json.loads(text)) == ALL_ELEMENTS
    doc = json.loads(text)
    assert doc["format"] == "trilayer.qft.Controller" and doc["gain"] == ALL_ELEMENTS.gain


def test_controller_from_design_json_zpk_form():
    """design.json stores zeros/poles as [re, im] pairs and the control.zpk gain."""
    ctrl = CONTROLLER
    doc = {"zeros": [[z.real, z.imag] for z in ctrl.zeros], "poles": [[p.real, p.imag] for p in ctrl.poles],
           "gain": ctrl.gain}
    back = Controller.from_json(doc)
    w = np.geomspace(1e-2, 1e3, 50)
    reference = control.zpk(ctrl.zeros, ctrl.poles, ctrl.gain)(1j * w)  # python-control, independent
    assert rel_err(back.at_omega(w), reference) < 1e-9
    assert rel_err(back.at_omega(w), ctrl.at_omega(w)) < 1e-9


@pytest.mark.parametrize("document, error, match", [
    ("{not json", ValueError, "not JSON"),
    ([1, 2], TypeError, "mapping"),
    ({"elements": [{"type": "Resistor", "r": 1.0}]}, ValueError, "Resistor"),
    ({"elements": [{"type": "Element"}]}, ValueError, "element class"),
    ({"elements": [{"type": "RealPole", "omega": 1.0, "zeta": 2.0}]}, ValueError, "fields"),
    ({"elements": [{"type": "RealPole"}]}, ValueError, "fields"),
    ({"elements": [{"type": "ComplexPole", "omega_n": 1.0, "zeta": 1.5}]}, ValueError, "zeta"),
    ({"elements": "Gain"}, ValueError, "list"),
    ({"zeros": [], "poles": []}, ValueError, "gain"),
    ({"zeros": [1.0], "poles": [], "gain": 1.0}, ValueError, r"\[re, im\]"),
    ({"zeros": "ab", "poles": [], "gain": 1.0}, ValueError, r"\[re, im\]"),
    ({"zeros": [], "poles": 3.0, "gain": 1.0}, ValueError, r"poles"),
    ({"zeros": [], "poles": [], "gain": 0.0}, ValueError, r"gain"),
])
def test_controller_from_json_rejects_bad_documents(document, error, match):
    with pytest.raises(error, match=match):
        Controller.from_json(document)


def test_editable_controller_keeps_the_response():
    ed = sp.editable_controller(ALL_ELEMENTS)
    assert isinstance(ed.elements[0], Gain) and sum(isinstance(e, Gain) for e in ed.elements) == 1
    assert {type(e) for e in ed.elements} <= {Gain, Integrator, Differentiator, RealZero, RealPole, ComplexZero,
                                               ComplexPole}
    w = np.geomspace(1e-2, 1e3, 200)
    assert rel_err(ed.at_omega(w), ALL_ELEMENTS.at_omega(w)) < 1e-13
    assert sp.editable_controller(Controller()).elements == (Gain(1.0),)


# ---- bound curves ------------------------------------------------------------------------------------------------
def test_bound_curves_trace_the_interval_ends(bset):
    for b in bset.combined:
        iv = b.intervals
        valid = iv[..., 0] < iv[..., 1]
        curves = sp.bound_curves(b)
        for solid, column in ((True, 0), (False, 1)):
            ends = {(float(p), round(float(m), 4)) for k, p in enumerate(b.phases_deg)
                    for m in iv[k, :, column][valid[k] & np.isfinite(iv[k, :, column])]}
            drawn = {(p, m) for c in curves if c["solid"] is solid for p, m in zip(c["phase"], c["mag"])}
            assert drawn <= ends  # every drawn point is an interval end of the bound
            # every end whose neighbour phase has the same number of ends is drawn
            count = np.sum(valid & np.isfinite(iv[..., column]), axis=-1)
            linked = {float(b.phases_deg[k]) for k in range(count.size)
                      if count[k] and ((k > 0 and count[k - 1] == count[k]) or (k + 1 < count.size and count[k + 1] == count[k]))}
            assert {p for p, _ in ends if p in linked} <= {p for p, _ in drawn}


def test_bound_curves_of_a_known_bound():
    """Output disturbance |1/(1+L)| <= w of a one-point template: allowed x >= the larger root of
    x**2 + 2 c x + 1 - 1/w**2 = 0 (closed form), a single solid curve."""
    phases = np.arange(-355.0, 0.0, 5.0)
    w = 0.5
    b = qft.bound(np.array([1.0 + 0j]), 1.0 + 0j, "output_disturbance", w, phases)
    curves = sp.bound_curves(b)
    assert [c["solid"] for c in curves] == [True] and len(curves[0]["phase"]) == phases.size
    c = np.cos(np.deg2rad(phases))
    x = -c + np.sqrt(c**2 - 1.0 + 1.0 / w**2)
    assert np.allclose(curves[0]["mag"], 20 * np.log10(x), atol=1e-4)


# ---- page data and file -------------------------------------------------------------------------------------------
def test_page_is_self_contained_and_written_whole(bset, tmp_path):
    path = write_shaping_page(tmp_path / "page.html", plants(GRID), GRID, bset, CONTROLLER, nominal=nominal,
                                 specs=SPECS, prefilter=PREFILTER)
    text = path.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=|<link\b|@import|url\(\s*['\"]?https?:", text)
    assert set(re.findall(r"https?://[^\s\"'<>]+", text)) <= {"http://www.w3.org/2000/svg"}
    assert [p.name for p in tmp_path.iterdir()] == ["page.html"]  # no temporary left behind
    data = json.loads(re.search(r'<script type="application/json" id="shaping-data">(.*?)</script>', text, re.S)
                      .group(1).replace("<\\/", "</"))
    assert [f["key"] for f in data["functions"]] == ["T", "S", "GS", "FT"]
    assert data["controller"]["elements"] == json.loads(sp.editable_controller(CONTROLLER).to_json())["elements"]


def test_title_is_escaped_and_never_substituted_twice(bset):
    title = "<b>P & G</b> {{DATA}} </script>"
    text = sp.shaping_page_html(plants(GRID), GRID, bset, CONTROLLER, nominal=nominal, title=title)
    assert "<title>&lt;b&gt;P &amp; G&lt;/b&gt; {{DATA}} &lt;/script&gt;</title>" in text
    assert text.count("</script>") == 2  # the data block and the script: nothing in them closes early


@pytest.mark.parametrize("change, error, match", [
    ({"plants": np.ones((3, 5))}, ValueError, "plants must have shape"),
    ({"omega": GRID[::-1]}, ValueError, "ascending"),
    ({"bounds": "bounds"}, TypeError, "BoundSet"),
    ({"controller": "G"}, TypeError, "Controller"),
    ({"nominal": nominal(GRID)}, TypeError, "callable"),
    ({"specs": ["stability"]}, TypeError, r"specs\[0\]"),
    ({"prefilter": 2.0}, TypeError, "prefilter"),
])
def test_page_data_rejects_bad_input(bset, change, error, match):
    args = {"plants": plants(GRID), "omega": GRID, "bounds": bset, "controller": CONTROLLER, "nominal": nominal,
            "specs": SPECS, "prefilter": PREFILTER, **change}
    with pytest.raises(error, match=match):
        sp.shaping_page_data(args.pop("plants"), args.pop("omega"), args.pop("bounds"), args.pop("controller"), **args)


def test_plants_with_nan_are_refused(bset):
    p = plants(GRID)
    p[2, 7] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        sp.shaping_page_data(p, GRID, bset, CONTROLLER, nominal=nominal)


# ---- CLI -----------------------------------------------------------------------------------------------------------
_PROBE = ("import sys, types; m = types.ModuleType('trilayer'); m.__path__ = [%r]; "
          "sys.modules['trilayer'] = m; from trilayer.runtime import cli\n"
          "try:\n    code = cli.main(sys.argv[1:])\nexcept SystemExit as e:\n    code = e.code\n"
          "heavy = sorted(n for n in ('sympy', 'scipy', 'control', 'matplotlib', 'numpy') if n in sys.modules)\n"
          "print('HEAVY', heavy)\nsys.exit(code)") % str(ROOT)


def _cli(*argv: str, cwd: pathlib.Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _PROBE, *argv], capture_output=True, text=True, timeout=300, cwd=cwd)


def test_shape_help_imports_nothing_heavy():
    for argv in (["shape", "--help"], ["shape", "--members", "0"]):
        proc = _cli(*argv)
        assert "HEAVY []" in proc.stdout, (argv, proc.stdout, proc.stderr)
    assert "DESIGN.json" in _cli("shape", "--help").stdout


@pytest.mark.parametrize("content, match", [(None, "neither a problem name"), ("{oops", "cannot read JSON"),
                                            ('{"controller": {"zeros": [], "poles": [], "gain": 1}}',
                                             "not a design.json"),
                                            ('{"elements": [{"type": "Nope"}]}', "Nope")])
def test_shape_refuses_bad_sources_in_one_line(tmp_path, capsys, content, match):
    from trilayer.runtime import cli

    source = tmp_path / "in.json"
    if content is not None:
        source.write_text(content)
    assert cli.main(["shape", str(source), "--out", str(tmp_path / "out.html")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("trilayer shape: error: ") and match in lines[0], lines
    assert not (tmp_path / "out.html").exists()


def test_shape_refuses_an_unwritable_target_before_any_work(tmp_path, capsys):
    from trilayer.runtime import cli

    assert cli.main(["shape", "actuator", "--out", str(tmp_path / "missing" / "out.html")]) == 2
    assert "trilayer shape: error: " in capsys.readouterr().err


# ---- the browser --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM and CHROMEDRIVER):
        if os.environ.get("CI"):
            pytest.fail("CI is set but chromium/chromedriver are missing (.ci/run installs them as root)")
        pytest.skip("headless Chromium (Debian chromium + chromium-driver) is not installed")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="trilayer-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
                "--window-size=1400,1500", "--force-device-scale-factor=1"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def page(bset, tmp_path_factory):
    folder = tmp_path_factory.mktemp("shaping")
    return write_shaping_page(folder / "shaping.html", plants(GRID), GRID, bset, CONTROLLER, nominal=nominal,
                                 specs=SPECS, prefilter=PREFILTER, plant_unit="m/V", controller_unit="V/m")


def _open(browser, path: pathlib.Path) -> None:
    browser.get(path.resolve().as_uri())
    assert browser.execute_script("return window.trilayerShaping && window.trilayerShaping.ready") is True
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
    # self-contained: the page fetched nothing (no script, style, font or image resource)
    assert browser.execute_script("return performance.getEntriesByType('resource').length") == 0


def _state(browser) -> tuple[Controller, np.ndarray]:
    """The page's controller (its own JSON) and its loop at the design frequencies."""
    ctrl = Controller.from_json(browser.execute_script("return trilayerShaping.controllerJSON()"))
    loop = browser.execute_script("return trilayerShaping.loopAtDesign()")
    assert np.array_equal(loop["omega"], DESIGN_OMEGA)
    return ctrl, np.array(loop["re"]) + 1j * np.array(loop["im"])


def _check_against_python(browser, bset, ctrl: Controller, loop: np.ndarray) -> None:
    """Loop, violations and envelopes of the page equal the Python computation for ``ctrl``."""
    assert rel_err(loop, design_loop(ctrl)) < 1e-9
    phase, mag = np.angle(loop, deg=True), 20 * np.log10(np.abs(loop))
    # the page has the intervals on the phase grid, not the closed forms: its violation is the
    # grid rule of a Bound built from intervals alone (exact at grid phases, between two the
    # larger of their distances)
    grid_rule = [qft.Bound(b.spec, b.phases_deg, b.intervals, b.omega) for b in bset.combined]
    expected = np.array([b.violation_db(phase[k], mag[k]) for k, b in enumerate(grid_rule)])
    got = np.array([np.inf if v is None else v for v in browser.execute_script("return trilayerShaping.violations()")])
    assert np.array_equal(np.isinf(got), np.isinf(expected))
    assert np.allclose(got[np.isfinite(got)], expected[np.isfinite(expected)], rtol=1e-9, atol=1e-9)
    p, g, f = plants(GRID), ctrl.at_omega(GRID), PREFILTER.at_omega(GRID)
    kinds = {"T": "stability", "S": "output_disturbance", "GS": "control_effort", "FT": "tracking"}
    for env in browser.execute_script("return trilayerShaping.envelopes()"):
        mag = qft.closed_loop_magnitude(kinds[env["key"]], p, g, f)
        assert np.allclose(env["max"], mag.max(axis=0), rtol=1e-9, atol=0), env["key"]
        assert np.allclose(env["min"], mag.min(axis=0), rtol=1e-9, atol=0), env["key"]


def _index(browser, kind: str) -> int:
    types = [e["type"] for e in browser.execute_script("return trilayerShaping.elements()")]
    return types.index(kind)


def _drag(browser, index: int, dx: int, dy: int) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    handle = browser.find_element(By.ID, f"handle-{index}")
    # the handle must be what the pointer hits at its centre (not covered by another one)
    hit = browser.execute_script("const c = trilayerShaping.handleCentre(arguments[0]);"
                                 "const e = document.elementFromPoint(c[0], c[1]);"
                                 "return e && e.closest('.handle') ? e.closest('.handle').id : null", index)
    assert hit == f"handle-{index}"
    ActionChains(browser).move_to_element(handle).click_and_hold().move_by_offset(dx, dy).release().perform()


def test_page_equals_python_before_any_edit(browser, page, bset):
    _open(browser, page)
    ctrl, loop = _state(browser)
    assert ctrl == sp.editable_controller(CONTROLLER)
    _check_against_python(browser, bset, ctrl, loop)
    assert rel_err(loop, design_loop(CONTROLLER)) < 1e-9  # the LeadLag split changes nothing


def test_every_element_kind_and_sign_evaluates_as_in_python(browser, bset, tmp_path):
    """Right half-plane zero, unstable pole, negative damping, negative gain, LeadLag, Notch,
    SecondOrder (split by editable_controller): the page's loop and envelopes are Python's."""
    path = write_shaping_page(tmp_path / "all.html", plants(GRID), GRID, bset, ALL_ELEMENTS, nominal=nominal,
                              specs=SPECS, prefilter=PREFILTER)
    _open(browser, path)
    ctrl, loop = _state(browser)
    assert ctrl == sp.editable_controller(ALL_ELEMENTS)
    assert rel_err(loop, design_loop(ALL_ELEMENTS)) < 1e-9
    _check_against_python(browser, bset, ctrl, loop)


def test_general_spec_panels_equal_python(browser, bset, tmp_path):
    """GeneralSpec panels |(A + B L)/(C + D L)|: a frequency-dependent coefficient (tracking error
    with F) and a plant-dependent one (|P/(1+L)| written generally): min/max as spec.value."""
    general = (qft.tracking_error(0.3, band=(0.0, 1.0), prefilter=PREFILTER),
               qft.general_spec(0.5, lambda w, p: p, 0.0, 1.0, 1.0, band=(0.0, 20.0), name="P S, general"))
    path = write_shaping_page(tmp_path / "general.html", plants(GRID), GRID, bset, CONTROLLER, nominal=nominal,
                              specs=general)
    _open(browser, path)
    envs = browser.execute_script("return trilayerShaping.envelopes()")
    assert [e["key"] for e in envs] == ["general", "general"]
    p = plants(GRID)
    loop = CONTROLLER.at_omega(GRID)[None, :] * p
    for env, spec in zip(envs, general):
        mag = spec.value(GRID[None, :], p, loop)
        assert np.allclose(env["max"], mag.max(axis=0), rtol=1e-9, atol=0), spec.label
        assert np.allclose(env["min"], mag.min(axis=0), rtol=1e-9, atol=0), spec.label


def test_dragging_a_real_pole_moves_its_frequency_and_the_loop(browser, page, bset):
    _open(browser, page)
    i = _index(browser, "RealPole")
    before = sp.editable_controller(CONTROLLER)
    _drag(browser, i, 60, 0)
    ctrl, loop = _state(browser)
    # the drag rule: one decade per PX_PER_DECADE pixels to the right
    expected = before.replace(i, RealPole(before.elements[i].omega * 10 ** (60 / sp.SHAPING_PX_PER_DECADE)))
    assert ctrl.elements[i].omega == pytest.approx(expected.elements[i].omega, rel=1e-12)
    assert rel_err(loop, design_loop(expected)) < 1e-9
    assert rel_err(loop, design_loop(before)) > 1e-3  # the drag did change the loop
    _check_against_python(browser, bset, ctrl, loop)


def test_dragging_a_complex_pair_up_adds_damping(browser, page, bset):
    _open(browser, page)
    i = _index(browser, "ComplexZero")
    before = sp.editable_controller(CONTROLLER).elements[i]
    _drag(browser, i, -30, -40)
    ctrl, loop = _state(browser)
    e = ctrl.elements[i]
    assert e.omega_n == pytest.approx(before.omega_n * 10 ** (-30 / sp.SHAPING_PX_PER_DECADE), rel=1e-12)
    assert e.zeta == pytest.approx(before.zeta * 10 ** (40 / sp.SHAPING_PX_PER_DECADE), rel=1e-12)
    _check_against_python(browser, bset, ctrl, loop)


def test_dragging_the_gain_moves_the_loop_with_the_pointer(browser, page, bset):
    _open(browser, page)
    from selenium.webdriver.common.by import By

    i = _index(browser, "Gain")
    before = sp.editable_controller(CONTROLLER)
    # the chart's scale from its axis inputs and plot frame (pixels per dB)
    lo = float(browser.find_element(By.ID, "ymin").get_attribute("value"))
    hi = float(browser.find_element(By.ID, "ymax").get_attribute("value"))
    frame = browser.execute_script("const r = document.querySelector('#nichols rect.axis'); return +r.getAttribute('height')")
    px_per_db = frame / (hi - lo)
    _drag(browser, i, 0, -25)
    ctrl, loop = _state(browser)
    assert ctrl.elements[i].k == pytest.approx(before.elements[i].k * 10 ** (25 / px_per_db / 20), rel=1e-12)
    # the loop rose by exactly that many dB at every design frequency
    rise = 20 * np.log10(np.abs(loop) / np.abs(design_loop(before)))
    assert np.allclose(rise, 25 / px_per_db, atol=1e-9)
    _check_against_python(browser, bset, ctrl, loop)


def test_keyboard_moves_changes_gain_deletes_and_adds(browser, page, bset):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    _open(browser, page)
    i = _index(browser, "RealZero")
    start = sp.editable_controller(CONTROLLER)
    handle = browser.find_element(By.ID, f"handle-{i}")
    browser.execute_script("arguments[0].focus()", handle)
    assert browser.execute_script("return document.activeElement.id") == f"handle-{i}"
    handle.send_keys(Keys.ARROW_RIGHT, Keys.ARROW_RIGHT)  # 5 px each
    handle.send_keys("+")  # +1 dB
    ctrl, loop = _state(browser)
    assert ctrl.elements[i].omega == pytest.approx(start.elements[i].omega * 10 ** (10 / sp.SHAPING_PX_PER_DECADE), rel=1e-12)
    assert ctrl.elements[0].k == pytest.approx(start.elements[0].k * 10 ** (1 / 20), rel=1e-12)
    _check_against_python(browser, bset, ctrl, loop)
    n = len(ctrl.elements)
    browser.find_element(By.ID, f"handle-{i}").send_keys(Keys.DELETE)
    ctrl, loop = _state(browser)
    assert len(ctrl.elements) == n - 1 and not any(isinstance(e, RealZero) and e.omega > 0.5 and e.omega < 2
                                                   for e in ctrl.elements)
    _check_against_python(browser, bset, ctrl, loop)
    browser.find_element(By.CSS_SELECTOR, "button[data-add='ComplexPole']").click()
    assert browser.execute_script("return document.activeElement.id") == f"handle-{n - 1}"  # focus on the new one
    browser.find_element(By.TAG_NAME, "body").send_keys("-")  # the gain keys work outside the handles too
    ctrl, loop = _state(browser)
    assert ctrl.elements[0].k == pytest.approx(start.elements[0].k, rel=1e-12)  # +1 dB then -1 dB
    assert len(ctrl.elements) == n and isinstance(ctrl.elements[-1], ComplexPole) and ctrl.elements[-1].zeta == 0.5
    _check_against_python(browser, bset, ctrl, loop)
    # typing a parameter: a bad value is refused with a message, a good one applied
    field = browser.find_element(By.ID, f"param-{n - 1}-zeta")
    field.send_keys(Keys.CONTROL, "a")
    field.send_keys("1.5", Keys.ENTER)
    assert "ComplexPole.zeta must be a damping ratio in (-1, 1), got 1.5" in browser.find_element(By.ID, "status").text
    assert field.get_attribute("value") == "0.5"  # refused: the field shows the element's value again
    field.send_keys(Keys.CONTROL, "a")
    field.send_keys("0.25", Keys.ENTER)
    ctrl, loop = _state(browser)
    assert ctrl.elements[-1].zeta == 0.25
    _check_against_python(browser, bset, ctrl, loop)


def test_export_reproduces_the_page_loop_and_screenshot(browser, page, bset):
    from selenium.webdriver.common.by import By

    _open(browser, page)
    _drag(browser, _index(browser, "RealPole"), -45, 0)
    _drag(browser, _index(browser, "ComplexPole"), 20, 30)
    browser.find_element(By.ID, "export").click()
    exported = browser.find_element(By.ID, "export-json").get_attribute("value")
    ctrl = Controller.from_json(exported)
    _, loop = _state(browser)
    # the exported controller, loaded back in Python, reproduces the page's loop
    assert rel_err(design_loop(ctrl), loop) < 1e-9
    _check_against_python(browser, bset, ctrl, loop)
    # the python-control expression: control.zpk of the same zeros, poles and gain
    namespace: dict = {}
    exec(browser.find_element(By.ID, "export-python").get_attribute("value"), namespace)
    G = namespace["G"]
    assert isinstance(G, control.TransferFunction)
    assert rel_err(G(1j * DESIGN_OMEGA), ctrl.at_omega(DESIGN_OMEGA)) < 1e-9
    shots = [page.parent / "shaping.png"]
    if os.environ.get("TRILAYER_BROWSER_REPORT"):  # a report folder (as tests/test_report_browser.py uses it)
        (pathlib.Path(os.environ["TRILAYER_BROWSER_REPORT"]) / "screenshots").mkdir(exist_ok=True)
        shots.append(pathlib.Path(os.environ["TRILAYER_BROWSER_REPORT"]) / "screenshots" / "shaping.png")
    for shot in shots:
        assert browser.save_screenshot(str(shot))
        assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000


def test_bound_selection_shows_the_violated_bounds(browser, page, bset):
    from selenium.webdriver.common.by import By

    _open(browser, page)
    violated = [DESIGN_OMEGA[k] for k, v in enumerate(browser.execute_script("return trilayerShaping.violations()"))
                if v is None or v > 0]
    assert violated  # the test controller violates some bounds
    browser.find_element(By.ID, "show-violated").click()
    drawn = {float(e.get_attribute("data-omega")) for e in browser.find_elements(By.CSS_SELECTOR, "path[data-omega]")}
    assert drawn == set(violated)
    boxes = browser.find_elements(By.CSS_SELECTOR, "#violations tbody input[type=checkbox]")
    assert [b.is_selected() for b in boxes] == [w in violated for w in DESIGN_OMEGA]
    bad_rows = browser.find_elements(By.CSS_SELECTOR, "#violations tbody tr.bad")
    assert len(bad_rows) == len(violated)


def test_wheel_zooms_the_magnitude_axis(browser, page, bset):
    from selenium.webdriver.common.actions.wheel_input import ScrollOrigin
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    _open(browser, page)
    span = lambda: float(browser.find_element(By.ID, "ymax").get_attribute("value")) - \
        float(browser.find_element(By.ID, "ymin").get_attribute("value"))  # noqa: E731
    before = span()
    ActionChains(browser).scroll_from_origin(ScrollOrigin.from_element(browser.find_element(By.ID, "nichols")), 0, 120) \
        .perform()
    assert span() > before  # zoomed out
    ctrl, loop = _state(browser)
    _check_against_python(browser, bset, ctrl, loop)  # the numbers do not depend on the view


def test_cli_actuator_page_from_a_design_json(browser, tmp_path):
    """``trilayer shape design.json`` on the paper's problem (its Eq. (40) controller in the
    design.json zpk form): the page loads, its loop is G P0 of that controller, and a
    screenshot goes beside it."""
    from trilayer.runtime.paper import actuator_control as ac

    prob = ac.problem(n_random=0)
    G, F = ac.paper_design().controller, ac.paper_design().prefilter

    def zpk(c):
        return {"zeros": [[z.real, z.imag] for z in c.zeros], "poles": [[p.real, p.imag] for p in c.poles],
                "gain": c.gain}
    design = {"output_unit": "mm", "alpha": prob.alpha, "tip_mass_range_kg": list(prob.tip_mass_range),
              "disturbance_band_rad_s": list(prob.disturbance_band), "controller": zpk(G), "prefilter": zpk(F)}
    (tmp_path / "design.json").write_text(json.dumps(design))
    out = tmp_path / "out"
    out.mkdir()
    from trilayer.runtime import cli

    assert cli.main(["shape", str(tmp_path / "design.json"), "--out", str(out / "shaping.html"), "--members", "5",
                     "--points", "200"]) == 0
    _open(browser, out / "shaping.html")
    page_ctrl = Controller.from_json(browser.execute_script("return trilayerShaping.controllerJSON()"))
    loop = browser.execute_script("return trilayerShaping.loopAtDesign()")
    w = np.array(loop["omega"])
    assert np.array_equal(w, ac.DESIGN_OMEGA)
    values = np.array(loop["re"]) + 1j * np.array(loop["im"])
    p0 = prob.nominal.response(w)[0]
    assert rel_err(values, page_ctrl.at_omega(w) * p0) < 1e-9
    assert rel_err(values, G.at_omega(w) * p0) < 1e-8  # design.json's zpk form of Eq. (40)
    assert browser.save_screenshot(str(out / "shaping.png"))


def test_cli_gallery_problem_page(browser, tmp_path, capsys):
    """``trilayer shape toolbox_ex1``: a QFT gallery problem (where the gallery is installed) from
    its published controller; the page's loop is that controller times the nominal plant."""
    gallery = pytest.importorskip("trilayer.runtime.qft.gallery")
    from trilayer.runtime import cli

    assert cli.main(["shape", "toolbox_ex1", "--out", str(tmp_path / "shaping.html"), "--members", "10"]) == 0
    prob = gallery.gallery_problem("toolbox_ex1")
    _open(browser, tmp_path / "shaping.html")
    loop = browser.execute_script("return trilayerShaping.loopAtDesign()")
    w = np.array(loop["omega"])
    assert np.array_equal(w, prob.omega)
    p0 = np.asarray(prob.nominal_plant()(1j * w)).ravel()
    assert rel_err(np.array(loop["re"]) + 1j * np.array(loop["im"]), prob.published.at_omega(w) * p0) < 1e-9
    assert Controller.from_json(browser.execute_script("return trilayerShaping.controllerJSON()")) == \
        sp.editable_controller(prob.published)
