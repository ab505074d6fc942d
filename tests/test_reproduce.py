"""``trilayer reproduce``: one run shared by the module, every artefact checked.

References are independent of the report code where possible: the printed tables are compared
with the package's own transcriptions (``tables.TABLE2_PRINTED``, ``tables.TABLE4_PRINTED``), the
Eq. (10) ratio with its closed form evaluated here, the errata with ``errata.collect``.
"""

from __future__ import annotations

import base64
import contextlib
import csv
import hashlib
import io
import json
import math
import pathlib
import re
import shutil

import control
import numpy as np
import pytest

from trilayer.runtime.paper import actuator_control, errata
from trilayer.runtime.model import params
from trilayer.runtime.model import convergence
from trilayer.runtime.paper import tables
from trilayer.runtime import cli, progress
from trilayer.runtime.report import reproduce

FIGURES = {"fig04_admittance", "fig05_interval_admittance", "fig09_mode_shapes",
           "fig10_voltage_to_tip", "fig12_tip_masses"}
TABLES = {"table2", "table2_identification", "table4", "table4_pattern", "table5", "eq10",
          "eq11", "series_convergence", "fem_convergence", "errata", "parameters", "specifications",
          "designs", "design_comparison", "cost_of_feedback", "distributed_check", "test_signals"}
DESIGN_KEYS = {"output_unit", "alpha", "tip_mass_range_kg", "disturbance_band_rad_s", "controller",
               "prefilter", "checks", "distributed"}


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reproduce") / "report"
    code, stdout, stderr = _run(["reproduce", "--out", str(folder)])
    return {"code": code, "stdout": stdout, "stderr": stderr, "out": folder}


def _read_csv(path: pathlib.Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    header, body = rows[0], rows[1:]
    assert header and len(set(header)) == len(header), f"{path.name}: bad header {header}"
    assert body, f"{path.name}: no rows"
    for i, row in enumerate(body):
        assert len(row) == len(header), f"{path.name}: row {i} has {len(row)} cells, header {len(header)}"
    # a header is "name (unit)" where the column has a unit: look columns up by name
    names = [h.split(" (")[0] for h in header]
    return [dict(zip(names, row)) for row in body]


def _tree_digest(folder: pathlib.Path) -> dict[str, str]:
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*")) if f.is_file()}


def test_run_succeeds_with_a_progress_line_per_stage(run):
    assert run["code"] == 0, run["stderr"]
    assert run["stderr"] == ""
    stages = [line for line in run["stdout"].splitlines()
              if re.match(r"trilayer reproduce: \[\d+/\d+\] ", line)]
    numbers = [tuple(map(int, re.search(r"\[(\d+)/(\d+)\]", line).groups())) for line in stages]
    assert len(numbers) >= 4
    assert [k for k, _ in numbers] == list(range(1, len(numbers) + 1))
    assert all(n == len(numbers) for _, n in numbers)
    assert run["stdout"].splitlines()[-1].startswith("trilayer reproduce: wrote ")


def test_the_distributed_stage_heartbeat_names_its_progress(run):
    # the stage runs ~20 s: its heartbeat lines (every 5 s) say how far it is and in which part
    lines = run["stdout"].splitlines()
    start = next(i for i, line in enumerate(lines) if "] distributed-parameter plant" in line)
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("trilayer reproduce: "))
    t = [float(re.search(r"\(t = ([\d.]+) s", lines[i])[1]) for i in (start, end)]
    beats = [line.strip() for line in lines[start + 1:end] if line.startswith("    distributed-parameter plant")]
    if t[1] - t[0] > 2 * progress.DEFAULT_INTERVAL:  # long enough for a heartbeat line
        assert beats, lines[start:end + 1]
    for line in beats:
        assert re.search(r": \d+ % \(.+\) \[\d+ s\]$", line), line


def test_every_artefact_exists(run):
    out = run["out"]
    assert all((out / name).is_file() for name in ("report.html", "errata.json", "design.json"))
    assert {f.stem for f in (out / "figures").glob("*.png")} >= FIGURES
    assert {f.stem for f in (out / "tables").glob("*.csv")} >= TABLES
    assert not list(out.parent.glob(".report-*")), "staging folders left behind"


def test_report_embeds_every_figure(run):
    page = (run["out"] / "report.html").read_text(encoding="utf-8")
    embedded = {base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([^"]+)"', page)}
    files = {f.read_bytes() for f in (run["out"] / "figures").glob("*.png")}
    assert files and embedded == files
    assert all(png.startswith(b"\x89PNG") for png in files)
    for heading in ("At a glance", "Model", "Control", "Errata", "How this was computed"):
        assert re.search(rf"<h2 id='[^']+'>{re.escape(heading)}</h2>", page), heading
        assert f">{heading}</a></li>" in page  # listed in the contents
    assert "<script" not in page and "http://" not in page and "https://" not in page


def test_every_csv_parses(run):
    for path in (run["out"] / "tables").glob("*.csv"):
        _read_csv(path)


def test_table2_printed_column_is_the_paper(run):
    rows = _read_csv(run["out"] / "tables" / "table2.csv")
    printed = {(int(r["n_terms"]), r["kind"], int(r["index"])): r["printed"] for r in rows}
    for n, (poles, zeros) in tables.TABLE2_PRINTED.items():
        for kind, texts in (("pole", poles), ("zero", zeros)):
            for i, text in enumerate(texts):
                assert printed[(n, kind, i)] == text


def test_table4_and_table5_printed_values(run):
    rows = _read_csv(run["out"] / "tables" / "table4.csv")
    for n, values in tables.TABLE4_PRINTED.items():
        got = [float(r["printed"]) for r in rows if r["n_elements"] == str(n)]
        assert got == list(values)
    rows5 = _read_csv(run["out"] / "tables" / "table5.csv")
    assert [float(r["printed"]) for r in rows5] == [tables.TABLE5_PRINTED[m] for m in sorted(tables.TABLE5_PRINTED)]


def test_eq10_ratio_matches_its_closed_form(run):
    rows = {(r["polynomial"], int(r["power"])): r for r in _read_csv(run["out"] / "tables" / "eq10.csv")}
    p = params.paper()
    D, h, delta = p.D, p.h, p.delta
    # the printed s^3 numerator coefficient lacks a factor D on its second term
    expected = (35 * math.pi**2 * D * delta + 24 * h) / (D * (35 * math.pi**2 * delta + 24 * h))
    row = rows[("Num", 3)]
    assert row["status"] == "erratum"
    assert float(row["printed_over_derived"]) == pytest.approx(expected, rel=1e-12)
    assert rows[("Num", 4)]["status"] == "agrees"
    assert float(rows[("Num", 4)]["derived_value"]) == pytest.approx(1 / (2 * p.R), rel=1e-14)
    assert float(rows[("Den", 0)]["derived_value"]) == pytest.approx(
        225 * math.pi**6 * D**3 / (64 * p.R * p.C * h**6), rel=1e-12)


def test_errata_json(run):
    findings = json.loads((run["out"] / "errata.json").read_text(encoding="utf-8"))
    assert isinstance(findings, list) and findings
    for f in findings:
        assert {"where", "printed", "derived", "consequence", "kind"} <= set(f)
        assert all(isinstance(f[k], str) and f[k] for k in ("where", "printed", "derived", "consequence"))
    assert {f["kind"] for f in findings} == {"symbolic", "numeric"}
    expected = errata.collect(params.paper())
    assert [(f["where"], f.get("what")) for f in findings] == [(f["where"], f.get("what")) for f in expected]


def test_report_states_the_parameters_and_provenance(run):
    page = (run["out"] / "report.html").read_text(encoding="utf-8")
    rows = {r["name"]: r for r in _read_csv(run["out"] / "tables" / "parameters.csv")}
    p = params.paper()
    assert float(rows["alpha"]["value"]) == p.alpha and float(rows["rho_a"]["value"]) == p.rho_a
    from trilayer.generated import _manifest  # the file itself, not the package's re-export

    assert _manifest.DERIVE_SOURCES_SHA256 in page and f"sympy {_manifest.SYMPY_VERSION}" in page


@pytest.fixture
def previous(run, tmp_path):
    copy = tmp_path / "previous"
    shutil.copytree(run["out"], copy)
    return copy


@pytest.mark.parametrize("content", [None, 'base = "paper"\nfoo = 1\n', "D = [1\n",
                                     'base = "paper"\nR = -3\n'],
                         ids=["missing", "unknown key", "malformed", "out of range"])
def test_bad_params_give_one_error_line_and_leave_the_report(previous, tmp_path, content):
    path = tmp_path / "params.toml"
    if content is not None:
        path.write_text(content, encoding="utf-8")
    before = _tree_digest(previous)
    code, stdout, stderr = _run(["reproduce", "--out", str(previous), "--params", str(path)])
    assert code == 2
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("trilayer reproduce: error: ")
    assert "params.toml" in lines[0]
    assert stdout == ""  # refused before any stage started
    assert _tree_digest(previous) == before


def test_out_that_is_not_a_report_is_refused(tmp_path):
    folder = tmp_path / "precious"
    folder.mkdir()
    (folder / "notes.txt").write_text("keep me", encoding="utf-8")
    code, stdout, stderr = _run(["reproduce", "--out", str(folder)])
    assert code == 2 and len(stderr.splitlines()) == 1 and "not written by trilayer" in stderr
    assert (folder / "notes.txt").read_text(encoding="utf-8") == "keep me"


def test_params_file_is_used(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('base = "paper"\nalpha = 3e-10\n', encoding="utf-8")
    assert reproduce.load_parameters(path) == params.paper().with_(alpha=3e-10)
    assert reproduce.load_parameters(None) is params.paper()


def _zpk(block: dict) -> control.TransferFunction:
    assert set(block) == {"zeros", "poles", "gain"}
    roots = {}
    for key in ("zeros", "poles"):
        assert all(isinstance(r, list) and len(r) == 2 and all(isinstance(x, float) for x in r)
                   for r in block[key])
        roots[key] = np.array([complex(re, im) for re, im in block[key]])
        # complex roots come in conjugate pairs (a real transfer function)
        assert np.allclose(np.sort_complex(roots[key]), np.sort_complex(roots[key].conj()))
    assert isinstance(block["gain"], float) and math.isfinite(block["gain"])
    return control.zpk(roots["zeros"], roots["poles"], block["gain"])


def test_design_json_schema_and_controller(run):
    design = json.loads((run["out"] / "design.json").read_text(encoding="utf-8"))
    assert set(design) >= DESIGN_KEYS  # other entries: "buildable", "frontier" (issue 13), ...
    assert design["output_unit"] == "mm"
    assert design["alpha"] == params.paper().alpha
    assert design["tip_mass_range_kg"] == [0.0, 30e-6]
    lo, hi = design["disturbance_band_rad_s"]
    assert 0 < lo < hi and hi >= 2 * math.pi
    assert set(design["checks"]) == set(actuator_control.SPEC_NAMES)
    for check in design["checks"].values():
        assert set(check) == {"required", "achieved"}
        assert all(isinstance(v, float) or v in ("inf", "-inf") for v in check.values())
    G, F = _zpk(design["controller"]), _zpk(design["prefilter"])
    assert isinstance(G, control.TransferFunction) and G.ninputs == G.noutputs == 1
    assert abs(F(0)) == pytest.approx(1.0, rel=1e-6)  # the prefilter passes steps at unit gain
    # the rebuilt controller is the one whose cost of feedback the report shows
    costs = {r["quantity"]: r for r in _read_csv(run["out"] / "tables" / "cost_of_feedback.csv")}
    for omega, key in ((1e4, "G_1e4"), (1e5, "G_1e5")):
        assert abs(G(1j * omega)) == pytest.approx(float(costs[key]["automatic"]), rel=1e-9)


def test_design_json_distributed_entry(run):
    """Issue 15: the design on the distributed-parameter family, verified on >= 500 members."""
    block = json.loads((run["out"] / "design.json").read_text(encoding="utf-8"))["distributed"]
    assert {"parameter_box", "controller", "prefilter", "checks"} <= set(block)
    assert block["n_members"] >= 500
    assert {"robust_stability", "output_disturbance", "input_disturbance", "closed_loop_stability",
            "step_overshoot", "step_settling_time"} <= set(block["checks"])
    G, F = _zpk(block["controller"]), _zpk(block["prefilter"])
    assert abs(F(0)) == pytest.approx(1.0, rel=1e-6)
    assert (run["out"] / "tables" / "dps_design_comparison.csv").is_file()


def test_buildable_and_frontier_in_design_json_and_report(run):
    design = json.loads((run["out"] / "design.json").read_text(encoding="utf-8"))
    built = design["buildable"]
    assert built["buildable"] is True and all(c["passed"] for c in built["hardware_checks"].values())
    G = _zpk(built["controller"])
    assert abs(G(1e5j)) == pytest.approx(built["achieved"]["G_1e5"], rel=1e-9)
    assert design["hardware_verdicts"] == {"paper": False, "automatic": False, "buildable": True}
    assert design["frontier"] and all(set(p) >= {"band_rad_s", "noise_amplification", "hf_gain", "feasible"}
                                      for p in design["frontier"])
    assert (run["out"] / "figures" / "buildable_frontier.png").is_file()
    page = (run["out"] / "report.html").read_text(encoding="utf-8")
    glance = page[page.index(">At a glance</h2>"):page.index(">Model</h2>")]
    assert "V per um of sensor noise" in glance and "NOT BUILDABLE" in glance
    assert "tracking-frequency figure marks worst member" in glance  # every FAIL marker explained


def test_design_comparison_is_consistent_with_design_json(run):
    design = json.loads((run["out"] / "design.json").read_text(encoding="utf-8"))
    rows = {r["spec"]: r for r in _read_csv(run["out"] / "tables" / "design_comparison.csv")}
    assert set(rows) == set(actuator_control.SPEC_NAMES)
    for spec, check in design["checks"].items():
        achieved = check["achieved"]
        assert rows[spec]["automatic"] == (repr(achieved) if isinstance(achieved, float) else achieved)
        assert rows[spec]["paper passed"] in ("True", "False")
    page = (run["out"] / "report.html").read_text(encoding="utf-8")
    assert f"{reproduce.FULL_N_RANDOM} random interior members" in page
    assert f"alpha = {params.paper().alpha:g} m^3/C" in page


def test_fem_convergence_against_the_analytic_beam():
    rows = convergence.fem_convergence(params.paper(), element_counts=(6, 12, 24), n_modes=3)
    by = {(r["n_elements"], r["mode"]): r for r in rows}
    # rho_a is identified from 14.2 Hz with the analytic beam, so its fundamental is 14.2 Hz
    assert by[(6, 1)]["analytic_hz"] == pytest.approx(tables.TABLE4_EXPERIMENTAL[0], rel=1e-12)
    for mode in (1, 2, 3):
        errors = [by[(n, mode)]["relative_error"] for n in (6, 12, 24)]
        assert all(e > 0 for e in errors)  # consistent mass, exact stiffness: FEM is stiffer
        for coarse, fine in zip(errors, errors[1:]):  # cubic Hermite elements: O(h^4)
            assert 14 < coarse / fine < 17


def test_series_convergence_rows():
    omega = np.logspace(-2, 4, 61)
    rows = convergence.series_convergence(params.paper(), omega)
    errors = [r["max_relative_error"] for r in rows]
    assert [r["n_terms"] for r in rows] == sorted(r["n_terms"] for r in rows)
    assert all(a > b for a, b in zip(errors, errors[1:]))
    p = params.paper()
    # the slowest pole lies below the first diffusion pole pi^2 D / (4 h^2) (poles interlace)
    first = math.pi**2 * p.D / (4 * p.h**2)
    assert 0.5 * first < rows[0]["slowest_pole_rad_s"] < first


def test_the_automatic_design_meets_every_spec_and_each_stage_reports_its_cpu_time(run):
    stages = [line for line in run["stdout"].splitlines()
              if re.match(r"trilayer reproduce: \[\d+/\d+\] ", line)]
    assert all(re.search(r"previous stage \d+\.\d CPU-s\)$", line) for line in stages[1:]), stages
    assert re.search(r"\d+\.\d CPU-s in all \(control: plant family \d", run["stdout"].splitlines()[-1])
    rows = {r["spec"]: r for r in _read_csv(run["out"] / "tables" / "design_comparison.csv")}
    failed = {k: r["automatic"] for k, r in rows.items() if r["automatic passed"] != "True"}
    assert not failed, failed


def test_published_notebooks_read_this_runs_design(monkeypatch):
    # reproduce --notebooks hands its automatic design to the qft_actuator notebook
    # (TRILAYER_DESIGN_JSON) instead of letting it design again
    import os
    import types

    from trilayer.runtime.report import notebooks
    from trilayer.runtime.report.html import Report

    seen = {}

    def fake_render(progress=None):
        seen["design"] = actuator_control.load_design(os.environ["TRILAYER_DESIGN_JSON"])
        return []

    monkeypatch.setattr(notebooks, "render", fake_render)
    monkeypatch.setattr(notebooks, "notebooks_section", lambda report, pages: None)
    monkeypatch.delenv("TRILAYER_DESIGN_JSON", raising=False)
    paper = actuator_control.paper_design()
    reproduce._notebooks_section(Report("x"), types.SimpleNamespace(designs={"automatic": paper}))
    omega = np.logspace(-1, 5, 50)
    for got, want in ((seen["design"].controller, paper.controller), (seen["design"].prefilter, paper.prefilter)):
        np.testing.assert_allclose(got.at_omega(omega), want.at_omega(omega), rtol=1e-10)
    assert "TRILAYER_DESIGN_JSON" not in os.environ
