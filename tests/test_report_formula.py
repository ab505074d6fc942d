"""Report tables carry units in their headings and CSV headers; errata formulas render as MathML
and readable text, never as sympy reprs."""

import ast
import math
import xml.etree.ElementTree as ET

import pytest

from trilayer.runtime.paper import errata
from trilayer.runtime.report.formula import Formula, to_mathml, to_text
from trilayer.runtime.report.html import Report


def test_units_in_the_html_heading_and_the_csv_header(tmp_path):
    report = Report("t")
    table = report.table("f", "frequencies", ["n_elements", "printed", "relative_difference"],
                         [[6, 14.2018, -1.2e-4]], units={"printed": "Hz"},
                         labels={"n_elements": "elements"})
    assert table.csv().splitlines()[0] == "n_elements,printed (Hz),relative_difference"
    assert table.headings() == ["elements", "printed (Hz)", "relative difference"]
    assert "<th>printed (Hz)</th>" in report.html()
    with pytest.raises(ValueError, match="units name columns it does not have"):
        report.table("g", "c", ["a"], [[1]], units={"b": "s"})


SAMPLES = ["35*pi**2*D/(8*R*h**2) + 3/(R*delta*h)", "a - (b - c)", "(a + b)**2", "-x**2",
           "a/(b*c)", "a/b/c", "2*x**(-1) - y", "sqrt(x + 1)/2", "a1*s**4 + a2*s**3 - a4*s"]


@pytest.mark.parametrize("source", SAMPLES)
def test_plain_text_means_the_same_expression(source):
    text = to_text(source)
    assert "**" not in text and "*" not in text
    # back to Python syntax, the text evaluates to the same number as the source
    back = (text.replace("^", "**").replace("·", "*").replace("π", "pi").replace("δ", "delta")
            .replace("₁", "1").replace("₂", "2").replace("₄", "4"))
    env = {"pi": math.pi, "D": 1.3, "R": 0.7, "h": 2.1, "delta": 0.4, "a": 1.7, "b": 0.3, "c": 2.9,
           "x": 1.9, "y": 0.2, "s": 1.1, "a1": 0.5, "a2": 1.5, "a4": 2.5, "sqrt": math.sqrt}
    assert eval(compile(ast.parse(back, mode="eval"), "t", "eval"), env) == \
        pytest.approx(eval(source, env), rel=1e-12)


def test_every_symbolic_erratum_renders():
    findings = errata.symbolic()
    assert any(f["printed"].startswith("Matrix(") for f in findings)
    for f in findings:
        for key in ("printed", "derived"):
            cell = Formula(f[key])
            assert "Matrix" not in cell and "**" not in cell
            root = ET.fromstring(cell.__html__())  # well-formed MathML
            assert root.tag == "math"
            if f[key].startswith("Matrix("):
                assert root.find(".//mtable") is not None
                rows = root.findall(".//mtr")
                assert len(rows) == f[key].count("\n")  # one row per printed matrix row


def test_text_that_is_not_a_formula_is_kept():
    assert to_mathml("e.g. pole 1 of the 3-term model: -0.3793") is None
    assert to_text("six elements: 14.2679 Hz") == "six elements: 14.2679 Hz"
    assert Formula("a <b> sentence").__html__() == "a &lt;b&gt; sentence"
    with pytest.raises(TypeError, match="source"):
        Formula(3)
