"""The report writer: artefacts, escaping, and whole-or-nothing writes."""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from trilayer.runtime.atomic import write_text  # noqa: E402
from trilayer.runtime.report.html import Report  # noqa: E402


def _report() -> Report:
    report = Report("A <test> report")
    report.heading("Section")
    report.text("x < y & z")
    report.table("numbers", "Some numbers", ["a", "b"], [[1, 0.5], ["<x>", None]])
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    report.figure("line", fig, "A line")
    plt.close(fig)
    report.json("design", {"gain": 2.0})
    return report


def test_writes_every_artefact(tmp_path):
    out = _report().write(tmp_path / "r")
    assert (out / "figures" / "line.png").read_bytes().startswith(b"\x89PNG")
    assert (out / "tables" / "numbers.csv").read_text() == "a,b\n1,0.5\n<x>,\n"
    assert json.loads((out / "design.json").read_text()) == {"gain": 2.0}
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page and "&lt;test&gt;" in page and "x &lt; y &amp; z" in page


def test_a_failed_write_leaves_the_earlier_report_untouched(tmp_path, monkeypatch):
    out = _report().write(tmp_path / "r")
    before = (out / "report.html").read_text()
    broken = _report()
    monkeypatch.setattr(broken, "html", lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        broken.write(out)
    assert (out / "report.html").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_bad_input_is_refused_early():
    report = Report("t")
    with pytest.raises(ValueError, match="row 0 has 1 values, expected 2"):
        report.table("t", "c", ["a", "b"], [[1]])
    with pytest.raises(ValueError, match="plain file name"):
        report.table("../evil", "c", ["a"], [[1]])
    with pytest.raises(ValueError):
        report.json("nan", {"x": float("nan")})


def test_write_text_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "f.txt"
    write_text(path, "old\n")
    monkeypatch.setattr("os.replace", lambda *a: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError):
        write_text(path, "new\n")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_no_legend_searches_for_its_place():
    """``loc="best"`` costs a search over every vertex at draw time: no figure code asks for it."""
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[1] / "runtime"
    offenders = [str(p.relative_to(root)) for p in root.rglob("*.py")
                 if re.search(r"""loc\s*=\s*["']best["']|layout\s*=\s*["']constrained["']""",
                              p.read_text(encoding="utf-8"))]
    assert offenders == [], offenders


def test_figure_png_is_the_report_png():
    from trilayer.runtime.report.html import figure_png

    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [1, 0])
    png = figure_png(fig, dpi=50)
    plt.close(fig)
    assert png.startswith(b"\x89PNG") and png[16:24] == (200).to_bytes(4, "big") + (150).to_bytes(4, "big")


def test_contents_link_every_section_and_subsection():
    import re

    report = Report("t")
    report.heading("Model")
    report.heading("Admittance", level=3)
    report.heading("Control")
    page = report.html()
    links = re.findall(r"<a href='#([^']+)'>([^<]+)</a>", page)
    assert [text for _, text in links] == ["Model", "Admittance", "Control"]
    for anchor, _ in links:  # every link lands on a heading
        assert page.count(f"id='{anchor}'") == 1
    assert page.index("<nav>") < page.index("id='" + links[0][0] + "'")


def test_tables_scroll_and_align_numbers_right_at_four_digits():
    report = Report("t")
    table = report.table("wide", "Wide", ["name", "value", "count"], [["E_ppy", 0.123456789, 7]])
    page = report.html()
    assert "<div class='scroll'><table>" in page and "</table></div>" in page
    assert "<td>E_ppy</td>" in page  # text left (the default)
    assert "<td class='num'>0.1235</td>" in page and "<td class='num'>7</td>" in page
    assert "td.num{text-align:right" in page and ".scroll{overflow-x:auto" in page
    assert table.csv().splitlines()[1] == "E_ppy,0.123456789,7"  # CSV keeps every digit


def test_update_json_extends_the_document_another_section_wrote(tmp_path):
    report = Report("t")
    assert report.update_json("design", {"distributed": {"gain": 3.0}}, default=lambda: {"gain": 1.0}) == \
        {"gain": 1.0, "distributed": {"gain": 3.0}}        # nothing written yet: the default first
    report.json("other", {"a": 1})
    report.update_json("design", {"gain": 2.0, "certified": None})
    with pytest.raises(ValueError):
        report.update_json("design", {"bad": float("nan")})  # refused: the document is unchanged
    with pytest.raises(TypeError, match="entries"):
        report.update_json("design", [("gain", 1.0)])
    report.write(tmp_path / "r")
    assert json.loads((tmp_path / "r" / "design.json").read_text()) == {
        "gain": 2.0, "distributed": {"gain": 3.0}, "certified": None}
    assert json.loads((tmp_path / "r" / "other.json").read_text()) == {"a": 1}
